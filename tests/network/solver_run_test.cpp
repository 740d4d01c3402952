// Solver::runSteps: the fused run loop (update(n) and beginStep(n + 1) in one parallel phase)
// against step() after step(), bit for bit on 1, 2 and 3 threads, with and without a hook's
// stops, across an event and a topology change, on the pool and the OpenMP backend; an
// exception thrown in a worker's chunk reaching the caller; adaptive threads noticing a slow
// state that starts mid-run (an injected clock, no timing).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/error.h"
#include "network/network.h"
#include "network/solver.h"

namespace mg::net {
namespace {

constexpr double kDt = 5e-6;

// K items on the three nodes of a bus: item k a conductance to ground with a current source
// whose value beginStep sets from the item's state, which update integrates from the solution:
// a chunked update and a chunked beginStep coupled through the solve. Throws from chunk
// `throw_chunk` (update or beginStep) at step `throw_step`.
class Toy : public Element {
 public:
  Toy(Nodes3 nodes, int items) : Element("toy"), nodes_(nodes), s_(items), j_(items) {
    for (int k = 0; k < items; ++k) s_[k] = 0.1 * k;
  }
  void stampMatrix(MatrixStamper& g) const override {
    for (int k = 0; k < size(); ++k) g.add(node(k), node(k), 1e-2);
  }
  void beginStep(const StepContext& step, const double* v) override {
    beginStepChunk(step, v, 0, 1);
  }
  void stampRhs(const StepContext&, double* rhs) override {
    for (int k = 0; k < size(); ++k) rhs[node(k)] += j_[k];
  }
  void update(const StepContext& step, const double* v) override { updateChunk(step, v, 0, 1); }
  bool chunkedUpdate() const override { return true; }
  bool parallelUpdate() const override { return true; }
  bool chunkedBeginStep() const override { return chunked_begin; }
  void updateChunk(const StepContext& step, const double* v, int chunk, int chunks) override {
    maybeThrow(step, chunk, chunks, false);
    for (int k = begin(chunk, chunks); k < begin(chunk + 1, chunks); ++k)
      s_[k] = 0.999 * s_[k] + step.h_s * 1e3 * v[node(k)] + 1e-3 * std::sin(s_[k]);
  }
  void beginStepChunk(const StepContext& step, const double* v, int chunk, int chunks) override {
    maybeThrow(step, chunk, chunks, true);
    for (int k = begin(chunk, chunks); k < begin(chunk + 1, chunks); ++k)
      j_[k] = std::sin(314.0 * step.t0_s + 1e-2 * k) + 1e-3 * s_[k];
  }
  void saveState(StateWriter&) const override {}
  void restoreState(StateReader&) override {}
  int chunkWriting(const double* p, int chunks) const override {
    for (const std::vector<double>* v : {&s_, &j_})
      for (int c = 0; c < chunks; ++c)
        for (int k = begin(c, chunks); k < begin(c + 1, chunks); ++k)
          if (p == &(*v)[static_cast<std::size_t>(k)]) return c;
    return kNotMine;
  }

  int size() const { return static_cast<int>(s_.size()); }
  const std::vector<double>& state() const { return s_; }
  const std::vector<double>& sources() const { return j_; }
  bool chunked_begin = true;
  std::int64_t throw_step = -1;
  int throw_chunk = 1, throw_chunk2 = -1;
  bool throw_in_begin = false;

