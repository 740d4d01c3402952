#include "cases/sweep.h"

#include "cases/case_loader.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <set>
#include <sstream>

#include "cases/json.h"
#include "cases/sweep_plots.h"
#include "core/error.h"
#include "test_dir.h"

namespace mg::cases {
namespace {

using testing::slurp;
using testing::spit;
using testing::TempDir;

const std::string kDemo = std::string(MG_SOURCE_DIR) + "/cases/network_demo.pbtxt";

std::string sweepText(const std::string& axes) {
  return "name: \"s\"\nbase_case: \"" + kDemo +
         "\"\nset: \"solver.t_end_s=0.04\"\nset: \"windows[prefault].t1_s=0.04\"\n" +
         "set: \"windows[fault].t0_s=0.02\"\nset: \"windows[fault].t1_s=0.04\"\n" +
         "set: \"windows[postfault].t0_s=0.02\"\nset: \"windows[postfault].t1_s=0.04\"\n" +
         "set: \"events[0].t_s=0.03\"\nset: \"events[1].t_s=0.035\"\n" + axes +
         "metrics: \"buses[b2].windows[prefault].v_rms_V[0]\"\nmetrics: \"steps\"\n";
}

TEST(Sweep, GridIsTheProductWithTheLastAxisFastest) {
  TempDir dir;
  spit(dir.file("s.pbtxt"), sweepText(R"pb(
         axes { path: "loads[ld1].p_W" values: "10000" values: "20000" }
         axes {
           path: "faults[f1].r_fault_ohm"
           range { from: 0.5 to: 1.5 count: 3 }
         }
       )pb"));
  const LoadedSweep s = loadSweep(dir.file("s.pbtxt"));
  ASSERT_EQ(s.grid.size(), 6u);
  EXPECT_EQ(s.grid[0].values, (std::vector<std::string>{"10000", "0.5"}));
  EXPECT_EQ(s.grid[1].values, (std::vector<std::string>{"10000", "1"}));
  EXPECT_EQ(s.grid[2].values, (std::vector<std::string>{"10000", "1.5"}));
  EXPECT_EQ(s.grid[3].values, (std::vector<std::string>{"20000", "0.5"}));
  EXPECT_EQ(s.grid[5].overrides.back(), "faults[f1].r_fault_ohm=1.5");
  EXPECT_EQ(s.grid[5].overrides.front(), "solver.t_end_s=0.04");  // the sweep's `set` first
}

TEST(Sweep, ShardsCoverTheGridExactlyOnce) {
  TempDir dir;
  spit(dir.file("s.pbtxt"), sweepText(R"pb(
         axes {
           path: "loads[ld1].p_W"
           range { from: 1000 to: 9000 count: 9 }
         }
         axes { path: "loads[ld1].q_var" values: "0" values: "100" values: "200" values: "300" }
       )pb"));
  const LoadedSweep s = loadSweep(dir.file("s.pbtxt"));
  ASSERT_EQ(s.grid.size(), 36u);
  for (int n : {1, 2, 3, 5, 7, 36, 50}) {
    std::multiset<int> seen;
    for (int i = 0; i < n; ++i) {
      for (const auto& c : shardCases(s, i, n)) {
        EXPECT_EQ(c.index % n, i);
        seen.insert(c.index);
      }
    }
    ASSERT_EQ(seen.size(), 36u) << n;
    for (int k = 0; k < 36; ++k) EXPECT_EQ(seen.count(k), 1u) << "n = " << n << ", case " << k;
  }
}

TEST(Sweep, ProblemsInTheSweepFile) {
  TempDir dir;
  spit(dir.file("s.pbtxt"),
       "base_case: \"missing.pbtxt\"\naxes { path: \"\" }\naxes { path: \"x\" values: \"1\" range "
       "{ count: 2 } }\n");
  try {
    loadSweep(dir.file("s.pbtxt"));
    FAIL();
  } catch (const InputError& e) {
    const auto& p = e.problems();
    ASSERT_EQ(p.size(), 4u);
    const std::string f = dir.file("s.pbtxt");
    EXPECT_EQ(p[0], f + ": field base_case: cannot read base case '" + dir.file("missing.pbtxt") +
                        "': no such file");
    EXPECT_EQ(p[1], f + ":2:1: axes[0]: field path must be set (a --set path)");
    EXPECT_EQ(p[2], f + ":2:1: axes[0]: no values (give values or a range)");
    EXPECT_EQ(p[3], f + ":3:1: axes[1]: give values or range, not both");
  }
}

TEST(Sweep, InvalidCasesAreReportedBeforeAnyRuns) {
  TempDir dir;
  spit(dir.file("s.pbtxt"),
       sweepText("axes { path: \"loads[ld1].p_W\" values: \"1000\" values: \"-5\" }\n"));
  const LoadedSweep s = loadSweep(dir.file("s.pbtxt"));
  try {
    runSweep(s, {dir.file("out"), 0, 1, 2, true});
    FAIL();
  } catch (const InputError& e) {
    ASSERT_GE(e.problems().size(), 2u);
    EXPECT_EQ(e.problems()[0], dir.file("s.pbtxt") + ": case_0001 is invalid:");
    EXPECT_EQ(e.problems()[1],
              "  --set 'loads[ld1].p_W=-5': load 'ld1': field p_W must be >= 0 (got -5)");
  }
  EXPECT_FALSE(std::filesystem::exists(dir.file("out/case_0000")));
}

TEST(Sweep, RunsShardsAndMergesThem) {
  TempDir dir;
  spit(dir.file("s.pbtxt"), sweepText("axes { path: \"loads[ld1].p_W\" values: \"10000\" values: "
                                      "\"20000\" values: \"30000\" }\n"));
  const LoadedSweep s = loadSweep(dir.file("s.pbtxt"));
  ASSERT_EQ(runSweep(s, {dir.file("all"), 0, 1, 2, true}), 0);
  const std::string all = slurp(dir.file("all/sweep.csv"));
  EXPECT_EQ(all.substr(0, all.find('\n')),
            "case,dir,loads[ld1].p_W,status,buses[b2].windows[prefault].v_rms_V[0],steps");
  EXPECT_EQ(std::count(all.begin(), all.end(), '\n'), 4);
  // Each row: the case, its folder, its axis value, and the metrics read from its summary.json.
  std::istringstream rows(all);
  std::string row;
  std::getline(rows, row);
  const char* loads[] = {"10000", "20000", "30000"};
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(std::getline(rows, row));
    const Json summary = Json::parse(slurp(dir.file("all/" + caseDirName(k, 3) + "/summary.json")));
    EXPECT_EQ(summary.at("status").get<std::string>(), "ok");
    const Json& v_rms = summary.at("buses").at(1).at("windows").at(0).at("v_rms_V").at(0);
    EXPECT_GT(v_rms.get<double>(), 200.0);
    EXPECT_EQ(row, std::to_string(k) + "," + caseDirName(k, 3) + "," + loads[k] + ",ok," +
                       formatNumber(v_rms.get<double>()) + ",4000");
    EXPECT_EQ(summary.at("steps").get<double>(), 4000);
  }

  ASSERT_EQ(runSweep(s, {dir.file("sharded"), 0, 2, 1, true}), 0);
  ASSERT_EQ(runSweep(s, {dir.file("sharded"), 1, 2, 1, true}), 0);
  EXPECT_TRUE(std::filesystem::exists(dir.file("sharded/sweep_shard_0_of_2.csv")));
  EXPECT_TRUE(std::filesystem::exists(dir.file("sharded/case_0002/summary.json")));
  ASSERT_EQ(mergeSweep(s, dir.file("sharded")), 0);
  EXPECT_EQ(slurp(dir.file("sharded/sweep.csv")), all);  // same rows, same numbers

  // A missing shard is reported.
  std::filesystem::remove(dir.file("sharded/sweep_shard_1_of_2.csv"));
  EXPECT_EQ(mergeSweep(s, dir.file("sharded")), 1);
}

// The grid is counted before any case is built, without overflow, and refused above the cap.
TEST(Sweep, HugeGridsAreRefusedBeforeAnyCaseIsBuilt) {
  TempDir dir;
  auto problemsOf = [&](const std::string& axes) {
    spit(dir.file("s.pbtxt"), sweepText(axes));
    try {
      loadSweep(dir.file("s.pbtxt"));
    } catch (const InputError& e) {
      return e.problems();
    }
    return std::vector<std::string>{"no InputError"};
  };
  const std::string f = dir.file("s.pbtxt");
  auto p =
      problemsOf("axes { path: \"loads[ld1].p_W\" range { from: 1 to: 2 count: 2147483647 } }\n");
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0], f + ": the grid has 2147483647 cases, more than a sweep may have (100000): "
                      "split it into several sweeps, or shard it and merge");
  std::string four;
  for (const char* path :
       {"loads[ld1].p_W", "loads[ld1].q_var", "faults[f1].r_fault_ohm", "solver.voltage_limit_pu"})
    four += "axes { path: \"" + std::string(path) + "\" range { from: 1 to: 2 count: 65536 } }\n";
  p = problemsOf(four);  // 2^64 cases: would count as 0 in 64-bit arithmetic
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0], f + ": the grid has 65536 x 65536 x 65536 x 65536 cases, more than a sweep may "
                      "have (100000): split it into several sweeps, or shard it and merge");
  p = problemsOf(
      "axes { path: \"loads[ld1].p_W\" range { from: 1 to: 2 count: 400 } }\n"
      "axes { path: \"loads[ld1].q_var\" range { from: 1 to: 2 count: 400 } }\n");
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0].substr(p[0].find(": the grid")),
            ": the grid has 400 x 400 cases, more than a "
            "sweep may have (100000): split it into "
            "several sweeps, or shard it and merge");
  // Its name becomes out/<name>: a plain name only.
  spit(dir.file("s.pbtxt"), "name: \"../../x\"\n" + sweepText("axes { path: \"loads[ld1].p_W\" "
                                                              "values: \"1\" }\n")
                                                        .substr(10));
  try {
    loadSweep(dir.file("s.pbtxt"));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.problems()[0], f + ": field name '../../x' holds a '/' (it must be a plain name, "
                                   "not a path) (it names the output folder out/<name>)");
  }
}

