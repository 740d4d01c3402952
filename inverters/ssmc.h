// Symmetric sliding-mode control, one phase (paper eqs. (3), (4) and the band-pass):
//     s     = edot + lambda e + s_err                          [V/s]
//     s_err = H(sat(s_prev)),  H(p) = 2 zeta w0 p / (p^2 + 2 zeta w0 p + w0^2)
// H is the Tustin band-pass of core/filters.h (pre-warped at w0: gain 1, phase 0 at w0) at the
// sample period t_di, fed with the previous sample's s; sat() clips to +/- sat_limit_h * h.
// Hysteresis on s as in smc.h. With b the switching-cycle mean of s (the asymmetry bias), in
// the linear range of sat: (p + lambda) e = (1 - H) b, a notch at w0. When sat clips (s
// oscillating beyond the limit) the compensator sees only a fraction of the bias, its describing
// gain k < 1 at the line frequency, and the notch leaves (1 - k) of the error.
#pragma once

#include <algorithm>

#include "core/filters.h"
#include "inverters/smc.h"

namespace mg::inv {

struct SsmcCoeffs {
  SmcCoeffs smc;
  BiquadCoeffs band_pass;
  double sat_V_per_s = 5.0 * 20000.0;  // [V/s] clip level of sat()
};

// Throws InputError (from makeCoeffs of the band-pass) if w0 is at or above pi / t_di.
inline SsmcCoeffs makeSsmcCoeffs(const SmcParams& smc, const SsmcParams& p, const FilterParams& f,
                                 double t_di_s) {
  SsmcCoeffs c;
  c.smc = makeSmcCoeffs(smc, f);
  c.band_pass = makeCoeffs(BandPass2Params{p.w0_rad_per_s, p.zeta, true}, t_di_s);
  c.sat_V_per_s = p.sat_limit_h * smc.h_V_per_s;
  return c;
}

struct SsmcState {
  SmcState smc;
  BiquadState band_pass;
  double s_prev_V_per_s = 0.0;
};

struct SsmcOutput {
  SmcOutput smc;  // s_V_per_s includes s_err
  double s_err_V_per_s = 0.0;
};

inline SsmcOutput step(const SsmcCoeffs& c, SsmcState& st, const PhaseSample& x) {
  SsmcOutput out;
  const double clipped = std::clamp(st.s_prev_V_per_s, -c.sat_V_per_s, c.sat_V_per_s);
  out.s_err_V_per_s = mg::step(c.band_pass, st.band_pass, clipped);
  SmcOutput& o = out.smc;
  const SlidingVariable v = slidingVariable(c.smc, x);  // s = (edot + lambda e) + s_err
  o.e_V = v.e_V;
  o.edot_V_per_s = v.edot_V_per_s;
  o.s_V_per_s = v.s_V_per_s + out.s_err_V_per_s;
  o.t = hysteresis(o.s_V_per_s, c.smc.h_V_per_s, st.smc.t);
  st.smc.t = o.t;
  o.u_eq_V = equivalentControl(c.smc, x, o.edot_V_per_s, o.s_V_per_s);
  st.s_prev_V_per_s = o.s_V_per_s;
  return out;
}

}  // namespace mg::inv
