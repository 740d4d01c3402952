// `microgrid generate radial`: the printed case runs as is, and bad options exit 2.
#include <gtest/gtest.h>

#include <string>
#include <utility>
#include <vector>

#include "tests/app/cli.h"

namespace mg::app::testing {
namespace {

TEST(GenerateCli, PrintsACaseThatValidatesAndRuns) {
  TempDir dir;
  const Result g = microgrid({"generate", "radial", "--inverters", "7", "--seed", "4", "--per-bus",
                              "3", "--t-end", "0.02"},
                             dir.path());
  ASSERT_EQ(g.code, 0) << g.err;
  spit(dir.path() + "/r7.pbtxt", g.out);
  const Result v = microgrid({"validate", "r7.pbtxt"}, dir.path());
  ASSERT_EQ(v.code, 0) << v.err;
  EXPECT_NE(v.out.find("3 buses, 2 lines, 3 loads, 0 sources, 0 breakers, 0 transformers, 0 "
                       "faults, 7 inverters"),
            std::string::npos)
      << v.out;
  const Result r = microgrid({"run", "r7.pbtxt", "--out", "o", "--quiet"}, dir.path());
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(jsonFile(dir.path() + "/o/summary.json").at("status"), "ok");
}

// A finding per inverter on a large feeder: stderr shows at most 5 of one kind, in their order,
// then one line for the rest of that kind; summary.json keeps them all. The expected text is
// built from the run's own summary.json.
TEST(GenerateCli, HealthWarningsOfOneKindAreCappedOnStderr) {
  TempDir dir;
  const Result g = microgrid(
      {"generate", "radial", "--inverters", "12", "--seed", "3", "--t-end", "0.002"}, dir.path());
  ASSERT_EQ(g.code, 0) << g.err;
  spit(dir.path() + "/r12.pbtxt", g.out);
  const Result r = microgrid({"run", "r12.pbtxt", "--out", "o", "--quiet"}, dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json summary = jsonFile(dir.path() + "/o/summary.json");
  const nlohmann::json& findings = summary.at("health").at("findings");
  std::vector<std::pair<std::string, int>> kinds;
  std::string want;
  const std::string at = "microgrid run: radial_12: warning: ";
  for (const auto& f : findings) {
    const std::string kind = f.at("kind").get<std::string>();
    auto it = kinds.begin();
    while (it != kinds.end() && it->first != kind) ++it;
    if (it == kinds.end()) it = kinds.insert(kinds.end(), {kind, 0});
    if (++it->second <= 5) want += at + f.at("message").get<std::string>() + "\n";
  }
  int ripple = 0;
  for (const auto& [kind, count] : kinds) {
    if (kind == "switching_ripple") ripple = count;
    if (count > 5)
      want += at + std::to_string(count - 5) + " more " + kind +
              " findings (summary.json health.findings lists all " + std::to_string(count) + ")\n";
  }
  want += "microgrid run: radial_12: health verdict suspect (" + std::to_string(findings.size()) +
          " findings)\n";
  // The generated inverters ripple above half their rated peak current (v_dc 330-370 V on the
  // Table I filter): one finding each, so the cap acts.
  EXPECT_EQ(ripple, 12);
  EXPECT_EQ(r.err, want);
}

// summary.json without the fields that differ between the runs by design: the wall time, the
// thread count and the override that set it. Numbers are compared exactly (shortest round-trip
// text parses back to the same double).
nlohmann::json withoutRunFields(nlohmann::json summary) {
  for (const char* key : {"wall_s", "realtime_factor", "threads", "overrides"}) summary.erase(key);
  return summary;
}

// Issue 6: results are bit-identical for any number of threads. 300 inverters, so the bank's
// beginStep and update run on both threads (InverterBank::kDefaultParallelThreshold = 128 for
// beginStep, twice that for the update, which the passive bank then shares), and the metric
// window covers half the run.
TEST(GenerateCli, OneAndTwoThreadsGiveIdenticalSummaryAndWaveforms) {
  TempDir dir;
  const Result g = microgrid(
      {"generate", "radial", "--inverters", "300", "--seed", "2", "--t-end", "0.004"}, dir.path());
  ASSERT_EQ(g.code, 0) << g.err;
  spit(dir.path() + "/r300.pbtxt", g.out);
  for (const char* threads : {"1", "2"}) {
    const Result r = microgrid(
        {"run", "r300.pbtxt", "--out", std::string("t") + threads, "--threads", threads, "--quiet"},
        dir.path());
    ASSERT_EQ(r.code, 0) << r.err;
  }
  const nlohmann::json s1 = jsonFile(dir.path() + "/t1/summary.json");
  const nlohmann::json s2 = jsonFile(dir.path() + "/t2/summary.json");
  EXPECT_EQ(s2.at("threads"), 2);
  EXPECT_EQ(s2.at("overrides"), nlohmann::json({"solver.threads=2"}));
  EXPECT_TRUE(
      s1.at("inverters").at(0).at("windows").at(0).at("phases").at(0).at("e_rms_V").is_number());
  EXPECT_EQ(withoutRunFields(s1), withoutRunFields(s2));
  const std::string w1 = slurp(dir.path() + "/t1/waveforms.csv");
  EXPECT_GT(lines(w1).size(), 40u);  // a row every 100 us
  EXPECT_TRUE(w1 == slurp(dir.path() + "/t2/waveforms.csv")) << "waveforms.csv differ";
}

TEST(GenerateCli, BadOptionsExitTwoWithTheirMessage) {
  TempDir dir;
  const std::vector<std::pair<std::vector<std::string>, std::string>> bad = {
      {{"generate", "radial"}, "--inverters is required (see microgrid generate radial --help)"},
      {{"generate", "mesh", "--inverters", "3"},
       "generate takes one generator name: radial, got 'mesh' (see microgrid generate --help)"},
      {{"generate", "radial", "--inverters", "3", "--fidelity", "FAST"},
       "generate radial: --fidelity must be SWITCHING, AVERAGED or IDEAL (got 'FAST')"},
      {{"generate", "radial", "--inverters", "3", "--outer", "ISOCHRONOUS"},
       "generate radial: --outer must be DROOP, VSM or NONE (got 'ISOCHRONOUS')"},
      {{"run", "--inverters", "3"},
       "option --inverters does not apply to 'run' (it is an option of 'generate radial'; see "
       "microgrid run --help)"},
  };
  for (const auto& [args, message] : bad) {
    const Result r = microgrid(args, dir.path());
    EXPECT_EQ(r.code, 2) << message;
    EXPECT_EQ(lines(r.err), std::vector<std::string>{message});
    EXPECT_EQ(r.out, "") << message;
  }
}

}  // namespace
}  // namespace mg::app::testing
