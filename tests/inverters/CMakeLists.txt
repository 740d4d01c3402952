add_executable(inverters_tests
  current_limit_test.cpp
  dc_link_test.cpp
  filter_registry_test.cpp
  inverter_bank_simd_test.cpp
  inverter_bank_test.cpp
  inverter_test.cpp
  modulation_test.cpp
  paper_claims_test.cpp
  pi_dq_test.cpp
  precision_test.cpp
  pwm_test.cpp
  reference_test.cpp
  small_network_test.cpp
  smc_test.cpp
  ssmc_test.cpp
)
target_link_libraries(inverters_tests PRIVATE mg_inverters mg_test_support GTest::gtest_main)
target_include_directories(inverters_tests PRIVATE ${CMAKE_SOURCE_DIR})
# Prefixed so that `ctest -R inverters` selects this suite.
gtest_discover_tests(inverters_tests TEST_PREFIX "inverters." DISCOVERY_TIMEOUT 60)
# The bank's tests again with the SSE2 lane kernels forced (the default is AVX2 where the CPU
# has it, inverter_bank.h): both instruction sets pass the same checks.
gtest_discover_tests(inverters_tests TEST_PREFIX "inverters.sse2." TEST_FILTER "InverterBank*"
                     PROPERTIES ENVIRONMENT MICROGRID_SIMD=sse2 DISCOVERY_TIMEOUT 60)
