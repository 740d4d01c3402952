# The fuzz targets' seeds, made on every build from the files they copy (fuzz/seeds.cmake):
# fuzz_seeds/case/ and fuzz_seeds/sweep/ of the build folder.
set(MG_FUZZ_SEEDS_DIR ${CMAKE_BINARY_DIR}/fuzz_seeds CACHE INTERNAL "fuzz seed folders")
add_custom_target(mg_fuzz_seeds ALL
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${CMAKE_SOURCE_DIR} -DOUT=${MG_FUZZ_SEEDS_DIR}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/seeds.cmake
  COMMENT "Fuzz seeds from tests/reliability/corpus, cases and fuzz/sweep_seeds"
  VERBATIM)

# libFuzzer targets (MICROGRID_FUZZ=ON, clang). Run them with scripts/fuzz.sh.
if(MICROGRID_FUZZ)
  foreach(target case_fuzzer sweep_fuzzer)
    add_executable(${target} ${target}.cpp)
    target_link_libraries(${target} PRIVATE mg_cases)
    target_include_directories(${target} PRIVATE ${CMAKE_SOURCE_DIR})
    target_link_options(${target} PRIVATE -fsanitize=fuzzer)
    add_dependencies(${target} mg_fuzz_seeds)
  endforeach()
  # The sweep target copies the shipped cases (its base cases) from the source tree.
  target_compile_definitions(sweep_fuzzer PRIVATE MG_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
endif()