// --merge checks every row of every shard table against the sweep's grid and writes nothing
// when one is wrong.
TEST(Sweep, MergeChecksEveryRowAndWritesNothingWhenOneIsWrong) {
  TempDir dir;
  spit(dir.file("s.pbtxt"), sweepText("axes { path: \"loads[ld1].p_W\" values: \"10000\" values: "
                                      "\"20000\" values: \"30000\" }\n"));
  const LoadedSweep s = loadSweep(dir.file("s.pbtxt"));
  ASSERT_EQ(runSweep(s, {dir.file("sh"), 0, 2, 1, true}), 0);
  ASSERT_EQ(runSweep(s, {dir.file("sh"), 1, 2, 1, true}), 0);
  const std::string shard0 = dir.file("sh/sweep_shard_0_of_2.csv");
  const std::string good = slurp(shard0);
  const std::string header = good.substr(0, good.find('\n') + 1);
  const std::string row0 =
      good.substr(header.size(), good.find('\n', header.size()) + 1 - header.size());
  const std::string rest = good.substr(header.size() + row0.size());
  auto replaceFirst = [](std::string text, const std::string& from, const std::string& to) {
    text.replace(text.find(from), from.size(), to);
    return text;
  };
  struct Bad {
    std::string table, problem;
  };
  const std::vector<Bad> bad = {
      {header + replaceFirst(row0, "0,case_0000", "x,case_0000") + rest,
       shard0 + ":2: column case is 'x', not a case of the grid (0 to 2)"},
      {header + replaceFirst(row0, "0,case_0000", "7,case_0007") + rest,
       shard0 + ":2: column case is '7', not a case of the grid (0 to 2)"},
      {header + replaceFirst(row0, ",10000,", ",15000,") + rest,
       shard0 + ":2: column loads[ld1].p_W is '15000', case 0 of this sweep has '10000' (is the "
                "table from another sweep?)"},
      {header + replaceFirst(row0, "0,case_0000", "0,case_0002") + rest,
       shard0 + ":2: column dir is 'case_0002', case 0's folder is case_0000 (is the table from "
                "another sweep?)"},
      {header + replaceFirst(row0, ",ok,", ",fine,") + rest,
       shard0 + ":2: column status is 'fine', not a status microgrid writes (is the table from "
                "another sweep?)"},
      {header + replaceFirst(row0, "\n", ",1\n") + rest,
       shard0 + ":2: the row has 7 columns, the header 6"},
      {header + replaceFirst(row0, "case_0000", "\"case_0000") + rest,
       shard0 + ":2: the row's quoting is broken"},
      {good.substr(0, good.size() - 1),
       shard0 + ":3: the last row has no line end (the table was cut short)"},
  };
  for (const auto& b : bad) {
    spit(shard0, b.table);
    std::filesystem::remove(dir.file("sh/sweep.csv"));
    try {
      mergeSweep(s, dir.file("sh"));
      ADD_FAILURE() << "merged: " << b.problem;
    } catch (const InputError& e) {
      ASSERT_GE(e.problems().size(), 2u);
      EXPECT_EQ(e.problems()[0], b.problem);
      EXPECT_EQ(e.problems().back(),
                "--merge: nothing was written (" + dir.file("sh") + "/sweep.csv)");
    }
    EXPECT_FALSE(std::filesystem::exists(dir.file("sh/sweep.csv"))) << b.problem;
  }
  // A case given twice or missing: a failed merge (exit 1), nothing written either.
  spit(shard0, good + row0);
  EXPECT_EQ(mergeSweep(s, dir.file("sh")), 1);
  EXPECT_FALSE(std::filesystem::exists(dir.file("sh/sweep.csv")));
  spit(shard0, good);
  EXPECT_EQ(mergeSweep(s, dir.file("sh")), 0);
  EXPECT_TRUE(std::filesystem::exists(dir.file("sh/sweep.csv")));
}

