// sweep --jobs and decouple --jobs with solver.threads: jobs x threads never exceed the cores
// (cases/jobs.h planJobs); the note's numbers are read back, not only its words.
#include <gtest/gtest.h>

#include <algorithm>
#include <regex>
#include <string>

#include "cases/jobs.h"
#include "tests/app/cli.h"

namespace mg::app::testing {
namespace {

struct Note {
  int requested = 0, threads = 0, needed = 0, cores = 0, running = 0;
};

// The numbers of the one note of `command` in `err`; fails the test if there is none.
Note readNote(const std::string& err, const std::string& command, const std::string& job) {
  const std::regex note("microgrid " + command +
                        ": note: --jobs ([0-9]+) with ([0-9]+) threads? per " + job +
                        " \\(solver\\.threads\\) needs ([0-9]+) threads, and ([0-9]+) cores? "
                        "(?:is|are) available: running ([0-9]+) " +
                        job + "s? at once");
  std::smatch m;
  Note n;
  EXPECT_TRUE(std::regex_search(err, m, note)) << err;
  if (m.size() != 6) return n;
  n.requested = std::stoi(m[1]);
  n.threads = std::stoi(m[2]);
  n.needed = std::stoi(m[3]);
  n.cores = std::stoi(m[4]);
  n.running = std::stoi(m[5]);
  return n;
}

TEST(JobsCli, SweepLowersJobsToTheCoresAndSaysSo) {
  TempDir dir;
  const int cores = cases::availableCores();
  spit(dir.file("sweep.pbtxt"), "name: \"jobs\"\nbase_case: \"" + std::string(MG_SOURCE_DIR) +
                                    "/cases/default.pbtxt\"\nset: \"solver.t_end_s=0.002\"\n"
                                    "set: \"solver.threads=2\"\n"
                                    "axes { path: \"loads[load1].p_W\" values: \"1000\" values: "
                                    "\"2000\" values: \"3000\" }\n");
  const int asked = cores + 1;  // with 2 threads each: always more than the cores
  const Result r =
      microgrid({"sweep", "sweep.pbtxt", "--out", "o", "--jobs", std::to_string(asked), "--quiet"},
                dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  const Note n = readNote(r.err, "sweep", "case");
  EXPECT_EQ(n.requested, asked);
  EXPECT_EQ(n.threads, 2);
  EXPECT_EQ(n.needed, 2 * asked);
  EXPECT_EQ(n.cores, cores);
  EXPECT_EQ(n.running, std::max(1, cores / 2));
  EXPECT_EQ(lines(slurp(dir.file("o/sweep.csv"))).size(), 4u);  // every case ran

  // Within the cores: no note.
  const Result fits =
      microgrid({"sweep", "sweep.pbtxt", "--out", "o2", "--jobs", "1", "--quiet"}, dir.path());
  ASSERT_EQ(fits.code, 0) << fits.err;
  EXPECT_EQ(fits.err.find("note: --jobs"), std::string::npos) << fits.err;
}

TEST(JobsCli, DecoupleLowersJobsToTheCoresAndSaysSo) {
  TempDir dir;
  const int cores = cases::availableCores();
  const int asked = 2 * cores;  // with 3 threads each: always more than the cores
  const Result r = microgrid(
      {"decouple", std::string(MG_SOURCE_DIR) + "/cases/microgrid/two_inverter_sharing.pbtxt",
       "--set", "solver.t_end_s=0.01", "--set", "solver.threads=3", "--variants", "averaged",
       "--jobs", std::to_string(asked), "--out", "o", "--quiet"},
      dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  const Note n = readNote(r.err, "decouple", "variant");
  EXPECT_EQ(n.requested, asked);
  EXPECT_EQ(n.threads, 3);
  EXPECT_EQ(n.needed, 3 * asked);
  EXPECT_EQ(n.cores, cores);
  EXPECT_EQ(n.running, std::max(1, cores / 3));
}

}  // namespace
}  // namespace mg::app::testing
