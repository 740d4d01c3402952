// Parameter checks shared by the sync controllers' makeCoeffs (internal to sync/).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>

#include "core/error.h"
#include "core/format.h"
#include "sync/types.h"

namespace mg::sync::detail {

// Adds "<field> = <value> is invalid: must be <valid>" unless ok.
inline void require(ProblemList& problems, bool ok, std::string_view field, double value,
                    std::string_view valid) {
  if (!ok) {
    problems.add(std::string(field) + " = " + shortest(value) + " is invalid: must be " +
                 std::string(valid));
  }
}

inline void requirePositive(ProblemList& problems, std::string_view field, double value) {
  require(problems, std::isfinite(value) && value > 0.0, field, value, "finite and > 0");
}

inline void requireNonNegative(ProblemList& problems, std::string_view field, double value) {
  require(problems, std::isfinite(value) && value >= 0.0, field, value, "finite and >= 0");
}

inline void requireSampleTime(ProblemList& problems, std::string_view who, double ts_s) {
  require(problems, std::isfinite(ts_s) && ts_s > 0.0, std::string(who) + " sample time Ts [s]",
          ts_s, "finite and > 0");
}

inline void requireRating(ProblemList& problems, std::string_view owner, const Rating& r) {
  const std::string o(owner);
  requirePositive(problems, o + ".s_rated_VA", r.s_rated_VA);
  requirePositive(problems, o + ".f_nominal_Hz", r.f_nominal_Hz);
  requirePositive(problems, o + ".e_nominal_V", r.e_nominal_V);
}

// Whole samples of ts_s in duration_s, rounded up (a dwell): ceil(duration / ts - 1e-9), held
// below 2^62 so the count converts to an int64 (a dwell of 1e30 s at 1e-30 s is never reached
// either way; the conversion of a larger double would be undefined).
inline std::int64_t samplesIn(double duration_s, double ts_s) {
  return static_cast<std::int64_t>(std::min(std::ceil(duration_s / ts_s - 1e-9), 0x1p62));
}

}  // namespace mg::sync::detail
