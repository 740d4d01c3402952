add_executable(network_bench network_bench.cpp)
target_link_libraries(network_bench PRIVATE mg_network benchmark::benchmark)
