add_executable(cases_tests
  json_test.cpp
  jobs_test.cpp
  metrics_test.cpp
  window_tap_test.cpp
  stepwise_test.cpp
  overrides_test.cpp
  case_loader_test.cpp
  shortening_test.cpp
  kinds_test.cpp
  build_test.cpp
  sweep_test.cpp
  generate_test.cpp
  outer_loop_test.cpp
  decouple_test.cpp
  steady_state_test.cpp
  health_test.cpp
  faults_test.cpp
  cigre_lv_test.cpp
  transformer_test.cpp
  element_registry_coverage_test.cpp
  plots_test.cpp
)
target_link_libraries(cases_tests PRIVATE mg_cases mg_test_support nlohmann_json::nlohmann_json
  GTest::gtest_main)
target_compile_definitions(cases_tests PRIVATE MG_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
gtest_discover_tests(cases_tests DISCOVERY_TIMEOUT 60)
