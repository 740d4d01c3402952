// Shortening (issue 15, point 3): `--set solver.t_end_s=X` and a sweep axis over it drop the
// events and windows after X with one note and clip the window X ends inside, through the built
// binary on the shipped network demo (events at 0.06 and 0.1 s; windows prefault [0.02, 0.06],
// fault [0.06, 0.1], postfault [0.12, 0.16]; 50 Hz, dt 10 us).
#include <gtest/gtest.h>

#include "tests/app/cli.h"

namespace mg::app::testing {
namespace {

const std::string kDemo = std::string(MG_SOURCE_DIR) + "/cases/network_demo.pbtxt";

const nlohmann::json* window(const nlohmann::json& summary, const std::string& bus,
                             const std::string& name) {
  for (const auto& b : summary.at("buses"))
    if (b.at("name") == bus)
      for (const auto& w : b.at("windows"))
        if (w.at("name") == name) return &w;
  return nullptr;
}

TEST(Shorten, DropsLaterEventsAndWindowsAndClipsTheStraddlingOne) {
  TempDir dir;
  const Result r = microgrid(
      {"run", kDemo, "--out", "short", "--quiet", "--set", "solver.t_end_s=0.08"}, dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json s = jsonFile(dir.file("short/summary.json"));
  EXPECT_EQ(s.at("status"), "ok");
  EXPECT_EQ(s.at("t_end_s"), 0.08);
  EXPECT_EQ(s.at("t_reached_s"), 0.08);  // 8000 steps of 10 us, to nine digits
  EXPECT_EQ(s.at("steps"), 8000);
  const nlohmann::json& sh = s.at("shortened");
  EXPECT_EQ(sh.at("t_end_s"), 0.08);
  ASSERT_EQ(sh.at("dropped_events").size(), 1u);
  EXPECT_EQ(sh.at("dropped_events")[0].at("name"), "events[1] (fault_clear 'f1')");
  EXPECT_EQ(sh.at("dropped_events")[0].at("t_s"), 0.1);
  ASSERT_EQ(sh.at("dropped_windows").size(), 1u);
  EXPECT_EQ(sh.at("dropped_windows")[0].at("name"), "postfault");
  EXPECT_EQ(sh.at("dropped_windows")[0].at("t0_s"), 0.12);
  EXPECT_EQ(sh.at("dropped_windows")[0].at("t1_s"), 0.16);
  ASSERT_EQ(sh.at("clipped_windows").size(), 1u);
  EXPECT_EQ(sh.at("clipped_windows")[0].at("name"), "fault");
  EXPECT_EQ(sh.at("clipped_windows")[0].at("t1_s"), 0.08);
  EXPECT_EQ(sh.at("clipped_windows")[0].at("t1_s_case"), 0.1);
  // One note, on stderr and in summary.json, the same text.
  ASSERT_EQ(s.at("notes").size(), 1u);
  const std::string note = s.at("notes")[0];
  EXPECT_EQ(note,
            "solver.t_end_s = 0.08 s (set by an override) ends the run before events[1] "
            "(fault_clear 'f1') at 0.1 s, window 'postfault' [0.12, 0.16 s]: dropped; inside "
            "window 'fault' [0.06, 0.1 s]: clipped to end at 0.08 s");
  const std::vector<std::string> err = lines(r.err);
  EXPECT_EQ(std::count(err.begin(), err.end(), "microgrid run: network_demo: note: " + note), 1)
      << r.err;
  // The windows as run: prefault whole, fault clipped and marked, postfault gone.
  ASSERT_NE(window(s, "b2", "prefault"), nullptr);
  EXPECT_FALSE(window(s, "b2", "prefault")->contains("clipped"));
  const nlohmann::json* fault = window(s, "b2", "fault");
  ASSERT_NE(fault, nullptr);
  EXPECT_EQ(fault->at("clipped"), true);
  EXPECT_EQ(fault->at("t1_s_case"), 0.1);
  EXPECT_EQ(window(s, "b2", "postfault"), nullptr);
  // The case as run is the shortened case: it validates with no note.
  const Result again = microgrid({"validate", "short/case.pbtxt"}, dir.path());
  EXPECT_EQ(again.code, 0) << again.err;
  EXPECT_EQ(again.err, "");

  // The clipped window's metrics are those of the window [0.06, 0.08] in the full run: up to
  // 0.08 s both runs take the same steps (the clear at 0.1 s is later), so they are equal to the
  // last bit.
  const Result full = microgrid(
      {"run", kDemo, "--out", "full", "--quiet", "--set", "windows[fault].t1_s=0.08"}, dir.path());
  ASSERT_EQ(full.code, 0) << full.err;
  const nlohmann::json f = jsonFile(dir.file("full/summary.json"));
  ASSERT_NE(window(f, "b2", "fault"), nullptr);
  EXPECT_FALSE(f.contains("shortened"));
  EXPECT_FALSE(window(f, "b2", "fault")->contains("clipped"));
  EXPECT_EQ(window(f, "b2", "fault")->at("v_rms_V"), fault->at("v_rms_V"));
  EXPECT_EQ(window(f, "b2", "fault")->at("v_peak_V"), fault->at("v_peak_V"));
  EXPECT_EQ(window(f, "b2", "prefault")->at("v_rms_V"), window(s, "b2", "prefault")->at("v_rms_V"));
}

// Clipped to 10 ms, less than one 20 ms cycle: the fault window is dropped, saying why.
TEST(Shorten, WindowClippedToLessThanACycleIsDropped) {
  TempDir dir;
  const Result r = microgrid(
      {"run", kDemo, "--out", "o", "--quiet", "--set", "solver.t_end_s=0.07"}, dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json s = jsonFile(dir.file("o/summary.json"));
  const nlohmann::json& dropped = s.at("shortened").at("dropped_windows");
  ASSERT_EQ(dropped.size(), 2u);
  EXPECT_EQ(dropped[0].at("name"), "fault");
  EXPECT_EQ(dropped[0].at("why"), "clipped to 0.01 s, less than one nominal cycle (0.02 s)");
  EXPECT_EQ(dropped[1].at("name"), "postfault");
  EXPECT_FALSE(dropped[1].contains("why"));
  EXPECT_TRUE(s.at("shortened").at("clipped_windows").empty());
  EXPECT_NE(window(s, "b2", "prefault"), nullptr);
  EXPECT_EQ(window(s, "b2", "fault"), nullptr);
}

// Dropped items are still checked; a case file whose own t_end_s is before its events is still
// refused (a typo there is not a shortening); a snapshot after the new end is refused clearly.
TEST(Shorten, DroppedItemsAreStillValidated) {
  TempDir dir;
  Result r = microgrid(
      {"validate", kDemo, "--set", "solver.t_end_s=0.08", "--set", "events[1].fault_clear=zz"},
      dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(lines(r.err).at(0),
            "--set 'events[1].fault_clear=zz': events[1]: field fault_clear: no fault 'zz' "
            "(faults: f1)")
      << r.err;
  r = microgrid(
      {"validate", kDemo, "--set", "solver.t_end_s=0.08", "--set", "windows[postfault].t0_s=0.2"},
      dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(lines(r.err).at(0),
            kDemo + ":31:40: window 'postfault': field t1_s must be > t0_s = 0.2 (got 0.16)")
      << r.err;
  r = microgrid(
      {"validate", kDemo, "--set", "solver.t_end_s=0.08", "--set", "outputs.snapshot_at_s=0.1"},
      dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(lines(r.err).at(0),
            "--set 'outputs.snapshot_at_s=0.1': outputs: field snapshot_at_s = 0.1 must be in (0, "
            "t_end_s = 0.08] (0: no snapshot): the override of solver.t_end_s ends the run before "
            "it (add --set outputs.snapshot_at_s=0, or a time before the end)")
      << r.err;
  std::string text = slurp(kDemo);
  const std::string from = "t_end_s: 0.16", to = "t_end_s: 0.08";
  ASSERT_NE(text.find(from), std::string::npos);
  text.replace(text.find(from), from.size(), to);
  spit(dir.file("short.pbtxt"), text);
  r = microgrid({"validate", "short.pbtxt"}, dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(lines(r.err).at(0),
            "short.pbtxt:23:10: events[1]: field t_s must be in [0, t_end_s = 0.08] (got 0.1)")
      << r.err;
}

// A sweep axis over t_end_s: each case shortened on its own, the dropped window's metric empty in
// its row and the note on stderr.
TEST(Shorten, SweepAxisOverTheEnd) {
  TempDir dir;
  spit(dir.file("network_demo.pbtxt"), slurp(kDemo));
  spit(dir.file("sweep.pbtxt"),
       "name: \"tend\"\nbase_case: \"network_demo.pbtxt\"\n"
       "axes { path: \"solver.t_end_s\" values: \"0.08\" values: \"0.16\" }\n"
       "metrics: \"buses[b2].windows[postfault].v_rms_V[0]\"\nmetrics: \"t_reached_s\"\n");
  const Result r = microgrid({"sweep", "sweep.pbtxt", "--out", "o"}, dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  const std::vector<std::string> rows = lines(slurp(dir.file("o/sweep.csv")));
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[1], "0,case_0000,0.08,ok,,0.08");
  EXPECT_EQ(rows[2].rfind("1,case_0001,0.16,ok,2", 0), 0u) << rows[2];
  EXPECT_EQ(rows[2].substr(rows[2].size() - 5), ",0.16");
  const nlohmann::json s0 = jsonFile(dir.file("o/case_0000/summary.json"));
  const nlohmann::json s1 = jsonFile(dir.file("o/case_0001/summary.json"));
  ASSERT_EQ(s0.at("notes").size(), 1u);
  EXPECT_FALSE(s1.contains("notes"));
  EXPECT_FALSE(s1.contains("shortened"));
  const std::vector<std::string> err = lines(r.err);
  EXPECT_EQ(std::count(err.begin(), err.end(),
                       "[1/2] case_0000 note: " + s0.at("notes")[0].get<std::string>()) +
                std::count(err.begin(), err.end(),
                           "[2/2] case_0000 note: " + s0.at("notes")[0].get<std::string>()),
            1)
      << r.err;
}

}  // namespace
}  // namespace mg::app::testing
