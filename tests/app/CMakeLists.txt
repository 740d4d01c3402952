# Drives the built `microgrid` binary, as users and scripts do; cli_parse_test.cpp checks the
# parsed options (app/cli.cpp) directly.
add_executable(app_tests cli_test.cpp cli_parse_test.cpp invalid_inputs_test.cpp
  generate_cli_test.cpp sweep_interrupt_test.cpp shorten_test.cpp sweep_slurm_test.cpp
  simd_env_test.cpp)
target_link_libraries(app_tests PRIVATE mg_app_cli mg_cases GTest::gtest_main)
target_include_directories(app_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_compile_definitions(app_tests PRIVATE
  MICROGRID_BIN="$<TARGET_FILE:microgrid>"
  MG_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(app_tests microgrid)
gtest_discover_tests(app_tests DISCOVERY_TIMEOUT 60)
