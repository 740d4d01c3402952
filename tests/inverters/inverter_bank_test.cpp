// The bank as a network element: one phase against an exact zero-order-hold simulation, the
// fidelities against each other, the dc link, current limiting, thread-count independence and
// the absence of allocation in the step loop.
#include "inverters/inverter_bank.h"

#include <bit>
#include <cmath>
#include <complex>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <unsupported/Eigen/MatrixFunctions>

#include "core/error.h"
#include "network/passive_bank.h"
#include "tests/inverters/rig.h"
#include "tests/support/alloc_counter.h"

namespace mg::inv {
namespace {

using test::Rig;
using test::RigOptions;
using test::Trace;

constexpr double kPi = std::numbers::pi;

// Exact ZOH of one phase: L_f di_f/dt = E - R_lf i_f - u, C_f du/dt = i_f - u/R - i_L,
// L di_L/dt = u (the parallel R-L load of the rig), x = (i_f, u, i_L), E held over each step.
struct ZohPhase {
  Eigen::Matrix3d phi;
  Eigen::Vector3d gamma;
  ZohPhase(double l_f, double r_lf, double c_f, double r_load, double l_load, double dt) {
    Eigen::Matrix4d aug = Eigen::Matrix4d::Zero();
    aug(0, 0) = -r_lf / l_f;
    aug(0, 1) = -1.0 / l_f;
    aug(0, 3) = 1.0 / l_f;  // input E
    aug(1, 0) = 1.0 / c_f;
    aug(1, 1) = -1.0 / (r_load * c_f);
    aug(1, 2) = -1.0 / c_f;
    aug(2, 1) = 1.0 / l_load;
    const Eigen::Matrix4d e = (aug * dt).exp();
    phi = e.topLeftCorner<3, 3>();
    gamma = e.topRightCorner<3, 1>();
  }
};

struct ZohRun {
  std::vector<double> emf, u_engine, i_engine;
};

// Runs the engine with one switching SMC inverter for t_end and records phase a.
ZohRun runEngine(double t_end_s, double dt_s) {
  InverterParams p;
  p.controller = ControllerKind::kSmc;
  p.filter.r_lf_ohm = 0.02;
  RigOptions o;
  o.dt_s = dt_s;
  Rig rig({p}, o);
  ZohRun r;
  rig.runUntil(t_end_s, [&](double) {
    r.emf.push_back(*rig.sig(Signal::kEmf, 0));
    r.u_engine.push_back(*rig.sig(Signal::kUo, 0));
    r.i_engine.push_back(*rig.sig(Signal::kIf, 0));
  });
  return r;
}

double zohWorstVoltageError(const ZohRun& r, double dt_s, int shift_steps, std::size_t from) {
  const double v = 110.0, w = 2 * kPi * 50.0;
  const ZohPhase z(0.3e-3, 0.02, 330e-6, v * v / 1600.0, v * v / (800.0 * w), dt_s);
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  double worst = 0.0;
  for (std::size_t n = 0; n < r.emf.size(); ++n) {
    const std::size_t m = n >= static_cast<std::size_t>(shift_steps) ? n - shift_steps : 0;
    const double e = n >= static_cast<std::size_t>(shift_steps) ? r.emf[m] : 0.0;
    x = z.phi * x + z.gamma * e;
    if (n >= from) worst = std::max(worst, std::abs(x[1] - r.u_engine[n]));
  }
  return worst;
}

// The engine's trapezoidal companions under the recorded switching sequence against the exact
// ZOH solution of the same plant: the difference is the trapezoidal rule's (w dt)^2/12 phase
// error on the switching ripple, far below what a bridge emf shifted by one step gives. An
// off-by-half-step source (E applied over the wrong interval) would show up as the latter.
TEST(InverterBank, OnePhaseMatchesExactZeroOrderHold) {
  const double dt = 1e-6;
  const ZohRun r = runEngine(0.02, dt);
  const std::size_t from = 1000;  // after the first ms (the start is two BE half steps)
  const double err = zohWorstVoltageError(r, dt, 0, from);
  const double err_shifted = zohWorstVoltageError(r, dt, 1, from);
  // Ripple at the ~20 kHz switching rate: trapezoidal phase error (w dt)^2/12 ~ 1.3e-3 relative
  // on a few volts of ripple, accumulated over the LC's memory: a few mV.
  EXPECT_LT(err, 5e-3) << "engine vs exact ZOH, max |du_o| [V]";
  EXPECT_GT(err_shifted, 10.0 * err) << "a one-step shifted source must be detectable";
  RecordProperty("zoh_max_error_V", std::to_string(err));
  RecordProperty("zoh_shifted_max_error_V", std::to_string(err_shifted));
  std::printf("ZOH: max |u_engine - u_exact| = %.3g V, with the emf shifted one step %.3g V\n", err,
              err_shifted);
}

// Fundamental of u_o,a over [t0, t1) for a given fidelity.
std::complex<double> fundamental(Fidelity f, ControllerKind c, double dt_s, double t_di_s) {
  InverterParams p;
  p.fidelity = f;
  p.controller = c;
  p.sampling.t_di_s = t_di_s;
  RigOptions o;
  o.dt_s = dt_s;
  Rig rig({p}, o);
  Trace u(0.06, 0.1);
  rig.runUntil(0.1, [&](double t) { u.take(t, *rig.sig(Signal::kUo, 0)); });
  return u.phasor(50.0);
}

// The averaged model (dt 1 us and 20 us) tracks the switching model's fundamental: amplitude
// within 0.2 % and phase within 0.1 deg for SSMC, whose switching asymmetry is compensated, and
// for the PWM baselines. (For plain SMC the switching model's fundamental is short by its
// line-frequency error, about 2 %, which an averaged model cannot show.)
TEST(InverterBank, AveragedTracksSwitchingFundamental) {
  for (ControllerKind c : {ControllerKind::kSsmc, ControllerKind::kCm, ControllerKind::kPi}) {
    const auto sw = fundamental(Fidelity::kSwitching, c, 1e-6, 10e-6);
    for (double dt : {1e-6, 20e-6}) {
      const auto av = fundamental(Fidelity::kAveraged, c, dt, dt == 1e-6 ? 10e-6 : 20e-6);
      const double amp = std::abs(av) / std::abs(sw) - 1.0;
      const double ang = std::arg(av / sw) * 180.0 / kPi;
      EXPECT_LT(std::abs(amp), 2e-3) << toString(c) << " dt " << dt;
      EXPECT_LT(std::abs(ang), 0.1) << toString(c) << " dt " << dt;
      std::printf("%s averaged (dt %g) vs switching: amplitude %+.4f %%, phase %+.4f deg\n",
                  toString(c), dt, 100 * amp, ang);
    }
  }
}

// The ideal fidelity imposes the reference at the terminal (the perfect inner loop): the only
// difference is the drop across kIdealSourceR_ohm, i R = 21 A * 1e-4 ohm = 2 mV.
TEST(InverterBank, IdealImposesTheReference) {
  InverterParams p;
  p.fidelity = Fidelity::kIdeal;
  Rig rig({p});
  double worst = 0.0;
  rig.runUntil(0.04, [&](double t) {
    if (t < 0.001) return;
    const Eigen::Vector3d ud = evaluate(makeReference(110.0, 50.0, 0.0), t).u_V;
    for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(*rig.sig(Signal::kUo, k) - ud[k]));
  });
  EXPECT_LT(worst, 0.01);
}

// The exact solution of the ideal inverter's circuit, per phase: u_d behind kIdealSourceR_ohm
// into node u, C_f and a resistance r_load from u to ground, and a second resistance r_step
// (through the breaker's r_closed) switched in at a step. Every element is algebraic but C_f,
// whose mode (R_s || r_load) C_f is about 33 ns, so 1 us after any discontinuity (exp(-30)) the
// exact solution is the sinusoidal steady state of the circuit as it then is:
//     U = (U_d / R_s) / (1 / R_s + G + j w C_f),   I_f = (U_d - U) / R_s.
double exactIf(double amplitude_V, double phase_rad, double g_load_S, double t_s, int j) {
  const double w = 2.0 * kPi * 50.0, c_f = 330e-6, r_s = kIdealSourceR_ohm;
  const std::complex<double> ud = std::polar(amplitude_V, phase_rad - 2.0 * kPi / 3.0 * j);
  const std::complex<double> u = (ud / r_s) / std::complex<double>(1.0 / r_s + g_load_S, w * c_f);
  return std::imag((ud - u) / r_s * std::polar(1.0, w * t_s));
}

struct IdealRun {
  double worst_A = 0.0;  // max |i_f - exact| over all phases and samples compared
  double peak_A = 0.0;   // max |exact i_f|
  bool diverged = false;
};

// One ideal inverter on a resistive load at dt; at t_step a second equal load is switched in
// (a topology change: a damping restart), at t_jump the reference steps to 50 % and +90 deg (a
// discontinuity of u_d without a restart). i_f compared with exactIf from the first step on,
// except for the step that holds each discontinuity, until t_end.
IdealRun idealAgainstExact(double dt, double t_step, double t_jump, double t_end) {
  InverterParams p;
  p.fidelity = Fidelity::kIdeal;
  RigOptions o;
  o.dt_s = dt;
  o.load_q_var = 0.0;  // resistive: no slow state, the steady state holds after 1 us
  Rig rig({p}, o);
  const double v_ll = o.v_ll_rms_V, r_load = v_ll * v_ll / o.load_p_W;
  rig.net->addBus("bus2");
  net::LoadParams lp;
  lp.p_W = o.load_p_W;
  lp.v_ll_rms_V = v_ll;
  rig.net->addLoad("step", "bus2", lp);
  const net::SwitchParams sp{1e-4, 1e8, false, false};
  net::SwitchGroup* brk = rig.net->addBreaker("brk", "bus1", "bus2", sp);
  rig.net->schedule(t_step, "load step", [brk](double) { brk->command(true); });
  InverterBank* bank = rig.bank;
  rig.net->schedule(t_jump, "jump",
                    [bank](double t) { bank->setReference(0, 55.0, kPi / 2.0, 50.0, t); });
  IdealRun out;
  const double a = 110.0 * std::sqrt(2.0), g_open = 1.0 / (sp.r_open_ohm + r_load),
               g_closed = 1.0 / (sp.r_closed_ohm + r_load);
  try {
    rig.runUntil(t_end, [&](double t) {
      const bool after_step = t > t_step + 0.5 * dt, after_jump = t > t_jump + 0.5 * dt;
      const double g = 1.0 / r_load + (after_step ? g_closed : g_open);
      for (int j = 0; j < 3; ++j) {
        const double exact =
            after_jump ? exactIf(0.5 * a, kPi / 2.0, g, t, j) : exactIf(a, 0.0, g, t, j);
        out.peak_A = std::max(out.peak_A, std::abs(exact));
        const double err = std::abs(*rig.sig(Signal::kIf, j) - exact);
        out.worst_A = std::max(out.worst_A, err);
      }
    });
  } catch (const DivergenceError&) {
    out.diverged = true;
  }
  return out;
}

// fidelity IDEAL against the exact solution of its circuit (exactIf), at every step: after the
// energisation from zero, after a load step (a damping restart: its two backward-Euler half
// steps take u_d at each half step's end) and after a phase jump of the reference. C_f is
// integrated exactly (InverterBank::idealCapacitor); the error left is the drop R_s i_o
// neglected in the voltage that charges C_f, w C_f R_s |i_o| = 4.3e-4 A at the 41 A after the
// load step (1e-5 of i_f, measured 4.26e-4 A at both steps), and rounding (y_f = 1e4 S:
// ~1e-9 A); 1e-3 A holds it with a margin of two. Through the trapezoidal companion the 33 ns
// mode rang for hundreds of steps after each discontinuity: amperes at dt 10 us, and at dt 1 us
// the energisation alone reached 699 A at 16 us (a false divergence in a case).
TEST(InverterBank, IdealMatchesTheExactCircuitAcrossDiscontinuities) {
  for (const double dt : {10e-6, 1e-6}) {
    const IdealRun r = idealAgainstExact(dt, 0.0101, 0.0152, 0.02);
    EXPECT_FALSE(r.diverged) << "dt " << dt;
    EXPECT_LT(r.worst_A, 1e-3) << "dt " << dt << ": max |i_f - exact| [A], exact peak " << r.peak_A;
    std::printf("ideal dt %g: max |i_f - exact| = %.3g A (exact peak %.1f A)\n", dt, r.worst_A,
                r.peak_A);
  }
}

// The cascaded dq PI at averaged fidelity runs every t_di (there is no carrier to latch to), so
// its discrete integral gains ki Ts must use Ts = t_di: computed from half a carrier period
// (20 us at the default 25 kHz with regular sampling on) they were 2x too large at t_di 10 us and
// 10x at 2 us. So at averaged fidelity regular_sampled must change nothing, bit for bit (it
// did: the loops ran every t_di with gains for 20 us). And with Ts = t_di the integrators remove
// the steady-state error in dq: the fundamental of u_o is the reference (110 V rms, phase 0) to
// 0.1 % and 0.1 deg (measured 0.005 % and 0.0000 deg: the averaged loop has no ripple).
TEST(InverterBank, AveragedPiGainsUseTheDecisionInterval) {
  for (const double t_di : {2e-6, 10e-6}) {
    std::vector<double> trace[2];
    std::complex<double> ph;
    for (const bool regular : {true, false}) {
      InverterParams p;
      p.fidelity = Fidelity::kAveraged;
      p.controller = ControllerKind::kPi;
      p.sampling.t_di_s = t_di;
      p.pwm.regular_sampled = regular;
      RigOptions o;
      o.dt_s = t_di;
      Rig rig({p}, o);
      Trace u(0.06, 0.1);
      rig.runUntil(0.1, [&](double t) {
        u.take(t, *rig.sig(Signal::kUo, 0));
        trace[regular ? 0 : 1].push_back(*rig.sig(Signal::kUo, 0));
      });
      if (regular) ph = u.phasor(50.0) * std::polar(1.0, kPi / 2.0);  // sin(w t): at -90 deg
    }
    EXPECT_TRUE(trace[0] == trace[1])
        << "t_di " << t_di << ": regular_sampled moved the averaged PI";
    const double amp = std::abs(ph) / (110.0 * std::sqrt(2.0)) - 1.0;
    EXPECT_LT(std::abs(amp), 1e-3) << "t_di " << t_di;
    EXPECT_LT(std::abs(std::arg(ph)) * 180.0 / kPi, 0.1) << "t_di " << t_di;
    std::printf("averaged PI t_di %g: |u| %+.4f %%, phase %+.4f deg\n", t_di, 100 * amp,
                std::arg(ph) * 180.0 / kPi);
  }
}

// The convention at an event instant (network/solver.h): an event at t_e acts on the network
// from t_e on, and a controller sample due at t_e reads the solution at t_e, the state just
// before the breaker operated (the sample precedes the switching in the step, as an ADC sample
// taken at the instant of the event precedes its effect). So the sample at t_e sees i_o
// without the load switched in, and the next sample (t_e + t_di) the first post-event solution.
// Pinned through the recorded s of the DM controller, which is the formula
//     s = (i_f - i_o) / C_f - du_d/dt + lambda (u_o - u_d)
// of the sampled values: at t_e it equals that of the solution at t_e to rounding.
TEST(InverterBank, SampleAtAnEventInstantReadsThePreEventSolution) {
  InverterParams p;
  p.fidelity = Fidelity::kAveraged;
  p.controller = ControllerKind::kDm;
  p.sampling.t_di_s = 10e-6;
  RigOptions o;
  o.dt_s = 1e-6;
  Rig rig({p}, o);
  rig.net->addBus("bus2");
  net::LoadParams lp;
  lp.p_W = 4800.0;
  lp.v_ll_rms_V = o.v_ll_rms_V;
  rig.net->addLoad("step", "bus2", lp);
  net::SwitchGroup* brk =
      rig.net->addBreaker("brk", "bus1", "bus2", net::SwitchParams{1e-4, 1e8, false, false});
  const double t_e = 0.015;  // a sample instant (15000 steps, t_di / dt = 10) at u_a's peak
  rig.net->schedule(t_e, "load step", [brk](double) { brk->command(true); });
  double i_f = 0, i_o = 0, u_o = 0, s_event = 0, i_o_after = 0, s_next = 0;
  rig.runUntil(t_e + 3 * p.sampling.t_di_s, [&](double t) {
    if (std::abs(t - t_e) < 0.5 * o.dt_s) {  // the solution at t_e: before the breaker closes
      i_f = *rig.sig(Signal::kIf, 0);
      i_o = *rig.sig(Signal::kIo, 0);
      u_o = *rig.sig(Signal::kUo, 0);
    }
    if (std::abs(t - t_e - o.dt_s) < 0.5 * o.dt_s) {
      s_event = *rig.sig(Signal::kS, 0);  // written by the sample at t_e
      i_o_after = *rig.sig(Signal::kIo, 0);
    }
    if (std::abs(t - t_e - p.sampling.t_di_s - o.dt_s) < 0.5 * o.dt_s)
      s_next = *rig.sig(Signal::kS, 0);
  });
  const double w = 2.0 * kPi * 50.0, a = 110.0 * std::sqrt(2.0);
  const double u_d = a * std::sin(w * t_e), du_d = a * w * std::cos(w * t_e);
  const double s_pre = (i_f - i_o) / p.filter.c_f_F - du_d + p.smc.lambda_per_s * (u_o - u_d);
  // s ~ 1e5 V/s; the terms are ~ 1e6 V/s, so rounding is ~1e-9 V/s: 1e-6 V/s relative to them
  EXPECT_NEAR(s_event, s_pre, 1e-6 * (std::abs(i_f / p.filter.c_f_F) + std::abs(du_d)));
  // The load step is visible in i_o right after the event (one more 7.56 ohm: 20.5 A at the
  // peak), and in the next sample's s, which differs from s_pre by about (delta i_o) / C_f.
  EXPECT_GT(std::abs(i_o_after - i_o), 15.0);
  EXPECT_GT(std::abs(s_next - s_pre), 1e3);
}

// DM: reference / nominal v_dc, so the output amplitude follows v_dc (the dc coupling of the
// paper's ref. [4]); CM divides by the measured v_dc and removes it. v_dc 290 -> 400 V: DM's
// fundamental rises by 400/290 (within 1 %), CM's stays within 0.5 %.
TEST(InverterBank, DirectModulationFollowsVdcCompensatedDoesNot) {
  for (ControllerKind c : {ControllerKind::kDm, ControllerKind::kCm}) {
    InverterParams p;
    p.controller = c;
    Rig rig({p});
    rig.net->schedule(0.1, "vdc", [&](double) { rig.bank->setDcVoltage(0, 400.0); });
    Trace before(0.06, 0.1), after(0.16, 0.2);
    rig.runUntil(0.2, [&](double t) {
      before.take(t, *rig.sig(Signal::kUo, 0));
      after.take(t, *rig.sig(Signal::kUo, 0));
    });
    const double ratio = std::abs(after.phasor(50)) / std::abs(before.phasor(50));
    std::printf("%s: U1 %.2f V at 290 V, %.2f V at 400 V (ratio %.4f)\n", toString(c),
                std::abs(before.phasor(50)), std::abs(after.phasor(50)), ratio);
    if (c == ControllerKind::kDm) {
      EXPECT_NEAR(ratio, 400.0 / 290.0, 0.01 * 400.0 / 290.0);
    } else {
      EXPECT_NEAR(ratio, 1.0, 0.005);
    }
  }
}

// The PI baseline removes the steady-state fundamental error (integral action in dq): the 50 Hz
// component of e is below 0.1 V, and regular sampling keeps the PWM ripple out of the loops
// (|e| below 1 V; sampled every t_di instead, the current ripple makes it 6 to 11 V).
TEST(InverterBank, PiBaselineTracksFundamental) {
  InverterParams p;
  p.controller = ControllerKind::kPi;
  Rig rig({p});
  Trace e(0.1, 0.2);
  rig.runUntil(0.2, [&](double t) { e.take(t, *rig.sig(Signal::kE, 0)); });
  EXPECT_LT(std::abs(e.phasor(50)), 0.1);
  EXPECT_LT(e.maxAbs(), 1.0);
}

// Bolted three-phase-to-ground fault at the terminal bus for 50 ms: the filter-current peak
// stays at or below i_peak (to 0.5 %: the one-step prediction ignores u_o moving within a step),
// and after clearing the voltage loop takes over again (|e| < 8 V within 20 ms of the clearing
// command; the fault poles open at their current zeros).
TEST(InverterBank, CurrentLimitHoldsDuringBoltedFault) {
  for (ControllerKind c :
       {ControllerKind::kSsmc, ControllerKind::kSmc, ControllerKind::kCm, ControllerKind::kPi}) {
    for (Fidelity f : {Fidelity::kSwitching, Fidelity::kAveraged}) {
      InverterParams p;
      p.controller = c;
      p.fidelity = f;
      p.current_limit.i_peak_A = 60.0;
      Rig rig({p});
      net::FaultParams fp;
      fp.kind = net::FaultParams::Kind::kThreePhaseGround;
      fp.phases = "abc";
      fp.r_fault_ohm = 1e-3;
      auto* fault = rig.net->addFault("f1", "bus1", fp);
      rig.net->schedule(0.06, "fault", [fault](double) { fault->command(true); });
      rig.net->schedule(0.11, "clear", [fault](double) { fault->command(false); });
      double i_peak = 0.0, i_fault = 0.0, e_after = 0.0;
      Trace e_a(0.14, 0.16);
      rig.runUntil(0.16, [&](double t) {
        e_a.take(t, *rig.sig(Signal::kE, 0));
        for (int k = 0; k < 3; ++k) {
          i_peak = std::max(i_peak, std::abs(*rig.sig(Signal::kIf, k)));
          if (t > 0.07 && t < 0.11) i_fault = std::max(i_fault, std::abs(*rig.sig(Signal::kIf, k)));
          if (t > 0.13) e_after = std::max(e_after, std::abs(*rig.sig(Signal::kE, k)));
        }
      });
      SCOPED_TRACE(std::string(toString(c)) + " " + toString(f));
      EXPECT_LE(i_peak, 60.0 * 1.005);
      EXPECT_GT(i_fault, 55.0);  // the limit, not the load, sets the fault current
      EXPECT_LT(e_after, 8.0);
      // Back to each controller's own steady line-frequency error (SMC 2.9 V, CM 2.5 V).
      const bool biased = c == ControllerKind::kSmc || c == ControllerKind::kCm;
      EXPECT_LT(std::abs(e_a.phasor(50.0)), biased ? 3.5 : 0.5);
    }
  }
}

// The limiter's counters (inverter_bank.h): nothing in 0.04-0.06 s (the load's peak current is
// far below 60 A), then limiting through the bolted fault, the leg switching at the network step
// under it (its transitions alone above the controller's 1/(2 t_di) = 50 kHz), and one controller
// sample every t_di / dt = 10 steps from step 0 (exact).
TEST(InverterBank, LimiterCountersSplitTheTransitionsByCause) {
  InverterParams p;
  p.current_limit.i_peak_A = 60.0;
  Rig rig({p});
  net::FaultParams fp;
  fp.kind = net::FaultParams::Kind::kThreePhaseGround;
  fp.phases = "abc";
  fp.r_fault_ohm = 1e-3;
  auto* fault = rig.net->addFault("f1", "bus1", fp);
  rig.net->schedule(0.06, "fault", [fault](double) { fault->command(true); });
  rig.runUntil(0.04);  // the start-up from zero state is limited; 0.04-0.06 s is not
  const std::int64_t limited_at = rig.bank->limitedSteps(0);
  std::array<std::int64_t, 3> limiter_at{};
  for (int k = 0; k < 3; ++k) limiter_at[k] = rig.bank->limiterTransitions(0, k);
  rig.runUntil(0.06);
  EXPECT_EQ(rig.bank->limitedSteps(0), limited_at);
  std::array<std::int64_t, 3> before{}, limiter_before{};
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(rig.bank->limiterTransitions(0, k), limiter_at[k]);
    before[k] = rig.bank->transitions(0, k);
    limiter_before[k] = rig.bank->limiterTransitions(0, k);
  }
  EXPECT_EQ(rig.bank->samplesTaken(0), 6000);
  rig.runUntil(0.1);
  EXPECT_GT(rig.bank->limitedSteps(0) - limited_at, 30000);  // of the 40000 steps of the fault
  for (int k = 0; k < 3; ++k) {
    const std::int64_t all = rig.bank->transitions(0, k) - before[k];
    const std::int64_t by_limiter = rig.bank->limiterTransitions(0, k) - limiter_before[k];
    EXPECT_LE(by_limiter, all);
    EXPECT_GT(static_cast<double>(by_limiter) / 2.0 / 0.04, 50e3);
  }
  EXPECT_EQ(rig.bank->samplesTaken(0), 10000);
}

