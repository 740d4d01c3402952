#include "sync/power_meter.h"

#include <cmath>
#include <complex>
#include <cstdio>

#include <gtest/gtest.h>

#include "core/error.h"
#include "tests/sync/sync_test_util.h"

namespace mg::sync {
namespace {

using test::kTwoPi;

constexpr double kTs = 1e-4;
constexpr double kW = kTwoPi * 50.0;

// Balanced voltages U at angle w t and currents I lagging by phi.
PowerMeterInputs balancedSample(double t, double u_rms, double i_rms, double phi) {
  PowerMeterInputs in;
  test::balanced(u_rms, kW * t, in.u_V);
  test::balanced(i_rms, kW * t - phi, in.i_A);
  return in;
}

// Table I load per phase 1600 W + 800 var: P = 4800 W, Q = 2400 var at 110 V.
TEST(PowerMeter, BalancedSinusoidsGiveExactPAndQWithoutRipple) {
  const double p_ref = 4800.0, q_ref = 2400.0, u = 110.0;
  const double i = std::hypot(p_ref, q_ref) / (3.0 * u), phi = std::atan2(q_ref, p_ref);
  const PowerMeterCoeffs c = makeCoeffs(PowerMeterParams{}, kTs);
  PowerMeterState s;
  PowerMeterOutputs out;
  double worst_inst = 0.0;
  for (int n = 0; n < 10000; ++n) {  // 1 s = 63 time constants of the 10 Hz filter
    out = step(c, s, balancedSample(n * kTs, u, i, phi));
    worst_inst = std::max({worst_inst, std::abs(out.p_inst_W - p_ref) / p_ref,
                           std::abs(out.q_inst_var - q_ref) / p_ref});
  }
  std::printf("[ measured ] instantaneous ripple %.3g pu, filtered error P %.3g W, Q %.3g var\n",
              worst_inst, out.p_W - p_ref, out.q_var - q_ref);
  EXPECT_LT(worst_inst, 1e-13);
  EXPECT_NEAR(out.p_W, p_ref, 1e-9 * p_ref);
  EXPECT_NEAR(out.q_var, q_ref, 1e-9 * p_ref);
  EXPECT_NEAR(out.u_rms_V, u, 1e-9 * u);
}

TEST(PowerMeter, CapacitiveCurrentGivesNegativeQ) {
  const PowerMeterCoeffs c = makeCoeffs(PowerMeterParams{}, kTs);
  PowerMeterState s;
  const PowerMeterOutputs out = step(c, s, balancedSample(0.0123, 110.0, 10.0, -kTwoPi / 4.0));
  EXPECT_NEAR(out.p_inst_W, 0.0, 1e-9);
  EXPECT_NEAR(out.q_inst_var, -3.0 * 110.0 * 10.0, 1e-9);
}

// The filter is the trapezoidal rule on tau dP/dt = p - P: its step response after k samples is
// 1 - ((1 - a)/(1 + a))^k (1 + ...) with a = Ts / (2 tau), within (Ts/tau)^2 of 1 - e^{-t/tau}.
TEST(PowerMeter, FilterStepResponseMatchesFirstOrderLag) {
  const PowerMeterParams p{10.0, false};
  const PowerMeterCoeffs c = makeCoeffs(p, kTs);
  const double tau = 1.0 / (kTwoPi * p.cutoff_Hz);
  PowerMeterState s;
  double worst = 0.0;
  for (int n = 0; n < 1000; ++n) {
    const PowerMeterOutputs out = step(c, s, balancedSample(n * kTs, 100.0, 10.0, 0.0));
    // The input switched on at t = 0 is a step of 3000 W; the trapezoidal rule averages its
    // first sample with the zero before it, which is a continuous step at t = -Ts/2.
    const double t = (n + 0.5) * kTs;
    worst = std::max(worst, std::abs(out.p_W / 3000.0 - (1.0 - std::exp(-t / tau))));
  }
  std::printf("[ measured ] step response vs 1 - exp(-t/tau): %.3g\n", worst);
  EXPECT_LT(worst, (kTs / tau) * (kTs / tau));
}

// A negative-sequence voltage U2 with balanced currents I: p = P + 3 U2 I cos(2 w t + ...),
// which the filter passes with its gain at 2 w: 1/|1 + j (2 tau/Ts) tan(w Ts)| (Tustin).
TEST(PowerMeter, UnbalanceRippleAttenuatedByTheFilterGainAtTwiceLineFrequency) {
  const PowerMeterParams p{10.0, false};
  const PowerMeterCoeffs c = makeCoeffs(p, kTs);
  const double tau = 1.0 / (kTwoPi * p.cutoff_Hz);
  const double u1 = 110.0, u2 = 11.0, i = 10.0;
  PowerMeterState s;
  double lo = 1e300, hi = -1e300;
  for (int n = 0; n < 20000; ++n) {
    PowerMeterInputs in = balancedSample(n * kTs, u1, i, 0.3);
    test::addNegative(u2, kW * n * kTs + 0.4, in.u_V);
    const PowerMeterOutputs out = step(c, s, in);
    if (n >= 10000) {
      lo = std::min(lo, out.p_W);
      hi = std::max(hi, out.p_W);
    }
  }
  const double gain =
      1.0 / std::abs(std::complex<double>(1.0, 2.0 * tau / kTs * std::tan(kW * kTs)));
  const double expected = 3.0 * u2 * i * gain;
  std::printf("[ measured ] ripple amplitude %.6g W, expected %.6g W\n", 0.5 * (hi - lo), expected);
  EXPECT_NEAR(0.5 * (hi - lo), expected, 0.005 * expected);  // sampling of the peaks: 0.5 %
  EXPECT_NEAR(0.5 * (hi + lo), 3.0 * u1 * i * std::cos(0.3), 0.01 * expected);
}

TEST(PowerMeter, InvalidParametersAreAllReported) {
  try {
    makeCoeffs(PowerMeterParams{-1.0, false}, 0.0);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    ASSERT_EQ(e.problems().size(), 2u);
    EXPECT_EQ(e.problems()[0],
              "PowerMeter sample time Ts [s] = 0 is invalid: must be finite and > 0");
    EXPECT_EQ(e.problems()[1],
              "PowerMeterParams.cutoff_Hz = -1 is invalid: must be finite and > 0");
  }
  EXPECT_THROW(makeCoeffs(PowerMeterParams{6000.0, true}, kTs), InputError);
}

}  // namespace
}  // namespace mg::sync