 private:
  NodeId node(int k) const { return nodes_[k % 3]; }
  int begin(int chunk, int chunks) const {
    return static_cast<int>(std::int64_t{size()} * chunk / chunks);
  }
  void maybeThrow(const StepContext& step, int chunk, int chunks, bool in_begin) const {
    if (throw_step < 0 || in_begin != throw_in_begin || chunks == 1) return;
    if (std::llround(step.t0_s / kDt) != throw_step) return;
    if (chunk == throw_chunk)
      throw DivergenceError(step.t0_s, "toy chunk " + std::to_string(chunk), "state", 1e9);
    if (chunk == throw_chunk2) throw InputError("toy: the second chunk's error");
  }
  Nodes3 nodes_;
  std::vector<double> s_, j_;
};

struct Case {
  std::unique_ptr<Network> net;
  std::unique_ptr<Solver> solver;
  Toy* toy = nullptr;
};

// A source, a line, a load, a breaker closed by an event (a topology change: damped half steps)
// and the toy; every element kind the solver fuses.
Case build(int threads, ExecutorBackend backend, bool adaptive = false, bool chunked = true) {
  Case c;
  c.net = std::make_unique<Network>(kDt);
  Network& net = *c.net;
  net.addBus("g");
  net.addBus("b");
  net.addBus("far");
  SourceParams sp;
  net.addSource("src", "g", sp);
  LineParams lp{0.01, 0.05e-3, 0.03, 0.1e-3, 0.01e-6, 0.005e-6};
  net.addLine("l1", "g", "b", lp);
  LoadParams ld;
  ld.p_W = 5e3;
  ld.q_var = 1e3;
  net.addLoad("ld", "b", ld);
  net.addLoad("ld_far", "far", ld);
  SwitchParams bp;
  SwitchGroup* brk = net.addBreaker("brk", "b", "far", bp);
  net.schedule(150 * kDt, "close", [brk](double) { brk->command(true); });
  c.toy = net.add(std::make_unique<Toy>(net.bus("b").nodes, 37));
  c.toy->chunked_begin = chunked;
  SolverOptions o;
  o.threads = threads;
  o.backend = backend;
  o.adaptive_threads = adaptive;
  c.solver = std::make_unique<Solver>(net, o);
  return c;
}

std::vector<double> result(const Case& c) {
  std::vector<double> out(c.solver->voltages(), c.solver->voltages() + c.net->nodeCount());
  out.insert(out.end(), c.toy->state().begin(), c.toy->state().end());
  return out;
}

// Stops every `every` steps, reading the state there (as the case runner records).
class EveryHook : public StepHook {
 public:
  EveryHook(const Solver& s, std::int64_t every) : s_(s), every_(every) {}
  std::int64_t nextStop(std::int64_t n) override { return (n + every_ - 1) / every_ * every_; }
  bool at(std::int64_t n) override {
    EXPECT_EQ(n, s_.clock().step);
    seen.push_back(s_.voltages()[0]);
    return true;
  }
  std::vector<double> seen;

 private:
  const Solver& s_;
  std::int64_t every_;
};

constexpr std::int64_t kSteps = 400;

// Samples the toy's state and sources (j, which beginStep writes: read before it) and node 0's
// voltage at every step from `from` on without a stop (PhaseSampler), part c the items chunk c
// writes (Solver::chunkWriting), into per-step rows; stops every `every` steps, where at()
// samples itself. Rows by step: what a stop at every step would have read.
class SamplingHook : public StepHook, public PhaseSampler {
 public:
  SamplingHook(const Solver& s, const Toy& toy, std::int64_t from, std::int64_t every)
      : s_(s), from_(from), every_(every) {
    for (int k = 0; k < toy.size(); ++k) {
      sources_.push_back(&toy.state()[static_cast<std::size_t>(k)]);
      sources_.push_back(&toy.sources()[static_cast<std::size_t>(k)]);
    }
    sources_.push_back(s.voltages());
    for (const double* p : sources_) {
      owner_.push_back(s.chunkWriting(p, s.threads()));
      EXPECT_NE(owner_.back(), Element::kUnknownChunk);
    }
    rows.assign(static_cast<std::size_t>(kSteps + 1), std::vector<double>(sources_.size(), -1.0));
  }
  PhaseSampler* sampler() override { return this; }
  std::int64_t nextStop(std::int64_t n) override { return (n + every_ - 1) / every_ * every_; }
  bool at(std::int64_t n) override {
    EXPECT_EQ(n, s_.clock().step);
    if (due(n)) {
      samplePart(n, 0, 1);
      endSample(n);
    }
    return true;
  }
  bool due(std::int64_t m) const override { return m >= from_; }
  bool splits(int chunks) const override { return chunks == 1 || chunks == s_.threads(); }
  void samplePart(std::int64_t m, int part, int parts) override {
    for (std::size_t i = 0; i < sources_.size(); ++i) {
      const int o = parts == 1 ? 0 : owner_[i] == Solver::kAnyChunk ? 0 : owner_[i];
      if (o == part) rows[static_cast<std::size_t>(m)][i] = *sources_[i];
    }
  }
  void endSample(std::int64_t m) override { ++ended[static_cast<std::size_t>(m)]; }
  std::vector<std::vector<double>> rows;
  std::vector<int> ended = std::vector<int>(static_cast<std::size_t>(kSteps + 1), 0);

