// The SLURM job array of cases/README.md ("On a cluster: a SLURM job array"), run as the array
// would run it, without SLURM: the script of the README once per task with the task's
// SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT, then the README's merge command; the merged
// sweep.csv must be byte for byte the one an unsharded run writes.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <sstream>

#include "cases/json.h"
#include "cases/sweep_plots.h"
#include "tests/app/cli.h"

namespace mg::app {
namespace {

using testing::microgrid;
using testing::shellQuote;
using testing::slurp;
using testing::spit;
using testing::TempDir;
namespace fs = std::filesystem;

// The text of the README's block that starts with `opening`, up to its closing fence.
std::string readmeBlock(const std::string& readme, const std::string& opening) {
  const auto start = readme.find(opening);
  if (start == std::string::npos) return "";
  const auto body = readme.find('\n', start) + 1;
  return readme.substr(body, readme.find("```", body) - body);
}

int runShell(const std::string& cwd, const std::string& env, const std::string& script) {
  const std::string cmd =
      "cd " + shellQuote(cwd) + " && env " + env + " bash " + shellQuote(script) + " >>.log 2>&1";
  return std::system(cmd.c_str());
}

TEST(SweepSlurm, ReadmeJobArrayMergesToTheUnshardedTable) {
  const std::string readme = slurp(std::string(MG_SOURCE_DIR) + "/cases/README.md");
  const std::string script = readmeBlock(readme, "```sh\n#!/bin/bash\n#SBATCH");
  ASSERT_NE(script.find("--shard \"$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT\""),
            std::string::npos)
      << script;
  // The array's size from its #SBATCH --array=0-(N-1) line.
  const auto array = script.find("#SBATCH --array=0-");
  ASSERT_NE(array, std::string::npos);
  const int tasks = std::stoi(script.substr(array + 18)) + 1;
  ASSERT_GE(tasks, 2);
  // The merge: the --wrap "..." command of the README's submit block.
  const std::string submit = readmeBlock(readme, "```sh\njob=$(sbatch --parsable");
  const auto wrap = submit.find("--wrap \"");
  ASSERT_NE(wrap, std::string::npos) << submit;
  const std::string merge = submit.substr(wrap + 8, submit.find('"', wrap + 8) - wrap - 8);
  ASSERT_NE(merge.find("--merge"), std::string::npos);

  // A folder as the cluster's working directory: the source tree's cases, and `microgrid` on
  // the PATH.
  TempDir dir;
  fs::create_directory(dir.file("bin"));
  fs::create_symlink(MICROGRID_BIN, dir.file("bin/microgrid"));
  fs::create_symlink(std::string(MG_SOURCE_DIR) + "/cases", dir.file("cases"));
  spit(dir.file("sweep_array.sh"), script);
  spit(dir.file("merge.sh"), merge + "\n");
  const std::string path = "PATH=" + shellQuote(dir.file("bin") + ":" + getenv("PATH"));
  for (int i = 0; i < tasks; ++i) {
    const std::string env = path + " SLURM_ARRAY_TASK_ID=" + std::to_string(i) +
                            " SLURM_ARRAY_TASK_COUNT=" + std::to_string(tasks) +
                            " SLURM_CPUS_PER_TASK=1";
    ASSERT_EQ(runShell(dir.path(), env, "sweep_array.sh"), 0) << slurp(dir.file(".log"));
  }
  ASSERT_EQ(runShell(dir.path(), path, "merge.sh"), 0) << slurp(dir.file(".log"));

  const std::string sweep = "cases/microgrid/three_droop_droop_gain_sweep.pbtxt";
  const auto all =
      microgrid({"sweep", sweep, "--out", "all", "--jobs", "2", "--quiet"}, dir.path());
  ASSERT_EQ(all.code, 0) << all.err;
  const std::string merged = slurp(dir.file("out/droop_gain/sweep.csv"));
  EXPECT_EQ(std::count(merged.begin(), merged.end(), '\n'), 10);  // the header and 9 cases
  EXPECT_EQ(merged, slurp(dir.file("all/sweep.csv")));
  for (int i = 0; i < tasks; ++i)
    EXPECT_TRUE(fs::exists(dir.file("out/droop_gain/sweep_shard_" + std::to_string(i) + "_of_" +
                                    std::to_string(tasks) + ".csv")));
  // The merge plotted (--plot in the README's merge), and plots.gp redraws from its folder.
  fs::remove(dir.file("out/droop_gain/plots/4_sharing_window_after_step_p_error.png"));
  ASSERT_EQ(std::system(("cd " + shellQuote(dir.file("out/droop_gain/plots")) +
                         " && gnuplot plots.gp 2>/dev/null")
                            .c_str()),
            0);
  EXPECT_TRUE(fs::exists(dir.file("out/droop_gain/plots/4_sharing_window_after_step_p_error.png")));

  // The documented selector resolves: each row's sharing[window=after_step].p_error is the
  // p_error of the sharing entry of window after_step in that case's summary.json.
  std::istringstream rows(merged);
  std::string row;
  std::getline(rows, row);
  std::vector<std::string> header;
  ASSERT_TRUE(cases::splitCsvRow(row, header));
  const auto col = std::find(header.begin(), header.end(), "sharing[window=after_step].p_error");
  ASSERT_NE(col, header.end());
  int checked = 0;
  while (std::getline(rows, row)) {
    std::vector<std::string> cells;
    ASSERT_TRUE(cases::splitCsvRow(row, cells));
    const auto summary =
        nlohmann::json::parse(slurp(dir.file("all/" + cells[1] + "/summary.json")));
    for (const auto& e : summary.at("sharing"))
      if (e.at("window") == "after_step") {
        EXPECT_EQ(cells[static_cast<std::size_t>(col - header.begin())],
                  cases::formatNumber(e.at("p_error").get<double>()));
        ++checked;
      }
  }
  EXPECT_EQ(checked, 9);
}

}  // namespace
}  // namespace mg::app
