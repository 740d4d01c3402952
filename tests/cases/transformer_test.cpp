// Transformers as a case element (cases/kinds/transformer.cpp): validation with each problem's
// file:line:col, the grounding rule of the vector groups, the xfmr probes against a hand-computed
// phasor solution, and steady starts through a transformer (grid-fed and inverter-fed).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <regex>
#include <sstream>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "cases/build.h"
#include "cases/case_loader.h"
#include "core/error.h"

namespace mg::cases {
namespace {

using Complex = std::complex<double>;
constexpr double kPi = std::numbers::pi;

// A 20 kV grid and a 400 V bus; the transformer is added on line 6.
const std::string kBase = R"pb(solver { dt_s: 20e-6 t_end_s: 0.04 }
buses { name: "mv" v_ll_rms_V: 20000 }
buses { name: "lv" v_ll_rms_V: 400 }
sources { name: "grid" bus: "mv" }
loads { name: "ld" bus: "lv" p_W: 300000 q_var: 100000 }
)pb";

struct Problem {
  int line = 0, col = 0;
  std::string message;
  bool operator==(const Problem& o) const {
    return line == o.line && col == o.col && message == o.message;
  }
};
std::ostream& operator<<(std::ostream& o, const Problem& p) {
  return o << p.line << ":" << p.col << ": " << p.message;
}

// The problems of a case, each split into its line, column and message.
std::vector<Problem> problemsOf(const std::string& text) {
  std::vector<Problem> out;
  try {
    loadCaseText(text, "case.pbtxt", {}, "case");
  } catch (const InputError& e) {
    const std::regex where(R"(^case\.pbtxt:(\d+):(\d+): (.*)$)");
    for (const std::string& p : e.problems()) {
      std::smatch m;
      if (!std::regex_match(p, m, where)) {
        ADD_FAILURE() << "no file:line:col in: " << p;
        continue;
      }
      out.push_back({std::stoi(m[1]), std::stoi(m[2]), m[3]});
    }
  }
  return out;
}

// The 1-based column of `field` (followed by ':') in line `line` (1-based) of `text`.
int colOf(const std::string& text, int line, const std::string& field) {
  std::istringstream in(text);
  std::string l;
  for (int k = 0; k < line; ++k) std::getline(in, l);
  const auto at = l.find(field + ":");
  EXPECT_NE(at, std::string::npos) << field << " not on line " << line;
  return static_cast<int>(at) + 1;
}

// Each problem once, at its field: v2_ll_rms_V, which would default to the voltage of the bus
// that does not exist, is not reported besides the bus.
TEST(TransformerCase, EveryBadFieldIsReportedAtItsPosition) {
  const std::string t =
      "transformers { name: \"t1\" from: \"mv\" to: \"nowhere\" s_rated_VA: -1 "
      "uk_pct: 100 pcu_W: -5 i0_pct: -1 p0_W: -2 tap_pu: 1.5 }\n";
  const std::string text = kBase + t;
  const std::string who = "transformer 't1': field ";
  const std::vector<Problem> want = {
      {6, colOf(text, 6, "to"), who + "to: no bus 'nowhere' (buses: mv, lv)"},
      {6, colOf(text, 6, "s_rated_VA"), who + "s_rated_VA must be > 0 (got -1)"},
      {6, colOf(text, 6, "uk_pct"), who + "uk_pct must be in (0, 100) (got 100)"},
      {6, colOf(text, 6, "pcu_W"), who + "pcu_W must be >= 0 (got -5)"},
      {6, colOf(text, 6, "i0_pct"), who + "i0_pct must be >= 0 (got -1)"},
      {6, colOf(text, 6, "p0_W"), who + "p0_W must be >= 0 (got -2)"},
      {6, colOf(text, 6, "tap_pu"), who + "tap_pu must be in (0.5, 1.5) (got 1.5)"},
  };
  EXPECT_EQ(problemsOf(text), want);
}

TEST(TransformerCase, NameplateBoundsAndBusVoltagesAreChecked) {
  // Line 6: copper losses above the short-circuit power (4 % of 500 kVA = 20 kW), no-load losses
  // above the no-load power (1 % = 5 kW), and winding 1 rated at 400 V on the 20 kV bus.
  // Line 7: both windings on one bus, and a duplicate name.
  const std::string text =
      kBase +
      "transformers { name: \"t1\" from: \"mv\" to: \"lv\" v1_ll_rms_V: 400 s_rated_VA: 500e3 "
      "uk_pct: 4 pcu_W: 20000 i0_pct: 1 p0_W: 6000 }\n"
      "transformers { name: \"ld\" from: \"lv\" to: \"lv\" s_rated_VA: 1e5 uk_pct: 4 }\n";
  const std::string who = "transformer 't1': field ";
  const std::vector<Problem> want = {
      {6, colOf(text, 6, "v1_ll_rms_V"),
       who + "v1_ll_rms_V = 400 V is 0.02 times the nominal voltage of its bus 'mv' (field from, "
             "v_ll_rms_V = 20000 V), more than a factor 1.2 either way (are from and to swapped, "
             "or is it the wrong bus?)"},
      {6, colOf(text, 6, "pcu_W"),
       who + "pcu_W = 20000 W must be < uk_pct/100 s_rated_VA = 20000 W (the copper losses at "
             "rated current are part of the short-circuit apparent power)"},
      {6, colOf(text, 6, "p0_W"),
       who + "p0_W = 6000 W must be <= i0_pct/100 s_rated_VA = 5000 W (the no-load losses are "
             "part of the no-load apparent power)"},
      {7, colOf(text, 7, "name"),
       "transformer 'ld': field name 'ld' is already used by load 'ld' (case.pbtxt:5:" +
           std::to_string(colOf(text, 5, "name")) + ")"},
      {7, colOf(text, 7, "to"), "transformer 'ld': fields from and to are the same bus 'lv'"},
  };
  EXPECT_EQ(problemsOf(text), want);
}

// A series impedance the solve cannot resolve (issue 12) is refused at uk_pct: 10 TVA at 0.1 %
// is 5e-9 ohm at the network step next to 327 V peak, below the 3.3e-8 ohm bound.
TEST(TransformerCase, UnresolvableSeriesImpedanceIsRefusedAtUk) {
  const std::string text = kBase +
                           "transformers { name: \"t1\" from: \"mv\" to: \"lv\" s_rated_VA: "
                           "1e13 uk_pct: 0.1 }\n";
  const std::vector<Problem> p = problemsOf(text);
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0].line, 6);
  EXPECT_EQ(p[0].col, colOf(text, 6, "uk_pct"));
  EXPECT_EQ(p[0].message.rfind("transformer 't1': its series impedance per leg referred to "
                               "winding 2 (R_s + 2 L_s / dt_s, from uk_pct, pcu_W, s_rated_VA and "
                               "v2_ll_rms_V) is ",
                               0),
            0u)
      << p[0];
  EXPECT_NE(p[0].message.find("; raise uk_pct or lower s_rated_VA"), std::string::npos) << p[0];
}

