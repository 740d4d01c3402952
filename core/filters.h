// Discrete filters and a PI controller for controllers sampled at a fixed period Ts [s].
//
// Each filter is three plain structs and free functions overloaded on them:
//   Params (user-facing, units in comments) --makeCoeffs(params, ts_s)--> Coeffs (computed once),
//   State (the only thing that changes), step(coeffs, state, x) -> y (the difference equation
//   only: no allocation, no transcendental functions, no branches on parameters).
//
// Tustin (bilinear) substitution, optionally pre-warped at a frequency wp [rad/s]:
//   p = K (1 - z^-1) / (1 + z^-1),  K = 2/Ts  or  K = wp / tan(wp Ts / 2).
// It maps the analog frequency axis onto the digital one exactly, with H_d(e^{j w Ts}) =
// H(j K tan(w Ts / 2)); pre-warping makes the two agree exactly at w = wp.
//
// LowPass1:  H(p) = 1 / (1 + p tau)
//   y[n] = b0 (x[n] + x[n-1]) - a1 y[n-1],  b0 = 1/(1 + K tau),  a1 = (1 - K tau)/(1 + K tau)
//   (with K = 2/Ts this is the trapezoidal rule applied to tau dy/dt = x - y).
// BandPass2: H(p) = 2 zeta w0 p / (p^2 + 2 zeta w0 p + w0^2)   (centre gain 1, zero DC gain)
//   b0 = 2 zeta w0 K / D, b1 = 0, b2 = -b0, a1 = 2 (w0^2 - K^2) / D,
//   a2 = (K^2 - 2 zeta w0 K + w0^2) / D,  D = K^2 + 2 zeta w0 K + w0^2.
// Biquad, direct form II transposed (the realisation of BandPass2):
//   y = b0 x + s1;  s1 <- b1 x - a1 y + s2;  s2 <- b2 x - a2 y.
// Pi: u[n] = clamp(kp e[n] + I[n], u_min, u_max),  I[n+1] = I[n] + ki Ts e[n]
//   Forward-Euler integral: exact for an error held constant over each sample (what a sampled
//   controller sees), so a step e = 1 gives u[n] = kp + ki n Ts exactly, and it needs no e[n-1].
//   Anti-windup by conditional integration (clamping): the integrator does not move while the
//   unclamped output is beyond a limit and the increment would push it further out, and I itself
//   stays within [u_min, u_max]. So the output leaves the limit on the first sample at which the
//   error changes sign (kp > 0), with no wound-up integral to unwind.
//
// Units: x and y in any unit (y in the unit of x for the filters); kp in [out/in], ki in
// [out/(in s)].
#pragma once

#include <algorithm>
#include <limits>

