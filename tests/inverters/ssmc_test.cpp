#include "inverters/ssmc.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>

#include <gtest/gtest.h>

namespace mg::inv {
namespace {

constexpr double kPi = std::numbers::pi;

// Drives the compensator with a chosen previous-sample s (the state is a plain struct) and
// returns the complex gain from s_prev to s_err at frequency f (steady state, whole cycles).
std::complex<double> compensatorGain(const SsmcCoeffs& c, double t_di, double f_Hz, double amp) {
  SsmcState st;
  const int per_cycle = static_cast<int>(std::llround(1.0 / (f_Hz * t_di)));
  // The band-pass's slow pole is (2 - sqrt3) w0 = 84 1/s: 0.2 s of settling is 17 time constants.
  const int settle = per_cycle * static_cast<int>(std::max(2.0, std::ceil(0.2 * f_Hz)));
  const int measure = 2 * per_cycle;
  std::complex<double> acc_in = 0.0, acc_out = 0.0;
  const PhaseSample x;  // all zero: s = s_err
  for (int n = 0; n < settle + measure; ++n) {
    const double w_t = 2 * kPi * f_Hz * n * t_di;
    st.s_prev_V_per_s = amp * std::sin(w_t);
    const SsmcOutput o = step(c, st, x);
    if (n >= settle) {
      const std::complex<double> rot = std::exp(std::complex<double>(0.0, -w_t));
      acc_in += amp * std::sin(w_t) * rot;
      acc_out += o.s_err_V_per_s * rot;
    }
  }
  return acc_out / acc_in;
}

TEST(Ssmc, WithoutHistoryItIsTheConventionalSmc) {
  const SsmcCoeffs c = makeSsmcCoeffs(SmcParams{}, SsmcParams{}, FilterParams{}, 10e-6);
  PhaseSample x;
  x.u_o_V = 10.0;
  x.i_f_A = 3.0;
  x.du_d_V_per_s = 500.0;
  SsmcState st;
  SmcState st_smc;
  const SsmcOutput o = step(c, st, x);
  const SmcOutput r = step(c.smc, st_smc, x);
  EXPECT_EQ(o.s_err_V_per_s, 0.0);
  EXPECT_EQ(o.smc.s_V_per_s, r.s_V_per_s);
  EXPECT_EQ(o.smc.t, r.t);
  EXPECT_EQ(st.s_prev_V_per_s, o.smc.s_V_per_s);  // fed to the band-pass at the next sample
}

// The band-pass (Tustin, pre-warped at w0) passes the line frequency with gain 1 and phase 0, so
// 1 - H, the notch, is exact at w0; elsewhere it follows the analog H within 1 % up to 5 kHz
// (0.16 at 2 Hz, 0.04 at 5 kHz: the switching range is rejected). In the closed loop the
// one-sample delay of s_prev limits the notch to |1 - e^{-j w0 t_di}| = w0 t_di.
TEST(Ssmc, BandPassNotchAtTheLineFrequency) {
  for (double t_di : {10e-6, 2e-6}) {
    const SsmcCoeffs c = makeSsmcCoeffs(SmcParams{}, SsmcParams{}, FilterParams{}, t_di);
    const double w0 = 314.16, zeta = 2.0;
    const double big = 1e3;  // far inside sat (5 h = 1e5 V/s)
    const std::complex<double> h50 = compensatorGain(c, t_di, w0 / (2 * kPi), big);
    EXPECT_LT(std::abs(1.0 - h50), 1e-6) << t_di;
    for (double f : {2.0, 500.0, 5000.0}) {
      const std::complex<double> jw(0.0, 2 * kPi * f);
      const std::complex<double> analog =
          2 * zeta * w0 * jw / (jw * jw + 2 * zeta * w0 * jw + w0 * w0);
      const std::complex<double> g = compensatorGain(c, t_di, f, big);
      EXPECT_NEAR(std::abs(g), std::abs(analog), 0.01 * std::abs(analog)) << t_di << " " << f;
    }
  }
}

// sat() clips at sat_limit_h * h: for a sinusoid of amplitude A above the limit L the compensator
// sees its fundamental times the describing gain of the clip,
//     N(A) = (2/pi) (asin(L/A) + (L/A) sqrt(1 - (L/A)^2)),
// which is what limits the notch depth when s oscillates beyond the limit.
TEST(Ssmc, SaturationDescribingGain) {
  const double t_di = 10e-6, h = 20000.0;
  SsmcParams p;
  p.sat_limit_h = 2.0;
  const SsmcCoeffs c = makeSsmcCoeffs(SmcParams{}, p, FilterParams{}, t_di);
  for (double a_over_l : {1.5, 3.0, 10.0}) {
    const double l = 2.0 * h, a = a_over_l * l;
    const double r = l / a;
    const double n = 2.0 / kPi * (std::asin(r) + r * std::sqrt(1.0 - r * r));
    const std::complex<double> g = compensatorGain(c, t_di, 50.0, a);
    EXPECT_NEAR(std::abs(g), n, 0.01 * n) << a_over_l;
  }
}

}  // namespace
}  // namespace mg::inv
