find_package(Threads REQUIRED)
# OpenMP (GCC's libgomp): the executor's second backend (network/executor.h). Without it the
# pool is the only one. Not in the ThreadSanitizer build: libgomp is not instrumented, so TSan
# cannot see its barriers' synchronisation and would report the data handed across them
# (scripts/tsan.sh: the OpenMP backend there would need clang, LLVM's libomp and its archer
# tool, Debian's libomp5-14); the tests then run the pool backend only.
if(NOT MICROGRID_TSAN)
  find_package(OpenMP COMPONENTS CXX)
endif()
add_library(mg_network STATIC
  sparse.cpp
  element.cpp
  passive_bank.cpp
  zip_load.cpp
  network.cpp
  transformer.cpp
  solver.cpp
  executor.cpp
)
target_include_directories(mg_network PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(mg_network PUBLIC mg_core KLU::KLU Eigen3::Eigen Threads::Threads)
if(OpenMP_CXX_FOUND)
  target_link_libraries(mg_network PUBLIC OpenMP::OpenMP_CXX)
  set_source_files_properties(executor.cpp PROPERTIES COMPILE_DEFINITIONS MG_HAVE_OPENMP)
endif()