// DC capacitor link: the bridge's dc current sum_k b_k i_f,k carries the ac power, so the source
// behind r_source delivers, on average over whole cycles, what the load takes (the bridge is
// lossless, ESR 0; the capacitor's and filter's energies are periodic): 1 % tolerance for the
// trapezoidal products of the ripple.
TEST(InverterBank, DcCapacitorCarriesTheBridgePower) {
  InverterParams p;
  p.controller = ControllerKind::kSsmc;
  p.dc.kind = DcLinkKind::kCapacitor;
  p.dc.v_dc_V = 300.0;
  p.dc.c_dc_F = 2e-3;
  p.dc.r_source_ohm = 0.5;
  Rig rig({p});
  double p_src = 0, p_ac = 0, vdc = 0;
  int n = 0;
  rig.runUntil(0.2, [&](double t) {
    if (t < 0.1) return;
    const double v = *rig.sig(Signal::kVdc);
    p_src += v * (300.0 - v) / 0.5;
    p_ac += *rig.sig(Signal::kP);
    vdc += v;
    ++n;
  });
  p_src /= n;
  p_ac /= n;
  vdc /= n;
  std::printf("dc link: mean v_dc %.2f V, source power into the link %.1f W, ac power %.1f W\n",
              vdc, p_src, p_ac);
  EXPECT_NEAR(p_src, p_ac, 0.01 * p_ac);
  EXPECT_LT(vdc, 300.0 - 0.5 * 4000.0 / 300.0);  // the link sags by about r_source P / v_dc
  EXPECT_GT(vdc, 300.0 - 0.5 * 6000.0 / 300.0);
}

