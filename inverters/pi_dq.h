// Textbook cascaded dq PI voltage and current loops with feed-forward and decoupling, one
// inverter (three phases together), sampled every t_di. Frame: the reference angle theta, so the
// reference is u*_dq = (A, 0) with A the reference peak; amplitude-invariant Park transform
//     x_d = 2/3 sum_k x_k sin(theta_k),  x_q = 2/3 sum_k x_k cos(theta_k),  theta_k = theta - k
//     2pi/3 x_k = x_d sin(theta_k) + x_q cos(theta_k)
// Plant in dq (w the reference frequency):
//     L_f di_d/dt = v_d - u_d + w L_f i_q,   L_f di_q/dt = v_q - u_q - w L_f i_d
//     C_f du_d/dt = i_d - i_od + w C_f u_q,  C_f du_q/dt = i_q - i_oq - w C_f u_d
// Voltage loop:  i*_d = PI_v(A - u_d) + F i_od - w C_f u_q,   i*_q = PI_v(0 - u_q) + F i_oq + w C_f
// u_d
//                (F = feed_forward_gain, 1 by default; 0 without feed_forward)
//                |i*| clamped to i_peak (when set), the PI integrators held (anti-windup)
// Current loop:  v_d = PI_i(i*_d - i_d) + u_d - w L_f i_q,  v_q = PI_i(i*_q - i_q) + u_q + w L_f
// i_d Modulation:    m_k = v_k / v_dc_measured (sine-PWM). Design (Table I filter): the current
// loop is P-dominant with crossover w_ci = kp_i / L_f; with kp_i = 3.77 V/A it is 12.6 krad/s (2
// kHz, f_c / 12.5 for the default 25 kHz carrier; the regular-sampled loop's delay of 1.5 T_s, T_s
// = 1/(2 f_c) = 20 us, costs 22 deg of phase there); ki_i puts the PI zero a decade lower (200 Hz).
// Sampled every t_di instead (natural sampling) the loops also see the current ripple, and kp_i
// turns it into modulation noise. The voltage loop sees the closed current loop as about 1, so its
// crossover is kp_v / C_f = 2.5 krad/s (400 Hz, a fifth of the current loop's); ki_v puts its
// zero at 40 Hz. In the dq frame the 50 Hz reference is constant, so the integrators remove the
// steady-state error.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Core>

#include "core/filters.h"
#include "inverters/inverter.h"

