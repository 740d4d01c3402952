// Cost of a network step with N grid-forming inverters (SSMC, Table I), each on its own bus
// with its rated load, so the network solve is small per node and the inverter work dominates.
// Reports ns per step and ns per inverter-phase-step, for switching (dt = 2 us) and averaged
// (dt = 20 us) fidelity.
#include <benchmark/benchmark.h>

#include "inverters/inverter_bank.h"
#include "network/network.h"
#include "network/solver.h"

namespace {

using namespace mg;

struct Farm {
  std::unique_ptr<net::Network> net;
  std::unique_ptr<net::Solver> solver;
};

Farm islands(int n, inv::Fidelity fidelity, double dt) {
  Farm f;
  f.net = std::make_unique<net::Network>(dt);
  auto bank = std::make_unique<inv::InverterBank>(*f.net, dt);
  for (int k = 0; k < n; ++k) {
    const std::string bus = "b" + std::to_string(k);
    f.net->addBus(bus);
    net::LoadParams lp;
    lp.p_W = 4800;
    lp.q_var = 2400;
    lp.v_ll_rms_V = 110.0 * std::sqrt(3.0);
    f.net->addLoad("ld" + std::to_string(k), bus, lp);
    inv::InverterParams p;
    p.name = "inv" + std::to_string(k);
    p.bus = bus;
    p.fidelity = fidelity;
    p.dc.v_dc_V = 400;
    if (fidelity == inv::Fidelity::kAveraged) p.sampling.t_di_s = dt;
    bank->add(p);
  }
  f.net->add(std::move(bank));
  f.solver = std::make_unique<net::Solver>(*f.net);
  return f;
}

void run(benchmark::State& state, inv::Fidelity fidelity, double dt) {
  const int n = static_cast<int>(state.range(0));
  Farm f = islands(n, fidelity, dt);
  for (int k = 0; k < 2000; ++k) f.solver->step();  // past start-up
  for (auto _ : state) f.solver->step();
  const double phase_steps = static_cast<double>(state.iterations()) * 3.0 * n;
  state.counters["inverters"] = n;
  state.counters["phase_steps_per_s"] = benchmark::Counter(phase_steps, benchmark::Counter::kIsRate);
  state.counters["ns_per_phase_step"] = benchmark::Counter(
      phase_steps * 1e-9, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  // Wall seconds per simulated second.
  state.counters["wall_per_sim_s"] = benchmark::Counter(
      static_cast<double>(state.iterations()) * dt, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void BM_SwitchingInverters(benchmark::State& state) { run(state, inv::Fidelity::kSwitching, 2e-6); }
void BM_AveragedInverters(benchmark::State& state) { run(state, inv::Fidelity::kAveraged, 20e-6); }
BENCHMARK(BM_SwitchingInverters)->Arg(1)->Arg(10)->Arg(100)->Arg(1000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_AveragedInverters)->Arg(1)->Arg(10)->Arg(100)->Arg(1000)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