// Results do not depend on the thread count (each inverter writes only its own record; the rhs
// scatter is serial): 10 inverters of every kind on one bus with the loops forced parallel, 1, 2
// and 3 solver threads, bit for bit.
std::vector<InverterParams> mixedInverters(int n) {
  std::vector<InverterParams> ps;
  for (int k = 0; k < n; ++k) {
    InverterParams p;
    p.name = "inv" + std::to_string(k);
    p.controller = static_cast<ControllerKind>(k % 5);
    // Odd ones behind a coupling impedance, even ones straight on the shared bus node.
    p.filter.l_coupling_H = k % 2 ? 1e-3 + 1e-5 * k : 0.0;
    p.filter.r_coupling_ohm = k % 2 ? 0.05 : 0.0;
    p.fidelity = k % 3 == 2 ? Fidelity::kAveraged : Fidelity::kSwitching;
    p.sampling.t_di_s = k % 4 == 1 ? 2e-6 : 10e-6;
    p.reference.phase_rad = 1e-3 * k;
    ps.push_back(p);
  }
  return ps;
}

// fused: through Solver::runSteps (update(n) and beginStep(n + 1) in one phase) on `backend`.
std::vector<double> runMixed(int n, int threads, bool eliminate, double t_end_s,
                             std::int64_t* allocations = nullptr, bool fused = false,
                             net::ExecutorBackend backend = net::ExecutorBackend::kPool) {
  const auto ps = mixedInverters(n);
  RigOptions o;
  o.load_p_W = 4800.0 * ps.size() / 4;
  o.load_q_var = 2400.0 * ps.size() / 4;
  o.threads = threads;
  o.local_elimination = eliminate;
  o.backend = backend;
  Rig rig(ps, o);
  rig.bank->setParallelThreshold(1);
  auto run = [&](double t) {
    if (!fused) return rig.runUntil(t);
    rig.runUntil(0.0);  // builds the solver
    rig.solver->runSteps(rig.solver->clock().stepsIn(t));
  };
  run(0.5 * t_end_s);
  const std::int64_t before = test::allocationCount();
  run(t_end_s);
  if (allocations) *allocations = test::allocationCount() - before;
  std::vector<double> out;
  for (int k = 0; k < rig.bank->size(); ++k)
    for (int j = 0; j < 3; ++j) {
      out.push_back(*rig.sig(Signal::kUo, j, k));
      out.push_back(*rig.sig(Signal::kIf, j, k));
      out.push_back(*rig.sig(Signal::kS, j, k));
      out.push_back(*rig.sig(Signal::kIo, j, k));
    }
  out.push_back(rig.solver->voltage(rig.net->bus("bus1").nodes[0]));
  return out;
}

