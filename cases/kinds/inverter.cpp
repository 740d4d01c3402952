// Inverters: the grid-forming units of the inverter bank (inverters/inverter_bank.h), each with
// its filter, inner loop, modulation and dc link; an outer loop (cases/kinds/outer_loop.cpp) may
// drive its reference. Probed as `inv:<name>:<signal>` (inverters/inverter.h signals).
#include <algorithm>
#include <cstdint>
#include <memory>
#include <vector>

#include "cases/checker.h"
#include "cases/health.h"
#include "cases/inverter_params.h"
#include "cases/kinds.h"
#include "cases/metrics.h"
#include "cases/model.h"
#include "inverters/inverter.h"
#include "network/executor.h"
#include "network/solver.h"

namespace mg::cases {

namespace pb = google::protobuf;

namespace {

void validate(Checker& c) {
  const Case& s = c.spec();
  for (int i = 0; i < s.inverters_size(); ++i) {
    const auto& m = s.inverters(i);
    const P el = P()("inverters", i);
    const std::string lbl = Checker::label("inverter", "inverters", i, m.name());
    c.name(el, lbl, "inverter", m.name());
    c.bus(el, lbl, "bus", m.bus());
    if (m.name().empty() || m.bus().empty()) continue;  // reported above, in the case's words
    ProblemList list;
    inv::validate(toInverterParams(m), s.solver().dt_s(), list);
    for (const std::string& problem : list.items()) {
      // "inverter 'inv1': sampling.t_di_s = ... is invalid: ...": point at that field when it is
      // one of the case's.
      P at = el;
      const auto colon = problem.find("': ");
      const auto eq = problem.find(" = ", colon == std::string::npos ? 0 : colon);
      if (colon != std::string::npos && eq != std::string::npos) {
        if (const auto field = el.dotted(problem.substr(colon + 3, eq - colon - 3))) at = *field;
      }
      c.add(at, problem);
    }
  }
}

// The bank after the outer loops that drive it (sync/outer_loops.h ordering rule).
void build(Model& m) {
  if (m.spec.inverters_size() == 0) return;
  auto bank_owner = std::make_unique<inv::InverterBank>(*m.net, m.dt);
  for (const auto& i : m.spec.inverters()) bank_owner->add(toInverterParams(i));
  m.buildOuterLoops(bank_owner);
  m.bank = m.net->add(std::move(bank_owner));
  if (m.outer) m.outer->checkOrder(*m.net);
}

std::string signalNames() {
  std::string s;
  for (int k = 0; k < static_cast<int>(inv::Signal::kCount); ++k)
    s += (k ? ", " : "") + std::string(inv::signalName(static_cast<inv::Signal>(k)));
  return s;
}

std::string check(const Case&, const ProbeSpec& p) {
  try {
    const inv::Signal s = inv::signalFromName(p.quantity);
    if (!inv::perPhase(s) && p.phase >= 0)
      return "signal '" + p.quantity + "' is one per inverter; drop the phase";
  } catch (const InputError&) {
    return "no inverter signal '" + p.quantity + "' (signals: " + signalNames() + ")";
  }
  return "";
}

void resolve(const Model& m, const ProbeSpec& p, ChannelSink& out) {
  static const char* kPhase[3] = {"a", "b", "c"};
  const int k = m.bank->index(p.element);
  const inv::Signal s = inv::signalFromName(p.quantity);
  const std::string unit = inv::signalUnit(s);
  if (!inv::perPhase(s)) {
    out.push({inv::signalColumn(p.element, s, 0), m.bank->signal(k, s, 0), p.element, p.quantity,
              "", unit, p.element + "_" + p.quantity});
    return;
  }
  for (int ph = 0; ph < 3; ++ph) {
    if (p.phase >= 0 && p.phase != ph) continue;
    out.push({inv::signalColumn(p.element, s, ph), m.bank->signal(k, s, ph), p.element, p.quantity,
              kPhase[ph], unit, p.element + "_" + p.quantity});
  }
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

// Every reached window's inverter metrics, [window][tap] (empty for a window not reached),
// computed on the solver's threads where its steps ran on more than one: each tap's are its own,
// so the same bits on any (a window's u_o series make it 3 atan2 and hypot per inverter and
// sample, seconds for 10000 inverters).
std::vector<std::vector<metrics::InverterWindow>> inverterWindows(const Model& m,
                                                                  std::int64_t reached) {
  std::vector<std::vector<metrics::InverterWindow>> out(m.windows.size());
  net::Executor* ex = m.solver->parallelExecutor();
  for (std::size_t k = 0; k < m.windows.size(); ++k) {
    const WindowPlan& w = m.windows[k];
    if (w.tap.n1 > reached) continue;
    auto& r = out[k];
    r.resize(w.inverters.size());
    auto taps = [&](int begin, int end) {
      for (int j = begin; j < end; ++j)
        r[static_cast<std::size_t>(j)] = inverterWindow(m, w, w.inverters[j]);
    };
    const int n = static_cast<int>(w.inverters.size());
    if (ex != nullptr)
      ex->parallelFor(n, taps);
    else
      taps(0, n);
  }
  return out;
}

// Inverter `i`'s window (its metrics r); a unit with a droop or VSM outer loop joins the window's
// sharing.
Json inverterWindowJson(const Model& m, int i, const WindowPlan& w,
                        const WindowPlan::InverterTap& t, const metrics::InverterWindow& r,
                        SharingByWindow& sharing) {
  Json wj = Json::object();
  wj["name"] = w.spec->name();
  wj["t0_s"] = w.spec->t0_s();
  wj["t1_s"] = w.spec->t1_s();
  markClipped(m, w, wj);
  wj["phases"] = phasesJson(r);
  wj["p_W"] = numberOrNull(r.p_W);
  wj["q_var"] = numberOrNull(r.q_var);
  wj["f_Hz"] = numberOrNull(r.f_Hz);
  wj["i_peak_A"] = numberOrNull(r.i_peak_A);
  addWindowHealth(m, w, static_cast<int>(&t - w.inverters.data()), wj);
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

// Every field left out from inverters/inverter.h InverterParams' defaults (the paper's Table I).
void fill(Case& c, const CaseDefaults&) {
  if (c.inverters_size() == 0) return;
  Inverter defaults = fromInverterParams(inv::InverterParams{});
  defaults.clear_name();
  defaults.clear_bus();
  for (auto& i : *c.mutable_inverters()) mergeMissing(i, defaults);
}

// The filter capacitors' star point is grounded.
void connect(const Case& c, Topology& t) {
  for (const auto& i : c.inverters()) t.ground(i.bus());
}

}  // namespace

// A window's series and reductions of the inverter's signals (summary.json's inverter windows).
void tapInverter(const Model& m, WindowPlan& plan, int i, const WindowSpan& span) {
  const inv::InverterBank* bank = m.bank;
  WindowPlan::InverterTap t;
  t.inv = i;
  const double f_line = bank->params(i).reference.f_Hz;
  const std::size_t line = metrics::lineSpanSamples(span.length, span.dt_s, f_line);
  const std::int64_t from = span.lineFrom(f_line);
  for (int k = 0; k < 3; ++k) {
    t.uo[k] = plan.tap.add(bank->signal(i, inv::Signal::kUo, k));
    t.e[k] =
        plan.tap.addError(bank->signal(i, inv::Signal::kE, k), from, span.band_V, line > 0, f_line);
    t.i_f_peak[k] = plan.tap.addPeak(bank->signal(i, inv::Signal::kIf, k));
    t.margin_min[k] = plan.tap.addMinimum(bank->signal(i, inv::Signal::kMargin, k));
  }
  t.p = plan.tap.addSum(bank->signal(i, inv::Signal::kP), from);
  t.q = plan.tap.addSum(bank->signal(i, inv::Signal::kQ), from);
  t.cycle_steps = std::max<std::int64_t>(1, std::llround(1.0 / (f_line * span.dt_s)));
  t.p_cycles = plan.tap.addBlockMean(bank->signal(i, inv::Signal::kP), t.cycle_steps);
  t.q_cycles = plan.tap.addBlockMean(bank->signal(i, inv::Signal::kQ), t.cycle_steps);
  if (m.outer && m.outer->unitOf(i) >= 0)
    t.f_outer = plan.tap.add(m.outer->signal(m.outer->unitOf(i), sync::OuterSignal::kF));
  plan.inverters.push_back(t);
}

Json invertersJson(const Model& m, std::int64_t reached, SharingByWindow& sharing) {
  const auto results = inverterWindows(m, reached);
  // Each window's taps by inverter, in tap order (a stable counting sort): [window] the taps,
  // and where inverter i's begin.
  const int n = m.spec.inverters_size();
  std::vector<std::vector<int>> order(m.windows.size()), begin(m.windows.size());
  for (std::size_t k = 0; k < m.windows.size(); ++k) {
    const auto& taps = m.windows[k].inverters;
    auto& b = begin[k];
    b.assign(static_cast<std::size_t>(n) + 1, 0);
    for (const auto& t : taps) ++b[static_cast<std::size_t>(t.inv) + 1];
    for (std::size_t i = 1; i < b.size(); ++i) b[i] += b[i - 1];
    order[k].resize(taps.size());
    std::vector<int> next(b.begin(), b.end() - 1);
    for (std::size_t j = 0; j < taps.size(); ++j)
      order[k][static_cast<std::size_t>(next[static_cast<std::size_t>(taps[j].inv)]++)] =
          static_cast<int>(j);
  }
  Json inverters = Json::array();
  for (int i = 0; i < n; ++i) {
    const auto& p = m.bank->params(i);
    Json j = Json::object();
    j["name"] = p.name;
    j["controller"] = inv::toString(p.controller);
    j["fidelity"] = inv::toString(p.fidelity);
    j["vdc_min_precision_V"] = numberOrNull(m.bank->predictedMinVdc(i));
    Json list = Json::array();
    for (std::size_t k = 0; k < m.windows.size(); ++k) {
      const WindowPlan& w = m.windows[k];
      if (w.tap.n1 > reached) continue;
      const auto at = static_cast<std::size_t>(i);
      for (int q = begin[k][at]; q < begin[k][at + 1]; ++q) {
        const auto j = static_cast<std::size_t>(order[k][static_cast<std::size_t>(q)]);
        list.push_back(inverterWindowJson(m, i, w, w.inverters[j], results[k][j], sharing));
      }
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

const ElementKind kInverterKind{"inverters", "inverter", fill, validate, connect, nullptr, build};
const ProbeKind kInverterProbe{"inv", "inverters", "inverter", check, resolve};

}  // namespace mg::cases
