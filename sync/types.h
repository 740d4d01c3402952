// Quantities shared by the outer-loop controllers (droop.h, vsm.h, isochronous.h).
//
// Units: E is the phase rms magnitude of the voltage reference [V] (the inverter's
// ReferenceParams.v_rms_V), f in [Hz], w = 2 pi f in [rad/s], theta the angle of phase a
// (sync/angle.h: u_a = sqrt2 E sin(theta)) in [rad]; P and Q are three-phase totals, P > 0
// delivered by the inverter, Q > 0 delivered lagging (inductive load).
#pragma once

namespace mg::sync {

// Ratings that the percentage gains refer to.
struct Rating {
  double s_rated_VA = 2000.0;  // [VA] S_n, three-phase apparent power (Table I: 2 kVA), > 0
  double f_nominal_Hz = 50.0;  // [Hz] f_n, > 0
  double e_nominal_V = 110.0;  // [V] E_n, phase rms (Table I: 110 V), > 0
};

// Operating set-points; they may change during a run (dispatch, events).
struct Setpoints {
  double p_W = 0.0;    // [W] P*
  double q_var = 0.0;  // [var] Q*
  double e_V = 110.0;  // [V] E*, phase rms
  double f_Hz = 50.0;  // [Hz] f*
};

// What every outer-loop controller reads at a sample.
struct OuterInputs {
  double p_W = 0.0;    // [W] measured (filtered) active power, power_meter.h
  double q_var = 0.0;  // [var] measured (filtered) reactive power
  Setpoints setpoints;
  double df_Hz = 0.0;  // [Hz] supervisory offsets added to f* (secondary control, synchroniser)
  double de_V = 0.0;   // [V] added to E* (synchroniser)
};

// What every outer-loop controller produces: the reference held over the next sample,
//     u_a(t) = sqrt2 e_V sin(theta_rad + w_rad_s (t - t_n)),  t in [t_n, t_n + Ts).
struct VoltageCommand {
  double e_V = 0.0;        // [V] phase rms
  double w_rad_s = 0.0;    // [rad/s]
  double theta_rad = 0.0;  // [rad] in [-pi, pi), at the sample instant t_n
};

}  // namespace mg::sync
