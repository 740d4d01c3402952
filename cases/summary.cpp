// summary.json (summary.h): the run's header, and the metrics of its windows from each kind's
// own code (busesJson in cases/kinds/bus.cpp, invertersJson and sharingJson in inverter.cpp).
#include "cases/summary.h"

#include <algorithm>
#include <map>
#include <vector>

#include "cases/health.h"
#include "cases/metrics.h"
#include "cases/model.h"
#include "cases/outputs.h"
#include "core/format.h"

namespace mg::cases {

namespace {

// Reserved for summary.json when a run starts (outputs.h, reserveTextFile): the whole summary of
// a case of a few dozen inverters and windows; a larger one falls back to its short form on a
// full disk.
constexpr std::size_t kSummaryReserveBytes = 64 * 1024;

// What the shortening dropped and clipped (case_loader.h Shortening), by name and time.
Json shorteningJson(const Shortening& sh) {
  Json j = Json::object();
  j["t_end_s"] = sh.t_end_s;
  Json events = Json::array(), dropped = Json::array(), clipped = Json::array();
  for (const auto& e : sh.dropped_events) events.push_back({{"name", e.name}, {"t_s", e.t0_s}});
  for (const auto& w : sh.dropped_windows) {
    Json d = {{"name", w.window}, {"t0_s", w.t0_s}, {"t1_s", w.t1_s}};
    if (!w.why.empty()) d["why"] = w.why;
    dropped.push_back(std::move(d));
  }
  for (const auto& w : sh.clipped_windows)
    clipped.push_back(
        {{"name", w.window}, {"t0_s", w.t0_s}, {"t1_s", sh.t_end_s}, {"t1_s_case", w.t1_s}});
  j["dropped_events"] = std::move(events);
  j["dropped_windows"] = std::move(dropped);
  j["clipped_windows"] = std::move(clipped);
  return j;
}

}  // namespace

Json Model::metricsJson(std::int64_t reached) const {
  // Only windows the run got through; a failed run reports the windows it completed.
  if (reached < 0) reached = solver->clock().step;
  SharingByWindow sharing;
  Json out = Json::object();
  out["inverters"] = invertersJson(*this, reached, sharing);
  out["buses"] = busesJson(*this, reached);
  out["faults"] = faultsJson(*this, reached);
  out["branches"] = branchesJson(*this, reached);
  out["sharing"] = sharingJson(*this, sharing);
  return out;
}

Json runSummary(const Model& m, const std::string& status, const std::string& error,
                const Json& divergence, double wall_s, bool* metrics_ok, std::int64_t reached) {
  const auto& so = m.spec.solver();
  Json s = Json::object();
  s["case"] = m.spec.metadata().name();
  s["status"] = status;
  if (!error.empty()) s["error"] = error;
  if (!divergence.is_null()) s["divergence"] = divergence;
  s["dt_s"] = so.dt_s();
  s["t_end_s"] = so.t_end_s();
  // Times and ratios for people: nine significant digits (core/format.h forPeople); the time
  // reached is steps * dt_s, exactly, in "steps".
  s["t_reached_s"] = significant(m.solver->t_s(), kPeopleDigits);
  s["steps"] = m.solver->clock().step;
  s["wall_s"] = significant(wall_s, kPeopleDigits);
  s["realtime_factor"] = wall_s > 0 ? significant(m.solver->t_s() / wall_s, kPeopleDigits) : 0.0;
  s["threads"] = so.threads();
  s["factorizations"] = m.solver->factorizations();
  s["refactorizations"] = m.solver->refactorizations();
  s["topology_changes"] = m.solver->topologyChanges();
  Json overrides = Json::array();
  for (const auto& o : m.overrides) overrides.push_back(o);
  s["overrides"] = std::move(overrides);
  if (!m.shortening.empty()) {
    s["notes"] = Json::array({m.shortening.note()});
    s["shortened"] = shorteningJson(m.shortening);
  }
  *metrics_ok = true;
  try {
    Json metrics = m.metricsJson(reached);
    s["inverters"] = std::move(metrics["inverters"]);
    s["buses"] = std::move(metrics["buses"]);
    s["faults"] = std::move(metrics["faults"]);
    s["branches"] = std::move(metrics["branches"]);
    if (!metrics["sharing"].empty()) s["sharing"] = std::move(metrics["sharing"]);
    s["health"] = healthJson(m, s["inverters"]);
  } catch (const std::exception& e) {
    s["status"] = "failed";
    s["error"] = std::string("metrics: ") + e.what();
    *metrics_ok = false;
  }
  return s;
}

void reserveSummary(const std::string& path, const std::string& case_name) {
  Json start = Json::object();
  start["case"] = case_name;
  start["status"] = "running";
  start["note"] =
      "written when the run started and replaced when it ends: a run that still says "
      "running was killed (SIGKILL, a second Ctrl-C, power loss)";
  reserveTextFile(path, jsonText(start), kSummaryReserveBytes);
}

std::string shortSummary(const Json& s, const std::string& why) {
  Json brief = Json::object();
  for (const char* key : {"case", "status", "t_reached_s", "steps"}) brief[key] = s.at(key);
  brief["error"] = why;
  return jsonText(brief);
}

}  // namespace mg::cases
