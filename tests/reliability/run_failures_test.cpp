// How a run ends when it cannot finish: divergence (exit 1, "status": "diverged" with a
// diagnosis), SIGINT / SIGTERM (exit 130 / 143, "status": "interrupted"), and the output folder
// rule (no overwrite without --force; DIR.tmp-<pid> renamed to DIR however the run ends).
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <thread>

#include <nlohmann/json.hpp>

#include "tests/app/cli.h"
#include "tests/reliability/grid.h"

namespace mg::app::testing {
namespace {

namespace fs = std::filesystem;

// The source steps to twice its voltage at 0.02 s, beyond voltage_limit_pu = 1.2.
const std::string kDiverges =
    R"(metadata { name: "diverges" } solver { dt_s: 1e-5 t_end_s: 0.05 voltage_limit_pu: 1.2 })" +
    kGrid + R"(events { t_s: 0.02 source { source: "g" v_ll_rms_V: 800 } })";

// summary.json of a run, parsed.
nlohmann::json summaryOf(const std::string& path) { return nlohmann::json::parse(slurp(path)); }

double number(const nlohmann::json& j, const std::string& key) { return j.at(key).get<double>(); }

// Rows of waveforms.csv after the header, and the time of the last one.
std::pair<std::size_t, double> csvRows(const std::string& path) {
  const auto rows = lines(slurp(path));
  if (rows.size() < 2) return {0, -1.0};
  return {rows.size() - 1, std::stod(rows.back().substr(0, rows.back().find(',')))};
}

bool anyTmpSibling(const std::string& dir) {
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().find(".tmp-") != std::string::npos) return true;
  return false;
}

TEST(Divergence, NodeVoltageBeyondLimitStopsWithDiagnosisAndFlushedCsv) {
  TempDir dir;
  spit(dir.file("case.pbtxt"), kDiverges);
  const Result r = microgrid({"run", "case.pbtxt", "--out", "out", "--quiet"}, dir.path());
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.err.find("diverged at t = 0.0200"), std::string::npos) << r.err;
  const nlohmann::json s = summaryOf(dir.file("out/summary.json"));
  EXPECT_EQ(s.at("status"), "diverged") << s;
  const nlohmann::json& d = s.at("divergence");
  EXPECT_EQ(d.at("where").get<std::string>().rfind("node b", 0), 0u) << d;
  EXPECT_EQ(d.at("quantity"), "voltage [V]") << d;
  EXPECT_EQ(s.at("error").get<std::string>().rfind("diverged at t = 0.0200", 0), 0u) << s;
  const double t_fail = number(d, "t_s"), t_reached = number(s, "t_reached_s");
  EXPECT_GT(t_fail, 0.02);
  EXPECT_LT(t_fail, 0.0205);
  EXPECT_GT(std::abs(number(d, "value")), 1.2 * 400 * std::sqrt(2.0 / 3.0));
  // Every step up to the last good one is in the CSV (record_every 1), none after.
  const auto [rows, t_last] = csvRows(dir.file("out/waveforms.csv"));
  EXPECT_NEAR(t_last, t_reached, 1e-9);
  EXPECT_LT(t_last, t_fail);
  EXPECT_EQ(rows, static_cast<std::size_t>(std::llround(t_reached / 1e-5)) + 1);
  EXPECT_TRUE(fs::exists(dir.file("out/case.pbtxt")));
  EXPECT_FALSE(anyTmpSibling(dir.path()));
}