TEST(InverterBank, BitIdenticalForOneTwoAndThreeThreads) {
  const auto one = runMixed(10, 1, true, 0.002);
  std::vector<net::ExecutorBackend> backends{net::ExecutorBackend::kPool};
  if (net::Executor::openMpAvailable()) backends.push_back(net::ExecutorBackend::kOpenMp);
  for (net::ExecutorBackend backend : backends) {
    for (int threads : {1, 2, 3}) {
      for (bool fused : {false, true}) {
        if (threads == 1 && !fused && backend == net::ExecutorBackend::kPool) continue;
        const auto other = runMixed(10, threads, true, 0.002, nullptr, fused, backend);
        ASSERT_EQ(one.size(), other.size());
        for (std::size_t k = 0; k < one.size(); ++k)
          ASSERT_EQ(one[k], other[k]) << threads << " " << fused << " " << k;
      }
    }
  }
}

// The same on 300 inverters (each thread's chunk holds every kind), and the parallel step loop
// does not allocate either.
TEST(InverterBank, BitIdenticalOn300InvertersAndNoAllocationInParallel) {
  std::int64_t allocs = -1;
  const auto one = runMixed(300, 1, true, 0.0004);
  for (int threads : {2, 3}) {
    const auto other = runMixed(300, threads, true, 0.0004, &allocs);
    EXPECT_EQ(allocs, 0) << threads;
    std::int64_t fused_allocs = -1;
    EXPECT_EQ(runMixed(300, threads, true, 0.0004, &fused_allocs, true), one) << threads;
    EXPECT_EQ(fused_allocs, 0) << threads;
    ASSERT_EQ(one.size(), other.size());
    for (std::size_t k = 0; k < one.size(); ++k) ASSERT_EQ(one[k], other[k]) << threads << " " << k;
  }
}

