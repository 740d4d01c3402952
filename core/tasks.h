// Multi-rate scheduling on the integer network step n (time t = n dt, core/clock.h).
// A task with rate (every = k, offset = o) is due at the steps n with n mod k = o, i.e. at
// t = (o + m k) dt, m = 0, 1, ...; its period is k dt [s]. Offsets stagger tasks of the same
// rate across steps. due() is one integer remainder: no allocation, no floating point.
#pragma once

#include <cstdint>
#include <string_view>

#include "core/clock.h"

namespace mg {

struct Rate {
  std::int64_t every = 1;   // [steps] k >= 1
  std::int64_t offset = 0;  // [steps] o in [0, k)

  // `step` >= 0.
  constexpr bool due(std::int64_t step) const { return step % every == offset; }
  double period_s(const Clock& clock) const { return clock.timeAt(every); }
};

// The rate of task `task` running every `period_s` seconds on `clock`, offset by `offset_steps`
// network steps. Throws InputError naming the task if the period is not a whole multiple of
// clock.dt_s (saying the nearest valid periods) or the offset is outside [0, every).
Rate rateFor(std::string_view task, double period_s, const Clock& clock,
             std::int64_t offset_steps = 0);

}  // namespace mg
