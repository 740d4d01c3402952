#include "sync/droop.h"

#include <algorithm>

#include "core/error.h"
#include "sync/check.h"

namespace mg::sync {

DroopCoeffs makeCoeffs(const DroopParams& p, double ts_s) {
  ProblemList problems;
  detail::requireSampleTime(problems, "Droop", ts_s);
  detail::requireRating(problems, "DroopParams.rating", p.rating);
  detail::requireNonNegative(problems, "DroopParams.p_droop_pct", p.p_droop_pct);
  detail::requireNonNegative(problems, "DroopParams.q_droop_pct", p.q_droop_pct);
  detail::requirePositive(problems, "DroopParams.f_min_Hz", p.f_min_Hz);
  detail::require(problems, p.f_max_Hz > p.f_min_Hz, "DroopParams.f_max_Hz", p.f_max_Hz,
                  "> f_min_Hz = " + shortest(p.f_min_Hz));
  detail::requireNonNegative(problems, "DroopParams.e_min_V", p.e_min_V);
  detail::require(problems, p.e_max_V > p.e_min_V, "DroopParams.e_max_V", p.e_max_V,
                  "> e_min_V = " + shortest(p.e_min_V));
  problems.throwIfAny();
  DroopCoeffs c;
  c.mp_Hz_per_W = p.p_droop_pct / 100.0 * p.rating.f_nominal_Hz / p.rating.s_rated_VA;
  c.nq_V_per_var = p.q_droop_pct / 100.0 * p.rating.e_nominal_V / p.rating.s_rated_VA;
  c.ts_s = ts_s;
  c.f_min_Hz = p.f_min_Hz;
  c.f_max_Hz = p.f_max_Hz;
  c.e_min_V = p.e_min_V;
  c.e_max_V = p.e_max_V;
  return c;
}

VoltageCommand step(const DroopCoeffs& c, DroopState& s, const OuterInputs& in) {
  const double theta = advanceRotor(s.rotor, c.ts_s);
  const Setpoints& sp = in.setpoints;
  const double f =
      std::clamp(sp.f_Hz + in.df_Hz - c.mp_Hz_per_W * (in.p_W - sp.p_W), c.f_min_Hz, c.f_max_Hz);
  const double e =
      std::clamp(sp.e_V + in.de_V - c.nq_V_per_var * (in.q_var - sp.q_var), c.e_min_V, c.e_max_V);
  s.rotor.w_rad_s = kTwoPi * f;
  return {e, s.rotor.w_rad_s, theta};
}

}  // namespace mg::sync
