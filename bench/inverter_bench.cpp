// Cost of a network step with N grid-forming inverters (SSMC, Table I).
//
//   BM_OneInverter1us      one switching inverter with its rated load on one bus, dt = 1 us:
//                          the real-time factor of the paper's single-inverter case.
//   BM_Switching/n/threads N switching inverters (dt = 2 us) on a radial LV feeder: N / 5 buses
//                          in a chain of cable segments (pi model), a load at every bus, five
//                          inverters per bus each behind its service cable (coupling R-L, so the
//                          filter nodes are eliminated inside the bank).
//   BM_Averaged/n/threads  the same feeder, averaged fidelity at dt = 20 us (t_di = dt).
//   BM_SwitchingUneliminated/n/threads  the feeder with the filter nodes kept in the KLU system.
//   BM_SwitchingAllThreads, BM_AveragedAllThreads  n = 1000 on two threads with adaptive threads
//                          off (SolverOptions::adaptive_threads): the raw two-thread step.
//   BM_ForkJoin/threads    one empty parallelFor of the solver's executor.
// Counters: x_real_time (simulated / wall), wall_per_sim_s, phase_steps_per_s, ns_per_phase_step,
// solve_share (the KLU solve, timed apart on the same matrix, over the whole step), nodes (of the
// KLU system) and bytes_per_inverter. scripts/bench.sh turns the JSON into a table.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "inverters/inverter_bank.h"
#include "network/network.h"
#include "network/solver.h"

