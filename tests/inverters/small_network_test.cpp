// The fused small-network step (inverters/small_network.h) against the general loop, its oracle:
// every qualifying kind run both ways (SolverOptions::fused_small_network), every node voltage
// compared bit for bit after every step and every element's saved state bit for bit at the end;
// the criterion (which networks are fused, and the fall-back steps), snapshots, the divergence
// guard and the absence of allocation.
#include "inverters/small_network.h"

#include <cstdint>
#include <cstring>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "inverters/inverter_bank.h"
#include "network/solver.h"
#include "tests/support/alloc_counter.h"

namespace mg::inv {
namespace {

struct Scenario {
  int inverters = 1;
  Fidelity fidelity = Fidelity::kSwitching;
  ControllerKind controller = ControllerKind::kSsmc;
  bool coupling = false;
  bool dynamic_coupling = true;  // coupling with an inductance (else a resistor)
  bool eliminate = true;
  double i_peak_A = 0.0;
  double dt_s = 1e-6;
  bool fault = false;   // a phase-a fault to ground from step 1500 to 2500 (a switch)
  bool events = false;  // reference, frequency, phase, dc step and ramp events
};

struct Sim {
  std::unique_ptr<net::Network> net;
  InverterBank* bank = nullptr;
  std::unique_ptr<net::Solver> solver;
};

Sim build(const Scenario& sc, bool fused) {
  Sim s;
  s.net = std::make_unique<net::Network>(sc.dt_s);
  auto bank = std::make_unique<InverterBank>(*s.net, sc.dt_s);
  bank->setLocalElimination(sc.eliminate);
  s.net->addBus("b0");
  net::LoadParams lp;
  lp.p_W = 4800.0 * sc.inverters;
  lp.q_var = 2400.0 * sc.inverters;
  lp.v_ll_rms_V = 110.0 * 1.7320508075688772;
  s.net->addLoad("ld0", "b0", lp);
  for (int k = 0; k < sc.inverters; ++k) {
    InverterParams p;
    p.name = "inv" + std::to_string(k);
    p.bus = "b0";
    p.fidelity = sc.fidelity;
    p.controller = sc.controller;
    p.dc.v_dc_V = 400;
    if (sc.fidelity == Fidelity::kAveraged) p.sampling.t_di_s = 10 * sc.dt_s;
    p.current_limit.i_peak_A = sc.i_peak_A;
    p.reference.phase_rad = 0.1 * k;
    if (sc.coupling) {
      p.filter.r_coupling_ohm = 0.025 * (k + 1);
      p.filter.l_coupling_H = sc.dynamic_coupling ? 10e-6 : 0.0;
    }
    bank->add(p);
  }
  s.bank = bank.get();
  s.net->add(std::move(bank));
  if (sc.fault) {
    net::FaultParams fp;
    fp.r_fault_ohm = 0.5;
    fp.interrupt_at_zero = false;
    net::SwitchGroup* g = s.net->addFault("f1", "b0", fp);
    s.net->schedule(1500 * sc.dt_s, "fault", [g](double) { g->command(true); });
    s.net->schedule(2500 * sc.dt_s, "clear", [g](double) { g->command(false); });
  }
  if (sc.events) {
    InverterBank* b = s.bank;
    s.net->schedule(1200 * sc.dt_s, "ref", [b](double) { b->setMagnitude(0, 80.0); });
    s.net->schedule(1700 * sc.dt_s, "f", [b](double t) { b->setFrequency(0, 50.5, t); });
    s.net->schedule(2100 * sc.dt_s, "ph", [b](double) { b->setPhase(0, 0.4); });
    s.net->schedule(2600 * sc.dt_s, "dc", [b](double) { b->setDcVoltage(0, 300.0); });
    s.net->schedule(3000 * sc.dt_s, "ramp",
                    [b](double t) { b->rampDcVoltage(0, 380.0, t, 500 * 1e-6); });
  }
  net::SolverOptions o;
  o.fused_small_network = fused;
  s.solver = std::make_unique<net::Solver>(*s.net, o);
  return s;
}

std::vector<unsigned char> saved(const net::Solver& s) {
  StateWriter w;
  s.saveState(w);
  return w.buffer();
}

// Runs the scenario both ways for `steps` steps, comparing every node voltage after each step
// and the whole saved state (every element's, the counters included) at the end. Returns the
// fused run's count of fused steps.
std::int64_t bothWays(const Scenario& sc, int steps) {
  Sim a = build(sc, true), b = build(sc, false);
  EXPECT_FALSE(b.solver->smallNetwork());
  const int nodes = a.net->nodeCount();
  for (int n = 0; n < steps; ++n) {
    a.solver->step();
    b.solver->step();
    if (std::memcmp(a.solver->voltages(), b.solver->voltages(), sizeof(double) * nodes) != 0) {
      ADD_FAILURE() << "node voltages differ after step " << n;
      return -1;
    }
  }
  EXPECT_EQ(saved(*a.solver), saved(*b.solver)) << "saved states differ";
  EXPECT_EQ(b.solver->smallNetworkSteps(), 0);
  return a.solver->smallNetworkSteps();
}

constexpr int kSteps = 6000;

TEST(SmallNetwork, OneSwitchingInverterIsFusedWithTheSameBits) {
  // Step 0 (energisation from zero) is damped by the general loop, with the checked solve.
  EXPECT_EQ(bothWays({}, kSteps), kSteps - 1);
}

TEST(SmallNetwork, OneSmcInverterIsFusedWithTheSameBits) {
  Scenario sc;
  sc.controller = ControllerKind::kSmc;
  EXPECT_EQ(bothWays(sc, kSteps), kSteps - 1);
}

TEST(SmallNetwork, AveragedInvertersAreFusedWithTheSameBits) {
  Scenario sc;
  sc.fidelity = Fidelity::kAveraged;
  EXPECT_EQ(bothWays(sc, kSteps), kSteps - 1);
  sc.controller = ControllerKind::kPi;
  sc.inverters = 2;
  EXPECT_EQ(bothWays(sc, kSteps), kSteps - 1);
}

TEST(SmallNetwork, EliminatedCouplingIsFusedWithTheSameBits) {
  Scenario sc;
  sc.coupling = true;
  EXPECT_EQ(bothWays(sc, kSteps), kSteps - 1);
  sc.dynamic_coupling = false;
  EXPECT_EQ(bothWays(sc, kSteps), kSteps - 1);
  sc.fidelity = Fidelity::kAveraged;
  EXPECT_EQ(bothWays(sc, kSteps), kSteps - 1);
}

TEST(SmallNetwork, AFewInvertersOnOneBusAreFusedWithTheSameBits) {
  Scenario sc;
  sc.inverters = 3;
  EXPECT_EQ(bothWays(sc, kSteps), kSteps - 1);
  sc.coupling = true;
  sc.inverters = kSmallNetworkMaxInverters;
  EXPECT_EQ(bothWays(sc, kSteps), kSteps - 1);
}

TEST(SmallNetwork, CurrentLimitingIsFusedWithTheSameBits) {
  Scenario sc;
  sc.i_peak_A = 20.0;  // below the rated peak current: the limiter acts every cycle
  EXPECT_EQ(bothWays(sc, kSteps), kSteps - 1);
  Sim a = build(sc, true);
  for (int n = 0; n < kSteps; ++n) a.solver->step();
  EXPECT_GT(a.bank->limitedSteps(0), 0);  // the limiter's path was exercised
  sc.fidelity = Fidelity::kAveraged;
  EXPECT_EQ(bothWays(sc, kSteps), kSteps - 1);
}

TEST(SmallNetwork, EventsActBetweenFusedSteps) {
  Scenario sc;
  sc.events = true;
  EXPECT_EQ(bothWays(sc, kSteps), kSteps - 1);
}

// A fault to ground is a switch: its closing and opening are topology changes, each taken by
// the general loop (two damping half steps, then the checked solve), and the fused step
// resumes after each.
TEST(SmallNetwork, ATopologyChangeFallsBackAndResumes) {
  Scenario sc;
  sc.fault = true;
  EXPECT_EQ(bothWays(sc, kSteps), kSteps - 3);
}

TEST(SmallNetwork, TheCriterion) {
  auto fused = [](const Scenario& sc, int threads = 1) {
    Sim s = build(sc, true);
    if (threads == 1) return s.solver->smallNetwork();
    net::SolverOptions o;
    o.threads = threads;
    return net::Solver(*s.net, o).smallNetwork();
  };
  EXPECT_TRUE(fused({}));
  EXPECT_FALSE(fused({}, 2));  // several threads: the general loop
  Scenario sc;
  sc.inverters = kSmallNetworkMaxInverters + 1;
  EXPECT_FALSE(fused(sc));
  sc = {};
  sc.controller = ControllerKind::kDm;  // switching PWM
  EXPECT_FALSE(fused(sc));
  sc.fidelity = Fidelity::kAveraged;  // averaged DM: fused
  EXPECT_TRUE(fused(sc));
  sc = {};
  sc.coupling = true;
  sc.eliminate = false;  // the filter node in the network: not diagonal
  EXPECT_FALSE(fused(sc));
}

// A network whose system is not diagonal (two buses joined by a line) is accepted by the
// factory but never ready: every step runs the general loop.
TEST(SmallNetwork, ANonDiagonalSystemTakesTheGeneralLoop) {
  net::Network net(1e-6);
  auto bank = std::make_unique<InverterBank>(net, 1e-6);
  net.addBus("b0");
  net.addBus("b1");
  net.addLine("l1", "b0", "b1", {0.01, 1e-5, 0.03, 3e-5, 0.0, 0.0});
  net::LoadParams lp;
  lp.p_W = 4800;
  lp.q_var = 2400;
  lp.v_ll_rms_V = 190.5;
  net.addLoad("ld", "b1", lp);
  InverterParams p;
  p.name = "inv0";
  p.bus = "b0";
  bank->add(p);
  net.add(std::move(bank));
  net::Solver s(net);
  for (int n = 0; n < 100; ++n) s.step();
  EXPECT_EQ(s.smallNetworkSteps(), 0);
}

TEST(SmallNetwork, ASnapshotOfAFusedRunContinuesBitIdentically) {
  Scenario sc;
  sc.events = true;
  Sim a = build(sc, true), ref = build(sc, false);
  for (int n = 0; n < 2000; ++n) {
    a.solver->step();
    ref.solver->step();
  }
  const std::vector<unsigned char> snap = saved(*a.solver);
  EXPECT_EQ(snap, saved(*ref.solver));
  Sim b = build(sc, true);
  StateReader r(snap.data(), snap.size());
  b.solver->restoreState(r);
  for (int n = 0; n < 2000; ++n) {
    b.solver->step();
    ref.solver->step();
  }
  EXPECT_EQ(saved(*b.solver), saved(*ref.solver));
  EXPECT_GT(b.solver->smallNetworkSteps(), 1990);
}

TEST(SmallNetwork, TheDivergenceGuardThrowsTheSameError) {
  auto message = [](bool fused) {
    Sim s = build({}, fused);
    for (int n = 0; n < 100; ++n) s.solver->step();
    s.solver->setVoltageLimit(1, 1.0);  // node b0.b
    try {
      for (int n = 0; n < 1000; ++n) s.solver->step();
    } catch (const DivergenceError& e) {
      return std::string(e.what()) + " at step " + std::to_string(s.solver->clock().step);
    }
    return std::string("no error");
  };
  const std::string fused = message(true);
  EXPECT_NE(fused.find("b0.b"), std::string::npos) << fused;
  EXPECT_EQ(fused, message(false));
}

TEST(SmallNetwork, AFusedStepDoesNotAllocate) {
  Sim s = build({}, true);
  for (int n = 0; n < 100; ++n) s.solver->step();
  const std::int64_t before = test::allocationCount();
  for (int n = 0; n < 1000; ++n) s.solver->step();
  EXPECT_EQ(test::allocationCount() - before, 0);
  EXPECT_EQ(s.solver->smallNetworkSteps(), 1099);
}

}  // namespace
}  // namespace mg::inv
