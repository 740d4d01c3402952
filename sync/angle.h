// Angles of rotating references and the three-phase frames they define.
//
// Convention (the network's sources, network/network.h, and the inverter reference,
// inverters/inverter.h): phase a of a positive-sequence set with angle theta is
//     u_a = U sin(theta),  u_b = U sin(theta - 2 pi/3),  u_c = U sin(theta + 2 pi/3).
// Clarke, amplitude invariant:  u_alpha = (2 u_a - u_b - u_c)/3,  u_beta = (u_b - u_c)/sqrt3,
//     so that for the set above u_alpha = U sin(theta), u_beta = -U cos(theta).
// Park at an angle phi (sine convention):
//     u_d = u_alpha sin(phi) - u_beta cos(phi) = U cos(theta - phi)
//     u_q = u_alpha cos(phi) + u_beta sin(phi) = U sin(theta - phi)
// so u_q = 0, u_d = U when phi tracks theta.
//
// PhaseAccumulator: the integral of a frequency, theta[n+1] = theta[n] + d[n] (d = w Ts), kept
// in [-pi, pi) as an unevaluated double-double sum hi + lo. Each increment is added with an
// error-free transformation (TwoSum) and wrapping subtracts 2 pi as a double-double constant,
// so no rounding accumulates: after any number of steps hi equals (sum_k d_k) mod 2 pi to
// within about one ulp of hi (2 pi ~ 6.28 has an ulp of 8.9e-16 rad), however long the run.
// A plain double accumulator instead drifts by up to ~1e-16 rad per step (1e-9 rad per 10^7
// outer-loop samples, a quarter of an hour at 10 kHz). The increments d themselves are doubles:
// computing d = w Ts rounds once, a relative 1.1e-16 of the angle travelled (1.2e-10 rad after
// an hour at 50 Hz), which is far below anything physical and is not compensated.
#pragma once

#include <cmath>

namespace mg::sync {

inline constexpr double kPi = 3.141592653589793;
inline constexpr double kTwoPi = 6.283185307179586;         // nearest double to 2 pi
inline constexpr double kTwoPiLo = 2.4492935982947064e-16;  // 2 pi - kTwoPi
inline constexpr double kSqrt2 = 1.4142135623730951;
inline constexpr double kSqrt3 = 1.7320508075688772;

// x - 2 pi round(x / 2 pi), in [-pi, pi] (for angle differences; |x| below about 1e15).
inline double wrapToPi(double x) {
  const double k = std::nearbyint(x / kTwoPi);
  return std::fma(-k, kTwoPiLo, std::fma(-k, kTwoPi, x));
}

struct PhaseAccumulator {
  double hi = 0.0;  // [rad] in [-pi, pi); the angle, rounded
  double lo = 0.0;  // [rad] what hi leaves out, |lo| <= ulp(hi)/2
};

namespace detail {
// a + b = s + e exactly (Knuth's TwoSum, no ordering assumption).
inline void twoSum(double a, double b, double& s, double& e) {
  s = a + b;
  const double bb = s - a;
  e = (a - (s - bb)) + (b - bb);
}
inline void renormalise(PhaseAccumulator& a, double s, double e) {
  a.hi = s + e;
  a.lo = e - (a.hi - s);
}
}  // namespace detail

// The accumulator holding the angle theta (wrapped).
inline PhaseAccumulator makePhase(double theta_rad) {
  const double k = std::nearbyint(theta_rad / kTwoPi);
  PhaseAccumulator a;
  double s, e;
  detail::twoSum(std::fma(-k, kTwoPi, theta_rad), -k * kTwoPiLo, s, e);
  detail::renormalise(a, s, e);
  if (a.hi >= kPi) {
    detail::twoSum(a.hi - kTwoPi, a.lo - kTwoPiLo, s, e);
    detail::renormalise(a, s, e);
  } else if (a.hi < -kPi) {
    detail::twoSum(a.hi + kTwoPi, a.lo + kTwoPiLo, s, e);
    detail::renormalise(a, s, e);
  }
  return a;
}

// theta <- wrap(theta + d), |d| < pi (one sample of any physical frequency).
inline void advance(PhaseAccumulator& a, double d_rad) {
  double s, e;
  detail::twoSum(a.hi, d_rad, s, e);
  detail::renormalise(a, s, a.lo + e);
  if (a.hi >= kPi) {
    // hi in [pi, 2 pi): hi - kTwoPi is exact (Sterbenz).
    detail::twoSum(a.hi - kTwoPi, a.lo - kTwoPiLo, s, e);
    detail::renormalise(a, s, e);
  } else if (a.hi < -kPi) {
    detail::twoSum(a.hi + kTwoPi, a.lo + kTwoPiLo, s, e);
    detail::renormalise(a, s, e);
  }
}

// The rotating angle of a controller: theta at the last sample and the frequency held since.
// Every outer-loop controller advances it first at a sample, theta[n] = theta[n-1] + w[n-1] Ts,
// then computes w[n] from inputs that depend on theta[n] (for the swing equation this ordering
// is the symplectic Euler rule: no artificial damping or growth of an oscillation).
struct Rotor {
  PhaseAccumulator theta;  // [rad] in [-pi, pi), at the last sample
  double w_rad_s = 0.0;    // [rad/s] held since the last sample
  bool started = false;    // false: the next sample is the first; theta is its angle
};

// A rotor whose first sample has angle theta0 and which rotated at w0 before it.
inline Rotor rotorAt(double theta0_rad, double w0_rad_s) {
  return Rotor{makePhase(theta0_rad), w0_rad_s, false};
}
// A rotor that continues a reference whose last sample had angle theta and frequency w (a mode
// change without a phase jump: the next sample advances from it).
inline Rotor rotorContinuing(double theta_rad, double w_rad_s) {
  return Rotor{makePhase(theta_rad), w_rad_s, true};
}
// The angle at this sample: advances by the held frequency, except at the first sample.
inline double advanceRotor(Rotor& r, double ts_s) {
  if (r.started) advance(r.theta, r.w_rad_s * ts_s);
  r.started = true;
  return r.theta.hi;
}

struct AlphaBeta {
  double alpha = 0.0;
  double beta = 0.0;
};

struct Dq {
  double d = 0.0;
  double q = 0.0;
};

inline AlphaBeta clarke(double a, double b, double c) {
  return {(2.0 * a - b - c) / 3.0, (b - c) / kSqrt3};
}

// Park at angle phi given its sine and cosine (callers reuse them for several quantities).
inline Dq park(const AlphaBeta& x, double sin_phi, double cos_phi) {
  return {x.alpha * sin_phi - x.beta * cos_phi, x.alpha * cos_phi + x.beta * sin_phi};
}

}  // namespace mg::sync
