// A sweep interrupted while two jobs run: SIGINT stops both running cases at their next step
// (rows "interrupted", exit 130) and no further case starts (rows "not_run"), README "When a run
// fails". Under scripts/tsan.sh this is the test of the signal flag read by two run loops at once
// and by the sweep's workers.
#include <gtest/gtest.h>
#include <signal.h>

#include <string>
#include <vector>

#include "tests/app/cli.h"
#include "tests/reliability/grid.h"

namespace mg::app::testing {
namespace {

// kLong (tests/reliability/grid.h): 1e7 steps a case, so no case ends before the signal.

TEST(SweepInterrupt, TwoJobsStopTheirRunningCasesAndStartNoMore) {
  TempDir dir;
  spit(dir.file("case.pbtxt"), kLong);
  spit(dir.file("sweep.pbtxt"), R"(name: "s" base_case: "case.pbtxt"
axes { path: "loads[ld].p_W" values: "1000" values: "2000" values: "3000" values: "4000" }
metrics: "steps")");
  const int code = runAndSignal(
      dir.path(), {"sweep", "sweep.pbtxt", "--out", "sw", "--quiet", "--jobs", "2"}, {SIGINT});
  EXPECT_EQ(code, 130) << slurp(dir.file(".stderr"));
  const auto rows = lines(slurp(dir.file("sw/sweep.csv")));
  ASSERT_EQ(rows.size(), 5u) << slurp(dir.file(".stderr"));
  // Cases 0 and 1 were running on the two jobs; 2 and 3 could start only after one ended.
  EXPECT_EQ(rows[1].rfind("0,case_0000,1000,interrupted,", 0), 0u) << rows[1];
  EXPECT_EQ(rows[2].rfind("1,case_0001,2000,interrupted,", 0), 0u) << rows[2];
  EXPECT_EQ(rows[3].rfind("2,case_0002,3000,not_run,", 0), 0u) << rows[3];
  EXPECT_EQ(rows[4].rfind("3,case_0003,4000,not_run,", 0), 0u) << rows[4];
  for (const char* c : {"sw/case_0000/summary.json", "sw/case_0001/summary.json"}) {
    const nlohmann::json s = jsonFile(dir.file(c));
    EXPECT_EQ(s.at("status"), "interrupted") << c;
    const std::string error = s.at("error");
    EXPECT_EQ(error.rfind("interrupted by SIGINT at t = ", 0), 0u) << c << ": " << error;
  }
}

}  // namespace
}  // namespace mg::app::testing
