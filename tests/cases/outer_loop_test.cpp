// The outer-loop parts of the case schema (issue 5): mapping onto sync/, validation messages,
// droop sharing of a case against the analytic droop equations, the frequency metrics against
// synthetic signals, and the structure of the `decouple` study's summary.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "cases/build.h"
#include "cases/case_loader.h"
#include "cases/decouple.h"
#include "cases/metrics.h"
#include "cases/outer_loop_params.h"
#include "core/error.h"
#include "test_dir.h"
#include "tests/sync/phasor_droop.h"

namespace mg::cases {
namespace {

constexpr double kPi = std::numbers::pi;

// Two Table I inverters at `fidelity` with 2 % / 4 % droop on lines 0.1 ohm + 2 mH and
// 0.2 ohm + 4 mH to a 2400 W + 600 var series R-L load; ratings 2 kVA and s2 VA.
std::string twoInverterCase(const std::string& fidelity, double t_end, double s2 = 2000.0) {
  return R"(
solver { dt_s: 20e-6 t_end_s: )" +
         std::to_string(t_end) + R"( }
buses { name: "b1" v_ll_rms_V: 190.52558883257652 }
buses { name: "b2" v_ll_rms_V: 190.52558883257652 }
buses { name: "pcc" v_ll_rms_V: 190.52558883257652 }
lines { name: "l1" from: "b1" to: "pcc" length_km: 1 r1_ohm_per_km: 0.1 x1_ohm_per_km: 0.6283185307179586 }
lines { name: "l2" from: "b2" to: "pcc" length_km: 2 r1_ohm_per_km: 0.1 x1_ohm_per_km: 0.6283185307179586 }
loads { name: "load" bus: "pcc" p_W: 2400 q_var: 600 arrangement: SERIES }
inverters { name: "inv1" bus: "b1" fidelity: )" +
         fidelity + R"( sampling { t_di_s: 20e-6 }
  outer_loop { mode: DROOP s_rated_VA: 2000 droop { p_droop_pct: 2 q_droop_pct: 4 } } }
inverters { name: "inv2" bus: "b2" fidelity: )" +
         fidelity + R"( sampling { t_di_s: 20e-6 }
  outer_loop { mode: DROOP s_rated_VA: )" +
         std::to_string(s2) + R"( droop { p_droop_pct: 2 q_droop_pct: 4 } } }
probes: "outer:inv1:P"
probes: "outer:inv2:f"
windows { name: "steady" t0_s: )" +
         std::to_string(t_end > 0.4 ? t_end - 0.2 : 0.5 * t_end) +
         " t1_s: " + std::to_string(t_end) + " }\n";
}

const Json& windowOf(const Json& summary, int inverter, const std::string& window) {
  const Json& inv = summary.at("inverters").at(static_cast<std::size_t>(inverter));
  for (const auto& w : inv.at("windows"))
    if (w.at("name").get<std::string>() == window) return w;
  ADD_FAILURE() << "no window " << window;
  return inv;
}

TEST(OuterLoopSchema, MapsEveryMessageOntoSyncParams) {
  const LoadedCase c = loadCaseText(twoInverterCase("IDEAL", 0.3, 4000.0), "two.pbtxt", {}, "two");
  const Inverter& m = c.spec.inverters(1);
  const sync::OuterLoopParams p = toOuterLoopParams(m, 1, 50.0);
  EXPECT_EQ(p.inverter, 1);
  EXPECT_EQ(p.mode, sync::OuterMode::kDroop);
  EXPECT_DOUBLE_EQ(p.droop.rating.s_rated_VA, 4000.0);
  EXPECT_DOUBLE_EQ(p.droop.rating.e_nominal_V, 110.0);
  EXPECT_DOUBLE_EQ(p.droop.p_droop_pct, 2.0);
  EXPECT_DOUBLE_EQ(p.meter.cutoff_Hz, sync::PowerMeterParams{}.cutoff_Hz);  // default filled
  EXPECT_DOUBLE_EQ(p.setpoints.e_V, 110.0);  // E* defaults to the inverter's reference
  EXPECT_DOUBLE_EQ(p.setpoints.f_Hz, 50.0);
  EXPECT_DOUBLE_EQ(toOuterLoopsParams(c.spec).ts_s, 100e-6);
  const sync::DroopCoeffs dc = sync::makeCoeffs(p.droop, 100e-6);
  EXPECT_DOUBLE_EQ(dc.mp_Hz_per_W, 0.02 * 50.0 / 4000.0);
}

TEST(OuterLoopSchema, ValidationNamesTheElementAndField) {
  std::string text = twoInverterCase("IDEAL", 0.3);
  text.replace(text.find("p_droop_pct: 2"), 14, "p_droop_pct: -1");
  text += "pcc { breaker: \"nope\" grid_bus: \"pcc\" }\nprobes: \"outer:inv1:zz\"\n";
  try {
    loadCaseText(text, "two.pbtxt", {}, "two");
    FAIL() << "accepted";
  } catch (const InputError& e) {
    std::string all;
    for (const auto& p : e.problems()) all += p + "\n";
    EXPECT_NE(all.find("two.pbtxt:"), std::string::npos) << all;
    EXPECT_NE(all.find("inverter 'inv1': outer_loop.droop.p_droop_pct = -1 is invalid"),
              std::string::npos)
        << all;
    EXPECT_NE(all.find("pcc: field breaker: no breaker 'nope'"), std::string::npos) << all;
    EXPECT_NE(all.find("no outer-loop signal 'zz'"), std::string::npos) << all;
  }
}

// A period beyond the run (1e30 s, within the case's range) is refused at its field: its step
// count did not fit an int64, and the build said "a period of -9223372036854775808 steps".
TEST(OuterLoopSchema, PeriodLongerThanTheRunIsRefusedAtItsField) {
  std::string text = twoInverterCase("IDEAL", 0.3);
  EXPECT_NO_THROW(loadCaseText(text, "two.pbtxt", {}, "two"));
  for (const auto& [period, shown] : std::vector<std::pair<std::string, std::string>>{
           {"1e30", "1e+30"}, {"0.30002", "0.30002"}}) {
    try {
      loadCaseText(text, "two.pbtxt",
                   {"inverters[inv1].outer_loop.period_s=" + period,
                    "inverters[inv2].outer_loop.period_s=" + period},
                   "two");
      FAIL() << "accepted " << period;
    } catch (const InputError& e) {
      ASSERT_EQ(e.problems().size(), 2u) << e.what();
      EXPECT_EQ(e.problems()[0], "--set 'inverters[inv1].outer_loop.period_s=" + period +
                                     "': inverter 'inv1': outer_loop.period_s = " + shown +
                                     " is invalid: must be at most solver.t_end_s (0.3)");
    }
  }
}

// The droop case shares power within 1 % and matches the phasor solution of the droop
// equations (tests/sync/phasor_droop.h) within 0.2 % of S_n in P and Q and 1e-4 Hz in f.
TEST(OuterLoopCase, DroopSharingMatchesAnalyticDroopEquations) {
  for (const double s2 : {2000.0, 4000.0}) {
    const LoadedCase c = loadCaseText(twoInverterCase("IDEAL", 1.0, s2), "two.pbtxt", {}, "two");
    Simulation sim(c);
    const RunResult r = sim.run({});
    ASSERT_EQ(r.exit_code, 0) << r.error;
    std::vector<sync::test::DroopUnit> du(2);
    const double s[2] = {2000.0, s2};
    for (int k = 0; k < 2; ++k) {
      du[k].r_line_ohm = 0.1 * (k + 1);
      du[k].l_line_H = 2e-3 * (k + 1);
      du[k].mp_Hz_per_W = 0.02 * 50.0 / s[k];
      du[k].nq_V_per_var = 0.04 * 110.0 / s[k];
    }
    const double v = 110.0, pp = 800.0, qp = 200.0, s2_load = pp * pp + qp * qp;
    const auto a = sync::test::solveDroop(
        du, {v * v * pp / s2_load, v * v * qp / s2_load / (2.0 * kPi * 50.0), true});
    double p[2], q[2];
    for (int k = 0; k < 2; ++k) {
      const Json& w = windowOf(r.summary, k, "steady");
      p[k] = w.at("p_W").get<double>();
      q[k] = w.at("q_var").get<double>();
      EXPECT_NEAR(p[k], a.p_W[k], 0.002 * s[k]) << "inverter " << k + 1 << " ratings 1:" << s2;
      EXPECT_NEAR(q[k], a.q_var[k], 0.002 * s[k]) << "inverter " << k + 1;
      EXPECT_NEAR(w.at("f_nadir_Hz").get<double>(), a.f_Hz, 1e-4);
    }
    const double share = std::abs(p[0] / s[0] - p[1] / s[1]) / ((p[0] + p[1]) / (s[0] + s[1]));
    EXPECT_LE(share, 0.01);
    const Json& sharing = r.summary.at("sharing").at(0);
    EXPECT_EQ(sharing.at("inverters"), Json::array({"inv1", "inv2"}));
    EXPECT_NEAR(sharing.at("p_error").get<double>(), share, 1e-9);
  }
}

TEST(FrequencyMetrics, NadirAndRocofOfARamp) {
  // f falls at 2 Hz/s from 50 Hz for 0.5 s, then holds at 49 Hz.
  const double dt = 1e-4;
  std::vector<double> f;
  for (int k = 0; k <= 10000; ++k) f.push_back(50.0 - 2.0 * std::min(k * dt, 0.5));
  const auto n = metrics::frequencyNadir(f, dt);
  EXPECT_DOUBLE_EQ(n.f_Hz, 49.0);
  EXPECT_NEAR(n.t_s, 0.5, 1e-12);
  EXPECT_NEAR(metrics::rocof(f, dt, 0.1), 2.0, 1e-9);
  EXPECT_NEAR(metrics::rocof(f, dt, 0.5), 2.0, 1e-9);
  EXPECT_NEAR(metrics::rocof(f, dt, 1.0), 1.0, 1e-9);   // 1 Hz over 1 s
  EXPECT_TRUE(std::isnan(metrics::rocof(f, dt, 2.0)));  // window longer than the record
}

TEST(FrequencyMetrics, RocofOfAFirstOrderStepIsTheSlopeOfTheFirstWindow) {
  // f = 50 - (1 - exp(-t/tau)): the steepest T-long secant is the first one.
  const double dt = 1e-4, tau = 0.2, window = 0.1;
  std::vector<double> f;
  for (int k = 0; k <= 20000; ++k) f.push_back(50.0 - (1.0 - std::exp(-k * dt / tau)));
  EXPECT_NEAR(metrics::rocof(f, dt, window), (1.0 - std::exp(-window / tau)) / window, 1e-9);
  EXPECT_NEAR(metrics::frequencyNadir(f, dt).f_Hz, 50.0 - (1.0 - std::exp(-2.0 / tau)), 1e-12);
}

TEST(FrequencyMetrics, SharingError) {
  const std::vector<double> p = {1000.0, 2100.0}, s = {1000.0, 2000.0};
  // |1 - 1.05| / (3100 / 3000)
  EXPECT_NEAR(metrics::sharingError(p, s), 0.05 / (3100.0 / 3000.0), 1e-15);
  EXPECT_TRUE(
      std::isnan(metrics::sharingError(std::vector<double>{1.0}, std::vector<double>{1.0})));
}

TEST(Decouple, WritesEveryVariantAndIdealAgainstItselfIsZero) {
  testing::TempDir dir;
  const LoadedCase c = loadCaseText(twoInverterCase("AVERAGED", 0.04), "two.pbtxt", {}, "two");
  DecoupleOptions o;
  o.out_dir = (std::filesystem::path(dir.path()) / "dec").string();
  o.quiet = true;
  o.plot = false;
  o.switching_dt_s = 2e-6;
  const DecoupleResult r = runDecouple(c, o);
  ASSERT_EQ(r.exit_code, 0);
  const std::filesystem::path dec = std::filesystem::path(dir.path()) / "dec";
  // summary.json holds what the study returned.
  const Json summary = Json::parse(testing::slurp((dec / "summary.json").string()));
  EXPECT_EQ(jsonText(summary), jsonText(r.summary));
  EXPECT_EQ(summary.at("case").get<std::string>(), "two");
  EXPECT_EQ(summary.at("status").get<std::string>(), "ok");
  const Json& block = summary.at("decoupling");
  EXPECT_EQ(block.at("reference").get<std::string>(), "ideal");
  EXPECT_EQ(block.at("from_s").get<double>(), 0.0);
  EXPECT_EQ(block.at("t_end_s").get<double>(), 0.04);
  std::vector<std::string> names;
  const std::vector<std::string> keys = {"p_nrmsd", "q_nrmsd", "f_nrmsd", "f_rmsd_Hz",
                                         "theta_rmsd_deg"};
  for (const auto& v : block.at("variants")) {
    names.push_back(v.at("name").get<std::string>());
    EXPECT_EQ(v.at("status").get<std::string>(), "ok");
    EXPECT_EQ(v.at("run").get<std::string>(), names.back());
    ASSERT_EQ(v.at("inverters").size(), 2u);
    for (const auto& key : keys) {
      double worst = 0.0;
      for (const auto& i : v.at("inverters")) {
        ASSERT_TRUE(i.at(key).is_number()) << key;
        const double x = i.at(key).get<double>();
        if (names.back() == "ideal")
          EXPECT_EQ(x, 0.0) << key;
        else
          EXPECT_GT(x, 0.0) << names.back() << " " << key;
        worst = std::max(worst, x);
      }
      EXPECT_EQ(v.at("max").at(key).get<double>(), worst) << names.back() << " " << key;
    }
  }
  EXPECT_EQ(names, (std::vector<std::string>{"ideal", "averaged", "switching_ssmc", "switching_smc",
                                             "switching_pi"}));
  // The switching variant with the smallest sum of its worst P and Q deviations.
  std::string closest;
  double best = 0.0;
  for (const auto& v : block.at("variants")) {
    const std::string name = v.at("name").get<std::string>();
    const double score =
        v.at("max").at("p_nrmsd").get<double>() + v.at("max").at("q_nrmsd").get<double>();
    if (name.rfind("switching_", 0) == 0 && (closest.empty() || score < best)) {
      closest = name;
      best = score;
    }
  }
  EXPECT_EQ(block.at("closest_switching_inner_loop").get<std::string>(), closest);
  EXPECT_TRUE(
      std::filesystem::exists(std::filesystem::path(dir.path()) / "dec" / "decoupling.csv"));
  EXPECT_TRUE(std::filesystem::exists(std::filesystem::path(dir.path()) / "dec" / "switching_pi" /
                                      "summary.json"));
}

TEST(Decouple, RefusesACaseWithoutOuterLoops) {
  std::string text = twoInverterCase("IDEAL", 0.04);
  for (std::size_t p; (p = text.find("mode: DROOP")) != std::string::npos;)
    text.replace(p, 11, "mode: NONE");
  text.erase(text.find("probes:"), text.find("windows") - text.find("probes:"));
  const LoadedCase c = loadCaseText(text, "two.pbtxt", {}, "two");
  EXPECT_THROW(runDecouple(c, DecoupleOptions{}), InputError);
}

// f_Hz of a settled droop case against its outer loop's frequency: the shipped two-inverter
// case settles at 49.418 Hz (0.8-1.0 s) and 49.141 Hz (1.8-2.0 s), where the outer loops' f is
// constant (its window minimum, f_nadir_Hz, is that value). The space-vector frequency of u_o,
// and of the buses' voltages, agree with it to 1e-6 Hz (measured 1e-11 Hz), 2e-6 of the droop
// deviation; the previous metric read 4.6 mHz high there (7 % of the deviation).
TEST(OuterLoopCases, SettledDroopFrequencyMetricIsTheOuterLoops) {
  const RunResult r = runCase(
      loadCaseFile(std::string(MG_SOURCE_DIR) + "/cases/microgrid/two_inverter_sharing.pbtxt", {}),
      {"", true, false});
  ASSERT_EQ(r.exit_code, 0) << r.error;
  int checked = 0;
  for (const auto& inv : r.summary.at("inverters")) {
    for (const auto& w : inv.at("windows")) {
      const std::string name = w.at("name").get<std::string>();
      if (name != "steady" && name != "steady2") continue;
      const double f_outer = w.at("f_nadir_Hz").get<double>();
      EXPECT_LT(std::abs(f_outer - 50.0), 1.0) << name;  // a droop deviation to measure
      EXPECT_NEAR(w.at("f_Hz").get<double>(), f_outer, 1e-6) << name;
      for (const auto& bus : r.summary.at("buses"))
        for (const auto& bw : bus.at("windows"))
          if (bw.at("name") == name) {
            EXPECT_NEAR(bw.at("f_Hz").get<double>(), f_outer, 1e-6);
          }
      ++checked;
    }
  }
  EXPECT_EQ(checked, 4);
}

}  // namespace
}  // namespace mg::cases