// A metric path that the summary will not have is refused before any case runs, at its line
// and column, with the names at the level that failed (issue 15: it was an empty column, exit 0).
TEST(Sweep, MetricPathsAreCheckedBeforeAnyCaseRuns) {
  TempDir dir;
  spit(dir.file("s.pbtxt"), sweepText("axes { path: \"loads[ld1].p_W\" values: \"1000\" }\n") +
                                "metrics: \"buses[b2].windows[fualt].v_rms_V[0]\"\n"
                                "  metrics: \"buses[b2].windows[fault].v_rms_V[3]\"\n"
                                "metrics: \"refactorisations\"\n");
  const LoadedSweep s = loadSweep(dir.file("s.pbtxt"));
  const std::string f = dir.file("s.pbtxt");
  try {
    runSweep(s, {dir.file("out"), 0, 1, 1, true});
    FAIL();
  } catch (const InputError& e) {
    ASSERT_EQ(e.problems().size(), 3u);
    EXPECT_EQ(e.problems()[0],
              f + ":14:1: metric 'buses[b2].windows[fualt].v_rms_V[0]': buses[b2].windows has no "
                  "element [fualt] (it has: prefault, fault, postfault) in the summary.json of "
                  "case_0000");
    EXPECT_EQ(e.problems()[1], f + ":15:3: metric 'buses[b2].windows[fault].v_rms_V[3]': "
                                   "buses[b2].windows[fault].v_rms_V has 3 elements, no [3] in "
                                   "the summary.json of case_0000");
    EXPECT_EQ(e.problems()[2].rfind(f + ":16:1: metric 'refactorisations': no 'refactorisations' "
                                        "in the summary (it has: case, status, dt_s,",
                                    0),
              0u)
        << e.problems()[2];
  }
  EXPECT_FALSE(std::filesystem::exists(dir.file("out")));
}

