// Open-loop sine-PWM baselines of the paper's comparisons (its ref. [4]), one phase:
//     DM (direct modulation):       m = u_d / v_dc_nominal
//     CM (compensated modulation):  m = u_d / v_dc_measured
// With the leg referred to the dc mid-point, T in {-1, +1} gives +/- v_dc (DESIGN.md), so the
// bridge's average voltage is m v_dc: DM's output follows v_dc / v_dc_nominal (the dc coupling),
// CM's does not. m beyond [-1, 1] saturates the PWM (overmodulation). No feedback: the LC
// resonance is damped only by the load.
#pragma once

namespace mg::inv {

inline double directModulation(double u_d_V, double v_dc_nominal_V) {
  return u_d_V / v_dc_nominal_V;
}

// v_dc_measured_V is kept above 1 V so a collapsed link gives a saturated, finite command.
inline double compensatedModulation(double u_d_V, double v_dc_measured_V) {
  return u_d_V / (v_dc_measured_V > 1.0 ? v_dc_measured_V : 1.0);
}

}  // namespace mg::inv