TEST(Divergence, InverterDcLinkBeyondLimitIsCaughtByTheStateGuard) {
  TempDir dir;
  spit(dir.file("case.pbtxt"), R"(solver { dt_s: 1e-5 t_end_s: 0.05 }
buses { name: "b1" v_ll_rms_V: 190 }
inverters { name: "inv1" bus: "b1" }
loads { name: "ld" bus: "b1" p_W: 1000 }
events { t_s: 0.02 dc_step { inverter: "inv1" v_dc_V: 5000 } })");
  const Result r = microgrid({"run", "case.pbtxt", "--out", "out", "--quiet"}, dir.path());
  EXPECT_EQ(r.code, 1) << r.err;
  const nlohmann::json s = summaryOf(dir.file("out/summary.json"));
  EXPECT_EQ(s.at("status"), "diverged") << s;
  const nlohmann::json& d = s.at("divergence");
  EXPECT_EQ(d.at("where"), "inverter 'inv1'") << d;
  EXPECT_EQ(d.at("quantity"), "dc-link voltage v_dc [V] (limit 2900)") << d;
  EXPECT_EQ(number(d, "value"), 5000);
  EXPECT_GE(number(d, "t_s"), 0.02);
  EXPECT_LT(number(d, "t_s"), 0.02 + 17e-5);  // checked every 16 steps
  EXPECT_EQ(number(s, "t_reached_s"), number(d, "t_s"));
}

// `microgrid run` on the long case, `sig` sent after about 1 s; the exit code.
int runLongAndSignal(const TempDir& dir, int sig) {
  spit(dir.file("case.pbtxt"), kLong);
  return runAndSignal(dir.path(), {"run", "case.pbtxt", "--out", "out", "--quiet"}, {sig});
}

void expectInterrupted(const TempDir& dir, const char* signal_name) {
  const nlohmann::json s = summaryOf(dir.file("out/summary.json"));
  EXPECT_EQ(s.at("status"), "interrupted") << s;
  EXPECT_EQ(s.at("error").get<std::string>().rfind(
                std::string("interrupted by ") + signal_name + " at t = ", 0),
            0u)
      << s;
  const double t_reached = number(s, "t_reached_s");
  EXPECT_GT(t_reached, 0.0);
  EXPECT_LT(t_reached, 100.0);
  // Times for people (issue 15): the message's time and t_reached_s are steps * dt_s to nine
  // significant digits, the same number, written with no more than nine digits.
  const std::string error = s.at("error").get<std::string>();
  const std::size_t at = error.find(" at t = ");
  ASSERT_NE(at, std::string::npos) << error;
  const std::string t_text = error.substr(at + 8, error.find(" s", at + 8) - at - 8);
  EXPECT_EQ(std::stod(t_text), t_reached) << error;
  std::string mantissa = t_text.substr(0, t_text.find('e'));
  mantissa.erase(std::remove(mantissa.begin(), mantissa.end(), '.'), mantissa.end());
  mantissa.erase(0, mantissa.find_first_not_of('0'));  // leading zeros are not significant
  EXPECT_LE(mantissa.size(), 9u) << t_text;
  const double exact = number(s, "steps") * number(s, "dt_s");
  EXPECT_LE(std::abs(t_reached - exact), 5e-9 * exact) << t_reached << " vs " << exact;
  const auto [rows, t_last] = csvRows(dir.file("out/waveforms.csv"));
  EXPECT_NEAR(t_last, t_reached, 1e-9);  // complete up to t_reached_s
  EXPECT_EQ(rows, static_cast<std::size_t>(number(s, "steps")) + 1);
  EXPECT_FALSE(anyTmpSibling(dir.path()));
}

TEST(Interruption, SigintStopsAtTheNextStepKeepsOutputsExits130) {
  TempDir dir;
  EXPECT_EQ(runLongAndSignal(dir, SIGINT), 130) << slurp(dir.file(".stderr"));
  expectInterrupted(dir, "SIGINT");
}

TEST(Interruption, SigtermStopsAtTheNextStepKeepsOutputsExits143) {
  TempDir dir;
  EXPECT_EQ(runLongAndSignal(dir, SIGTERM), 143) << slurp(dir.file(".stderr"));
  expectInterrupted(dir, "SIGTERM");
}

