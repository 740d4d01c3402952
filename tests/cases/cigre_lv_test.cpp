// The CIGRE LV residential feeder with its MV grid and Dyn11 transformer
// (cases/microgrid/cigre_lv_grid_islanding.pbtxt, docs/microgrid_cases.md section 7):
//   - its steady start, grid-connected without the inverters, against an independent load flow of
//     the same data (tests/data/cigre_lv/reference_load_flow.py, which SOURCE.md's own sweep
//     agrees with to its four digits);
//   - the shipped case's physics: the LV fault's zero sequence stays on the LV side of the delta,
//     the island takes the load with P shared by rating, the single-phase load draws on its phase
//     only and the constant-power law, and the island rides through its own SLG fault.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

#include "cases/build.h"
#include "cases/case_loader.h"
#include "cases/json.h"

namespace mg::cases {
namespace {

const std::string kCase = "cases/microgrid/cigre_lv_grid_islanding.pbtxt";

std::string caseText() {
  std::ifstream in(std::string(MG_SOURCE_DIR) + "/" + kCase);
  std::stringstream s;
  s << in.rdbuf();
  EXPECT_FALSE(s.str().empty()) << kCase;
  return s.str();
}

// The case without its inverters (multi-line blocks), events, windows, probes and the switched
// single-phase load, run for two cycles with one window over the first.
std::string gridOnly() {
  const std::string text = caseText();
  std::istringstream in(text);
  std::string line, out;
  int depth = 0;  // inside an inverters { ... } block
  const std::regex dropped(R"(^\s*(events|windows|probes|solver)\b|step_R12_b|inverters\s*\{)");
  while (std::getline(in, line)) {
    const bool starts = std::regex_search(line, std::regex(R"(^\s*inverters\s*\{)"));
    if (starts || depth > 0) {
      for (const char c : line) depth += c == '{' ? 1 : c == '}' ? -1 : 0;
      continue;
    }
    if (!std::regex_search(line, dropped)) out += line + "\n";
  }
  out += "solver { dt_s: 20e-6 t_end_s: 0.04 }\n";
  out += "probes: \"breaker:S1:i\"\n";
  out += "windows { name: \"first\" t0_s: 0 t1_s: 0.02 }\n";
  return out;
}

const Json& byName(const Json& list, const std::string& name) {
  for (const auto& e : list)
    if (e["name"] == name) return e;
  ADD_FAILURE() << name << " not found";
  static const Json kNull;
  return kNull;
}

RunResult run(const std::string& text) {
  Simulation sim(loadCaseText(text, "cigre.pbtxt", {}, "x"));
  RunResult r = sim.run({"", true, false});
  EXPECT_EQ(r.exit_code, 0) << r.error;
  return r;
}

// The load flow of the steady start (solver.init STEADY_STATE, the default with a grid source)
// holds the six constant-power loads (ZIP p = 1) at their P and Q: the bus voltages of the first
// cycle against the reference's. Tolerance 1e-6 pu: the stepped network sees each reactance
// warped by (w dt)^2 / 12 = 3.3e-6 (network/phasor.h), on an X share of about a third of a 9 %
// drop: 1e-7; the 1e-4 ohm of the closed breaker S1 moves the 20 kV side by 1e-7; the ZIP loads'
// extrapolation is exact at 50 Hz (network/zip_load.h; the linear one put R15 3e-6 off). The
// reference solves to 1e-12 V. P into R0 (breaker S1) to 1e-6 relative likewise; Q to 5e-6: the
// loads' own reactances are warped by 3.3e-6 too, which turns each load's Q/P by as much
// (measured 2.7e-6).
TEST(CigreLv, GridConnectedSteadyStartMatchesAnIndependentLoadFlow) {
  const RunResult r = run(gridOnly());
  const double v_base = 400.0 / std::sqrt(3.0);
  const struct {
    const char* bus;
    double v_pu;
  } kReference[] = {{"R1", 0.9769501319808496},
                    {"R10", 0.9273373037038386},
                    {"R15", 0.9126581145308279},
                    {"R18", 0.9195989695063939}};
  for (const auto& ref : kReference) {
    const Json& w = byName(byName(r.summary["buses"], ref.bus)["windows"], "first");
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(w["v_rms_V"][k].get<double>() / v_base, ref.v_pu, 1e-6) << ref.bus << " " << k;
  }
  const Json& s1 = byName(byName(r.summary["branches"], "S1")["windows"], "first");
  EXPECT_NEAR(s1["p_W"].get<double>(), 398303.753, 398303.753 * 1e-6);
  EXPECT_NEAR(s1["q_var"].get<double>(), 144802.242, 144802.242 * 5e-6);
}

class CigreLvCase : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { result_ = new RunResult(run(caseText())); }
  static void TearDownTestSuite() {
    delete result_;
    result_ = nullptr;
  }
  static const Json& window(const char* list, const char* element, const char* name) {
    return byName(byName(result_->summary[list], element)["windows"], name);
  }
  static RunResult* result_;
};
RunResult* CigreLvCase::result_ = nullptr;

// The ok verdict: no finding in any window (the faults' windows are not steady ones).
TEST_F(CigreLvCase, RunsOkAndHealthy) {
  EXPECT_EQ(result_->summary["status"], "ok");
  EXPECT_EQ(result_->summary["health"]["verdict"], "ok");
}

// The SLG fault on the LV side, grid-connected: its zero-sequence current (a third of its
// current, 650 A) returns through the yn star point and circulates in the delta; none reaches
// the 20 kV lines. The HV i0 is rounding (3e-9 A against an HV current of 17 A); bound 1e-6 A.
TEST_F(CigreLvCase, LvFaultZeroSequenceStaysOnTheLvSide) {
  const Json& f = window("faults", "slg_R13", "fault_connected");
  EXPECT_GT(f["i0_A"].get<double>(), 500.0);
  const Json& hv = window("branches", "S1", "fault_connected");
  EXPECT_GT(hv["i1_A"].get<double>(), 10.0);
  EXPECT_LT(hv["i0_A"].get<double>(), 1e-6);
}

// Islanded, the three droop units carry the feeder in proportion to their ratings (2 % droop on
// each: equal P/S_n in steady state; 1e-6, the sharing error of a settled droop island is
// rounding), and the frequency settles at f* - m_p (P - P*) of each.
TEST_F(CigreLvCase, IslandSharesByRating) {
  for (const auto& s : result_->summary["sharing"])
    if (s["window"] == "islanded") {
      EXPECT_LT(s["p_error"].get<double>(), 1e-6);
    }
  const double p1 = window("inverters", "gfm_R1", "islanded")["p_W"].get<double>();
  const double p15 = window("inverters", "gfm_R15", "islanded")["p_W"].get<double>();
  const double p18 = window("inverters", "gfm_R18", "islanded")["p_W"].get<double>();
  EXPECT_NEAR(p1 / 250e3, p15 / 125e3, 1e-6);
  EXPECT_NEAR(p1 / 250e3, p18 / 125e3, 1e-6);
  // The droop law of gfm_R1: f = 50 - 0.02 * 50 (P - P*) / S_n, P* = 100 kW.
  const double f = window("inverters", "gfm_R1", "islanded")["f_Hz"].get<double>();
  EXPECT_NEAR(f, 50.0 - 1.0 * (p1 - 100e3) / 250e3, 2e-3);
  // The MV side carries nothing once S1 is open (the open breaker's 1e8 ohm).
  EXPECT_LT(window("branches", "S1", "islanded")["i1_A"].get<double>(), 1e-3);
}

// The single-phase load on phase b draws on phase b only, at its constant-power law: 10 kW within
// 1 % (the ZIP law's error at the island's 49.6 Hz, network/zip_load.h) and 3287 var within 2 %
// (its impedance's reactance is set at f_nominal: 0.8 % lower at 49.6 Hz, which turns Q/P by as
// much), and it unbalances the LV voltages (negative sequence at R12 above 0.1 %).
TEST_F(CigreLvCase, SinglePhaseLoadStepIsUnbalancedAtItsLaw) {
  const Json& w = window("branches", "step_R12_b", "single_phase_step");
  EXPECT_EQ(w["p_phase_W"][0].get<double>(), 0.0);
  EXPECT_EQ(w["p_phase_W"][2].get<double>(), 0.0);
  EXPECT_NEAR(w["p_phase_W"][1].get<double>(), 10000.0, 100.0);
  EXPECT_NEAR(w["q_phase_var"][1].get<double>(), 3287.0, 66.0);
  EXPECT_GT(window("buses", "R12", "single_phase_step")["unbalance"].get<double>(), 1e-3);
  EXPECT_LT(window("buses", "R12", "islanded")["unbalance"].get<double>(), 1e-4);
}

// The island rides through its own SLG fault: current limited (each unit's peak within 1 % of
// its limit, 1.5 times its rated peak current), and back to the pre-fault P within 0.1 %.
TEST_F(CigreLvCase, IslandRidesThroughItsSlgFault) {
  const struct {
    const char* name;
    double s_VA;
  } kUnits[] = {{"gfm_R1", 250e3}, {"gfm_R15", 125e3}, {"gfm_R18", 125e3}};
  for (const auto& u : kUnits) {
    const double limit = 1.5 * std::sqrt(2.0) * u.s_VA / (3 * 230.0);
    EXPECT_NEAR(window("inverters", u.name, "fault_islanded")["i_peak_A"].get<double>(), limit,
                0.01 * limit)
        << u.name;
    const double before = window("inverters", u.name, "single_phase_step")["p_W"].get<double>();
    const double after = window("inverters", u.name, "post_fault_islanded")["p_W"].get<double>();
    EXPECT_NEAR(after, before, 1e-3 * before) << u.name;
  }
}

}  // namespace
}  // namespace mg::cases
