#include "sync/vsm.h"

#include <algorithm>

#include "core/error.h"
#include "sync/check.h"

namespace mg::sync {

VsmCoeffs makeCoeffs(const VsmParams& p, double ts_s) {
  ProblemList problems;
  detail::requireSampleTime(problems, "Vsm", ts_s);
  detail::requireRating(problems, "VsmParams.rating", p.rating);
  detail::requirePositive(problems, "VsmParams.inertia_H_s", p.inertia_H_s);
  detail::requireNonNegative(problems, "VsmParams.damping_pu", p.damping_pu);
  detail::requireNonNegative(problems, "VsmParams.q_droop_pct", p.q_droop_pct);
  detail::requirePositive(problems, "VsmParams.f_min_Hz", p.f_min_Hz);
  detail::require(problems, p.f_max_Hz > p.f_min_Hz, "VsmParams.f_max_Hz", p.f_max_Hz,
                  "> f_min_Hz = " + shortest(p.f_min_Hz));
  detail::requireNonNegative(problems, "VsmParams.e_min_V", p.e_min_V);
  detail::require(problems, p.e_max_V > p.e_min_V, "VsmParams.e_max_V", p.e_max_V,
                  "> e_min_V = " + shortest(p.e_min_V));
  if (problems.empty()) {
    detail::require(problems, p.damping_pu * ts_s / (2.0 * p.inertia_H_s) < 1.0,
                    "VsmParams.damping_pu", p.damping_pu,
                    "< 2 H / Ts = " + shortest(2.0 * p.inertia_H_s / ts_s) +
                        " (the explicit damping term is unstable beyond)");
  }
  problems.throwIfAny();
  const double w_n = kTwoPi * p.rating.f_nominal_Hz;
  VsmCoeffs c;
  c.ts_s = ts_s;
  c.kp_rad_s_per_W = w_n * ts_s / (2.0 * p.inertia_H_s * p.rating.s_rated_VA);
  c.kd = p.damping_pu * ts_s / (2.0 * p.inertia_H_s);
  c.nq_V_per_var = p.q_droop_pct / 100.0 * p.rating.e_nominal_V / p.rating.s_rated_VA;
  c.w_min_rad_s = kTwoPi * p.f_min_Hz;
  c.w_max_rad_s = kTwoPi * p.f_max_Hz;
  c.e_min_V = p.e_min_V;
  c.e_max_V = p.e_max_V;
  return c;
}

VoltageCommand step(const VsmCoeffs& c, VsmState& s, const OuterInputs& in) {
  const double theta = advanceRotor(s.rotor, c.ts_s);
  const Setpoints& sp = in.setpoints;
  const double w_ref = kTwoPi * (sp.f_Hz + in.df_Hz);
  const double w =
      s.rotor.w_rad_s + c.kp_rad_s_per_W * (sp.p_W - in.p_W) - c.kd * (s.rotor.w_rad_s - w_ref);
  s.rotor.w_rad_s = std::clamp(w, c.w_min_rad_s, c.w_max_rad_s);
  const double e =
      std::clamp(sp.e_V + in.de_V - c.nq_V_per_var * (in.q_var - sp.q_var), c.e_min_V, c.e_max_V);
  return {e, s.rotor.w_rad_s, theta};
}

}  // namespace mg::sync
