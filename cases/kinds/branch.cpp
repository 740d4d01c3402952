// Branches' window metrics: the faults, and the lines, breakers, sources, loads and transformers
// with a probe
// (metrics::branchWindow), and the buses' voltage series they and the probed buses' sequence
// voltages need. Each kind's file says which currents and buses its element has (tapLine in
// line.cpp, ...); this file keeps their series and writes summary.json's "faults" and "branches".
#include <algorithm>
#include <cmath>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "cases/kinds.h"
#include "cases/metrics.h"
#include "cases/model.h"

namespace mg::cases {

namespace {

int busIndex(const Case& c, const std::string& name) {
  for (int b = 0; b < c.buses_size(); ++b)
    if (c.buses(b).name() == name) return b;
  return -1;
}

// The series of bus b's three voltages in the window, added the first time it is asked for.
void keepBusVoltages(const Model& m, WindowPlan& plan, int b) {
  if (b < 0 || plan.bus_voltages.count(b)) return;
  const auto& nodes = m.net->bus(m.spec.buses(b).name()).nodes;
  std::array<int, 3> ids{};
  for (int k = 0; k < 3; ++k) ids[k] = plan.tap.add(m.solver->voltagePtr(nodes[k]));
  plan.bus_voltages[b] = ids;
}

// The sample of the window from which the dc offset counts: the first fault_apply in [t0, t1)
// (of `fault` only, when given), else its first sample.
std::int64_t applicationSample(const Model& m, const WindowPlan& plan, const std::string& fault) {
  std::int64_t best = 0;
  bool found = false;
  for (const auto& e : m.spec.events()) {
    if (e.action_case() != Event::kFaultApply || (!fault.empty() && e.fault_apply() != fault))
      continue;
    const std::int64_t n = std::llround(e.t_s() / m.dt);
    if (n < plan.tap.n0 || n >= plan.tap.n1) continue;  // at t1: the next window's
    if (!found || n - plan.tap.n0 < best) best = n - plan.tap.n0;
    found = true;
  }
  return best;
}

// The elements of `kind` the case probes (Model::probes, parsed once: parsing them again per bus
// made planning a 10000-inverter case's windows take seconds, every probe listing every element
// of its kind).
std::vector<std::string> probedNames(const Model& m, const ProbeKind* kind) {
  std::vector<std::string> out;
  for (const ProbeSpec& p : m.probes)
    if (p.kind == kind && std::find(out.begin(), out.end(), p.element) == out.end())
      out.push_back(p.element);
  return out;
}

Json triple(const std::array<double, 3>& x) {
  Json list = Json::array();
  for (double v : x) list.push_back(numberOrNull(v));
  return list;
}

// The window's series of a branch's currents (signed; 0 A where it has none) and end voltages.
struct BranchSeries {
  std::array<std::vector<double>, 3> i;
  metrics::BranchSamples s;
};
bool isTwoEnded(const char* kind) {
  return std::string(kind) == "line" || std::string(kind) == "transformer";
}
void branchSeries(const WindowPlan& w, const WindowPlan::BranchTap& t, BranchSeries& out) {
  const auto n = static_cast<std::size_t>(w.tap.length());
  for (int k = 0; k < 3; ++k) {
    out.i[k].assign(n, 0.0);
    if (t.i[k] >= 0) {
      const auto x = w.tap.span(t.i[k]);
      for (std::size_t j = 0; j < x.size() && j < n; ++j) out.i[k][j] = t.sign[k] * x[j];
    }
    out.s.i[k] = out.i[k];
    if (t.i_to[k] >= 0) out.s.i_to[k] = w.tap.span(t.i_to[k]);
  }
  const auto* from = busVoltageSeries(w, t.from);
  const auto* to = busVoltageSeries(w, t.to);
  for (int k = 0; k < 3; ++k) {
    if (from) out.s.v_from[k] = w.tap.span((*from)[k]);
    if (to) out.s.v_to[k] = w.tap.span((*to)[k]);
  }
  out.s.dc_from = static_cast<std::size_t>(std::max<std::int64_t>(t.dc_from, 0));
}

Json branchWindowJson(const Model& m, const WindowPlan& w, const WindowPlan::BranchTap& t) {
  BranchSeries series;
  branchSeries(w, t, series);
  const metrics::BranchWindow r = metrics::branchWindow(series.s, m.dt, m.spec.f_nominal_hz());
  Json j = Json::object();
  j["name"] = w.spec->name();
  j["t0_s"] = w.spec->t0_s();
  j["t1_s"] = w.spec->t1_s();
  j["f_Hz"] = numberOrNull(r.f_Hz);
  j["i_rms_A"] = triple(r.i_rms_A);
  j["i_peak_A"] = triple(r.i_peak_A);
  j["dc_offset_A"] = triple(r.dc_offset_A);
  j["dc_from_s"] = static_cast<double>(w.tap.n0 + t.dc_from) * m.dt;
  sequenceJson(r.sequence, "i", "A", j);
  if (std::string(t.kind) == "transformer") {
    // Winding 2's line currents into bus `to` (i: winding 1's, drawn from bus `from`).
    j["i_to_rms_A"] = triple(r.i_to_rms_A);
    sequenceJson(r.sequence_to, "i_to", "A", j);
  }
  if (std::string(t.kind) == "load") {
    // Per phase, at its bus: P the mean of v_k i_k, Q the fundamental Im(V_k conj I_k), over the
    // window's whole cycles (metrics::branchPower per phase; a delta's legs' powers split
    // between their two phases as the phase currents carry them).
    const auto ph = metrics::phasePowers(series.s, m.dt, r.f_Hz);
    j["p_phase_W"] = triple(ph[0]);
    j["q_phase_var"] = triple(ph[1]);
  }
  if (isTwoEnded(t.kind)) {
    j["p_from_W"] = numberOrNull(r.p_from_W);
    j["q_from_var"] = numberOrNull(r.q_from_var);
    j["p_to_W"] = numberOrNull(r.p_to_W);
    j["q_to_var"] = numberOrNull(r.q_to_var);
  } else {
    j["p_W"] = numberOrNull(r.p_from_W);
    j["q_var"] = numberOrNull(r.q_from_var);
  }
  return j;
}

// The branches of kind `kind` (or of every kind but it, `others`), in the case's order.
Json branchList(const Model& m, std::int64_t reached, const std::string& kind, bool others) {
  std::vector<std::pair<std::string, const char*>> names;  // in the order first tapped
  std::unordered_map<std::string, std::size_t> index;      // name -> its place in names
  for (const auto& w : m.windows)
    for (const auto& t : w.branches)
      if ((t.kind == kind) != others && index.emplace(t.name, names.size()).second)
        names.emplace_back(t.name, t.kind);
  // Each name's taps of its kind in the windows reached, in window and tap order.
  std::vector<std::vector<std::pair<const WindowPlan*, const WindowPlan::BranchTap*>>> taps(
      names.size());
  for (const auto& w : m.windows) {
    if (w.tap.n1 > reached) continue;
    for (const auto& t : w.branches) {
      const auto it = index.find(t.name);
      if (it != index.end() && t.kind == std::string(names[it->second].second))
        taps[it->second].emplace_back(&w, &t);
    }
  }
  Json list = Json::array();
  for (std::size_t i = 0; i < names.size(); ++i) {
    Json b = Json::object();
    b["name"] = names[i].first;
    if (others) b["kind"] = names[i].second;
    Json windows = Json::array();
    for (const auto& [w, t] : taps[i]) windows.push_back(branchWindowJson(m, *w, *t));
    b["windows"] = std::move(windows);
    list.push_back(std::move(b));
  }
  return list;
}

}  // namespace

// An angle is null where its component is below 1e-9 of the largest of the three (rounding,
// e.g. the I0 of a three-wire branch: no angle to speak of).
void sequenceJson(const metrics::Sequence& s, const char* q, const char* unit, Json& j) {
  const std::string name(q);
  const std::pair<const char*, std::complex<double>> parts[] = {
      {"0", s.zero}, {"1", s.positive}, {"2", s.negative}};
  const double largest = std::max({std::abs(s.zero), std::abs(s.positive), std::abs(s.negative)});
  for (const auto& [k, x] : parts) {
    j[name + k + "_" + unit] = numberOrNull(std::abs(x));
    j[name + k + "_deg"] =
        numberOrNull(std::abs(x) > 1e-9 * largest ? metrics::angleDeg(x) : metrics::kNaN);
  }
}

const std::array<int, 3>* busVoltageSeries(const WindowPlan& w, int bus) {
  const auto it = w.bus_voltages.find(bus);
  return it == w.bus_voltages.end() ? nullptr : &it->second;
}

bool probedBus(const Model& m, const std::string& bus) {
  const auto names = probedNames(m, &kBusProbe);
  return std::find(names.begin(), names.end(), bus) != names.end();
}

void addBranchTap(const Model& m, WindowPlan& plan, const BranchCurrents& c) {
  WindowPlan::BranchTap t;
  t.kind = c.kind;
  t.name = c.name;
  for (int k = 0; k < 3; ++k) {
    if (c.i[k] != nullptr) t.i[k] = plan.tap.add(c.i[k]);
    if (c.i_to[k] != nullptr) t.i_to[k] = plan.tap.add(c.i_to[k]);
    t.sign[k] = c.sign[k];
  }
  t.from = busIndex(m.spec, c.from);
  t.to = c.to.empty() ? -1 : busIndex(m.spec, c.to);
  keepBusVoltages(m, plan, t.from);
  keepBusVoltages(m, plan, t.to);
  t.dc_from = applicationSample(m, plan, std::string(c.kind) == "fault" ? c.name : "");
  plan.branches.push_back(std::move(t));
}

void tapBranches(const Model& m, WindowPlan& plan,
                 const std::function<bool(const std::string&)>& wanted) {
  for (const auto& f : m.spec.faults())
    if (wanted(f.name())) addBranchTap(m, plan, faultCurrents(m, f.name()));
  const std::pair<const ProbeKind*, BranchCurrents (*)(const Model&, const std::string&)> kinds[] =
      {{&kLineProbe, lineCurrents},
       {&kBreakerProbe, breakerCurrents},
       {&kSourceProbe, sourceCurrents},
       {&kLoadProbe, loadCurrents},
       {&kTransformerProbe, transformerCurrents}};
  for (const auto& [probe, currents] : kinds)
    for (const std::string& name : probedNames(m, probe))
      if (wanted(name)) addBranchTap(m, plan, currents(m, name));
  for (int b = 0; b < m.spec.buses_size(); ++b)
    if (wanted(m.spec.buses(b).name()) && probedBus(m, m.spec.buses(b).name()))
      keepBusVoltages(m, plan, b);
}

Json faultsJson(const Model& m, std::int64_t reached) {
  return branchList(m, reached, "fault", false);
}

Json branchesJson(const Model& m, std::int64_t reached) {
  return branchList(m, reached, "fault", true);
}

}  // namespace mg::cases