// A YN or yn winding grounds its bus; a D winding does not, and no ground crosses a transformer
// otherwise. A 400 V source grounds lv; the 20 kV side has only the transformer and a delta
// load: floating through a Dyn11's delta or a Dd0, grounded by a YNyn0's YN winding.
TEST(TransformerCase, OnlyAnEarthedStarGroundsItsBus) {
  const std::string base = R"pb(solver { dt_s: 20e-6 t_end_s: 0.04 }
buses { name: "mv" v_ll_rms_V: 20000 }
buses { name: "lv" v_ll_rms_V: 400 }
sources { name: "gen" bus: "lv" }
loads { name: "ld" bus: "mv" p_W: 30000 connection: DELTA }
)pb";
  const auto with = [&](const std::string& group) {
    return base + "transformers { name: \"t1\" from: \"mv\" to: \"lv\" vector_group: " + group +
           " s_rated_VA: 1e5 uk_pct: 4 i0_pct: 1 }\n";
  };
  const std::vector<Problem> floating = {
      {2, 1,
       "bus 'mv' has no path to ground (add a source, an inverter, a grounded load or line "
       "capacitance)"}};
  EXPECT_EQ(problemsOf(with("DYN11")), floating);
  EXPECT_EQ(problemsOf(with("DD0")), floating);
  EXPECT_EQ(problemsOf(with("YYN0")), floating);
  EXPECT_TRUE(problemsOf(with("YNYN0")).empty());
  // The yn winding grounds a 400 V network that only the transformer feeds; a Dd0 does not.
  const std::string fed = R"pb(solver { dt_s: 20e-6 t_end_s: 0.04 }