namespace {

using namespace mg;

constexpr double kVll = 110.0 * 1.7320508075688772;  // [V] Table I, 110 V rms per phase

struct Case {
  std::unique_ptr<net::Network> net;
  std::unique_ptr<net::Solver> solver;
  inv::InverterBank* bank = nullptr;
};

inv::InverterParams inverter(int k, const std::string& bus, inv::Fidelity fidelity, double dt,
                             bool coupling) {
  inv::InverterParams p;
  p.name = "inv" + std::to_string(k);
  p.bus = bus;
  p.fidelity = fidelity;
  p.dc.v_dc_V = 400;
  if (fidelity == inv::Fidelity::kAveraged) p.sampling.t_di_s = dt;
  if (coupling) {  // service cable, about 20 m of 16 mm2
    p.filter.r_coupling_ohm = 0.025;
    p.filter.l_coupling_H = 10e-6;
  }
  return p;
}

net::LoadParams load(double inverters) {
  net::LoadParams lp;
  lp.p_W = 4800 * inverters;  // Table I per inverter: 1600 W + 800 var per phase
  lp.q_var = 2400 * inverters;
  lp.v_ll_rms_V = kVll;
  return lp;
}

Case oneInverter(double dt) {
  Case c;
  c.net = std::make_unique<net::Network>(dt);
  auto bank = std::make_unique<inv::InverterBank>(*c.net, dt);
  c.net->addBus("b0");
  c.net->addLoad("ld0", "b0", load(1));
  bank->add(inverter(0, "b0", inv::Fidelity::kSwitching, dt, false));
  c.bank = bank.get();
  c.net->add(std::move(bank));
  c.solver = std::make_unique<net::Solver>(*c.net);
  return c;
}

Case feeder(int n, inv::Fidelity fidelity, double dt, int threads, bool eliminate,
            bool adaptive = true) {
  Case c;
  c.net = std::make_unique<net::Network>(dt);
  auto bank = std::make_unique<inv::InverterBank>(*c.net, dt);
  bank->setLocalElimination(eliminate);
  const int buses = std::max(1, n / 5);
  // 30 m segments of a 240 mm2 LV cable (sequence data per segment).
  const net::LineParams seg{0.0038, 0.0075e-3, 0.015, 0.03e-3, 0.009e-6, 0.006e-6};
  for (int b = 0; b < buses; ++b) {
    const std::string bus = "b" + std::to_string(b);
    c.net->addBus(bus);
    if (b > 0) c.net->addLine("l" + std::to_string(b), "b" + std::to_string(b - 1), bus, seg);
  }
  for (int b = 0; b < buses; ++b) {
    const int first = n * b / buses, last = n * (b + 1) / buses;
    c.net->addLoad("ld" + std::to_string(b), "b" + std::to_string(b), load(last - first));
    for (int k = first; k < last; ++k)
      bank->add(inverter(k, "b" + std::to_string(b), fidelity, dt, true));
  }
  c.bank = bank.get();
  c.net->add(std::move(bank));
  net::SolverOptions o;
  o.threads = threads;
  o.adaptive_threads = adaptive;
  c.solver = std::make_unique<net::Solver>(*c.net, o);
  return c;
}

// Seconds per KLU solve on the matrix of `c`, measured apart from the step.
double solveSeconds(const Case& c) {
  net::LinearSystem sys;
  net::MatrixStamper& g = sys.matrix().beginRecord();
  for (const auto& e : c.net->elements()) e->stampMatrix(g);
  sys.matrix().build(c.net->nodeCount());
  sys.initialise();
  // A fresh right-hand side for every solve: solving in place again and again would shrink b
  // into subnormals, whose arithmetic is far slower. The copy is timed apart and subtracted.
  const std::vector<double> rhs(c.net->nodeCount(), 1.0);
  std::vector<double> b = rhs;
  sys.solve(b.data());
  const int reps = std::max(200, 2000000 / std::max(1, c.net->nodeCount()));
  auto t0 = std::chrono::steady_clock::now();
  for (int r = 0; r < reps; ++r) {
    std::copy(rhs.begin(), rhs.end(), b.begin());
    sys.solve(b.data());
    benchmark::DoNotOptimize(b.data());
  }
  const std::chrono::duration<double> d = std::chrono::steady_clock::now() - t0;
  t0 = std::chrono::steady_clock::now();
  for (int r = 0; r < reps; ++r) {
    std::copy(rhs.begin(), rhs.end(), b.begin());
    benchmark::DoNotOptimize(b.data());
    benchmark::ClobberMemory();
  }
  const std::chrono::duration<double> copy = std::chrono::steady_clock::now() - t0;
  return std::max(0.0, d.count() - copy.count()) / reps;
}

void measure(benchmark::State& state, Case& c, int n, double dt) {
  const std::int64_t warm = std::max<std::int64_t>(200, std::min<std::int64_t>(2000, 2000000 / n));
  for (std::int64_t k = 0; k < warm; ++k) c.solver->step();  // past start-up
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : state) c.solver->step();
  const std::chrono::duration<double> wall = std::chrono::steady_clock::now() - t0;
  const double steps = static_cast<double>(state.iterations());
  const double phase_steps = steps * 3.0 * n;
  const double step_s = wall.count() / steps;
  state.counters["inverters"] = n;
  state.counters["threads"] = c.solver->threads();
  state.counters["ran_parallel"] = c.solver->runningParallel() ? 1 : 0;  // adaptive threads' choice
  state.counters["nodes"] = c.net->nodeCount();
  state.counters["phase_steps_per_s"] =
      benchmark::Counter(phase_steps, benchmark::Counter::kIsRate);
  state.counters["ns_per_phase_step"] = benchmark::Counter(
      phase_steps * 1e-9, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["wall_per_sim_s"] = step_s / dt;
  state.counters["x_real_time"] = dt / step_s;
  state.counters["solve_share"] = solveSeconds(c) / step_s;
  state.counters["bytes_per_inverter"] = static_cast<double>(inv::InverterBank::bytesPerInverter());
  state.counters["hot_bytes_per_inverter"] =
      static_cast<double>(inv::InverterBank::hotBytesPerInverter());
}

void BM_OneInverter1us(benchmark::State& state) {
  Case c = oneInverter(1e-6);
  measure(state, c, 1, 1e-6);
}

void feederBench(benchmark::State& state, inv::Fidelity fidelity, double dt, bool eliminate,
                 bool adaptive = true) {
  const int n = static_cast<int>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  Case c = feeder(n, fidelity, dt, threads, eliminate, adaptive);
  measure(state, c, n, dt);
}

void BM_Switching(benchmark::State& s) { feederBench(s, inv::Fidelity::kSwitching, 2e-6, true); }
void BM_Averaged(benchmark::State& s) { feederBench(s, inv::Fidelity::kAveraged, 20e-6, true); }
void BM_SwitchingUneliminated(benchmark::State& s) {
  feederBench(s, inv::Fidelity::kSwitching, 2e-6, false);
}
// Adaptive threads off: every step on all threads, whatever the fork-join costs.
void BM_SwitchingAllThreads(benchmark::State& s) {
  feederBench(s, inv::Fidelity::kSwitching, 2e-6, true, false);
}
void BM_AveragedAllThreads(benchmark::State& s) {
  feederBench(s, inv::Fidelity::kAveraged, 20e-6, true, false);
}

// BM_SwitchingRun/n/threads/backend: the feeder with adaptive threads off, stepped through
// Solver::runSteps (the fused run loop, one synchronisation per step; no hook) in batches of
// 256 steps per iteration, backend 0 the pool, 1 OpenMP (one region per batch). Counters per step;
// its time is per iteration: the steps_per_iteration counter gives the steps in it
// (scripts/bench_report.py divides by it).
void BM_SwitchingRun(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  constexpr double kDtRun = 2e-6;
  constexpr std::int64_t kBatch = 256;
  Case c = feeder(n, inv::Fidelity::kSwitching, kDtRun, 1, true, false);
  net::SolverOptions o;
  o.threads = static_cast<int>(state.range(1));
  o.adaptive_threads = false;
  o.backend = state.range(2) ? net::ExecutorBackend::kOpenMp : net::ExecutorBackend::kPool;
  c.solver = std::make_unique<net::Solver>(*c.net, o);
  c.solver->runSteps(2000);  // past start-up
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : state) c.solver->runSteps(c.solver->clock().step + kBatch);
  const std::chrono::duration<double> wall = std::chrono::steady_clock::now() - t0;
  const double steps = static_cast<double>(state.iterations()) * kBatch;
  state.counters["threads"] = c.solver->threads();
  state.counters["steps_per_iteration"] = static_cast<double>(kBatch);
  state.counters["us_per_step"] = wall.count() / steps * 1e6;
  state.counters["ns_per_phase_step"] = wall.count() / (steps * 3.0 * n) * 1e9;
  state.counters["fused_share"] =
      static_cast<double>(c.solver->fusedSteps()) / static_cast<double>(c.solver->clock().step);
}

