// summary.json (summary.h): the run's header and the metrics of its windows, read from the
// model's taps (cases/model.h, cases/window_tap.h).
#include "cases/summary.h"

#include <algorithm>
#include <map>
#include <vector>

#include "cases/metrics.h"
#include "cases/model.h"
#include "cases/outputs.h"

namespace mg::cases {

namespace {

// Reserved for summary.json when a run starts (outputs.h, reserveTextFile): the whole summary of
// a case of a few dozen inverters and windows; a larger one falls back to its short form on a
// full disk.
constexpr std::size_t kSummaryReserveBytes = 64 * 1024;

Json triple(const std::array<double, 3>& x) {
  Json list = Json::array();
  for (double v : x) list.push_back(numberOrNull(v));
  return list;
}

// A bus's window (metrics::busWindow), from the running reductions of the tap.
Json busWindowJson(const WindowPlan& w, const WindowPlan::BusTap& t) {
  metrics::BusWindow r;
  for (int k = 0; k < 3; ++k) {
    r.v_rms_V[k] = w.tap.sum(t.v_sum[k]).rms();
    r.v_peak_V[k] = w.tap.peak(t.v_peak[k]).value();
  }
  Json j = Json::object();
  j["name"] = w.spec->name();
  j["v_rms_V"] = triple(r.v_rms_V);
  j["v_peak_V"] = triple(r.v_peak_V);
  return j;
}

Json busesJson(const Model& m, std::int64_t reached) {
  Json buses = Json::array();
  for (int b = 0; b < m.spec.buses_size(); ++b) {
    Json bus = Json::object();
    bus["name"] = m.spec.buses(b).name();
    Json list = Json::array();
    for (const auto& w : m.windows) {
      if (w.tap.n1 > reached) continue;
      for (const auto& t : w.buses)
        if (t.bus == b) list.push_back(busWindowJson(w, t));
    }
    bus["windows"] = std::move(list);
    buses.push_back(std::move(bus));
  }
  return buses;
}

// metrics::inverterWindow on the series the tap keeps (u_o, the outer loop's f); the metrics of
// e, i_f, margin, p and q from its running reductions, which give the same.
metrics::InverterWindow inverterWindow(const Model& m, const WindowPlan& w,
                                       const WindowPlan::InverterTap& t) {
  const double dt = m.dt;
  metrics::InverterSamples s;
  for (int k = 0; k < 3; ++k) s.uo[k] = w.tap.span(t.uo[k]);
  if (t.f_outer >= 0) s.f_outer = w.tap.span(t.f_outer);
  s.rocof_window_s = w.spec->rocof_window_s();
  s.transitions = t.transitions;
  const double len = static_cast<double>(w.tap.n1 - w.tap.n0) * dt;
  const double band = w.spec->has_band_v() ? w.spec->band_v() : metrics::kNaN;
  auto r = metrics::inverterWindow(s, dt, len, m.bank->params(t.inv).reference.f_Hz, band);
  double i_peak = 0.0;
  for (int k = 0; k < 3; ++k) {
    auto& ph = r.phases[k];
    const auto& e = w.tap.error(t.e[k]);
    ph.e_rms_V = e.sum.rms();
    ph.e_peak_V = e.peak.value();
    // Without a line span (a window under a cycle) the fundamental is not computed: NaN.
    ph.e_line_V = e.fundamental.amplitude();
    ph.precision_margin_min_V = w.tap.minimum(t.margin_min[k]).value();
    ph.settle_s = band > 0 ? e.settle.value(dt) : metrics::kNaN;
    i_peak = std::max(i_peak, w.tap.peak(t.i_f_peak[k]).value());
  }
  r.p_W = w.tap.sum(t.p).mean();
  r.q_var = w.tap.sum(t.q).mean();
  r.i_peak_A = w.tap.peak(t.i_f_peak[0]).n == 0 ? metrics::kNaN : i_peak;
  return r;
}

Json phasesJson(const metrics::InverterWindow& r) {
  Json phases = Json::array();
  for (int k = 0; k < 3; ++k) {
    const auto& ph = r.phases[k];
    Json pj = Json::object();
    pj["phase"] = std::string(1, "abc"[k]);
    pj["e_rms_V"] = numberOrNull(ph.e_rms_V);
    pj["e_peak_V"] = numberOrNull(ph.e_peak_V);
    pj["e_line_V"] = numberOrNull(ph.e_line_V);
    pj["thd_pct"] = numberOrNull(ph.thd_pct);
    pj["fsw_Hz"] = numberOrNull(ph.fsw_Hz);
    pj["precision_margin_min_V"] = numberOrNull(ph.precision_margin_min_V);
    pj["settle_s"] = numberOrNull(ph.settle_s);
    phases.push_back(std::move(pj));
  }
  return phases;
}

// Per window, the droop and VSM units' P, Q and ratings, for the sharing error.
struct Sharing {
  std::vector<std::string> names;
  std::vector<double> p, q, s;
};
using SharingByWindow = std::map<std::string, Sharing>;

// Inverter `i`'s window; a unit with a droop or VSM outer loop joins the window's sharing.
Json inverterWindowJson(const Model& m, int i, const WindowPlan& w,
                        const WindowPlan::InverterTap& t, SharingByWindow& sharing) {
  const metrics::InverterWindow r = inverterWindow(m, w, t);
  Json wj = Json::object();
  wj["name"] = w.spec->name();
  wj["t0_s"] = w.spec->t0_s();
  wj["t1_s"] = w.spec->t1_s();
  wj["phases"] = phasesJson(r);
  wj["p_W"] = numberOrNull(r.p_W);
  wj["q_var"] = numberOrNull(r.q_var);
  wj["f_Hz"] = numberOrNull(r.f_Hz);
  wj["i_peak_A"] = numberOrNull(r.i_peak_A);
  if (t.f_outer < 0) return wj;
  const double s_n = m.spec.inverters(i).outer_loop().s_rated_va();
  wj["p_pu"] = numberOrNull(r.p_W / s_n);
  wj["q_pu"] = numberOrNull(r.q_var / s_n);
  wj["f_nadir_Hz"] = numberOrNull(r.f_nadir_Hz);
  wj["f_nadir_t_s"] = numberOrNull(r.f_nadir_t_s);
  wj["rocof_Hz_per_s"] = numberOrNull(r.rocof_Hz_per_s);
  wj["rocof_window_s"] = w.spec->rocof_window_s();
  if (m.spec.inverters(i).outer_loop().mode() != OuterLoop::ISOCHRONOUS) {
    auto& sh = sharing[w.spec->name()];
    sh.names.push_back(m.bank->params(i).name);
    sh.p.push_back(r.p_W);
    sh.q.push_back(r.q_var);
    sh.s.push_back(s_n);
  }
  return wj;
}

Json invertersJson(const Model& m, std::int64_t reached, SharingByWindow& sharing) {
  Json inverters = Json::array();
  for (int i = 0; i < m.spec.inverters_size(); ++i) {
    const auto& p = m.bank->params(i);
    Json j = Json::object();
    j["name"] = p.name;
    j["controller"] = inv::toString(p.controller);
    j["fidelity"] = inv::toString(p.fidelity);
    j["vdc_min_precision_V"] = numberOrNull(m.bank->predictedMinVdc(i));
    Json list = Json::array();
    for (const auto& w : m.windows) {
      if (w.tap.n1 > reached) continue;
      for (const auto& t : w.inverters)
        if (t.inv == i) list.push_back(inverterWindowJson(m, i, w, t, sharing));
    }
    j["windows"] = std::move(list);
    inverters.push_back(std::move(j));
  }
  return inverters;
}

Json sharingJson(const Model& m, const SharingByWindow& sharing) {
  Json sharing_list = Json::array();
  for (const auto& w : m.windows) {
    auto it = sharing.find(w.spec->name());
    if (it == sharing.end() || it->second.names.size() < 2) continue;
    Json j = Json::object();
    j["window"] = w.spec->name();
    Json names = Json::array();
    for (const auto& n : it->second.names) names.push_back(n);
    j["inverters"] = std::move(names);
    j["p_error"] = numberOrNull(metrics::sharingError(it->second.p, it->second.s));
    j["q_error"] = numberOrNull(metrics::sharingError(it->second.q, it->second.s));
    sharing_list.push_back(std::move(j));
  }
  return sharing_list;
}

}  // namespace

Json Model::metricsJson() const {
  // Only windows the run got through; a failed run reports the windows it completed.
  const std::int64_t reached = solver->clock().step;
  SharingByWindow sharing;
  Json out = Json::object();
  out["inverters"] = invertersJson(*this, reached, sharing);
  out["buses"] = busesJson(*this, reached);
  out["sharing"] = sharingJson(*this, sharing);
  return out;
}

Json runSummary(const Model& m, const std::string& status, const std::string& error,
                const Json& divergence, double wall_s, bool* metrics_ok) {
  const auto& so = m.spec.solver();
  Json s = Json::object();
  s["case"] = m.spec.metadata().name();
  s["status"] = status;
  if (!error.empty()) s["error"] = error;
  if (!divergence.is_null()) s["divergence"] = divergence;
  s["dt_s"] = so.dt_s();
  s["t_end_s"] = so.t_end_s();
  s["t_reached_s"] = m.solver->t_s();
  s["steps"] = m.solver->clock().step;
  s["wall_s"] = wall_s;
  s["realtime_factor"] = wall_s > 0 ? m.solver->t_s() / wall_s : 0.0;
  s["threads"] = so.threads();
  s["factorizations"] = m.solver->factorizations();
  s["refactorizations"] = m.solver->refactorizations();
  s["topology_changes"] = m.solver->topologyChanges();
  Json overrides = Json::array();
  for (const auto& o : m.overrides) overrides.push_back(o);
  s["overrides"] = std::move(overrides);
  *metrics_ok = true;
  try {
    Json metrics = m.metricsJson();
    s["inverters"] = std::move(metrics["inverters"]);
    s["buses"] = std::move(metrics["buses"]);
    if (!metrics["sharing"].empty()) s["sharing"] = std::move(metrics["sharing"]);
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
