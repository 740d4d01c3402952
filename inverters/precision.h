// Precision-region monitor, one phase, every sample (paper eq. VGCR_final times L_f C_f):
//     margin = v_dc - |L_f C_f d2u_d/dt2 + u_o + L_f di_o/dt| - L_f C_f (F + 2 eta)
//              - 2 lambda L_f C_f (|s(t0)| - eta (t - t0))+                         [V]
// margin >= 0: the bridge can produce what the reference and the load current demand, with the
// reaching speed eta kept (inside the region); margin < 0: precision is not guaranteed.
// di_o/dt is the backward difference of consecutive samples, (i_o[n] - i_o[n-1]) / t_di.
// Disturbance instant t0: when |s| leaves the steady sliding band,
//     |s| > h + 1.25 (1 + delay) (v_dc + |u_o|) t_di / (L_f C_f)
// (the hysteresis band plus the farthest s travels before the leg reacts, 1 + delay decision
// intervals: near the surface ds/dt is dominated by (T v_dc - u_o)/(L_f C_f); the 25 % allow for
// its other terms, lambda edot, di_o/dt / C_f, u_d''; in steady sliding the largest |s| found
// is 1.04 times the band without the allowance). The transient term uses the envelope
//     env[n] = max(env[n-1] - eta t_di, |s[n]| if |s[n]| is outside the band, 0),
// i.e. (|s(t0)| - eta (t - t0))+ restarted at every new excursion above the decaying line.
// For the PWM baselines s has no band (no hysteresis) and the transient term is left out.
#pragma once

#include <algorithm>
#include <cmath>

#include "inverters/inverter.h"

namespace mg::inv {

struct PrecisionCoeffs {
  double lc_s2 = 0.3e-3 * 330e-6;  // L_f C_f
  double l_f_H = 0.3e-3;
  double static_margin_V = 0.0;   // L_f C_f (F + 2 eta)
  double two_lambda_lc_s = 0.0;   // 2 lambda L_f C_f  [s]
  double eta_t_di_V_per_s = 0.0;  // eta t_di: decay of the envelope per sample
  double h_V_per_s = 20000.0;
  double travel_per_s = 0.0;  // 1.25 (1 + delay) t_di / (L_f C_f)
  bool transient = true;      // false for the PWM baselines
};

inline PrecisionCoeffs makePrecisionCoeffs(const PrecisionParams& p, const SmcParams& smc,
                                           const FilterParams& f, double t_di_s, int delay_samples,
                                           bool transient) {
  PrecisionCoeffs c;
  c.lc_s2 = f.l_f_H * f.c_f_F;
  c.l_f_H = f.l_f_H;
  c.static_margin_V = c.lc_s2 * (p.f_model_V_per_s2 + 2.0 * p.eta_V_per_s2);
  c.two_lambda_lc_s = 2.0 * smc.lambda_per_s * c.lc_s2;
  c.eta_t_di_V_per_s = p.eta_V_per_s2 * t_di_s;
  c.h_V_per_s = smc.h_V_per_s;
  c.travel_per_s = 1.25 * (1.0 + delay_samples) * t_di_s / c.lc_s2;
  c.transient = transient;
  return c;
}

struct PrecisionState {
  double envelope_V_per_s = 0.0;  // (|s(t0)| - eta (t - t0))+
};

struct PrecisionInputs {
  double v_dc_V = 0.0;
  double u_o_V = 0.0;
  double di_o_A_per_s = 0.0;
  double d2u_d_V_per_s2 = 0.0;
  double s_V_per_s = 0.0;
};

// The bridge voltage the trajectory and the load demand: L_f C_f u_d'' + u_o + L_f di_o/dt.
inline double demandedBridgeVoltage(const PrecisionCoeffs& c, const PrecisionInputs& x) {
  return c.lc_s2 * x.d2u_d_V_per_s2 + x.u_o_V + c.l_f_H * x.di_o_A_per_s;
}

inline double step(const PrecisionCoeffs& c, PrecisionState& st, const PrecisionInputs& x) {
  double transient_V = 0.0;
  if (c.transient) {
    const double band = c.h_V_per_s + (std::abs(x.v_dc_V) + std::abs(x.u_o_V)) * c.travel_per_s;
    const double abs_s = std::abs(x.s_V_per_s);
    st.envelope_V_per_s =
        std::max({st.envelope_V_per_s - c.eta_t_di_V_per_s, abs_s > band ? abs_s : 0.0, 0.0});
    transient_V = c.two_lambda_lc_s * st.envelope_V_per_s;
  }
  return x.v_dc_V - std::abs(demandedBridgeVoltage(c, x)) - c.static_margin_V - transient_V;
}

// Peak over a cycle of |u_o + R_lf i_f + L_f di_f/dt| at a steady operating point, with
// u_o = u_d = sqrt2 V sin(w t) and the load current of p_W + j q_var (three-phase); i_f =
// i_o + C_f du_o/dt. With R_lf = 0 it is the paper's |u_o + L_f di_o/dt + L_f C_f u_d''|.
double peakDemandedBridgeVoltage(const FilterParams& f, double v_rms_V, double f_Hz, double p_W,
                                 double q_var);

}  // namespace mg::inv
