// The two-winding transformer (network/transformer.h) against the nameplate's own tests and
// hand-solved networks, all in the EMT solver's discrete steady state.
//
// Measurements: the fundamental over whole cycles (test_util.h) after the transients have died
// out. A constant offset left by the energisation (the magnetising current's DC, which behind a
// stiff source decays only with L_m over the source resistance) sums to zero over whole cycles,
// and so does its product with a sinusoidal voltage, so neither affects a phasor or a mean power.
// The discrete steady state sees every inductance at w_eff = (2/dt) tan(w dt/2) (phasor.h):
// at dt = 10 us, w_eff/w - 1 = (w dt)^2/12 = 8.2e-7. Tolerances below start from that.
#include "network/transformer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <numbers>
#include <vector>

#include <Eigen/LU>

#include "core/error.h"
#include "network/network.h"
#include "network/phasor.h"
#include "network/solver.h"
#include "tests/network/test_util.h"
#include "tests/support/alloc_counter.h"

namespace mg::net {
namespace {

using cd = std::complex<double>;
constexpr double kF = 50.0, kDt = 10e-6, kPi = std::numbers::pi;
constexpr int kPerCycle = 2000;  // 1/(kF kDt)

// 250 kVA, 10 kV / 400 V distribution transformer (data of the order of EN 50464 tables).
TransformerParams nameplate(VectorGroup g, double tap = 1.0) {
  TransformerParams p;
  p.s_rated_VA = 250e3;
  p.v1_ll_rms_V = 10e3;
  p.v2_ll_rms_V = 400.0;
  p.uk_pct = 4.0;
  p.pcu_W = 3250.0;
  p.i0_pct = 1.0;
  p.p0_W = 500.0;
  p.tap_pu = tap;
  p.f_Hz = kF;
  p.group = g;
  return p;
}

// A stiff source at "hv" (r_src: 1e-4 ohm by default, whose drop under the largest hv current
// at 10 kV, 208 A in the SLG test, is 2.6e-6 of the 8.2 kV peak phase voltage) and the
// transformer from "hv" to "lv".
struct Rig {
  Network net{kDt};
  ThreePhaseSource* src = nullptr;
  Transformer* xf = nullptr;
  Rig(const TransformerParams& p, double v_source_ll, double r_src_ohm = 1e-4) {
    net.addBus("hv");
    net.addBus("lv");
    src = net.addSource("grid", "hv", SourceParams{v_source_ll, kF, 0.0, r_src_ohm, 0.0});
    xf = net.addTransformer("t1", "hv", "lv", p);
  }
  void shortLv(const std::string& phases, double r_ohm) {
    const Nodes3 lv = net.bus("lv").nodes;
    for (char c : phases)
      net.add(std::make_unique<Switch>(std::string("sc.") + c, lv[c - 'a'], kGround,
                                       SwitchParams{r_ohm, 1e8, false, true}));
  }
};

// The network's phasor solution (phasor.h) at the sources' frequency: dt = kDt the discrete
// steady state (every stamp at w_eff), dt = 0 the continuous one (at w).
struct PhasorState {
  std::vector<cd> v;
  double w = 2 * kPi * kF, dt = 0.0;
  PhasorSolution solution() const { return {&v, w, warpedOmega(w, dt), 0.0, dt}; }
};
PhasorState solvePhasor(const Network& net, double dt) {
  PhasorState s;
  s.dt = dt;
  const int n = net.nodeCount();
  PhasorStamper y(n);
  for (const auto& e : net.elements()) {
    EXPECT_TRUE(e->hasPhasorModel()) << e->name();
    e->stampPhasor(y, s.solution());
  }
  Eigen::MatrixXcd a = Eigen::MatrixXcd::Zero(n, n);
  for (const auto& t : y.triplets()) a(t.row(), t.col()) += t.value();
  Eigen::VectorXcd b(n);
  for (int i = 0; i < n; ++i) b[i] = y.rhs()[i];
  const Eigen::VectorXcd x = a.fullPivLu().solve(b);
  s.v.assign(x.data(), x.data() + n);
  return s;
}

// Leg k's winding currents (I1 into p1, I2 into p2) from the node phasors, transformer.h's leg
// equations at frequency w: I_s = (U1/n - U2)/(R_s + j w L_s), I1 = I_s/n + U1/R_m + U1/(j w
// L_m), I2 = -I_s.
std::array<cd, 2> windingPhasors(const Transformer& x, const PhasorState& s, int k) {
  const PhasorSolution at = s.solution();
  const TransformerLeg& l = x.leg();
  const double w = at.omega_eff_rad_s;
  const cd u1 = at.at(x.p1()[k]) - at.at(x.q1()[k]), u2 = at.at(x.p2()[k]) - at.at(x.q2()[k]);
  const cd i_s = (u1 / l.n - u2) / cd(l.r_s_ohm, w * l.l_s_H);
  return {i_s / l.n + u1 / l.r_m_ohm + u1 / cd(0.0, w * l.l_m_H), -i_s};
}

// Phasors (test_util.h's fundamental) and mean power over `cycles` whole cycles from t_settle.
struct Measured {
  std::array<cd, 3> v_hv, v_lv, i_hv;  // bus voltages; source current into the hv bus
  std::array<cd, 3> i_s;               // the legs' series currents (out of the lv terminals)
  double p_hv_W = 0.0;                 // mean power into the hv bus's transformer side
};
// steady: start from the discrete phasor solution (Solver::setSteadyState, checked by test 9)
// rather than energise from zero.
Measured measure(Rig& r, double t_settle_s, int cycles, bool steady = false) {
  Solver solver(r.net);
  if (steady) solver.setSteadyState(solvePhasor(r.net, kDt).solution());
  solver.runUntil(t_settle_s);
  const Nodes3 hv = r.net.bus("hv").nodes, lv = r.net.bus("lv").nodes;
  std::array<std::vector<double>, 3> vh, vl, ih, is;
  const double t_start = solver.t_s() + kDt;
  double p = 0.0;
  const int n = cycles * kPerCycle;
  for (int s = 0; s < n; ++s) {
    solver.step();
    for (int k = 0; k < 3; ++k) {
      vh[k].push_back(solver.voltage(hv[k]));
      vl[k].push_back(solver.voltage(lv[k]));
      ih[k].push_back(r.src->current()[k]);
      is[k].push_back(r.xf->seriesCurrent(k));
      p += solver.voltage(hv[k]) * r.src->current()[k];
    }
  }
  Measured m;
  for (int k = 0; k < 3; ++k) {
    m.v_hv[k] = test::fundamental(vh[k], kDt, t_start, kF);
    m.v_lv[k] = test::fundamental(vl[k], kDt, t_start, kF);
    m.i_hv[k] = test::fundamental(ih[k], kDt, t_start, kF);
    m.i_s[k] = test::fundamental(is[k], kDt, t_start, kF);
  }
  m.p_hv_W = p / n;
  return m;
}

double rms(cd peak) { return std::abs(peak) / std::sqrt(2.0); }
double wrapDeg(double a) { return std::remainder(a, 2 * kPi) * 180.0 / kPi; }

// 1. Open-circuit test: rated voltage on winding 1, winding 2 open. The line current is the
// magnetising branch's alone: i0_pct of rated current, and the power p0_W. Expected to the
// warping of L_m (8.2e-7, on the reactive part only) and the source's drop (< 1e-9): 1e-5.
TEST(Transformer, OpenCircuitDrawsNoLoadCurrentAndLosses) {
  for (VectorGroup g : {VectorGroup::kDyn11, VectorGroup::kYnyn0, VectorGroup::kYyn0}) {
    SCOPED_TRACE(static_cast<int>(g));
    const TransformerParams p = nameplate(g);
    Rig r(p, p.v1_ll_rms_V);
    const Measured m = measure(r, 0.1, 5);
    const double i_rated = p.s_rated_VA / (std::sqrt(3.0) * p.v1_ll_rms_V);
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(rms(m.i_hv[k]) / (p.i0_pct / 100.0 * i_rated), 1.0, 1e-5) << "phase " << k;
    EXPECT_NEAR(m.p_hv_W / p.p0_W, 1.0, 1e-5);
    std::printf("open circuit group %d: I = %.9g A (expected %.9g), P = %.9g W (expected %.9g)\n",
                static_cast<int>(g), rms(m.i_hv[0]), p.i0_pct / 100.0 * i_rated, m.p_hv_W, p.p0_W);
  }
}

// 2. Short-circuit test: winding 2 shorted (1e-9 ohm per phase, 4e-8 of the leakage impedance),
// uk_pct of rated voltage on winding 1. The series branch then carries rated current and pcu_W;
// the magnetising branch across winding 1 (cantilever circuit, transformer.h) adds, at u = uk/100
// pu, the current u y0 (4e-4 pu, nearly in phase with the series current's lag) and the power
// u^2 p0. Expected in pu: I = |u / (r + j x) + u (g0 - j b0)|, P = pcu + u^2 p0, each to 1e-5
// (the warping of L_s and L_m at 8.2e-7 moves I by less than that). And the nameplate reading:
// I within u y0 (+1e-5) of rated, P within u^2 p0 (+1e-5) of pcu. The source is 1e-6 ohm here
// (above the bound of 1e-10 ohm per volt, network.h): at 400 V its drop under 14.4 A is 6e-8 of
// the 231 V phase voltage (1e-4 ohm would give 6e-6).
TEST(Transformer, ShortCircuitTestGivesUkAndCopperLosses) {
  for (VectorGroup g : {VectorGroup::kDyn11, VectorGroup::kYnyn0, VectorGroup::kDd0}) {
    SCOPED_TRACE(static_cast<int>(g));
    const TransformerParams p = nameplate(g);
    const double u = p.uk_pct / 100.0;
    Rig r(p, u * p.v1_ll_rms_V, 1e-6);
    r.shortLv("abc", 1e-9);
    const Measured m = measure(r, 0.25, 5);
    const double i_rated = p.s_rated_VA / (std::sqrt(3.0) * p.v1_ll_rms_V);
    const double z = u, rr = p.pcu_W / p.s_rated_VA, x = std::sqrt(z * z - rr * rr);
    const double y0 = p.i0_pct / 100.0, g0 = p.p0_W / p.s_rated_VA;
    const double b0 = std::sqrt(y0 * y0 - g0 * g0);
    const double i_pu = std::abs(u / cd(rr, x) + u * cd(g0, -b0));
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(rms(m.i_hv[k]) / i_rated / i_pu, 1.0, 1e-5) << "phase " << k;
      EXPECT_NEAR(rms(m.i_hv[k]) / i_rated, 1.0, u * y0 + 1e-5) << "phase " << k;
    }
    EXPECT_NEAR(m.p_hv_W / (p.pcu_W + u * u * p.p0_W), 1.0, 1e-5);
    EXPECT_NEAR(m.p_hv_W / p.pcu_W, 1.0, u * u * p.p0_W / p.pcu_W + 1e-5);
    std::printf(
        "short circuit group %d at %.4g V: I = %.9g A (rated %.9g, pu %.9g), P = %.9g W "
        "(pcu %.9g, with the core %.9g)\n",
        static_cast<int>(g), u * p.v1_ll_rms_V, rms(m.i_hv[0]), i_rated, i_pu, m.p_hv_W, p.pcu_W,
        p.pcu_W + u * u * p.p0_W);
  }
}

// 3. Phase shift at no load: Dyn11's lv phase a leads hv phase a by 30 degrees, YNyn0 and Yyn0
// by 0. With winding 2 open its voltage is u1/n exactly, so the angle is exact up to the DFT's
// rounding: 1e-6 degrees.
TEST(Transformer, VectorGroupPhaseShift) {
  const struct {
    VectorGroup g;
    double deg;
  } cases[] = {{VectorGroup::kDyn11, 30.0}, {VectorGroup::kYnyn0, 0.0}, {VectorGroup::kYyn0, 0.0}};
  for (const auto& c : cases) {
    SCOPED_TRACE(static_cast<int>(c.g));
    const TransformerParams p = nameplate(c.g);
    Rig r(p, p.v1_ll_rms_V);
    const Measured m = measure(r, 0.1, 2);
    for (int k = 0; k < 3; ++k) {
      const double shift = wrapDeg(std::arg(m.v_lv[k]) - std::arg(m.v_hv[k]));
      EXPECT_NEAR(shift, c.deg, 1e-6) << "phase " << k;
      if (k == 0)
        std::printf("group %d: lv a leads hv A by %.9f deg (expected %g)\n", static_cast<int>(c.g),
                    shift, c.deg);
    }
  }
}

// 4. Ratio with the tap: the no-load lv voltage is v2/(v1 tap) times the applied voltage. The
// only deviation is the source's drop under the magnetising current (1.4e-9): 1e-7.
TEST(Transformer, NoLoadRatioFollowsTheTap) {
  for (VectorGroup g : {VectorGroup::kDyn11, VectorGroup::kYnyn0}) {
    for (double tap : {0.95, 1.0, 1.05}) {
      SCOPED_TRACE(std::to_string(static_cast<int>(g)) + " tap " + std::to_string(tap));
      const TransformerParams p = nameplate(g, tap);
      const double v_applied = 10.2e3;
      Rig r(p, v_applied);
      const Measured m = measure(r, 0.1, 2);
      const double expected = p.v2_ll_rms_V / (p.v1_ll_rms_V * tap) * v_applied;
      for (int k = 0; k < 3; ++k) {
        const double v_ll = rms(m.v_lv[k] - m.v_lv[(k + 1) % 3]);
        EXPECT_NEAR(v_ll / expected, 1.0, 1e-7) << "phase " << k;
      }
      const double v_ab = rms(m.v_lv[0] - m.v_lv[1]);
      std::printf("group %d tap %.2f: lv V_ab = %.9g V (expected %.9g)\n", static_cast<int>(g), tap,
                  v_ab, expected);
    }
  }
}

// 5. Energy over a transient: energisation from zero of a Dyn11 feeding an R-L load, with an
// SLG fault on the lv side at 25 ms (its damping half steps excluded: the balance below is the
// trapezoidal rule's). Over each trapezoidal interval h the rule integrates the unit exactly as
//     Delta(1/2 L_s i_s^2 + 1/2 L_m i_m^2) = h (u1bar i1bar + u2bar i2bar)
//                                            - h R_s i_sbar^2 - h u1bar^2 / R_m
// (the ideal transformer passes u1bar i_sbar/n = ebar i_sbar; the trapezoidal R_m current is
// u1bar/R_m). So the sum of energy in minus losses equals the change of storedEnergy() to
// rounding: 1e-9 of the energy delivered over the run (2e4 intervals of a few ulp each).
TEST(Transformer, EnergyInMinusLossesIsTheStoredEnergyChange) {
  const TransformerParams p = nameplate(VectorGroup::kDyn11);
  Rig r(p, p.v1_ll_rms_V);
  r.net.addLoad("ld", "lv",
                LoadParams{150e3, 60e3, 400.0, kF, LoadConnection::kStarGrounded,
                           LoadArrangement::kSeries, 0.0});
  SwitchGroup* flt = r.net.addFault("f", "lv", FaultParams{});
  r.net.schedule(0.025, "fault", [flt](double) { flt->command(true); });
  Solver solver(r.net);
  const Transformer& x = *r.xf;
  const TransformerLeg& leg = x.leg();
  auto across = [&](NodeId a, NodeId b) { return solver.voltage(a) - solver.voltage(b); };
  struct Ends {
    std::array<double, 3> u1, u2, i1, i2, is;
  };
  auto sample = [&] {
    Ends e;
    for (int k = 0; k < 3; ++k) {
      e.u1[k] = across(x.p1()[k], x.q1()[k]);
      e.u2[k] = across(x.p2()[k], x.q2()[k]);
      e.i1[k] = x.winding1Current(k);
      e.i2[k] = x.winding2Current(k);
      e.is[k] = x.seriesCurrent(k);
    }
    return e;
  };
  solver.step();  // step 0: the energisation's damping half steps
  Ends a = sample();
  double e0 = x.storedEnergy(), w_in = 0.0, w_loss = 0.0, w_abs = 0.0, e_peak = 0.0;
  const std::int64_t fault_step = std::llround(0.025 / kDt);
  double gap = 0.0;
  for (int s = 1; s < 20000; ++s) {
    solver.step();
    const Ends b = sample();
    const double e1 = x.storedEnergy();
    if (s != fault_step) {  // the fault's step is two backward-Euler half steps
      double in = 0.0, loss = 0.0;
      for (int k = 0; k < 3; ++k) {
        const double u1 = 0.5 * (a.u1[k] + b.u1[k]), u2 = 0.5 * (a.u2[k] + b.u2[k]);
        const double is = 0.5 * (a.is[k] + b.is[k]);
        in += kDt * (u1 * 0.5 * (a.i1[k] + b.i1[k]) + u2 * 0.5 * (a.i2[k] + b.i2[k]));
        loss += kDt * (leg.r_s_ohm * is * is + u1 * u1 / leg.r_m_ohm);
      }
      w_in += in;
      w_loss += loss;
      w_abs += std::abs(in);
      gap += (e1 - e0) - (in - loss);
    }
    e_peak = std::max(e_peak, e1);
    e0 = e1;
    a = b;
  }
  EXPECT_GT(solver.topologyChanges(), 0);
  EXPECT_LE(std::abs(gap), 1e-9 * w_abs);
  std::printf("energy: in %.9g J, losses %.9g J, peak stored %.6g J, balance gap %.3g J\n", w_in,
              w_loss, e_peak, gap);
}

// 6. SLG fault (1e-4 ohm) on the lv side of a Dyn11 behind a stiff 10 kV source, against the
// sequence network: I_f = 3 V / (Z1 + Z2 + Z0 + 3 R_f), V the lv phase voltage at no load,
// Z1 = Z2 = Z0 = Z_s (the leakage referred to lv: the delta circulates the zero sequence; the
// source's 1e-4 ohm is 1.6e-7 ohm referred to lv, 6e-6 of Z_s, left out), so I_f = V/(Z_s + R_f).
// Tolerance 2e-5: the source's share (6e-6) and the warping (8.2e-7). The hv currents have no
// zero sequence (to rounding, 1e-9); lines A and B carry I_f/n (leg a is across A-B) plus the
// magnetising currents of two legs (|line C| is the magnetising current alone, i0 of rated:
// checked to 1e-4, the fault's sag of winding 1 behind the stiff source), so A and B are checked
// to within 1.1 times the magnetising current's share.
TEST(Transformer, SlgFaultOnDyn11LvSideMatchesTheSequenceNetwork) {
  const TransformerParams p = nameplate(VectorGroup::kDyn11);
  Rig r(p, p.v1_ll_rms_V);
  const double r_f = 1e-4;
  r.shortLv("a", r_f);
  const Measured m = measure(r, 0.25, 5);
  const TransformerLeg& leg = r.xf->leg();
  const double w_eff = warpedOmega(2 * kPi * kF, kDt);
  const cd z_s(leg.r_s_ohm, w_eff * leg.l_s_H);
  const double v = p.v2_ll_rms_V / std::sqrt(3.0);
  const cd z1 = z_s, z2 = z_s, z0 = z_s;
  const double i_f = std::abs(3.0 * v / (z1 + z2 + z0 + 3.0 * r_f));
  const double i_meas = rms(m.i_s[0]);  // lv phase a's winding: the fault current
  EXPECT_NEAR(i_meas / i_f, 1.0, 2e-5);
  // hv: no zero sequence, A and B carry I_f/n (less the magnetising current), C only the
  // magnetising current.
  const cd i0_seq = (m.i_hv[0] + m.i_hv[1] + m.i_hv[2]) / 3.0;
  EXPECT_LE(std::abs(i0_seq), 1e-9 * std::abs(m.i_hv[0]));
  const double i_rated = p.s_rated_VA / (std::sqrt(3.0) * p.v1_ll_rms_V);
  const double i_mag = p.i0_pct / 100.0 * i_rated;
  EXPECT_NEAR(rms(m.i_hv[0]) / (i_f / leg.n), 1.0, 1.1 * i_mag / (i_f / leg.n) + 2e-5);
  EXPECT_NEAR(rms(m.i_hv[1]) / (i_f / leg.n), 1.0, 1.1 * i_mag / (i_f / leg.n) + 2e-5);
  EXPECT_NEAR(rms(m.i_hv[2]) / i_mag, 1.0, 1e-4);
  std::printf(
      "SLG: I_f = %.9g A (expected %.9g), hv |I_A| %.6g |I_B| %.6g |I_C| %.6g A "
      "(I_f/n %.6g, magnetising %.6g), |I0_hv| %.3g A\n",
      i_meas, i_f, rms(m.i_hv[0]), rms(m.i_hv[1]), rms(m.i_hv[2]), i_f / leg.n, i_mag,
      std::abs(i0_seq) / std::sqrt(2.0));
}

// 7. SLG fault (1e-4 ohm) on the lv side of a YNyn0 behind the stiff source: both stars are
// grounded, so the legs are independent single-phase units and leg a alone feeds the fault,
// I_f = V/(Z_s + R_f) (sequence network with Z1 = Z2 = Z0 = Z_s; the source's 1e-4 ohm is
// 1.6e-7 ohm referred to lv, 6e-6 of Z_s, left out: tolerance 2e-5 as in test 6). The zero
// sequence passes: I0_hv = I0_lv / n. In the model line A carries i_s,a/n + the magnetising
// current of leg a, lines B and C their legs' magnetising currents, so
//     I_A + I_B + I_C - (i_s,a + i_s,b + i_s,c)/n = Y_m (u1,a + u1,b + u1,c)
// and the winding-1 voltages sum to the source's drop, -r_src (I_A + I_B + I_C) = 3 I0 r_src,
// 0.036 V against the 8.2 kV peak: the relation holds to 4e-9 of I0_lv/n (|Y_m| 3.6e-5 S times
// a third of that drop, 4.3e-7 A, on 120 A); 1e-7 leaves room for the DFT's rounding. The
// unfaulted legs keep the no-load current (|I_B|, |I_C| = i0 of rated to 1e-4, as line C in
// test 6).
TEST(Transformer, SlgOnYnyn0LvSidePassesZeroSequenceToTheHvSide) {
  const TransformerParams p = nameplate(VectorGroup::kYnyn0);
  Rig r(p, p.v1_ll_rms_V);
  const double r_f = 1e-4;
  r.shortLv("a", r_f);
  const Measured m = measure(r, 0.25, 5);
  const TransformerLeg& leg = r.xf->leg();
  const double w_eff = warpedOmega(2 * kPi * kF, kDt);
  const cd z_s(leg.r_s_ohm, w_eff * leg.l_s_H);
  const double v = p.v2_ll_rms_V / std::sqrt(3.0);
  const double i_f = std::abs(v / (z_s + r_f));
  const double i_meas = rms(m.i_s[0]);
  EXPECT_NEAR(i_meas / i_f, 1.0, 2e-5);
  const cd i0_lv = (m.i_s[0] + m.i_s[1] + m.i_s[2]) / 3.0;
  const cd i0_hv = (m.i_hv[0] + m.i_hv[1] + m.i_hv[2]) / 3.0;
  EXPECT_NEAR(std::abs(i0_lv) / (std::abs(m.i_s[0]) / 3.0), 1.0, 1e-9);  // legs b, c open
  EXPECT_LE(std::abs(i0_hv - i0_lv / leg.n), 1e-7 * std::abs(i0_lv / leg.n));
  const double i_rated = p.s_rated_VA / (std::sqrt(3.0) * p.v1_ll_rms_V);
  const double i_mag = p.i0_pct / 100.0 * i_rated;
  EXPECT_NEAR(rms(m.i_hv[1]) / i_mag, 1.0, 1e-4);
  EXPECT_NEAR(rms(m.i_hv[2]) / i_mag, 1.0, 1e-4);
  std::printf(
      "YNyn0 SLG: I_f = %.9g A (expected %.9g), I0_lv = %.9g A, I0_hv = %.9g A (I0_lv/n %.9g, "
      "relative gap %.3g), |I_B| %.6g |I_C| %.6g A (magnetising %.6g)\n",
      i_meas, i_f, rms(i0_lv), rms(i0_hv), rms(i0_lv) / leg.n,
      std::abs(i0_hv - i0_lv / leg.n) / std::abs(i0_lv / leg.n), rms(m.i_hv[1]), rms(m.i_hv[2]),
      i_mag);
}

// 8. The same fault on a Yyn0: the winding-1 star floats, so I_A + I_B + I_C = 0 (KCL at the
// star point) and the hv lines carry no zero sequence. The legs being independent units (no
// delta, no three-limb core: transformer.h), the model's only path for the lv zero-sequence
// current is the magnetising branches: with Y_m = 1/R_m + 1/(j w L_m) per leg and leg a loaded
// by the fault, Y_a = Y_m + 1/(n^2 (Z_s + R_f)), the star point sits at
//     V_N = (Y_a V_A + Y_m V_B + Y_m V_C) / (Y_a + 2 Y_m),   u1,a = V_A - V_N,
//     I_f = u1,a / (n (Z_s + R_f)) = 3 n Y_m V_A (Y_a - Y_m)/(Y_a + 2 Y_m)   (V_B + V_C = -V_A)
// so I_f = 3 n Y_m V_A to 3 |Y_m/Y_a| (1.7e-3 here): three times the no-load current referred
// to lv, a thousandth of the YNyn0's fault current, I0_lv = I_f/3 the no-load current. Lines B
// and C carry Y_m (V_B - V_N), Y_m (V_C - V_N): the no-load current at line voltage (sqrt3 i0).
// V_A.. are the measured hv bus phasors, the admittances at w_eff.
// Started in the discrete steady state (test 9): energised from zero, the magnetising currents'
// offsets decay here through leg a's short circuit over seconds, and their slow ramp leaks into
// the whole-cycle DFT at 7e-4 of I_f after 0.25 s, 5e-4 after 4 s. From the steady start the
// comparison is to rounding: I_f (the lv series current) to 1e-9; the hv line currents are the
// source's, Y_src (e - v) with Y_src = 1e4 S, so a rounding of v at the 8.2 kV peak (1.8e-12 V)
// is 1.8e-8 A of them, 7e-8 of the 0.25 A in B and C: to 1e-6, and |I0_hv| to 2e-8 A (had the
// star been grounded it would be 3.6 A, I_f/(3n) of the YNyn0's 120 A at this fault).
TEST(Transformer, SlgOnYyn0LvSideSeesOnlyTheMagnetisingPath) {
  const TransformerParams p = nameplate(VectorGroup::kYyn0);
  Rig r(p, p.v1_ll_rms_V);
  const double r_f = 1e-4;
  r.shortLv("a", r_f);
  const Measured m = measure(r, 0.02, 5, true);
  const TransformerLeg& leg = r.xf->leg();
  const double w_eff = warpedOmega(2 * kPi * kF, kDt);
  const cd z = cd(leg.r_s_ohm, w_eff * leg.l_s_H) + r_f;
  const cd y_m = 1.0 / leg.r_m_ohm + 1.0 / cd(0.0, w_eff * leg.l_m_H);
  const cd y_a = y_m + 1.0 / (leg.n * leg.n * z);
  const cd v_n = (y_a * m.v_hv[0] + y_m * (m.v_hv[1] + m.v_hv[2])) / (y_a + 2.0 * y_m);
  const cd i_f = (m.v_hv[0] - v_n) / (leg.n * z);
  const cd i_b = y_m * (m.v_hv[1] - v_n), i_c = y_m * (m.v_hv[2] - v_n);
  const double gap_f = std::abs(m.i_s[0] - i_f) / std::abs(i_f);
  const double gap_b = std::abs(m.i_hv[1] - i_b) / std::abs(i_b);
  const double gap_c = std::abs(m.i_hv[2] - i_c) / std::abs(i_c);
  EXPECT_LE(gap_f, 1e-9);
  EXPECT_LE(gap_b, 1e-6);
  EXPECT_LE(gap_c, 1e-6);
  const cd i0_hv = (m.i_hv[0] + m.i_hv[1] + m.i_hv[2]) / 3.0;
  const cd i0_lv = (m.i_s[0] + m.i_s[1] + m.i_s[2]) / 3.0;
  EXPECT_LE(std::abs(i0_hv), 2e-8);
  const cd approx = 3.0 * leg.n * y_m * m.v_hv[0];
  EXPECT_LE(std::abs(m.i_s[0] - approx), 3.5 * std::abs(y_m / y_a) * std::abs(approx));
  const double i_rated = p.s_rated_VA / (std::sqrt(3.0) * p.v1_ll_rms_V);
  const double i_mag = p.i0_pct / 100.0 * i_rated;
  std::printf(
      "Yyn0 SLG: I_f = %.9g A (expected %.9g, gap %.3g; 3 n Y_m V_A %.6g, 3 n I_mag %.6g), "
      "I0_lv %.6g A; |I_B| %.9g (expected %.9g, gap %.3g) |I_C| %.9g (expected %.9g, gap %.3g) "
      "A, sqrt3 I_mag %.6g; |I0_hv| %.3g A, |I_A| %.6g A\n",
      rms(m.i_s[0]), rms(i_f), gap_f, rms(approx), 3.0 * leg.n * i_mag, rms(i0_lv), rms(m.i_hv[1]),
      rms(i_b), gap_b, rms(m.i_hv[2]), rms(i_c), gap_c, std::sqrt(3.0) * i_mag, rms(i0_hv),
      rms(m.i_hv[0]));
}

// 9. Steady start: a transformer + source + R-L load (150 kW, 60 kvar, series R-L, star
// grounded) set from the discrete phasor solution (Solver::setSteadyState) continues it. Over the
// first two cycles the largest deviation of each winding's currents from sqrt2 Im(I e^{j w t})
// is, relative to that winding's peak:
//  - against the discrete phasors (w_eff): rounding only. The start is an exact trapezoidal
//    steady state, so nothing grows; the solve's rounding, the residual of a matrix whose
//    conductances span 1e4 S (source) to 3e-5 S (magnetising), stays near 1e-12: bound 1e-9.
//    A wrong history at t0 (say J_m from the continuous phasors, or the magnetising current's
//    sign) leaves a DC offset of the order of the magnetising current, 1e-2 of winding 1's peak.
//  - against the continuous phasors (w): the warping. Every reactance is (1 + eps) times its
//    value, eps = w_eff/w - 1 = (w dt)^2/12 = 8.2e-7, and a current I = V/Z moves by at most
//    eps |X|/|Z| |I| <= eps |I|, so the deviation lies in [0, eps] of the peak plus rounding:
//    bound 1.2 eps (1e-6).
TEST(Transformer, SteadyStartFromThePhasorModelStaysOnThePhasors) {
  const double w = 2 * kPi * kF, eps = warpedOmega(w, kDt) / w - 1.0;
  for (VectorGroup g :
       {VectorGroup::kDyn11, VectorGroup::kYnyn0, VectorGroup::kYyn0, VectorGroup::kDd0}) {
    SCOPED_TRACE(static_cast<int>(g));
    const TransformerParams p = nameplate(g);
    Rig r(p, p.v1_ll_rms_V);
    r.net.addLoad("ld", "lv",
                  LoadParams{150e3, 60e3, 400.0, kF, LoadConnection::kStarGrounded,
                             LoadArrangement::kSeries, 0.0});
    const PhasorState discrete = solvePhasor(r.net, kDt), continuous = solvePhasor(r.net, 0.0);
    Solver solver(r.net);
    solver.setSteadyState(discrete.solution());
    std::array<std::array<cd, 2>, 3> id, ic;
    for (int k = 0; k < 3; ++k) {
      id[k] = windingPhasors(*r.xf, discrete, k);
      ic[k] = windingPhasors(*r.xf, continuous, k);
    }
    auto instant = [&](cd x, double t) {
      return std::sqrt(2.0) * std::imag(x * std::polar(1.0, w * t));
    };
    std::array<double, 2> dev_d{}, dev_c{}, peak{};
    for (int s = 0; s < 2 * kPerCycle; ++s) {
      solver.step();
      const double t = solver.t_s();
      for (int k = 0; k < 3; ++k) {
        const double got[2] = {r.xf->winding1Current(k), r.xf->winding2Current(k)};
        for (int wdg = 0; wdg < 2; ++wdg) {
          dev_d[wdg] = std::max(dev_d[wdg], std::abs(got[wdg] - instant(id[k][wdg], t)));
          dev_c[wdg] = std::max(dev_c[wdg], std::abs(got[wdg] - instant(ic[k][wdg], t)));
          peak[wdg] = std::max(peak[wdg], std::abs(got[wdg]));
        }
      }
    }
    for (int wdg = 0; wdg < 2; ++wdg) {
      EXPECT_GT(peak[wdg], 0.9 * std::sqrt(2.0) * std::abs(id[0][wdg])) << "winding " << wdg + 1;
      EXPECT_LE(dev_d[wdg], 1e-9 * peak[wdg]) << "winding " << wdg + 1;
      EXPECT_LE(dev_c[wdg], 1.2 * eps * peak[wdg]) << "winding " << wdg + 1;
      std::printf(
          "steady start group %d winding %d: peak %.6g A, deviation from the discrete phasors "
          "%.3g, from the continuous %.3g (eps %.3g) of the peak\n",
          static_cast<int>(g), wdg + 1, peak[wdg], dev_d[wdg] / peak[wdg], dev_c[wdg] / peak[wdg],
          eps);
    }
  }
}

// 10. The step loop does not allocate with a transformer in the network (every group, two
// threads as the parallel updates run), across an lv fault and its clearing at current zeros.
TEST(Transformer, StepDoesNotAllocate) {
  for (VectorGroup g :
       {VectorGroup::kDyn11, VectorGroup::kYnyn0, VectorGroup::kYyn0, VectorGroup::kDd0}) {
    SCOPED_TRACE(static_cast<int>(g));
    const TransformerParams p = nameplate(g);
    Rig r(p, p.v1_ll_rms_V);
    r.net.addLoad("ld", "lv", LoadParams{150e3, 60e3, 400.0, kF});
    SwitchGroup* flt = r.net.addFault("f", "lv", FaultParams{});
    r.net.schedule(0.001, "fault", [flt](double) { flt->command(true); });
    r.net.schedule(0.003, "clear", [flt](double) { flt->command(false); });
    SolverOptions o;
    o.threads = 2;
    Solver solver(r.net, o);
    for (int k = 0; k < 10; ++k) solver.step();
    const auto before = test::allocationCount();
    for (int k = 0; k < 4000; ++k) solver.step();  // the fault's poles open by 40 ms
    EXPECT_EQ(test::allocationCount() - before, 0);
    EXPECT_GE(solver.topologyChanges(), 2);
  }
}

// Snapshots (element.h): a solver restored from a saved state continues bit-identically, the
// transformer's state (series and magnetising currents, their histories, the port quantities)
// included. Saved mid-transient, 30 ms after energisation of a Dyn11 feeding a load.
TEST(Transformer, SnapshotContinuesBitIdentically) {
  const TransformerParams p = nameplate(VectorGroup::kDyn11);
  auto build = [&] {
    auto r = std::make_unique<Rig>(p, p.v1_ll_rms_V);
    r->net.addLoad("ld", "lv", LoadParams{150e3, 60e3, 400.0, kF});
    return r;
  };
  auto a = build(), b = build();
  Solver sa(a->net), sb(b->net);
  for (int s = 0; s < 3000; ++s) sa.step();
  StateWriter w;
  sa.saveState(w);
  StateReader rd(w.buffer().data(), w.buffer().size());
  sb.restoreState(rd);
  for (int s = 0; s < 1000; ++s) {
    sa.step();
    sb.step();
    for (int k = 0; k < 3; ++k) {
      ASSERT_EQ(a->xf->winding1Current(k), b->xf->winding1Current(k)) << "step " << s;
      ASSERT_EQ(a->xf->winding2Current(k), b->xf->winding2Current(k)) << "step " << s;
    }
  }
  EXPECT_EQ(a->xf->storedEnergy(), b->xf->storedEnergy());
}

TEST(Transformer, BadNameplateNamesElementAndField) {
  TransformerParams p = nameplate(VectorGroup::kDyn11);
  p.pcu_W = 20e3;  // 8 % > uk 4 %
  p.i0_pct = 0.1;  // 0.1 % < p0 0.2 %
  try {
    transformerLeg("t9", p);
    FAIL() << "no throw";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("transformer 't9': pcu_W"), std::string::npos) << what;
    EXPECT_NE(what.find("transformer 't9': p0_W"), std::string::npos) << what;
  }
}

}  // namespace
}  // namespace mg::net
