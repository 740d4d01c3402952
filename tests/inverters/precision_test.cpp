#include "inverters/precision.h"

#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

namespace mg::inv {
namespace {

constexpr double kPi = std::numbers::pi;

// predictedMinVdc for Table I against a time-domain evaluation of the paper's expression over a
// cycle, max_t |u_o + L_f di_o/dt + L_f C_f u_d''| + L_f C_f (F + 2 eta), with the rated load
// 1600 W + 800 var per phase (i_o lagging by atan(1/2)).
TEST(Precision, PredictedMinimumDcVoltageForTableI) {
  const InverterParams p;
  const double w = 2 * kPi * 50.0, a = std::sqrt(2.0) * 110.0;
  const double i_amp = std::sqrt(2.0) * std::hypot(1600.0, 800.0) / 110.0;
  const double phi = std::atan2(800.0, 1600.0);
  const double l = 0.3e-3, lc = 0.3e-3 * 330e-6;
  double peak = 0.0;
  for (int k = 0; k < 100000; ++k) {
    const double t = k / (50.0 * 100000);
    const double u = a * std::sin(w * t);
    const double dio = i_amp * w * std::cos(w * t - phi);
    peak = std::max(peak, std::abs(u + l * dio - lc * w * w * u));
  }
  const double margin = lc * 2.0 * 1.4285e8;  // 28.28 V = 20 sqrt2 V
  EXPECT_NEAR(margin, 20.0 * std::sqrt(2.0), 0.01);
  EXPECT_NEAR(predictedMinVdc(p), peak + margin, 1e-3);
  // The paper's formula (110 + 20) * 1.414 = 183.8 V (printed as 181 V): ours differs by the
  // L_f di_o/dt and L_f C_f u_d'' terms at the rated load, -0.5 V net.
  EXPECT_NEAR(predictedMinVdc(p), (110.0 + 20.0) * std::sqrt(2.0), 1.0);
  std::printf("predicted min v_dc %.2f V (peak demand %.2f V + margin %.2f V)\n",
              predictedMinVdc(p), peak, margin);
}

TEST(Precision, MarginByHandAndTheTransientEnvelope) {
  const FilterParams f;
  const SmcParams smc;
  PrecisionParams pp;
  pp.f_model_V_per_s2 = 1e7;
  const double t_di = 10e-6, lc = 0.3e-3 * 330e-6;
  const PrecisionCoeffs c = makePrecisionCoeffs(pp, smc, f, t_di, 0, true);
  PrecisionState st;
  PrecisionInputs x{300.0, 100.0, 2e4, -1e6, 0.0};
  const double demand = std::abs(lc * -1e6 + 100.0 + 0.3e-3 * 2e4);
  const double stat = lc * (1e7 + 2 * 1.4285e8);
  EXPECT_NEAR(step(c, st, x), 300.0 - demand - stat, 1e-9);
  // A disturbance: |s| = 1e6 V/s far outside the band starts the transient term, which then
  // decays by eta t_di per sample while |s| is back inside the band.
  x.s_V_per_s = 1e6;
  EXPECT_NEAR(step(c, st, x), 300.0 - demand - stat - 2 * 4480.0 * lc * 1e6, 1e-6);
  x.s_V_per_s = 0.0;
  const double m1 = step(c, st, x);
  EXPECT_NEAR(m1, 300.0 - demand - stat - 2 * 4480.0 * lc * (1e6 - 1.4285e8 * t_di), 1e-6);
  for (int n = 0; n < 1000; ++n) step(c, st, x);  // |s(t0)|/eta = 7 ms = 700 samples
  EXPECT_NEAR(step(c, st, x), 300.0 - demand - stat, 1e-9);
  // Inside the steady band (h + 1.25 (v_dc + |u_o|) t_di / (L_f C_f) = 64 h here) no transient.
  x.s_V_per_s = 3.0 * 20000.0;
  EXPECT_NEAR(step(c, st, x), 300.0 - demand - stat, 1e-9);
}

}  // namespace
}  // namespace mg::inv
