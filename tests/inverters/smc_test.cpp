#include "inverters/smc.h"

#include <gtest/gtest.h>

namespace mg::inv {
namespace {

TEST(Smc, HysteresisSwitchesOutsideTheBandAndHoldsInside) {
  const double h = 20000.0;
  EXPECT_EQ(hysteresis(h + 1.0, h, 1.0), -1.0);
  EXPECT_EQ(hysteresis(h + 1.0, h, -1.0), -1.0);
  EXPECT_EQ(hysteresis(-h - 1.0, h, 1.0), 1.0);
  EXPECT_EQ(hysteresis(-h - 1.0, h, -1.0), 1.0);
  for (double s : {-h, -0.5 * h, 0.0, 0.5 * h, h}) {  // the band edges hold too
    EXPECT_EQ(hysteresis(s, h, 1.0), 1.0) << s;
    EXPECT_EQ(hysteresis(s, h, -1.0), -1.0) << s;
  }
}

// s = (i_f - i_o)/C_f - du_d/dt + lambda (u_o - u_d), by hand for Table I.
TEST(Smc, SlidingVariableFromMeasuredCurrents) {
  const SmcCoeffs c = makeSmcCoeffs(SmcParams{}, FilterParams{});
  PhaseSample x;
  x.u_o_V = 100.0;
  x.u_d_V = 99.0;
  x.i_f_A = 10.0;
  x.i_o_A = 4.0;
  x.du_d_V_per_s = 1000.0;
  SmcState st;
  st.t = 1.0;
  const SmcOutput o = step(c, st, x);
  const double edot = 6.0 / 330e-6 - 1000.0;  // 17181.8 V/s
  EXPECT_DOUBLE_EQ(o.e_V, 1.0);
  EXPECT_NEAR(o.edot_V_per_s, edot, 1e-9 * edot);
  EXPECT_NEAR(o.s_V_per_s, edot + 4480.0, 1e-9 * edot);  // 21661.8 > h
  EXPECT_EQ(o.t, -1.0);
  EXPECT_EQ(st.t, -1.0);
  // Inside the band the leg holds: a smaller error keeps T = -1.
  x.u_d_V = 100.0;
  x.i_f_A = 4.0 + 330e-6 * 1000.0;  // edot = 0, e = 0
  EXPECT_EQ(step(c, st, x).t, -1.0);
  EXPECT_NEAR(step(c, st, x).s_V_per_s, 0.0, 1e-9);
}

// The equivalent control makes ds/dt = -k s: by hand, and the sign of its correction.
TEST(Smc, EquivalentControlByHand) {
  const SmcCoeffs c = makeSmcCoeffs(SmcParams{}, FilterParams{});
  PhaseSample x;
  x.u_o_V = 150.0;
  x.di_o_A_per_s = 1e4;
  x.d2u_d_V_per_s2 = -1.5e7;
  const double edot = 100.0, s = 2000.0;
  const double lc = 0.3e-3 * 330e-6;
  const double expected = 150.0 + 0.3e-3 * 1e4 + lc * (-1.5e7 - 4480.0 * 100.0 - 20000.0 * 2000.0);
  EXPECT_NEAR(equivalentControl(c, x, edot, s), expected, 1e-12 * 150.0);
  EXPECT_LT(equivalentControl(c, x, edot, s), equivalentControl(c, x, edot, 0.0));
}

}  // namespace
}  // namespace mg::inv
