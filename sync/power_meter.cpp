#include "sync/power_meter.h"

#include <cmath>
#include "core/error.h"
#include "sync/angle.h"
#include "sync/check.h"

namespace mg::sync {

PowerMeterCoeffs makeCoeffs(const PowerMeterParams& p, double ts_s) {
  ProblemList problems;
  detail::requireSampleTime(problems, "PowerMeter", ts_s);
  detail::requirePositive(problems, "PowerMeterParams.cutoff_Hz", p.cutoff_Hz);
  if (problems.empty() && p.prewarp) {
    detail::require(problems, p.cutoff_Hz * ts_s < 0.5, "PowerMeterParams.cutoff_Hz", p.cutoff_Hz,
                    "below Nyquist 1/(2 Ts) = " + shortest(0.5 / ts_s) + " Hz for pre-warping");
  }
  problems.throwIfAny();
  return PowerMeterCoeffs{mg::makeCoeffs(lowPass1FromCutoff(p.cutoff_Hz, p.prewarp), ts_s)};
}

void initSteadyState(const PowerMeterCoeffs& c, PowerMeterState& s, double p0_W, double q0_var,
                     double u0_V) {
  mg::initSteadyState(c.lp, s.p, p0_W);
  mg::initSteadyState(c.lp, s.q, q0_var);
  mg::initSteadyState(c.lp, s.u, u0_V);
}

PowerMeterOutputs step(const PowerMeterCoeffs& c, PowerMeterState& s, const PowerMeterInputs& in) {
  const double* u = in.u_V;
  const double* i = in.i_A;
  PowerMeterOutputs out;
  out.p_inst_W = u[0] * i[0] + u[1] * i[1] + u[2] * i[2];
  out.q_inst_var = ((u[1] - u[2]) * i[0] + (u[2] - u[0]) * i[1] + (u[0] - u[1]) * i[2]) / kSqrt3;
  const AlphaBeta ab = clarke(u[0], u[1], u[2]);
  const double u_rms = std::sqrt(0.5 * (ab.alpha * ab.alpha + ab.beta * ab.beta));
  out.p_W = mg::step(c.lp, s.p, out.p_inst_W);
  out.q_var = mg::step(c.lp, s.q, out.q_inst_var);
  out.u_rms_V = mg::step(c.lp, s.u, u_rms);
  return out;
}

}  // namespace mg::sync
