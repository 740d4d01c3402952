#include "sync/synchroniser.h"

#include <cmath>

#include "core/error.h"
#include "sync/angle.h"
#include "sync/check.h"

namespace mg::sync {

SynchroniserCoeffs makeCoeffs(const SynchroniserParams& p, double ts_s) {
  ProblemList problems;
  detail::requireSampleTime(problems, "Synchroniser", ts_s);
  detail::requireNonNegative(problems, "SynchroniserParams.kp_Hz_per_rad", p.kp_Hz_per_rad);
  detail::requireNonNegative(problems, "SynchroniserParams.ki_Hz_per_rad_s", p.ki_Hz_per_rad_s);
  detail::requirePositive(problems, "SynchroniserParams.df_max_Hz", p.df_max_Hz);
  detail::requireNonNegative(problems, "SynchroniserParams.kv_per_s", p.kv_per_s);
  detail::requirePositive(problems, "SynchroniserParams.de_max_V", p.de_max_V);
  detail::requirePositive(problems, "SynchroniserParams.angle_tol_rad", p.angle_tol_rad);
  detail::requirePositive(problems, "SynchroniserParams.f_tol_Hz", p.f_tol_Hz);
  detail::requirePositive(problems, "SynchroniserParams.v_tol_V", p.v_tol_V);
  detail::requireNonNegative(problems, "SynchroniserParams.dwell_s", p.dwell_s);
  detail::requirePositive(problems, "SynchroniserParams.release_tau_s", p.release_tau_s);
  problems.throwIfAny();
  SynchroniserCoeffs c;
  c.angle =
      mg::makeCoeffs(PiParams{p.kp_Hz_per_rad, p.ki_Hz_per_rad_s, -p.df_max_Hz, p.df_max_Hz}, ts_s);
  c.voltage = mg::makeCoeffs(PiParams{0.0, p.kv_per_s, -p.de_max_V, p.de_max_V}, ts_s);
  c.f_tol_Hz = p.f_tol_Hz;
  c.v_tol_V = p.v_tol_V;
  c.angle_tol_rad = p.angle_tol_rad;
  c.dwell_samples = detail::samplesIn(p.dwell_s, ts_s);
  c.release_factor = std::exp(-ts_s / p.release_tau_s);
  return c;
}

SynchroniserOutputs step(const SynchroniserCoeffs& c, SynchroniserState& s, const PllOutputs& grid,
                         const PllOutputs& local) {
  SynchroniserOutputs out;
  out.angle_error_rad = wrapToPi(grid.theta_rad - local.theta_rad);
  out.f_error_Hz = grid.f_Hz - local.f_Hz;
  out.v_error_V = grid.u_rms_V - local.u_rms_V;
  if (s.phase == SyncPhase::kMatching) {
    s.df_Hz = mg::step(c.angle, s.angle, out.angle_error_rad);
    s.de_V = mg::step(c.voltage, s.voltage, out.v_error_V);
    const bool within =
        grid.locked && local.locked && std::abs(out.angle_error_rad) < c.angle_tol_rad &&
        std::abs(out.f_error_Hz) < c.f_tol_Hz && std::abs(out.v_error_V) < c.v_tol_V;
    s.within = within ? s.within + 1 : 0;
    s.ready = within && s.within >= c.dwell_samples;
  } else {
    s.df_Hz *= c.release_factor;
    s.de_V *= c.release_factor;
    s.ready = false;
  }
  out.df_Hz = s.df_Hz;
  out.de_V = s.de_V;
  out.ready = s.ready;
  return out;
}

void release(SynchroniserState& s) {
  s.phase = SyncPhase::kReleasing;
  s.within = 0;
  s.ready = false;
}

void start(const SynchroniserCoeffs& c, SynchroniserState& s) {
  s.phase = SyncPhase::kMatching;
  s.within = 0;
  s.ready = false;
  // Bumpless: the integrals carry the present offsets (the angle PI's proportional part restarts
  // from the error it will see).
  mg::initSteadyState(c.angle, s.angle, s.df_Hz);
  mg::initSteadyState(c.voltage, s.voltage, s.de_V);
}

}  // namespace mg::sync
