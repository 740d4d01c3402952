// Outer loops on the real network (issue 5, item 5): droop sharing against the analytic droop
// equations, the VSM electromechanical mode against its linearisation, PLL pre-synchronisation
// before a breaker closes, islanding and reconnection. The inverters are the ideal-source
// stand-in, and the inverter bank at ideal, averaged and (one short check) switching fidelity
// when the inverters layer is built.
#include <cmath>
#include <complex>
#include <cstdio>
#include <ostream>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Dense>

#include "sync/angle.h"
#include "tests/sync/microgrid_rig.h"
#include "tests/sync/phasor_droop.h"
#include "tests/sync/sync_test_util.h"

namespace mg::sync {
namespace {

using test::MicrogridRig;
using test::TargetKind;

constexpr double kVll = 110.0 * 1.7320508075688772;  // Table I: 110 V phase rms
constexpr double kSn = 2000.0;                       // Table I: 2 kVA

// Network step per target: the bank's controllers decide every t_di = 10 us.
double stepFor(TargetKind k, double ideal_dt_s) {
  return k == TargetKind::kIdealSource ? ideal_dt_s : 10e-6;
}

class OnNetwork : public ::testing::TestWithParam<TargetKind> {};

std::string kindName(const ::testing::TestParamInfo<TargetKind>& i) {
  return test::toString(i.param);
}

// ---- Two droop inverters sharing a load through unequal lines -------------------------------

struct SharingCase {
  TargetKind kind;
  double dt_s, t_end_s, window_s;
  double p_tol_pu, q_tol_pu, f_tol_Hz;  // against the analytic steady state
  double s2_ratio;                      // rating of inverter 2 relative to inverter 1
};

// gtest's printer hook; its name is gtest's.
void PrintTo(const SharingCase& c, std::ostream* os) {  // NOLINT(readability-identifier-naming)
  *os << test::toString(c.kind) << " dt " << c.dt_s << " s, ratings 1:" << c.s2_ratio;
}

class DroopSharing : public ::testing::TestWithParam<SharingCase> {};

// Topology: inv1 -- line1 (0.1 ohm, 2 mH) --+-- load 2400 W + 600 var (at 190.5 V, 50 Hz,
//           inv2 -- line2 (0.2 ohm, 4 mH) --+   series R-L star)
// (A parallel R-L load would keep the dc offset of its inductor's energisation circulating
// through the stiff sources and lines for L_load / (R_line1 || R_line2) ~ 3 s, a 50 Hz ripple
// in p that hides the steady state; the series load's offset decays in L/R = 0.8 ms.)
// 2 % P-f and 4 % Q-V droop, P* = Q* = 0, E* = 110 V, f* = 50 Hz; meter 10 Hz.
// Stated: steady P sharing error |P1/S1 - P2/S2| / ((P1 + P2)/(S1 + S2)) <= 1 %, and P, Q, f
// against the phasor solution of the droop equations within the case's tolerances.
TEST_P(DroopSharing, SteadyStateMatchesAnalyticDroopEquations) {
  const SharingCase c = GetParam();
  MicrogridRig rig(c.kind, c.dt_s);
  net::Network& net = rig.net();
  for (const char* b : {"b1", "b2", "load"}) net.addBus(b);
  net::LineParams l1, l2;
  l1.r1_ohm = 0.1, l1.l1_H = 2e-3;
  l2.r1_ohm = 0.2, l2.l1_H = 4e-3;
  net.addLine("line1", "b1", "load", l1);
  net.addLine("line2", "b2", "load", l2);
  net::LoadParams lp;
  lp.p_W = 2400.0;
  lp.q_var = 600.0;
  lp.v_ll_rms_V = kVll;
  lp.arrangement = net::LoadArrangement::kSeries;
  net.addLoad("load", "load", lp);
  rig.addInverter("inv1", "b1");
  rig.addInverter("inv2", "b2");
  std::vector<OuterLoopParams> units(2);
  for (int k = 0; k < 2; ++k) {
    units[k].inverter = k;
    units[k].droop.rating.s_rated_VA = k == 0 ? kSn : kSn * c.s2_ratio;
    units[k].droop.rating.e_nominal_V = 110.0;
  }
  OuterLoops& loops = rig.addOuterLoops(OuterLoopsParams{}, units);

  test::WindowMean p[2]{{c.t_end_s - c.window_s, c.t_end_s}, {c.t_end_s - c.window_s, c.t_end_s}};
  test::WindowMean q[2]{{c.t_end_s - c.window_s, c.t_end_s}, {c.t_end_s - c.window_s, c.t_end_s}};
  test::WindowMean f{c.t_end_s - c.window_s, c.t_end_s};
  const std::int64_t every = loops.rate().every;
  rig.runUntil(c.t_end_s, [&](double t) {
    if (rig.solver().clock().step % every != 1) return;  // just after each outer sample
    for (int k = 0; k < 2; ++k) {
      p[k].take(t, *loops.signal(k, OuterSignal::kP));
      q[k].take(t, *loops.signal(k, OuterSignal::kQ));
    }
    f.take(t, *loops.signal(0, OuterSignal::kF));
  });

  std::vector<test::DroopUnit> du(2);
  for (int k = 0; k < 2; ++k) {
    const DroopCoeffs dc = makeCoeffs(units[k].droop, 1e-4);
    du[k].r_line_ohm = k == 0 ? l1.r1_ohm : l2.r1_ohm;
    du[k].l_line_H = k == 0 ? l1.l1_H : l2.l1_H;
    du[k].mp_Hz_per_W = dc.mp_Hz_per_W;
    du[k].nq_V_per_var = dc.nq_V_per_var;
  }
  const double v = kVll / std::sqrt(3.0), pp = lp.p_W / 3.0, qp = lp.q_var / 3.0;
  const double s2_load = pp * pp + qp * qp;
  const test::DroopSolution a =
      test::solveDroop(du, {v * v * pp / s2_load, v * v * qp / s2_load / (2.0 * kPi * 50.0), true});
  const double s1 = kSn, s2 = kSn * c.s2_ratio;
  const double share =
      std::abs(p[0].mean() / s1 - p[1].mean() / s2) / ((p[0].mean() + p[1].mean()) / (s1 + s2));
  std::printf(
      "[ measured ] %s: P %.4f %.4f W (analytic %.4f %.4f), Q %.4f %.4f var (%.4f %.4f),"
      " f %.7f Hz (%.7f), sharing error %.2e\n",
      test::toString(c.kind), p[0].mean(), p[1].mean(), a.p_W[0], a.p_W[1], q[0].mean(),
      q[1].mean(), a.q_var[0], a.q_var[1], f.mean(), a.f_Hz, share);
  EXPECT_LE(share, 0.01);
  for (int k = 0; k < 2; ++k) {
    EXPECT_NEAR(p[k].mean(), a.p_W[k], c.p_tol_pu * kSn) << "inverter " << k + 1;
    EXPECT_NEAR(q[k].mean(), a.q_var[k], c.q_tol_pu * kSn) << "inverter " << k + 1;
  }
  EXPECT_NEAR(f.mean(), a.f_Hz, c.f_tol_Hz);
  if (c.kind == TargetKind::kBankSwitching) {  // really switching: f_sw = transitions / (2 t)
    const double f_sw = rig.bank()->transitions(0, 0) / (2.0 * c.t_end_s);
    std::printf("[ measured ] switching frequency of inv1 phase a %.0f Hz\n", f_sw);
    EXPECT_GT(f_sw, 1000.0);
  }
}

std::string sharingName(const ::testing::TestParamInfo<SharingCase>& i) {
  return std::string(test::toString(i.param.kind)) +
         (i.param.s2_ratio != 1.0 ? "_Ratings2to1" : "");
}

INSTANTIATE_TEST_SUITE_P(
    Targets, DroopSharing,
    ::testing::Values(
        SharingCase{TargetKind::kIdealSource, 20e-6, 1.0, 0.2, 1e-4, 1e-4, 1e-5, 1.0},
        SharingCase{TargetKind::kIdealSource, 20e-6, 1.0, 0.2, 1e-4, 1e-4, 1e-5, 2.0},
        SharingCase{TargetKind::kBankIdeal, 10e-6, 1.0, 0.2, 1e-4, 1e-4, 1e-5, 1.0},
        SharingCase{TargetKind::kBankAveraged, 10e-6, 1.0, 0.2, 1e-3, 1e-3, 1e-4, 1.0},
        SharingCase{TargetKind::kBankSwitching, 2e-6, 0.4, 0.1, 5e-3, 5e-3, 5e-3, 1.0}),
    sharingName);

// ---- Secondary frequency restoration -------------------------------------------------------

// The DroopSharing feeder with ratings 2 kVA and 4 kVA and central secondary control
// (ki = 5 /s, a 0.2 s time constant). Stated: at 1.5 s the frequency is back at 50 Hz within
// 1e-3 Hz, the sharing error stays <= 1 % (both units receive the same df, so the proportional
// sharing of the droop is kept), and P matches the droop equations with f* + df (0.1 % S_n).
TEST(SecondaryOnNetwork, RestoresFrequencyAndKeepsProportionalSharing) {
  MicrogridRig rig(TargetKind::kIdealSource, 20e-6);
  net::Network& net = rig.net();
  for (const char* b : {"b1", "b2", "load"}) net.addBus(b);
  net::LineParams l1, l2;
  l1.r1_ohm = 0.1, l1.l1_H = 2e-3;
  l2.r1_ohm = 0.2, l2.l1_H = 4e-3;
  net.addLine("line1", "b1", "load", l1);
  net.addLine("line2", "b2", "load", l2);
  net::LoadParams ld;
  ld.p_W = 2400.0, ld.q_var = 600.0, ld.v_ll_rms_V = kVll;
  ld.arrangement = net::LoadArrangement::kSeries;
  net.addLoad("load", "load", ld);
  rig.addInverter("inv1", "b1");
  rig.addInverter("inv2", "b2");
  std::vector<OuterLoopParams> units(2);
  for (int k = 0; k < 2; ++k) {
    units[k].inverter = k;
    units[k].droop.rating.s_rated_VA = kSn * (k + 1);
  }
  OuterLoopsParams op;
  op.secondary_enabled = true;
  op.secondary.ki_per_s = 5.0;
  OuterLoops& loops = rig.addOuterLoops(op, units);
  rig.runUntil(1.5);
  const double f = *loops.signal(0, OuterSignal::kF),
               df = *loops.pccSignal(PccSignal::kSecondaryDf);
  const double p1 = *loops.signal(0, OuterSignal::kP), p2 = *loops.signal(1, OuterSignal::kP);
  std::vector<test::DroopUnit> du(2);
  for (int k = 0; k < 2; ++k) {
    du[k].r_line_ohm = k == 0 ? l1.r1_ohm : l2.r1_ohm;
    du[k].l_line_H = k == 0 ? l1.l1_H : l2.l1_H;
    du[k].mp_Hz_per_W = 5e-4 / (k + 1);
    du[k].nq_V_per_var = 2.2e-3 / (k + 1);
    du[k].f_set_Hz = 50.0 + df;
  }
  const double v = 110.0, pp3 = ld.p_W / 3.0, qp3 = ld.q_var / 3.0, s2 = pp3 * pp3 + qp3 * qp3;
  const test::DroopSolution a =
      test::solveDroop(du, {v * v * pp3 / s2, v * v * qp3 / s2 / (2.0 * kPi * 50.0), true});
  const double share = std::abs(p1 / kSn - p2 / (2.0 * kSn)) / ((p1 + p2) / (3.0 * kSn));
  std::printf(
      "[ measured ] f %.6f Hz with df %.4f Hz; P %.2f %.2f W (analytic %.2f %.2f); "
      "sharing error %.2e\n",
      f, df, p1, p2, a.p_W[0], a.p_W[1], share);
  EXPECT_NEAR(f, 50.0, 1e-3);
  EXPECT_LE(share, 0.01);
  EXPECT_NEAR(p1, a.p_W[0], 1e-3 * kSn);
  EXPECT_NEAR(p2, a.p_W[1], 1e-3 * kSn);
}

// ---- VSM electromechanical mode on a line to a stiff grid -----------------------------------

// Averaged model in the grid's frame (rotating at w_n; rms phasors of phase a, sine convention
// as everywhere): states x = (delta, dw, Re I, Im I, P_f):
//     d delta/dt = dw
//     d dw/dt    = (w_n / 2H) ((P* - P_f)/S_n - D dw / w_n)
//     L dI/dt    = E e^{j delta} - V - (R + j w_n L) I                  (the line's dynamics)
//     tau dP_f/dt = P - P_f,  P = 3 Re((E e^{j delta} - r_s I) conj(I))   (the power meter)
// The quasi-static estimate drops the line dynamics (I algebraic): the cubic of vsm.h.
struct VsmLine {
  double e = 110.0, v = 110.0, r = 0.363, l = 5.78e-3, r_s = 1e-4 + 1e-3;
  double h = 2.0, d = 50.0, sn = kSn, tau = 1.0 / (2.0 * kPi * 20.0), p_set = 1100.0;
  double wn = 2.0 * kPi * 50.0;
  std::complex<double> current(double delta) const {  // steady line current at angle delta
    return (std::polar(e, delta) - v) / std::complex<double>(r + r_s, wn * l);
  }
  double power(double delta, std::complex<double> i) const {
    return 3.0 * ((std::polar(e, delta) - r_s * i) * std::conj(i)).real();
  }
  double equilibrium(double p) const {  // delta with P(delta) = p, Newton
    double delta = 0.0;
    for (int it = 0; it < 50; ++it) {
      const double f = power(delta, current(delta)) - p;
      const double df = (power(delta + 1e-7, current(delta + 1e-7)) -
                         power(delta - 1e-7, current(delta - 1e-7))) /
                        2e-7;
      delta -= f / df;
    }
    return delta;
  }
  Eigen::Matrix<double, 5, 1> rhs(const Eigen::Matrix<double, 5, 1>& x) const {
    const std::complex<double> i(x[2], x[3]);
    const std::complex<double> di =
        (std::polar(e, x[0]) - v - std::complex<double>(r + r_s, wn * l) * i) / l;
    Eigen::Matrix<double, 5, 1> f;
    f << x[1], wn / (2.0 * h) * ((p_set - x[4]) / sn - d * x[1] / wn), di.real(), di.imag(),
        (power(x[0], i) - x[4]) / tau;
    return f;
  }
  // The electromechanical eigenvalue of the full model (the complex pair well below w_n).
  std::complex<double> mode() const {
    const double delta = equilibrium(p_set);
    const std::complex<double> i = current(delta);
    Eigen::Matrix<double, 5, 1> x0;
    x0 << delta, 0.0, i.real(), i.imag(), p_set;
    Eigen::Matrix<double, 5, 5> j;
    for (int c = 0; c < 5; ++c) {
      Eigen::Matrix<double, 5, 1> xp = x0, xm = x0;
      const double hstep = 1e-6 * std::max(1.0, std::abs(x0[c]));
      xp[c] += hstep;
      xm[c] -= hstep;
      j.col(c) = (rhs(xp) - rhs(xm)) / (2.0 * hstep);
    }
    const Eigen::EigenSolver<Eigen::Matrix<double, 5, 5>> eig(j);
    std::complex<double> best(0.0, 0.0);
    for (int k = 0; k < 5; ++k) {
      const auto ev = eig.eigenvalues()[k];
      if (ev.imag() > 1.0 && ev.imag() < 0.5 * wn) best = ev;
    }
    return best;
  }
  std::complex<double> quasiStaticMode() const {
    const double delta = equilibrium(p_set);
    const double k =
        (power(delta + 1e-7, current(delta + 1e-7)) - power(delta - 1e-7, current(delta - 1e-7))) /
        2e-7;  // dP/ddelta [W/rad]
    Eigen::Matrix3d companion;
    const double a3 = 2.0 * h * tau, a2 = 2.0 * h + d * tau, a1 = d, a0 = wn * k / sn;
    companion << -a2 / a3, -a1 / a3, -a0 / a3, 1, 0, 0, 0, 1, 0;
    const Eigen::EigenSolver<Eigen::Matrix3d> eig(companion);
    std::complex<double> best(0.0, 0.0);
    for (int c = 0; c < 3; ++c)
      if (eig.eigenvalues()[c].imag() > 0.0) best = eig.eigenvalues()[c];
    return best;
  }
};

// VSM (H = 2 s, D = 50, meter 20 Hz, E fixed) on a 0.02 + j0.1 pu line to a stiff 110 V grid;
// P* steps from 1000 W to 1100 W at 1.5 s. The simulated oscillation of f against the
// linearised model with the line's dynamics (stated: 0.2 % in frequency, 1 % in decay rate) and
// the quasi-static estimate (stated: 1 % in frequency; its decay rate 8 to 20 % too fast).
class VsmOnNetwork : public OnNetwork {};

TEST_P(VsmOnNetwork, OscillationMatchesLinearisedEstimate) {
  const VsmLine m;
  const double dt = stepFor(GetParam(), 50e-6), t_step = 1.5, t_end = 3.0;
  MicrogridRig rig(GetParam(), dt);
  net::Network& net = rig.net();
  net.addBus("vsm");
  net.addBus("grid");
  net::LineParams lp;
  lp.r1_ohm = m.r;
  lp.l1_H = m.l;
  net.addLine("line", "vsm", "grid", lp);
  net::SourceParams sp;
  sp.v_ll_rms_V = kVll;
  sp.r_ohm = 1e-3;
  net.addSource("grid", "grid", sp);
  const double delta0 = VsmLine{.p_set = 1000.0}.equilibrium(1000.0);
  rig.addInverter("vsm", "vsm", 110.0, 50.0, delta0);
  OuterLoopParams u;
  u.mode = OuterMode::kVsm;
  u.vsm.inertia_H_s = m.h;
  u.vsm.damping_pu = m.d;
  u.vsm.q_droop_pct = 0.0;
  u.meter.cutoff_Hz = 20.0;
  u.setpoints.p_W = 1000.0;
  u.theta0_rad = delta0;
  OuterLoops& loops = rig.addOuterLoops(OuterLoopsParams{}, {u});
  net.schedule(t_step, "P* step", [&](double) {
    Setpoints s = loops.setpoints(0);
    s.p_W = m.p_set;
    loops.setSetpoints(0, s);
  });
  std::vector<double> df;
  const std::int64_t every = loops.rate().every;
  double p_end = 0.0;
  rig.runUntil(t_end, [&](double t) {
    if (rig.solver().clock().step % every != 1 || t < t_step) return;
    df.push_back(*loops.signal(0, OuterSignal::kF) - 50.0);
    p_end = *loops.signal(0, OuterSignal::kP);
  });
  const double ts = loops.rate().period_s(rig.solver().clock());
  const test::Oscillation o = test::measureOscillation(df, ts, static_cast<std::size_t>(0.05 / ts));
  const std::complex<double> full = m.mode(), qs = m.quasiStaticMode();
  std::printf(
      "[ measured ] %s: EMT w_d %.4f rad/s sigma %.4f 1/s (%d half periods); linearised with "
      "line dynamics %.4f %.4f; quasi-static %.4f %.4f; final P %.3f W\n",
      test::toString(GetParam()), o.w_rad_s, o.sigma_per_s, o.half_periods, full.imag(),
      full.real(), qs.imag(), qs.real(), p_end);
  ASSERT_GE(o.half_periods, 6);
  EXPECT_NEAR(o.w_rad_s, full.imag(), 0.002 * full.imag());
  EXPECT_NEAR(o.sigma_per_s, full.real(), 0.01 * std::abs(full.real()));
  // Without the line's dynamics the frequency is still close, but the damping is overestimated
  // (by about 16 % here): the network dynamics take damping from the electromechanical mode.
  EXPECT_NEAR(o.w_rad_s, qs.imag(), 0.01 * qs.imag());
  EXPECT_GT(o.sigma_per_s / qs.real(), 0.80);
  EXPECT_LT(o.sigma_per_s / qs.real(), 0.92);
  EXPECT_NEAR(p_end, m.p_set, 3.0);
}

// ---- PLL pre-synchronisation and breaker closing ---------------------------------------------

// Angle of phase a of the positive-sequence set at a bus (sine convention).
double busAngle(const net::Solver& s, const net::Nodes3& n) {
  const double a = s.voltage(n[0]), b = s.voltage(n[1]), c = s.voltage(n[2]);
  const double alpha = (2.0 * a - b - c) / 3.0, beta = (b - c) / std::sqrt(3.0);
  return std::atan2(alpha, -beta);
}

// inv --(0.1 ohm, 2 mH)-- mg [load 1000 W + 250 var] --breaker pcc (open)-- grid [source]
// Grid: 112 V (1.02 pu), 50.2 Hz, 60 degrees ahead at t = 0, behind 0.05 ohm + 1 mH. The droop
// inverter alone holds the island at 49.5 Hz; the PCC synchroniser shifts it onto the grid and
// closes the breaker. Stated: the grid-side PLL locked within 0.1 s; the breaker closed within
// 3 s; at closing the true angle difference across it below 5 degrees; the breaker current in
// the 0.2 s after closing below 1.5 x the inverter's rated peak current (8.6 A); 1 s after
// closing the inverter runs at the grid frequency (within 0.02 Hz at t = 5 s).
class PllPresync : public OnNetwork {};

TEST_P(PllPresync, LocksAndClosesOntoGridOffsetInPhaseAndFrequency) {
  MicrogridRig rig(GetParam(), stepFor(GetParam(), 20e-6));
  net::Network& net = rig.net();
  for (const char* b : {"inv", "mg", "grid"}) net.addBus(b);
  net::LineParams lp;
  lp.r1_ohm = 0.1, lp.l1_H = 2e-3;
  net.addLine("line", "inv", "mg", lp);
  net::LoadParams ld;
  ld.p_W = 1000.0, ld.q_var = 250.0, ld.v_ll_rms_V = kVll;
  ld.arrangement = net::LoadArrangement::kSeries;
  net.addLoad("load", "mg", ld);
  net::SourceParams sp;
  sp.v_ll_rms_V = 1.02 * kVll, sp.f_Hz = 50.2, sp.phase_rad = kPi / 3.0;
  sp.r_ohm = 0.05, sp.l_H = 1e-3;
  net.addSource("grid", "grid", sp);
  net::SwitchGroup* pcc = net.addBreaker("pcc", "mg", "grid", net::SwitchParams{});
  rig.addInverter("inv", "inv");
  OuterLoops& loops = rig.addOuterLoops(OuterLoopsParams{}, {OuterLoopParams{}});
  PccParams pp;
  pp.grid_nodes = net.bus("grid").nodes;
  pp.local_nodes = net.bus("mg").nodes;
  loops.setPcc(pp, pcc);

  double t_lock = -1.0, t_close = -1.0, angle_at_close = 0.0, i_peak_after = 0.0;
  rig.runUntil(5.0, [&](double t) {
    if (t_lock < 0.0 && *loops.pccSignal(PccSignal::kGridLocked) > 0.5) t_lock = t;
    if (t_close < 0.0 && loops.lastCloseTime() >= 0.0) {
      t_close = t;
      angle_at_close = wrapToPi(busAngle(rig.solver(), net.bus("grid").nodes) -
                                busAngle(rig.solver(), net.bus("mg").nodes));
    }
    if (t_close >= 0.0 && t < t_close + 0.2)
      for (const net::Switch* s : pcc->poles)
        i_peak_after = std::max(i_peak_after, std::abs(s->current()));
  });
  const double f_after = *loops.signal(0, OuterSignal::kF);
  std::printf(
      "[ measured ] %s: grid PLL locked at %.4f s; breaker closed at %.4f s, true angle "
      "difference %.3f deg; peak breaker current in 0.2 s %.2f A; f at 5 s %.4f Hz, "
      "P %.1f W\n",
      test::toString(GetParam()), t_lock, t_close, angle_at_close * 180.0 / kPi, i_peak_after,
      f_after, *loops.signal(0, OuterSignal::kP));
  ASSERT_GT(t_lock, 0.0);
  EXPECT_LT(t_lock, 0.1);
  ASSERT_GT(t_close, 0.0);
  EXPECT_LT(t_close, 3.0);
  EXPECT_TRUE(pcc->poles[0]->closed());
  EXPECT_LT(std::abs(angle_at_close), 5.0 * kPi / 180.0);
  EXPECT_LT(i_peak_after, 1.5 * std::sqrt(2.0) * kSn / (3.0 * 110.0));
  EXPECT_NEAR(f_after, 50.2, 0.02);
}

// ---- Islanding and reconnection --------------------------------------------------------------

// The two-inverter feeder of DroopSharing, grid-connected at the load bus through breaker pcc
// (grid: 110 V, 50 Hz behind 0.05 ohm + 1 mH), P* = 800 W each (the grid supplies the rest of
// 2400 W). The breaker opens at 0.5 s; the synchroniser is started at 1.5 s and recloses.
// Stated: from islanding to 1.5 s the frequency stays within [f_island - 0.05 Hz, 50.05 Hz] and
// the load-bus voltage within 0.9 to 1.1 pu; at 1.4-1.5 s f and P match the analytic island
// droop solution (1e-3 Hz, 0.2 % of S_n); the breaker recloses within 3 s of the start of
// synchronisation with an angle difference below 5 degrees.
class Islanding : public OnNetwork {};

TEST_P(Islanding, KeepsVoltageAndFrequencyWithinLimitsAndReconnects) {
  MicrogridRig rig(GetParam(), stepFor(GetParam(), 20e-6));
  net::Network& net = rig.net();
  for (const char* b : {"b1", "b2", "load", "grid"}) net.addBus(b);
  net::LineParams l1, l2;
  l1.r1_ohm = 0.1, l1.l1_H = 2e-3;
  l2.r1_ohm = 0.2, l2.l1_H = 4e-3;
  net.addLine("line1", "b1", "load", l1);
  net.addLine("line2", "b2", "load", l2);
  net::LoadParams ld;
  ld.p_W = 2400.0, ld.q_var = 600.0, ld.v_ll_rms_V = kVll;
  ld.arrangement = net::LoadArrangement::kSeries;
  net.addLoad("load", "load", ld);
  net::SourceParams sp;
  sp.v_ll_rms_V = kVll, sp.r_ohm = 0.05, sp.l_H = 1e-3;
  net.addSource("grid", "grid", sp);
  net::SwitchParams closed;
  closed.closed = true;
  net::SwitchGroup* pcc = net.addBreaker("pcc", "load", "grid", closed);
  rig.addInverter("inv1", "b1");
  rig.addInverter("inv2", "b2");
  std::vector<OuterLoopParams> units(2);
  for (int k = 0; k < 2; ++k) {
    units[k].inverter = k;
    units[k].setpoints.p_W = 800.0;
  }
  OuterLoops& loops = rig.addOuterLoops(OuterLoopsParams{}, units);
  PccParams pp;
  pp.grid_nodes = net.bus("grid").nodes;
  pp.local_nodes = net.bus("load").nodes;
  pp.matching = false;  // connected: nothing to match
  loops.setPcc(pp, pcc);
  net.schedule(0.5, "island", [&](double) { pcc->command(false); });
  net.schedule(1.5, "resynchronise", [&](double) { loops.startSynchronising(); });

  std::vector<test::DroopUnit> du(2);
  for (int k = 0; k < 2; ++k) {
    du[k].r_line_ohm = k == 0 ? l1.r1_ohm : l2.r1_ohm;
    du[k].l_line_H = k == 0 ? l1.l1_H : l2.l1_H;
    du[k].mp_Hz_per_W = 5e-4;
    du[k].nq_V_per_var = 2.2e-3;
    du[k].p_set_W = 800.0;
  }
  const double v = 110.0, pp3 = ld.p_W / 3.0, qp3 = ld.q_var / 3.0, s2 = pp3 * pp3 + qp3 * qp3;
  const test::DroopSolution a =
      test::solveDroop(du, {v * v * pp3 / s2, v * v * qp3 / s2 / (2.0 * kPi * 50.0), true});

  double f_min = 1e9, f_max = -1e9, u_min = 1e9, u_max = -1e9, p_before[2] = {0, 0};
  double t_reclose = -1.0, angle_at_reclose = 0.0;
  test::WindowMean f_ss{1.4, 1.5}, p_ss[2]{{1.4, 1.5}, {1.4, 1.5}};
  const std::int64_t every = loops.rate().every;
  rig.runUntil(4.5, [&](double t) {
    const double u = rig.busRms("load");
    if (t < 0.5) {
      for (int k = 0; k < 2; ++k) p_before[k] = *loops.signal(k, OuterSignal::kP);
    } else if (t < 1.5) {
      const double f = *loops.signal(0, OuterSignal::kF);
      f_min = std::min(f_min, f);
      f_max = std::max(f_max, f);
      u_min = std::min(u_min, u);
      u_max = std::max(u_max, u);
    }
    if (rig.solver().clock().step % every == 1) {
      f_ss.take(t, *loops.signal(0, OuterSignal::kF));
      for (int k = 0; k < 2; ++k) p_ss[k].take(t, *loops.signal(k, OuterSignal::kP));
    }
    if (t > 1.5 && t_reclose < 0.0 && loops.lastCloseTime() > 1.5) {
      t_reclose = t;
      angle_at_reclose = wrapToPi(busAngle(rig.solver(), net.bus("grid").nodes) -
                                  busAngle(rig.solver(), net.bus("load").nodes));
    }
  });
  std::printf(
      "[ measured ] %s: connected P %.1f %.1f W; island f in [%.4f, %.4f] Hz (analytic "
      "%.4f), U in [%.2f, %.2f] V; steady f %.5f Hz, P %.2f %.2f W (analytic %.2f %.2f); "
      "reclosed %.3f s after resync start at %.2f deg\n",
      test::toString(GetParam()), p_before[0], p_before[1], f_min, f_max, a.f_Hz, u_min, u_max,
      f_ss.mean(), p_ss[0].mean(), p_ss[1].mean(), a.p_W[0], a.p_W[1], t_reclose - 1.5,
      angle_at_reclose * 180.0 / kPi);
  EXPECT_NEAR(p_before[0], 800.0, 5.0);
  EXPECT_NEAR(p_before[1], 800.0, 5.0);
  EXPECT_GE(f_min, a.f_Hz - 0.05);
  EXPECT_LE(f_max, 50.05);
  EXPECT_GE(u_min, 0.9 * 110.0);
  EXPECT_LE(u_max, 1.1 * 110.0);
  EXPECT_NEAR(f_ss.mean(), a.f_Hz, 1e-3);
  for (int k = 0; k < 2; ++k) EXPECT_NEAR(p_ss[k].mean(), a.p_W[k], 0.002 * kSn);
  ASSERT_GT(t_reclose, 0.0);
  EXPECT_LT(t_reclose - 1.5, 3.0);
  EXPECT_LT(std::abs(angle_at_reclose), 5.0 * kPi / 180.0);
  EXPECT_TRUE(pcc->poles[0]->closed());
}

const auto kNetworkTargets = ::testing::Values(TargetKind::kIdealSource, TargetKind::kBankAveraged);
INSTANTIATE_TEST_SUITE_P(Targets, VsmOnNetwork, kNetworkTargets, kindName);
INSTANTIATE_TEST_SUITE_P(Targets, PllPresync, kNetworkTargets, kindName);
INSTANTIATE_TEST_SUITE_P(Targets, Islanding, kNetworkTargets, kindName);

}  // namespace
}  // namespace mg::sync
