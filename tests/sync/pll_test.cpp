#include "sync/pll.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdint>
#include <cstdio>

#include <gtest/gtest.h>

#include "core/error.h"
#include "tests/sync/sync_test_util.h"

namespace mg::sync {
namespace {

using test::kTwoPi;
constexpr double kTs = 1e-4;

struct Grid {
  double rms = 110.0, f_Hz = 50.0, theta0 = 0.0;
  double angle(double t) const { return theta0 + kTwoPi * f_Hz * t; }
  PllInputs at(double t) const {
    PllInputs in;
    test::balanced(rms, angle(t), in.u_V);
    return in;
  }
};

struct LockRun {
  double lock_time_s = -1.0;
  double final_true_error_rad = 0.0;
  PllOutputs last;
};

LockRun runToLock(const PllCoeffs& c, const Grid& g, int samples) {
  PllState s = makePllState(c);
  LockRun r;
  for (int n = 0; n < samples; ++n) {
    const double t = n * kTs;
    r.last = step(c, s, g.at(t));
    if (r.last.locked && r.lock_time_s < 0.0) r.lock_time_s = t;
    r.final_true_error_rad = wrapToPi(g.angle(t) - r.last.theta_rad);
  }
  return r;
}

// Grid 60 degrees ahead and 0.5 Hz above the PLL's nominal frequency. Defaults: w_pll =
// 2 pi 20 Hz, zeta 0.707 (error envelope e^{-89 t}), lock = 0.02 rad for 20 ms.
// Stated: locked within 0.1 s; after 0.5 s the true angle error below 1e-9 rad and the
// frequency error below 1e-9 Hz (type-2 loop: none in steady state for a frequency offset).
TEST(Pll, LocksToGridOffsetInPhaseAndFrequencyWithinStatedTime) {
  const PllCoeffs c = makeCoeffs(PllParams{}, kTs);
  Grid g;
  g.f_Hz = 50.5;
  g.theta0 = kTwoPi / 6.0;
  const LockRun r = runToLock(c, g, 5000);
  std::printf("[ measured ] lock after %.4f s, final angle error %.3g rad, f %.12f Hz, U %.9f V\n",
              r.lock_time_s, r.final_true_error_rad, r.last.w_rad_s / kTwoPi, r.last.u_rms_V);
  ASSERT_GT(r.lock_time_s, 0.0);
  EXPECT_LT(r.lock_time_s, 0.1);
  EXPECT_LT(std::abs(r.final_true_error_rad), 1e-9);
  EXPECT_LT(std::abs(r.last.phase_error_rad), 1e-9);
  EXPECT_NEAR(r.last.w_rad_s / kTwoPi, 50.5, 1e-9);
  EXPECT_NEAR(r.last.f_Hz, 50.5, 1e-6);
  EXPECT_NEAR(r.last.u_rms_V, 110.0, 1e-6);
}

// The error is normalised by |u_dq|: the same lock time at half voltage, to one sample.
TEST(Pll, LockTimeIndependentOfAmplitude) {
  const PllCoeffs c = makeCoeffs(PllParams{}, kTs);
  Grid g;
  g.f_Hz = 50.5;
  g.theta0 = -1.0;
  const double t_full = runToLock(c, g, 3000).lock_time_s;
  g.rms = 55.0;
  const double t_half = runToLock(c, g, 3000).lock_time_s;
  EXPECT_GT(t_full, 0.0);
  EXPECT_NEAR(t_half, t_full, 1.5 * kTs);
}

// Small phase step: the estimate follows (kp s + ki)/(s^2 + kp s + ki), step response
//     1 - e^{-zeta w t} (cos w_d t - zeta w / w_d sin w_d t),
// to within the discretisation at w_pll Ts = 0.013 (a few percent of the step).
TEST(Pll, SmallPhaseStepFollowsTheSecondOrderDesign) {
  const PllParams p;
  const PllCoeffs c = makeCoeffs(p, kTs);
  PllState s = makePllState(c);
  Grid g;
  const double step_rad = 0.01;
  g.theta0 = step_rad;  // the PLL starts locked to theta = 0 at 50 Hz: a pure phase step
  const double w = kTwoPi * p.natural_Hz, z = p.zeta, wd = w * std::sqrt(1.0 - z * z);
  double worst = 0.0;
  for (int n = 0; n < 1000; ++n) {
    const double t = n * kTs;
    const PllOutputs out = step(c, s, g.at(t));
    const double est = wrapToPi(out.theta_rad - kTwoPi * 50.0 * t);  // theta^ - w_n t
    const double ref = step_rad * (1.0 - std::exp(-z * w * t) *
                                             (std::cos(wd * t) - z * w / wd * std::sin(wd * t)));
    worst = std::max(worst, std::abs(est - ref));
  }
  std::printf("[ measured ] max deviation from the continuous response %.3g of the step\n",
              worst / step_rad);
  EXPECT_LT(worst, 0.03 * step_rad);
}

// Negative sequence U2/U1 appears in e as a 2 w term; the angle ripple is (U2/U1) |T(j 2 w)|,
// T = (kp s + ki)/(s^2 + kp s + ki): 0.05 x 0.286 = 0.0143 rad for the defaults.
TEST(Pll, NegativeSequenceRippleIsTheClosedLoopGainAtTwiceLineFrequency) {
  const PllParams p;
  const PllCoeffs c = makeCoeffs(p, kTs);
  PllState s = makePllState(c);
  const double w = kTwoPi * p.natural_Hz, kp = 2.0 * p.zeta * w, ki = w * w;
  const std::complex<double> jw(0.0, 2.0 * kTwoPi * 50.0);
  const double gain = std::abs((kp * jw + ki) / (jw * jw + kp * jw + ki));
  double lo = 1e9, hi = -1e9;
  for (int n = 0; n < 6000; ++n) {
    const double t = n * kTs;
    PllInputs in;
    test::balanced(110.0, kTwoPi * 50.0 * t, in.u_V);
    test::addNegative(5.5, kTwoPi * 50.0 * t, in.u_V);
    const PllOutputs out = step(c, s, in);
    if (n >= 4000) {
      const double err = wrapToPi(kTwoPi * 50.0 * t - out.theta_rad);
      lo = std::min(lo, err);
      hi = std::max(hi, err);
    }
  }
  std::printf("[ measured ] ripple %.5f rad, predicted %.5f rad\n", 0.5 * (hi - lo), 0.05 * gain);
  EXPECT_NEAR(0.5 * (hi - lo), 0.05 * gain, 0.05 * 0.05 * gain);
}

// Beyond the frequency limit the PLL holds f_max without winding up (the integral stays at the
// limit), and pulls back in (a 5 Hz step, with cycle slips) within 0.2 s once the grid returns.
TEST(Pll, FrequencyLimitHoldsWithoutWindup) {
  const PllCoeffs c = makeCoeffs(PllParams{}, kTs);
  PllState s = makePllState(c);
  Grid g;
  g.f_Hz = 60.0;
  PllOutputs out;
  for (int n = 0; n < 5000; ++n) {
    out = step(c, s, g.at(n * kTs));
    ASSERT_LE(out.w_rad_s, kTwoPi * 55.0 + 1e-9);
    ASSERT_LE(s.pi.integral, kTwoPi * 5.0 + 1e-12);
    ASSERT_FALSE(out.locked);
  }
  // The grid at 50 Hz from t = 0.5 s on, its angle continuous.
  Grid back;
  back.theta0 = g.angle(0.5) - kTwoPi * 50.0 * 0.5;
  double lock_time = -1.0;
  for (int n = 5000; n < 8000 && lock_time < 0.0; ++n) {
    out = step(c, s, back.at(n * kTs));
    if (out.locked) lock_time = n * kTs - 0.5;
  }
  std::printf("[ measured ] re-lock %.4f s after the grid returns\n", lock_time);
  ASSERT_GT(lock_time, 0.0);
  EXPECT_LT(lock_time, 0.2);
}

TEST(Pll, LockDetectorDwellAndHysteresis) {
  PllParams p;
  p.lock_dwell_s = 0.01;  // 100 samples
  const PllCoeffs c = makeCoeffs(p, kTs);
  PllState s = makePllState(c);
  Grid g;  // aligned with the PLL from the first sample: error 0
  int first_locked = -1;
  for (int n = 0; n < 200; ++n) {
    if (step(c, s, g.at(n * kTs)).locked && first_locked < 0) first_locked = n;
  }
  EXPECT_EQ(first_locked, 99);  // the 100th sample within the threshold
  // A 0.05 rad jump is between lock (0.02) and unlock (0.1): still locked.
  g.theta0 = 0.05;
  EXPECT_TRUE(step(c, s, g.at(200 * kTs)).locked);
  g.theta0 = 0.3;
  EXPECT_FALSE(step(c, s, g.at(201 * kTs)).locked);
}

// A dwell longer than any run (1e30 s, within the case's range) never locks. Its sample count,
// 1e34, does not fit an int64: converted unclamped it was undefined behaviour (on x86, INT64_MIN,
// which locked at the first sample within the threshold).
TEST(Pll, DwellBeyondAnyRunNeverLocks) {
  PllParams p;
  p.lock_dwell_s = 1e30;
  const PllCoeffs c = makeCoeffs(p, kTs);
  EXPECT_EQ(c.dwell_samples, std::int64_t{1} << 62);
  PllState s = makePllState(c);
  Grid g;  // aligned with the PLL from the first sample: error 0
  bool locked = false;
  for (int n = 0; n < 1000; ++n) locked = locked || step(c, s, g.at(n * kTs)).locked;
  EXPECT_FALSE(locked);
}

TEST(Pll, WithoutVoltageHoldsItsFrequency) {
  const PllCoeffs c = makeCoeffs(PllParams{}, kTs);
  PllState s = makePllState(c);
  PllOutputs out;
  for (int n = 0; n < 100; ++n) out = step(c, s, PllInputs{});
  EXPECT_EQ(out.w_rad_s, kTwoPi * 50.0);
  EXPECT_FALSE(out.locked);
  EXPECT_FALSE(std::isnan(out.theta_rad));
}

TEST(Pll, InvalidParametersAreAllReported) {
  PllParams p;
  p.natural_Hz = 1000.0;  // w_pll Ts = 0.63
  p.unlock_threshold_rad = 0.01;
  try {
    makeCoeffs(p, kTs);
    FAIL();
  } catch (const InputError& e) {
    ASSERT_EQ(e.problems().size(), 1u);  // the bandwidth check needs the rest valid first
    EXPECT_EQ(
        e.problems()[0],
        "PllParams.unlock_threshold_rad = 0.01 is invalid: must be >= lock_threshold_rad = 0.02");
  }
  p.unlock_threshold_rad = 0.1;
  EXPECT_THROW(makeCoeffs(p, kTs), InputError);
}

// setLocked (solver.init STEADY_STATE): a PLL locked onto a grid 0.37 Hz off nominal at 1.1 rad
// reads, from its first sample, the grid's angle, frequency and magnitude, and is locked. The
// loop sees e = sin(0) up to rounding (~1e-16), so the angle error stays at the rounding of the
// reference's own angle (~1e-13 rad over 10 ms) and the frequency at w exactly but for
// ki Ts e ~ 1e-15 rad/s per sample: the bounds 1e-9 rad and 1e-9 Hz are far above rounding
// and far below any real initialisation error (one sample of angle is w Ts = 0.032 rad; a
// report filter left at f_n is 0.37 Hz off). A PLL from makePllState on the same input is shown
// to be outside these bounds, so the test can fail.
TEST(Pll, SetLockedReadsTheGridFromTheFirstSample) {
  const PllCoeffs c = makeCoeffs(PllParams{}, kTs);
  Grid g;
  g.rms = 112.0;
  g.f_Hz = 50.37;
  g.theta0 = 1.1;
  PllState s = makePllState(c);
  setLocked(c, s, g.theta0, kTwoPi * g.f_Hz, g.rms);
  PllState flat = makePllState(c);
  double worst_angle = 0.0, worst_f = 0.0, worst_u = 0.0, flat_angle = 0.0;
  bool always_locked = true;
  for (int n = 0; n < 100; ++n) {  // 10 ms
    const double t = n * kTs;
    const PllOutputs o = step(c, s, g.at(t));
    worst_angle = std::max(worst_angle, std::abs(wrapToPi(g.angle(t) - o.theta_rad)));
    worst_angle = std::max(worst_angle, std::abs(o.phase_error_rad));
    worst_f = std::max({worst_f, std::abs(o.f_Hz - g.f_Hz), std::abs(o.w_rad_s / kTwoPi - g.f_Hz)});
    worst_u = std::max(worst_u, std::abs(o.u_rms_V - g.rms));
    always_locked = always_locked && o.locked;
    flat_angle =
        std::max(flat_angle, std::abs(wrapToPi(g.angle(t) - step(c, flat, g.at(t)).theta_rad)));
  }
  std::printf("[ measured ] 10 ms: angle %.3g rad, f %.3g Hz, U %.3g V (flat start %.3g rad)\n",
              worst_angle, worst_f, worst_u, flat_angle);
  EXPECT_LT(worst_angle, 1e-9);
  EXPECT_LT(worst_f, 1e-9);
  EXPECT_LT(worst_u, 1e-9 * g.rms);
  EXPECT_TRUE(always_locked);
  EXPECT_GT(flat_angle, 1e-2);
}

// A frequency outside the PLL's limits is clamped as the loop would hold it (the integral at its
// limit), and the first sample still reads the given angle.
TEST(Pll, SetLockedClampsTheFrequencyToTheLimits) {
  const PllCoeffs c = makeCoeffs(PllParams{}, kTs);
  PllState s = makePllState(c);
  setLocked(c, s, 0.5, kTwoPi * 60.0, 100.0);
  Grid g;
  g.theta0 = 0.5;
  g.rms = 100.0;
  g.f_Hz = 55.0;
  const PllOutputs o = step(c, s, g.at(0.0));
  EXPECT_NEAR(o.theta_rad, 0.5, 1e-15);
  EXPECT_NEAR(o.w_rad_s / kTwoPi, 55.0, 1e-12);
}

}  // namespace
}  // namespace mg::sync
