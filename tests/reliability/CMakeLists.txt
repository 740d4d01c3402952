# Reliability: the invalid corpus, divergence, interruption and output folders, each driving the
# built `microgrid` binary as users and scripts do.
add_executable(reliability_tests corpus_test.cpp run_failures_test.cpp output_safety_test.cpp
  snapshot_test.cpp)
target_link_libraries(reliability_tests PRIVATE mg_cases nlohmann_json::nlohmann_json GTest::gtest_main)
target_include_directories(reliability_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_compile_definitions(reliability_tests PRIVATE
  MICROGRID_BIN="$<TARGET_FILE:microgrid>"
  MG_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(reliability_tests microgrid)
gtest_discover_tests(reliability_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
