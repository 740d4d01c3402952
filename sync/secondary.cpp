#include "sync/secondary.h"

#include "core/error.h"
#include "sync/check.h"

namespace mg::sync {

SecondaryCoeffs makeCoeffs(const SecondaryParams& p, double ts_s) {
  ProblemList problems;
  detail::requireSampleTime(problems, "Secondary", ts_s);
  detail::requirePositive(problems, "SecondaryParams.f_nominal_Hz", p.f_nominal_Hz);
  detail::requireNonNegative(problems, "SecondaryParams.kp", p.kp);
  detail::requireNonNegative(problems, "SecondaryParams.ki_per_s", p.ki_per_s);
  detail::requirePositive(problems, "SecondaryParams.df_max_Hz", p.df_max_Hz);
  problems.throwIfAny();
  SecondaryCoeffs c;
  c.pi = mg::makeCoeffs(PiParams{p.kp, p.ki_per_s, -p.df_max_Hz, p.df_max_Hz}, ts_s);
  c.f_nominal_Hz = p.f_nominal_Hz;
  return c;
}

}  // namespace mg::sync
