// Filter-current limiting, one phase, every network step (a hardware comparator, not the
// sampled controller): the current at the end of the step is predicted with the emf about to be
// applied,
//     i_pred = i_f + (E - u_o) dt / L_f
// and if it would leave [-i_peak, i_peak]:
//   switching: the leg is forced to -sign(i_f) (E = -sign(i_f) v_dc), which drives |i_f| down as
//              long as |u_o| < v_dc; over one step i_f is monotonic, so its peak is at a step end
//              and stays within the limit up to the prediction error (u_o moving, ESR);
//   averaged:  E is clamped so that i_pred lands on the limit.
// The controller keeps its own state; its command is used again as soon as it stays inside.
#pragma once

#include <algorithm>

namespace mg::inv {

struct CurrentLimitCoeffs {
  double i_peak_A = 0.0;         // 0: off
  double dt_over_l_per_H = 0.0;  // dt / L_f [s/H]
};

// The limiter's prediction and whether it acts (off when i_peak <= 0 or v_dc <= 0), and the
// switching leg's override: selects only, so the bank's lane-wise bridge uses them as they are
// (inverter_bank.cpp hysteresisLanes) and limitBridge below is the same equation.
struct LimiterTest {
  double i_pred_A;
  bool acts;
};
inline LimiterTest limiterTest(double i_peak_A, double dt_over_l_per_H, double b, double i_f_A,
                               double u_o_V, double v_dc_V) {
  const double i_pred = i_f_A + (b * v_dc_V - u_o_V) * dt_over_l_per_H;
  return {i_pred, i_peak_A > 0.0 && v_dc_V > 0.0 && !(i_pred <= i_peak_A && i_pred >= -i_peak_A)};
}
inline double switchingOverride(double b, double i_f_A) {
  return i_f_A > 0.0 ? -1.0 : (i_f_A < 0.0 ? 1.0 : b);
}

// Returns the bridge state b (E = b v_dc) to apply; `b` is the controller's.
inline double limitBridge(const CurrentLimitCoeffs& c, double b, double i_f_A, double u_o_V,
                          double v_dc_V, bool switching) {
  const LimiterTest t = limiterTest(c.i_peak_A, c.dt_over_l_per_H, b, i_f_A, u_o_V, v_dc_V);
  if (!t.acts) return b;
  if (switching) return switchingOverride(b, i_f_A);
  const double target = t.i_pred_A > c.i_peak_A ? c.i_peak_A : -c.i_peak_A;
  const double e = u_o_V + (target - i_f_A) / c.dt_over_l_per_H;
  return std::clamp(e / v_dc_V, -1.0, 1.0);
}

}  // namespace mg::inv
