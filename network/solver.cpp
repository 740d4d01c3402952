#include "network/solver.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "core/error.h"

namespace mg::net {

Solver::Solver(Network& network, const SolverOptions& options)
    : network_(network), options_(options) {
  if (options_.threads < 1)
    throw InputError("solver: threads must be >= 1 (got " + std::to_string(options_.threads) + ")");
  executor_ = std::make_unique<Executor>(options_.threads);
  serial_ = std::make_unique<Executor>(1);
  clock_.dt_s = network.dt_s();
  auto& events = network_.events();
  std::stable_sort(events.begin(), events.end(),
                   [](const auto& a, const auto& b) { return a.step < b.step; });
  x_.assign(network_.nodeCount(), 0.0);
  limit_.assign(network_.nodeCount(), options_.default_voltage_limit_V);
  adaptive_ = options_.adaptive_threads && executor_->threads() > 1;
  assemble(true);
  for (const auto& e : network_.elements()) {
    (e->chunkedUpdate() ? chunked_updates_ : serial_updates_).push_back(e.get());
    parallel_update_ = parallel_update_ || (e->chunkedUpdate() && e->parallelUpdate());
  }
  // Fused small-network step (small_step.h): the first offer that accepts the network.
  if (options_.fused_small_network)
    for (FusedStepFactory f : network_.fusedSteps())
      if ((fused_ = f(network_, system_, executor_->threads()))) break;
}

void Solver::assemble(bool first) {
  SparseMatrix& a = system_.matrix();
  MatrixStamper& g = first ? a.beginRecord() : a.beginRestamp();
  for (const auto& e : network_.elements()) e->stampMatrix(g);
  if (first) {
    a.build(network_.nodeCount());
    if (network_.nodeCount() > 0) system_.initialise(options_.residual_tol);
  } else {
    a.endRestamp();
    system_.refactor();
  }
}

// Every element's update reads only the solution and its own state, so the order between
// elements does not matter; the parallel ones share one fork-join (a fork-join costs 0.5-1 us
// on the 2-vCPU project machine, BENCHMARKS.md), chunk c of each on the same thread, and the
// serial ones run on the calling thread in the same fork-join, after its chunk 0 (so they
// overlap the other threads' chunks, and their data stays in the calling thread's cache, where
// the serial rhs assembly reads it).
void Solver::updateAll(const StepContext& ctx) {
  const double* v = x_.data();
  const int threads = ctx.executor->threads();
  if (threads == 1 || !parallel_update_) {
    for (Element* e : serial_updates_) e->update(ctx, v);
    for (Element* e : chunked_updates_) e->updateChunk(ctx, v, 0, 1);
    return;
  }
  ctx.executor->parallelFor(threads, [&](int b, int e) {
    for (int c = b; c < e; ++c)
      for (Element* el : chunked_updates_) el->updateChunk(ctx, v, c, threads);
    if (b == 0)
      for (Element* el : serial_updates_) el->update(ctx, v);
  });
}

void Solver::solveInterval(const StepContext& ctx) {
  double* x = x_.data();
  const std::size_t nodes = x_.size();
  std::fill(x, x + nodes, 0.0);
  for (const auto& e : network_.elements()) e->stampRhs(ctx, x);
  if (nodes > 0) system_.solve(x);
  const double* limit = limit_.data();
  for (std::size_t n = 0; n < nodes; ++n) {
    // Written so that NaN fails the test too.
    if (!(std::abs(x[n]) <= limit[n])) [[unlikely]]
      diverged(ctx, n);
  }
  updateAll(ctx);
}

void Solver::diverged(const StepContext& ctx, std::size_t n) const {
  throw DivergenceError(ctx.t1_s, "node " + network_.nodeName(static_cast<NodeId>(n)),
                        "voltage [V]", x_[n]);
}

// Adaptive threads: [next_probe_, +kProbeSteps) on all threads, then as long on one, then the
// faster until the next probe. Two clock reads per window.
void Solver::adaptThreads(std::int64_t n) {
  using SteadyClock = std::chrono::steady_clock;
  if (n < next_probe_) return;
  const std::int64_t k = n - next_probe_;
  if (probe_ == Probe::kNone) {
    probe_ = Probe::kParallel;
    use_parallel_ = true;
    probe_t0_ = SteadyClock::now();
  } else if (probe_ == Probe::kParallel && k >= kProbeSteps) {
    const auto now = SteadyClock::now();
    probe_parallel_s_ = std::chrono::duration<double>(now - probe_t0_).count();
    probe_ = Probe::kSerial;
    use_parallel_ = false;
    probe_t0_ = now;
  } else if (probe_ == Probe::kSerial && k >= 2 * kProbeSteps) {
    const double serial_s = std::chrono::duration<double>(SteadyClock::now() - probe_t0_).count();
    use_parallel_ = probe_parallel_s_ < 0.97 * serial_s;
    probe_ = Probe::kNone;
    next_probe_ = n + kReprobeSteps;
  }
}

void Solver::step() {
  const std::int64_t n = clock_.step;
  if (adaptive_) adaptThreads(n);
  const double t0 = clock_.timeAt(n), t1 = clock_.timeAt(n + 1), dt = clock_.dt_s;
  auto& events = network_.events();
  while (next_event_ < events.size() && events[next_event_].step <= n) {
    events[next_event_].action(t0);
    ++next_event_;
  }
  bool changed = false;
  for (Switch* s : network_.switches()) changed |= s->advance();
  if (changed) {
    assemble(false);
    ++topology_changes_;
  }
  // beginStep reads the state at t0, which the solution vector still holds.
  Executor* ex = use_parallel_ ? executor_.get() : serial_.get();
  const StepContext full{t0, t1, dt, Integration::kTrapezoidal, ex};
  const bool damp = (changed || (n == 0 && !steady_start_)) && options_.damp_discontinuities;
  if (fused_ && !changed && !damp && fused_->ready()) {  // small_step.h: the same bits
    const std::ptrdiff_t bad = fused_->step(full, x_.data(), limit_.data());
    if (bad >= 0) [[unlikely]]
      diverged(full, static_cast<std::size_t>(bad));
    ++fused_steps_;
    ++clock_.step;
    return;
  }
  for (const auto& e : network_.elements()) e->beginStep(full, x_.data());
  // Energising from the zero state at t = 0 is a discontinuity too.
  if (damp) {
    const double tm = t0 + 0.5 * dt;
    solveInterval({t0, tm, 0.5 * dt, Integration::kBackwardEuler, ex});
    solveInterval({tm, t1, 0.5 * dt, Integration::kBackwardEuler, ex});
  } else {
    solveInterval(full);
  }
  ++clock_.step;
}

void Solver::setSteadyState(const PhasorSolution& s) {
  MG_ASSERT(clock_.step == 0);
  for (std::size_t n = 0; n < x_.size(); ++n) x_[n] = s.voltage(static_cast<NodeId>(n));
  for (const auto& e : network_.elements()) e->setSteadyState(s);
  steady_start_ = true;
}

void Solver::saveState(StateWriter& w) const {
  w.i64(clock_.step);
  w.f64s(x_);
  w.i64(topology_changes_);
  w.i64(system_.residualFallbacks());
  w.i64(static_cast<std::int64_t>(network_.elements().size()));
  for (const auto& e : network_.elements()) {
    w.text(e->name());
    e->saveState(w);
  }
}

void Solver::restoreState(StateReader& r) {
  MG_ASSERT(clock_.step == 0);
  const std::int64_t step = r.i64();
  if (step < 0) throw StateFormatError("a step count of " + std::to_string(step));
  r.f64s(x_);
  const std::int64_t changes = r.i64(), fallbacks = r.i64();
  if (changes < 0 || changes > INT32_MAX || fallbacks < 0 || fallbacks > INT32_MAX)
    throw StateFormatError("a count of topology changes or fallbacks out of range");
  r.expect(network_.elements().size(), "elements");
  std::vector<bool> stamped;
  for (const Switch* s : network_.switches()) stamped.push_back(s->closed());
  for (const auto& e : network_.elements()) {
    const std::string name = r.text();
    if (name != e->name())
      throw StateFormatError("element '" + name + "' where '" + e->name() + "' was expected");
    e->restoreState(r);
  }
  bool moved = changes > 0;
  for (std::size_t k = 0; k < stamped.size(); ++k)
    moved = moved || stamped[k] != network_.switches()[k]->closed();
  clock_.step = step;
  topology_changes_ = static_cast<int>(changes);
  system_.setResidualFallbacks(static_cast<int>(fallbacks));
  const auto& events = network_.events();
  next_event_ = 0;
  while (next_event_ < events.size() && events[next_event_].step < step) ++next_event_;
  if (!moved) return;
  SparseMatrix& a = system_.matrix();
  MatrixStamper& g = a.beginRestamp();
  for (const auto& e : network_.elements()) e->stampMatrix(g);
  a.endRestamp();
  if (fallbacks > 0)
    system_.factorAfresh();
  else
    system_.refactor();
}

void Solver::runUntil(double t_end_s) {
  const std::int64_t last = clock_.stepsIn(t_end_s);
  while (clock_.step < last) step();
}

}  // namespace mg::net
