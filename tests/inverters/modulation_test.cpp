#include "inverters/modulation.h"

#include <gtest/gtest.h>

namespace mg::inv {
namespace {

// DM divides by the nominal v_dc (its output follows the actual v_dc), CM by the measured one.
TEST(Modulation, DirectAndCompensated) {
  EXPECT_DOUBLE_EQ(directModulation(145.0, 290.0), 0.5);
  EXPECT_DOUBLE_EQ(compensatedModulation(145.0, 290.0), 0.5);
  EXPECT_DOUBLE_EQ(compensatedModulation(145.0, 400.0), 145.0 / 400.0);
  // A collapsed link gives a saturated, finite command.
  EXPECT_DOUBLE_EQ(compensatedModulation(145.0, 0.0), 145.0);
}

}  // namespace
}  // namespace mg::inv
