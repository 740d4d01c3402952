add_executable(core_tests
  filters_test.cpp
  recorder_test.cpp
  tasks_test.cpp
  # comtrade_test.cpp  <- add here together with core/comtrade.cpp (other helper)
)
target_link_libraries(core_tests PRIVATE mg_core mg_test_support GTest::gtest_main)
include(GoogleTest)
gtest_discover_tests(core_tests)