// Linked paths move with their axis (value k with value k): the grid is the product of the axes
// only, each linked path is a column, and a linked path of another length is refused.
TEST(Sweep, LinkedPathsMoveTogetherWithTheirAxis) {
  TempDir dir;
  spit(dir.file("s.pbtxt"), sweepText(R"pb(
         axes {
           path: "loads[ld1].p_W"
           values: "10000"
           values: "20000"
           values: "30000"
           linked { path: "loads[ld1].q_var" values: "1000" values: "2000" values: "3000" }
           linked {
             path: "faults[f1].r_fault_ohm"
             range { from: 0.5 to: 1.5 count: 3 }
           }
         }
         axes { path: "loads[ld2].p_W" values: "0" values: "500" }
       )pb"));
  const LoadedSweep s = loadSweep(dir.file("s.pbtxt"));
  ASSERT_EQ(s.grid.size(), 6u);
  EXPECT_EQ(s.columns, (std::vector<std::string>{"loads[ld1].p_W", "loads[ld1].q_var",
                                                 "faults[f1].r_fault_ohm", "loads[ld2].p_W"}));
  EXPECT_EQ(s.grid[0].values, (std::vector<std::string>{"10000", "1000", "0.5", "0"}));
  EXPECT_EQ(s.grid[1].values, (std::vector<std::string>{"10000", "1000", "0.5", "500"}));
  EXPECT_EQ(s.grid[3].values, (std::vector<std::string>{"20000", "2000", "1", "500"}));
  EXPECT_EQ(s.grid[5].values, (std::vector<std::string>{"30000", "3000", "1.5", "500"}));
  EXPECT_EQ(s.grid[4].overrides.back(), "loads[ld2].p_W=0");
  EXPECT_EQ(s.grid[4].overrides[s.grid[4].overrides.size() - 2], "faults[f1].r_fault_ohm=1.5");

  spit(dir.file("bad.pbtxt"), sweepText(R"pb(
         axes {
           path: "loads[ld1].p_W"
           values: "1" values: "2"
           linked { path: "loads[ld1].q_var" values: "1" }
           linked { path: "loads[ld1].p_W" values: "3" values: "4" }
         }
       )pb"));
  try {
    loadSweep(dir.file("bad.pbtxt"));
    FAIL();
  } catch (const InputError& e) {
    const std::string f = dir.file("bad.pbtxt");
    ASSERT_EQ(e.problems().size(), 2u);
    EXPECT_EQ(e.problems()[0], f + ":12:10: axes[0].linked[0]: 1 values for 'loads[ld1].q_var', "
                                   "its axis 'loads[ld1].p_W' has 2 (linked paths move together, "
                                   "value k with value k)");
    EXPECT_EQ(e.problems()[1],
              f + ":12:10: axes[0].linked[1]: path 'loads[ld1].p_W' is swept twice");
  }
}

// With plot: one PNG per numeric metric against the first axis, a line (a data block) per value
// of the second; every point is the CSV's number of that case, and plots.gp redraws them.
TEST(Sweep, PlotsEachMetricAgainstTheAxes) {
  TempDir dir;
  spit(dir.file("s.pbtxt"), sweepText(R"pb(
         axes {
           path: "loads[ld1].p_W"
           values: "10000"
           values: "30000"
           linked { path: "loads[ld1].q_var" values: "0" values: "3000" }
         }
         axes { path: "faults[f1].r_fault_ohm" values: "0.5" values: "2" values: "5" }
         plot: true
       )pb") + "metrics: \"status\"\n");
  const LoadedSweep s = loadSweep(dir.file("s.pbtxt"));
  ASSERT_EQ(runSweep(s, {dir.file("out"), 0, 1, 2, true}), 0);
  std::vector<std::vector<std::string>> csv;  // rows after the header
  {
    std::istringstream rows(slurp(dir.file("out/sweep.csv")));
    std::string row;
    std::getline(rows, row);
    while (std::getline(rows, row)) {
      csv.emplace_back();
      ASSERT_TRUE(splitCsvRow(row, csv.back()));
    }
  }
  ASSERT_EQ(csv.size(), 6u);
  // Columns: case, dir, p_W, q_var, r_fault_ohm, status, v_rms, steps, status: the text column
  // (the metric "status") gets no plot.
  const std::string stem = dir.file("out/plots/1_buses_b2_windows_prefault_v_rms_V_0");
  for (const std::string& png : {stem + ".png", dir.file("out/plots/2_steps.png")}) {
    const std::string bytes = slurp(png);
    ASSERT_GT(bytes.size(), 1000u) << png;
    EXPECT_EQ(bytes.substr(1, 3), "PNG") << png;
  }
  EXPECT_FALSE(std::filesystem::exists(dir.file("out/plots/3_status.png")));
  // The data, in plots.gp: three blocks of metric column 6 (r_fault_ohm 0.5, 2, 5), each with
  // the two p_W values as x.
  const std::string gp = slurp(dir.file("out/plots/plots.gp"));
  std::istringstream data(gp.substr(gp.find("$d6_0 << EOD")));
  std::string line;
  int block = -1, points = 0;
  const char* r_fault[] = {"0.5", "2", "5"};
  while (std::getline(data, line) && line.rfind("set ", 0) != 0) {
    if (line.rfind("$d6_", 0) == 0) {
      ++block;
      ASSERT_LT(block, 3);
      EXPECT_EQ(line, "$d6_" + std::to_string(block) + " << EOD");
      ASSERT_TRUE(std::getline(data, line));
      EXPECT_EQ(line, std::string("# ") + r_fault[block]);
      continue;
    }
    if (line == "EOD") continue;
    std::istringstream cells(line);
    double x = 0, y = 0;
    cells >> x >> y;
    const auto& row = csv[static_cast<std::size_t>(points % 2) * 3 +
                          static_cast<std::size_t>(block)];  // last axis fastest
    EXPECT_EQ(row[4], r_fault[block]);
    EXPECT_EQ(x, std::stod(row[2]));
    EXPECT_EQ(y, std::stod(row[6]));
    ++points;
  }
  EXPECT_EQ(points, 6);
  EXPECT_NE(gp.find("set output '1_buses_b2_windows_prefault_v_rms_V_0.png'"), std::string::npos);
  EXPECT_EQ(gp.find(dir.path()), std::string::npos);  // relative: redraws from the folder
}

TEST(Sweep, CaseDirectoryNames) {
  EXPECT_EQ(caseDirName(7, 10), "case_0007");
  EXPECT_EQ(caseDirName(7, 123456), "case_000007");
}

}  // namespace
}  // namespace mg::cases

