// Simulation's constructor: the network from the case, its events, the solver (one
// factorisation), every probe resolved to a pointer, the metric windows planned and the COMTRADE
// buffers reserved (build.h). The model it fills is cases/model.h.
#include "cases/build.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <map>
#include <numbers>
#include <set>
#include <utility>

#include "cases/kinds.h"
#include "cases/model.h"
#include "cases/outer_loop_params.h"
#include "core/error.h"
#include "sync/load_flow.h"

namespace mg::cases {

void Model::buildNetwork() {
  net = std::make_unique<net::Network>(dt);
  for (const ElementKind* k : elementKinds())
    if (k->build) k->build(*this);
}

// The nominals and signals of the inverter half of the divergence guard (parameters are fixed once
// the bank is built), so that the check itself computes, looks up and allocates nothing.
void Model::nominalStates() {
  state_nominals.clear();
  if (!bank) return;
  for (int i = 0; i < bank->size(); ++i) {
    const auto& p = bank->params(i);
    const double s_VA = std::hypot(p.rating.p_W, p.rating.q_var);
    double i_nominal_A =
        p.reference.v_rms_V > 0 ? std::sqrt(2.0) * s_VA / (3.0 * p.reference.v_rms_V) : 0.0;
    i_nominal_A = std::max(i_nominal_A, p.current_limit.i_peak_A);
    const double vdc_nominal_V = std::max(p.dc.v_nominal_V, p.dc.v_dc_V);
    state_nominals.push_back(
        {i_nominal_A,
         vdc_nominal_V,
         {bank->signal(i, inv::Signal::kIf, 0), bank->signal(i, inv::Signal::kIf, 1),
          bank->signal(i, inv::Signal::kIf, 2)},
         bank->signal(i, inv::Signal::kVdc)});
  }
}

std::string Model::nodeLabel(int column) const {
  if (column < 0 || !net || column >= net->nodeCount()) return "an unnamed node";
  const std::string& node = net->nodeName(column);
  const std::string element = node.substr(0, node.find('.'));
  const auto [kind, index] = findElement(spec, element);
  if (!kind) return "node " + node;
  return "node " + node + " of " + kind->noun + " '" + element + "'";
}

std::string Model::nodeWhere(int column, const SourceMap* sources) const {
  if (column < 0 || !net || column >= net->nodeCount() || !sources) return origin;
  const std::string& node = net->nodeName(column);
  const auto [kind, index] = findElement(spec, node.substr(0, node.find('.')));
  if (!kind) return origin;
  return sources->where({{Case::descriptor()->FindFieldByName(kind->list), index}});
}

void Model::build(const LoadedCase& loaded) {
  spec = loaded.spec;
  overrides = loaded.overrides;
  shortening = loaded.shortening;
  origin = loaded.path.empty() ? "<default case>" : loaded.path;
  dt = spec.solver().dt_s();
  last_step = std::llround(spec.solver().t_end_s() / dt);
  buildNetwork();
  scheduleEvents();
  buildSolver(loaded.sources);
  initialise(loaded.sources);
  probes = parseProbes(spec, spec.probes(), "probes", nullptr);
  channels = resolve(probes);
  planWindows();
  nominalStates();
  if (spec.has_comtrade()) planComtrade();
}

// The hidden benchmarking switch MICROGRID_EXECUTOR=pool|openmp (network/executor.h; the pool
// when unset). Another value is an input error naming it.
namespace {
net::ExecutorBackend executorBackendFromEnvironment() {
  const char* v = std::getenv("MICROGRID_EXECUTOR");
  if (v == nullptr || std::string(v) == "pool") return net::ExecutorBackend::kPool;
  if (std::string(v) == "openmp") return net::ExecutorBackend::kOpenMp;
  throw InputError("MICROGRID_EXECUTOR: '" + std::string(v) + "' is neither pool nor openmp");
}
}  // namespace

// One factorisation; a singular matrix is the case's fault, named by the node's element.
void Model::buildSolver(const SourceMap& sources) {
  net::SolverOptions options;
  options.damp_discontinuities = spec.solver().damp_discontinuities();
  options.threads = spec.solver().threads();
  options.backend = executorBackendFromEnvironment();
  try {
    solver = std::make_unique<net::Solver>(*net, options);
  } catch (const net::SingularMatrixError& e) {
    throw InputError(nodeWhere(e.column(), &sources) +
                     ": the network matrix cannot be factored at " + nodeLabel(e.column()) + " (" +
                     e.what() +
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

// solver.init STEADY_STATE: the load flow and every state at t = 0 from it (sync/load_flow.h).
// A load flow that fails refuses the run, located at solver.init.
void Model::initialise(const SourceMap& sources) {
  if (spec.solver().init() != Solver::STEADY_STATE) return;
  try {
    const sync::LoadFlowResult lf = sync::loadFlow(*net, bank, outer);
    sync::setSteadyState(lf, *solver, *net, bank, outer);
  } catch (const InputError& e) {
    const auto* solver_field = Case::descriptor()->FindFieldByName("solver");
    const auto* init_field = Solver::descriptor()->FindFieldByName("init");
    throw InputError(sources.where({{solver_field, -1}, {init_field, -1}}) + ": " + e.what());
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
  ct_first = 0;
  ct_last = last_step;
  ct_trigger = 0;
  if (!ct.event().empty()) {
    for (const auto& e : spec.events())
      if (e.label() == ct.event()) ct_trigger = std::llround(e.t_s() / dt);
    // Validated (Checker::comtradeWindow): inside [0, last_step].
    ct_first = ct_trigger - std::llround(ct.pre_s() / dt);
    ct_last = ct_trigger + std::llround(ct.post_s() / dt);
    MG_ASSERT(ct_first >= 0 && ct_last <= last_step);
  }
  const auto samples = static_cast<std::size_t>((ct_last - ct_first) / ct_every + 1);
  const double bytes =
      static_cast<double>(samples) *
      (8.0 * static_cast<double>(ct_channels.size() + 1) + static_cast<double>(ct_switches.size()));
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

OuterTrace Simulation::takeOuterTrace() {
  OuterTrace t = std::move(model_->trace);
  model_->trace = OuterTrace{};
  return t;
}

int NetworkSummary::count(const std::string& many) const {
  for (const Count& c : counts)
    if (c.many == many) return c.n;
  return 0;
}

bool Simulation::windowsSampledInPhase() const { return model_->windows_in_phase; }
bool Simulation::rowsRecordedInPhase() const { return model_->rows_in_phase; }
std::int64_t Simulation::fusedSteps() const { return model_->solver->fusedSteps(); }

NetworkSummary Simulation::summary() const {
  const Model& m = *model_;
  NetworkSummary s;
  for (const ElementKind* k : elementKinds())
    if (k->list)
      s.counts.push_back(
          {k->noun, k->list, static_cast<int>(elementNames(m.spec, k->list).size())});
  s.elements = static_cast<int>(m.net->elements().size());
  s.nodes = m.net->nodeCount();
  s.nonzeros = m.solver->system().matrix().nonZeros();
  s.steps = m.last_step;
  s.channels = static_cast<int>(m.channels.size());
  for (int i = 0; i < m.spec.inverters_size(); ++i) {
    const auto& p = m.bank->params(i);
    s.inverter_info.push_back({p.name, inv::toString(p.controller), inv::toString(p.fidelity),
                               p.dc.v_dc_V, m.bank->predictedMinVdc(i)});
  }
  return s;
}

}  // namespace mg::cases
