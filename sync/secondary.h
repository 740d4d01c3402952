// Secondary frequency restoration: a slow PI on the frequency error whose output is added to the
// frequency set-point of every participating unit (OuterInputs.df_Hz), at Ts.
//
//     df = kp (f_n - f) + ki integral(f_n - f) dt,  clamped to [-df_max, df_max]  (core Pi,
//          anti-windup by conditional integration)
//
// f is the measured frequency: the mean of the participating units' frequencies (outer_loops.h,
// in a fixed order so that results do not depend on threads). Because every droop unit
// receives the same df, each one's power changes by df / m_p,k: proportional sharing is kept
// while the frequency returns to f_n. With droop units whose frequency follows df at once, the
// loop is d(f - f_n)/dt = -ki (f - f_n) (kp = 0): a time constant 1 / ki, which should be well
// above the primary response (the power filter's) for the two loops to stay apart.
#pragma once

#include "core/filters.h"

namespace mg::sync {

struct SecondaryParams {
  double f_nominal_Hz = 50.0;  // [Hz] the frequency restored, > 0
  double kp = 0.0;             // [Hz/Hz] proportional gain, >= 0
  double ki_per_s = 1.0;       // [Hz/(Hz s)] integral gain, 1 / time constant, >= 0
  double df_max_Hz = 2.0;      // [Hz] output limit, > 0
};

struct SecondaryCoeffs {
  PiCoeffs pi;
  double f_nominal_Hz = 0.0;
};

struct SecondaryState {
  PiState pi;
};

// Throws InputError listing every invalid field.
SecondaryCoeffs makeCoeffs(const SecondaryParams& p, double ts_s);

// The offset [Hz] for the next sample, from the measured frequency f_Hz.
inline double step(const SecondaryCoeffs& c, SecondaryState& s, double f_Hz) {
  return mg::step(c.pi, s.pi, c.f_nominal_Hz - f_Hz);
}

}  // namespace mg::sync