// The rhs by node: a node's terms are summed by the thread whose chunk holds all its inverters,
// and in stampRhs when its inverters straddle two chunks. A feeder of 5 buses in a chain with 7
// inverters of every kind per bus (35: with 2 and 3 threads the chunk boundaries fall inside
// buses), loops forced parallel, the first step's damping half steps (history recomputed in
// stampRhs) included: every bus voltage and inverter signal bit for bit the same for 1, 2 and 3
// threads.
// A stop every `every` steps: the steps at a stop are not fused (beginStep whole, then a
// plain update), the others are.
struct EveryStep : net::StepHook {
  explicit EveryStep(std::int64_t every) : every(every) {}
  std::int64_t nextStop(std::int64_t n) override { return (n + every - 1) / every * every; }
  bool at(std::int64_t) override { return true; }
  std::int64_t every;
};

// The feeder of 35 mixed inverters on 5 buses stepped to 0.5 ms: step() after step(), or
// (fused) Solver::runSteps with a stop every 7 steps; lead >= 0: the fused phase's chunk 0
// lighter by that many inverters instead of the solver's choice.
std::vector<double> runFeeder(int threads,
                              const std::function<void(InverterBank&, net::Solver&)>& after = {},
                              bool fused = false, int lead = -1) {
  const double dt = 1e-6;
  net::Network net(dt);
  auto bank = std::make_unique<InverterBank>(net, dt);
  const net::LineParams seg{0.0038, 0.0075e-3, 0.015, 0.03e-3, 0.009e-6, 0.006e-6};
  auto ps = mixedInverters(35);
  for (int b = 0; b < 5; ++b) {
    const std::string bus = "b" + std::to_string(b);
    net.addBus(bus);
    if (b > 0) net.addLine("l" + std::to_string(b), "b" + std::to_string(b - 1), bus, seg);
    net::LoadParams lp;
    lp.p_W = 4800.0 * 7 / 4;
    lp.q_var = 2400.0 * 7 / 4;
    lp.v_ll_rms_V = 110.0 * std::sqrt(3.0);
    net.addLoad("ld" + std::to_string(b), bus, lp);
  }
  for (int k = 0; k < 35; ++k) {
    ps[k].bus = "b" + std::to_string(k / 7);
    bank->add(ps[k]);
  }
  bank->setParallelThreshold(1);
  InverterBank* bk = bank.get();
  net.add(std::move(bank));
  net::SolverOptions o;
  o.threads = threads;
  o.adaptive_threads = false;
  net::Solver solver(net, o);
  if (lead >= 0) bk->setLeadChunkWork(lead * InverterBank::kInverterWorkNs);
  if (fused) {
    EveryStep stops(7);
    solver.runSteps(solver.clock().stepsIn(0.0005), &stops);
    EXPECT_GT(solver.fusedSteps(), 300);
  } else {
    solver.runUntil(0.0005);
  }
  if (after) after(*bk, solver);
  std::vector<double> out;
  for (int b = 0; b < 5; ++b)
    for (int j = 0; j < 3; ++j)
      out.push_back(solver.voltage(net.bus("b" + std::to_string(b)).nodes[j]));
  for (int k = 0; k < 35; ++k)
    for (int j = 0; j < 3; ++j) {
      out.push_back(*bk->signal(k, Signal::kUo, j));
      out.push_back(*bk->signal(k, Signal::kIf, j));
    }
  return out;
}

