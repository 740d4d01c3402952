// Virtual synchronous machine: the per-unit swing equation with a Q-V droop for E, at Ts.
//
//     2 H d(w/w_n)/dt = (P* - P) / S_n - D (w - w_ref) / w_n,   w_ref = 2 pi (f* + df)
//     dtheta/dt = w
//     E = E* + dE - n_q (Q - Q*),   n_q = (q_droop_pct / 100) E_n / S_n      [V/var]
//
// H [s]: inertia constant (kinetic energy at w_n over S_n: J = 2 H S_n / w_n^2 [kg m^2] for a
// one-pole-pair machine, J w_n dw/dt = (P* - P) - D S_n (w - w_ref)/w_n); D [pu power / pu
// speed]: damping, against w_ref, so that in steady state
//     w - w_ref = -(w_n / D) (P - P*) / S_n:   a P-f droop of 100 / D percent (D = 50: 2 %).
// Linearised about an operating angle delta0 of a machine behind a reactance connected to a
// stiff bus, dP = K dDelta with K = dP/dDelta [W/rad]:
//     2 H s^2 + D s + w_n K / S_n = 0,  w_d = sqrt(w_n K / (2 H S_n) - (D / (4 H))^2)  [rad/s]
// (with the power filter 1/(1 + tau s) of power_meter.h it is the cubic
//  (2 H s + D)(1 + tau s) s + w_n K / S_n = 0).
//
// Discretisation, symplectic Euler (angle first, as every outer loop, angle.h Rotor):
//     theta[n] = theta[n-1] + w[n-1] Ts
//     w[n] = w[n-1] + (w_n Ts / (2 H)) (P* - P[n]) / S_n - (D Ts / (2 H)) (w[n-1] - w_ref[n])
// P[n] depends on theta[n], so the undamped oscillator's discrete mode has |z| = 1 exactly and a
// frequency error of (w_d Ts)^2 / 24 relative. The damping term's forward Euler gives
// |z|^2 = 1 - b, b = D Ts / (2 H): the decay rate is larger by a relative b/2 and the
// frequency by about (b/4) (w_0 / w_d)^2 (both 3e-4 to 6e-4 for the defaults at Ts = 100 us).
// w is clamped to [2 pi f_min, 2 pi f_max] (the state itself, so there is no windup).
#pragma once

#include "sync/angle.h"
#include "sync/types.h"

namespace mg::sync {

struct VsmParams {
  Rating rating;
  double inertia_H_s = 2.0;  // [s] H, > 0
  double damping_pu = 50.0;  // [pu/pu] D, >= 0 (D Ts / (2 H) < 1 required)
  double q_droop_pct = 4.0;  // [%] of E_n per S_n of Q, >= 0
  double f_min_Hz = 45.0;    // [Hz] frequency limits, 0 < f_min < f_max
  double f_max_Hz = 55.0;    // [Hz]
  double e_min_V = 0.0;      // [V] magnitude limits, 0 <= e_min < e_max
  double e_max_V = 1.0e9;    // [V]
};

struct VsmCoeffs {
  double ts_s = 0.0;
  double kp_rad_s_per_W = 0.0;  // w_n Ts / (2 H S_n)
  double kd = 0.0;              // D Ts / (2 H)
  double nq_V_per_var = 0.0;
  double w_min_rad_s = 0.0, w_max_rad_s = 0.0;
  double e_min_V = 0.0, e_max_V = 0.0;
};

struct VsmState {
  Rotor rotor;  // the virtual rotor: angle and speed (angle.h)
};

// Throws InputError listing every invalid field.
VsmCoeffs makeCoeffs(const VsmParams& p, double ts_s);

VoltageCommand step(const VsmCoeffs& c, VsmState& s, const OuterInputs& in);

}  // namespace mg::sync
