#include "core/filters.h"

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <cstdint>
#include <limits>
#include <random>
#include <string>

#include "core/error.h"

namespace mg {
namespace {

constexpr double kPi = 3.141592653589793;
constexpr double kEps = std::numeric_limits<double>::epsilon();
using Complex = std::complex<double>;

// Continuous band-pass H(p) = 2 zeta w0 p / (p^2 + 2 zeta w0 p + w0^2) at p = j w.
Complex bandPassAnalog(double w0, double zeta, double w) {
  const Complex p(0.0, w);
  return 2.0 * zeta * w0 * p / (p * p + 2.0 * zeta * w0 * p + w0 * w0);
}

// Largest pole magnitude of 1 + a1 z^-1 + a2 z^-2 (the slowest transient decays as rho^n).
double poleRadius(const BiquadCoeffs& c) {
  const Complex disc = std::sqrt(Complex(c.a1 * c.a1 - 4.0 * c.a2, 0.0));
  return std::max(std::abs((-c.a1 + disc) / 2.0), std::abs((-c.a1 - disc) / 2.0));
}

// Steady-state complex gain G (y = |G| sin(w t + arg G) for x = sin(w t)) of a filter run on
// x[n] = sin(w n Ts): run `settle` samples, then correlate y with sin and cos over `window`
// samples, a whole number of periods, where the two are exactly orthogonal.
template <class Coeffs, class State>
Complex steadyStateGain(const Coeffs& c, double w, double ts, std::int64_t settle,
                        std::int64_t window) {
  State s;
  double in_phase = 0.0, quadrature = 0.0;
  for (std::int64_t n = 0; n < settle + window; ++n) {
    const double th = w * ts * static_cast<double>(n);
    const double y = step(c, s, std::sin(th));
    if (n >= settle) {
      in_phase += y * std::sin(th);
      quadrature += y * std::cos(th);
    }
  }
  return Complex(in_phase, quadrature) * (2.0 / static_cast<double>(window));
}

// Samples to wait until a transient rho^n has fallen below 1e-13.
std::int64_t settleSamples(double rho) {
  return static_cast<std::int64_t>(std::ceil(std::log(1e-13) / std::log(rho)));
}

// ---- LowPass1 -------------------------------------------------------------------------------

// The closed form of the Tustin recursion y[n] = b0 (x[n] + x[n-1]) - a1 y[n-1] for a unit step
// from rest: y[n] = 1 - a/(1 + a) r^n, a = 2 tau/Ts, r = (a - 1)/(a + 1).
// Rounding: each step adds at most a few eps, amplified by sum r^k = 1/(1 - r) = (a + 1)/2
// (= 100.5 here), so the recursion stays within ~1e-13 of the closed form; 1e-12 is the bound.
TEST(LowPass1, StepResponseMatchesClosedFormOfTustinRecursion) {
  const double tau = 1e-3, ts = 1e-5;
  const LowPass1Coeffs c = makeCoeffs(LowPass1Params{tau, false}, ts);
  const double a = 2.0 * tau / ts, r = (a - 1.0) / (a + 1.0);
  LowPass1State s;
  for (int n = 0; n < 2000; ++n) {
    const double y = step(c, s, 1.0);
    ASSERT_NEAR(y, 1.0 - a / (1.0 + a) * std::pow(r, n), 1e-12) << "n = " << n;
  }
}

// Same recursion written in direct form I from the analytic coefficients, for an arbitrary
// input: the DF2T realisation must reproduce it to rounding (bound as above).
TEST(LowPass1, MatchesDirectFormOneForArbitraryInput) {
  const double tau = 2e-4, ts = 1e-5;
  const LowPass1Coeffs c = makeCoeffs(LowPass1Params{tau, false}, ts);
  const double a = 2.0 * tau / ts, b0 = 1.0 / (1.0 + a), a1 = (1.0 - a) / (1.0 + a);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> dist(-1.0, 1.0);
  LowPass1State s;
  double x_prev = 0.0, y_prev = 0.0;
  for (int n = 0; n < 5000; ++n) {
    const double x = dist(rng);
    const double y_ref = b0 * (x + x_prev) - a1 * y_prev;
    const double y = step(c, s, x);
    ASSERT_NEAR(y, y_ref, 1e-12) << "n = " << n;
    x_prev = x;
    y_prev = y_ref;
  }
}

// Against the continuous step response. The trapezoidal rule sees the samples x[-1] = 0,
// x[0] = 1 and integrates the input over [-Ts, 0] as Ts/2: exactly what a step at t = -Ts/2
// gives, so the reference is 1 - exp(-t'/tau) with t' = n Ts + Ts/2 measured from that step.
// With h = Ts/tau: y[n] = 1 - c r^n, c = 1/(1 + h/2) = exp(-h/2) + h^2/8 + O(h^3), and
// r = exp(-h (1 + delta)), delta = h^2/12 + O(h^4) (the Tustin phase error), so
//   |y[n] - y(t')| <= |c - exp(-h/2)| + max_n e^{-nh} (1 - e^{-nh delta}) <= h^2/8 + h^2/(12 e)
// to leading order (the O(h^3) term of c lowers the error). The test also checks the order:
// halving Ts must divide the error by about 4 (it would be 2 for a first-order error).
TEST(LowPass1, StepResponseIsWithinSecondOrderBoundOfContinuous) {
  const double tau = 1e-3;
  double err[2] = {0.0, 0.0};
  const double hs[2] = {0.1, 0.05};
  for (int k = 0; k < 2; ++k) {
    const double h = hs[k], ts = h * tau;
    const LowPass1Coeffs c = makeCoeffs(LowPass1Params{tau, false}, ts);
    LowPass1State s;
    for (int n = 0; n < static_cast<int>(20.0 / h); ++n) {
      const double y = step(c, s, 1.0);
      const double t_from_step = (n + 0.5) * ts;
      err[k] = std::max(err[k], std::abs(y - (1.0 - std::exp(-t_from_step / tau))));
    }
    const double bound = h * h / 8.0 + h * h / (12.0 * std::exp(1.0));
    EXPECT_LE(err[k], bound) << "h = " << h;
    EXPECT_GE(err[k], 0.5 * bound) << "h = " << h << ": the bound should be tight";
  }
  EXPECT_NEAR(err[1] / err[0], 0.25, 0.03);
}

// Pre-warped at 1/tau: gain exactly 1/sqrt(2) and phase exactly -pi/4 at the cutoff, even at a
// coarse Ts. Transient < 1e-13 after settling, rounding of the 100-sample correlation ~1e-14,
// so 1e-9 has a wide margin. Unwarped, the response at wc is the analog one at the warped
// (2/Ts) tan(wc Ts/2), about (wc Ts)^2/12 = 3.3e-4 higher, so the phase misses -pi/4 by ~1.6e-4.
TEST(LowPass1, PrewarpedGainAtCutoffIsExact) {
  const double fc = 100.0, ts = 1e-4;
  const double wc = 2.0 * kPi * fc;
  const LowPass1Params p = lowPass1FromCutoff(fc, true);
  EXPECT_DOUBLE_EQ(p.tau_s, 1.0 / wc);
  const LowPass1Coeffs c = makeCoeffs(p, ts);
  const std::int64_t settle = settleSamples(std::abs(c.a1));
  const Complex g = steadyStateGain<LowPass1Coeffs, LowPass1State>(c, wc, ts, settle, 100);
  EXPECT_NEAR(std::abs(g), 1.0 / std::sqrt(2.0), 1e-9);
  EXPECT_NEAR(std::arg(g), -kPi / 4.0, 1e-9);

  const LowPass1Coeffs c_plain = makeCoeffs(lowPass1FromCutoff(fc, false), ts);
  const Complex g_plain =
      steadyStateGain<LowPass1Coeffs, LowPass1State>(c_plain, wc, ts, settle, 100);
  const double w_warped = 2.0 / ts * std::tan(wc * ts / 2.0);
  EXPECT_NEAR(std::abs(g_plain - 1.0 / Complex(1.0, w_warped / wc)), 0.0, 1e-9);
  EXPECT_GT(std::abs(std::arg(g_plain) + kPi / 4.0), 1e-4);
}

TEST(LowPass1, SteadyStateInitHoldsTheOutput) {
  const LowPass1Coeffs c = makeCoeffs(LowPass1Params{1e-3, false}, 1e-5);
  LowPass1State s;
  initSteadyState(c, s, 230.0);
  for (int n = 0; n < 1000; ++n) ASSERT_NEAR(step(c, s, 230.0), 230.0, 8.0 * kEps * 230.0);
}

TEST(LowPass1, InvalidParametersAreAllReported) {
  try {
    makeCoeffs(LowPass1Params{0.0, false}, -1.0);
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    ASSERT_EQ(e.problems().size(), 2u);
    EXPECT_EQ(e.problems()[0],
              "LowPass1 sample time Ts [s] = -1 is invalid: must be finite and > 0");
    EXPECT_EQ(e.problems()[1], "LowPass1Params.tau_s [s] = 0 is invalid: must be finite and > 0");
  }
}

// ---- BandPass2 ------------------------------------------------------------------------------

// Pre-warped at w0 the Tustin map is exact there: gain 1, phase 0, whatever Ts (here 20, 200
// and 2000 samples per period). Error budget: transient < 1e-13 after settleSamples (the
// partial-fraction weights of the two real poles are O(1) for zeta = 2), correlation rounding
// ~ window * eps < 1e-12, and the rounding of the direct-form coefficients, which moves the
// response by ~ eps / (w0 Ts)^2: 1e-11 at Ts = 10 us (measured), the largest term; all < 1e-9.
TEST(BandPass2, CentreGainIsOneAndPhaseZeroWithPrewarp) {
  const double w0 = 2.0 * kPi * 50.0;
  for (const double ts : {1e-3, 1e-4, 1e-5}) {
    const BiquadCoeffs c = makeCoeffs(BandPass2Params{w0, 2.0, true}, ts);
    const auto window = static_cast<std::int64_t>(std::llround(2.0 * kPi / (w0 * ts)));
    const Complex g =
        steadyStateGain<BiquadCoeffs, BiquadState>(c, w0, ts, settleSamples(poleRadius(c)), window);
    EXPECT_NEAR(std::abs(g), 1.0, 1e-9) << "Ts = " << ts;
    EXPECT_NEAR(std::arg(g), 0.0, 1e-9) << "Ts = " << ts;
  }
}

// Without pre-warping the digital filter at w equals the analog one at the warped frequency
// (2/Ts) tan(w Ts/2): at Ts = 1 ms the centre moves by 0.8 %, a phase of about -4e-3 rad at w0.
TEST(BandPass2, WithoutPrewarpCentreIsAtWarpedFrequency) {
  const double w0 = 2.0 * kPi * 50.0, zeta = 2.0, ts = 1e-3;
  const BiquadCoeffs c = makeCoeffs(BandPass2Params{w0, zeta, false}, ts);
  const Complex g =
      steadyStateGain<BiquadCoeffs, BiquadState>(c, w0, ts, settleSamples(poleRadius(c)), 20);
  const Complex expected = bandPassAnalog(w0, zeta, 2.0 / ts * std::tan(w0 * ts / 2.0));
  EXPECT_NEAR(std::abs(g - expected), 0.0, 1e-9);
  EXPECT_GT(std::abs(std::arg(g)), 3e-3);
}

// At w0/10 and 10 w0 (Ts = 0.1 ms, pre-warped): the measured response must be the analog H at
// Omega = K tan(w Ts/2), K = w0/tan(w0 Ts/2) (exact Tustin mapping, to 1e-9 as above). Against
// the analog H at w itself, the error comes from the warping only: for the band-pass
//   |d ln|H| / d ln w| = Q^2 v sqrt(v^2 + 4) / (1 + Q^2 v^2) <= 1,  Q = 1/(2 zeta), v = u - 1/u,
// whenever zeta >= 1/sqrt(2) (since sqrt(v^2 + 4) <= |v| + 2/|v|), so
//   |ln|H_d(w)| - ln|H(j w)|| <= |ln(Omega / w)| ~ |(w^2 - w0^2) Ts^2 / 12|.
// The slope there is about 0.88, so the error must also exceed half the bound.
TEST(BandPass2, GainADecadeAwayMatchesAnalogWithinWarping) {
  const double w0 = 2.0 * kPi * 50.0, zeta = 2.0, ts = 1e-4;
  const BiquadCoeffs c = makeCoeffs(BandPass2Params{w0, zeta, true}, ts);
  const double k = w0 / std::tan(w0 * ts / 2.0);
  const std::int64_t settle = settleSamples(poleRadius(c));
  for (const double w : {w0 / 10.0, 10.0 * w0}) {
    const auto window = static_cast<std::int64_t>(std::llround(2.0 * kPi / (w * ts)));
    const Complex g = steadyStateGain<BiquadCoeffs, BiquadState>(c, w, ts, settle, window);
    const double omega = k * std::tan(w * ts / 2.0);
    EXPECT_NEAR(std::abs(g - bandPassAnalog(w0, zeta, omega)), 0.0, 1e-9) << "w = " << w;

    const double log_gain_error =
        std::abs(std::log(std::abs(g) / std::abs(bandPassAnalog(w0, zeta, w))));
    const double bound = std::abs(std::log(omega / w));
    EXPECT_LE(log_gain_error, bound + 1e-9) << "w = " << w;
    EXPECT_GE(log_gain_error, 0.5 * bound) << "w = " << w;
  }
  // Sanity of the analog reference itself: |H| = 2 zeta u / sqrt((1 - u^2)^2 + (2 zeta u)^2).
  EXPECT_NEAR(std::abs(bandPassAnalog(w0, zeta, 10.0 * w0)), 40.0 / std::sqrt(99.0 * 99.0 + 1600.0),
              1e-15);
}

// Zero DC gain: b0 + b1 + b2 = 0 exactly, so the impulse response sums to 0 (to rounding of the
// ~1e4 terms, each < b0) and the step response decays to 0. The step response's sum is
// G(z = 1) = zeta K / w0, i.e. Ts sum g[n] = (2 zeta / w0) (w0 Ts/2) / tan(w0 Ts/2)
// pre-warped and exactly 2 zeta / w0 (the analog integral of the step response) without.
TEST(BandPass2, ImpulseSumsToZeroAndStepResponseDecaysToZero) {
  const double w0 = 2.0 * kPi * 50.0, zeta = 2.0, ts = 1e-4;
  for (const bool prewarp : {true, false}) {
    const BiquadCoeffs c = makeCoeffs(BandPass2Params{w0, zeta, prewarp}, ts);
    EXPECT_EQ(c.b0 + c.b1 + c.b2, 0.0);
    const std::int64_t n_end = 2 * settleSamples(poleRadius(c));
    BiquadState impulse, unit_step;
    double impulse_sum = 0.0, step_sum = 0.0, step_last = 0.0;
    for (std::int64_t n = 0; n < n_end; ++n) {
      impulse_sum += step(c, impulse, n == 0 ? 1.0 : 0.0);
      step_last = step(c, unit_step, 1.0);
      step_sum += step_last;
    }
    EXPECT_NEAR(impulse_sum, 0.0, 1e-12) << "prewarp " << prewarp;
    EXPECT_NEAR(step_last, 0.0, 1e-12) << "prewarp " << prewarp;
    const double x = w0 * ts / 2.0;
    const double expected = 2.0 * zeta / w0 * (prewarp ? x / std::tan(x) : 1.0);
    EXPECT_NEAR(ts * step_sum, expected, 1e-9 * expected) << "prewarp " << prewarp;
  }
}

TEST(BandPass2, SteadyStateInitGivesZeroOutputForConstantInput) {
  const BiquadCoeffs c = makeCoeffs(BandPass2Params{}, 1e-5);
  BiquadState s;
  initSteadyState(c, s, 5000.0);
  for (int n = 0; n < 1000; ++n) ASSERT_EQ(step(c, s, 5000.0), 0.0);
}

TEST(BandPass2, CentreAboveNyquistIsRejected) {
  try {
    makeCoeffs(BandPass2Params{4000.0, 2.0, true}, 1e-3);
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "BandPass2Params.w0_rad_s = 4000 is invalid: must be below Nyquist pi/Ts = "
              "3141.592653589793 rad/s");
  }
}

// ---- Pi -------------------------------------------------------------------------------------

// Forward-Euler integral of a held error: u[n] = kp + ki n Ts for a unit step. Rounding: one
// addition per step, each off by at most eps |I| / 2 <= 2.8e-15, over 1e4 steps < 3e-11.
TEST(Pi, StepResponseIsKpPlusKiT) {
  const double kp = 2.0, ki = 50.0, ts = 1e-4;
  const PiCoeffs c = makeCoeffs(PiParams{kp, ki}, ts);
  PiState s;
  for (int n = 0; n < 10000; ++n) {
    ASSERT_NEAR(step(c, s, 1.0), kp + ki * n * ts, 1e-10) << "n = " << n;
  }
}

// Saturate for a long time (a PI without anti-windup would reach I = 45, 44 times the limit),
// then reverse the error: the output must leave the limit on that very sample, at
// kp e + I_frozen with I_frozen the integral at the onset of saturation, and then ramp down at
// ki Ts e per sample. I_frozen: u_free[n] = 0.45 + 0.045 n exceeds 1 first at n = 13, so 13
// increments were taken: I_frozen = 13 * 0.045 = 0.585 (rounding of 13 additions < 1e-15).
TEST(Pi, AntiWindupLeavesTheLimitAsSoonAsTheErrorChangesSign) {
  const double kp = 1.0, ki = 100.0, ts = 1e-3, limit = 1.0;
  for (const double sign : {1.0, -1.0}) {
    const PiCoeffs c = makeCoeffs(PiParams{kp, ki, -limit, limit}, ts);
    PiState s;
    for (int n = 0; n < 1000; ++n) {
      const double u = step(c, s, sign * 0.45);
      if (n >= 13) {
        ASSERT_EQ(u, sign * limit) << "n = " << n;
      }
    }
    const double i_frozen = 13 * ki * ts * 0.45;
    EXPECT_NEAR(s.integral, sign * i_frozen, 1e-12);
    const double e_back = -sign * 0.01;
    for (int m = 0; m < 10; ++m) {
      const double u = step(c, s, e_back);
      EXPECT_NEAR(u, kp * e_back + sign * i_frozen + m * ki * ts * e_back, 1e-12) << "m = " << m;
      EXPECT_LT(std::abs(u), limit - 0.4) << "m = " << m;
    }
  }
}

TEST(Pi, SteadyStateInitIsBumpless) {
  const PiCoeffs c = makeCoeffs(PiParams{0.5, 20.0, -1.0, 1.0}, 1e-4);
  PiState s;
  initSteadyState(c, s, 0.3);
  EXPECT_EQ(step(c, s, 0.0), 0.3);
  initSteadyState(c, s, 7.0);
  EXPECT_EQ(step(c, s, 0.0), 1.0);
}

TEST(Pi, InvertedLimitsAreRejected) {
  try {
    makeCoeffs(PiParams{1.0, 1.0, 2.0, 1.0}, 1e-4);
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "PiParams.u_min = 2 is invalid: must be <= PiParams.u_max = 1");
  }
}

}  // namespace
}  // namespace mg
