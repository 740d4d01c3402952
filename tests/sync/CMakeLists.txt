add_executable(sync_tests
  angle_test.cpp
  power_meter_test.cpp
  droop_test.cpp
  vsm_test.cpp
  isochronous_test.cpp
  secondary_test.cpp
  pll_test.cpp
  synchroniser_test.cpp
  controllers_test.cpp
  ideal_gfm_test.cpp
  outer_loops_test.cpp
  microgrid_test.cpp
  inverter_bank_target_test.cpp
  load_flow_test.cpp
)
target_link_libraries(sync_tests PRIVATE mg_sync mg_test_support GTest::gtest_main)
# Prefixed so that `ctest -R sync` selects exactly this layer.
gtest_discover_tests(sync_tests TEST_PREFIX "sync." DISCOVERY_TIMEOUT 60)