TEST(InverterBank, RhsByNodeBitIdenticalWithBusesAcrossChunkBoundaries) {
  const auto one = runFeeder(1);
  double peak = 0.0;
  for (double x : one) peak = std::max(peak, std::abs(x));
  EXPECT_GT(peak, 50.0);  // energised: the comparison is not between zeros
  for (int threads : {2, 3}) {
    const auto other = runFeeder(threads);
    ASSERT_EQ(one.size(), other.size());
    for (std::size_t k = 0; k < one.size(); ++k) ASSERT_EQ(one[k], other[k]) << threads << " " << k;
  }
}

// The fused phase's partition gives chunk 0 fewer inverters (it also updates the passive bank:
// setLeadChunkWork), the unfused beginStep equal chunks, and the update follows the beginStep
// before it; any mix of them gives the bits of one thread, fused or not.
// Lighter by 8 (of 35, seven per bus), the fused phase's chunk boundaries (13 on two threads; 6
// and 20 on three) cut other buses than the equal ones (17; 11 and 23): a bus node summed by
// the wrong partition's owner would read a stale sum.
TEST(InverterBank, FusedRunsWithTheLeadChunkLighterBitIdenticalToOneThread) {
  const auto one = runFeeder(1);
  for (int threads : {1, 2, 3}) {
    for (int lead : {-1, 0, 8}) {
      const auto other = runFeeder(threads, {}, true, lead);
      ASSERT_EQ(one.size(), other.size());
      for (std::size_t k = 0; k < one.size(); ++k)
        ASSERT_EQ(one[k], other[k]) << threads << " threads, lead " << lead << ", value " << k;
    }
  }
}

