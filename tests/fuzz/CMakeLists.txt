# The fuzz targets' inputs: dictionary, custom mutator, the seed folders made at build time (the
# targets themselves need clang and libFuzzer: scripts/fuzz.sh).
add_executable(fuzz_tests fuzz_inputs_test.cpp)
target_link_libraries(fuzz_tests PRIVATE mg_cases GTest::gtest_main)
target_include_directories(fuzz_tests PRIVATE ${CMAKE_SOURCE_DIR})
target_compile_definitions(fuzz_tests PRIVATE MG_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
                                              MG_FUZZ_SEEDS_DIR="${MG_FUZZ_SEEDS_DIR}")
add_dependencies(fuzz_tests mg_fuzz_seeds)
gtest_discover_tests(fuzz_tests DISCOVERY_TIMEOUT 60)
