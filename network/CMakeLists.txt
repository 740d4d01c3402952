find_package(Threads REQUIRED)
# OpenMP (GCC's libgomp): the executor's second backend (network/executor.h). Without it the
# pool is the only one.
find_package(OpenMP COMPONENTS CXX)
add_library(mg_network STATIC
  sparse.cpp
  element.cpp
  passive_bank.cpp
  network.cpp
  solver.cpp
  executor.cpp
)
target_include_directories(mg_network PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(mg_network PUBLIC mg_core KLU::KLU Eigen3::Eigen Threads::Threads)
if(OpenMP_CXX_FOUND)
  target_link_libraries(mg_network PUBLIC OpenMP::OpenMP_CXX)
  set_source_files_properties(executor.cpp PROPERTIES COMPILE_DEFINITIONS MG_HAVE_OPENMP)
endif()