namespace mg::inv {

struct PiDqCoeffs {
  PiCoeffs voltage, current;
  double l_f_H = 0.3e-3, c_f_F = 330e-6;
  bool feed_forward = true, decoupling = true;
  double feed_forward_gain = 1.0;  // F on the i_o feed-forward (PiLoopParams)
  double i_peak_A = 0.0;           // 0: no reference clamp
};

// The current loop's output is limited to +/- 2 v_dc_nominal per axis, the voltage loop's to
// +/- i_peak (when set); both with the conditional-integration anti-windup of core/filters.h.
inline PiDqCoeffs makePiDqCoeffs(const PiLoopParams& p, const FilterParams& f,
                                 const CurrentLimitParams& lim, double v_dc_nominal_V,
                                 double t_di_s) {
  const double inf = std::numeric_limits<double>::infinity();
  const double i_max = lim.i_peak_A > 0.0 ? lim.i_peak_A : inf;
  PiDqCoeffs c;
  c.voltage = makeCoeffs(PiParams{p.kp_v_A_per_V, p.ki_v_A_per_Vs, -i_max, i_max}, t_di_s);
  c.current = makeCoeffs(
      PiParams{p.kp_i_V_per_A, p.ki_i_V_per_As, -2.0 * v_dc_nominal_V, 2.0 * v_dc_nominal_V},
      t_di_s);
  c.l_f_H = f.l_f_H;
  c.c_f_F = f.c_f_F;
  c.feed_forward = p.feed_forward;
  c.feed_forward_gain = p.feed_forward_gain;
  c.decoupling = p.decoupling;
  c.i_peak_A = lim.i_peak_A;
  return c;
}

struct PiDqState {
  PiState v_d, v_q, i_d, i_q;
};

struct PiDqInputs {
  Eigen::Vector3d u_o_V, i_f_A, i_o_A;
  double amplitude_V = 0.0;  // reference peak A
  double sin_theta = 0.0;    // sine and cosine of the reference angle of phase a
  double cos_theta = 1.0;
  double omega_rad_s = 0.0;
  double v_dc_V = 0.0;  // measured
};

struct DqPair {
  double d = 0.0, q = 0.0;
};

inline DqPair park(const Eigen::Vector3d& x, double sn, double cs) {
  constexpr double kHalfSqrt3 = 0.8660254037844386;
  const double sb = -0.5 * sn - kHalfSqrt3 * cs, cb = -0.5 * cs + kHalfSqrt3 * sn;
  const double sc = -0.5 * sn + kHalfSqrt3 * cs, cc = -0.5 * cs - kHalfSqrt3 * sn;
  return {(2.0 / 3.0) * (x[0] * sn + x[1] * sb + x[2] * sc),
          (2.0 / 3.0) * (x[0] * cs + x[1] * cb + x[2] * cc)};
}

inline Eigen::Vector3d inversePark(const DqPair& x, double sn, double cs) {
  constexpr double kHalfSqrt3 = 0.8660254037844386;
  const double sb = -0.5 * sn - kHalfSqrt3 * cs, cb = -0.5 * cs + kHalfSqrt3 * sn;
  const double sc = -0.5 * sn + kHalfSqrt3 * cs, cc = -0.5 * cs - kHalfSqrt3 * sn;
  return {x.d * sn + x.q * cs, x.d * sb + x.q * cb, x.d * sc + x.q * cc};
}

// Returns the modulating signals m_abc (not clipped: the PWM saturates beyond +/- 1).
inline Eigen::Vector3d step(const PiDqCoeffs& c, PiDqState& st, const PiDqInputs& x) {
  const double sn = x.sin_theta, cs = x.cos_theta;
  const DqPair u = park(x.u_o_V, sn, cs), i = park(x.i_f_A, sn, cs), io = park(x.i_o_A, sn, cs);
  const double w = x.omega_rad_s;
  const double ff = c.feed_forward ? 1.0 : 0.0, dec = c.decoupling ? 1.0 : 0.0;
  const double ff_io = c.feed_forward ? c.feed_forward_gain : 0.0;
  DqPair i_ref{
      mg::step(c.voltage, st.v_d, x.amplitude_V - u.d) + ff_io * io.d - dec * w * c.c_f_F * u.q,
      mg::step(c.voltage, st.v_q, -u.q) + ff_io * io.q + dec * w * c.c_f_F * u.d};
  if (c.i_peak_A > 0.0) {
    const double mag = std::hypot(i_ref.d, i_ref.q);
    if (mag > c.i_peak_A) {
      i_ref.d *= c.i_peak_A / mag;
      i_ref.q *= c.i_peak_A / mag;
    }
  }
  const DqPair v{mg::step(c.current, st.i_d, i_ref.d - i.d) + ff * u.d - dec * w * c.l_f_H * i.q,
                 mg::step(c.current, st.i_q, i_ref.q - i.q) + ff * u.q + dec * w * c.l_f_H * i.d};
  const double vdc = x.v_dc_V > 1.0 ? x.v_dc_V : 1.0;
  return inversePark(v, sn, cs) / vdc;
}

// Steady-state initialisation (sync/load_flow.h): the integrators that hold, with zero errors
// (u_dq = (A, 0), i_dq = i*_dq), the references of a steady state whose plant values at the
// sample are x (u_o, i_f, i_o, the angle and frequency) and whose bridge voltage is v_bridge:
// i*_dq = i_f,dq and v_dq = v_bridge,dq, less the feed-forward and decoupling terms of step().
inline void initSteadyState(const PiDqCoeffs& c, PiDqState& st, const PiDqInputs& x,
                            const Eigen::Vector3d& v_bridge_V) {
  const double sn = x.sin_theta, cs = x.cos_theta;
  const DqPair u = park(x.u_o_V, sn, cs), i = park(x.i_f_A, sn, cs), io = park(x.i_o_A, sn, cs);
  const DqPair v = park(v_bridge_V, sn, cs);
  const double w = x.omega_rad_s;
  const double ff = c.feed_forward ? 1.0 : 0.0, dec = c.decoupling ? 1.0 : 0.0;
  const double ff_io = c.feed_forward ? c.feed_forward_gain : 0.0;  // as step() has it
  mg::initSteadyState(c.voltage, st.v_d, i.d - ff_io * io.d + dec * w * c.c_f_F * u.q);
  mg::initSteadyState(c.voltage, st.v_q, i.q - ff_io * io.q - dec * w * c.c_f_F * u.d);
  mg::initSteadyState(c.current, st.i_d, v.d - ff * u.d + dec * w * c.l_f_H * i.q);
  mg::initSteadyState(c.current, st.i_q, v.q - ff * u.q - dec * w * c.l_f_H * i.d);
}

}  // namespace mg::inv
