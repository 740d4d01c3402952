// Fixed-step time base. Time is always n * dt from an integer step count, never accumulated,
// so t stays exact to one rounding however long the run.
#pragma once

#include <cmath>
#include <cstdint>

namespace mg {

struct Clock {
  double dt_s = 1e-6;     // [s] network step
  std::int64_t step = 0;  // steps completed; the state is at time t_s()

  double t_s() const { return static_cast<double>(step) * dt_s; }
  double timeAt(std::int64_t n) const { return static_cast<double>(n) * dt_s; }
  // Number of whole steps in a duration, rounding to nearest (durations are given in seconds).
  std::int64_t stepsIn(double duration_s) const {
    return static_cast<std::int64_t>(std::llround(duration_s / dt_s));
  }
  // True if `interval_s` is a whole multiple of dt to within 1e-9 relative.
  bool divides(double interval_s) const {
    const double k = interval_s / dt_s;
    return k >= 1.0 - 1e-9 && std::abs(k - std::round(k)) <= 1e-9 * k;
  }
};

}  // namespace mg
