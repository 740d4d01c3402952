// Three-phase builders, breakers and faults against hand-solved phasor networks.
#include "network/network.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <complex>
#include <map>
#include <numbers>
#include <random>

#include <Eigen/LU>

#include "core/error.h"
#include "network/solver.h"
#include "tests/network/test_util.h"
#include "tests/support/alloc_counter.h"

namespace mg::net {
namespace {

using cd = std::complex<double>;
using CMat = Eigen::Matrix<cd, Eigen::Dynamic, Eigen::Dynamic>;
using CVec = Eigen::Matrix<cd, Eigen::Dynamic, 1>;
constexpr double kF = 50.0, kW = 2 * std::numbers::pi * kF, kVll = 400.0;

// The test feeder: grid source at b1, breaker b1-b1x, line b1x-b2 (with shunt C), load at b2.
struct Feeder {
  SourceParams src{kVll, kF, 0.3, 0.05, 0.5e-3};
  LineParams line{0.1, 0.5e-3, 0.3, 1.5e-3, 1e-6, 0.6e-6};
  LoadParams load{30e3, 10e3, kVll, kF, LoadConnection::kStarGrounded, LoadArrangement::kParallel,
                  0.0};
  SwitchParams brk{1e-4, 1e8, true, true};
};

std::unique_ptr<Network> buildFeeder(const Feeder& f, double dt) {
  auto net = std::make_unique<Network>(dt);
  net->addBus("b1");
  net->addBus("b1x");
  net->addBus("b2");
  net->addSource("grid", "b1", f.src);
  net->addBreaker("brk", "b1", "b1x", f.brk);
  net->addLine("line", "b1x", "b2", f.line);
  net->addLoad("load", "b2", f.load);
  return net;
}

// Hand-built phasor model of the same feeder (complex amplitudes, x(t) = Re(X e^{jwt})).
// Nodes: b1 abc (0-2), b1x abc (3-5), b2 abc (6-8), optional fault star (9).
struct Phasor {
  CMat y;
  CVec i;
  explicit Phasor(int n) : y(CMat::Zero(n, n)), i(CVec::Zero(n)) {}
  void branch(int f, int t, cd g) {  // t < 0: ground
    y(f, f) += g;
    if (t >= 0) {
      y(t, t) += g;
      y(f, t) -= g;
      y(t, f) -= g;
    }
  }
  CVec solve() const { return y.fullPivLu().solve(i); }
};

Phasor feederPhasor(const Feeder& f, bool breaker_closed, int extra_nodes = 0) {
  Phasor p(9 + extra_nodes);
  const double amp = std::sqrt(2.0 / 3.0) * f.src.v_ll_rms_V;
  const cd ys = 1.0 / cd(f.src.r_ohm, kW * f.src.l_H);
  for (int k = 0; k < 3; ++k) {
    const double phi = f.src.phase_rad - k * 2 * std::numbers::pi / 3 - std::numbers::pi / 2;
    p.branch(k, -1, ys);
    p.i(k) += ys * std::polar(amp, phi);
    p.branch(k, 3 + k, breaker_closed ? 1.0 / f.brk.r_closed_ohm : 1.0 / f.brk.r_open_ohm);
  }
  // Line: Zabc from sequence values, shunt jwC/2 at each end.
  Eigen::Matrix3cd z, c;
  const cd z1(f.line.r1_ohm, kW * f.line.l1_H), z0(f.line.r0_ohm, kW * f.line.l0_H);
  const double c1 = f.line.c1_F, c0 = f.line.c0_F;
  for (int r = 0; r < 3; ++r)
    for (int q = 0; q < 3; ++q) {
      z(r, q) = r == q ? (2.0 * z1 + z0) / 3.0 : (z0 - z1) / 3.0;
      c(r, q) = r == q ? (2.0 * c1 + c0) / 3.0 : (c0 - c1) / 3.0;
    }
  const Eigen::Matrix3cd yl = z.inverse();
  const Eigen::Matrix3cd yc = cd(0, kW / 2) * c;
  for (int r = 0; r < 3; ++r)
    for (int q = 0; q < 3; ++q) {
      p.y(3 + r, 3 + q) += yl(r, q) + yc(r, q);
      p.y(6 + r, 6 + q) += yl(r, q) + yc(r, q);
      p.y(3 + r, 6 + q) -= yl(r, q);
      p.y(6 + r, 3 + q) -= yl(r, q);
    }
  // Load: per phase P/3 and Q/3 at V_ll/sqrt(3), parallel R and L.
  const double v2 = f.load.v_ll_rms_V * f.load.v_ll_rms_V / 3.0;
  for (int k = 0; k < 3; ++k) p.branch(6 + k, -1, cd(f.load.p_W / 3 / v2, -f.load.q_var / 3 / v2));
  return p;
}

// Fundamental phasors of each node voltage over the last two cycles of a run to t_end.
std::vector<cd> simulateTo(Network& net, Solver& solver, double t_end) {
  const double dt = net.dt_s();
  const int window = static_cast<int>(std::llround(2.0 / kF / dt));
  const std::int64_t last = solver.clock().stepsIn(t_end);
  std::vector<std::vector<double>> v(net.nodeCount());
  while (solver.clock().step < last) {
    solver.step();
    if (last - solver.clock().step < window)
      for (int n = 0; n < net.nodeCount(); ++n) v[n].push_back(solver.voltage(n));
  }
  std::vector<cd> out;
  const double t_start = solver.t_s() - (window - 1) * dt;
  for (auto& x : v) out.push_back(test::fundamental(x, dt, t_start, kF));
  return out;
}

double amplitude(const Feeder& f) { return std::sqrt(2.0 / 3.0) * f.src.v_ll_rms_V; }

TEST(Feeder, SteadyStateMatchesPhasorSolution) {
  Feeder f;
  auto net = buildFeeder(f, 10e-6);
  Solver solver(*net);
  const auto sim = simulateTo(*net, solver, 0.2);
  const CVec ph = feederPhasor(f, true).solve();
  for (int n = 0; n < 9; ++n)
    EXPECT_LT(std::abs(sim[n] - ph(n)), 1e-4 * amplitude(f)) << net->nodeName(n);
  EXPECT_EQ(solver.factorizations(), 1);
  EXPECT_EQ(solver.refactorizations(), 0);
}

// Every fault kind: post-fault steady state against the phasor network with the fault
// admittances added; then the fault clears (at current zeros) and the pre-fault state returns.
struct FaultCase {
  FaultParams::Kind kind;
  std::string phases;
};

class FaultKinds : public ::testing::TestWithParam<FaultCase> {};

TEST_P(FaultKinds, PostFaultSteadyStateMatchesPhasorAndClears) {
  Feeder f;
  const double rf = 0.5;
  auto net = buildFeeder(f, 10e-6);
  FaultParams fp;
  fp.kind = GetParam().kind;
  fp.phases = GetParam().phases;
  fp.r_fault_ohm = rf;
  SwitchGroup* fault = net->addFault("flt", "b2", fp);
  net->schedule(0.1, "apply", [fault](double) { fault->command(true); });
  net->schedule(0.35, "clear", [fault](double) { fault->command(false); });
  Solver solver(*net);

  // Count the steps in which some pole changed state, independently of the solver.
  int observed_changes = 0;
  std::vector<bool> state;
  auto poll = [&] {
    std::vector<bool> now;
    for (Switch* s : net->switches()) now.push_back(s->closed());
    if (!state.empty() && now != state) ++observed_changes;
    state = now;
  };
  poll();

  const int n_extra = fp.kind == FaultParams::Kind::kThreePhase ? 1 : 0;
  Phasor p = feederPhasor(f, true, n_extra);
  auto idx = [&](char ph) { return 6 + (ph - 'a'); };
  const std::string& phs = fp.phases;
  switch (fp.kind) {
    case FaultParams::Kind::kSlg:
    case FaultParams::Kind::kLlg:
    case FaultParams::Kind::kThreePhaseGround:
      for (char c : phs) p.branch(idx(c), -1, 1.0 / rf);
      break;
    case FaultParams::Kind::kLl:
      p.branch(idx(phs[0]), idx(phs[1]), 1.0 / rf);
      break;
    case FaultParams::Kind::kThreePhase:
      for (char c : phs) p.branch(idx(c), 9, 1.0 / rf);
      break;
  }
  const CVec faulted = p.solve();

  std::vector<cd> sim;
  const std::int64_t fault_end = solver.clock().stepsIn(0.3);
  const int window = static_cast<int>(std::llround(2.0 / kF / 10e-6));
  std::vector<std::vector<double>> v(9);
  while (solver.clock().step < fault_end) {
    solver.step();
    poll();
    if (fault_end - solver.clock().step < window)
      for (int n = 0; n < 9; ++n) v[n].push_back(solver.voltage(n));
  }
  const double t_start = solver.t_s() - (window - 1) * 10e-6;
  for (int n = 0; n < 9; ++n) {
    const cd got = test::fundamental(v[n], 10e-6, t_start, kF);
    EXPECT_LT(std::abs(got - faulted(n)), 2e-4 * amplitude(f)) << net->nodeName(n);
  }
  // The fault visibly depresses the faulted phase.
  EXPECT_LT(std::abs(faulted(idx(phs[0]))), 0.8 * amplitude(f));

  // Clearing: every pole opens at its current zero, then the pre-fault state returns.
  while (solver.t_s() < 0.6 - 1e-9) {
    solver.step();
    poll();
  }
  for (Switch* s : fault->poles) EXPECT_FALSE(s->closed());
  const auto after = simulateTo(*net, solver, 0.64);
  const CVec healthy = feederPhasor(f, true, n_extra).solve();
  for (int n = 0; n < 9; ++n) EXPECT_LT(std::abs(after[n] - healthy(n)), 2e-4 * amplitude(f));

  EXPECT_EQ(solver.refactorizations(), observed_changes);
  EXPECT_EQ(solver.topologyChanges(), observed_changes);
  EXPECT_GE(observed_changes, 2);  // applied, and at least one clearing step
  EXPECT_LE(observed_changes, 1 + static_cast<int>(phs.size()));
  EXPECT_EQ(solver.factorizations(), 1);  // no residual fallback was needed
}

const FaultCase kFaultCases[] = {
    {FaultParams::Kind::kSlg, "a"},          {FaultParams::Kind::kSlg, "c"},
    {FaultParams::Kind::kLl, "ab"},          {FaultParams::Kind::kLlg, "bc"},
    {FaultParams::Kind::kThreePhase, "abc"}, {FaultParams::Kind::kThreePhaseGround, "abc"}};

std::string faultCaseName(const ::testing::TestParamInfo<FaultCase>& info) {
  static const char* names[] = {"Slg", "Ll", "Llg", "ThreePhase", "ThreePhaseGround"};
  return std::string(names[static_cast<int>(info.param.kind)]) + "_" + info.param.phases;
}

INSTANTIATE_TEST_SUITE_P(AllKinds, FaultKinds, ::testing::ValuesIn(kFaultCases), faultCaseName);

TEST(Breaker, OpensAtCurrentZerosAndRecloses) {
  Feeder f;
  auto net = buildFeeder(f, 10e-6);
  SwitchGroup* brk = net->switchGroup("brk");
  net->schedule(0.1, "open", [brk](double) { brk->command(false); });
  net->schedule(0.3, "close", [brk](double) { brk->command(true); });
  Solver solver(*net);
  std::vector<double> open_times(3, -1.0);
  std::vector<double> i_at_open(3, 0.0);
  std::vector<double> last_i(3, 0.0);
  while (solver.t_s() < 0.2 - 1e-9) {
    solver.step();
    for (int k = 0; k < 3; ++k) {
      Switch* s = brk->poles[k];
      if (!s->closed() && open_times[k] < 0) {
        open_times[k] = solver.t_s();
        i_at_open[k] = last_i[k];
      }
      last_i[k] = s->current();
    }
  }
  // Each pole opened within a cycle of the command (the first opening shifts the other
  // poles' zeros), at a current no larger than one step's change near a zero, w I dt.
  const CVec pre = feederPhasor(f, true).solve();
  for (int k = 0; k < 3; ++k) {
    EXPECT_GE(open_times[k], 0.1);
    EXPECT_LE(open_times[k], 0.1 + 1.0 / kF);
    const double i_peak = std::abs((pre(k) - pre(3 + k)) / f.brk.r_closed_ohm);
    EXPECT_LT(std::abs(i_at_open[k]), 2.0 * kW * i_peak * 10e-6) << "pole " << k;
  }
  // Open state: b1 at the source's open-circuit voltage, b2 dead.
  const auto open = simulateTo(*net, solver, 0.28);
  const CVec ph_open = feederPhasor(f, false).solve();
  for (int n = 0; n < 9; ++n) EXPECT_LT(std::abs(open[n] - ph_open(n)), 1e-4 * amplitude(f));
  EXPECT_LT(std::abs(open[6]), 1e-3 * amplitude(f));
  const auto closed = simulateTo(*net, solver, 0.6);
  const CVec ph_closed = feederPhasor(f, true).solve();
  for (int n = 0; n < 9; ++n) EXPECT_LT(std::abs(closed[n] - ph_closed(n)), 1e-4 * amplitude(f));
  EXPECT_EQ(solver.refactorizations(), solver.topologyChanges());
  EXPECT_GE(solver.topologyChanges(), 2);
  EXPECT_LE(solver.topologyChanges(), 4);  // up to three pole openings and one closing
}

// Loads draw their rated P and Q at nominal voltage (measured from the waveforms).
struct LoadCase {
  LoadConnection connection;
  LoadArrangement arrangement;
  double q_var;
};
class LoadKinds : public ::testing::TestWithParam<LoadCase> {};

TEST_P(LoadKinds, DrawRatedPowerAtNominalVoltage) {
  const double dt = 10e-6;
  Network net(dt);
  net.addBus("b");
  SourceParams sp{kVll, kF, 0.0, 1e-6, 0.0};
  auto* src = net.addSource("stiff", "b", sp);
  LoadParams lp{20e3, GetParam().q_var, kVll, kF, GetParam().connection, GetParam().arrangement,
                0.0};
  net.addLoad("ld", "b", lp);
  Solver solver(net);
  solver.runUntil(0.3);
  const int n = static_cast<int>(std::llround(1.0 / kF / dt));
  double p = 0, q = 0;
  const Nodes3 b = net.bus("b").nodes;
  for (int k = 0; k < n; ++k) {
    solver.step();
    const Vec3 v(solver.voltage(b[0]), solver.voltage(b[1]), solver.voltage(b[2]));
    const Vec3 i = src->current();  // into the bus = load current
    p += v.dot(i);
    // q = (v_bc i_a + v_ca i_b + v_ab i_c) / sqrt(3)
    q += ((v[1] - v[2]) * i[0] + (v[2] - v[0]) * i[1] + (v[0] - v[1]) * i[2]) / std::sqrt(3.0);
  }
  p /= n;
  q /= n;
  EXPECT_NEAR(p, lp.p_W, 2e-4 * 20e3);
  EXPECT_NEAR(q, lp.q_var, 2e-4 * 20e3);
}

const LoadCase kLoadCases[] = {{LoadConnection::kStarGrounded, LoadArrangement::kParallel, 8e3},
                               {LoadConnection::kStarGrounded, LoadArrangement::kSeries, 8e3},
                               {LoadConnection::kStarGrounded, LoadArrangement::kParallel, -6e3},
                               {LoadConnection::kStarGrounded, LoadArrangement::kSeries, -6e3},
                               {LoadConnection::kStarFloating, LoadArrangement::kParallel, 8e3},
                               {LoadConnection::kDelta, LoadArrangement::kParallel, 8e3},
                               {LoadConnection::kDelta, LoadArrangement::kSeries, -6e3}};

INSTANTIATE_TEST_SUITE_P(AllKinds, LoadKinds, ::testing::ValuesIn(kLoadCases));

// Building the same feeder in another declaration order changes node numbers and the KLU
// ordering, but not the answer (to rounding).
TEST(Network, ResultsIndependentOfDeclarationOrder) {
  const double dt = 10e-6;
  auto build = [&](bool reversed) {
    auto net = std::make_unique<Network>(dt);
    std::vector<std::string> buses{"s", "m1", "m2", "m3"};
    if (reversed) std::reverse(buses.begin(), buses.end());
    for (auto& b : buses) net->addBus(b);
    std::vector<std::function<void()>> adds = {
        [&] {
          net->addSource("grid", "s", SourceParams{kVll, kF, 0.1, 0.02, 0.3e-3});
        },
        [&] {
          net->addLine("l1", "s", "m1", LineParams{0.05, 0.2e-3, 0.15, 0.6e-3, 0.5e-6, 0.3e-6});
        },
        [&] {
          net->addLine("l2", "m1", "m2", LineParams{0.08, 0.3e-3, 0.2, 0.9e-3, 0, 0});
        },
        [&] {
          net->addLine("l3", "m1", "m3", LineParams{0.04, 0.1e-3, 0.1, 0.3e-3, 0, 0});
        },
        [&] {
          net->addLoad("ld2", "m2",
                       LoadParams{15e3, 5e3, kVll, kF, LoadConnection::kStarGrounded,
                                  LoadArrangement::kParallel, 0});
        },
        [&] {
          net->addLoad(
              "ld3", "m3",
              LoadParams{8e3, -2e3, kVll, kF, LoadConnection::kDelta, LoadArrangement::kSeries, 0});
        },
        [&] {
          SwitchGroup* g =
              net->addFault("f", "m2", FaultParams{FaultParams::Kind::kLlg, "ab", 0.3, true});
          net->schedule(0.02, "on", [g](double) { g->command(true); });
          net->schedule(0.04, "off", [g](double) { g->command(false); });
        }};
    if (reversed) std::reverse(adds.begin(), adds.end());
    for (auto& a : adds) a();
    return net;
  };
  auto a = build(false), b = build(true);
  Solver sa(*a), sb(*b);
  double worst = 0;
  for (int k = 0; k < 6000; ++k) {
    sa.step();
    sb.step();
    for (const Bus& bus : a->buses())
      for (int p = 0; p < 3; ++p)
        worst = std::max(
            worst, std::abs(sa.voltage(bus.nodes[p]) - sb.voltage(b->bus(bus.name).nodes[p])));
  }
  EXPECT_LE(worst, 1e-9 * kVll);
  EXPECT_EQ(sa.topologyChanges(), sb.topologyChanges());
}

// Without damping, closing a fault onto a node with shunt capacitance leaves the trapezoidal
// rule ringing in the capacitor current (its factor (1 - a/2)/(1 + a/2) -> -1 for the stiff
// r_f C mode, a = dt/(r_f C) = 500 here). The two backward-Euler half steps shrink the
// disturbance handed back to the trapezoidal rule by (1 + h/(r_f C))^-1 per half step; the
// remainder of so stiff a mode still rings, 1/250 of the undamped amplitude.
TEST(Solver, CriticalDampingRemovesTrapezoidalRinging) {
  auto ringing = [](bool damp) {
    const double dt = 10e-6;
    Network net(dt);
    net.addBus("b");
    net.addSource("grid", "b", SourceParams{kVll, kF, 1.0, 0.05, 1e-3});
    auto* cap = net.add(std::make_unique<Capacitor<3>>("c", net.bus("b").nodes, kGround3,
                                                       Mat3::Identity() * 20e-6, dt));
    SwitchGroup* g = net.addFault(
        "f", "b", FaultParams{FaultParams::Kind::kThreePhaseGround, "abc", 1e-3, true});
    net.schedule(0.0203, "on", [g](double) { g->command(true); });
    SolverOptions opt;
    opt.damp_discontinuities = damp;
    Solver solver(net, opt);
    solver.runUntil(0.0203);
    double worst = 0;
    for (int k = 0; k < 50; ++k) {
      solver.step();
      if (k >= 5) worst = std::max(worst, cap->current().cwiseAbs().maxCoeff());
    }
    return worst;
  };
  const double undamped = ringing(false), damped = ringing(true);
  EXPECT_GT(undamped, 500.0);  // hundreds of amperes of spurious capacitor current
  EXPECT_LT(damped, 0.01 * undamped);
}

TEST(Solver, StepLoopDoesNotAllocate) {
  Feeder f;
  auto net = buildFeeder(f, 10e-6);
  SwitchGroup* fault =
      net->addFault("flt", "b2", FaultParams{FaultParams::Kind::kLl, "ab", 0.5, true});
  net->schedule(0.01, "apply", [fault](double) { fault->command(true); });
  net->schedule(0.02, "clear", [fault](double) { fault->command(false); });
  Solver solver(*net);
  const std::int64_t before = test::allocationCount();
  solver.runUntil(0.04);
  EXPECT_EQ(test::allocationCount(), before);
  EXPECT_GE(solver.refactorizations(), 2);
}

// A negative resistance pumps energy in: the guard stops the run, naming node and time.
TEST(Solver, DivergenceGuardNamesNodeTimeAndValue) {
  const double dt = 10e-6;
  Network net(dt);
  net.addBus("b");
  net.addSource("grid", "b", SourceParams{kVll, kF, 0.0, 0.1, 1e-3});
  net.add(std::make_unique<RlBranch<1>>("neg", std::array{net.bus("b").nodes[0]},
                                        std::array{kGround},
                                        Eigen::Matrix<double, 1, 1>::Constant(-0.5),
                                        Eigen::Matrix<double, 1, 1>::Constant(1e-3), dt));
  Solver solver(net);
  solver.setVoltageLimit(net.node("b.a"), 2000.0);
  try {
    solver.runUntil(1.0);
    FAIL() << "no divergence detected";
  } catch (const DivergenceError& e) {
    EXPECT_EQ(e.where(), "node b.a");
    EXPECT_GT(std::abs(e.value()), 2000.0);
    EXPECT_GT(e.t_s(), 0.0);
    EXPECT_LT(e.t_s(), 1.0);
  }
}

TEST(Network, BadBuilderInputNamesElementAndField) {
  Network net(1e-6);
  net.addBus("b");
  try {
    net.addLoad("ld", "b",
                LoadParams{-5, 0, 0, kF, LoadConnection::kDelta, LoadArrangement::kSeries, 0});
    FAIL();
  } catch (const InputError& e) {
    ASSERT_EQ(e.problems().size(), 2u);
    EXPECT_EQ(e.problems()[0], "load 'ld': p_W must be >= 0 (a load absorbs power)");
    EXPECT_EQ(e.problems()[1], "load 'ld': v_ll_rms_V must be > 0");
  }
  EXPECT_THROW(net.addLine("l", "b", "nowhere", LineParams{1, 0, 0, 0, 0, 0}), InputError);
  EXPECT_THROW(net.addFault("f", "b", FaultParams{FaultParams::Kind::kLl, "aa", 1, true}),
               InputError);
  EXPECT_THROW(net.addBus("b"), InputError);
}

// The measurement behind kMinImpedanceOhmPerVolt: a 400 V source behind r (no inductance)
// feeding a resistive load of 55 A rms. Its current is y (e - v) with the bus voltage v rounded to
// about 1e-16 of itself, so the error is about 1e-16 e / r: printed per r, and checked to follow
// that law, to stay within 1e-6 A at the bound r = kMinImpedanceOhmPerVolt * e_peak, and to be
// far off at r = 1e-20 ohm (the case of issue 12: 8.4e6 A for 55 A).
TEST(Network, SourceCurrentErrorIsTheVoltageRoundingOverTheImpedance) {
  constexpr double kDt = 10e-6, r_load = 4.2;
  const double e_peak = std::sqrt(2.0 / 3.0) * kVll;
  auto worstError = [&](double r) {
    Network net(kDt);
    net.addBus("b1");
    auto* src = net.addSource("g", "b1", SourceParams{kVll, kF, 0.0, r, 0.0});
    net.addLoad("ld", "b1",
                LoadParams{kVll * kVll / r_load, 0.0, kVll, kF, LoadConnection::kStarGrounded,
                           LoadArrangement::kParallel, 0.0});
    Solver solver(net);
    double worst = 0.0;
    for (int n = 0; n < 2000; ++n) {
      solver.step();
      const Vec3 e = src->emfAt(solver.t_s());
      for (int k = 0; k < 3; ++k)
        worst = std::max(worst, std::abs(src->current()[k] - e[k] / (r + r_load)));
    }
    return worst;
  };
  for (double r = 1e-3; r > 1e-21; r /= 10) {
    const double worst = worstError(r);
    std::printf(
        "source r = %.0e ohm: max |i - e / (r + r_load)| = %.3g A (1e-16 e_peak / r = %.3g A)\n", r,
        worst, 1e-16 * e_peak / r);
    EXPECT_LT(worst, 10.0 * 1e-16 * e_peak / r + 1e-12) << "r = " << r;
  }
  const double r_min = kMinImpedanceOhmPerVolt * e_peak;
  const double at_bound = worstError(r_min);
  std::printf("source r = %.3g ohm (the bound): max error %.3g A\n", r_min, at_bound);
  EXPECT_LT(at_bound, 1e-5 / 3);  // 1e-5 A with a factor 3 to spare
  EXPECT_GT(worstError(1e-20), 1e3);
}

// The measurement behind kMaxSequenceRatio: an SLG fault (r_f) at the end of a resistive line
// (r1, r0 = ratio r1) fed by a resistive source draws i_f = 3 e_a / (2 z1 + z0 + 3 r_f) with
// z1 = r_s + r1, z0 = r_s + r0 (sequence networks in series). The zero sequence is the weaker
// one; its admittance reaches the solve as the difference of the phase matrices' self and
// mutual terms, to about 1e-16 of the positive sequence's, so the relative error grows as
// 1e-16 ratio: printed per ratio, within 1e-9 at the bound, and wrong by more than 1 % at 1e15.
TEST(Network, SlgFaultCurrentErrorGrowsWithTheSequenceRatio) {
  constexpr double kDt = 10e-6, r_s = 0.05, r1 = 0.5, r_f = 1.0;
  auto worstRelativeError = [&](double ratio) {
    Network net(kDt);
    net.addBus("b1");
    net.addBus("b2");
    auto* src = net.addSource("g", "b1", SourceParams{kVll, kF, 0.0, r_s, 0.0});
    net.addLine("l", "b1", "b2", LineParams{r1, 0.0, ratio * r1, 0.0, 0.0, 0.0});
    SwitchGroup* f = net.addFault("f", "b2", FaultParams{FaultParams::Kind::kSlg, "a", r_f, false});
    f->command(true);
    Solver solver(net);
    double worst = 0.0, peak = 0.0;
    for (int n = 0; n < 2000; ++n) {
      solver.step();
      const double i =
          3.0 * src->emfAt(solver.t_s())[0] / (2.0 * (r_s + r1) + (r_s + ratio * r1) + 3.0 * r_f);
      worst = std::max(worst, std::abs(f->poles[0]->current() - i));
      peak = std::max(peak, std::abs(i));
    }
    return worst / peak;
  };
  for (double ratio = 1.0; ratio <= 1e17; ratio *= 10) {
    const double e = worstRelativeError(ratio);
    std::printf("r0 / r1 = %.0e: max |i_f - exact| / peak = %.3g\n", ratio, e);
    EXPECT_LT(e, 100.0 * 1e-16 * ratio + 1e-13) << "ratio " << ratio;
  }
  EXPECT_LT(worstRelativeError(kMaxSequenceRatio), 1e-9);
  EXPECT_GT(worstRelativeError(1e15), 0.01);
}

// A line whose sequences are far apart (r0 = 1e19 r1): in the phases Z's self and mutual terms
// are equal to the last bit ((2 r1 + r0)/3 and (r0 - r1)/3), so a phase-domain inverse of Z is
// singular (the determinant assertion of issue 12); per sequence each Y is exact. Balanced
// resistive feeder: the phase currents are e / (r_source + r1 + r_load), the positive sequence.
TEST(Network, LineWithSequencesFarApartCarriesThePositiveSequenceExactly) {
  constexpr double kDt = 10e-6, r_src = 0.05, r1 = 2.0, r_load = 8.0;
  for (const double r0 : {3.0 * r1, 1e19 * r1}) {
    Network net(kDt);
    net.addBus("b1");
    net.addBus("b2");
    auto* src = net.addSource("g", "b1", SourceParams{kVll, kF, 0.0, r_src, 0.0});
    const LineProbe line = net.addLine("l", "b1", "b2", LineParams{r1, 0.0, r0, 0.0, 0.0, 0.0});
    // A star-grounded resistive load of r_load per phase: P = 3 (V / sqrt3)^2 / r_load.
    net.addLoad("ld", "b2",
                LoadParams{kVll * kVll / r_load, 0.0, kVll, kF, LoadConnection::kStarGrounded,
                           LoadArrangement::kParallel, 0.0});
    Solver solver(net);
    double worst = 0.0;
    for (int n = 0; n < 200; ++n) {
      solver.step();
      const Vec3 e = src->emfAt(solver.t_s());
      for (int k = 0; k < 3; ++k)
        worst = std::max(worst, std::abs(line.current()[k] - e[k] / (r_src + r1 + r_load)));
    }
    EXPECT_LT(worst, 1e-12 * std::sqrt(2.0 / 3.0) * kVll / (r_src + r1 + r_load)) << "r0 = " << r0;
  }
}

// Per-phase loads against the hand phasor solution. A stiff source feeds one load; over one
// cycle the complex power of each phase, S_k = V_k conj(I_k) / 2 (peak phasors of the bus's
// phase voltage and the current into the load), is what the legs draw.
struct PhaseRun {
  std::array<cd, 3> s;  // [VA] per phase, P + jQ
  std::array<cd, 3> v, i;
};

PhaseRun runPhases(const LoadParams& lp) {
  const double dt = 10e-6;
  Network net(dt);
  net.addBus("b");
  auto* src = net.addSource("stiff", "b", SourceParams{kVll, kF, 0.0, 1e-6, 0.0});
  net.addLoad("ld", "b", lp);
  Solver solver(net);
  solver.runUntil(0.2);
  const int n = static_cast<int>(std::llround(1.0 / kF / dt));
  std::array<std::vector<double>, 3> v, i;
  const Nodes3 b = net.bus("b").nodes;
  const double t0 = solver.t_s() + dt;
  for (int k = 0; k < n; ++k) {
    solver.step();
    for (int ph = 0; ph < 3; ++ph) {
      v[ph].push_back(solver.voltage(b[ph]));
      i[ph].push_back(src->current()[ph]);
    }
  }
  PhaseRun r;
  for (int ph = 0; ph < 3; ++ph) {
    r.v[ph] = test::fundamental(v[ph], dt, t0, kF);
    r.i[ph] = test::fundamental(i[ph], dt, t0, kF);
    r.s[ph] = r.v[ph] * std::conj(r.i[ph]) / 2.0;
  }
  return r;
}

TEST(LoadPhases, SinglePhaseStarLoadDrawsOnItsPhaseOnly) {
  LoadParams lp{2e3, 1e3, kVll, kF, LoadConnection::kStarGrounded, LoadArrangement::kParallel, 0};
  lp.phases = "b";
  const PhaseRun r = runPhases(lp);
  EXPECT_NEAR(r.s[1].real(), 2e3, 0.5);
  EXPECT_NEAR(r.s[1].imag(), 1e3, 0.5);
  // The source's current carries the bus voltage's rounding over its 1 uohm (a few 1e-8 A).
  for (int ph : {0, 2}) EXPECT_NEAR(std::abs(r.i[ph]), 0.0, 1e-6) << ph;
}

TEST(LoadPhases, DeltaLegBetweenTwoPhases) {
  // One leg b-c of 3 kW, -1 kvar (series R-C) at the line-to-line voltage: its current enters at
  // b and leaves at c (I_b = -I_c), and S_leg = (V_b - V_c) conj(I_b) / 2.
  LoadParams lp{3e3, -1e3, kVll, kF, LoadConnection::kDelta, LoadArrangement::kSeries, 0};
  lp.phases = "bc";
  const PhaseRun r = runPhases(lp);
  const cd s_leg = (r.v[1] - r.v[2]) * std::conj(r.i[1]) / 2.0;
  EXPECT_NEAR(s_leg.real(), 3e3, 0.5);
  EXPECT_NEAR(s_leg.imag(), -1e3, 0.5);
  EXPECT_NEAR(std::abs(r.i[1] + r.i[2]), 0.0, 1e-6);
  EXPECT_NEAR(std::abs(r.i[0]), 0.0, 1e-6);
  // The two phases share the leg's power unequally (the leg is 30 degrees off each phase).
  EXPECT_NEAR((r.s[1] + r.s[2]).real(), 3e3, 0.5);
}

TEST(LoadPhases, UnbalancedPerLegPowers) {
  LoadParams lp{0, 0, kVll, kF, LoadConnection::kStarGrounded, LoadArrangement::kParallel, 0};
  lp.per_leg = true;
  lp.leg_p_W = {1e3, 4e3, 2.5e3};
  lp.leg_q_var = {0.0, 1e3, -0.5e3};
  const PhaseRun r = runPhases(lp);
  for (int ph = 0; ph < 3; ++ph) {
    EXPECT_NEAR(r.s[ph].real(), lp.leg_p_W[ph], 0.5) << ph;
    EXPECT_NEAR(r.s[ph].imag(), lp.leg_q_var[ph], 0.5) << ph;
  }
}

TEST(LoadPhases, DeltaAbcPerLegPowersInLegOrder) {
  LoadParams lp{0, 0, kVll, kF, LoadConnection::kDelta, LoadArrangement::kParallel, 0};
  lp.per_leg = true;
  lp.leg_p_W = {1e3, 2e3, 3e3};  // ab, bc, ca
  lp.leg_q_var = {0.5e3, 0.0, 0.0};
  const PhaseRun r = runPhases(lp);
  // Leg currents from the phase currents are not unique (a circulating current); the leg
  // voltages and impedances are: S_ab = |V_ab|^2 conj(Y_ab) / 2 with Y from P and Q at v_ll.
  const double vll2 = kVll * kVll;
  for (int k = 0; k < 3; ++k) {
    const cd vleg = r.v[k] - r.v[(k + 1) % 3];
    const cd y(lp.leg_p_W[k] / vll2, -lp.leg_q_var[k] / vll2);  // rms: S = |V|^2 conj(Y)
    const cd s = std::norm(vleg) / 2.0 * std::conj(y);
    EXPECT_NEAR(s.real(), lp.leg_p_W[k], 0.5) << k;
    EXPECT_NEAR(s.imag(), lp.leg_q_var[k], 0.5) << k;
  }
  EXPECT_NEAR((r.s[0] + r.s[1] + r.s[2]).real(), 6e3, 1.0);
  EXPECT_NEAR((r.s[0] + r.s[1] + r.s[2]).imag(), 0.5e3, 1.0);
}

TEST(LoadPhases, FloatingStarOnTwoPhasesIsTwoLegsInSeries) {
  // Its star point floats to the middle of a and b: each leg sees V_ab / 2, not v_ll / sqrt 3.
  LoadParams lp{2e3, 0, kVll, kF, LoadConnection::kStarFloating, LoadArrangement::kParallel, 0};
  lp.phases = "ab";
  const PhaseRun r = runPhases(lp);
  const double r_leg = kVll * kVll / 3.0 / 1e3;  // each leg: 1 kW at v_ll / sqrt 3
  EXPECT_NEAR((r.s[0] + r.s[1]).real(), kVll * kVll / (2.0 * r_leg), 0.5);
  EXPECT_NEAR(std::abs(r.i[0] + r.i[1]), 0.0, 1e-6);
}

TEST(LoadPhases, BadPhasesAreRefused) {
  Network net(1e-5);
  net.addBus("b");
  auto expectThrow = [&](LoadConnection c, const std::string& phases, const std::string& what) {
    LoadParams lp{1e3, 0, kVll, kF, c, LoadArrangement::kParallel, 0};
    lp.phases = phases;
    try {
      net.addLoad("ld", "b", lp);
      ADD_FAILURE() << phases;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  expectThrow(LoadConnection::kStarGrounded, "ba", "phases 'ba' do not fit a star");
  expectThrow(LoadConnection::kStarGrounded, "", "phases '' do not fit a star");
  expectThrow(LoadConnection::kDelta, "ac", "phases 'ac' do not fit a delta");
  expectThrow(LoadConnection::kStarFloating, "c", "a floating star needs at least two phases");
}

}  // namespace
}  // namespace mg::net