buses { name: "mv" v_ll_rms_V: 20000 }
buses { name: "lv" v_ll_rms_V: 400 }
sources { name: "grid" bus: "mv" }
loads { name: "ld" bus: "lv" p_W: 30000 connection: DELTA }
)pb";
  const auto fed_by = [&](const std::string& group) {
    return fed + "transformers { name: \"t1\" from: \"mv\" to: \"lv\" vector_group: " + group +
           " s_rated_VA: 1e5 uk_pct: 4 i0_pct: 1 }\n";
  };
  EXPECT_TRUE(problemsOf(fed_by("DYN11")).empty());
  EXPECT_EQ(problemsOf(fed_by("DD0")),
            (std::vector<Problem>{{3, 1,
                                   "bus 'lv' has no path to ground (add a source, an inverter, a "
                                   "grounded load or line capacitance)"}}));
}

// A probe's value after each step, for `steps` steps from the start.
struct Recorded {
  std::vector<std::string> columns;
  std::vector<std::vector<double>> x;  // [channel][step - 1]
};
Recorded record(Simulation& sim, const std::vector<std::string>& probes, int steps) {
  Recorded r;
  std::vector<const double*> src;
  for (const auto& p : probes)
    for (const auto& [column, ptr] : sim.channels(p)) {
      r.columns.push_back(column);
      src.push_back(ptr);
    }
  r.x.assign(src.size(), {});
  sim.start({"", true, false});
  for (int n = 1; n <= steps; ++n) {
    sim.advance(n);
    for (std::size_t c = 0; c < src.size(); ++c) r.x[c].push_back(*src[c]);
  }
  sim.finish();
  return r;
}

// The complex amplitude X of x(t) = |X| cos(w t + arg X) over one cycle of samples x[from ..
// from + n) taken at t = (k + 1) dt.
Complex phasor(const std::vector<double>& x, int from, int n, double dt, double w) {
  Complex s = 0.0;
  for (int k = from; k < from + n; ++k) s += x[k] * std::exp(Complex(0.0, -w * (k + 1) * dt));
  return 2.0 / n * s;
}

double rms(const std::vector<double>& x, int from, int n) {
  double s = 0.0;
  for (int k = from; k < from + n; ++k) s += x[k] * x[k];
  return std::sqrt(s / n);
}

