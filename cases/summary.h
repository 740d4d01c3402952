// summary.json (build.h): what a run reports, in the order it is written.
#pragma once

#include <cstdint>
#include <string>

#include "cases/json.h"

namespace mg::cases {

struct Model;

// The whole summary of a run that ended with `status` ("ok", "failed", "diverged",
// "interrupted") and `error` (empty if none) after `wall_s` of wall time: the run's header, its
// overrides, and the metrics of every window it completed (inverters, buses, sharing). A failure
// to compute the metrics makes the status "failed" and clears *metrics_ok. `reached`: the step
// the windows are reported up to (-1: the step the run reached; kAllWindows: every window, as
// the shape of the summary before a run, Simulation::summaryShape).
inline constexpr std::int64_t kAllWindows = INT64_MAX;
Json runSummary(const Model& m, const std::string& status, const std::string& error,
                const Json& divergence, double wall_s, bool* metrics_ok, std::int64_t reached = -1);

// summary.json first, with room reserved for the final one (outputs.h), so a disk that fills up
// later still leaves a summary saying what happened; a killed process leaves this one.
void reserveSummary(const std::string& path, const std::string& case_name);

// The summary's short form, for a full disk where the whole one does not fit the reservation.
std::string shortSummary(const Json& s, const std::string& why);

}  // namespace mg::cases
