// Three-phase voltage reference with analytic derivatives (no numerical differentiation):
//     theta(t) = theta_ref + w (t - t_ref)              (continuous across frequency changes)
//     u_d,k = A sin(theta + phi - k 2 pi/3),  A = sqrt2 V_rms,  k = 0, 1, 2 for a, b, c
//     du_d,k/dt = A w cos(theta + phi - k 2 pi/3),      d2u_d,k/dt2 = -w^2 u_d,k
// Magnitude, frequency and phase are held between changes, so the derivatives are exact
// between events; a change is a step of the reference (what the paper's Case 2 applies).
#pragma once

#include <cmath>

#include <Eigen/Core>

namespace mg::inv {

struct ReferenceState {
  double amplitude_V = 0.0;    // [V] peak, sqrt2 V_rms
  double omega_rad_s = 0.0;    // [rad/s]
  double phase_rad = 0.0;      // [rad]
  double theta_ref_rad = 0.0;  // [rad] theta at t_ref
  double t_ref_s = 0.0;        // [s]
};

struct ReferenceSample {
  Eigen::Vector3d u_V, du_V_per_s, d2u_V_per_s2;
  double sin_angle = 0.0, cos_angle = 1.0;  // of theta + phi, phase a
};

inline ReferenceState makeReference(double v_rms_V, double f_Hz, double phase_rad) {
  constexpr double kTwoPi = 6.283185307179586;
  ReferenceState r;
  r.amplitude_V = std::sqrt(2.0) * v_rms_V;
  r.omega_rad_s = kTwoPi * f_Hz;
  r.phase_rad = phase_rad;
  return r;
}

inline double angle(const ReferenceState& r, double t_s) {
  return r.theta_ref_rad + r.omega_rad_s * (t_s - r.t_ref_s) + r.phase_rad;
}

// New frequency from t_s on, theta continuous. theta_ref is wrapped to [0, 2 pi) so the angle
// keeps full precision however long the run.
inline void setFrequency(ReferenceState& r, double omega_rad_s, double t_s) {
  constexpr double kTwoPi = 6.283185307179586;
  r.theta_ref_rad = std::fmod(r.theta_ref_rad + r.omega_rad_s * (t_s - r.t_ref_s), kTwoPi);
  r.t_ref_s = t_s;
  r.omega_rad_s = omega_rad_s;
}

// The sample at the angle theta + phi whose sine and cosine are sn, cs (phases b and c by
// rotation: cos 2pi/3 = -1/2, sin 2pi/3 = sqrt3/2).
inline ReferenceSample fromSinCos(const ReferenceState& r, double sn, double cs) {
  constexpr double kHalfSqrt3 = 0.8660254037844386;
  ReferenceSample out;
  out.sin_angle = sn;
  out.cos_angle = cs;
  const Eigen::Vector3d s(sn, -0.5 * sn - kHalfSqrt3 * cs, -0.5 * sn + kHalfSqrt3 * cs);
  const Eigen::Vector3d c(cs, -0.5 * cs + kHalfSqrt3 * sn, -0.5 * cs - kHalfSqrt3 * sn);
  const double a = r.amplitude_V, w = r.omega_rad_s;
  out.u_V = a * s;
  out.du_V_per_s = (a * w) * c;
  out.d2u_V_per_s2 = (-w * w) * out.u_V;
  return out;
}

// One sin/cos per call.
inline ReferenceSample evaluate(const ReferenceState& r, double t_s) {
  const double th = angle(r, t_s);
  return fromSinCos(r, std::sin(th), std::cos(th));
}

}  // namespace mg::inv