// A Dyn11 20/0.4 kV 500 kVA transformer (no magnetising branch, so that the currents of the two
// sides are tied by the ratio alone) feeding a 300 kW + 100 kvar load, from a steady start.
// Checked against the positive-sequence circuit worked by hand: the emf E_A behind the source's
// r, referred to 400 V by (V2/V1) and shifted +30 degrees, drives I_a through R_s + j X_s and
// the load's R || j X; the 20 kV line current is I_A = (I_a - I_c) / n = I_a (V2/V1) e^{-j30}.
// Tolerance 5e-6 relative (magnitudes) and 5e-6 rad: the trapezoidal rule warps every reactance
// by (w dt)^2 / 12 = 3.3e-6 at 20 us, which the hand solution does not (measured: 3.3e-7 and
// 9.1e-7 rad in the currents, 1.7e-9 and 8.2e-8 rad in the voltage).
TEST(TransformerCase, ProbesMatchTheHandPhasorsThroughADyn11) {
  const double s_va = 500e3, uk = 0.04, pcu = 5250, v1 = 20000, v2 = 400, p = 300e3, q = 100e3;
  const double r_src = 1e-3, f = 50, w = 2 * kPi * f, dt = 20e-6;
  const std::string text =
      kBase +
      "transformers { name: \"t1\" from: \"mv\" to: \"lv\" vector_group: DYN11 s_rated_VA: 500e3 "
      "uk_pct: 4 pcu_W: 5250 }\n"
      "probes: \"xfmr:t1:i1\" probes: \"xfmr:t1:i2\" probes: \"xfmr:t1:tap\"\n";
  Simulation sim(loadCaseText(text, "case.pbtxt", {}, "x"));
  const int cycle = static_cast<int>(std::lround(1 / (f * dt)));
  const Recorded r = record(sim, {"xfmr:t1:i1", "xfmr:t1:i2", "xfmr:t1:tap", "bus:lv:v"}, cycle);
  ASSERT_EQ(r.columns, (std::vector<std::string>{"t1_i1_a_A", "t1_i1_b_A", "t1_i1_c_A", "t1_i2_a_A",
                                                 "t1_i2_b_A", "t1_i2_c_A", "t1_tap_pu", "lv_v_a_V",
                                                 "lv_v_b_V", "lv_v_c_V"}));
  EXPECT_EQ(r.x[6].front(), 1.0);

  // By hand, per phase on the 400 V side (star equivalents, peak phasors, cos reference).
  const double ratio = v2 / v1, r_pu = pcu / s_va, x_pu = std::sqrt(uk * uk - r_pu * r_pu);
  const double z_base2 = v2 * v2 / s_va;
  const Complex z_s(r_pu * z_base2, x_pu * z_base2);
  const Complex z_load = 1.0 / (p / (v2 * v2) + Complex(0, -q / (v2 * v2)));
  const Complex e_a = std::polar(std::sqrt(2.0 / 3.0) * v1, -kPi / 2);  // sin(w t)
  const Complex shift = std::polar(1.0, kPi / 6);
  const Complex i_a = e_a * ratio * shift / (z_s + z_load + r_src * ratio * ratio);
  const Complex i_hv = i_a * ratio / shift;
  const Complex v_a = i_a * z_load;

  const Complex sim_hv = phasor(r.x[0], 0, cycle, dt, w), sim_lv = phasor(r.x[3], 0, cycle, dt, w);
  const Complex sim_v = phasor(r.x[7], 0, cycle, dt, w);
  for (const auto& [got, want, what] :
       {std::tuple{sim_hv, i_hv, "I_A"}, std::tuple{sim_lv, i_a, "I_a"},
        std::tuple{sim_v, v_a, "V_a"}}) {
    std::printf("[ measured ] %s: |sim/hand| - 1 = %.2g, angle %.2g rad\n", what,
                std::abs(got) / std::abs(want) - 1, std::arg(got / want));
    EXPECT_NEAR(std::abs(got) / std::abs(want), 1.0, 5e-6) << what;
    EXPECT_NEAR(std::arg(got / want), 0.0, 5e-6) << what;
  }
  // The probes against the element's port convention, at every step: the delta's line current
  // is the difference of two legs, each leg's current 1/n of its yn leg's (no magnetising
  // branch), n = sqrt3 V1 / V2. Rounding only: 1e-12 of the peak.
  const double n = std::sqrt(3.0) * v1 / v2, peak = std::abs(i_a);
  for (int k = 0; k < 3; ++k)
    for (int j = 0; j < cycle; ++j)
      ASSERT_NEAR(r.x[k][j], (r.x[3 + k][j] - r.x[3 + (k + 2) % 3][j]) / n, 1e-12 * peak)
          << "phase " << k << " step " << j + 1;
}

// Every vector group without a magnetising branch: the probes of the two sides are tied by the
// ratio alone, at every step. YNyn0, Yyn0 and Dd0: i_A = i_a V2/V1 (the same shift on both sides;
// a Dd0's line currents are each the difference of two legs' on both sides); Dyn11 as above.
// Rounding only: 1e-12 of the peak.
TEST(TransformerCase, LineCurrentsOfEachGroupAreTiedByTheRatio) {
  for (const std::string group : {"YNYN0", "YYN0", "DD0"}) {
    const std::string text =
        kBase + "transformers { name: \"t1\" from: \"mv\" to: \"lv\" vector_group: " + group +
        " s_rated_VA: 500e3 uk_pct: 4 pcu_W: 5250 tap_pu: 1.05 }\n";
    Simulation sim(loadCaseText(text, "case.pbtxt", {}, "x"));
    const Recorded r = record(sim, {"xfmr:t1:i1", "xfmr:t1:i2"}, 1000);
    const double ratio = 400.0 / (1.05 * 20000.0);
    double peak = 0.0;
    for (const double x : r.x[3]) peak = std::max(peak, std::abs(x));
    EXPECT_GT(peak, 500.0) << group;  // 300 kW at 400 V: 433 A rms
    for (int k = 0; k < 3; ++k)
      for (std::size_t j = 0; j < r.x[k].size(); ++j)
        ASSERT_NEAR(r.x[k][j], r.x[3 + k][j] * ratio, 1e-12 * peak * ratio)
            << group << " phase " << k << " step " << j + 1;
  }
}

