// Simulation's constructor: the network from the case, its events, the solver (one
// factorisation), every probe resolved to a pointer, the metric windows planned and the COMTRADE
// buffers reserved (build.h). The model it fills is cases/model.h.
#include "cases/build.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <set>
#include <utility>

#include "cases/inverter_params.h"
#include "cases/model.h"
#include "cases/outer_loop_params.h"
#include "core/error.h"

namespace mg::cases {

namespace {

constexpr double kRadPerDeg = std::numbers::pi / 180.0;

}  // namespace

namespace {

net::LoadParams toLoadParams(const Load& l, double f_nominal_Hz) {
  net::LoadParams p;
  p.p_W = l.p_w();
  p.q_var = l.q_var();
  p.v_ll_rms_V = l.v_ll_rms_v();
  p.f_Hz = f_nominal_Hz;
  p.connection = l.connection() == Load::DELTA           ? net::LoadConnection::kDelta
                 : l.connection() == Load::STAR_FLOATING ? net::LoadConnection::kStarFloating
                                                         : net::LoadConnection::kStarGrounded;
  p.arrangement = l.arrangement() == Load::SERIES ? net::LoadArrangement::kSeries
                                                  : net::LoadArrangement::kParallel;
  p.neutral_r_ohm = l.neutral_r_ohm();
  return p;
}

net::SourceParams toSourceParams(const Source& s) {
  net::SourceParams p;
  p.v_ll_rms_V = s.v_ll_rms_v();
  p.f_Hz = s.f_hz();
  p.phase_rad = s.phase_deg() * kRadPerDeg;
  p.r_ohm = s.r_ohm();
  p.l_H = s.l_h();
  return p;
}

net::SwitchParams toSwitchParams(const Breaker& b) {
  net::SwitchParams p;
  p.closed = b.closed();
  p.r_closed_ohm = b.r_closed_ohm();
  p.r_open_ohm = b.r_open_ohm();
  p.interrupt_at_zero = b.interrupt_at_zero();
  return p;
}

net::FaultParams toFaultParams(const Fault& f) {
  net::FaultParams p;
  using K = net::FaultParams::Kind;
  switch (f.kind()) {
    case Fault::LL:
      p.kind = K::kLl;
      break;
    case Fault::LLG:
      p.kind = K::kLlg;
      break;
    case Fault::THREE_PHASE:
      p.kind = K::kThreePhase;
      break;
    case Fault::THREE_PHASE_GROUND:
      p.kind = K::kThreePhaseGround;
      break;
    default:
      p.kind = K::kSlg;
      break;
  }
  p.phases = f.phases();
  p.r_fault_ohm = f.r_fault_ohm();
  p.interrupt_at_zero = f.interrupt_at_zero();
  return p;
}

// The loads that get a breaker in front: switched by an event, or whose current is probed.
std::set<std::string> switchedLoads(const Case& spec) {
  std::set<std::string> switched;
  for (const auto& e : spec.events()) {
    if (e.has_load_on()) switched.insert(e.load_on());
    if (e.has_load_off()) switched.insert(e.load_off());
  }
  for (const auto& p : parseProbes(spec, spec.probes(), "probes", nullptr))
    if (p.kind == "load") switched.insert(p.element);
  if (spec.has_comtrade())
    for (const auto& p :
         parseProbes(spec, spec.comtrade().channels(), "comtrade.channels", nullptr))
      if (p.kind == "load") switched.insert(p.element);
  return switched;
}

}  // namespace

void Model::buildNetwork() {
  net = std::make_unique<net::Network>(dt);
  for (const auto& b : spec.buses()) net->addBus(b.name());
  std::map<std::string, const LineType*> types;
  for (const auto& t : spec.line_types()) types[t.name()] = &t;
  for (const auto& l : spec.lines()) {
    const LineType* t = l.line_type().empty() ? nullptr : types.at(l.line_type());
    lines[l.name()] = net->addLine(l.name(), l.from(), l.to(),
                                   toLineParams(l, t, spec.f_nominal_hz()));
  }
  // A load gets a breaker in front when it is switched, starts off, or its current is probed.
  const std::set<std::string> switched = switchedLoads(spec);
  for (const auto& l : spec.loads()) {
    std::string bus = l.bus();
    if (switched.count(l.name()) || !l.connected()) {
      // Internal names hold a '.', which element names cannot, so they never collide.
      const std::string inner = l.name() + ".sw";
      net->addBus(inner);
      net::SwitchParams sp;
      sp.closed = l.connected();
      load_switches[l.name()] = net->addBreaker(l.name() + ".brk", bus, inner, sp);
      bus = inner;
    }
    net->addLoad(l.name(), bus, toLoadParams(l, spec.f_nominal_hz()));
  }
  for (const auto& s : spec.sources()) sources[s.name()] = net->addSource(s.name(), s.bus(), toSourceParams(s));
  for (const auto& b : spec.breakers())
    breakers[b.name()] = net->addBreaker(b.name(), b.from(), b.to(), toSwitchParams(b));
  for (const auto& f : spec.faults()) faults[f.name()] = net->addFault(f.name(), f.bus(), toFaultParams(f));
  if (spec.inverters_size() > 0) {
    auto bank_owner = std::make_unique<inv::InverterBank>(*net, dt);
    for (const auto& m : spec.inverters()) bank_owner->add(toInverterParams(m));
    buildOuterLoops(bank_owner);
    bank = net->add(std::move(bank_owner));
    if (outer) outer->checkOrder(*net);
  }
}

// The outer loops go into the network before the bank (sync/outer_loops.h ordering rule).
void Model::buildOuterLoops(std::unique_ptr<inv::InverterBank>& bank_owner) {
  if (!hasOuterLoops(spec)) return;
  outer_target = std::make_unique<sync::InverterBankTarget>(*bank_owner);
  auto loops =
      std::make_unique<sync::OuterLoops>("outer_loops", *outer_target, dt, toOuterLoopsParams(spec));
  for (int i = 0; i < spec.inverters_size(); ++i)
    if (hasOuterLoop(spec.inverters(i)))
      loops->add(toOuterLoopParams(spec.inverters(i), i, spec.f_nominal_hz()));
  if (spec.has_pcc()) {
    const auto& p = spec.pcc();
    const Breaker* b = nullptr;
    for (const auto& k : spec.breakers())
      if (k.name() == p.breaker()) b = &k;
    MG_ASSERT(b != nullptr);  // validated
    sync::PccParams pp;
    pp.grid_nodes = net->bus(p.grid_bus()).nodes;
    pp.local_nodes = net->bus(b->from() == p.grid_bus() ? b->to() : b->from()).nodes;
    pp.pll = toPllParams(p.pll(), spec.f_nominal_hz());
    pp.sync = toSynchroniserParams(p.synchroniser());
    pp.matching = p.matching();
    pp.auto_close = p.auto_close();
    loops->setPcc(pp, breakers.at(p.breaker()));
  }
  outer = net->add(std::move(loops));
}

void Model::scheduleEvents() {
  for (const auto& e : spec.events()) {
    MG_ASSERT(e.action_case() != Event::ACTION_NOT_SET);
    const std::string label = e.label().empty()
                                  ? Event::descriptor()->FindFieldByNumber(e.action_case())->name()
                                  : e.label();
    std::function<void(double)> action;
    switch (e.action_case()) {
      case Event::kSource: {
        net::ThreePhaseSource* s = sources.at(e.source().source());
        action = [s, c = e.source()](double t) {
          if (c.has_v_ll_rms_v()) s->setAmplitude(c.v_ll_rms_v());
          if (c.has_f_hz()) s->setFrequency(c.f_hz(), t);
          if (c.has_phase_deg()) s->setPhase(c.phase_deg() * kRadPerDeg);
        };
        break;
      }
      case Event::kLoadOn:
      case Event::kLoadOff: {
        net::SwitchGroup* g = load_switches.at(e.has_load_on() ? e.load_on() : e.load_off());
        const bool close = e.has_load_on();
        action = [g, close](double) { g->command(close); };
        break;
      }
      case Event::kBreakerOpen:
      case Event::kBreakerClose: {
        net::SwitchGroup* g =
            breakers.at(e.has_breaker_open() ? e.breaker_open() : e.breaker_close());
        const bool close = e.has_breaker_close();
        action = [g, close](double) { g->command(close); };
        break;
      }
      case Event::kFaultApply:
      case Event::kFaultClear: {
        net::SwitchGroup* g = faults.at(e.has_fault_apply() ? e.fault_apply() : e.fault_clear());
        const bool close = e.has_fault_apply();
        action = [g, close](double) { g->command(close); };
        break;
      }
      case Event::kDcStep: {
        inv::InverterBank* b = bank;
        const int k = b->index(e.dc_step().inverter());
        const double v = e.dc_step().v_dc_v();
        action = [b, k, v](double) { b->setDcVoltage(k, v); };
        break;
      }
      case Event::kDcRamp: {
        inv::InverterBank* b = bank;
        const int k = b->index(e.dc_ramp().inverter());
        const double v = e.dc_ramp().v_dc_v(), len = e.dc_ramp().duration_s();
        action = [b, k, v, len](double t) { b->rampDcVoltage(k, v, t, len); };
        break;
      }
      case Event::kReference: {
        inv::InverterBank* b = bank;
        const int k = b->index(e.reference().inverter());
        action = [b, k, c = e.reference()](double t) {
          if (c.has_v_rms_v()) b->setMagnitude(k, c.v_rms_v());
          if (c.has_f_hz()) b->setFrequency(k, c.f_hz(), t);
          if (c.has_phase_deg()) b->setPhase(k, c.phase_deg() * kRadPerDeg);
        };
        break;
      }
      case Event::ACTION_NOT_SET:
        MG_ASSERT(false);  // validation rejects an event without an action
    }
    net->schedule(e.t_s(), label, std::move(action));
  }
}

std::vector<Channel> Model::resolve(const std::vector<ProbeSpec>& probes) const {
  std::vector<Channel> out;
  std::set<std::string> seen;
  static const char* kPhase[3] = {"a", "b", "c"};
  auto push = [&](Channel c) {
    if (seen.insert(c.column).second) out.push_back(std::move(c));
  };
  auto three = [&](const ProbeSpec& p, const std::string& unit, auto pointer) {
    for (int k = 0; k < 3; ++k) {
      if (p.phase >= 0 && p.phase != k) continue;
      push({p.element + "_" + p.quantity + "_" + kPhase[k] + "_" + unit, pointer(k), p.element,
            p.quantity, kPhase[k], unit, p.element + "_" + p.quantity});
    }
  };
  for (const auto& p : probes) {
    if (p.kind == "bus") {
      const auto& nodes = net->bus(p.element).nodes;
      three(p, "V", [&](int k) { return solver->voltagePtr(nodes[k]); });
    } else if (p.kind == "line") {
      const net::LineProbe& l = lines.at(p.element);
      three(p, "A", [&](int k) { return l.currentPtr(k); });
    } else if (p.kind == "source") {
      auto* s = sources.at(p.element);
      three(p, "A", [&](int k) { return s->currentPtr(k); });
    } else if (p.kind == "breaker" || p.kind == "load") {
      auto* g = p.kind == "breaker" ? breakers.at(p.element) : load_switches.at(p.element);
      three(p, "A", [&](int k) { return g->poles[k]->currentPtr(); });
    } else if (p.kind == "fault") {
      const auto* g = faults.at(p.element);
      for (const net::Switch* pole : g->poles) {
        const std::string& n = pole->name();
        const std::string label = n.substr(n.rfind('.') + 1);
        push({p.element + "_i_" + label + "_A", pole->currentPtr(), p.element, "i", label, "A",
              p.element + "_i"});
      }
    } else if (p.kind == "outer") {
      const int unit = outer->unitOf(bank->index(p.element));
      for (int s = 0; s < static_cast<int>(sync::OuterSignal::kCount); ++s) {
        const auto sig = static_cast<sync::OuterSignal>(s);
        if (p.quantity != sync::signalName(sig)) continue;
        const std::string unit_name = sync::signalUnit(sig);
        push({p.element + "_outer_" + p.quantity + "_" + unit_name, outer->signal(unit, sig),
              p.element, "outer_" + p.quantity, "", unit_name,
              p.element + "_outer_" + p.quantity});
      }
    } else if (p.kind == "inv") {
      const int k = bank->index(p.element);
      const inv::Signal s = inv::signalFromName(p.quantity);
      const std::string unit = inv::signalUnit(s);
      if (!inv::perPhase(s)) {
        push({inv::signalColumn(p.element, s, 0), bank->signal(k, s, 0), p.element, p.quantity, "",
              unit, p.element + "_" + p.quantity});
      } else {
        for (int ph = 0; ph < 3; ++ph) {
          if (p.phase >= 0 && p.phase != ph) continue;
          push({inv::signalColumn(p.element, s, ph), bank->signal(k, s, ph), p.element, p.quantity,
                kPhase[ph], unit, p.element + "_" + p.quantity});
        }
      }
    }
  }
  return out;
}

void Model::planWindows() {
  double bytes = 0.0;
  for (const auto& w : spec.windows()) {
    WindowPlan plan;
    plan.spec = &w;
    plan.tap.n0 = std::llround(w.t0_s() / dt);
    plan.tap.n1 = std::min(std::llround(w.t1_s() / dt), static_cast<long long>(last_step));
    plan.tap.setDt(dt);
    const auto length = static_cast<std::size_t>(plan.tap.length());
    // Where the metrics' line span (the last whole cycles) starts, or 0 (whole window) without one.
    auto lineFrom = [&](double f_Hz) {
      const std::size_t m = metrics::lineSpanSamples(length, dt, f_Hz);
      return static_cast<std::int64_t>(m > 0 ? length - m : 0);
    };
    const std::set<std::string> only(w.elements().begin(), w.elements().end());
    auto wanted = [&](const std::string& n) { return only.empty() || only.count(n) > 0; };
    // The memory bound counts the series kept whole (u_o, 3 per inverter, and the outer loop's f);
    // everything else is reduced as it comes.
    for (int b = 0; b < spec.buses_size(); ++b) {
      if (!wanted(spec.buses(b).name())) continue;
      WindowPlan::BusTap t;
      t.bus = b;
      const auto& nodes = net->bus(spec.buses(b).name()).nodes;
      const std::int64_t from = lineFrom(spec.f_nominal_hz());
      for (int k = 0; k < 3; ++k) {
        const double* v = solver->voltagePtr(nodes[k]);
        t.v_peak[k] = plan.tap.addPeak(v);
        t.v_sum[k] = plan.tap.addSum(v, from);
      }
      plan.buses.push_back(t);
    }
    const double band = w.has_band_v() ? w.band_v() : metrics::kNaN;
    for (int i = 0; i < spec.inverters_size(); ++i) {
      if (!wanted(spec.inverters(i).name())) continue;
      WindowPlan::InverterTap t;
      t.inv = i;
      const double f_line = bank->params(i).reference.f_Hz;
      const std::size_t line = metrics::lineSpanSamples(length, dt, f_line);
      const std::int64_t from = lineFrom(f_line);
      for (int k = 0; k < 3; ++k) {
        t.uo[k] = plan.tap.add(bank->signal(i, inv::Signal::kUo, k));
        t.e[k] = plan.tap.addError(bank->signal(i, inv::Signal::kE, k), from, band, line > 0,
                                   f_line);
        t.i_f_peak[k] = plan.tap.addPeak(bank->signal(i, inv::Signal::kIf, k));
        t.margin_min[k] = plan.tap.addMinimum(bank->signal(i, inv::Signal::kMargin, k));
      }
      t.p = plan.tap.addSum(bank->signal(i, inv::Signal::kP), from);
      t.q = plan.tap.addSum(bank->signal(i, inv::Signal::kQ), from);
      if (outer && outer->unitOf(i) >= 0)
        t.f_outer = plan.tap.add(outer->signal(outer->unitOf(i), sync::OuterSignal::kF));
      plan.inverters.push_back(t);
    }
    bytes += 8.0 * static_cast<double>(plan.tap.seriesCount()) * static_cast<double>(length);
    windows.push_back(std::move(plan));
  }
  if (bytes > kMaxMetricBytes) {
    throw InputError(
        "windows: the metric windows would hold " + formatNumber(std::round(bytes / 1e8) / 10) +
        " GB of full-rate samples (at most 4 GiB): shorten them or list fewer elements in their "
        "`elements`");
  }
  for (auto& w : windows) w.tap.reserve();
}

// The nominals and signals of the inverter half of the divergence guard (parameters are fixed once
// the bank is built), so that the check itself computes, looks up and allocates nothing.
void Model::nominalStates() {
  state_nominals.clear();
  if (!bank) return;
  for (int i = 0; i < bank->size(); ++i) {
    const auto& p = bank->params(i);
    const double s_VA = std::hypot(p.rating.p_W, p.rating.q_var);
    double i_nominal_A = p.reference.v_rms_V > 0
                             ? std::sqrt(2.0) * s_VA / (3.0 * p.reference.v_rms_V)
                             : 0.0;
    i_nominal_A = std::max(i_nominal_A, p.current_limit.i_peak_A);
    const double vdc_nominal_V = std::max(p.dc.v_nominal_V, p.dc.v_dc_V);
    state_nominals.push_back({i_nominal_A, vdc_nominal_V,
                              {bank->signal(i, inv::Signal::kIf, 0),
                               bank->signal(i, inv::Signal::kIf, 1),
                               bank->signal(i, inv::Signal::kIf, 2)},
                              bank->signal(i, inv::Signal::kVdc)});
  }
}

namespace {

// The case list and index of the element named `name` (node names start with it: "b3.a").
std::pair<const char*, int> elementOf(const Case& c, const std::string& name) {
  auto find = [&](const auto& list) {
    for (int i = 0; i < list.size(); ++i)
      if (list.Get(i).name() == name) return i;
    return -1;
  };
  if (int i = find(c.buses()); i >= 0) return {"buses", i};
  if (int i = find(c.lines()); i >= 0) return {"lines", i};
  if (int i = find(c.loads()); i >= 0) return {"loads", i};
  if (int i = find(c.sources()); i >= 0) return {"sources", i};
  if (int i = find(c.breakers()); i >= 0) return {"breakers", i};
  if (int i = find(c.faults()); i >= 0) return {"faults", i};
  if (int i = find(c.inverters()); i >= 0) return {"inverters", i};
  return {nullptr, -1};
}

}  // namespace

std::string Model::nodeLabel(int column) const {
  if (column < 0 || !net || column >= net->nodeCount()) return "an unnamed node";
  const std::string& node = net->nodeName(column);
  const std::string element = node.substr(0, node.find('.'));
  const auto [list, index] = elementOf(spec, element);
  if (!list) return "node " + node;
  std::string kind = list;
  kind = kind == "buses" ? "bus" : kind.substr(0, kind.size() - 1);
  return "node " + node + " of " + kind + " '" + element + "'";
}

std::string Model::nodeWhere(int column, const SourceMap* sources) const {
  if (column < 0 || !net || column >= net->nodeCount() || !sources) return origin;
  const std::string& node = net->nodeName(column);
  const auto [list, index] = elementOf(spec, node.substr(0, node.find('.')));
  if (!list) return origin;
  return sources->where({{Case::descriptor()->FindFieldByName(list), index}});
}

void Model::build(const LoadedCase& loaded) {
  spec = loaded.spec;
  overrides = loaded.overrides;
  origin = loaded.path.empty() ? "<default case>" : loaded.path;
  dt = spec.solver().dt_s();
  last_step = std::llround(spec.solver().t_end_s() / dt);
  buildNetwork();
  scheduleEvents();
  buildSolver(loaded.sources);
  channels = resolve(parseProbes(spec, spec.probes(), "probes", nullptr));
  planWindows();
  nominalStates();
  if (spec.has_comtrade()) planComtrade();
}

// One factorisation; a singular matrix is the case's fault, named by the node's element.
void Model::buildSolver(const SourceMap& sources) {
  net::SolverOptions options;
  options.damp_discontinuities = spec.solver().damp_discontinuities();
  options.threads = spec.solver().threads();
  try {
    solver = std::make_unique<net::Solver>(*net, options);
  } catch (const net::SingularMatrixError& e) {
    throw InputError(nodeWhere(e.column(), &sources) +
                     ": the network matrix cannot be factored at " + nodeLabel(e.column()) +
                     " (" + e.what() +
                     "): is every island tied to ground by something other than a switch, and "
                     "are its impedances within a few orders of magnitude of each other?");
  } catch (const NumericalError& e) {
    throw InputError(origin + ": the network matrix cannot be factored (" + e.what() +
                     "): is every island tied to ground by something other than a switch?");
  }
  for (const auto& b : spec.buses()) {
    const double limit = spec.solver().voltage_limit_pu() * std::sqrt(2.0 / 3.0) * b.v_ll_rms_v();
    for (net::NodeId node : net->bus(b.name()).nodes) solver->setVoltageLimit(node, limit);
  }
}

// The COMTRADE channels and switch states, held in memory at their own rate until the end of
// the run (the record's scaling needs each channel's range).
void Model::planComtrade() {
  const auto& ct = spec.comtrade();
  ct_every = ct.record_every();
  ct_channels = ct.channels_size() > 0
                    ? resolve(parseProbes(spec, ct.channels(), "comtrade.channels", nullptr))
                    : channels;
  if (ct.switch_status()) {
    for (const auto& b : spec.breakers()) ct_switches.emplace_back(b.name(), breakers.at(b.name()));
    for (const auto& f : spec.faults()) ct_switches.emplace_back(f.name(), faults.at(f.name()));
    for (const auto& [name, g] : load_switches) ct_switches.emplace_back(name, g);
  }
  const auto samples = static_cast<std::size_t>(last_step / ct_every + 1);
  const double bytes =
      static_cast<double>(samples) * (8.0 * static_cast<double>(ct_channels.size() + 1) +
                                      static_cast<double>(ct_switches.size()));
  if (bytes > kMaxMetricBytes) {
    throw InputError(
        "comtrade: the record would hold " + formatNumber(std::round(bytes / 1e8) / 10) +
        " GB in memory (at most 4 GiB): raise comtrade.record_every or record fewer channels");
  }
  ct_times.reserve(samples);
  ct_values.assign(ct_channels.size(), {});
  for (auto& v : ct_values) v.reserve(samples);
  ct_status.assign(ct_switches.size(), {});
  for (auto& v : ct_status) v.reserve(samples);
}

Simulation::Simulation(const LoadedCase& loaded) : model_(std::make_unique<Model>()) {
  model_->build(loaded);
}

Simulation::~Simulation() = default;

void Simulation::traceOuterLoops(double period_s) {
  Model& m = *model_;
  MG_ASSERT(!m.ran);
  const double every = period_s / m.dt;
  if (!(every >= 1) || std::abs(every - std::round(every)) > 1e-9 * every)
    throw InputError("outer-loop trace period " + formatNumber(period_s) +
                     " s is not a whole multiple of solver.dt_s (" + formatNumber(m.dt) + " s)");
  m.trace = OuterTrace{};
  m.trace_units.clear();
  m.trace.period_s = period_s;
  m.trace_every = std::llround(every);
  for (const auto& inv : m.spec.inverters()) {
    if (!hasOuterLoop(inv)) continue;
    m.trace.inverters.push_back(inv.name());
    m.trace.s_rated_VA.push_back(inv.outer_loop().s_rated_va());
    m.trace_units.push_back(m.outer->unitOf(m.bank->index(inv.name())));
  }
  // Reserved here so that sampling the trace never allocates while stepping.
  const auto samples = static_cast<std::size_t>(m.last_step / m.trace_every + 1);
  m.trace.t_s.reserve(samples);
  m.trace.values.resize(m.trace.inverters.size());
  for (auto& v : m.trace.values)
    for (auto& x : v) x.reserve(samples);
}

const OuterTrace& Simulation::outerTrace() const { return model_->trace; }

NetworkSummary Simulation::summary() const {
  const Model& m = *model_;
  NetworkSummary s;
  s.buses = m.spec.buses_size();
  s.lines = m.spec.lines_size();
  s.loads = m.spec.loads_size();
  s.sources = m.spec.sources_size();
  s.breakers = m.spec.breakers_size();
  s.faults = m.spec.faults_size();
  s.inverters = m.spec.inverters_size();
  s.elements = static_cast<int>(m.net->elements().size());
  s.nodes = m.net->nodeCount();
  s.nonzeros = m.solver->system().matrix().nonZeros();
  s.steps = m.last_step;
  s.channels = static_cast<int>(m.channels.size());
  for (int i = 0; i < s.inverters; ++i) {
    const auto& p = m.bank->params(i);
    s.inverter_info.push_back({p.name, inv::toString(p.controller), inv::toString(p.fidelity),
                               p.dc.v_dc_V, m.bank->predictedMinVdc(i)});
  }
  return s;
}

}  // namespace mg::cases
