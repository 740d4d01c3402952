// Isochronous (slack) mode: fixed frequency and magnitude, at Ts.
//
//     f = f* + df,  E = E* + dE,  theta[n] = theta[n-1] + w[n-1] Ts
//
// The unit takes whatever power the network asks of it (the slack). In an island only one
// isochronous unit may share a network with droop or VSM units; two fixed-frequency units with
// different angles would exchange a power set by their angle difference and nothing else.
#pragma once

#include "sync/angle.h"
#include "sync/types.h"

namespace mg::sync {

struct IsochronousParams {};  // everything comes from the set-points

struct IsochronousCoeffs {
  double ts_s = 0.0;
};

struct IsochronousState {
  Rotor rotor;  // (angle.h)
};

// Throws InputError if ts_s is not positive.
IsochronousCoeffs makeCoeffs(const IsochronousParams& p, double ts_s);

inline VoltageCommand step(const IsochronousCoeffs& c, IsochronousState& s, const OuterInputs& in) {
  const double theta = advanceRotor(s.rotor, c.ts_s);
  s.rotor.w_rad_s = kTwoPi * (in.setpoints.f_Hz + in.df_Hz);
  return {in.setpoints.e_V + in.de_V, s.rotor.w_rad_s, theta};
}

}  // namespace mg::sync
