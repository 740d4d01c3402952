add_executable(core_tests
  format_test.cpp
  filters_test.cpp
  recorder_test.cpp
  tasks_test.cpp
  comtrade_test.cpp
  error_test.cpp
  state_io_test.cpp
)
target_link_libraries(core_tests PRIVATE mg_core mg_test_support GTest::gtest_main)
include(GoogleTest)
gtest_discover_tests(core_tests)
# The reference COMTRADE samples are in tests/data/comtrade_samples/ of the source tree.
target_compile_definitions(core_tests PRIVATE MG_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