// chunkWriting names the chunk whose updateChunk and beginStepChunk write an inverter's signals
// (the solver's phase samplers rely on it): inverter i in chunk c when chunkBegin(c) <= i <
// chunkBegin(c + 1), and running chunk c alone changes no signal it gives to another chunk.
TEST(InverterBank, ChunkWritingNamesTheChunkThatWritesASignal) {
  runFeeder(1, [](InverterBank& bank, net::Solver& solver) {
    constexpr int kChunks = 3;
    const int n = bank.size();
    std::vector<const double*> signals;
    std::vector<int> inverter;
    for (int i = 0; i < n; ++i)
      for (int s = 0; s < static_cast<int>(Signal::kCount); ++s)
        for (int j = 0; j < 3; ++j) {
          signals.push_back(bank.signal(i, static_cast<Signal>(s), j));
          inverter.push_back(i);
        }
    // The partition: chunk 0 lighter by the solver's serial work (the feeder's passive bank:
    // 4 lines and 5 loads, 42 items of PassiveBank::kItemWorkNs), the others equal (35 + 5 = 40
    // inverters' worth in three: 13 - 5, 13, 14).
    const int lighter = static_cast<int>(
        std::round(42 * net::PassiveBank::kItemWorkNs / InverterBank::kInverterWorkNs));
    EXPECT_EQ(bank.leadChunkLighter(), lighter);
    ASSERT_EQ(lighter, 5);
    EXPECT_EQ(bank.chunkBegin(0, kChunks), 0);
    EXPECT_EQ(bank.chunkBegin(1, kChunks), 8);
    EXPECT_EQ(bank.chunkBegin(2, kChunks), 21);
    EXPECT_EQ(bank.chunkBegin(3, kChunks), n);
    EXPECT_EQ(bank.chunkBegin(1, kChunks, 0), n / kChunks);  // forChunks': equal
    auto chunkOf = [&](int i) {  // chunkBegin(c) <= i < chunkBegin(c + 1)
      int c = 0;
      while (i >= bank.chunkBegin(c + 1, kChunks)) ++c;
      return c;
    };
    for (std::size_t k = 0; k < signals.size(); ++k)
      EXPECT_EQ(bank.chunkWriting(signals[k], kChunks), chunkOf(inverter[k])) << k;
    const double dt = 1e-6, t = solver.t_s();
    const net::StepContext up{t - dt, t, dt, net::Integration::kTrapezoidal, nullptr};
    const net::StepContext next{t, t + dt, dt, net::Integration::kTrapezoidal, nullptr};
    bank.prepareBeginStepChunks(next, kChunks);
    for (int c = 0; c < kChunks; ++c) {
      std::vector<double> before;
      for (const double* p : signals) before.push_back(*p);
      bank.updateChunk(up, solver.voltages(), c, kChunks);
      bank.beginStepChunk(next, solver.voltages(), c, kChunks);
      int changed = 0;
      for (std::size_t k = 0; k < signals.size(); ++k) {
        if (std::bit_cast<std::uint64_t>(*signals[k]) == std::bit_cast<std::uint64_t>(before[k]))
          continue;
        ++changed;
        EXPECT_EQ(bank.chunkWriting(signals[k], kChunks), c) << "signal " << k << " chunk " << c;
      }
      EXPECT_GT(changed, 50) << c;
    }
    const double elsewhere = 0.0;
    EXPECT_EQ(bank.chunkWriting(&elsewhere, kChunks), net::Element::kNotMine);
    EXPECT_EQ(bank.chunkWriting(solver.voltages(), kChunks), net::Element::kNotMine);
  });
}

