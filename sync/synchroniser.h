// Synchroniser (ANSI 25 check with closed-loop matching) for closing a microgrid, or one
// inverter, onto a grid: two PLLs (pll.h), one on each side of the breaker, give the grid-side
// and local-side angle, frequency and magnitude; the synchroniser drives the local side onto the
// grid by offsets added to the set-points of the grid-forming units (OuterInputs df, dE):
//
//     dtheta = wrap(theta_grid - theta_local)                                    [rad]
//     df = kp dtheta + ki integral(dtheta) dt,   clamped to [-df_max, df_max]    [Hz]
//     dE = kv integral(U_grid - U_local) dt,     clamped to [-dE_max, dE_max]    [V]
//
// With droop units whose frequency follows df at once, d(dtheta)/dt = 2 pi (f_grid - f_local)
// gives s^2 + 2 pi kp s + 2 pi ki = 0 (defaults: a double pole at -5 1/s, 0.2 s), and the
// voltage loop a time constant 1 / kv. Type 2 in angle: dtheta -> 0 even with a frequency
// offset between the island and the grid.
// Ready to close when both PLLs are locked and |dtheta| < angle_tol, |f_grid - f_local| <
// f_tol, |U_grid - U_local| < v_tol hold together for dwell (consecutive samples).
// After the breaker closes the owner calls release(): the offsets decay to zero with the time
// constant release_tau (a first-order ramp, so the units move to their own droop dispatch
// without a power step); start() resumes matching from the present offsets (bumpless).
#pragma once

#include <cstdint>

#include "core/filters.h"
#include "sync/pll.h"

namespace mg::sync {

struct SynchroniserParams {
  double kp_Hz_per_rad = 1.5915494309189535;   // [Hz/rad] (10 / (2 pi))
  double ki_Hz_per_rad_s = 3.978873577297384;  // [Hz/(rad s)] (25 / (2 pi))
  double df_max_Hz = 1.0;                      // [Hz] > 0
  double kv_per_s = 10.0;                      // [V/(V s)] >= 0
  double de_max_V = 20.0;                      // [V] > 0
  double angle_tol_rad = 0.03490658503988659;  // [rad] 2 degrees, > 0
  double f_tol_Hz = 0.1;                       // [Hz] > 0
  double v_tol_V = 3.0;                        // [V] phase rms, > 0
  double dwell_s = 0.1;                        // [s] >= 0
  double release_tau_s = 1.0;                  // [s] > 0
};

struct SynchroniserCoeffs {
  PiCoeffs angle;    // dtheta -> df
  PiCoeffs voltage;  // U_grid - U_local -> dE
  double f_tol_Hz = 0.0, v_tol_V = 0.0, angle_tol_rad = 0.0;
  std::int64_t dwell_samples = 0;
  double release_factor = 0.0;  // exp(-Ts / release_tau)
};

enum class SyncPhase {
  kMatching,   // driving the offsets, checking the closing conditions
  kReleasing,  // offsets decaying to zero (breaker closed)
};

struct SynchroniserState {
  SyncPhase phase = SyncPhase::kMatching;
  PiState angle, voltage;
  double df_Hz = 0.0, de_V = 0.0;
  std::int64_t within = 0;
  bool ready = false;
};

struct SynchroniserOutputs {
  double df_Hz = 0.0;            // [Hz] offset for the units' f*
  double de_V = 0.0;             // [V] offset for the units' E*
  double angle_error_rad = 0.0;  // [rad] wrap(theta_grid - theta_local)
  double f_error_Hz = 0.0;       // [Hz] f_grid - f_local
  double v_error_V = 0.0;        // [V] U_grid - U_local
  bool ready = false;            // matching and all conditions held for dwell
};

// Throws InputError listing every invalid field.
SynchroniserCoeffs makeCoeffs(const SynchroniserParams& p, double ts_s);

SynchroniserOutputs step(const SynchroniserCoeffs& c, SynchroniserState& s, const PllOutputs& grid,
                         const PllOutputs& local);

// Offsets decay from now on (breaker closed).
void release(SynchroniserState& s);
// Matching resumes from the present offsets (islanded again, reconnection wanted).
void start(const SynchroniserCoeffs& c, SynchroniserState& s);

}  // namespace mg::sync
