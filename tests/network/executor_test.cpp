// The solver's fork-join pool: every index once, static chunks independent of timing, many
// fork-joins in a row, parked workers woken again, and the Solver's thread option.
#include "network/executor.h"

#include <chrono>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "network/network.h"
#include "network/solver.h"

namespace mg::net {
namespace {

TEST(Executor, CoversEveryIndexOnceInStaticChunks) {
  for (int threads : {1, 2, 3}) {
    Executor ex(threads);
    for (int n : {0, 1, 2, 3, 7, 1000}) {
      std::vector<int> hits(n, 0);
      std::vector<int> chunk_begin;
      ex.parallelFor(n, [&](int b, int e) {
        for (int k = b; k < e; ++k) ++hits[k];
      });
      for (int k = 0; k < n; ++k) ASSERT_EQ(hits[k], 1) << threads << " " << n << " " << k;
      // Chunk c is [n c / T, n (c + 1) / T): the same split on every call.
      std::vector<int> begins(threads, -1);
      ex.parallelFor(n, [&](int b, int e) {
        for (int c = 0; c < threads; ++c)
          if (b == static_cast<int>(static_cast<long long>(n) * c / threads)) begins[c] = e;
      });
      if (n >= threads && threads > 1) {
        for (int c = 0; c < threads; ++c)
          EXPECT_EQ(begins[c], static_cast<int>(static_cast<long long>(n) * (c + 1) / threads));
      }
    }
  }
}

TEST(Executor, ManyForkJoinsAndWakeUpAfterParking) {
  Executor ex(2);
  std::vector<double> x(64, 0.0);
  for (int r = 0; r < 5000; ++r)
    ex.parallelFor(64, [&](int b, int e) {
      for (int k = b; k < e; ++k) x[k] += 1.0;
    });
  for (double v : x) ASSERT_EQ(v, 5000.0);
  // Longer than the spin: the worker parks and must be woken by the next call.
  std::this_thread::sleep_for(std::chrono::microseconds(5 * Executor::kSpin_us));
  ex.parallelFor(64, [&](int b, int e) {
    for (int k = b; k < e; ++k) x[k] += 1.0;
  });
  for (double v : x) ASSERT_EQ(v, 5001.0);
}

TEST(Executor, SolverThreadsOption) {
  Network net(1e-6);
  net.addBus("b");
  LoadParams lp;
  lp.p_W = 1e3;
  net.addLoad("ld", "b", lp);
  SolverOptions o;
  o.threads = 2;
  Solver s(net, o);
  EXPECT_EQ(s.threads(), 2);
  o.threads = 0;
  EXPECT_THROW(Solver(net, o), InputError);
}

// Counts the steps whose StepContext carries a multi-thread executor.
class ExecutorSpy : public Element {
 public:
  ExecutorSpy() : Element("spy") {}
  void stampMatrix(MatrixStamper&) const override {}
  void beginStep(const StepContext& step, const double*) override {
    (step.executor->threads() > 1 ? parallel : serial) += 1;
  }
  void stampRhs(const StepContext&, double*) override {}
  void update(const StepContext&, const double*) override {}
  void saveState(StateWriter&) const override {}
  void restoreState(StateReader&) override {}
  int parallel = 0, serial = 0;
};

// Adaptive threads: the windows are fixed in steps (timing only decides what runs after them):
// all threads up to kWarmSteps + kProbeSteps, then kProbeSteps steps on one thread.
TEST(Executor, AdaptiveThreadsProbeOneThreadInAFixedWindow) {
  for (const bool adaptive : {true, false}) {
    Network net(1e-6);
    net.addBus("b");
    LoadParams lp;
    lp.p_W = 1e3;
    net.addLoad("ld", "b", lp);
    auto* spy = net.add(std::make_unique<ExecutorSpy>());
    SolverOptions o;
    o.threads = 2;
    o.adaptive_threads = adaptive;
    Solver s(net, o);
    const std::int64_t end_of_probe = Solver::kWarmSteps + 2 * Solver::kProbeSteps;
    for (std::int64_t n = 0; n < end_of_probe; ++n) s.step();
    if (adaptive) {
      EXPECT_EQ(spy->serial, Solver::kProbeSteps);
      EXPECT_EQ(spy->parallel, Solver::kWarmSteps + Solver::kProbeSteps);
    } else {
      EXPECT_EQ(spy->serial, 0);
      EXPECT_EQ(spy->parallel, end_of_probe);
      EXPECT_TRUE(s.runningParallel());
    }
  }
}

}  // namespace
}  // namespace mg::net
