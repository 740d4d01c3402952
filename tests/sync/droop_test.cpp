#include "sync/droop.h"

#include <cmath>

#include <gtest/gtest.h>

#include "core/error.h"
#include "sync/power_meter.h"
#include "tests/sync/sync_test_util.h"

namespace mg::sync {
namespace {

using test::kTwoPi;
constexpr double kTs = 1e-4;

OuterInputs inputs(double p, double q, const Setpoints& sp = {}) {
  OuterInputs in;
  in.p_W = p;
  in.q_var = q;
  in.setpoints = sp;
  return in;
}

// f = f* - m_p (P - P*), m_p = 2 % x 50 Hz / 2000 VA = 5e-4 Hz/W; E = E* - n_q (Q - Q*),
// n_q = 4 % x 110 V / 2000 VA = 2.2e-3 V/var.
TEST(Droop, StaticLawHoldsFromTheFirstSample) {
  const DroopCoeffs c = makeCoeffs(DroopParams{}, kTs);
  EXPECT_DOUBLE_EQ(c.mp_Hz_per_W, 5e-4);
  EXPECT_DOUBLE_EQ(c.nq_V_per_var, 2.2e-3);
  Setpoints sp;
  sp.p_W = 200.0;
  sp.q_var = -100.0;
  DroopState s{rotorAt(0.0, kTwoPi * 50.0)};
  const VoltageCommand out = step(c, s, inputs(1200.0, 400.0, sp));
  EXPECT_NEAR(out.w_rad_s, kTwoPi * (50.0 - 5e-4 * 1000.0), 1e-12);  // 49.5 Hz
  EXPECT_NEAR(out.e_V, 110.0 - 2.2e-3 * 500.0, 1e-12);               // 108.9 V
  EXPECT_EQ(out.theta_rad, 0.0);
}

TEST(Droop, OffsetsAndLimitsApply) {
  DroopParams p;
  p.f_min_Hz = 49.0;
  p.e_max_V = 115.0;
  const DroopCoeffs c = makeCoeffs(p, kTs);
  DroopState s{rotorAt(0.0, kTwoPi * 50.0)};
  OuterInputs in = inputs(1000.0, 0.0);
  in.df_Hz = 0.3;
  in.de_V = 2.0;
  VoltageCommand out = step(c, s, in);
  EXPECT_NEAR(out.w_rad_s / kTwoPi, 49.8, 1e-12);
  EXPECT_NEAR(out.e_V, 112.0, 1e-12);
  out = step(c, s, inputs(4000.0, -3000.0));  // 48 Hz, 116.6 V unclamped
  EXPECT_DOUBLE_EQ(out.w_rad_s, kTwoPi * 49.0);
  EXPECT_DOUBLE_EQ(out.e_V, 115.0);
}

// theta[n] = theta0 + n w Ts (wrapped) for a constant P: the discretisation of dtheta/dt = w is
// exact for the frequency held over each sample, and does not drift over 10^5 samples.
TEST(Droop, AngleIsTheIntegralOfTheHeldFrequency) {
  const DroopCoeffs c = makeCoeffs(DroopParams{}, kTs);
  DroopState s{rotorAt(-3.0, 0.0)};
  const double w = kTwoPi * (50.0 - 5e-4 * 700.0);
  const long double two_pi_l = 6.283185307179586476925286766559005768L;
  double worst = 0.0;
  for (long n = 0; n < 100000; ++n) {
    const VoltageCommand out = step(c, s, inputs(700.0, 0.0));
    ASSERT_EQ(out.w_rad_s, w);
    long double ref = -3.0L + static_cast<long double>(n) * (w * kTs);
    ref -= two_pi_l * std::floor((ref + two_pi_l / 2) / two_pi_l);
    worst = std::max(worst, static_cast<double>(std::fabs(out.theta_rad - ref)));
  }
  EXPECT_LT(worst, 4e-15);
}

// Meter and droop in series on balanced sinusoids: once the filters settle the frequency and
// magnitude satisfy the droop law for the actual P and Q to 1e-9.
TEST(Droop, WithPowerMeterSettlesOnTheDroopLaw) {
  const PowerMeterCoeffs mc = makeCoeffs(PowerMeterParams{}, kTs);
  const DroopCoeffs dc = makeCoeffs(DroopParams{}, kTs);
  PowerMeterState ms;
  DroopState ds{rotorAt(0.0, kTwoPi * 50.0)};
  VoltageCommand out;
  const double p = 1500.0, q = 600.0;
  const double i = std::hypot(p, q) / (3.0 * 110.0), phi = std::atan2(q, p);
  for (int n = 0; n < 10000; ++n) {
    PowerMeterInputs in;
    const double th = kTwoPi * 50.0 * n * kTs;
    test::balanced(110.0, th, in.u_V);
    test::balanced(i, th - phi, in.i_A);
    const PowerMeterOutputs m = step(mc, ms, in);
    out = step(dc, ds, inputs(m.p_W, m.q_var));
  }
  EXPECT_NEAR(out.w_rad_s / kTwoPi, 50.0 - 5e-4 * p, 1e-9);
  EXPECT_NEAR(out.e_V, 110.0 - 2.2e-3 * q, 1e-9);
}

TEST(Droop, InvalidParametersAreAllReported) {
  DroopParams p;
  p.p_droop_pct = -1.0;
  p.f_max_Hz = 40.0;
  p.rating.s_rated_VA = 0.0;
  try {
    makeCoeffs(p, kTs);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    ASSERT_EQ(e.problems().size(), 3u);
    EXPECT_EQ(e.problems()[0],
              "DroopParams.rating.s_rated_VA = 0 is invalid: must be finite and > 0");
    EXPECT_EQ(e.problems()[1], "DroopParams.p_droop_pct = -1 is invalid: must be finite and >= 0");
    EXPECT_EQ(e.problems()[2], "DroopParams.f_max_Hz = 40 is invalid: must be > f_min_Hz = 45");
  }
}

}  // namespace
}  // namespace mg::sync
