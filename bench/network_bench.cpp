// Cost of one network step (events, rhs, KLU solve, history updates) on radial feeders of N
// three-phase buses: a source at the head, a pi-line segment between consecutive buses and a
// load at each. Reports ns per step and ns per node; it should grow linearly in N.
#include <benchmark/benchmark.h>

#include "network/network.h"
#include "network/solver.h"

namespace {

using namespace mg::net;

std::unique_ptr<Network> radialFeeder(int buses, double dt) {
  auto net = std::make_unique<Network>(dt);
  for (int k = 0; k < buses; ++k) net->addBus("b" + std::to_string(k));
  net->addSource("grid", "b0", SourceParams{400.0, 50.0, 0.0, 0.01, 0.1e-3});
  const LineParams seg{0.02, 0.03e-3, 0.06, 0.09e-3, 0.02e-6, 0.01e-6};
  for (int k = 1; k < buses; ++k) {
    net->addLine("l" + std::to_string(k), "b" + std::to_string(k - 1), "b" + std::to_string(k),
                 seg);
    net->addLoad("ld" + std::to_string(k), "b" + std::to_string(k),
                 LoadParams{2e3, 0.5e3, 400.0, 50.0, LoadConnection::kStarGrounded,
                            LoadArrangement::kParallel, 0.0});
  }
  return net;
}

void BM_RadialFeederStep(benchmark::State& state) {
  const int buses = static_cast<int>(state.range(0));
  auto net = radialFeeder(buses, 2e-6);
  Solver solver(*net);
  for (int k = 0; k < 100; ++k) solver.step();  // past the energising step
  for (auto _ : state) solver.step();
  const double nodes = net->nodeCount();
  state.counters["nodes"] = nodes;
  state.counters["ns_per_node"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * nodes * 1e-9,
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_RadialFeederStep)
    ->Arg(10)
    ->Arg(100)
    ->Arg(1000)
    ->Arg(10000)
    ->Unit(benchmark::kMicrosecond);

// The KLU solve alone on the same matrix, to split a step into solve and element work.
void BM_RadialFeederSolveOnly(benchmark::State& state) {
  const int buses = static_cast<int>(state.range(0));
  auto net = radialFeeder(buses, 2e-6);
  LinearSystem sys;
  MatrixStamper& g = sys.matrix().beginRecord();
  for (const auto& e : net->elements()) e->stampMatrix(g);
  sys.matrix().build(net->nodeCount());
  sys.initialise();
  std::vector<double> b(net->nodeCount(), 1.0);
  sys.solve(b.data());
  for (auto _ : state) {
    sys.solve(b.data());
    benchmark::DoNotOptimize(b.data());
  }
  state.counters["nodes"] = net->nodeCount();
  state.counters["ns_per_node"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * net->nodeCount() * 1e-9,
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_RadialFeederSolveOnly)
    ->Arg(10)
    ->Arg(100)
    ->Arg(1000)
    ->Arg(10000)
    ->Unit(benchmark::kMicrosecond);

void BM_RadialFeederRefactor(benchmark::State& state) {
  const int buses = static_cast<int>(state.range(0));
  auto net = radialFeeder(buses, 2e-6);
  SwitchGroup* f =
      net->addFault("f", "b" + std::to_string(buses / 2),
                    FaultParams{FaultParams::Kind::kThreePhaseGround, "abc", 0.1, false});
  Solver solver(*net);
  bool on = false;
  for (auto _ : state) {
    on = !on;
    f->command(on);
    solver.step();  // one refactor + damping half steps
  }
  state.counters["nodes"] = net->nodeCount();
}
BENCHMARK(BM_RadialFeederRefactor)->Arg(100)->Arg(1000)->Arg(10000)->Unit(benchmark::kMicrosecond);

// The passive bank's update alone (all lines and loads of the feeder, 9 items per bus), serial
// (threads 1) or split on the solver's executor whatever the size: where the two cross is
// PassiveBank::kParallelItems.
void BM_PassiveBankUpdate(benchmark::State& state) {
  const int buses = static_cast<int>(state.range(0));
  auto net = radialFeeder(buses, 2e-6);
  SolverOptions o;
  o.threads = static_cast<int>(state.range(1));
  Solver solver(*net, o);
  for (int k = 0; k < 100; ++k) solver.step();
  PassiveBank* bank = net->passiveBank();
  bank->setParallelItems(0);
  const StepContext ctx{0.0, 2e-6, 2e-6, Integration::kTrapezoidal, &solver.executor()};
  for (auto _ : state) {
    bank->update(ctx, solver.voltages());
    benchmark::ClobberMemory();
  }
  state.counters["items"] = bank->size();
}
BENCHMARK(BM_PassiveBankUpdate)
    ->ArgsProduct({{10, 30, 60, 100, 200, 400}, {1, 2}})
    ->ArgNames({"buses", "threads"})
    ->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
