// Conventional sliding-mode voltage control, one phase (paper eqs. (1), (4), (9)):
//     L_f di_f/dt = T v_dc - u_o,   C_f du_o/dt = i_f - i_o
//     e    = u_o - u_d
//     edot = (i_f - i_o)/C_f - du_d/dt        measured currents, du_d/dt analytic
//     s    = edot + lambda e                  [V/s]
// Hysteresis with half band h, decided once per sample (decision interval t_di) and held:
//     s > h: T = -1;   s < -h: T = +1;   otherwise T keeps its last value.
// |s| <= Phi bounds |e| <= Phi / lambda.
// Equivalent control (the continuous control of the averaged fidelity): ds/dt = -k s with
//     ds/dt = (E - u_o)/(L_f C_f) - (1/C_f) di_o/dt - d2u_d/dt2 + lambda edot
// gives the bridge voltage
//     u_eq = u_o + L_f di_o/dt + L_f C_f (d2u_d/dt2 - lambda edot - k s)      [V]
// with di_o/dt from consecutive samples, (i_o[n] - i_o[n-1]) / t_di.
#pragma once

#include "inverters/inverter.h"

namespace mg::inv {

// What the sensors give at a sample, with the reference and its analytic derivatives.
struct PhaseSample {
  double u_o_V = 0.0;           // [V] filter-capacitor (terminal) voltage
  double i_f_A = 0.0;           // [A] filter-inductor current
  double i_o_A = 0.0;           // [A] output current
  double v_dc_V = 0.0;          // [V] dc-link voltage
  double u_d_V = 0.0;           // [V] reference
  double du_d_V_per_s = 0.0;    // [V/s]
  double d2u_d_V_per_s2 = 0.0;  // [V/s^2]
  double di_o_A_per_s = 0.0;    // [A/s] from consecutive samples
};

struct SmcCoeffs {
  double lambda_per_s = 4480.0;
  double h_V_per_s = 20000.0;
  double inv_c_f_per_F = 1.0 / 330e-6;
  double l_f_H = 0.3e-3;
  double lc_s2 = 0.3e-3 * 330e-6;  // L_f C_f
  double k_eq_per_s = 20000.0;
};

inline SmcCoeffs makeSmcCoeffs(const SmcParams& p, const FilterParams& f) {
  SmcCoeffs c;
  c.lambda_per_s = p.lambda_per_s;
  c.h_V_per_s = p.h_V_per_s;
  c.inv_c_f_per_F = 1.0 / f.c_f_F;
  c.l_f_H = f.l_f_H;
  c.lc_s2 = f.l_f_H * f.c_f_F;
  c.k_eq_per_s = p.k_eq_per_s;
  return c;
}

struct SmcState {
  double t = 1.0;  // [-] last leg state T, the hysteresis memory
};

struct SmcOutput {
  double e_V = 0.0;  // u_o - u_d
  double edot_V_per_s = 0.0;
  double s_V_per_s = 0.0;
  double t = 1.0;       // [-] leg command T in {-1, +1}
  double u_eq_V = 0.0;  // [V] equivalent control (averaged fidelity)
};

// T after a sample of s (hysteresis with memory t_prev).
inline double hysteresis(double s, double h, double t_prev) {
  if (s > h) return -1.0;
  if (s < -h) return 1.0;
  return t_prev;
}

// The sliding variable's parts at a sample, the one place they are written (the scalar SMC and
// SSMC steps, the bank's sliding controllers and its diagnostic s of the PWM baselines):
//     e = u_o - u_d,   edot = (i_f - i_o) / C_f - du_d/dt,   s = edot + lambda e
struct SlidingVariable {
  double e_V = 0.0;
  double edot_V_per_s = 0.0;
  double s_V_per_s = 0.0;
};

inline SlidingVariable slidingVariable(const SmcCoeffs& c, const PhaseSample& x) {
  SlidingVariable v;
  v.e_V = x.u_o_V - x.u_d_V;
  v.edot_V_per_s = (x.i_f_A - x.i_o_A) * c.inv_c_f_per_F - x.du_d_V_per_s;
  v.s_V_per_s = v.edot_V_per_s + c.lambda_per_s * v.e_V;
  return v;
}

inline double equivalentControl(const SmcCoeffs& c, const PhaseSample& x, double edot, double s) {
  return x.u_o_V + c.l_f_H * x.di_o_A_per_s +
         c.lc_s2 * (x.d2u_d_V_per_s2 - c.lambda_per_s * edot - c.k_eq_per_s * s);
}

inline SmcOutput step(const SmcCoeffs& c, SmcState& st, const PhaseSample& x) {
  SmcOutput out;
  const SlidingVariable v = slidingVariable(c, x);
  out.e_V = v.e_V;
  out.edot_V_per_s = v.edot_V_per_s;
  out.s_V_per_s = v.s_V_per_s;
  out.t = hysteresis(out.s_V_per_s, c.h_V_per_s, st.t);
  st.t = out.t;
  out.u_eq_V = equivalentControl(c, x, out.edot_V_per_s, out.s_V_per_s);
  return out;
}

}  // namespace mg::inv