namespace mg {

// ---- LowPass1 -------------------------------------------------------------------------------

struct LowPass1Params {
  double tau_s = 1e-3;   // [s] time constant, > 0; cutoff 1/(2 pi tau) [Hz]
  bool prewarp = false;  // [-] true: exact -3 dB gain at 1/tau; false: trapezoidal rule (K = 2/Ts)
};

// The time constant of a first-order low-pass with cutoff (-3 dB) frequency `cutoff_Hz`.
inline LowPass1Params lowPass1FromCutoff(double cutoff_Hz, bool prewarp = false) {
  constexpr double kTwoPi = 6.283185307179586;
  return LowPass1Params{1.0 / (kTwoPi * cutoff_Hz), prewarp};
}

struct LowPass1Coeffs {  // from makeCoeffs; the defaults are a filter that outputs 0
  double b0 = 0.0;       // [-] also b1 (= b0)
  double a1 = 0.0;       // [-]
};

struct LowPass1State {
  double s = 0.0;  // DF2T state: b0 x[n-1] - a1 y[n-1]
};

// Throws InputError if tau_s <= 0, ts_s <= 0, or (prewarp) 1/tau is at or above Nyquist.
LowPass1Coeffs makeCoeffs(const LowPass1Params& p, double ts_s);

inline double step(const LowPass1Coeffs& c, LowPass1State& s, double x) {
  const double y = c.b0 * x + s.s;
  s.s = c.b0 * x - c.a1 * y;
  return y;
}

// State of a filter that has seen the constant input x0 forever (output x0).
inline void initSteadyState(const LowPass1Coeffs& c, LowPass1State& s, double x0) {
  s.s = x0 - c.b0 * x0;
}

// ---- Biquad / BandPass2 ---------------------------------------------------------------------

struct BiquadCoeffs {                   // the defaults pass the input through
  double b0 = 1.0, b1 = 0.0, b2 = 0.0;  // [-] numerator of H(z), z^0 z^-1 z^-2
  double a1 = 0.0, a2 = 0.0;            // [-] denominator 1 + a1 z^-1 + a2 z^-2
};

struct BiquadState {
  double s1 = 0.0;
  double s2 = 0.0;
};

inline double step(const BiquadCoeffs& c, BiquadState& s, double x) {
  const double y = c.b0 * x + s.s1;
  s.s1 = c.b1 * x - c.a1 * y + s.s2;
  s.s2 = c.b2 * x - c.a2 * y;
  return y;
}

// State after the constant input x0 forever: output (b0 + b1 + b2)/(1 + a1 + a2) x0.
inline void initSteadyState(const BiquadCoeffs& c, BiquadState& s, double x0) {
  const double y0 = (c.b0 + c.b1 + c.b2) / (1.0 + c.a1 + c.a2) * x0;
  s.s1 = y0 - c.b0 * x0;
  s.s2 = c.b2 * x0 - c.a2 * y0;
}

struct BandPass2Params {
  double w0_rad_s = 314.1592653589793;  // [rad/s] centre frequency (default 2 pi 50 Hz), > 0
  double zeta = 2.0;                    // [-] damping; bandwidth 2 zeta w0 [rad/s], > 0
  bool prewarp = true;  // [-] true: gain exactly 1 and phase 0 at w0; false: K = 2/Ts
};

using BandPass2Coeffs = BiquadCoeffs;
using BandPass2State = BiquadState;

// Throws InputError if w0 <= 0, zeta <= 0, ts_s <= 0 or w0 at or above Nyquist (pi/Ts).
BiquadCoeffs makeCoeffs(const BandPass2Params& p, double ts_s);

// ---- Pi -------------------------------------------------------------------------------------

struct PiParams {
  double kp = 0.0;                                          // [out/in] proportional gain
  double ki = 0.0;                                          // [out/(in s)] integral gain
  double u_min = -std::numeric_limits<double>::infinity();  // [out] lower output limit
  double u_max = std::numeric_limits<double>::infinity();   // [out] upper output limit
};

struct PiCoeffs {
  double kp = 0.0;                                          // [out/in]
  double ki_ts = 0.0;                                       // [out/in] ki * Ts
  double u_min = -std::numeric_limits<double>::infinity();  // [out]
  double u_max = std::numeric_limits<double>::infinity();   // [out]
};

struct PiState {
  double integral = 0.0;  // [out] I[n], kept within [u_min, u_max]
};

// Throws InputError if ts_s <= 0, a gain is not finite, or u_min > u_max.
PiCoeffs makeCoeffs(const PiParams& p, double ts_s);

inline double step(const PiCoeffs& c, PiState& s, double e) {
  const double u_free = c.kp * e + s.integral;
  const double di = c.ki_ts * e;
  const bool hold = (u_free > c.u_max && di > 0.0) || (u_free < c.u_min && di < 0.0);
  if (!hold) s.integral = std::clamp(s.integral + di, c.u_min, c.u_max);
  return std::clamp(u_free, c.u_min, c.u_max);
}

// Bumpless start: output u0 (clamped to the limits) for zero error.
inline void initSteadyState(const PiCoeffs& c, PiState& s, double u0) {
  s.integral = std::clamp(u0, c.u_min, c.u_max);
}

}  // namespace mg