TEST(TransformerCase, TapProbeIsTheTap) {
  const std::string text =
      kBase +
      "transformers { name: \"t1\" from: \"mv\" to: \"lv\" s_rated_VA: 500e3 uk_pct: 4 "
      "tap_pu: 1.025 }\nprobes: \"xfmr:t1:tap\"\n";
  Simulation sim(loadCaseText(text, "case.pbtxt", {}, "x"));
  const Recorded r = record(sim, {"xfmr:t1:tap"}, 3);
  EXPECT_EQ(r.columns, std::vector<std::string>{"t1_tap_pu"});
  EXPECT_EQ(r.x[0], (std::vector<double>{1.025, 1.025, 1.025}));
  try {
    loadCaseText(text + "probes: \"xfmr:t1:tap:a\"\n", "case.pbtxt", {}, "x");
    FAIL();
  } catch (const InputError& e) {
    ASSERT_EQ(e.problems().size(), 1u);
    EXPECT_NE(e.problems()[0].find("probes[1]: 'xfmr:t1:tap:a': a transformer's tap is one per "
                                   "transformer; drop the phase"),
              std::string::npos)
        << e.problems()[0];
  }
}

std::string readFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The largest relative difference between the rms of cycle 0 and of each later cycle, over the
// recorded channels whose column holds `part`.
double cycleDrift(const Recorded& r, int cycle, int cycles, const std::string& part) {
  double worst = 0.0;
  for (std::size_t k = 0; k < r.x.size(); ++k) {
    if (r.columns[k].find(part) == std::string::npos) continue;
    const double first = rms(r.x[k], 0, cycle);
    for (int c = 1; c < cycles; ++c)
      worst = std::max(worst, std::abs(rms(r.x[k], c * cycle, cycle) - first) / first);
  }
  return worst;
}

// The shipped case (a 20 kV grid, the Dyn11 20/0.4 kV 500 kVA transformer, a 400 V feeder with
// loads and a droop inverter) starts settled: each bus voltage's rms over the first cycle is that
// of the next four to 1e-6, each transformer line current's to 1e-5. The inverter at IDEAL
// fidelity: the averaged inner loop has a start-up transient of its own, with or without a
// transformer (three_droop_400v, whose units these are, moves its bus voltages by 1.5e-3 over the
// first five cycles). Without the inverter every drift is 1e-15 (measured). With it, measured:
// 1.1e-7 in the voltages and 1.4e-6 in the currents, the droop's metered P settling by 1.3e-5 over
// those cycles; the transformer carries the difference of the load's and the unit's currents,
// which magnifies the unit's share.
TEST(TransformerCase, GridFedFeederStartsSettled) {
  const std::string text =
      readFile(std::string(MG_SOURCE_DIR) + "/cases/microgrid/grid_transformer_lv.pbtxt");
  const LoadedCase loaded = loadCaseText(
      text, "case.pbtxt", {"solver.t_end_s=0.1", "inverters[inv1].fidelity=IDEAL"}, "x");
  EXPECT_EQ(loaded.spec.solver().init(), Solver::STEADY_STATE);
  Simulation sim(loaded);
  const int cycle = 1000, cycles = 5;
  const Recorded r = record(sim, {"all_buses", "xfmr:t1:i1", "xfmr:t1:i2"}, cycle * cycles);
  const double v = cycleDrift(r, cycle, cycles, "_v_"), i = cycleDrift(r, cycle, cycles, "t1_i");
  std::printf("[ measured ] grid-fed: cycle rms drift %.3g (voltages), %.3g (currents)\n", v, i);
  EXPECT_LT(v, 1e-6);
  EXPECT_LT(i, 1e-5);
}

