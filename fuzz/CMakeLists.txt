# libFuzzer targets (MICROGRID_FUZZ=ON, clang). Run them with scripts/fuzz.sh.
foreach(target case_fuzzer sweep_fuzzer)
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE mg_cases)
  target_include_directories(${target} PRIVATE ${CMAKE_SOURCE_DIR})
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
# The sweep target copies the shipped cases (its base cases) from the source tree.
target_compile_definitions(sweep_fuzzer PRIVATE MG_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
