#include "inverters/current_limit.h"

#include <gtest/gtest.h>

namespace mg::inv {
namespace {

TEST(CurrentLimit, PassesCommandsThatStayInside) {
  const CurrentLimitCoeffs c{50.0, 1e-6 / 0.3e-3};
  EXPECT_EQ(limitBridge(c, 1.0, 10.0, 100.0, 300.0, true), 1.0);
  EXPECT_EQ(limitBridge(c, -1.0, -10.0, 100.0, 300.0, true), -1.0);
  EXPECT_EQ(limitBridge(CurrentLimitCoeffs{0.0, 1.0}, 1.0, 1e6, 0.0, 300.0, true), 1.0);  // off
}

// Switching: the leg is forced to -sign(i_f) when the step-end prediction leaves the band.
TEST(CurrentLimit, ForcesTheLegAgainstTheCurrent) {
  const CurrentLimitCoeffs c{50.0, 1e-6 / 0.3e-3};
  // i_f = 49.5 A, E = +300 V, u_o = 0: i_pred = 49.5 + 300 / 0.3e-3 * 1e-6 = 50.5 A > 50 A.
  EXPECT_EQ(limitBridge(c, 1.0, 49.5, 0.0, 300.0, true), -1.0);
  EXPECT_EQ(limitBridge(c, -1.0, -49.5, 0.0, 300.0, true), 1.0);
}

// Averaged: the emf is clamped so that the prediction lands exactly on the limit.
TEST(CurrentLimit, AveragedClampLandsOnTheLimit) {
  const CurrentLimitCoeffs c{50.0, 1e-6 / 0.3e-3};
  const double b = limitBridge(c, 1.0, 49.9, 20.0, 300.0, false);
  const double i_pred = 49.9 + (b * 300.0 - 20.0) * c.dt_over_l_per_H;
  EXPECT_NEAR(i_pred, 50.0, 1e-9);
  EXPECT_LT(b, 1.0);
}

}  // namespace
}  // namespace mg::inv
