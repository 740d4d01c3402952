// The `decouple` study (cases/decouple.h) on faults, failing variants and many inverters: the
// compared span ends at a case's first fault, a variant that cannot run is reported with null
// deviations while the others are compared, and above kAggregateAbove inverters decoupling.csv
// holds the spread across inverters, checked against the per-inverter figures of summary.json.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "cases/case_loader.h"
#include "cases/decouple.h"
#include "cases/generate.h"
#include "cases/outer_loop_params.h"
#include "core/error.h"
#include "test_dir.h"

namespace mg::cases {
namespace {

namespace fs = std::filesystem;

// Two droop inverters on a pcc load (outer_loop_test.cpp's case), `extra` appended.
std::string twoDroop(double t_end, const std::string& extra) {
  return R"(
solver { dt_s: 20e-6 t_end_s: )" +
         std::to_string(t_end) + R"( }
buses { name: "b1" v_ll_rms_V: 190.52558883257652 }
buses { name: "b2" v_ll_rms_V: 190.52558883257652 }
buses { name: "pcc" v_ll_rms_V: 190.52558883257652 }
lines { name: "l1" from: "b1" to: "pcc" length_km: 1 r1_ohm_per_km: 0.1 x1_ohm_per_km: 0.6283185307179586 }
lines { name: "l2" from: "b2" to: "pcc" length_km: 2 r1_ohm_per_km: 0.1 x1_ohm_per_km: 0.6283185307179586 }
loads { name: "load" bus: "pcc" p_W: 2400 q_var: 600 arrangement: SERIES }
inverters { name: "inv1" bus: "b1" fidelity: AVERAGED sampling { t_di_s: 20e-6 }
  current_limit { i_peak_A: 30 }
  outer_loop { mode: DROOP s_rated_VA: 2000 droop { p_droop_pct: 2 q_droop_pct: 4 } } }
inverters { name: "inv2" bus: "b2" fidelity: AVERAGED sampling { t_di_s: 20e-6 }
  current_limit { i_peak_A: 30 }
  outer_loop { mode: DROOP s_rated_VA: 2000 droop { p_droop_pct: 2 q_droop_pct: 4 } } }
probes: "outer:inv1:P"
)" + extra;
}

Json slurpJson(const fs::path& p) { return Json::parse(testing::slurp(p.string())); }

const Json& variantOf(const Json& summary, const std::string& name) {
  for (const auto& v : summary.at("decoupling").at("variants"))
    if (v.at("name").get<std::string>() == name) return v;
  ADD_FAILURE() << "no variant " << name;
  return summary;
}

// A CSV as columns by header name.
std::map<std::string, std::vector<double>> readCsv(const fs::path& p) {
  std::ifstream in(p);
  std::string line;
  std::getline(in, line);
  std::vector<std::string> names;
  std::stringstream h(line);
  for (std::string cell; std::getline(h, cell, ',');) names.push_back(cell);
  std::map<std::string, std::vector<double>> cols;
  while (std::getline(in, line)) {
    std::stringstream r(line);
    std::size_t c = 0;
    for (std::string cell; std::getline(r, cell, ','); ++c)
      cols[names.at(c)].push_back(cell.empty() ? NAN : std::stod(cell));
  }
  return cols;
}

// The traces of the ideal and averaged variants of `c`, as the study runs them.
std::pair<OuterTrace, OuterTrace> idealAndAveraged(const LoadedCase& c) {
  const double period = toOuterLoopsParams(c.spec).ts_s;
  std::vector<OuterTrace> out;
  for (const auto& v : decoupleVariants()) {
    if (v.name != "ideal" && v.name != "averaged") continue;
    LoadedCase lc;
    lc.spec = variantCase(c.spec, v, 1e-6);
    lc.path = c.path;
    Simulation sim(lc);
    sim.traceOuterLoops(period);
    sim.run(RunOptions{});
    out.push_back(sim.outerTrace());
  }
  return {out.at(0), out.at(1)};
}

// A fault ends the compared span at its application: the ideal reference has no current limit,
// so it would feed the fault unlimited. The study's deviation is the rms over [0, t_fault) of
// the same case without the fault (the runs agree until the fault: it is open until applied),
// computed here by outerDeviation from separately run traces; over the whole run (to t_end)
// the deviation is far larger (the fault's unlimited ideal current).
TEST(DecoupleFaults, ComparesUpToTheFirstFault) {
  testing::TempDir dir;
  const std::string fault =
      "faults { name: \"f1\" bus: \"pcc\" kind: LLG phases: \"ab\" r_fault_ohm: 0.5 }\n"
      "events { t_s: 0.03 fault_apply: \"f1\" }\nevents { t_s: 0.04 fault_clear: \"f1\" }\n";
  const LoadedCase faulted = loadCaseText(twoDroop(0.06, fault), "two.pbtxt", {}, "two");
  DecoupleOptions o;
  o.out_dir = (fs::path(dir.path()) / "dec").string();
  o.quiet = true;
  o.only = {"averaged"};
  const DecoupleResult r = runDecouple(faulted, o);
  ASSERT_EQ(r.exit_code, 0);
  const Json s = slurpJson(fs::path(o.out_dir) / "summary.json");
  EXPECT_EQ(s.at("decoupling").at("to_s").get<double>(), 0.03);
  ASSERT_EQ(s.at("decoupling").at("notes").size(), 1u);

  const auto [ref, avg] = idealAndAveraged(faulted);
  const Json& v = variantOf(s, "averaged");
  for (int i = 0; i < 2; ++i) {
    const double df = 0.02 * 50.0;
    const Deviation pre = outerDeviation(ref, avg, i, 2000.0, df, 0.0, 0.03);
    const Deviation all = outerDeviation(ref, avg, i, 2000.0, df, 0.0);
    const Json& inv = v.at("inverters").at(static_cast<std::size_t>(i));
    // The same runs, so the same figure to rounding; 1e-9 relative is 1e4 x that.
    EXPECT_NEAR(inv.at("p_nrmsd").get<double>(), pre.p_nrmsd, 1e-9 * pre.p_nrmsd);
    EXPECT_NEAR(inv.at("f_rmsd_Hz").get<double>(), pre.f_rmsd_Hz, 1e-9 * pre.f_rmsd_Hz);
    EXPECT_GT(all.p_nrmsd, 10.0 * pre.p_nrmsd) << "the fault should dominate the whole run";
  }
  // --from at or after the fault compares nothing: refused before anything runs.
  o.from_s = 0.03;
  o.out_dir = (fs::path(dir.path()) / "dec2").string();
  EXPECT_THROW(runDecouple(faulted, o), InputError);
  EXPECT_FALSE(fs::exists(o.out_dir));
}

// A PWM carrier of 80 kHz is valid for the case's SSMC units (they do not use it) but not for
// the switching PI variant (at most 1 / (2 t_di) = 50 kHz): switching_pi cannot run and is
// reported failed with its error and null deviations, the averaged variant is run and compared,
// the study's status is failed and its exit code 1.
TEST(DecoupleFaults, AFailingVariantIsReportedAndTheOthersComplete) {
  testing::TempDir dir;
  std::string text = twoDroop(0.03, "");
  for (std::size_t p = 0; (p = text.find("sampling { t_di_s: 20e-6 }", p)) != std::string::npos;
       p += 30)
    text.insert(p, "pwm { f_carrier_Hz: 80000 } ");
  const LoadedCase c = loadCaseText(text, "two.pbtxt", {}, "two");
  DecoupleOptions o;
  o.out_dir = (fs::path(dir.path()) / "dec").string();
  o.quiet = true;
  o.switching_dt_s = 2e-6;
  o.only = {"averaged", "switching_pi"};
  const DecoupleResult r = runDecouple(c, o);
  EXPECT_EQ(r.exit_code, 1);
  const Json s = slurpJson(fs::path(o.out_dir) / "summary.json");
  EXPECT_EQ(s.at("status").get<std::string>(), "failed");
  const Json& pi = variantOf(s, "switching_pi");
  EXPECT_EQ(pi.at("status").get<std::string>(), "failed");
  EXPECT_NE(pi.at("error").get<std::string>().find("pwm.f_carrier_Hz"), std::string::npos)
      << pi.at("error");
  EXPECT_FALSE(fs::exists(fs::path(o.out_dir) / "switching_pi"));  // it did not run
  EXPECT_FALSE(pi.contains("run"));
  ASSERT_EQ(pi.at("inverters").size(), 2u);
  for (const auto& inv : pi.at("inverters"))
    for (const char* key : {"p_nrmsd", "q_nrmsd", "f_nrmsd", "f_rmsd_Hz", "theta_rmsd_deg"})
      EXPECT_TRUE(inv.at(key).is_null()) << key;
  EXPECT_TRUE(pi.at("max").at("p_nrmsd").is_null());
  const Json& avg = variantOf(s, "averaged");
  EXPECT_EQ(avg.at("status").get<std::string>(), "ok");
  EXPECT_GT(avg.at("inverters").at(0).at("p_nrmsd").get<double>(), 0.0);
  EXPECT_TRUE(s.at("decoupling").at("closest_switching_inner_loop").is_null());
  EXPECT_TRUE(fs::exists(fs::path(o.out_dir) / "decoupling.csv"));
  EXPECT_FALSE(fs::exists(fs::path(o.out_dir) / "plots"));  // no --plot
}

TEST(DecoupleSpread, MinMedianMaxOfKnownSets) {
  EXPECT_EQ(minMedianMax({3.0, -1.0, 2.0}), (std::array<double, 3>{-1.0, 2.0, 3.0}));
  EXPECT_EQ(minMedianMax({4.0, 1.0, 3.0, 2.0}), (std::array<double, 3>{1.0, 2.5, 4.0}));
  EXPECT_EQ(minMedianMax({5.0}), (std::array<double, 3>{5.0, 5.0, 5.0}));
}

// 20 generated inverters (more than kAggregateAbove): decoupling.csv holds the spread across
// them and the worst inverter's signals. Checked against summary.json: the worst inverter named
// there has the largest p_nrmsd; the rms of its CSV deviation over the compared span is that
// p_nrmsd (to the CSV's 10 significant digits); its deviation lies in [min, max] at every sample.
TEST(DecoupleSpread, ManyInvertersGiveTheSpreadAndTheWorst) {
  testing::TempDir dir;
  RadialOptions g;
  g.inverters = 20;
  g.seed = 7;
  g.fidelity = "AVERAGED";
  g.dt_s = 20e-6;
  g.t_end_s = 0.03;
  const LoadedCase c =
      loadCaseText(printCase(generateRadial(g), {}, "test"), "radial20.pbtxt", {}, "radial20");
  DecoupleOptions o;
  o.out_dir = (fs::path(dir.path()) / "dec").string();
  o.quiet = true;
  o.only = {"averaged"};
  ASSERT_EQ(runDecouple(c, o).exit_code, 0);
  const Json s = slurpJson(fs::path(o.out_dir) / "summary.json");
  const Json& v = variantOf(s, "averaged");
  ASSERT_EQ(v.at("inverters").size(), 20u);
  const std::string worst = v.at("worst_inverter").at("P").get<std::string>();
  double worst_p = 0.0, s_n = 0.0;
  for (const auto& inv : v.at("inverters"))
    if (inv.at("name").get<std::string>() == worst) worst_p = inv.at("p_nrmsd").get<double>();
  EXPECT_EQ(worst_p, v.at("max").at("p_nrmsd").get<double>());
  for (const auto& m : c.spec.inverters())
    if (m.name() == worst) s_n = m.outer_loop().s_rated_va();

  auto cols = readCsv(fs::path(o.out_dir) / "decoupling.csv");
  EXPECT_EQ(cols.size(), 1u + 3 * 3 + 3 * 2);  // t_s, the spread, the worst signals
  const auto& t = cols.at("t_s");
  const auto& lo = cols.at("averaged_dP_pu_min");
  const auto& med = cols.at("averaged_dP_pu_median");
  const auto& hi = cols.at("averaged_dP_pu_max");
  const auto& pv = cols.at("averaged_" + worst + "_P_W");
  const auto& pr = cols.at("ideal_" + worst + "_P_W");
  double sum = 0.0;
  for (std::size_t k = 0; k < t.size(); ++k) {
    const double d = (pv[k] - pr[k]) / s_n;
    const double slack = 1e-9 * std::abs(pr[k]) / s_n;  // the CSV's 10 digits of P
    EXPECT_LE(lo[k], med[k]);
    EXPECT_LE(med[k], hi[k]);
    EXPECT_GE(d, lo[k] - slack) << k;
    EXPECT_LE(d, hi[k] + slack) << k;
    sum += d * d;
  }
  const double rms = std::sqrt(sum / static_cast<double>(t.size()));
  // rms of differences of 10-digit values: the P values' rounding 5e-11 x 2 kW against a
  // deviation of about 1e-5 x S_n leaves 1e-5 relative; 1e-3 is safe, and a wrong inverter,
  // span or normalisation moves it by far more.
  EXPECT_NEAR(rms, worst_p, 1e-3 * worst_p);
}

// cases/microgrid/radial20_droop.pbtxt (the golden radial20_droop_decouple, the 20-unit table of
// docs/microgrid_cases.md) is exactly what `microgrid generate radial --inverters 20 --seed 7`
// prints, so the doc's command regenerates it.
TEST(DecoupleSpread, ShippedTwentyUnitFeederIsTheGeneratorsOutput) {
  RadialOptions g;
  g.inverters = 20;
  g.seed = 7;
  EXPECT_EQ(printCase(generateRadial(g), {}, "microgrid generate radial"),
            testing::slurp(std::string(MG_SOURCE_DIR) + "/cases/microgrid/radial20_droop.pbtxt"));
}

}  // namespace
}  // namespace mg::cases
