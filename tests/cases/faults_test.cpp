// summary.json's fault and branch metrics (cases/kinds/branch.cpp, metrics::branchWindow) on small
// networks solved by hand as phasor circuits here.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <cstdio>
#include <numbers>
#include <string>

#include "cases/build.h"
#include "cases/case_loader.h"
#include "cases/json.h"

namespace mg::cases {
namespace {

using cd = std::complex<double>;
constexpr double kPi = std::numbers::pi;

double number(const Json& summary, const std::string& path) {
  std::string error;
  const Json* v = at(summary, path, &error);
  EXPECT_NE(v, nullptr) << path << ": " << error;
  return v && v->is_number() ? v->get<double>() : NAN;
}

std::string exact(double x) {
  char text[32];
  std::snprintf(text, sizeof text, "%.17g", x);
  return text;
}

Json run(const std::string& text) {
  const RunResult r = runCase(loadCaseText(text, "case.pbtxt", {}, "x"), {"", true, false});
  EXPECT_EQ(r.exit_code, 0) << r.error;
  return r.summary;
}

// A bolted three-phase-to-ground fault at the bus of a 400 V grid source behind R-L
// (R = 0.01 ohm, X = 0.1 ohm at 50 Hz, X/R = 10 with the fault's 1 mohm per pole in R: 9.09),
// nothing else connected, applied at t_f = 0.1 s. Per phase, with e = sqrt2 V sin(w t + a) (V =
// 400 / sqrt3, a = the angle of the phase's emf at t_f), Z = R + jX = |Z| e^{j phi}, t from t_f:
//   i(t) = sqrt2 V / |Z| [sin(w t + a - phi) - sin(a - phi) e^{-t R / L}].
// The source's phase is chosen so that phase a meets the fault at a = phi - 90 degrees, the
// largest offset; b and c at a -+ 120 degrees.
class BoltedFault : public ::testing::Test {
 protected:
  static constexpr double kV = 400.0 / 1.7320508075688772, kR = 0.01 + 1e-3, kX = 0.1;
  static constexpr double kF = 50.0, kDt = 1e-5, kTf = 0.1;
  static double w() { return 2 * kPi * kF; }
  static double tau() { return kX / w() / kR; }
  static double z() { return std::hypot(kR, kX); }
  static double phi() { return std::atan2(kX, kR); }
  static double angleOf(int phase) { return phi() - kPi / 2 - 2 * kPi / 3 * phase; }
  static double current(int phase, double t) {
    const double a = angleOf(phase);
    return std::numbers::sqrt2 * kV / z() *
           (std::sin(w() * t + a - phi()) - std::sin(a - phi()) * std::exp(-t / tau()));
  }
  static void SetUpTestSuite() {
    const double phase_deg = (phi() - kPi / 2) * 180 / kPi;  // w t_f is 10 pi: a whole cycle
    summary_ = new Json(run(R"pb(solver { dt_s: 1e-5 t_end_s: 0.5 }
      buses { name: "b1" v_ll_rms_V: 400 }
      sources { name: "g" bus: "b1" r_ohm: 0.01 l_H: )pb" +
                            exact(kX / (2 * kPi * kF)) + " phase_deg: " + exact(phase_deg) + R"pb( }
      faults { name: "f" bus: "b1" kind: THREE_PHASE_GROUND r_fault_ohm: 1e-3 }
      events { t_s: 0.1 fault_apply: "f" }
      probes: "source:g:i"
      windows { name: "onset" t0_s: 0.09 t1_s: 0.3 }
      windows { name: "settled" t0_s: 0.4 t1_s: 0.5 })pb"));
  }
  static void TearDownTestSuite() { delete summary_; }
  static Json* summary_;
};
Json* BoltedFault::summary_ = nullptr;

// The steady current once the offset has died away (10.4 time constants: e^-10.4 = 3e-5 of it
// left at 0.4 s, 5e-10 in the rms): V / |Z| in each phase, and I1 = V / |Z| with no I0, I2. The
// source's R-L is integrated with a step of w dt = 3.1e-3 rad (trapezoidal: (w dt)^2 / 12 = 8e-7
// relative), so 1e-5 relative is asked. The source sees the same currents.
TEST_F(BoltedFault, SteadyCurrentIsVOverZ) {
  const double expected = kV / z();  // 2290 A
  for (int k = 0; k < 3; ++k) {
    const std::string i = "[" + std::to_string(k) + "]";
    EXPECT_NEAR(number(*summary_, "faults[f].windows[settled].i_rms_A" + i) / expected, 1.0, 1e-5);
    EXPECT_NEAR(number(*summary_, "branches[g].windows[settled].i_rms_A" + i) / expected, 1.0,
                1e-5);
  }
  EXPECT_NEAR(number(*summary_, "faults[f].windows[settled].i1_A") / expected, 1.0, 1e-5);
  EXPECT_LT(number(*summary_, "faults[f].windows[settled].i2_A"), 1e-5 * expected);
  EXPECT_LT(number(*summary_, "faults[f].windows[settled].i0_A"), 1e-5 * expected);
  // The fault's own P: the poles' 1 mohm, 3 I^2 r_f.
  EXPECT_NEAR(
      number(*summary_, "faults[f].windows[settled].p_W") / (3 * expected * expected * 1e-3), 1.0,
      1e-4);
}

// The asymmetric peak: the largest |i(t)| of the formula (on a 1 us grid over the first 0.2 s)
// against the window's sampled peak. The dc offset: the first cycle's mean of the decay, sqrt2 V
// / |Z| |sin(a - phi)| (tau / T)(1 - e^{-T / tau}) (metrics.h dcOffsetPeak; the sampled mean of
// N = 2000 samples from the instant is above this integral by dt / (2 tau) = 1.7e-4). Measured:
// peaks within 5e-7 (the 1 us grid and the step error), offsets 1.74e-4 above (the dt / 2 tau),
// so the fault acts at t_f itself (an instant a step off would move b's and c's peaks by dI/da
// w dt, 3e-3). Asked: 1e-5 on the peaks, 3e-4 on the offsets.
TEST_F(BoltedFault, AsymmetricPeakAndDcOffsetFromXOverRAndTheInstant) {
  const double T = 1.0 / kF;
  for (int k = 0; k < 3; ++k) {
    double peak = 0.0;
    for (double t = 0; t < 0.2; t += 1e-6) peak = std::max(peak, std::abs(current(k, t)));
    const double dc = std::numbers::sqrt2 * kV / z() * std::abs(std::sin(angleOf(k) - phi())) *
                      tau() / T * (1.0 - std::exp(-T / tau()));
    const std::string i = "[" + std::to_string(k) + "]";
    EXPECT_NEAR(number(*summary_, "faults[f].windows[onset].i_peak_A" + i) / peak, 1.0, 1e-5) << k;
    EXPECT_NEAR(number(*summary_, "faults[f].windows[onset].dc_offset_A" + i) / dc, 1.0, 3e-4) << k;
  }
  // Phase a's peak is the classical 1 + e^{-pi / (X/R)}-ish multiple of the steady peak: 1.7 here.
  EXPECT_GT(
      number(*summary_, "faults[f].windows[onset].i_peak_A[0]") / (std::numbers::sqrt2 * kV / z()),
      1.7);
  EXPECT_NEAR(number(*summary_, "faults[f].windows[onset].dc_from_s"), kTf, 1e-9);
}

// An SLG fault (phase a, r_f = 0.5 ohm) at the far end b2 of a line (Z_l1 = 0.1 + j0.2, Z_l0 =
// 0.3 + j0.6 ohm, no shunt) fed by a grid source at b1 (Z_s = 0.02 + j0.0628 ohm in every
// sequence: three uncoupled phases, solidly grounded star). The sequence networks in series:
//   I0 = I1 = I2 = E / (Z1 + Z2 + Z0 + 3 r_f), Z1 = Z2 = Z_s + Z_l1, Z0 = Z_s + Z_l0,
// E = 400 / sqrt3. The line's losses are 3 (|I1|^2 + |I2|^2) Z_l1 + 3 |I0|^2 Z_l0 (P from the real
// parts, Q from the imaginary), and the fault's P is |3 I0|^2 r_f. Tolerances: the line span
// and the DFT are in cycles of the from-bus's measured f_Hz, which this unbalance (V2/V1 = 0.134
// at b2) moves by up to 6 k / (pi 2 w T^2) = 9.9 mHz over 0.2 s (metrics.h; measured 8.6 mHz at
// b2, 1.6 mHz at b1). A span that misses ten whole cycles by delta_f T = 1.7e-3 of a cycle leaks
// about 1.7e-4 of each phasor into the others: 1e-4 on the currents (measured 1e-5), 3e-4 on
// the losses (a difference of two powers), and V1's leak into V2 is 1.7e-4 V1 / V2 = 1.3e-3 of V2
// (2e-3 asked). The R-L step error, (w dt)^2 / 12 = 8e-7, is below all of them.
TEST(Faults, SlgSequenceCurrentsAgainstTheSequenceNetworks) {
  const Json s = run(R"pb(solver { dt_s: 1e-5 t_end_s: 0.4 }
    buses { name: "b1" v_ll_rms_V: 400 }
    buses { name: "b2" v_ll_rms_V: 400 }
    sources { name: "g" bus: "b1" r_ohm: 0.02 l_H: 2e-4 }
    lines { name: "l" from: "b1" to: "b2" length_km: 1 r1_ohm_per_km: 0.1 x1_ohm_per_km: 0.2
            r0_ohm_per_km: 0.3 x0_ohm_per_km: 0.6 }
    faults { name: "f" bus: "b2" kind: SLG phases: "a" r_fault_ohm: 0.5 }
    events { t_s: 0.1 fault_apply: "f" }
    probes: "line:l:i"
    probes: "bus:b2:v"
    windows { name: "fault" t0_s: 0.2 t1_s: 0.4 })pb");
  const double w = 2 * kPi * 50;
  const cd zs(0.02, w * 2e-4), zl1(0.1, 0.2), zl0(0.3, 0.6);
  const cd i0 = (400.0 / std::sqrt(3.0)) / (2.0 * (zs + zl1) + (zs + zl0) + 1.5);
  const double mag = std::abs(i0);  // 97.1 A
  for (const char* q : {"i0_A", "i1_A", "i2_A"}) {
    EXPECT_NEAR(number(s, std::string("faults[f].windows[fault].") + q) / mag, 1.0, 1e-4) << q;
    EXPECT_NEAR(number(s, std::string("branches[l].windows[fault].") + q) / mag, 1.0, 1e-4) << q;
  }
  // All three in phase (the reference cancels): within 0.01 degrees (1e-4 rad as above).
  const double a0 = number(s, "faults[f].windows[fault].i0_deg");
  EXPECT_NEAR(number(s, "faults[f].windows[fault].i1_deg"), a0, 0.01);
  EXPECT_NEAR(number(s, "faults[f].windows[fault].i2_deg"), a0, 0.01);
  EXPECT_NEAR(number(s, "faults[f].windows[fault].i_rms_A[0]") / (3 * mag), 1.0, 1e-4);
  EXPECT_EQ(number(s, "faults[f].windows[fault].i_rms_A[1]"), 0.0);
  // The line: P and Q at each end, their difference the series losses.
  const double p_from = number(s, "branches[l].windows[fault].p_from_W");
  const double p_to = number(s, "branches[l].windows[fault].p_to_W");
  const double q_from = number(s, "branches[l].windows[fault].q_from_var");
  const double q_to = number(s, "branches[l].windows[fault].q_to_var");
  const cd loss = 3.0 * mag * mag * (2.0 * zl1 + zl0);
  EXPECT_NEAR((p_from - p_to) / loss.real(), 1.0, 3e-4);
  EXPECT_NEAR((q_from - q_to) / loss.imag(), 1.0, 3e-4);
  EXPECT_NEAR(p_to / (9 * mag * mag * 0.5), 1.0, 1e-4);  // all into r_f
  EXPECT_NEAR(q_to / p_to, 0.0, 3e-4);
  // The fault bus's sequence voltages: V1 = E - Z1 I1, V2 = -Z2 I2, V0 = -Z0 I0 (seen from b2).
  const cd e(400.0 / std::sqrt(3.0), 0.0);
  const cd v1 = e - (zs + zl1) * i0, v2 = -(zs + zl1) * i0, v0 = -(zs + zl0) * i0;
  EXPECT_NEAR(number(s, "buses[b2].windows[fault].v1_V") / std::abs(v1), 1.0, 1e-4);
  EXPECT_NEAR(number(s, "buses[b2].windows[fault].v2_V") / std::abs(v2), 1.0, 2e-3);
  EXPECT_NEAR(number(s, "buses[b2].windows[fault].v0_V") / std::abs(v0), 1.0, 1e-4);
  EXPECT_NEAR(number(s, "buses[b2].windows[fault].unbalance") / (std::abs(v2) / std::abs(v1)), 1.0,
              2e-3);
  // The angle of I1 against the bus's V1 (same bus, same f and span: the reference cancels).
  const double lag = number(s, "buses[b2].windows[fault].v1_deg") - a0;
  EXPECT_NEAR(lag, std::arg(v1 / i0) * 180 / kPi, 0.01);
}

// An LL fault (a to b through r_f = 0.2 ohm, one pole) at the bus of a grid source (Z_s = 0.05 +
// j0.0628 ohm per phase): the loop a-b sees the line-to-line emf 400 V behind 2 Z_s + r_f, so
// I_a = -I_b = 400 / |2 Z_s + r_f| (1159 A) and phase c none; then I0 = 0 (the pole's current
// leaves by b: a wrong sign of b's current would give I0 = 2 I_a / 3) and |I1| = |I2| = I_a /
// sqrt3. Tolerance 1e-4 relative as for the SLG case (the unbalanced bus's f_Hz).
TEST(Faults, LlFaultCurrentLeavesByTheSecondPhase) {
  const Json s = run(R"pb(solver { dt_s: 1e-5 t_end_s: 0.3 }
    buses { name: "b1" v_ll_rms_V: 400 }
    sources { name: "g" bus: "b1" r_ohm: 0.05 l_H: 2e-4 }
    faults { name: "f" bus: "b1" kind: LL phases: "ab" r_fault_ohm: 0.2 }
    events { t_s: 0.05 fault_apply: "f" }
    windows { name: "fault" t0_s: 0.1 t1_s: 0.3 })pb");
  const double i_a = 400.0 / std::abs(2.0 * cd(0.05, 2 * kPi * 50 * 2e-4) + 0.2);
  EXPECT_NEAR(number(s, "faults[f].windows[fault].i_rms_A[0]") / i_a, 1.0, 1e-4);
  EXPECT_NEAR(number(s, "faults[f].windows[fault].i_rms_A[1]") / i_a, 1.0, 1e-4);
  EXPECT_EQ(number(s, "faults[f].windows[fault].i_rms_A[2]"), 0.0);
  EXPECT_LT(number(s, "faults[f].windows[fault].i0_A"), 1e-9 * i_a);
  EXPECT_NEAR(number(s, "faults[f].windows[fault].i1_A") / (i_a / std::sqrt(3.0)), 1.0, 1e-4);
  EXPECT_NEAR(number(s, "faults[f].windows[fault].i2_A") / (i_a / std::sqrt(3.0)), 1.0, 1e-4);
  // The fault's P: I_a^2 r_f in its one pole.
  EXPECT_NEAR(number(s, "faults[f].windows[fault].p_W") / (i_a * i_a * 0.2), 1.0, 2e-4);
}

// A probed breaker (r_closed 1e-4 ohm) between a grid source (1 mohm) and a 3 kW resistive load
// (R = 400^2 / 3000 ohm per phase, as Build.BusRmsOverWholeCyclesOfTheMeasuredFrequency): its
// entry in "branches" (kind breaker) carries I = (400 / sqrt3) / (R + 1.1e-3) in each phase, only
// the positive sequence, and P = 3 I^2 (R + 1e-4) at its from bus (1e-6 relative: a balanced
// resistive circuit, exact but for rounding and the R-L step error of the source, 8e-7 ... here
// with no inductance, none), Q = 0.
TEST(Faults, BreakerBranchCarriesTheLoad) {
  const Json s = run(R"pb(solver { dt_s: 2e-5 t_end_s: 0.2 }
    buses { name: "b1" v_ll_rms_V: 400 }
    buses { name: "b2" v_ll_rms_V: 400 }
    sources { name: "g" bus: "b1" r_ohm: 1e-3 }
    breakers { name: "brk" from: "b1" to: "b2" closed: true r_closed_ohm: 1e-4 }
    loads { name: "ld" bus: "b2" p_W: 3000 }
    probes: "breaker:brk:i"
    windows { name: "w" t0_s: 0.1 t1_s: 0.2 })pb");
  const Json& b = s.at("branches").at(0);
  EXPECT_EQ(b.at("name").get<std::string>(), "brk");
  EXPECT_EQ(b.at("kind").get<std::string>(), "breaker");
  const double r = 400.0 * 400.0 / 3000.0, i = 400.0 / std::sqrt(3.0) / (r + 1.1e-3);
  for (int k = 0; k < 3; ++k)
    EXPECT_NEAR(number(s, "branches[brk].windows[w].i_rms_A[" + std::to_string(k) + "]") / i, 1.0,
                1e-6);
  EXPECT_NEAR(number(s, "branches[brk].windows[w].i1_A") / i, 1.0, 1e-6);
  EXPECT_LT(number(s, "branches[brk].windows[w].i2_A"), 1e-6 * i);
  EXPECT_NEAR(number(s, "branches[brk].windows[w].p_W") / (3 * i * i * (r + 1e-4)), 1.0, 1e-6);
  EXPECT_NEAR(number(s, "branches[brk].windows[w].q_var") / 3000.0, 0.0, 1e-6);
}

// A probed load's entry in "branches" (kind load) carries its P and Q per phase at its bus: a
// star load on phases a and c of 1 kW + 0.5 kvar and 2 kW (phase_p_W), and a ZIP load on phase b
// (z 0.2, i 0.3, p 0.5) fed at 0.9 pu, drawing P0 (0.2 0.81 + 0.3 0.9 + 0.5) = 0.932 P0 (network/
// zip_load.h: within 2e-5 of P0).
TEST(Faults, ProbedLoadWindowHasPerPhasePowers) {
  const Json s = run(R"pb(solver { dt_s: 2e-5 t_end_s: 0.2 }
    buses { name: "b1" v_ll_rms_V: 360 }
    sources { name: "g" bus: "b1" r_ohm: 1e-6 }
    loads { name: "ac" bus: "b1" phases: "ac" phase_p_W: [1000, 2000] phase_q_var: [500, 0]
            v_ll_rms_V: 360 }
    loads { name: "zb" bus: "b1" phases: "b" p_W: 3000 q_var: 1000 v_ll_rms_V: 400
            zip { z: 0.2 i: 0.3 p: 0.5 } }
    probes: "load:ac:i"
    probes: "load:zb:i"
    windows { name: "w" t0_s: 0.1 t1_s: 0.2 })pb");
  EXPECT_EQ(s.at("branches").at(0).at("kind").get<std::string>(), "load");
  EXPECT_NEAR(number(s, "branches[ac].windows[w].p_phase_W[0]"), 1000.0, 0.05);
  EXPECT_NEAR(number(s, "branches[ac].windows[w].q_phase_var[0]"), 500.0, 0.05);
  EXPECT_NEAR(number(s, "branches[ac].windows[w].p_phase_W[1]"), 0.0, 1e-6);
  EXPECT_NEAR(number(s, "branches[ac].windows[w].p_phase_W[2]"), 2000.0, 0.05);
  EXPECT_NEAR(number(s, "branches[ac].windows[w].q_phase_var[2]"), 0.0, 0.05);
  const double law = 0.2 * 0.81 + 0.3 * 0.9 + 0.5;
  EXPECT_NEAR(number(s, "branches[zb].windows[w].p_phase_W[1]"), 3000.0 * law, 2e-5 * 3000.0);
  EXPECT_NEAR(number(s, "branches[zb].windows[w].q_phase_var[1]"), 1000.0 * law, 2e-5 * 3000.0);
  EXPECT_NEAR(number(s, "branches[zb].windows[w].p_phase_W[0]"), 0.0, 1e-6);
  EXPECT_NEAR(number(s, "branches[zb].windows[w].p_W"), 3000.0 * law, 2e-5 * 3000.0);
}

}  // namespace
}  // namespace mg::cases