void BM_ForkJoin(benchmark::State& state) {
  net::Executor ex(static_cast<int>(state.range(0)));
  std::vector<double> x(64, 0.0);
  for (auto _ : state) {
    ex.parallelFor(static_cast<int>(x.size()), [&](int b, int e) {
      for (int k = b; k < e; ++k) x[k] += 1.0;
    });
  }
  benchmark::DoNotOptimize(x.data());
  state.counters["threads"] = ex.threads();
}

// BM_ForkJoinHeld/backend: one empty parallelFor on two threads inside Executor::hold, as
// runSteps calls it (0 the pool: a fork-join; 1 OpenMP: two barriers of the held region).
void BM_ForkJoinHeld(benchmark::State& state) {
  net::Executor ex(2, state.range(0) ? net::ExecutorBackend::kOpenMp : net::ExecutorBackend::kPool);
  std::vector<double> x(64, 0.0);
  ex.hold([&] {
    for (auto _ : state) {
      ex.parallelFor(static_cast<int>(x.size()), [&](int b, int e) {
        for (int k = b; k < e; ++k) x[k] += 1.0;
      });
    }
  });
  benchmark::DoNotOptimize(x.data());
}

void sizes(benchmark::internal::Benchmark* b) {
  b->ArgNames({"n", "threads"});
  for (int n : {1, 10, 100, 1000})
    for (int t : {1, 2}) b->Args({n, t});
  b->Unit(benchmark::kMicrosecond)->UseRealTime();
}

BENCHMARK(BM_OneInverter1us)->Unit(benchmark::kNanosecond)->UseRealTime();
BENCHMARK(BM_Switching)->Apply(sizes);
BENCHMARK(BM_Averaged)->Apply(sizes);
BENCHMARK(BM_SwitchingUneliminated)
    ->ArgNames({"n", "threads"})
    ->Args({1000, 1})
    ->Args({1000, 2})
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();
BENCHMARK(BM_SwitchingAllThreads)
    ->ArgNames({"n", "threads"})
    ->Args({1000, 2})
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();
BENCHMARK(BM_AveragedAllThreads)
    ->ArgNames({"n", "threads"})
    ->Args({1000, 2})
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();
BENCHMARK(BM_SwitchingRun)
    ->ArgNames({"n", "threads", "omp"})
    ->Args({1000, 1, 0})
    ->Args({1000, 2, 0})
    ->Args({1000, 2, 1})
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();
BENCHMARK(BM_ForkJoinHeld)
    ->ArgName("omp")
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kNanosecond)
    ->UseRealTime();
BENCHMARK(BM_ForkJoin)->Arg(1)->Arg(2)->Unit(benchmark::kNanosecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
