add_executable(network_tests
  sparse_test.cpp
  element_test.cpp
  network_test.cpp
  executor_test.cpp
  solver_run_test.cpp
  passive_bank_test.cpp
  zip_load_test.cpp
  element_registry_test.cpp
  transformer_test.cpp
)
target_link_libraries(network_tests PRIVATE mg_network mg_test_support GTest::gtest_main)
target_include_directories(network_tests PRIVATE ${CMAKE_SOURCE_DIR})
gtest_discover_tests(network_tests DISCOVERY_TIMEOUT 60)
