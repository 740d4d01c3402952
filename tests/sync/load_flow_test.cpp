// The load flow (sync/load_flow.h) against phasor solutions written out here, and the states it
// sets against the stepped network.
#include "sync/load_flow.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstdio>

#include <Eigen/Dense>

#include "core/error.h"
#include "microgrid_rig.h"

namespace mg::sync {
namespace {

using C = std::complex<double>;
constexpr double kTwoPi = 6.283185307179586;

// Two droop units (no coupling impedance: u_o is the bus) on lines 0.1 ohm + 2 mH and 0.2 ohm +
// 4 mH to a series R-L load of 2.4 kW + 0.6 kvar at 190.5 V line-to-line.
struct TwoDroop {
  test::MicrogridRig rig{test::TargetKind::kBankAveraged, 10e-6};
  explicit TwoDroop(OuterMode second = OuterMode::kDroop) {
    auto& net = rig.net();
    for (const char* b : {"b1", "b2", "pcc"}) net.addBus(b);
    net.addLine("l1", "b1", "pcc", {0.1, 2e-3, 0.0, 0.0, 0.0, 0.0});
    net.addLine("l2", "b2", "pcc", {0.2, 4e-3, 0.0, 0.0, 0.0, 0.0});
    net::LoadParams lp;
    lp.p_W = 2400;
    lp.q_var = 600;
    lp.v_ll_rms_V = 190.52559;
    lp.arrangement = net::LoadArrangement::kSeries;
    net.addLoad("load", "pcc", lp);
    rig.addInverter("inv1", "b1");
    rig.addInverter("inv2", "b2");
    std::vector<OuterLoopParams> units(2);
    for (int k = 0; k < 2; ++k) {
      units[k].inverter = k;
      units[k].droop.rating.s_rated_VA = k == 0 ? 2000.0 : 3000.0;
      units[k].setpoints.e_V = 110.0;
    }
    // A VSM with D = 50 has the steady-state droop of 100 / D = 2 % (vsm.h).
    units[1].mode = second;
    units[1].vsm.rating = units[1].droop.rating;
    units[1].vsm.damping_pu = 50.0;
    units[1].vsm.q_droop_pct = 4.0;
    rig.addOuterLoops({}, units);
  }
};

// The same circuit per phase, solved by Newton with a difference-quotient Jacobian over
// (w, delta2, E1, E2), delta1 = 0: V_pcc = (V1/Z1 + V2/Z2) / (1/Z1 + 1/Z2 + 1/Z_L),
// S_k = 3 V_k conj((V_k - V_pcc)/Z_k), f = 50 - m_p,k P_k, E = 110 - n_q,k Q_k.
struct Independent {
  double w, d2, e1, e2, p1, q1, p2, q2;
};
Independent independent() {
  const net::LoadLeg leg =
      net::loadLeg({2400, 600, 190.52559, 50.0, net::LoadConnection::kStarGrounded,
                    net::LoadArrangement::kSeries, 0.0});
  const double s_n[2] = {2000.0, 3000.0};
  Eigen::Vector4d x(kTwoPi * 50, 0.0, 110.0, 110.0);
  auto residual = [&](const Eigen::Vector4d& y, double* pq) {
    const double w = y[0];
    const C z1(0.1, w * 2e-3), z2(0.2, w * 4e-3), zl(leg.r_ohm, w * leg.l_H);
    const C v1 = std::polar(y[2], 0.0), v2 = std::polar(y[3], y[1]);
    const C vp = (v1 / z1 + v2 / z2) / (1.0 / z1 + 1.0 / z2 + 1.0 / zl);
    const C s1 = 3.0 * v1 * std::conj((v1 - vp) / z1), s2 = 3.0 * v2 * std::conj((v2 - vp) / z2);
    if (pq) pq[0] = s1.real(), pq[1] = s1.imag(), pq[2] = s2.real(), pq[3] = s2.imag();
    const C s[2] = {s1, s2};
    Eigen::Vector4d r;
    for (int k = 0; k < 2; ++k) {
      r[2 * k] = w / kTwoPi - (50.0 - 0.02 * 50.0 / s_n[k] * s[k].real());
      r[2 * k + 1] = (k == 0 ? y[2] : y[3]) - (110.0 - 0.04 * 110.0 / s_n[k] * s[k].imag());
    }
    return r;
  };
  for (int it = 0; it < 50; ++it) {
    const Eigen::Vector4d r = residual(x, nullptr);
    Eigen::Matrix4d j;
    for (int c = 0; c < 4; ++c) {
      Eigen::Vector4d xh = x;
      const double h = 1e-7 * std::max(1.0, std::abs(x[c]));
      xh[c] += h;
      j.col(c) = (residual(xh, nullptr) - r) / h;
    }
    x -= j.fullPivLu().solve(r);
  }
  double pq[4];
  residual(x, pq);
  return {x[0], x[1], x[2], x[3], pq[0], pq[1], pq[2], pq[3]};
}

// Each test of a solution written out here runs both paths of the Newton (LoadFlowMethod): the
// dense one through the reduced network, the sparse one without it.
const LoadFlowMethod kMethods[] = {LoadFlowMethod::kDense, LoadFlowMethod::kSparse};
const char* toString(LoadFlowMethod m) { return m == LoadFlowMethod::kDense ? "dense" : "sparse"; }

class TwoUnits : public ::testing::TestWithParam<std::tuple<OuterMode, LoadFlowMethod>> {};

TEST_P(TwoUnits, MatchAnIndependentPhasorSolution) {
  TwoDroop c(std::get<0>(GetParam()));
  LoadFlowOptions o;
  o.discrete = false;  // continuous phasors, as the solution above
  o.method = std::get<1>(GetParam());
  const LoadFlowResult r = loadFlow(c.rig.net(), c.rig.bank(), &c.rig.loops(), o);
  EXPECT_EQ(r.sparse, o.method == LoadFlowMethod::kSparse);
  const Independent x = independent();
  // Both solve the same equations to their Newton tolerance (1e-9 Hz, 1e-10 per unit here, the
  // difference quotient's ~1e-8 there), so 1e-6 relative is a margin of about 100.
  EXPECT_NEAR(r.omega_rad_s, x.w, 1e-6 * x.w);
  EXPECT_NEAR(r.inverters[0].e_V, x.e1, 1e-6 * x.e1);
  EXPECT_NEAR(r.inverters[1].e_V, x.e2, 1e-6 * x.e2);
  EXPECT_NEAR(std::arg(r.inverters[1].u_o[0]) - std::arg(r.inverters[0].u_o[0]), x.d2, 1e-6);
  EXPECT_NEAR(r.inverters[0].p_W, x.p1, 1e-6 * x.p1);
  EXPECT_NEAR(r.inverters[0].q_var, x.q1, 1e-6 * std::hypot(x.p1, x.q1));
  EXPECT_NEAR(r.inverters[1].p_W, x.p2, 1e-6 * x.p2);
  EXPECT_NEAR(r.inverters[1].q_var, x.q2, 1e-6 * std::hypot(x.p2, x.q2));
  // Droop sharing: P in proportion to the ratings (the frequency is common), to the frequency
  // tolerance, 1e-9 Hz / m_p = 2e-6 W of about 1 kW per unit.
  EXPECT_NEAR(r.inverters[1].p_W / r.inverters[0].p_W, 1.5, 1e-8);
}

INSTANTIATE_TEST_SUITE_P(LoadFlow, TwoUnits,
                         ::testing::Combine(::testing::Values(OuterMode::kDroop, OuterMode::kVsm),
                                            ::testing::ValuesIn(kMethods)));

void checkGridSourceFixedInverter(const LoadFlowResult& r, const net::Nodes3& nodes);

// A grid source behind its impedance, a fixed-reference inverter behind a coupling inductor and
// an unbalanced load (one R-L phase to ground): linear, so the node phasors are one complex 3x3
// solve of the bus's phases, written out here.
TEST(LoadFlow, GridSourceFixedInverterAndUnbalancedLoad) {
  net::Network net(10e-6);
  const auto& bus = net.addBus("b");
  net::SourceParams sp;
  sp.v_ll_rms_V = 400.0;
  sp.r_ohm = 0.05;
  sp.l_H = 1e-3;
  sp.phase_rad = 0.3;
  net.addSource("grid", "b", sp);
  net.add(std::make_unique<net::RlBranch<1>>(
      "ua", std::array{bus.nodes[0]}, std::array{net::kGround}, Eigen::Matrix<double, 1, 1>(5.0),
      Eigen::Matrix<double, 1, 1>(10e-3), 10e-6));
  auto bank = std::make_unique<inv::InverterBank>(net, 10e-6);
  inv::InverterParams ip;
  ip.name = "inv";
  ip.bus = "b";
  ip.fidelity = inv::Fidelity::kAveraged;
  ip.reference.v_rms_V = 235.0;
  ip.reference.phase_rad = 0.35;
  ip.filter.r_coupling_ohm = 0.02;
  ip.filter.l_coupling_H = 0.5e-3;
  bank->add(ip);
  const inv::InverterBank* b = net.add(std::move(bank));
  for (const LoadFlowMethod method : kMethods) {
    SCOPED_TRACE(toString(method));
    LoadFlowOptions o;
    o.discrete = false;
    o.method = method;
    checkGridSourceFixedInverter(loadFlow(net, b, nullptr, o), bus.nodes);
  }
}

void checkGridSourceFixedInverter(const LoadFlowResult& r, const net::Nodes3& nodes) {
  const double w = kTwoPi * 50;
  const C a2 = std::polar(1.0, -kTwoPi / 3), a1 = std::polar(1.0, kTwoPi / 3);
  const C ps[3] = {1.0, a2, a1};
  const C eg = std::polar(400.0 / std::sqrt(3.0), 0.3), ei = std::polar(235.0, 0.35);
  const C ys = 1.0 / C(0.05, w * 1e-3), yc = 1.0 / C(0.02, w * 0.5e-3),
          yu = 1.0 / C(5.0, w * 10e-3);
  Eigen::Matrix3cd y = Eigen::Matrix3cd::Zero();
  Eigen::Vector3cd j;
  for (int p = 0; p < 3; ++p) {
    y(p, p) = ys + yc + (p == 0 ? yu : 0.0);
    j[p] = ys * eg * ps[p] + yc * ei * ps[p];
  }
  const Eigen::Vector3cd v = y.partialPivLu().solve(j);
  EXPECT_NEAR(r.omega_rad_s, w, 1e-12 * w);
  for (int p = 0; p < 3; ++p) {
    EXPECT_NEAR(std::abs(r.v[nodes[p]] - v[p]), 0.0, 1e-6 * std::abs(v[p])) << p;
    const C io = yc * (ei * ps[p] - v[p]);
    EXPECT_NEAR(std::abs(r.inverters[0].i_o[p] - io), 0.0, 1e-6 * std::abs(io)) << p;
  }
}

// Set from the discrete phasors, the stepped network continues the sampled sinusoids: a source,
// a line with shunt capacitance and a parallel load, 500 steps (5 cycles at 100 us).
TEST(LoadFlow, SteppedNetworkContinuesTheSteadyState) {
  const double dt = 100e-6;
  net::Network net(dt);
  net.addBus("a");
  net.addBus("b");
  net::SourceParams sp;
  sp.l_H = 0.5e-3;
  sp.phase_rad = 0.2;
  auto* src = net.addSource("grid", "a", sp);
  const auto line = net.addLine("l", "a", "b", {0.3, 1e-3, 0.9, 3e-3, 2e-6, 1e-6});
  net::LoadParams lp;
  lp.p_W = 20e3;
  lp.q_var = 8e3;
  net.addLoad("load", "b", lp);
  net::Solver solver(net);
  const LoadFlowResult r = loadFlow(net, nullptr, nullptr);
  setSteadyState(r, solver, net, nullptr, nullptr);
  // The line current's phasors from the solution, as the line sees them.
  const auto& na = net.bus("a").nodes;
  const auto& nb = net.bus("b").nodes;
  const net::Complex y1 = 1.0 / net::Complex(0.3, r.omega_eff_rad_s * 1e-3);
  const net::Complex y0 = 1.0 / net::Complex(0.9, r.omega_eff_rad_s * 3e-3);
  double worst = 0.0, peak = 0.0;
  for (int n = 1; n <= 500; ++n) {
    solver.step();
    const double t = n * dt;
    for (int p = 0; p < 3; ++p) {
      net::Complex i = 0.0;
      for (int q = 0; q < 3; ++q) {
        const net::Complex yy = p == q ? (2.0 * y1 + y0) / 3.0 : (y0 - y1) / 3.0;
        i += yy * (r.v[na[q]] - r.v[nb[q]]);
      }
      const double expected = std::sqrt(2.0) * std::imag(i * std::polar(1.0, r.omega_rad_s * t));
      worst = std::max(worst, std::abs(line.current()[p] - expected));
      peak = std::max(peak, std::abs(expected));
    }
  }
  (void)src;
  // The trapezoidal recursion holds the warped sinusoid exactly: what is left is rounding.
  EXPECT_LT(worst, 1e-9 * peak) << worst << " of " << peak;
}

// Two droop units on TwoDroop's lines and load, the load bus tied by a closed PCC breaker to a
// grid source at 50.1 Hz, 0.5 rad (0.05 ohm + 1 mH); f* = 50.1 Hz, so the units carry P* = 800 W.
// Both PCC PLLs start locked on the load flow's positive-sequence phasors of their sides.
struct ConnectedPcc {
  test::MicrogridRig rig{test::TargetKind::kBankAveraged, 10e-6};
  net::SwitchGroup* breaker = nullptr;
  ConnectedPcc() {
    auto& net = rig.net();
    for (const char* b : {"b1", "b2", "pcc", "grid"}) net.addBus(b);
    net.addLine("l1", "b1", "pcc", {0.1, 2e-3, 0.0, 0.0, 0.0, 0.0});
    net.addLine("l2", "b2", "pcc", {0.2, 4e-3, 0.0, 0.0, 0.0, 0.0});
    net::LoadParams lp;
    lp.p_W = 2400;
    lp.q_var = 600;
    lp.v_ll_rms_V = 190.52559;
    lp.arrangement = net::LoadArrangement::kSeries;
    net.addLoad("load", "pcc", lp);
    net::SourceParams sp;
    sp.v_ll_rms_V = 190.52559;
    sp.f_Hz = 50.1;
    sp.phase_rad = 0.5;
    sp.r_ohm = 0.05;
    sp.l_H = 1e-3;
    net.addSource("utility", "grid", sp);
    net::SwitchParams bp;
    bp.closed = true;
    breaker = net.addBreaker("brk", "pcc", "grid", bp);
    rig.addInverter("inv1", "b1");
    rig.addInverter("inv2", "b2");
    std::vector<OuterLoopParams> units(2);
    for (int k = 0; k < 2; ++k) {
      units[k].inverter = k;
      units[k].droop.rating.s_rated_VA = 2000.0;
      units[k].setpoints.e_V = 110.0;
      units[k].setpoints.f_Hz = 50.1;
      units[k].setpoints.p_W = 800.0;
    }
    OuterLoops& loops = rig.addOuterLoops({}, units);
    PccParams pp;
    pp.grid_nodes = net.bus("grid").nodes;
    pp.local_nodes = net.bus("pcc").nodes;
    loops.setPcc(pp, breaker);
  }
};

net::Complex positiveSequence(const LoadFlowResult& r, const net::Nodes3& n) {
  const net::Complex a = std::polar(1.0, kTwoPi / 3.0);
  return (r.v[n[0]] + a * r.v[n[1]] + a * a * r.v[n[2]]) / 3.0;
}

// Started from the load flow, both PCC PLLs read the grid's frequency, their sides' magnitudes
// and the angle between the sides from the first sample, locked throughout, and the
// synchroniser's offsets stay near zero, over the first 10 ms. The bus itself is not exactly
// on its phasor: the averaged inverters' start residual moves it by up to 4.3e-5 of its peak
// (measured; bounded here at 1e-4), i.e. its angle by ~4e-5 rad over a few ms, and a PLL that
// follows it moves its frequency by ~1.7e-4 Hz (measured): the bound is the 1 mHz, 6
// times that and 100 times below an unlocked start (a PLL left at f_n is 0.1 Hz off, one
// sample of angle is 0.03 rad). The angle between the two sides (one closed breaker, 1e-4 ohm)
// is common-mode free: measured 5e-9 rad, bound 1e-6 rad; magnitudes 3e-6, bound 1e-4.
TEST(LoadFlow, PccPllsStartLockedOnTheLoadFlowPhasors) {
  ConnectedPcc c;
  auto& loops = c.rig.loops();
  EXPECT_TRUE(loops.pccClosed());
  const LoadFlowResult r = loadFlow(c.rig.net(), c.rig.bank(), &loops);
  c.rig.start();
  setSteadyState(r, c.rig.solver(), c.rig.net(), c.rig.mutableBank(), &loops);
  const net::Complex vg = positiveSequence(r, c.rig.net().bus("grid").nodes);
  const net::Complex vl = positiveSequence(r, c.rig.net().bus("pcc").nodes);
  const double f = r.omega_rad_s / kTwoPi;
  EXPECT_NEAR(f, 50.1, 1e-9);
  double df = 0, du = 0, dang = 0, offsets = 0, bus_dev = 0;
  bool locked = true;
  c.rig.runUntil(0.01, [&](double t) {
    const auto sig = [&](PccSignal s) { return *loops.pccSignal(s); };
    const auto& gn = c.rig.net().bus("grid").nodes;
    for (int p = 0; p < 3; ++p)
      bus_dev = std::max(
          bus_dev,
          std::abs(c.rig.solver().voltage(gn[p]) -
                   std::sqrt(2.0) * std::imag(r.v[gn[p]] * std::polar(1.0, r.omega_rad_s * t))));
    df =
        std::max({df, std::abs(sig(PccSignal::kGridF) - f), std::abs(sig(PccSignal::kLocalF) - f)});
    du = std::max({du, std::abs(sig(PccSignal::kGridU) - std::abs(vg)) / std::abs(vg),
                   std::abs(sig(PccSignal::kLocalU) - std::abs(vl)) / std::abs(vl)});
    dang = std::max(dang, std::abs(sig(PccSignal::kAngleError) - std::arg(vg / vl)));
    offsets = std::max({offsets, std::abs(sig(PccSignal::kDf)), std::abs(sig(PccSignal::kDe))});
    locked = locked && sig(PccSignal::kGridLocked) > 0.5;
  });
  std::printf(
      "[ measured ] 10 ms: f %.3g Hz, U %.3g rel, angle %.3g rad (of %.3g), offsets %.3g; grid "
      "bus off its phasor by %.3g of its peak\n",
      df, du, dang, std::arg(vg / vl), offsets, bus_dev / (std::sqrt(2.0) * std::abs(vg)));
  EXPECT_LT(bus_dev, 1e-4 * std::sqrt(2.0) * std::abs(vg));
  EXPECT_LT(df, 1e-3);
  EXPECT_LT(du, 1e-4);
  EXPECT_LT(dang, 1e-6);
  EXPECT_LT(offsets, 1e-3);
  EXPECT_TRUE(locked);
}

TEST(LoadFlow, OverloadDoesNotConvergeAndNamesAUnit) {
  TwoDroop c;
  c.rig.net().addLoad("huge", "pcc", {2.4e6, 0.0, 190.52559});
  for (const LoadFlowMethod method : kMethods) {
    LoadFlowOptions o;
    o.method = method;
    try {
      loadFlow(c.rig.net(), c.rig.bank(), &c.rig.loops(), o);
      ADD_FAILURE() << toString(method);
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("inverter 'inv"), std::string::npos) << e.what();
    }
  }
}

// A radial feeder of 12 buses (lines with shunt capacitance), three units per bus behind coupling
// inductors (the filter nodes the phasor system adds), a load per bus, one ZIP load and one
// single-phase load (unbalance); islanded with droop and VSM units, islanded with one
// isochronous unit (it fixes f and the angle reference), or fed by a grid source at its head
// (f and the angles fixed by it).
enum class Feeder { kIslanded, kIsochronous, kGridFed };
struct RadialFeeder {
  test::MicrogridRig rig{test::TargetKind::kBankAveraged, 10e-6};
  explicit RadialFeeder(Feeder kind, int buses = 12) {
    auto& net = rig.net();
    for (int b = 0; b < buses; ++b) net.addBus("b" + std::to_string(b));
    for (int b = 1; b < buses; ++b)
      net.addLine("l" + std::to_string(b), "b" + std::to_string(b - 1), "b" + std::to_string(b),
                  {0.02 + 0.002 * b, 0.05e-3, 0.06, 0.15e-3, 2e-7, 1e-7});
    for (int b = 0; b < buses; ++b) {
      net::LoadParams lp;
      lp.p_W = 3000.0 + 250.0 * b;
      lp.q_var = 800.0 + 50.0 * (b % 3);
      lp.v_ll_rms_V = 190.52559;
      if (b == 5) {
        lp.has_zip = true;
        lp.zip = {0.3, 0.3, 0.4, 0.7};
      }
      net.addLoad("load" + std::to_string(b), "b" + std::to_string(b), lp);
    }
    net::LoadParams single;
    single.p_W = 1500.0;
    single.v_ll_rms_V = 190.52559;
    single.phases = "b";
    net.addLoad("single", "b9", single);
    if (kind == Feeder::kGridFed) {
      net::SourceParams sp;
      sp.v_ll_rms_V = 190.52559;
      sp.phase_rad = 0.2;
      sp.r_ohm = 0.02;
      sp.l_H = 0.2e-3;
      net.addSource("grid", "b0", sp);
    }
    rig.coupling_r_ohm = 0.03;
    rig.coupling_l_H = 0.6e-3;
    std::vector<OuterLoopParams> units;
    for (int b = 0; b < buses; ++b)
      for (int j = 0; j < 3; ++j) {
        const int k = rig.addInverter("inv" + std::to_string(b) + "_" + std::to_string(j),
                                      "b" + std::to_string(b));
        OuterLoopParams u;
        u.inverter = k;
        u.droop.rating.s_rated_VA = 2000.0 + 500.0 * ((b + j) % 3);
        u.setpoints.e_V = 110.0;
        u.setpoints.p_W = kind == Feeder::kGridFed ? 600.0 : 0.0;
        u.theta0_rad = 0.1;
        if (k % 4 == 1) {
          u.mode = OuterMode::kVsm;
          u.vsm.rating = u.droop.rating;
          u.vsm.damping_pu = 40.0;
          u.vsm.q_droop_pct = 4.0;
        }
        if (kind == Feeder::kIsochronous && k == 7) u.mode = OuterMode::kIsochronous;
        units.push_back(u);
      }
    rig.addOuterLoops({}, units);
  }
};

// The two paths solve the same equations to the same tolerances (1e-9 Hz, 1e-10 of E*); they
// stop at different iterates, so they agree to those tolerances, not bit for bit: the frequency
// to 2e-9 Hz (twice the tolerance), E to 2e-10 of E*, and the power a unit carries to what its
// laws allow for that, 2e-9 Hz / k_f in P (k_f = 2 % 50 Hz / S_n: 1e-5 W for 5 kVA) and
// 2e-10 E* / n_q in Q; node phasors to 1e-9 of the nominal, the angles to 1e-9 rad.
class Paths : public ::testing::TestWithParam<Feeder> {};

TEST_P(Paths, SparseAgreesWithDenseOnARadialFeeder) {
  RadialFeeder c(GetParam());
  LoadFlowOptions o;
  o.method = LoadFlowMethod::kDense;
  const LoadFlowResult d = loadFlow(c.rig.net(), c.rig.bank(), &c.rig.loops(), o);
  o.method = LoadFlowMethod::kSparse;
  const LoadFlowResult s = loadFlow(c.rig.net(), c.rig.bank(), &c.rig.loops(), o);
  o.method = LoadFlowMethod::kAuto;  // 36 units: dense
  EXPECT_FALSE(loadFlow(c.rig.net(), c.rig.bank(), &c.rig.loops(), o).sparse);
  ASSERT_EQ(d.inverters.size(), 36u);
  ASSERT_EQ(s.inverters.size(), d.inverters.size());
  ASSERT_EQ(s.v.size(), d.v.size());
  EXPECT_TRUE(s.sparse);
  EXPECT_FALSE(d.sparse);
  double df = std::abs(s.omega_rad_s - d.omega_rad_s) / kTwoPi, de = 0, dp = 0, dq = 0, da = 0;
  double dv = 0;
  for (std::size_t k = 0; k < d.inverters.size(); ++k) {
    const LoadFlowInverter &a = d.inverters[k], &b = s.inverters[k];
    de = std::max(de, std::abs(a.e_V - b.e_V) / 110.0);
    dp = std::max(dp, std::abs(a.p_W - b.p_W));
    dq = std::max(dq, std::abs(a.q_var - b.q_var));
    da = std::max(da, std::abs(std::remainder(a.theta_rad - b.theta_rad, kTwoPi)));
  }
  for (std::size_t i = 0; i < d.v.size(); ++i) dv = std::max(dv, std::abs(d.v[i] - s.v[i]) / 110.0);
  std::printf(
      "[ measured ] dense %d, sparse %d iterations; f %.3g Hz, E %.3g pu, P %.3g W, Q %.3g var, "
      "angle %.3g rad, v %.3g pu apart; f = %.9f Hz, P0 = %.3f W\n",
      d.iterations, s.iterations, df, de, dp, dq, da, dv, d.omega_rad_s / kTwoPi,
      d.inverters[0].p_W);
  // The sparse path's matrix is the dense Jacobian's linearisation exactly, not an approximation
  // that would still converge (to the same solution, more slowly): the same Newton steps, to
  // rounding. The first two (from the same start; the first moves f by ~0.6 Hz) to 1e-7 of
  // their size: the matrix's column in w is a difference quotient over h = 1e-6 w, so it carries
  // the two paths' different roundings of J times 1e6 (measured: 4e-9 on the second step; 1e-15
  // on the first). A 10 % error in that column moves them by 1e-5 and 3e-3 (checked).
  EXPECT_EQ(s.iterations, d.iterations);
  // Each frequency tried builds the phasor network anew, and its LU is ordered once per role: at
  // w and at w + h where the frequency is free (the islanded droop feeder: a new w at every
  // Newton step), at the one w that the grid source or the isochronous unit fixes otherwise.
  const bool w_free = GetParam() == Feeder::kIslanded;
  for (const LoadFlowResult* r : {&d, &s}) {
    if (w_free)
      EXPECT_GE(r->phasor_systems, r->iterations + 2) << r->sparse;  // start, steps, one w + h
    else
      EXPECT_EQ(r->phasor_systems, 1) << r->sparse;
    EXPECT_EQ(r->phasor_orderings, w_free ? 2 : 1) << r->sparse;
  }
  ASSERT_GE(d.step_norms.size(), 2u);
  ASSERT_EQ(s.step_norms.size(), d.step_norms.size());
  for (int i = 0; i < 2; ++i)
    EXPECT_NEAR(s.step_norms[i], d.step_norms[i], 1e-7 * d.step_norms[i]) << "step " << i;
  EXPECT_LT(df, 2e-9);
  EXPECT_LT(de, 2e-10);
  EXPECT_LT(dp, 1e-5);
  EXPECT_LT(dq, 2e-10 * 110.0 / (0.04 * 110.0 / 2000.0));
  EXPECT_LT(da, 1e-9);
  EXPECT_LT(dv, 1e-9);
}

// Above kDenseLoadFlowUnits (100) units the default takes the sparse path: 35 buses, 105 units,
// with the same agreement as above.
TEST(LoadFlow, AutoTakesTheSparsePathAboveTheDenseLimit) {
  RadialFeeder c(Feeder::kIslanded, 35);
  ASSERT_EQ(c.rig.bank()->size(), 105);
  const LoadFlowResult a = loadFlow(c.rig.net(), c.rig.bank(), &c.rig.loops());
  LoadFlowOptions o;
  o.method = LoadFlowMethod::kDense;
  const LoadFlowResult d = loadFlow(c.rig.net(), c.rig.bank(), &c.rig.loops(), o);
  EXPECT_TRUE(a.sparse);
  EXPECT_FALSE(d.sparse);
  EXPECT_EQ(a.iterations, d.iterations);
  EXPECT_LT(std::abs(a.omega_rad_s - d.omega_rad_s) / kTwoPi, 2e-9);
  double de = 0.0;
  for (std::size_t k = 0; k < d.inverters.size(); ++k)
    de = std::max(de, std::abs(a.inverters[k].e_V - d.inverters[k].e_V) / 110.0);
  EXPECT_LT(de, 2e-10);
}

INSTANTIATE_TEST_SUITE_P(LoadFlow, Paths,
                         ::testing::Values(Feeder::kIslanded, Feeder::kIsochronous,
                                           Feeder::kGridFed));

// ZIP loads (network/zip_load.h) behind a grid source: the load flow's fixed point on each leg's
// factor gives the voltage at which the law holds, and the stepped network started from it stays
// there: the first cycle's P and Q equal the last of a 0.5 s run (measured: 2.5e-7 apart) and
// the ZIP law at the solved voltage (to the lag's (w dt)^2 of k_max P0; measured 4.7e-6).
TEST(LoadFlow, ZipLoadsStartSettledBehindAGridSource) {
  const double dt = 10e-6;
  net::Network net(dt);
  net.addBus("b");
  net::SourceParams sp;
  sp.r_ohm = 0.2;
  sp.l_H = 2e-3;  // a weak source: the bus sits near 0.93 pu
  auto* src = net.addSource("grid", "b", sp);
  net::LoadParams lp;
  lp.p_W = 20e3;
  lp.q_var = 8e3;
  lp.has_zip = true;
  lp.zip = {0.2, 0.3, 0.5, 0.7};
  net::ZipLoad* zip = net.addLoad("load", "b", lp);
  net::Solver solver(net);
  const LoadFlowResult r = loadFlow(net, nullptr, nullptr);
  setSteadyState(r, solver, net, nullptr, nullptr);
  const double k0 = zip->legFactor(0);
  const auto& nb = net.bus("b").nodes;
  const int cycle = static_cast<int>(std::llround(0.02 / dt));
  auto power = [&] {
    double p = 0.0, q = 0.0;
    for (int n = 0; n < cycle; ++n) {
      solver.step();
      const Eigen::Vector3d v(solver.voltage(nb[0]), solver.voltage(nb[1]), solver.voltage(nb[2]));
      const Eigen::Vector3d i = src->current();
      p += v.dot(i);
      q += ((v[1] - v[2]) * i[0] + (v[2] - v[0]) * i[1] + (v[0] - v[1]) * i[2]) / std::sqrt(3.0);
    }
    return std::array<double, 2>{p / cycle, q / cycle};
  };
  const auto first = power();
  const double x = std::abs(r.v[nb[0]]) / (400.0 / std::sqrt(3.0));
  const double law = 0.2 * x * x + 0.3 * x + 0.5;
  for (int n = 0; n < 24; ++n) power();
  const auto last = power();
  std::printf(
      "[ measured ] ZIP steady start at %.4f pu: P %.3f W first cycle, %.3f W at 0.5 s, "
      "law %.3f W; k %.9f -> %.9f\n",
      x, first[0], last[0], 20e3 * law, k0, zip->legFactor(0));
  EXPECT_LT(x, 0.97);
  EXPECT_NEAR(first[0], last[0], 1e-6 * 20e3);
  EXPECT_NEAR(first[1], last[1], 1e-6 * 20e3);
  EXPECT_NEAR(first[0], 20e3 * law, 4e-5 * 20e3);
  EXPECT_NEAR(first[1], 8e3 * law, 4e-5 * 20e3);
  // The lag's error moves the stepped equilibrium off the phasor one by a few 1e-6 of P, the
  // factor by 5e-7 (measured).
  EXPECT_NEAR(zip->legFactor(0), k0, 2e-6);
}

}  // namespace
}  // namespace mg::sync
