// `microgrid generate radial`: the printed case runs as is, and bad options exit 2.
#include <gtest/gtest.h>

#include "tests/app/cli.h"

namespace mg::app::testing {
namespace {

TEST(GenerateCli, PrintsACaseThatValidatesAndRuns) {
  TempDir dir;
  const Result g = microgrid({"generate", "radial", "--inverters", "7", "--seed", "4",
                              "--per-bus", "3", "--t-end", "0.02"}, dir.path());
  ASSERT_EQ(g.code, 0) << g.err;
  spit(dir.path() + "/r7.pbtxt", g.out);
  const Result v = microgrid({"validate", "r7.pbtxt"}, dir.path());
  ASSERT_EQ(v.code, 0) << v.err;
  EXPECT_NE(v.out.find("3 buses, 2 lines, 3 loads, 0 sources, 0 breakers, 0 faults, 7 inverters"),
            std::string::npos) << v.out;
  const Result r = microgrid({"run", "r7.pbtxt", "--out", "o", "--quiet"}, dir.path());
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(slurp(dir.path() + "/o/summary.json").find("\"status\": \"ok\""), std::string::npos);
}

TEST(GenerateCli, BadOptionsExitTwoWithTheirMessage) {
  TempDir dir;
  Result r = microgrid({"generate", "radial"}, dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("generate radial needs --inverters N"), std::string::npos) << r.err;
  r = microgrid({"generate", "mesh", "--inverters", "3"}, dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("generate takes one generator name: radial"), std::string::npos) << r.err;
  r = microgrid({"generate", "radial", "--inverters", "3", "--fidelity", "FAST"}, dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--fidelity must be SWITCHING, AVERAGED or IDEAL (got 'FAST')"),
            std::string::npos) << r.err;
  r = microgrid({"run", "--inverters", "3"}, dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("option --inverters applies only to 'generate'"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace mg::app::testing
