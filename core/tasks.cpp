#include "core/tasks.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "core/error.h"
#include "core/format.h"

namespace mg {

Rate rateFor(std::string_view task, double period_s, const Clock& clock,
             std::int64_t offset_steps) {
  const std::string who = "task '" + std::string(task) + "': ";
  if (!(std::isfinite(clock.dt_s) && clock.dt_s > 0.0)) {
    throw InputError(who + "network step dt = " + shortest(clock.dt_s) +
                     " s is invalid: must be finite and > 0");
  }
  if (!(std::isfinite(period_s) && period_s > 0.0)) {
    throw InputError(who + "period " + shortest(period_s) +
                     " s is invalid: must be finite and > 0");
  }
  if (!clock.divides(period_s)) {
    const double k = period_s / clock.dt_s;
    const double below = std::max(1.0, std::floor(k));
    std::string msg =
        who + "period " + shortest(period_s) +
        " s is not a whole multiple of the network step dt = " + shortest(clock.dt_s) +
        " s; nearest valid periods: ";
    if (k < 1.0) {
      msg += shortest(clock.dt_s) + " s";
    } else {
      msg += shortest(below * clock.dt_s) + " s or " + shortest((below + 1.0) * clock.dt_s) + " s";
    }
    throw InputError(msg);
  }
  Rate rate;
  rate.every = clock.stepsIn(period_s);
  if (offset_steps < 0 || offset_steps >= rate.every) {
    throw InputError(who + "offset " + std::to_string(offset_steps) +
                     " steps is invalid: must be in [0, " + std::to_string(rate.every - 1) +
                     "] for a period of " + std::to_string(rate.every) + " steps");
  }
  rate.offset = offset_steps;
  return rate;
}

}  // namespace mg