// An island fed only through a transformer: two droop inverters on a 400 V bus (the delta
// winding, grounded by the inverters' filters) supply a feeder through a Dyn11 400/400 V
// 50 kVA transformer (the yn winding grounds the feeder). It starts settled as above.
TEST(TransformerCase, InverterFedIslandStartsSettled) {
  const std::string text = R"pb(solver { dt_s: 20e-6 t_end_s: 0.1 }
buses { name: "pv" v_ll_rms_V: 400 }
buses { name: "lv" v_ll_rms_V: 400 }
buses { name: "f1" v_ll_rms_V: 400 }
transformers { name: "t1" from: "pv" to: "lv" s_rated_VA: 50e3 uk_pct: 4 pcu_W: 700 i0_pct: 1 p0_W: 150 }
lines { name: "c1" from: "lv" to: "f1" length_km: 0.1 r1_ohm_per_km: 0.32 x1_ohm_per_km: 0.08 }
loads { name: "ld" bus: "f1" p_W: 15000 q_var: 5000 }
inverters {
  name: "inv10" bus: "pv" fidelity: AVERAGED
  sampling { t_di_s: 20e-6 }
  reference { v_rms_V: 230.94 }
  filter { l_f_H: 1.5e-3 c_f_F: 30e-6 l_coupling_H: 5.1e-3 r_coupling_ohm: 0.05 }
  dc { v_dc_V: 750 v_nominal_V: 750 }
  rating { p_W: 9000 q_var: 4360 }
  current_limit { i_peak_A: 30.6 }
  outer_loop { mode: DROOP s_rated_VA: 10000 droop { p_droop_pct: 2 q_droop_pct: 4 } }
}
inverters {
  name: "inv15" bus: "pv" fidelity: AVERAGED
  sampling { t_di_s: 20e-6 }
  reference { v_rms_V: 230.94 }
  filter { l_f_H: 1e-3 c_f_F: 45e-6 l_coupling_H: 3.4e-3 r_coupling_ohm: 0.033 }
  dc { v_dc_V: 750 v_nominal_V: 750 }
  rating { p_W: 13500 q_var: 6540 }
  current_limit { i_peak_A: 45.9 }
  outer_loop { mode: DROOP s_rated_VA: 15000 droop { p_droop_pct: 2 q_droop_pct: 4 } }
}
)pb";
  const LoadedCase loaded = loadCaseText(text, "case.pbtxt", {}, "x");
  EXPECT_EQ(loaded.spec.solver().init(), Solver::STEADY_STATE);
  // The settled state of a FLAT run (1.2 s: the droop's power filter and the network have settled
  // by then, as in steady_state_test.cpp) against the first 10 ms of a STEADY_STATE run, to the
  // bounds steady_state_test.cpp holds the shipped islands to: 0.5 % of |S| in P and Q, 1 mHz.
  const auto trace = [&](const std::vector<std::string>& sets, double period_s) {
    Simulation sim(loadCaseText(text, "case.pbtxt", sets, "x"));
    sim.traceOuterLoops(period_s);
    EXPECT_EQ(sim.run({"", true, false}).exit_code, 0);
    return sim.takeOuterTrace();
  };
  const OuterTrace flat = trace({"solver.t_end_s=1.2", "solver.init=FLAT"}, 1e-3);
  const OuterTrace start = trace({"solver.t_end_s=0.02"}, 1e-4);
  ASSERT_EQ(flat.values.size(), 2u);
  double pq = 0.0, f = 0.0;
  std::vector<double> settled_p;
  for (std::size_t u = 0; u < 2; ++u) {
    double p = 0, q = 0, fu = 0;
    int n = 0;
    for (std::size_t k = 0; k < flat.t_s.size(); ++k) {
      if (flat.t_s[k] < 1.0) continue;
      p += flat.values[u][OuterTrace::kP][k];
      q += flat.values[u][OuterTrace::kQ][k];
      fu += flat.values[u][OuterTrace::kF][k];
      ++n;
    }
    p /= n;
    q /= n;
    fu /= n;
    settled_p.push_back(p);
    for (std::size_t k = 0; k < start.t_s.size() && start.t_s[k] <= 0.01 + 1e-12; ++k) {
      const auto& x = start.values[u];
      pq = std::max({pq, std::abs(x[OuterTrace::kP][k] - p) / std::hypot(p, q),
                     std::abs(x[OuterTrace::kQ][k] - q) / std::hypot(p, q)});
      f = std::max(f, std::abs(x[OuterTrace::kF][k] - fu));
    }
  }
  std::printf("[ measured ] inverter-fed: %.3g of |S| in P, Q; %.3g Hz\n", pq, f);
  EXPECT_LT(pq, 0.005);
  EXPECT_LT(f, 1e-3);
  // The units share the load in proportion to their ratings (10 : 15), through the transformer.
  EXPECT_NEAR(settled_p[1] / settled_p[0], 1.5, 1e-3);
}

}  // namespace
}  // namespace mg::cases

