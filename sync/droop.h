// P-f and Q-V droop (static, on the filtered powers of power_meter.h), sampled at Ts.
//
//     f = f* + df - m_p (P - P*),   m_p = (p_droop_pct / 100) f_n / S_n    [Hz/W]
//     E = E* + dE - n_q (Q - Q*),   n_q = (q_droop_pct / 100) E_n / S_n    [V/var]
//     w = 2 pi f, f clamped to [f_min, f_max], E to [E_min, E_max]
//     dtheta/dt = w:  theta[n] = theta[n-1] + w[n-1] Ts
//
// So p_droop_pct is the frequency drop, in percent of f_n, for a rise of P by the rating S_n
// (2 % at 50 Hz: 1 Hz from no load to S_n); q_droop_pct likewise for E and Q. df, dE are the
// supervisory offsets (secondary control, synchroniser; OuterInputs).
// The angle advances with the frequency held over the previous sample (the reference the inner
// loop followed, VoltageCommand), so theta is continuous at the sample instants and P[n], which
// depends on theta up to t_n, meets the new frequency only from t_n on. theta is wrapped in
// [-pi, pi) by a compensated accumulator (angle.h): no rounding drift over long runs.
// Steady state of two droop units on one network (same frequency f): P_k - P*_k =
// (f*_k - f)/m_p,k, i.e. load shared in proportion to S_n / p_droop_pct.
#pragma once

#include "sync/angle.h"
#include "sync/types.h"

namespace mg::sync {

struct DroopParams {
  Rating rating;
  double p_droop_pct = 2.0;  // [%] of f_n per S_n of P, >= 0 (0: fixed frequency f* + df)
  double q_droop_pct = 4.0;  // [%] of E_n per S_n of Q, >= 0
  double f_min_Hz = 45.0;    // [Hz] lower frequency limit, > 0
  double f_max_Hz = 55.0;    // [Hz] upper frequency limit, > f_min_Hz
  double e_min_V = 0.0;      // [V] lower magnitude limit, >= 0
  double e_max_V = 1.0e9;    // [V] upper magnitude limit, > e_min_V
};

struct DroopCoeffs {
  double mp_Hz_per_W = 0.0;
  double nq_V_per_var = 0.0;
  double ts_s = 0.0;
  double f_min_Hz = 0.0, f_max_Hz = 0.0;
  double e_min_V = 0.0, e_max_V = 0.0;
};

struct DroopState {
  Rotor rotor;  // angle and the frequency held since the last sample (angle.h)
};

// Throws InputError listing every invalid field.
DroopCoeffs makeCoeffs(const DroopParams& p, double ts_s);

VoltageCommand step(const DroopCoeffs& c, DroopState& s, const OuterInputs& in);

}  // namespace mg::sync
