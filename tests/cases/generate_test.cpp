#include "cases/generate.h"

#include <gtest/gtest.h>

#include "cases/build.h"
#include "cases/case_loader.h"
#include "core/error.h"

namespace mg::cases {
namespace {

std::string text(const RadialOptions& o) { return printCase(generateRadial(o), {}, "test"); }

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
  EXPECT_EQ(sim.summary().inverters, 1001);
  EXPECT_EQ(sim.summary().buses, 201);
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
  try {
    generateRadial(o);
    FAIL();
  } catch (const InputError& e) {
    ASSERT_EQ(e.problems().size(), 2u);
    EXPECT_EQ(e.problems()[0], "generate radial: --inverters must be >= 1");
    EXPECT_EQ(e.problems()[1],
              "generate radial: --fidelity must be SWITCHING, AVERAGED or IDEAL (got 'FAST')");
  }
}

}  // namespace
}  // namespace mg::cases
