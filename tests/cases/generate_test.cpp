#include "cases/generate.h"

#include <algorithm>
#include <bit>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "cases/build.h"
#include "cases/case_loader.h"
#include "core/error.h"
#include "core/recorder.h"

namespace mg::cases {
namespace {

std::string text(const RadialOptions& o) { return printCase(generateRadial(o), {}, "test"); }

// The generated case `c` loaded as a user's file, on `threads` threads, with `overrides`.
LoadedCase loadOn(const Case& c, int threads, std::vector<std::string> overrides = {}) {
  overrides.push_back("solver.threads=" + std::to_string(threads));
  return loadCaseText(printCase(c, {}, "test"), "radial.pbtxt", overrides, "radial");
}

RunOptions inMemory() {
  RunOptions o;
  o.quiet = true;
  o.keep_in_memory = true;
  return o;
}

TEST(GenerateRadial, SameSeedSameCaseOtherSeedOtherCase) {
  RadialOptions o;
  o.inverters = 23;
  o.seed = 7;
  const std::string a = text(o), b = text(o);
  EXPECT_EQ(a, b);
  o.seed = 8;
  EXPECT_NE(a, text(o));
}

TEST(GenerateRadial, LayoutFollowsTheOptionsAndTheCaseIsValid) {
  RadialOptions o;
  o.inverters = 1001;
  o.inverters_per_bus = 5;
  const Case c = generateRadial(o);
  EXPECT_EQ(c.inverters_size(), 1001);
  EXPECT_EQ(c.buses_size(), 201);  // ceil(1001 / 5)
  EXPECT_EQ(c.lines_size(), 200);  // radial: one segment per bus after the first
  EXPECT_EQ(c.loads_size(), 201);
  for (const auto& inv : c.inverters()) {
    EXPECT_GT(inv.filter().r_coupling_ohm(), 0.0);  // every inverter behind a service cable
    EXPECT_GT(inv.filter().l_coupling_h(), 0.0);
  }
  // Loads the generated text like a user's file: no problem, and the network builds.
  const LoadedCase loaded = loadCaseText(printCase(c, {}, "test"), "radial.pbtxt", {}, "radial");
  Simulation sim(loaded);
  EXPECT_EQ(sim.summary().count("inverters"), 1001);
  EXPECT_EQ(sim.summary().count("buses"), 201);
}

// The generated feeder's metric window is sampled inside the solver's fused phases on two
// threads (every signal's writing chunk known: the bank's lanes, the node voltages, the lines'
// currents), and so it is on one. (That the bits are those of one thread: GenerateCli.)
TEST(GenerateRadial, WindowsAreSampledInsideTheFusedPhase) {
  RadialOptions o;
  o.inverters = 300;
  o.t_end_s = 0.004;
  for (int threads : {1, 2}) {
    const LoadedCase loaded = loadOn(generateRadial(o), threads);
    ASSERT_GT(loaded.spec.windows_size(), 0);
    const Simulation sim(loaded);
    EXPECT_TRUE(sim.windowsSampledInPhase()) << threads;
  }
}

// Rows recorded at every step, of signals that every chunk of two threads writes (inverters
// spread over the bank, lines' and loads' currents, node voltages), and the state checks are
// taken inside the solver's fused phases, and the rows are those of one thread, to the bit.
TEST(GenerateRadial, RowsAreRecordedInsideTheFusedPhaseWithTheBitsOfOneThread) {
  RadialOptions o;
  o.inverters = 300;
  o.t_end_s = 0.004;
  Case c = generateRadial(o);
  for (const char* p : {"inv:inv299:uo", "inv:inv150:if", "inv:inv77:vdc", "line:l20:i",
                        "line:l59:i", "load:ld40:i", "bus:b50:v", "outer:inv260:P"})
    c.add_probes(p);
  std::vector<std::vector<double>> rows[2];
  for (int threads : {1, 2}) {
    Simulation sim(loadOn(c, threads, {"solver.record_every=1"}));
    EXPECT_EQ(sim.run(inMemory()).exit_code, 0);
    ASSERT_EQ(sim.step(), sim.lastStep());
    EXPECT_TRUE(sim.rowsRecordedInPhase()) << threads;
    // The stops left: the interrupt poll's every 256 steps, the window's first and last steps,
    // the last step, and the steps canFuse refuses (about 1 in 50 here: 1953 of 2000 fused on
    // both thread counts). The state checks (every 16th step) taken at stops leave 1840, the
    // rows (every step) far fewer.
    const std::int64_t steps = sim.lastStep();
    EXPECT_GE(sim.fusedSteps(), steps - steps / 32) << threads << " threads, " << steps;
    const Recorder& r = *sim.recorder();
    ASSERT_EQ(r.times().size(), static_cast<std::size_t>(steps + 1));
    ASSERT_GE(r.channelCount(), 20u);
    for (std::size_t k = 0; k < r.channelCount(); ++k) rows[threads - 1].push_back(r.samples(k));
  }
  ASSERT_EQ(rows[0].size(), rows[1].size());
  for (std::size_t k = 0; k < rows[0].size(); ++k)
    for (std::size_t n = 0; n < rows[0][k].size(); ++n)
      ASSERT_EQ(std::bit_cast<std::uint64_t>(rows[0][k][n]),
                std::bit_cast<std::uint64_t>(rows[1][k][n]))
          << "channel " << k << " row " << n;
}

// A state check inside the fused phase fails the run as one at a stop did: at a multiple of 16
// steps (the clock there, not one step short), its rows those of the steps before, the same
// inverter, quantity and value on one and two threads. (At 1.5 times the rated peak current the
// generated feeder's first inverter over it is found at step 240; against the build whose checks
// were stops, the summary and waveforms.csv are byte-identical: BENCHMARKS.md.)
TEST(GenerateRadial, AStateCheckInsideTheFusedPhaseFailsTheRunAtItsStep) {
  RadialOptions o;
  o.inverters = 300;
  o.t_end_s = 0.001;
  Case c = generateRadial(o);
  c.add_probes("inv:inv288:if");
  Json divergence[2];
  std::int64_t reached[2] = {0, 0};
  std::vector<double> rows[2];
  for (int threads : {1, 2}) {
    Simulation sim(loadOn(c, threads, {"solver.record_every=1", "solver.voltage_limit_pu=1.5"}));
    const RunResult r = sim.run(inMemory());
    EXPECT_EQ(r.exit_code, 1);
    ASSERT_EQ(r.summary.at("status"), "diverged") << r.summary.dump();
    divergence[threads - 1] = r.summary.at("divergence");
    reached[threads - 1] = r.summary.at("steps").get<std::int64_t>();
    EXPECT_EQ(sim.step(), reached[threads - 1]);
    rows[threads - 1] = sim.recorder()->samples(0);
  }
  EXPECT_EQ(divergence[0], divergence[1]);
  EXPECT_EQ(reached[0], reached[1]);
  EXPECT_GT(reached[0], 0);
  EXPECT_LT(reached[0], 500);
  EXPECT_EQ(reached[0] % 16, 0) << reached[0];
  EXPECT_DOUBLE_EQ(divergence[0].at("t_s").get<double>(), static_cast<double>(reached[0]) * o.dt_s);
  ASSERT_EQ(rows[0].size(), static_cast<std::size_t>(reached[0]));  // steps 0 .. reached - 1
  ASSERT_EQ(rows[1].size(), rows[0].size());
  for (std::size_t n = 0; n < rows[0].size(); ++n)
    ASSERT_EQ(std::bit_cast<std::uint64_t>(rows[0][n]), std::bit_cast<std::uint64_t>(rows[1][n]))
        << n;
}

TEST(GenerateRadial, AveragedFidelitySamplesEveryStep) {
  RadialOptions o;
  o.inverters = 3;
  o.fidelity = "AVERAGED";
  o.dt_s = 20e-6;
  const Case c = generateRadial(o);
  for (const auto& inv : c.inverters()) {
    EXPECT_EQ(inv.fidelity(), Inverter::AVERAGED);
    EXPECT_DOUBLE_EQ(inv.sampling().t_di_s(), 20e-6);
  }
}

TEST(GenerateRadial, BadOptionsAreAllReported) {
  RadialOptions o;
  o.inverters = 0;
  o.fidelity = "FAST";
  o.outer = "ISOCHRONOUS";
  try {
    generateRadial(o);
    FAIL();
  } catch (const InputError& e) {
    ASSERT_EQ(e.problems().size(), 3u);
    EXPECT_EQ(e.problems()[0], "generate radial: --inverters must be >= 1");
    EXPECT_EQ(e.problems()[1],
              "generate radial: --fidelity must be SWITCHING, AVERAGED or IDEAL (got 'FAST')");
    EXPECT_EQ(e.problems()[2],
              "generate radial: --outer must be DROOP, VSM or NONE (got 'ISOCHRONOUS')");
  }
}

TEST(GenerateRadial, EveryInverterHasTheChosenOuterLoop) {
  RadialOptions o;
  o.inverters = 12;
  for (const auto& [name, mode] :
       {std::pair{"DROOP", OuterLoop::DROOP}, std::pair{"VSM", OuterLoop::VSM},
        std::pair{"NONE", OuterLoop::NONE}}) {
    o.outer = name;
    const Case c = generateRadial(o);
    for (const auto& inv : c.inverters()) {
      EXPECT_EQ(inv.outer_loop().mode(), mode) << name;
      if (mode != OuterLoop::NONE) {
        EXPECT_DOUBLE_EQ(inv.outer_loop().s_rated_va(), 5000.0);
      }
    }
  }
  EXPECT_EQ(RadialOptions{}.outer, "DROOP");  // the default
}

// The generated feeder with its default droop: in steady state every inverter runs at one
// frequency, so the P-f law f = f* - m_p P (P* = 0, m_p = 2 % of 50 Hz per 5 kVA) gives every
// inverter the same P, whatever its bus, cable and load; f and P satisfy the law.
TEST(GenerateRadial, DroopFeederSharesPowerByTheDroopLaw) {
  RadialOptions o;
  o.inverters = 12;
  o.inverters_per_bus = 3;
  o.fidelity = "AVERAGED";
  o.dt_s = 20e-6;
  o.t_end_s = 0.8;
  const LoadedCase c = loadCaseText(text(o), "radial.pbtxt", {}, "radial");
  Simulation sim(c);
  const RunResult r = sim.run({});
  ASSERT_EQ(r.exit_code, 0) << r.error;
  const Json& invs = r.summary.at("inverters");
  ASSERT_EQ(invs.size(), 12u);
  double p_min = 1e300, p_max = -1e300;
  for (const Json& inv : invs) {
    const Json& w = inv.at("windows").at(0);
    const double p = w.at("p_W").get<double>(), f = w.at("f_Hz").get<double>();
    p_min = std::min(p_min, p);
    p_max = std::max(p_max, p);
    EXPECT_GT(p, 1000.0);  // the loads draw 40-80 % of 4.8 kW per inverter
    EXPECT_NEAR(f, 50.0 - 0.02 * 50.0 * p / 5000.0, 1e-3);
  }
  EXPECT_LE((p_max - p_min) / p_max, 1e-3);
}

}  // namespace
}  // namespace mg::cases