TEST(OutputFolder, NonEmptyFolderNeedsForceAndForceReplacesOnlyARunsFolder) {
  TempDir dir;
  spit(dir.file("case.pbtxt"), kShort);
  fs::create_directories(dir.file("empty"));
  Result r = microgrid({"run", "case.pbtxt", "--out", "empty", "--quiet"}, dir.path());
  EXPECT_EQ(r.code, 0) << r.err;  // an existing empty folder is fine
  EXPECT_TRUE(fs::exists(dir.file("empty/summary.json")));

  r = microgrid({"run", "case.pbtxt", "--out", "empty", "--quiet"}, dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--out 'empty': the folder exists and is not empty (a previous run?): "
                       "choose another --out, or add --force to replace it"),
            std::string::npos)
      << r.err;

  // A run's own outputs are replaced.
  const std::string first = slurp(dir.file("empty/summary.json"));
  r = microgrid({"run", "case.pbtxt", "--out", "empty", "--quiet", "--force"}, dir.path());
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(slurp(dir.file("empty/summary.json")), first);  // a new run (its wall time differs)
  EXPECT_TRUE(fs::exists(dir.file("empty/waveforms.csv")));

  // A file of the user's in it: refused, nothing removed (output_safety_test.cpp has more).
  spit(dir.file("empty/note.txt"), "mine");
  r = microgrid({"run", "case.pbtxt", "--out", "empty", "--quiet", "--force"}, dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err,
            "--out 'empty': --force replaces only what microgrid writes, and the folder also holds "
            "note.txt: move them away or choose another --out\n");
  EXPECT_EQ(slurp(dir.file("empty/note.txt")), "mine");
  EXPECT_TRUE(fs::exists(dir.file("empty/waveforms.csv")));

  fs::create_directories(dir.file("notes"));
  spit(dir.file("notes/thesis.tex"), "precious");
  r = microgrid({"run", "case.pbtxt", "--out", "notes", "--quiet", "--force"}, dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(slurp(dir.file("notes/thesis.tex")), "precious");
  // Only microgrid's kind of files, but none that marks a run: not a folder microgrid wrote.
  fs::create_directories(dir.file("csvs"));
  spit(dir.file("csvs/waveforms.csv"), "t_s\n");
  r = microgrid({"run", "case.pbtxt", "--out", "csvs", "--quiet", "--force"}, dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err,
            "--out 'csvs': --force replaces only a folder microgrid wrote (holding case.pbtxt, a "
            "sweep's case_* folders or a decouple study's decoupling.csv), and this one is not: "
            "choose another --out\n");

  r = microgrid({"run", "case.pbtxt", "--out", ".", "--quiet", "--force"}, dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err.rfind("--out '.': is the current folder or one above it (", 0), 0u) << r.err;
  EXPECT_FALSE(anyTmpSibling(dir.path()));
}

TEST(OutputFolder, FailedRunIsStillRenamedToDir) {
  TempDir dir;
  spit(dir.file("case.pbtxt"), kDiverges);
  fs::create_directories(dir.file("runs"));
  const Result r = microgrid({"run", "case.pbtxt", "--out", "runs/a", "--quiet"}, dir.path());
  EXPECT_EQ(r.code, 1);
  EXPECT_TRUE(fs::exists(dir.file("runs/a/summary.json")));
  EXPECT_FALSE(anyTmpSibling(dir.file("runs")));
}

TEST(OutputFolder, SweepCaseFoldersFollowTheSameRule) {
  TempDir dir;
  spit(dir.file("case.pbtxt"), kShort);
  spit(dir.file("sweep.pbtxt"), R"(name: "s" base_case: "case.pbtxt"
axes { path: "loads[ld].p_W" values: "1000" values: "2000" }
metrics: "steps")");
  Result r =
      microgrid({"sweep", "sweep.pbtxt", "--out", "sw", "--quiet", "--jobs", "2"}, dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir.file("sw/case_0000/summary.json")));
  EXPECT_TRUE(fs::exists(dir.file("sw/case_0001/summary.json")));
  r = microgrid({"sweep", "sweep.pbtxt", "--out", "sw", "--quiet"}, dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--out 'sw/case_0000': the folder exists and is not empty"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("--out 'sw/case_0001'"), std::string::npos) << r.err;
  r = microgrid({"sweep", "sweep.pbtxt", "--out", "sw", "--quiet", "--force"}, dir.path());
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_FALSE(anyTmpSibling(dir.file("sw")));
  r = microgrid({"validate", "case.pbtxt", "--force"}, dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("option --force does not apply to 'validate'"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace mg::app::testing
