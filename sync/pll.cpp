#include "sync/pll.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "sync/check.h"

namespace mg::sync {

PllCoeffs makeCoeffs(const PllParams& p, double ts_s) {
  ProblemList problems;
  detail::requireSampleTime(problems, "Pll", ts_s);
  detail::requirePositive(problems, "PllParams.f_nominal_Hz", p.f_nominal_Hz);
  detail::requirePositive(problems, "PllParams.natural_Hz", p.natural_Hz);
  detail::requirePositive(problems, "PllParams.zeta", p.zeta);
  detail::requirePositive(problems, "PllParams.f_min_Hz", p.f_min_Hz);
  detail::require(
      problems, p.f_max_Hz > p.f_nominal_Hz && p.f_nominal_Hz > p.f_min_Hz, "PllParams.f_max_Hz",
      p.f_max_Hz,
      "> f_nominal_Hz = " + shortest(p.f_nominal_Hz) + " > f_min_Hz = " + shortest(p.f_min_Hz));
  detail::requirePositive(problems, "PllParams.u_min_V", p.u_min_V);
  detail::requirePositive(problems, "PllParams.lock_threshold_rad", p.lock_threshold_rad);
  detail::require(problems, p.unlock_threshold_rad >= p.lock_threshold_rad,
                  "PllParams.unlock_threshold_rad", p.unlock_threshold_rad,
                  ">= lock_threshold_rad = " + shortest(p.lock_threshold_rad));
  detail::requireNonNegative(problems, "PllParams.lock_dwell_s", p.lock_dwell_s);
  detail::requirePositive(problems, "PllParams.report_cutoff_Hz", p.report_cutoff_Hz);
  if (problems.empty()) {
    // The discrete loop stays close to its continuous design only well below the sample rate.
    detail::require(problems, kTwoPi * p.natural_Hz * ts_s <= 0.2, "PllParams.natural_Hz",
                    p.natural_Hz,
                    "<= 0.2 / (2 pi Ts) = " + shortest(0.2 / (kTwoPi * ts_s)) + " Hz");
  }
  problems.throwIfAny();
  const double w_pll = kTwoPi * p.natural_Hz;
  PllCoeffs c;
  c.ts_s = ts_s;
  c.w_n_rad_s = kTwoPi * p.f_nominal_Hz;
  c.pi = mg::makeCoeffs(
      PiParams{2.0 * p.zeta * w_pll, w_pll * w_pll, kTwoPi * (p.f_min_Hz - p.f_nominal_Hz),
               kTwoPi * (p.f_max_Hz - p.f_nominal_Hz)},
      ts_s);
  c.u_min_V = p.u_min_V;
  c.lock_threshold_rad = p.lock_threshold_rad;
  c.unlock_threshold_rad = p.unlock_threshold_rad;
  c.dwell_samples = detail::samplesIn(p.lock_dwell_s, ts_s);
  c.report = mg::makeCoeffs(lowPass1FromCutoff(p.report_cutoff_Hz), ts_s);
  return c;
}

PllState makePllState(const PllCoeffs& c, double theta0_rad) {
  PllState s;
  s.rotor = rotorAt(theta0_rad, c.w_n_rad_s);
  mg::initSteadyState(c.report, s.f_lp, c.w_n_rad_s / kTwoPi);
  mg::initSteadyState(c.report, s.u_lp, 0.0);
  return s;
}

void setLocked(const PllCoeffs& c, PllState& s, double theta_next_rad, double w_rad_s,
               double u_rms_V) {
  const double dw = std::clamp(w_rad_s - c.w_n_rad_s, c.pi.u_min, c.pi.u_max);
  mg::initSteadyState(c.pi, s.pi, dw);
  s.rotor = rotorAt(wrapToPi(theta_next_rad), c.w_n_rad_s + dw);
  mg::initSteadyState(c.report, s.f_lp, (c.w_n_rad_s + dw) / kTwoPi);
  mg::initSteadyState(c.report, s.u_lp, u_rms_V);
  s.within = c.dwell_samples;
  s.locked = true;
}

PllOutputs step(const PllCoeffs& c, PllState& s, const PllInputs& in) {
  PllOutputs out;
  out.theta_rad = advanceRotor(s.rotor, c.ts_s);
  const AlphaBeta ab = clarke(in.u_V[0], in.u_V[1], in.u_V[2]);
  const Dq dq = park(ab, std::sin(out.theta_rad), std::cos(out.theta_rad));
  const double mag = std::hypot(dq.d, dq.q);
  const bool live = mag >= c.u_min_V;
  const double e = live ? dq.q / mag : 0.0;
  s.rotor.w_rad_s = c.w_n_rad_s + mg::step(c.pi, s.pi, e);
  out.w_rad_s = s.rotor.w_rad_s;
  out.phase_error_rad = live ? std::atan2(dq.q, dq.d) : kPi;
  const double err = std::abs(out.phase_error_rad);
  if (err < c.lock_threshold_rad) {
    if (s.within < c.dwell_samples) ++s.within;
    if (s.within >= c.dwell_samples) s.locked = true;
  } else {
    s.within = 0;
    if (err > c.unlock_threshold_rad) s.locked = false;
  }
  out.locked = s.locked;
  out.f_Hz = mg::step(c.report, s.f_lp, out.w_rad_s / kTwoPi);
  out.u_rms_V = mg::step(c.report, s.u_lp, mag / kSqrt2);
  return out;
}

}  // namespace mg::sync
