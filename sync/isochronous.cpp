#include "sync/isochronous.h"

#include "core/error.h"
#include "sync/check.h"

namespace mg::sync {

IsochronousCoeffs makeCoeffs(const IsochronousParams&, double ts_s) {
  ProblemList problems;
  detail::requireSampleTime(problems, "Isochronous", ts_s);
  problems.throwIfAny();
  return IsochronousCoeffs{ts_s};
}

}  // namespace mg::sync
