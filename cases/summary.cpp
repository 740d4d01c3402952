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
  for (double v : x) list.push(Json::numberOrNull(v));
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
  j.set("name", w.spec->name());
  j.set("v_rms_V", triple(r.v_rms_V));
  j.set("v_peak_V", triple(r.v_peak_V));
  return j;
}

Json busesJson(const Model& m, std::int64_t reached) {
  Json buses = Json::array();
  for (int b = 0; b < m.spec.buses_size(); ++b) {
    Json bus = Json::object();
    bus.set("name", m.spec.buses(b).name());
    Json list = Json::array();
    for (const auto& w : m.windows) {
      if (w.tap.n1 > reached) continue;
      for (const auto& t : w.buses)
        if (t.bus == b) list.push(busWindowJson(w, t));
    }
    bus.set("windows", std::move(list));
    buses.push(std::move(bus));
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
    pj.set("phase", std::string(1, "abc"[k]));
    pj.set("e_rms_V", Json::numberOrNull(ph.e_rms_V));
    pj.set("e_peak_V", Json::numberOrNull(ph.e_peak_V));
    pj.set("e_line_V", Json::numberOrNull(ph.e_line_V));
    pj.set("thd_pct", Json::numberOrNull(ph.thd_pct));
    pj.set("fsw_Hz", Json::numberOrNull(ph.fsw_Hz));
    pj.set("precision_margin_min_V", Json::numberOrNull(ph.precision_margin_min_V));
    pj.set("settle_s", Json::numberOrNull(ph.settle_s));
    phases.push(std::move(pj));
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
  wj.set("name", w.spec->name());
  wj.set("t0_s", w.spec->t0_s());
  wj.set("t1_s", w.spec->t1_s());
  wj.set("phases", phasesJson(r));
  wj.set("p_W", Json::numberOrNull(r.p_W));
  wj.set("q_var", Json::numberOrNull(r.q_var));
  wj.set("f_Hz", Json::numberOrNull(r.f_Hz));
  wj.set("i_peak_A", Json::numberOrNull(r.i_peak_A));
  if (t.f_outer < 0) return wj;
  const double s_n = m.spec.inverters(i).outer_loop().s_rated_va();
  wj.set("p_pu", Json::numberOrNull(r.p_W / s_n));
  wj.set("q_pu", Json::numberOrNull(r.q_var / s_n));
  wj.set("f_nadir_Hz", Json::numberOrNull(r.f_nadir_Hz));
  wj.set("f_nadir_t_s", Json::numberOrNull(r.f_nadir_t_s));
  wj.set("rocof_Hz_per_s", Json::numberOrNull(r.rocof_Hz_per_s));
  wj.set("rocof_window_s", w.spec->rocof_window_s());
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
    j.set("name", p.name);
    j.set("controller", inv::toString(p.controller));
    j.set("fidelity", inv::toString(p.fidelity));
    j.set("vdc_min_precision_V", Json::numberOrNull(m.bank->predictedMinVdc(i)));
    Json list = Json::array();
    for (const auto& w : m.windows) {
      if (w.tap.n1 > reached) continue;
      for (const auto& t : w.inverters)
        if (t.inv == i) list.push(inverterWindowJson(m, i, w, t, sharing));
    }
    j.set("windows", std::move(list));
    inverters.push(std::move(j));
  }
  return inverters;
}

Json sharingJson(const Model& m, const SharingByWindow& sharing) {
  Json sharing_list = Json::array();
  for (const auto& w : m.windows) {
    auto it = sharing.find(w.spec->name());
    if (it == sharing.end() || it->second.names.size() < 2) continue;
    Json j = Json::object();
    j.set("window", w.spec->name());
    Json names = Json::array();
    for (const auto& n : it->second.names) names.push(n);
    j.set("inverters", std::move(names));
    j.set("p_error", Json::numberOrNull(metrics::sharingError(it->second.p, it->second.s)));
    j.set("q_error", Json::numberOrNull(metrics::sharingError(it->second.q, it->second.s)));
    sharing_list.push(std::move(j));
  }
  return sharing_list;
}

}  // namespace

Json Model::metricsJson() const {
  // Only windows the run got through; a failed run reports the windows it completed.
  const std::int64_t reached = solver->clock().step;
  SharingByWindow sharing;
  Json out = Json::object();
  out.set("inverters", invertersJson(*this, reached, sharing));
  out.set("buses", busesJson(*this, reached));
  out.set("sharing", sharingJson(*this, sharing));
  return out;
}

Json runSummary(const Model& m, const std::string& status, const std::string& error,
                const Json& divergence, double wall_s, bool* metrics_ok) {
  const auto& so = m.spec.solver();
  Json s = Json::object();
  s.set("case", m.spec.metadata().name());
  s.set("status", status);
  if (!error.empty()) s.set("error", error);
  if (!divergence.isNull()) s.set("divergence", divergence);
  s.set("dt_s", so.dt_s());
  s.set("t_end_s", so.t_end_s());
  s.set("t_reached_s", m.solver->t_s());
  s.set("steps", m.solver->clock().step);
  s.set("wall_s", wall_s);
  s.set("realtime_factor", wall_s > 0 ? m.solver->t_s() / wall_s : 0.0);
  s.set("threads", so.threads());
  s.set("factorizations", m.solver->factorizations());
  s.set("refactorizations", m.solver->refactorizations());
  s.set("topology_changes", m.solver->topologyChanges());
  Json overrides = Json::array();
  for (const auto& o : m.overrides) overrides.push(o);
  s.set("overrides", std::move(overrides));
  *metrics_ok = true;
  try {
    Json metrics = m.metricsJson();
    s.set("inverters", *metrics.find("inverters"));
    s.set("buses", *metrics.find("buses"));
    if (!metrics.find("sharing")->items().empty()) s.set("sharing", *metrics.find("sharing"));
  } catch (const std::exception& e) {
    s.set("status", "failed");
    s.set("error", std::string("metrics: ") + e.what());
    *metrics_ok = false;
  }
  return s;
}

void reserveSummary(const std::string& path, const std::string& case_name) {
  Json start = Json::object();
  start.set("case", case_name);
  start.set("status", "running");
  start.set("note",
            "written when the run started and replaced when it ends: a run that still says "
            "running was killed (SIGKILL, a second Ctrl-C, power loss)");
  reserveTextFile(path, start.dump(), kSummaryReserveBytes);
}

std::string shortSummary(const Json& s, const std::string& why) {
  Json brief = Json::object();
  for (const char* key : {"case", "status", "t_reached_s", "steps"}) brief.set(key, *s.find(key));
  brief.set("error", why);
  return brief.dump();
}

}  // namespace mg::cases
