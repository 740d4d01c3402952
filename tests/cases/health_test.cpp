// The health verdict (cases/health.h) and its metrics (cases/window_health.h): the oscillation
// detector against damped sinusoids of known frequency and damping, the settle tests against
// lines and sinusoids, and each finding on a case built to trigger it, silent on a clean one.
#include "cases/health.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "cases/build.h"
#include "cases/case_loader.h"
#include "cases/window_health.h"
#include "cases/window_tap.h"

namespace mg::cases {
namespace {

constexpr double kPi = std::numbers::pi;

// y_k = c + A exp(sigma k T) cos(omega k T + phi), sigma = -zeta omega_n, omega = omega_n
// sqrt(1 - zeta^2).
std::vector<double> dampedSinusoid(double f_Hz, double zeta, double t_s, int n, double c) {
  const double omega = 2 * kPi * f_Hz, omega_n = omega / std::sqrt(1 - zeta * zeta);
  std::vector<double> y(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k)
    y[static_cast<std::size_t>(k)] =
        c + 3.0 * std::exp(-zeta * omega_n * k * t_s) * std::cos(omega * k * t_s + 0.4);
  return y;
}

// The linear prediction is exact for one damped sinusoid on a constant: only rounding is left
// (normal equations of O(1) numbers: 1e-9 is many orders above it and far below any use).
TEST(DampedMode, RecoversFrequencyAndDampingOfADampedSinusoid) {
  for (const auto& [f, zeta] : std::vector<std::pair<double, double>>{
           {2.0, 0.03}, {2.0, 0.3}, {0.7, 0.0}, {6.0, -0.02}, {11.0, 0.1}}) {
    // 25 cycle means (0.5 s), 75 for 0.7 Hz: at least one period (1.05 of it).
    const auto y = dampedSinusoid(f, zeta, 0.02, f < 2.0 ? 75 : 25, 5000.0);
    const metrics::DampedMode m = metrics::dampedMode(y, 0.02);
    ASSERT_TRUE(m.found) << f << " Hz, zeta " << zeta;
    EXPECT_NEAR(m.f_Hz, f, 1e-9 * f) << zeta;
    EXPECT_NEAR(m.zeta, zeta, 1e-9) << f;
  }
}

// Cycle means of a continuous damped sinusoid keep its mode exactly (window_health.h); the
// tolerance is the rounding of 1000-sample sums (relative 1e-13) amplified by the fit: 1e-7.
TEST(DampedMode, CycleMeansOfASampledSignalKeepTheMode) {
  const double dt = 20e-6, f = 2.3, zeta = 0.04;
  const auto x = dampedSinusoid(f, zeta, dt, 1000 * 30, 7.0);
  const auto y = metrics::blockMeans(x, 1000);
  ASSERT_EQ(y.size(), 30u);
  const metrics::DampedMode m = metrics::dampedMode(y, 1000 * dt);
  ASSERT_TRUE(m.found);
  EXPECT_NEAR(m.f_Hz, f, 1e-7);
  EXPECT_NEAR(m.zeta, zeta, 1e-7);
}

// Over whole periods the mean-removed DFT at f sees only the cosine: its phase, to rounding.
TEST(DampedMode, PhaseOfACosineOverWholePeriods) {
  for (const double phi : {0.0, 0.7, -2.5, 3.0}) {
    std::vector<double> y;
    for (int k = 0; k < 40; ++k) y.push_back(5.0 + 2.0 * std::cos(2 * kPi * 2.5 * k * 0.02 + phi));
    EXPECT_NEAR(metrics::modePhaseDeg(y, 0.02, 2.5), phi * 180.0 / kPi, 1e-9);
  }
}

TEST(DampedMode, NoModeInAnExponentialOrTooShort) {
  std::vector<double> y;
  for (int k = 0; k < 30; ++k) y.push_back(1.0 + std::exp(-0.2 * k));
  EXPECT_FALSE(metrics::dampedMode(y, 0.02).found);
  EXPECT_FALSE(metrics::dampedMode(std::vector<double>(30, 4.0), 0.02).found);
  EXPECT_FALSE(metrics::dampedMode(dampedSinusoid(2, 0.1, 0.02, 4, 0), 0.02).found);
}

// Less than one period in the window: the fit is exact for a clean sinusoid, but a window cannot
// tell a part of a period from a trend, so no mode is reported (window_health.h). Just over one
// period it is.
TEST(DampedMode, NoModeFromLessThanOnePeriod) {
  // 2.9 Hz over 5 cycle means (0.1 s, a fault window): 0.29 of a period, growing.
  EXPECT_FALSE(metrics::dampedMode(dampedSinusoid(2.9, -0.25, 0.02, 5, 100.0), 0.02).found);
  EXPECT_FALSE(metrics::dampedMode(dampedSinusoid(2.0, 0.05, 0.02, 24, 100.0), 0.02).found);
  // 20 Hz over 7 means holds 2.8 periods, but 7 means are too few to tell a mode (kMinModeCycles).
  EXPECT_FALSE(metrics::dampedMode(dampedSinusoid(20.0, 0.05, 0.02, 7, 100.0), 0.02).found);
  EXPECT_TRUE(metrics::dampedMode(dampedSinusoid(20.0, 0.05, 0.02, 8, 100.0), 0.02).found);
  const metrics::DampedMode m =
      metrics::dampedMode(dampedSinusoid(2.0, 0.05, 0.02, 26, 100.0), 0.02);
  ASSERT_TRUE(m.found);  // 26 means: 1.04 periods
  EXPECT_NEAR(m.f_Hz, 2.0, 1e-9);
}

TEST(SettleTest, TrendAndOscillationOfKnownSignals) {
  std::vector<double> ramp, wave;
  for (int k = 0; k < 20; ++k) {
    ramp.push_back(10.0 + 0.5 * k);
    // Even about the middle k_c = 9.5 (no slope) over two whole periods (mean 10): the residuals
    // are the cosine itself, spanning 2 * 2 cos(18 deg).
    wave.push_back(10.0 + 2.0 * std::cos(2 * kPi * (k - 9.5) / 10.0));
  }
  const auto r = metrics::settleTest(ramp, 1.0);
  EXPECT_TRUE(r.defined);
  EXPECT_NEAR(r.change, 0.5 * 19, 1e-12);
  EXPECT_NEAR(r.oscillation, 0.0, 1e-12);
  EXPECT_FALSE(r.trend_ok);
  EXPECT_TRUE(r.oscillation_ok);
  const auto w = metrics::settleTest(wave, 3.0);
  EXPECT_NEAR(w.change, 0.0, 1e-12);
  EXPECT_TRUE(w.trend_ok);
  EXPECT_FALSE(w.oscillation_ok);
  EXPECT_NEAR(w.oscillation, 4.0 * std::cos(kPi / 10.0), 1e-12);
  EXPECT_FALSE(metrics::settleTest(std::vector<double>(4, 1.0), 1.0).defined);
}

// The tap's running block means are the batch blockMeans, bit for bit.
TEST(Tap, BlockMeansMatchTheBatchOnes) {
  std::vector<double> x;
  for (int k = 0; k < 1003; ++k) x.push_back(std::sin(0.01 * k) + 0.001 * k);
  double v = 0.0;
  Tap tap;
  tap.n0 = 0;
  tap.n1 = static_cast<std::int64_t>(x.size()) - 1;
  const int id = tap.addBlockMean(&v, 100);
  tap.reserve();
  for (std::size_t k = 0; k < x.size(); ++k) {
    v = x[k];
    tap.sample(static_cast<std::int64_t>(k));
  }
  const auto batch = metrics::blockMeans(x, 100);
  const auto run = tap.blockMeans(id);
  ASSERT_EQ(run.size(), 10u);
  for (std::size_t k = 0; k < batch.size(); ++k) EXPECT_EQ(run[k], batch[k]);
}

// One Table I inverter on its rated load, switching fidelity at dt 1 us; the window is steady.
const char* kOne = R"pb(
  solver { dt_s: 1e-6 t_end_s: 0.12 }
  buses { name: "b1" v_ll_rms_V: 190.52559 }
  loads { name: "ld" bus: "b1" p_W: 4800 q_var: 2400 arrangement: SERIES }
  inverters { name: "inv1" bus: "b1" }
  windows { name: "w" t0_s: 0.02 t1_s: 0.12 steady: true }
)pb";

Json runOne(const std::vector<std::string>& sets) {
  const RunResult r = runCase(loadCaseText(kOne, "case.pbtxt", sets, "one"), {"", true, false});
  EXPECT_EQ(r.summary.at("status"), "ok");
  return r.summary;
}

std::vector<std::string> kinds(const Json& s) {
  std::vector<std::string> out;
  for (const auto& f : s.at("health").at("findings")) out.push_back(f.at("kind"));
  return out;
}

TEST(Health, CleanInverterIsOk) {
  const Json s = runOne({});
  EXPECT_EQ(s["health"]["verdict"], "ok");
  EXPECT_TRUE(s["health"]["findings"].empty());
  const Json& w = s["inverters"][0]["windows"][0];
  EXPECT_EQ(w["current_limited_fraction"].get<double>(), 0.0);
  EXPECT_EQ(w["precision_margin_negative_fraction"].get<double>(), 0.0);
  EXPECT_TRUE(w["settled"]["ok"].get<bool>());
  for (const auto& ph : w["phases"]) {
    EXPECT_EQ(ph["fsw_limiter_Hz"].get<double>(), 0.0);
    EXPECT_EQ(ph["fsw_controller_Hz"].get<double>(), ph["fsw_Hz"].get<double>());
  }
}

// A 20 A limit under a 23 A rated peak: limited most of the window, the leg switching at the
// network step under the limiter (fsw far above 1/(2 t_di) = 50 kHz, most of it the limiter's).
TEST(Health, CurrentLimitFindingsAndFswPerCause) {
  const Json s = runOne({"inverters[0].current_limit.i_peak_A=20"});
  EXPECT_EQ(s["health"]["verdict"], "suspect");
  const auto k = kinds(s);
  EXPECT_NE(std::find(k.begin(), k.end(), "current_limited"), k.end());
  EXPECT_NE(std::find(k.begin(), k.end(), "switching_frequency"), k.end());
  const Json& w = s["inverters"][0]["windows"][0];
  EXPECT_GT(w["current_limited_fraction"].get<double>(), 0.3);
  for (const auto& ph : w["phases"]) {
    EXPECT_GT(ph["fsw_Hz"].get<double>(), 50e3);
    EXPECT_GT(ph["fsw_limiter_Hz"].get<double>(), 0.8 * ph["fsw_Hz"].get<double>());
    EXPECT_NEAR(ph["fsw_controller_Hz"].get<double>() + ph["fsw_limiter_Hz"].get<double>(),
                ph["fsw_Hz"].get<double>(), 1e-6);
  }
}

TEST(Health, PrecisionMarginFinding) {
  const Json s = runOne({"inverters[0].dc.v_dc_V=160"});  // below the 220 V predicted minimum
  EXPECT_EQ(kinds(s), std::vector<std::string>{"precision_margin"});
  EXPECT_GT(s["inverters"][0]["windows"][0]["precision_margin_negative_fraction"].get<double>(),
            0.1);
}

// v_dc 600 V: ripple 600 * 10 us / 0.3 mH = 20 A, 87 % of the 23 A rated peak.
TEST(Health, RippleFinding) {
  const Json s = runOne({"inverters[0].dc.v_dc_V=600"});
  const auto k = kinds(s);
  ASSERT_NE(std::find(k.begin(), k.end(), "switching_ripple"), k.end());
  for (const auto& f : s["health"]["findings"])
    if (f["kind"] == "switching_ripple") {
      EXPECT_NEAR(f["ripple_A"].get<double>(), 20.0, 1e-9);
    }
}

TEST(Health, ShippedThreeDroopCaseIsOk) {
  const RunResult r = runCase(
      loadCaseFile(std::string(MG_SOURCE_DIR) + "/cases/microgrid/three_droop_400v.pbtxt", {}),
      {"", true, false});
  EXPECT_EQ(r.summary["status"], "ok");
  EXPECT_EQ(r.summary["health"]["verdict"], "ok");
  EXPECT_TRUE(r.summary["health"]["findings"].empty());
  // A window that holds an event is not steady; its unsettled P-f does not count.
  const Json& w = r.summary["inverters"][0]["windows"][1];
  EXPECT_EQ(w["name"], "load_step");
  EXPECT_FALSE(w["steady"].get<bool>());
  EXPECT_FALSE(w["settled"]["ok"].get<bool>());
}

// The twin's P-f mode: 9.36-9.38 Hz from the peak spacing of the recorded outer-loop P in
// 2.3-2.5 s (docs/microgrid_cases.md), inv15 in antiphase with inv5 and inv10 there (correlation
// -1.00); the detector must agree to 0.2 Hz and find it at most barely damped.
TEST(Health, UnderDampedTwinNamesTheOscillation) {
  const RunResult r = runCase(
      loadCaseFile(
          std::string(MG_SOURCE_DIR) + "/cases/microgrid/three_droop_400v_underdamped.pbtxt", {}),
      {"", true, false});
  EXPECT_EQ(r.summary["status"], "ok");
  EXPECT_EQ(r.summary["health"]["verdict"], "suspect");
  const Json* after_fault = nullptr;
  int oscillations = 0;
  for (const auto& f : r.summary["health"]["findings"]) {
    EXPECT_NE(f["kind"], "current_limited");  // an oscillation, not a unit at its limit
    if (f["kind"] != "oscillation") continue;
    ++oscillations;
    EXPECT_LT(f["damping_ratio"].get<double>(), health::kPoorDamping);
    EXPECT_NEAR(f["f_Hz"].get<double>(), 9.37, 0.2);
    EXPECT_EQ(f["inverters"].size(), 3u);
    if (f["window"] == "after_fault") after_fault = &f;
  }
  EXPECT_EQ(oscillations, 3);  // load_step, after_step, after_fault
  ASSERT_NE(after_fault, nullptr);
  for (const auto& u : (*after_fault)["units"]) {
    const double phase = std::abs(u["phase_deg"].get<double>());
    if (u["name"] == "inv15")
      EXPECT_GT(phase, 160.0);
    else
      EXPECT_LT(phase, 20.0);
  }
  const auto k = kinds(r.summary);
  EXPECT_NE(std::find(k.begin(), k.end(), "not_settled"), k.end());
}

TEST(DesignWarnings, RippleResonanceAndStep) {
  auto warnings = [](const std::vector<std::string>& sets) {
    return designWarnings(loadCaseText(kOne, "case.pbtxt", sets, "one").spec);
  };
  EXPECT_TRUE(warnings({}).empty());
  // 750 V * 10 us / 0.3 mH = 25 A against a 20 A limit.
  const auto ripple =
      warnings({"inverters[0].dc.v_dc_V=750", "inverters[0].current_limit.i_peak_A=20"});
  ASSERT_EQ(ripple.size(), 1u);
  EXPECT_EQ(ripple[0].rfind("inverter 'inv1': switching ripple", 0), 0u);
  // 33 uF: LC resonance 1.6 kHz; t_di 200 us samples at 5 kHz.
  const auto lc = warnings({"inverters[0].filter.c_f_F=33e-6",
                            "inverters[0].sampling.t_di_s=200e-6", "solver.dt_s=1e-6"});
  ASSERT_EQ(lc.size(), 1u);
  EXPECT_EQ(lc[0].rfind("inverter 'inv1': LC resonance", 0), 0u);
  // sqrt(L_f C_f) = 315 us against dt 40 us.
  const auto step = warnings({"solver.dt_s=40e-6", "inverters[0].sampling.t_di_s=40e-6"});
  ASSERT_EQ(step.size(), 1u);
  EXPECT_EQ(step[0].rfind("solver: dt_s", 0), 0u);
}

}  // namespace
}  // namespace mg::cases
