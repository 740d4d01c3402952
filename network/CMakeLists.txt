find_package(Threads REQUIRED)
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
