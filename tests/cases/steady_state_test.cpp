// solver.init STEADY_STATE on the shipped microgrid cases (issue 14, section 1): started from
// the load flow, each case stays within 0.5 % in P and Q and 1 mHz in f of its own settled state
// over the first 10 ms. Shortened copies of the cases (their events and windows dropped).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "cases/build.h"
#include "cases/case_loader.h"
#include "core/error.h"

namespace mg::cases {
namespace {

// The case without its events and windows, so that it can run for a few tens of ms.
std::string shortened(const std::string& name) {
  std::ifstream in(std::string(MG_SOURCE_DIR) + "/cases/microgrid/" + name + ".pbtxt");
  std::string line, out;
  const std::regex dropped(R"(^\s*(events|windows)\s*\{)");
  while (std::getline(in, line))
    if (!std::regex_search(line, dropped)) out += line + "\n";
  EXPECT_FALSE(out.empty()) << name;
  return out;
}

// grid_presync_islanding, shortened, with its PCC breaker closed at t = 0.
std::string connectedPresync() {
  std::string text = shortened("grid_presync_islanding");
  const std::string open = "closed: false";
  const auto at = text.find(open);
  EXPECT_NE(at, std::string::npos);
  if (at != std::string::npos) text.replace(at, open.size(), "closed: true");
  return text;
}

OuterTrace trace(const std::string& text, const std::vector<std::string>& overrides,
                 double period_s) {
  Simulation sim(loadCaseText(text, "case.pbtxt", overrides, "x"));
  sim.traceOuterLoops(period_s);
  const RunResult r = sim.run({"", true, false});
  EXPECT_EQ(r.exit_code, 0) << r.error;
  return sim.outerTrace();
}

struct Settled {
  std::vector<double> p, q, f;  // per inverter
};

// The mean of each unit's P, Q and f over the trace's samples from t_from on.
Settled settledOf(const OuterTrace& t, double t_from) {
  Settled s;
  for (const auto& v : t.values) {
    double p = 0, q = 0, f = 0;
    int n = 0;
    for (std::size_t k = 0; k < t.t_s.size(); ++k) {
      if (t.t_s[k] < t_from) continue;
      p += v[OuterTrace::kP][k];
      q += v[OuterTrace::kQ][k];
      f += v[OuterTrace::kF][k];
      ++n;
    }
    s.p.push_back(p / n);
    s.q.push_back(q / n);
    s.f.push_back(f / n);
  }
  return s;
}

// The largest deviation over [0, t_to] of the trace from the reference: relative in P and Q
// (to the unit's |S|, so that a unit with Q near 0 is not judged on a relative Q), absolute in f.
struct Deviation {
  double pq_rel = 0, f_Hz = 0;
};
Deviation deviation(const OuterTrace& t, const Settled& ref, double t_to) {
  Deviation d;
  for (std::size_t u = 0; u < t.values.size(); ++u) {
    const double s = std::hypot(ref.p[u], ref.q[u]);
    for (std::size_t k = 0; k < t.t_s.size() && t.t_s[k] <= t_to + 1e-12; ++k) {
      d.pq_rel = std::max(d.pq_rel, std::abs(t.values[u][OuterTrace::kP][k] - ref.p[u]) / s);
      d.pq_rel = std::max(d.pq_rel, std::abs(t.values[u][OuterTrace::kQ][k] - ref.q[u]) / s);
      d.f_Hz = std::max(d.f_Hz, std::abs(t.values[u][OuterTrace::kF][k] - ref.f[u]));
    }
  }
  return d;
}

class AveragedStart : public ::testing::TestWithParam<const char*> {};

// Averaged fidelity (the cases as shipped): the settled state of a FLAT run after its transient
// (1.2 s: the droop's power filter, 16 ms, and the network's slowest mode, the series loads'
// L/R, have decayed by then) against the first 10 ms of a STEADY_STATE run. Measured: at most
// 0.012 % (CIGRE) and 7e-5 Hz, so the bounds of the issue hold with a wide margin.
TEST_P(AveragedStart, StaysAtItsSettledState) {
  const std::string text = shortened(GetParam());
  const OuterTrace flat =
      trace(text, {"solver.t_end_s=1.2", "solver.init=FLAT", "solver.record_every=1000"}, 1e-3);
  const Settled settled = settledOf(flat, 1.0);
  const OuterTrace start = trace(
      text, {"solver.t_end_s=0.02", "solver.init=STEADY_STATE", "solver.record_every=1000"}, 1e-4);
  const Deviation d = deviation(start, settled, 0.01);
  EXPECT_LT(d.pq_rel, 0.005) << GetParam();
  EXPECT_LT(d.f_Hz, 1e-3) << GetParam();
  // The FLAT run starts at 0 Hz (its first sample), the STEADY_STATE one at its droop frequency.
  EXPECT_NEAR(start.values[0][OuterTrace::kF][0], settled.f[0], 1e-4);
}

INSTANTIATE_TEST_SUITE_P(Microgrid, AveragedStart,
                         ::testing::Values("two_inverter_sharing", "four_inverter_ratings",
                                           "cigre_lv_islanded"));

// ZIP loads (network/zip_load.h) start settled: the load flow iterates each leg's factor to its
// solved voltage, and the rms window and current history start filled. two_inverter_sharing with
// its running load made a ZIP load (balanced: an unbalanced load's 2f ripple in the units' P would
// be the deviation measured here; the load flow solves unbalanced loads as it always did).
TEST(SteadyStateStart, ZipLoadsStaySettled) {
  std::string text = shortened("two_inverter_sharing");
  const std::string load = R"(p_W: 2400 q_var: 600 arrangement: SERIES)";
  const auto at = text.find(load);
  ASSERT_NE(at, std::string::npos);
  text.replace(at, load.size(), load + R"( zip { z: 0.2 i: 0.3 p: 0.5 })");
  const OuterTrace flat =
      trace(text, {"solver.t_end_s=1.2", "solver.init=FLAT", "solver.record_every=1000"}, 1e-3);
  const Settled settled = settledOf(flat, 1.0);
  const OuterTrace start = trace(
      text, {"solver.t_end_s=0.02", "solver.init=STEADY_STATE", "solver.record_every=1000"}, 1e-4);
  const Deviation d = deviation(start, settled, 0.01);
  std::printf("[ measured ] ZIP loads: %.3g of |S| in P, Q; %.3g Hz (settled f %.6f)\n", d.pq_rel,
              d.f_Hz, settled.f[0]);
  // The EMT load measures V over the nominal cycle, 20 ms, while the droop runs the island at
  // 49.4 Hz: the window's V then ripples at 2f by sin(w T0)/(2 w T0) = 0.6 %, and that ripple
  // times each leg's 2f power pulsation draws 0.2 % more P than the law at the mean V (the load
  // flow's), which the droop turns into 2.3 mHz (measured: 0.38 % in P and Q, 2.3 mHz). At the
  // nominal frequency the window is exact. Bounds: 0.5 % (as the shipped cases) and 3 mHz.
  EXPECT_LT(d.pq_rel, 0.005);
  EXPECT_LT(d.f_Hz, 3e-3);
  EXPECT_NEAR(start.values[0][OuterTrace::kF][0], settled.f[0], 3e-3);
}

// The cascaded dq PI inner loop (averaged): its integrators start holding the steady-state
// references. Measured: 0.009 % in Q and 6e-6 Hz over the first 10 ms.
TEST(SteadyStateStart, PiInnerLoopStaysAtItsSettledState) {
  std::string text = shortened("two_inverter_sharing");
  text = std::regex_replace(text, std::regex("fidelity: AVERAGED"),
                            "fidelity: AVERAGED controller: PI");
  const OuterTrace flat =
      trace(text, {"solver.t_end_s=1.2", "solver.init=FLAT", "solver.record_every=1000"}, 1e-3);
  const Settled settled = settledOf(flat, 1.0);
  const OuterTrace start = trace(
      text, {"solver.t_end_s=0.02", "solver.init=STEADY_STATE", "solver.record_every=1000"}, 1e-4);
  const Deviation d = deviation(start, settled, 0.01);
  EXPECT_LT(d.pq_rel, 0.005);
  EXPECT_LT(d.f_Hz, 1e-3);
}

// Switching fidelity (hysteresis SSMC), t_di 4 us at dt 1 us. The switched state has no exact
// steady state: a settled FLAT run of four_inverter_ratings wanders by +/- 11 mHz and +/- 2.7 %
// in P (0.4-0.6 s, measured), its mean within 0.2 mHz and 0.05 % of the load flow. So the
// reference is the load flow itself (the STEADY_STATE run's first sample) and the bounds are
// those of the issue for P and Q; for f, the measured start-up deviation within 10 ms is
// 0.69 mHz (two inverters), 1.43 mHz (four) and 2.1 mHz (CIGRE), the SSMC band-pass learning
// the switching bias from rest at its 50 Hz centre: bounded at 1 mHz for the two-inverter case
// and at 2.5 mHz for the others, an eighth of the settled run's own wander.
struct SwitchingCase {
  const char* name;
  double f_bound_Hz;
};
class SwitchingStart : public ::testing::TestWithParam<SwitchingCase> {};

TEST_P(SwitchingStart, StaysAtTheLoadFlow) {
  std::string text = shortened(GetParam().name);
  text = std::regex_replace(text, std::regex("fidelity: AVERAGED"), "fidelity: SWITCHING");
  text = std::regex_replace(text, std::regex("t_di_s: 20e-6"), "t_di_s: 4e-6");
  const OuterTrace start = trace(text,
                                 {"solver.t_end_s=0.01", "solver.dt_s=1e-6",
                                  "solver.init=STEADY_STATE", "solver.record_every=10000"},
                                 1e-4);
  Settled lf;
  for (const auto& v : start.values) {
    lf.p.push_back(v[OuterTrace::kP][0]);
    lf.q.push_back(v[OuterTrace::kQ][0]);
    lf.f.push_back(v[OuterTrace::kF][0]);
  }
  const Deviation d = deviation(start, lf, 0.01);
  EXPECT_LT(d.pq_rel, 0.005) << GetParam().name;
  EXPECT_LT(d.f_Hz, GetParam().f_bound_Hz) << GetParam().name;
}

INSTANTIATE_TEST_SUITE_P(Microgrid, SwitchingStart,
                         ::testing::Values(SwitchingCase{"two_inverter_sharing", 1e-3},
                                           SwitchingCase{"four_inverter_ratings", 2.5e-3},
                                           SwitchingCase{"cigre_lv_islanded", 2.5e-3}));

// The load flow's trace at t = 0 agrees with the settled FLAT run at averaged fidelity, so the
// switching test's reference is the same operating point (checked on the two-inverter case).
TEST(SteadyStateStart, LoadFlowIsTheAveragedSettledState) {
  const std::string text = shortened("two_inverter_sharing");
  const OuterTrace flat =
      trace(text, {"solver.t_end_s=1.2", "solver.init=FLAT", "solver.record_every=1000"}, 1e-3);
  const Settled settled = settledOf(flat, 1.0);
  const OuterTrace start = trace(
      text, {"solver.t_end_s=0.001", "solver.init=STEADY_STATE", "solver.record_every=1000"}, 1e-4);
  for (std::size_t u = 0; u < settled.p.size(); ++u) {
    EXPECT_NEAR(start.values[u][OuterTrace::kP][0], settled.p[u], 1e-4 * settled.p[u]);
    EXPECT_NEAR(start.values[u][OuterTrace::kF][0], settled.f[u], 1e-5);
  }
}

// A load flow that cannot converge refuses the run, naming the unit, at solver.init.
TEST(SteadyStateStart, NonConvergenceIsAnInputErrorNamingTheUnit) {
  std::string text = shortened("two_inverter_sharing");
  text = std::regex_replace(text, std::regex("p_W: 2400 q_var: 600"), "p_W: 2400000 q_var: 600");
  text = std::regex_replace(text, std::regex("solver \\{"), "solver { init: STEADY_STATE");
  try {
    Simulation sim(loadCaseText(text, "case.pbtxt", {}, "x"));
    FAIL() << "the load flow converged on a 2.4 MW load";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.rfind("case.pbtxt:5:", 0), 0u) << m;  // where solver.init is
    EXPECT_NE(m.find("inverter 'inv"), std::string::npos) << m;
  }
}

TEST(SteadyStateStart, DefaultsFollowTheCase) {
  EXPECT_EQ(loadCaseText(shortened("two_inverter_sharing"), "c", {}, "x").spec.solver().init(),
            Solver::STEADY_STATE);
  EXPECT_EQ(loadCaseFile(std::string(MG_SOURCE_DIR) + "/cases/paper/case3_load_step.pbtxt", {})
                .spec.solver()
                .init(),
            Solver::FLAT);
  EXPECT_EQ(
      loadCaseFile(std::string(MG_SOURCE_DIR) + "/cases/microgrid/grid_presync_islanding.pbtxt", {})
          .spec.solver()
          .init(),
      Solver::FLAT);
  EXPECT_THROW(
      loadCaseFile(std::string(MG_SOURCE_DIR) + "/cases/microgrid/grid_presync_islanding.pbtxt",
                   {"solver.init=STEADY_STATE"}),
      InputError);
  EXPECT_EQ(loadCaseText(connectedPresync(), "c", {}, "x").spec.solver().init(),
            Solver::STEADY_STATE);
}

// Where there is no steady state the load flow can start from (a PCC breaker open at t = 0)
// or that it does not solve (secondary control), STEADY_STATE is a validation error at
// solver.init (its line: 6 in the presync case, 5 in two_inverter_sharing), and the default
// is FLAT.
TEST(SteadyStateStart, RefusedForAnOpenPccAndForSecondaryControl) {
  const auto refusal = [](std::string text) {
    const auto at = text.find("solver {");
    EXPECT_NE(at, std::string::npos);
    if (at != std::string::npos) text.insert(at + 8, " init: STEADY_STATE");
    try {
      loadCaseText(text, "case.pbtxt", {}, "x");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  const std::string presync = refusal(shortened("grid_presync_islanding"));
  EXPECT_EQ(presync.rfind("case.pbtxt:6:", 0), 0u) << presync;
  EXPECT_NE(presync.find("breaker is open at t = 0"), std::string::npos) << presync;
  const std::string with_secondary = shortened("two_inverter_sharing") + "secondary { }\n";
  EXPECT_EQ(loadCaseText(with_secondary, "c", {}, "x").spec.solver().init(), Solver::FLAT);
  const std::string secondary = refusal(with_secondary);
  EXPECT_NE(secondary.find("secondary control"), std::string::npos) << secondary;
  EXPECT_EQ(secondary.rfind("case.pbtxt:5:", 0), 0u) << secondary;
}

// grid_presync_islanding as shipped cannot start in a steady state: its breaker is open at
// t = 0 with the grid 0.2 Hz fast and 60 degrees ahead, so the island and the grid are two
// systems at two frequencies (the load flow has one) and the synchroniser is by design not at
// an equilibrium until it has matched them (its angle error rotates at 0.2 Hz). Its connected
// state (the window "connected", after the close) is well defined: the same case with the
// breaker closed at t = 0, both PCC PLLs locked on the load flow's phasors and the synchroniser's
// offsets at zero. Against the settled state of a FLAT run (1.5 s: PLL lock, 20 ms dwell; the
// synchroniser's 0.1 s dwell, then its release, 1 s; the droop filter), the first 10 ms of the
// STEADY_STATE run stay within the issue's 0.5 % and 1 mHz. Measured: 0.26 % of |S| and
// 0.63 mHz, both at 10 ms, rising from exactly the settled P, f at t = 0 (a ~25 ms swing that
// the same case without its pcc shows identically, to the digit: it is the grid-source start,
// not the PLLs or the synchroniser; the FLAT run settles exactly on the load flow's P, Q).
TEST(SteadyStateStart, ConnectedPresyncStaysAtItsSettledState) {
  const std::string text = connectedPresync();
  const OuterTrace flat =
      trace(text, {"solver.t_end_s=6", "solver.init=FLAT", "solver.record_every=1000"}, 1e-3);
  const Settled settled = settledOf(flat, 5.8);
  ASSERT_FALSE(flat.t_s.empty());
  EXPECT_GT(flat.t_s.back(), 5.9);
  const OuterTrace start = trace(
      text, {"solver.t_end_s=0.02", "solver.init=STEADY_STATE", "solver.record_every=1000"}, 1e-4);
  const Deviation d = deviation(start, settled, 0.01);
  std::printf("[ measured ] connected presync: %.3g of |S| in P, Q; %.3g Hz (settled f %.6f)\n",
              d.pq_rel, d.f_Hz, settled.f[0]);
  EXPECT_LT(d.pq_rel, 0.005);
  EXPECT_LT(d.f_Hz, 1e-3);
  EXPECT_NEAR(settled.f[0], 50.2, 1e-3);  // the grid's frequency
}

}  // namespace
}  // namespace mg::cases
