#include "network/solver.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/error.h"

namespace mg::net {

Solver::Solver(Network& network, const SolverOptions& options)
    : network_(network), options_(options) {
  if (options_.threads < 1)
    throw InputError("solver: threads must be >= 1 (got " + std::to_string(options_.threads) + ")");
  executor_ = std::make_unique<Executor>(options_.threads, options_.backend);
  serial_ = std::make_unique<Executor>(1);
  clock_.dt_s = network.dt_s();
  auto& events = network_.events();
  std::stable_sort(events.begin(), events.end(),
                   [](const auto& a, const auto& b) { return a.step < b.step; });
  x_.assign(network_.nodeCount(), 0.0);
  limit_.assign(network_.nodeCount(), options_.default_voltage_limit_V);
  adaptive_ = options_.adaptive_threads && executor_->threads() > 1;
  assemble(true);
  chunked_begins_.reserve(network_.elements().size());
  other_begins_.reserve(network_.elements().size());
  for (const auto& e : network_.elements()) {
    (e->chunkedUpdate() ? chunked_updates_ : serial_updates_).push_back(e.get());
    parallel_update_ = parallel_update_ || (e->chunkedUpdate() && e->parallelUpdate());
  }
  // Chunk 0 also runs the serial updates (updateAll, fusedPhase): the largest chunked element
  // gives it that much less of its own work (element.h).
  double serial_work = 0.0;
  Element* largest = nullptr;
  for (Element* e : serial_updates_) serial_work += e->updateWork();
  for (Element* e : chunked_updates_)
    if (largest == nullptr || e->updateWork() > largest->updateWork()) largest = e;
  if (largest != nullptr) largest->setLeadChunkWork(serial_work);
  // Fused small-network step (small_step.h): the first offer that accepts the network.
  if (options_.fused_small_network)
    for (FusedStepFactory f : network_.fusedSteps())
      if ((small_ = f(network_, system_, executor_->threads()))) break;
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
  solveOnly(ctx);
  updateAll(ctx);
}

void Solver::solveOnly(const StepContext& ctx) {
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
}

void Solver::diverged(const StepContext& ctx, std::size_t n) const {
  throw DivergenceError(ctx.t1_s, "node " + network_.nodeName(static_cast<NodeId>(n)),
                        "voltage [V]", x_[n]);
}

double Solver::probeNow() const {
  if (options_.probe_clock != nullptr) return options_.probe_clock(options_.probe_clock_ctx);
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// Adaptive threads: [next_probe_, +kProbeSteps) on all threads, then as long on one, then the
// faster until the next probe. Two clock reads per probe. Between probes, while on all threads,
// one clock read per kProbeSteps steps watches for a slow state that starts mid-run (the other
// core became busy: a fork-join then costs hundreds of microseconds): a window of parallel
// steps slower than the last probe's window on one thread probes again at once, rather than
// spinning against the busy core until the next periodic probe.
void Solver::adaptThreads(std::int64_t n) {
  if (n < next_probe_) {
    if (probe_ != Probe::kNone || !use_parallel_ || n == watch_from_ ||
        (n - watch_from_) % kProbeSteps != 0)
      return;
    const double now = probeNow();
    if (now - watch_t0_ <= probe_serial_s_) {
      watch_t0_ = now;
      return;
    }
    next_probe_ = n;  // slower than one thread was: probe now
  }
  const std::int64_t k = n - next_probe_;
  if (probe_ == Probe::kNone) {
    probe_ = Probe::kParallel;
    use_parallel_ = true;
    probe_t0_ = probeNow();
  } else if (probe_ == Probe::kParallel && k >= kProbeSteps) {
    const double now = probeNow();
    probe_parallel_s_ = now - probe_t0_;
    probe_ = Probe::kSerial;
    use_parallel_ = false;
    probe_t0_ = now;
  } else if (probe_ == Probe::kSerial && k >= 2 * kProbeSteps) {
    const double now = probeNow();
    probe_serial_s_ = now - probe_t0_;
    use_parallel_ = probe_parallel_s_ < 0.97 * probe_serial_s_;
    probe_ = Probe::kNone;
    next_probe_ = n + kReprobeSteps;
    watch_from_ = n;
    watch_t0_ = now;
  }
}

bool Solver::eventsAndSwitches(std::int64_t n) {
  auto& events = network_.events();
  while (next_event_ < events.size() && events[next_event_].step <= n) {
    events[next_event_].action(clock_.timeAt(n));
    ++next_event_;
  }
  bool changed = false;
  for (Switch* s : network_.switches()) changed |= s->advance();
  if (changed) {
    assemble(false);
    ++topology_changes_;
  }
  return changed;
}

void Solver::beginAll(std::int64_t n, Executor* ex) {
  // beginStep reads the state at t0, which the solution vector still holds.
  const StepContext full{clock_.timeAt(n), clock_.timeAt(n + 1), clock_.dt_s,
                         Integration::kTrapezoidal, ex};
  for (const auto& e : network_.elements()) e->beginStep(full, x_.data());
}

bool Solver::smallNetworkStep(std::int64_t n, bool changed, Executor* ex) {
  const bool damp = (changed || (n == 0 && !steady_start_)) && options_.damp_discontinuities;
  if (!small_ || changed || damp || !small_->ready()) return false;
  const StepContext full{clock_.timeAt(n), clock_.timeAt(n + 1), clock_.dt_s,
                         Integration::kTrapezoidal, ex};
  const std::ptrdiff_t bad = small_->step(full, x_.data(), limit_.data());  // the same bits
  if (bad >= 0) [[unlikely]]
    diverged(full, static_cast<std::size_t>(bad));
  ++small_steps_;
  ++clock_.step;
  return true;
}

void Solver::step() {
  const std::int64_t n = clock_.step;
  if (adaptive_) adaptThreads(n);
  Executor* ex = currentExecutor();
  const bool changed = eventsAndSwitches(n);
  if (smallNetworkStep(n, changed, ex)) return;
  beginAll(n, ex);
  const double t0 = clock_.timeAt(n), t1 = clock_.timeAt(n + 1), dt = clock_.dt_s;
  const bool damp = (changed || (n == 0 && !steady_start_)) && options_.damp_discontinuities;
  // Energising from the zero state at t = 0 is a discontinuity too.
  if (damp) {
    const double tm = t0 + 0.5 * dt;
    solveInterval({t0, tm, 0.5 * dt, Integration::kBackwardEuler, ex});
    solveInterval({tm, t1, 0.5 * dt, Integration::kBackwardEuler, ex});
  } else {
    solveInterval({t0, t1, dt, Integration::kTrapezoidal, ex});
  }
  ++clock_.step;
}

// Fusing step `next`'s beginStep into the update before it: no event due at `next` (events act
// before beginStep), and every element agrees (element.h).
bool Solver::canFuse(std::int64_t next, const StepContext& next_ctx) const {
  const auto& events = network_.events();
  if (next_event_ < events.size() && events[next_event_].step <= next) return false;
  for (const auto& e : network_.elements())
    if (!e->fusedBeginStep(next_ctx)) return false;
  return true;
}

// update(n) and beginStep(n + 1) in one parallel phase (element.h, fused phase). Chunks are
// by thread whatever the elements' own thresholds: results do not depend on the partition, and
// the phase's one synchronisation is paid anyway.
bool Solver::fusedPhase(const StepContext& up, const StepContext& next, Executor* ex,
                        PhaseSampler* sampler) {
  // Sorted per phase (chunkedBeginStep() follows the element's size; reserved, no allocation).
  chunked_begins_.clear();
  other_begins_.clear();
  for (const auto& e : network_.elements())
    (e->chunkedBeginStep() && e->chunkedUpdate() ? chunked_begins_ : other_begins_)
        .push_back(e.get());
  // A fork only where the unfused step would have forked too (small networks stay serial).
  const int chunks = parallel_update_ || !chunked_begins_.empty() ? ex->threads() : 1;
  if (sampler != nullptr && !sampler->splits(chunks)) return false;
  const std::int64_t m = clock_.step + 1;  // the step whose state the updates complete
  for (Element* e : chunked_begins_) e->prepareBeginStepChunks(next, chunks);
  const double* v = x_.data();
  StepContext in_phase = up;
  in_phase.phase_chunks = chunks;
  auto chunk = [&](int c) {
    for (Element* e : chunked_updates_) e->updateChunk(in_phase, v, c, chunks);
    if (c == 0)
      for (Element* e : serial_updates_) e->update(in_phase, v);
    if (sampler != nullptr) sampler->samplePart(m, c, chunks);
    for (Element* e : chunked_begins_) e->beginStepChunk(next, v, c, chunks);
  };
  ex->parallelFor(chunks, [&](int b, int e) {
    for (int c = b; c < e; ++c) chunk(c);
  });
  // The other elements' beginStep after the join: each reads only the solution and its own
  // state (element.h), so running it after the chunked ones changes nothing.
  for (Element* e : other_begins_) e->beginStep(next, v);
  ++fused_steps_;
  return true;
}

int Solver::chunkWriting(const double* p, int chunks) const {
  if (chunks == 1) return 0;
  for (const auto& e : network_.elements()) {
    const int c = e->chunkWriting(p, chunks);
    if (c == Element::kNotMine) continue;
    if (c == Element::kNotWrittenInPhase || c == Element::kUnknownChunk) return c;
    return e->chunkedUpdate() ? c : 0;
  }
  if (!x_.empty() && std::less_equal<const double*>()(x_.data(), p) &&
      std::less<const double*>()(p, x_.data() + x_.size()))
    return kAnyChunk;
  return 0;
}

void Solver::runSteps(std::int64_t last_step, StepHook* hook) {
  executor_->hold([&] { runLoop(last_step, hook); });
}

// step() after step(), except that between the hook's stops update(n) and beginStep(n + 1)
// share one parallel phase where canFuse allows it.
void Solver::runLoop(std::int64_t last_step, StepHook* hook) {
  constexpr std::int64_t kNever = INT64_MAX;
  std::int64_t stop = hook ? hook->nextStop(clock_.step + 1) : kNever;
  PhaseSampler* const sampler = hook ? hook->sampler() : nullptr;
  // Step m's samples after an update that did not take them (not at a stop: at(m) does).
  auto sampleAfterUpdate = [&](std::int64_t m) {
    sampler->samplePart(m, 0, 1);
    sampler->endSample(m);
  };
  bool begun = false;  // the current step's beginStep ran in the phase before
  while (clock_.step < last_step) {
    const std::int64_t n = clock_.step;
    if (adaptive_ && !begun) adaptThreads(n);
    Executor* ex = currentExecutor();
    const bool changed = eventsAndSwitches(n);
    if (!begun && smallNetworkStep(n, changed, ex)) {
      if (n + 1 == stop) {
        if (!hook->at(n + 1)) return;
        stop = hook->nextStop(n + 2);
      } else if (sampler != nullptr && sampler->due(n + 1)) {
        sampleAfterUpdate(n + 1);
      }
      continue;
    }
    if (!begun) beginAll(n, ex);
    const double t0 = clock_.timeAt(n), t1 = clock_.timeAt(n + 1), dt = clock_.dt_s;
    StepContext last{t0, t1, dt, Integration::kTrapezoidal, ex};
    if ((changed || (n == 0 && !steady_start_)) && options_.damp_discontinuities) {
      const double tm = t0 + 0.5 * dt;
      solveInterval({t0, tm, 0.5 * dt, Integration::kBackwardEuler, ex});
      last = {tm, t1, 0.5 * dt, Integration::kBackwardEuler, ex};
    }
    solveOnly(last);
    const std::int64_t m = n + 1;
    begun = false;
    PhaseSampler* const sample =
        sampler != nullptr && m != stop && sampler->due(m) ? sampler : nullptr;
    // A small network takes its steps whole in its kernel (one thread): no phases to fuse.
    if (m < last_step && m != stop && !small_) {
      const StepContext next{t1, clock_.timeAt(m + 1), dt, Integration::kTrapezoidal, ex};
      if (canFuse(m, next)) {
        if (adaptive_) adaptThreads(m);  // the executor of step m, chosen now
        if (currentExecutor() == ex) begun = fusedPhase(last, next, ex, sample);
      }
    }
    if (!begun) updateAll(last);
    ++clock_.step;  // before the samples: an exception from them leaves the clock at m
    if (sample != nullptr) {
      if (begun)
        sample->endSample(m);
      else
        sampleAfterUpdate(m);
    }
    if (m == stop) {
      if (!hook->at(m)) return;
      stop = hook->nextStop(m + 1);
    }
  }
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
