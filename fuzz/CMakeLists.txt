# libFuzzer targets (MICROGRID_FUZZ=ON, clang). Run them with scripts/fuzz.sh.
add_executable(case_fuzzer case_fuzzer.cpp)
target_link_libraries(case_fuzzer PRIVATE mg_cases)
target_include_directories(case_fuzzer PRIVATE ${CMAKE_SOURCE_DIR})
target_link_options(case_fuzzer PRIVATE -fsanitize=fuzzer)