namespace mg::cases {
namespace {

TEST(Sweep, LibrarySweepIsValid) {
  const LoadedSweep s = loadSweep(std::string(MG_SOURCE_DIR) + "/cases/network_demo_sweep.pbtxt");
  EXPECT_EQ(s.grid.size(), 6u);
  for (const auto& c : s.grid)
    EXPECT_NO_THROW(loadCaseText(s.base_text, s.base_path, c.overrides, "x"));
}

TEST(Sweep, ReadmeExampleCaseIsValid) {
  // The case of cases/README.md, "Writing a case from scratch", validates as shown there.
  const std::string readme = slurp(std::string(MG_SOURCE_DIR) + "/cases/README.md");
  const auto start = readme.find("```\nmetadata { name: \"feeder\"");
  ASSERT_NE(start, std::string::npos);
  const auto end = readme.find("```", start + 4);
  const std::string text = readme.substr(start + 4, end - start - 4);
  EXPECT_NO_THROW(loadCaseText(text, "feeder.pbtxt", {}, "feeder"));
  try {
    loadCaseText(text, "feeder.pbtxt", {"lines[cable].r1_ohm_per_km=-0.2"}, "feeder");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(),
                 "--set 'lines[cable].r1_ohm_per_km=-0.2': line 'cable': field r1_ohm_per_km must "
                 "be >= 0 (got -0.2)");
  }
}

}  // namespace
}  // namespace mg::cases
