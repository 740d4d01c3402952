// Synchronous-reference-frame PLL (SRF-PLL) with a lock detector, sampled at Ts.
//
//     u_alpha, u_beta = Clarke(u_a, u_b, u_c);  u_d, u_q = Park(theta^)   (sync/angle.h:
//                       u_d = U cos(theta - theta^), u_q = U sin(theta - theta^))
//     e = u_q / |u_dq|  (= sin(theta - theta^): loop gain independent of the amplitude;
//                        e = 0 while |u_dq| < u_min, no voltage to lock to)
//     w^ = w_n + kp e + ki integral(e) dt,  clamped to 2 pi [f_min, f_max] (core Pi,
//          anti-windup)
//     theta^[n] = theta^[n-1] + w^[n-1] Ts   (angle first, as every outer loop: angle.h Rotor)
// Linearised (e ~ theta - theta^): theta^/theta = (kp s + ki)/(s^2 + kp s + ki), so
//     kp = 2 zeta w_pll,  ki = w_pll^2     (w_pll = 2 pi natural_Hz)
// A type-2 loop: no steady-state phase error for a frequency offset; the error after a phase
// step dphi and a frequency step dw decays as e^(-zeta w_pll t), the peak frequency excursion
// is about w_pll dphi + dw. Negative sequence or harmonics appear in e at 2 w (or the harmonic's
// distance from w) and pass to the angle through the loop's low-pass.
// Lock: the phase error atan2(u_q, u_d) stays within lock_threshold for lock_dwell (whole
// samples, consecutive); locked is lost at once when it exceeds unlock_threshold (hysteresis).
// Reported amplitude and frequency are low-passed (report_cutoff_Hz).
#pragma once

#include <cstdint>

#include "core/filters.h"
#include "sync/angle.h"

namespace mg::sync {

struct PllParams {
  double f_nominal_Hz = 50.0;         // [Hz] w_n / 2 pi, the frequency at zero integral, > 0
  double natural_Hz = 20.0;           // [Hz] w_pll / 2 pi, > 0, well below 1/(2 pi Ts)
  double zeta = 0.7071067811865476;   // [-] loop damping, > 0
  double f_min_Hz = 45.0;             // [Hz] frequency limits, 0 < f_min < f_n < f_max
  double f_max_Hz = 55.0;             // [Hz]
  double u_min_V = 1.0;               // [V] peak phase voltage below which the loop holds, > 0
  double lock_threshold_rad = 0.02;   // [rad] |phase error| below which lock is counted, > 0
  double unlock_threshold_rad = 0.1;  // [rad] |phase error| above which lock is lost, >= lock
  double lock_dwell_s = 0.02;         // [s] time within lock_threshold before locked, >= 0
  double report_cutoff_Hz = 20.0;     // [Hz] low-pass on the reported f and U, > 0
};

struct PllCoeffs {
  double ts_s = 0.0;
  double w_n_rad_s = 0.0;
  PiCoeffs pi;  // e -> w^ - w_n [rad/s]
  double u_min_V = 0.0;
  double lock_threshold_rad = 0.0, unlock_threshold_rad = 0.0;
  std::int64_t dwell_samples = 0;
  LowPass1Coeffs report;
};

struct PllState {
  Rotor rotor;  // theta^ and w^ (angle.h)
  PiState pi;
  LowPass1State f_lp, u_lp;
  std::int64_t within = 0;  // consecutive samples within lock_threshold
  bool locked = false;
};

struct PllInputs {
  double u_V[3] = {0.0, 0.0, 0.0};  // [V] a, b, c to ground
};

struct PllOutputs {
  double theta_rad = 0.0;        // [rad] estimated angle of phase a at this sample
  double w_rad_s = 0.0;          // [rad/s] w^, held until the next sample
  double f_Hz = 0.0;             // [Hz] low-passed w^ / 2 pi
  double u_rms_V = 0.0;          // [V] low-passed |u_dq| / sqrt2 (phase rms, positive sequence)
  double phase_error_rad = 0.0;  // [rad] atan2(u_q, u_d), the angle of u ahead of theta^
  bool locked = false;
};

// Throws InputError listing every invalid field.
PllCoeffs makeCoeffs(const PllParams& p, double ts_s);

// A PLL at angle theta0 and the nominal frequency, report filters at f_n and 0 V.
PllState makePllState(const PllCoeffs& c, double theta0_rad = 0.0);

PllOutputs step(const PllCoeffs& c, PllState& s, const PllInputs& in);

// A PLL locked onto a balanced voltage U sqrt2 cos(w t + phi) (solver.init STEADY_STATE): its
// next step reads the angle theta_next_rad (the voltage's phase-a angle at that sample), the
// frequency w (the integral holds w - w_n, clamped to the limits), the report filters at w / 2 pi
// and u_rms_V, and lock counted (locked, dwell satisfied). Then e = 0 from the first step and
// nothing moves but the angle.
void setLocked(const PllCoeffs& c, PllState& s, double theta_next_rad, double w_rad_s,
               double u_rms_V);

}  // namespace mg::sync