 private:
  const Solver& s_;
  std::int64_t from_, every_;
  std::vector<const double*> sources_;
  std::vector<int> owner_;
};

std::vector<ExecutorBackend> backends() {
  std::vector<ExecutorBackend> b{ExecutorBackend::kPool};
  if (Executor::openMpAvailable()) b.push_back(ExecutorBackend::kOpenMp);
  return b;
}

TEST(SolverRun, FusedBitIdenticalToStepByStepForOneTwoThreeThreadsAndBothBackends) {
  Case ref = build(1, ExecutorBackend::kPool);
  std::vector<double> ref_seen;
  for (std::int64_t n = 0; n < kSteps; ++n) {
    ref.solver->step();
    if (ref.solver->clock().step % 7 == 0) ref_seen.push_back(ref.solver->voltages()[0]);
  }
  const std::vector<double> want = result(ref);
  EXPECT_EQ(ref.solver->topologyChanges(), 1);
  for (ExecutorBackend backend : backends()) {
    for (int threads : {1, 2, 3}) {
      for (bool chunked : {true, false}) {
        SCOPED_TRACE(testing::Message() << "backend " << static_cast<int>(backend) << " threads "
                                        << threads << " chunked " << chunked);
        if (threads == 2 || backend == ExecutorBackend::kPool) {
          Case plain = build(threads, backend, false, chunked);  // step() by step(), unfused
          for (std::int64_t n = 0; n < kSteps; ++n) plain.solver->step();
          EXPECT_EQ(plain.solver->fusedSteps(), 0);
          EXPECT_EQ(result(plain), want);
        }

        Case fused = build(threads, backend, false, chunked);
        fused.solver->runSteps(kSteps);
        // Every step but the first, the last, those before the event and the topology change.
        EXPECT_GT(fused.solver->fusedSteps(), kSteps - 10);
        EXPECT_EQ(fused.solver->clock().step, kSteps);
        EXPECT_EQ(result(fused), want);

        Case hooked = build(threads, backend, false, chunked);
        EveryHook hook(*hooked.solver, 7);
        hooked.solver->runSteps(kSteps / 2, &hook);  // in two runs, as a continued run does
        hooked.solver->runSteps(kSteps, &hook);
        EXPECT_GT(hooked.solver->fusedSteps(), kSteps / 2);
        EXPECT_EQ(hook.seen, ref_seen);
        EXPECT_EQ(result(hooked), want);
      }
    }
  }
}

// Samples taken inside the fused phase by the chunk that writes them read what a stop at that
// step reads, bit for bit, on 1, 2 and 3 threads and either backend, and keep the steps fused.
TEST(SolverRun, SamplesInsideTheFusedPhaseEqualAStopsAndKeepTheStepsFused) {
  Case ref = build(1, ExecutorBackend::kPool);
  SamplingHook want(*ref.solver, *ref.toy, 0, 1);  // a stop at every step
  ref.solver->runSteps(kSteps, &want);
  EXPECT_EQ(ref.solver->fusedSteps(), 0);
  for (ExecutorBackend backend : backends()) {
    for (int threads : {1, 2, 3}) {
      SCOPED_TRACE(testing::Message()
                   << "backend " << static_cast<int>(backend) << " threads " << threads);
      Case c = build(threads, backend);
      SamplingHook got(*c.solver, *c.toy, 120, 50);
      c.solver->runSteps(kSteps / 2, &got);  // in two runs, as a continued run does
      c.solver->runSteps(kSteps, &got);
      EXPECT_GT(c.solver->fusedSteps(), kSteps - kSteps / 50 - 10);
      EXPECT_EQ(result(c), result(ref));
      for (std::int64_t m = 0; m <= kSteps; ++m) {
        const auto k = static_cast<std::size_t>(m);
        EXPECT_EQ(got.ended[k], m >= 120 ? 1 : 0) << m;
        if (m >= 120) {
          EXPECT_EQ(got.rows[k], want.rows[k]) << "step " << m;
        }
      }
    }
  }
}

TEST(SolverRun, AdaptiveThreadsFusedBitIdentical) {
  Case ref = build(1, ExecutorBackend::kPool);
  ref.solver->runSteps(kSteps);
  for (ExecutorBackend backend : backends()) {
    Case c = build(2, backend, true);
    c.solver->runSteps(kSteps);
    EXPECT_EQ(result(c), result(ref)) << static_cast<int>(backend);
  }
}

// A DivergenceError from chunk 1 (of the update, or of beginStep in the fused phase) reaches
// runSteps' caller with its message, on 2 and 3 threads and either backend; with chunks 1 and 2
// both throwing, chunk 1's. The solver is then destroyed (no hang, no terminate).
TEST(SolverRun, ExceptionInAWorkersChunkReachesTheCaller) {
  for (ExecutorBackend backend : backends()) {
    for (int threads : {2, 3}) {
      for (bool in_begin : {false, true}) {
        SCOPED_TRACE(testing::Message()
                     << static_cast<int>(backend) << " " << threads << " " << in_begin);
        Case c = build(threads, backend);
        c.toy->throw_step = 100;
        c.toy->throw_in_begin = in_begin;
        c.toy->throw_chunk2 = 2;
        try {
          c.solver->runSteps(kSteps);
          ADD_FAILURE() << "no exception";
        } catch (const DivergenceError& e) {
          EXPECT_NE(std::string(e.what()).find("toy chunk 1"), std::string::npos) << e.what();
        }
        EXPECT_LE(c.solver->clock().step, 101);
      }
    }
  }
}

TEST(Executor, ExceptionInAChunkIsRethrownAfterTheJoinAndTheExecutorStaysUsable) {
  for (ExecutorBackend backend : backends()) {
    for (int threads : {2, 3}) {
      Executor ex(threads, backend);
      std::vector<int> done(threads, 0);
      auto body = [&](int b, int e) {
        if (b == 1) throw InputError("chunk one");
        done[b] = 1;
      };
      EXPECT_THROW(
          {
            try {
              ex.parallelFor(threads, body);
            } catch (const InputError& e) {
              EXPECT_STREQ(e.what(), "chunk one");
              throw;
            }
          },
          InputError);
      // The other chunks ran to their end before the rethrow.
      EXPECT_EQ(done[0], 1);
      if (threads == 3) {
        EXPECT_EQ(done[2], 1);
      }
      int sum = 0;
      ex.hold([&] {
        ex.parallelFor(threads, [&](int b, int e) {
          if (b == 0) sum = 1;
        });
      });
      EXPECT_EQ(sum, 1);
      EXPECT_THROW(ex.hold([] { throw InputError("from the master"); }), InputError);
    }
  }
}

// Adaptive threads with an injected clock: each step costs `parallel` or `serial` seconds by
// what it ran on. Probes at kWarmSteps choose all threads (1 < 0.97 x 1.5); the other core
// becoming busy at step 2000 (a parallel step then costs 3) is noticed within a watch window of
// kProbeSteps and probed again at once: one thread from then on, long before kReprobeSteps.
struct FakeClock {
  double t = 0.0;
  static double now(void* c) { return static_cast<FakeClock*>(c)->t; }
};

TEST(SolverRun, AdaptiveThreadsNoticeASlowStateThatStartsMidRun) {
  for (bool slow : {false, true}) {
    Network net(kDt);
    net.addBus("b");
    LoadParams lp;
    lp.p_W = 1e3;
    net.addLoad("ld", "b", lp);
    FakeClock clock;
    SolverOptions o;
    o.threads = 2;
    o.probe_clock = &FakeClock::now;
    o.probe_clock_ctx = &clock;
    Solver s(net, o);
    const std::int64_t busy_from = 2000;
    const std::int64_t noticed = busy_from + Solver::kProbeSteps + 2 * Solver::kProbeSteps + 1;
    for (std::int64_t n = 0; n < noticed; ++n) {
      s.step();
      const double parallel = slow && n >= busy_from ? 3.0 : 1.0;
      clock.t += s.runningParallel() ? parallel : 1.5;
      if (n == busy_from - 1) {
        EXPECT_TRUE(s.runningParallel());
      }
    }
    EXPECT_EQ(s.runningParallel(), !slow) << slow;
    ASSERT_LT(noticed, Solver::kWarmSteps + Solver::kReprobeSteps);
  }
}

}  // namespace
}  // namespace mg::net