// Local elimination of the filter nodes (Norton equivalent at the bus, u_f recovered after the
// solve) against the filter nodes kept in the network: the same solution to rounding, while the
// network loses the eliminated inverters' three nodes each.
TEST(InverterBank, LocalEliminationMatchesTheFullNetwork) {
  const auto kept = runMixed(10, 1, false, 0.0005);
  const auto elim = runMixed(10, 1, true, 0.0005);
  ASSERT_EQ(kept.size(), elim.size());
  double worst = 0.0;
  for (std::size_t k = 0; k < kept.size(); ++k) {
    const double scale = std::max(1.0, std::abs(kept[k]));
    worst = std::max(worst, std::abs(kept[k] - elim[k]) / scale);
  }
  // s carries dt-scaled differences (A / F): 1e-9 relative is still far below any physics.
  EXPECT_LT(worst, 1e-9);

  InverterParams p;
  p.filter.l_coupling_H = 1e-3;
  p.filter.r_coupling_ohm = 0.1;
  RigOptions o;
  Rig with_nodes({p}, [&] {
    RigOptions r;
    r.local_elimination = false;
    return r;
  }());
  Rig eliminated({p}, o);
  EXPECT_EQ(with_nodes.net->nodeCount(), 6);
  EXPECT_EQ(eliminated.net->nodeCount(), 3);
  EXPECT_EQ(eliminated.bank->filterNodes(0)[0], net::kGround);
}

// No heap allocation in the step loop, for every controller and fidelity.
TEST(InverterBank, StepLoopDoesNotAllocate) {
  std::vector<InverterParams> ps;
  int k = 0;
  for (Fidelity f : {Fidelity::kSwitching, Fidelity::kAveraged, Fidelity::kIdeal}) {
    for (int c = 0; c < 5; ++c) {
      InverterParams p;
      p.name = "inv" + std::to_string(k++);
      p.fidelity = f;
      p.controller = static_cast<ControllerKind>(c);
      p.filter.l_coupling_H = 0.5e-3;
      p.current_limit.i_peak_A = 60.0;
      p.dc.kind = c % 2 ? DcLinkKind::kCapacitor : DcLinkKind::kIdeal;
      p.sampling.dead_time_s = c < 2 ? 1e-6 : 0.0;
      ps.push_back(p);
    }
  }
  RigOptions o;
  o.load_p_W = 4800.0 * 4;
  o.load_q_var = 2400.0 * 4;
  Rig rig(ps, o);
  rig.runUntil(0.002);  // warm-up: first factorisation, damping steps
  const std::int64_t before = test::allocationCount();
  for (int n = 0; n < 2000; ++n) rig.solver->step();
  EXPECT_EQ(test::allocationCount() - before, 0);
}

// Coupling impedance: an inverter behind 1 mH + 0.1 ohm still regulates its filter node (the
// controllers regulate u_o, the bus sees the drop), and i_o equals the coupling-branch current.
TEST(InverterBank, CouplingImpedanceSeparatesFilterNodeAndBus) {
  InverterParams p;
  p.filter.l_coupling_H = 1e-3;
  p.filter.r_coupling_ohm = 0.1;
  Rig rig({p});
  EXPECT_NE(rig.bank->filterNodes(0)[0], rig.bank->busNodes(0)[0]);
  Trace e(0.06, 0.1), ubus(0.06, 0.1);
  const net::NodeId bus_a = rig.bank->busNodes(0)[0];
  rig.runUntil(0.1, [&](double t) {
    e.take(t, *rig.sig(Signal::kE, 0));
    ubus.take(t, rig.solver->voltage(bus_a));
  });
  EXPECT_LT(std::abs(e.phasor(50)), 0.1);
  // Bus voltage below the filter node's by about |Z_cpl I| (0.32 ohm x 21 A = 7 V).
  EXPECT_LT(std::abs(ubus.phasor(50)), 155.5);
  EXPECT_GT(std::abs(ubus.phasor(50)), 140.0);
}

// Dead time: with a positive load current the lower diode conducts during the blanking, so the
// leg loses volt-seconds; the closed loop (SSMC) corrects it and keeps |e| within 8 V.
TEST(InverterBank, DeadTimeIsCompensatedByTheLoop) {
  InverterParams p;
  p.sampling.dead_time_s = 2e-6;
  Rig rig({p});
  double worst = 0.0;
  rig.runUntil(0.1, [&](double t) {
    if (t > 0.05)
      for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(*rig.sig(Signal::kE, k)));
  });
  EXPECT_LT(worst, 8.0);
}

}  // namespace
}  // namespace mg::inv
