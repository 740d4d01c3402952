// Instantaneous three-phase power with first-order low-pass filters, sampled at Ts.
//
//     p = u_a i_a + u_b i_b + u_c i_c                                     [W]
//     q = (u_bc i_a + u_ca i_b + u_ab i_c) / sqrt3,  u_bc = u_b - u_c ...  [var]
//     |u| = sqrt(u_alpha^2 + u_beta^2) / sqrt2  (Clarke, sync/angle.h)    [V] phase rms
//     P = p / (1 + p tau),  Q = q / (1 + p tau),  U = |u| / (1 + p tau)   (core LowPass1, Tustin)
//
// u: phase-to-ground voltages at the measuring point, i: currents leaving the inverter into the
// grid side (i_o). For a balanced positive-sequence set, u_a = sqrt2 U sin(w t),
// i_a = sqrt2 I sin(w t - phi), p = 3 U I cos(phi) and q = 3 U I sin(phi) exactly at every
// instant (no ripple), so P and Q converge to them with the filter's time constant; an
// unbalance gives a 2 w ripple in p and q that the filter attenuates by |1 + j 2 w tau|.
// The low-pass is the trapezoidal rule on tau dP/dt = p - P (or pre-warped at 1/tau).
#pragma once

#include "core/filters.h"

namespace mg::sync {

struct PowerMeterParams {
  double cutoff_Hz = 10.0;  // [Hz] -3 dB frequency of the filters on p, q and |u|, > 0
  bool prewarp = false;     // [-] false: trapezoidal rule; true: exact -3 dB at cutoff_Hz
};

struct PowerMeterCoeffs {
  LowPass1Coeffs lp;
};

struct PowerMeterState {
  LowPass1State p, q, u;
};

struct PowerMeterInputs {
  double u_V[3] = {0.0, 0.0, 0.0};  // [V] a, b, c to ground
  double i_A[3] = {0.0, 0.0, 0.0};  // [A] a, b, c out of the inverter
};

struct PowerMeterOutputs {
  double p_inst_W = 0.0;    // [W] p at this sample
  double q_inst_var = 0.0;  // [var] q at this sample
  double p_W = 0.0;         // [W] P, filtered
  double q_var = 0.0;       // [var] Q, filtered
  double u_rms_V = 0.0;     // [V] U, filtered phase rms magnitude of the voltage space vector
};

// Throws InputError naming the field if cutoff_Hz is not positive or (prewarp) at or above
// Nyquist for ts_s.
PowerMeterCoeffs makeCoeffs(const PowerMeterParams& p, double ts_s);

// Filters holding the steady state P = p0, Q = q0, U = u0 (bumpless start of an operating point).
void initSteadyState(const PowerMeterCoeffs& c, PowerMeterState& s, double p0_W, double q0_var,
                     double u0_V);

PowerMeterOutputs step(const PowerMeterCoeffs& c, PowerMeterState& s, const PowerMeterInputs& in);

}  // namespace mg::sync