namespace mg::cases {
namespace {

// summary.json's branch of kind "transformer" (a probed transformer): winding 1's line currents
// and P, Q at bus `from`, winding 2's (i_to) and P, Q at bus `to`. Its losses p_from_W - p_to_W
// against the nameplate's circuit worked by hand: copper 3 R_s I_2^2 with R_s = pcu v2^2 / S^2 (r =
// pcu/S on the winding-2 base (v2/sqrt3)^2 / (S/3)), R_s carrying winding 2's line current (yn);
// core p0 (V_1 / v1)^2 (R_m across each delta leg, V_1 the HV line-to-line rms, from the mv bus's
// phase rms times sqrt3: the 20 kV side is balanced to 1e-6). Both P means and rms are over the
// same whole cycles, so harmonics count alike in both; tolerance 1e-5 of the 1.1 kW loss.
TEST(TransformerCase, WindowMetricsGiveBothSidesAndTheLosses) {
  const std::string text =
      readFile(std::string(MG_SOURCE_DIR) + "/cases/microgrid/grid_transformer_lv.pbtxt");
  Simulation sim(loadCaseText(text, "case.pbtxt", {}, "x"));
  const RunResult r = sim.run({"", true, false});
  ASSERT_EQ(r.exit_code, 0) << r.error;
  const Json* t = nullptr;
  for (const auto& b : r.summary["branches"])
    if (b["name"] == "t1") t = &b;
  ASSERT_NE(t, nullptr);
  EXPECT_EQ((*t)["kind"], "transformer");
  const Json& w = (*t)["windows"][0];
  ASSERT_EQ(w["name"], "steady");
  double v1 = 0.0;
  for (const auto& b : r.summary["buses"])
    if (b["name"] == "mv")
      for (int k = 0; k < 3; ++k) v1 += b["windows"][0]["v_rms_V"][k].get<double>() / 3.0;
  v1 *= std::sqrt(3.0);
  const double s = 500e3, pcu = 5250, p0 = 950, v1n = 20e3, v2n = 400;
  const double r_s = pcu * v2n * v2n / (s * s);
  double copper = 0.0;
  for (int k = 0; k < 3; ++k) copper += r_s * std::pow(w["i_to_rms_A"][k].get<double>(), 2);
  const double core = p0 * (v1 / v1n) * (v1 / v1n);
  const double loss = w["p_from_W"].get<double>() - w["p_to_W"].get<double>();
  std::printf("[ measured ] losses %.4f W, copper %.4f + core %.4f = %.4f W\n", loss, copper, core,
              copper + core);
  EXPECT_NEAR(loss, copper + core, 1e-5 * loss);
  // The two sides' currents by the ratio (balanced, no zero sequence on either side; the
  // magnetising current, i0 0.5 % of rated, is in winding 1's: within 0.5 % of rated current).
  const double i1_rated = s / (std::sqrt(3.0) * v1n);
  EXPECT_NEAR(w["i1_A"].get<double>(), w["i_to1_A"].get<double>() * v2n / v1n, 5e-3 * i1_rated);
  EXPECT_LT(w["i_to0_A"].get<double>(), 1e-9);
}

}  // namespace
}  // namespace mg::cases
