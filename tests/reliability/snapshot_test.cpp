// Snapshots (cases/snapshot.h), driving the built binary: a run continued from a snapshot is
// bit-identical to the uninterrupted run (every waveform sample after the snapshot's time, every
// metric window after it, and the complete final state, compared exactly); a snapshot of another
// topology is refused; a case differing only in later events and t_end is accepted; and every
// hostile snapshot file (missing, empty, truncated at any point, a flipped byte, another
// version, a checksum-valid but impossible time) is refused with exit 2 and a message naming the
// file, never a crash, leaving no output folder.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/state_io.h"
#include "tests/app/cli.h"
#include "tests/reliability/grid.h"

namespace mg::app::testing {
namespace {

namespace fs = std::filesystem;

const fs::path kCases = fs::path(MG_SOURCE_DIR) / "cases";
constexpr std::size_t kHeaderBytes = 40;  // magic, version, hash, length, checksum

// waveforms.csv parsed: the header and each row's numbers (strtod gives back the exact double
// the recorder wrote: it prints the shortest round-trip form).
struct Csv {
  std::string header;
  std::vector<std::vector<double>> rows;
};
Csv readCsv(const std::string& path) {
  Csv c;
  const auto text = lines(slurp(path));
  if (text.empty()) return c;
  c.header = text[0];
  for (std::size_t k = 1; k < text.size(); ++k) {
    if (text[k].empty()) continue;
    std::vector<double> row;
    std::size_t start = 0;
    for (std::size_t comma; (comma = text[k].find(',', start)) != std::string::npos;
         start = comma + 1)
      row.push_back(std::strtod(text[k].substr(start, comma - start).c_str(), nullptr));
    row.push_back(std::strtod(text[k].substr(start).c_str(), nullptr));
    c.rows.push_back(row);
  }
  return c;
}

// Every metric window of summary.json, by kind, element and window name.
std::map<std::string, nlohmann::json> windows(const nlohmann::json& s) {
  std::map<std::string, nlohmann::json> out;
  for (const char* kind : {"inverters", "buses"})
    if (s.contains(kind))
      for (const auto& e : s.at(kind))
        for (const auto& w : e.at("windows"))
          out[std::string(kind) + "/" + e.at("name").get<std::string>() + "/" +
              w.at("name").get<std::string>()] = w;
  return out;
}

struct Runs {
  Result straight, first, continued;
};

// The case run 0..t_end straight (with a snapshot at t_end: its complete final state), run with
// --snapshot-at T, and continued from that snapshot to t_end (again with a final snapshot).
Runs threeRuns(TempDir& dir, const std::string& case_file, const std::string& t,
               const std::string& t_end) {
  Runs r;
  r.straight =
      microgrid({"run", case_file, "--out", "a", "--quiet", "--snapshot-at", t_end}, dir.path());
  r.first = microgrid({"run", case_file, "--out", "b", "--quiet", "--snapshot-at", t}, dir.path());
  r.continued = microgrid({"run", case_file, "--out", "c", "--quiet", "--from-snapshot",
                           "b/snapshot.bin", "--snapshot-at", t_end},
                          dir.path());
  return r;
}

// `after`: the case's windows that begin at or after the snapshot's time.
void expectBitIdenticalContinuation(const std::string& name, const std::string& t_text,
                                    const std::string& t_end, const std::set<std::string>& after) {
  TempDir dir;
  const std::string file = (kCases / (name + ".pbtxt")).string();
  const Runs r = threeRuns(dir, file, t_text, t_end);
  ASSERT_EQ(r.straight.code, 0) << r.straight.err;
  ASSERT_EQ(r.first.code, 0) << r.first.err;
  ASSERT_EQ(r.continued.code, 0) << r.continued.err;
  const double t = std::stod(t_text);

  const Csv a = readCsv(dir.file("a/waveforms.csv")), c = readCsv(dir.file("c/waveforms.csv"));
  ASSERT_EQ(a.header, c.header);
  ASSERT_FALSE(c.rows.empty());
  // At the snapshot's step n, t = n dt (within a rounding of the decimal T).
  EXPECT_DOUBLE_EQ(c.rows.front().front(), t) << "the record continues from the snapshot";
  std::size_t k = 0;
  while (k < a.rows.size() && a.rows[k].front() < t) ++k;
  ASSERT_EQ(a.rows.size() - k, c.rows.size()) << "rows from t = " << t;
  std::size_t differing = 0;
  for (std::size_t j = 0; j < c.rows.size(); ++j)
    differing += a.rows[k + j] != c.rows[j] ? 1 : 0;  // exact, every column
  EXPECT_EQ(differing, 0u) << name << ": rows after the snapshot that differ";

  const nlohmann::json sa = jsonFile(dir.file("a/summary.json"));
  const nlohmann::json sc = jsonFile(dir.file("c/summary.json"));
  EXPECT_EQ(sc.at("status"), "ok");
  EXPECT_EQ(sc.at("continued_from").at("file"), "b/snapshot.bin");
  EXPECT_DOUBLE_EQ(sc.at("continued_from").at("t_s").get<double>(), t);
  EXPECT_EQ(sc.at("steps"), sa.at("steps"));
  const auto wa = windows(sa), wc = windows(sc);
  std::size_t compared = 0;
  for (const auto& [key, w] : wa) {
    if (after.count(key.substr(key.rfind('/') + 1)) == 0) {
      EXPECT_EQ(wc.count(key), 0u) << key << " began before the snapshot: not reported";
      continue;
    }
    ++compared;
    ASSERT_EQ(wc.count(key), 1u) << key;
    EXPECT_EQ(wc.at(key), w) << key;  // every metric, exactly
  }
  EXPECT_EQ(wc.size(), compared);
  EXPECT_GE(compared, 2 * after.size()) << "windows of at least two elements each";
  // The complete state at t_end (network, inverters, controllers, outer loops, counters),
  // written field by field: the same bytes.
  EXPECT_EQ(slurp(dir.file("a/snapshot.bin")), slurp(dir.file("c/snapshot.bin")));
  const nlohmann::json sb = jsonFile(dir.file("b/summary.json"));
  EXPECT_EQ(sb.at("snapshot").at("file"), "snapshot.bin");
  EXPECT_DOUBLE_EQ(sb.at("snapshot").at("t_s").get<double>(), t);
}

// Switching SSMC inverters, a load step and a dc-link ramp under way at the snapshot.
TEST(Snapshot, ContinuationIsBitIdenticalSwitchingWithDcRamp) {
  expectBitIdenticalContinuation("microgrid/dc_sag_load_step", "0.305", "0.6",
                                 {"sag", "recovered"});
}

// Droop outer loops, PLLs and the PCC synchroniser after the breaker closed, islanding after T.
TEST(Snapshot, ContinuationIsBitIdenticalThroughIslanding) {
  expectBitIdenticalContinuation("microgrid/grid_presync_islanding", "3.4", "5",
                                 {"islanding", "islanded"});
}

// A network with an SLG fault applied before the snapshot (the matrix refactored) and cleared
// after it.
TEST(Snapshot, ContinuationIsBitIdenticalDuringAFault) {
  expectBitIdenticalContinuation("network_demo", "0.08", "0.16", {"postfault"});
}

// Droop units and a load step at exactly the snapshot's time: the event runs in the continued
// run (at the start of its first step), as in the uninterrupted one.
TEST(Snapshot, ContinuationIsBitIdenticalWithAnEventAtTheSnapshotTime) {
  expectBitIdenticalContinuation("microgrid/two_inverter_sharing", "1", "2", {"step", "steady2"});
}

// A Dyn11 transformer (its legs' series and magnetising currents and histories) 10 ms after a
// load step behind it.
TEST(Snapshot, ContinuationIsBitIdenticalThroughATransformer) {
  expectBitIdenticalContinuation("microgrid/grid_transformer_lv", "0.21", "0.3", {"after_step"});
}

// A case with kShort's topology, its snapshot at 5 ms.
struct Snap {
  TempDir dir;
  std::string file;  // the snapshot's path (in dir)
  std::string bytes;
  Snap() {
    spit(dir.file("case.pbtxt"), kShort);
    const Result r = microgrid(
        {"run", "case.pbtxt", "--out", "s", "--quiet", "--snapshot-at", "0.005"}, dir.path());
    EXPECT_EQ(r.code, 0) << r.err;
    file = dir.file("s/snapshot.bin");
    bytes = slurp(file);
  }
  // `microgrid run case.pbtxt --from-snapshot <path>` into out/.
  Result continueFrom(const std::string& path, const std::string& case_file = "case.pbtxt") {
    return microgrid({"run", case_file, "--out", "out", "--quiet", "--from-snapshot", path},
                     dir.path());
  }
};

void expectRefused(Snap& s, const std::string& path, const std::string& text) {
  const Result r = s.continueFrom(path);
  EXPECT_EQ(r.code, 2) << path << ": " << r.err;
  EXPECT_NE(r.err.find("--from-snapshot '" + path + "': "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(text), std::string::npos) << "want: " << text << "\ngot: " << r.err;
  EXPECT_EQ(r.err.find("internal error"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(s.dir.file("out"))) << path << " left an output folder";
}

TEST(Snapshot, AnotherTopologyIsRefused) {
  Snap s;
  // One more load: one more item in the passive bank.
  spit(s.dir.file("other.pbtxt"), kShort + R"(loads { name: "ld2" bus: "b1" p_W: 500 })");
  const Result r = s.continueFrom(s.file, "other.pbtxt");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("a snapshot of another topology"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(s.file), std::string::npos) << r.err;
  // Another time step: refused too (it decides the companion models).
  const Result dt = microgrid({"run", "case.pbtxt", "--out", "out", "--quiet", "--set",
                               "solver.dt_s=2e-5", "--from-snapshot", s.file},
                              s.dir.path());
  EXPECT_EQ(dt.code, 2) << dt.err;
  EXPECT_NE(dt.err.find("a snapshot of another topology"), std::string::npos) << dt.err;
  EXPECT_FALSE(fs::exists(s.dir.file("out")));
}

TEST(Snapshot, ACaseDifferingInLaterEventsAndEndIsAccepted) {
  Snap s;
  spit(s.dir.file("branch.pbtxt"),
       R"(metadata { name: "branch" } solver { dt_s: 1e-5 t_end_s: 0.02 })" + kGrid +
           R"(events { t_s: 0.008 source { source: "g" v_ll_rms_V: 380 } })");
  const Result r = s.continueFrom(s.file, "branch.pbtxt");
  ASSERT_EQ(r.code, 0) << r.err;
  const Csv c = readCsv(s.dir.file("out/waveforms.csv"));
  ASSERT_FALSE(c.rows.empty());
  EXPECT_EQ(c.rows.front().front(), 0.005);
  EXPECT_EQ(c.rows.back().front(), 0.02);
  // An event before the snapshot's time that the first run did not have: its effect would be
  // missing from the state, so the snapshot is refused.
  fs::remove_all(s.dir.file("out"));
  spit(s.dir.file("early.pbtxt"),
       kShort + R"(events { t_s: 0.002 source { source: "g" v_ll_rms_V: 380 } })");
  const Result early = s.continueFrom(s.file, "early.pbtxt");
  EXPECT_EQ(early.code, 2) << early.err;
  EXPECT_NE(early.err.find("this case's events before t = 0.005 s differ from those of the run "
                           "that wrote the snapshot"),
            std::string::npos)
      << early.err;
  EXPECT_FALSE(fs::exists(s.dir.file("out")));
}

TEST(Snapshot, HostileFilesAreRefusedNamingTheFile) {
  Snap s;
  ASSERT_GT(s.bytes.size(), kHeaderBytes + 16);
  auto write = [&](const std::string& name, const std::string& bytes) {
    spit(s.dir.file(name), bytes);
    return s.dir.file(name);
  };
  expectRefused(s, s.dir.file("missing.bin"), "cannot be opened");
  expectRefused(s, write("empty.bin", ""), "not a microgrid snapshot");
  expectRefused(s, write("case_as_snapshot.bin", kShort), "not a microgrid snapshot");
  // Truncated anywhere: inside the header, at its end, inside the state, one byte short.
  for (const std::size_t n : {std::size_t{8}, std::size_t{20}, kHeaderBytes, kHeaderBytes + 9,
                              s.bytes.size() / 2, s.bytes.size() - 1}) {
    const std::string why = n < kHeaderBytes ? "truncated" : "truncated or extended";
    expectRefused(s, write("cut" + std::to_string(n) + ".bin", s.bytes.substr(0, n)), why);
  }
  expectRefused(s, write("long.bin", s.bytes + "x"), "truncated or extended");
  // One flipped bit in the state, or in the checksum itself.
  for (const std::size_t at : {kHeaderBytes + 3, s.bytes.size() - 2, std::size_t{33}}) {
    std::string b = s.bytes;
    b[at] = static_cast<char>(b[at] ^ 0x10);
    expectRefused(s, write("flip" + std::to_string(at) + ".bin", b), "corrupt");
  }
  std::string v = s.bytes;
  v[8] = 7;
  expectRefused(s, write("version.bin", v), "snapshot format version 7");
  std::string h = s.bytes;
  h[17] = static_cast<char>(h[17] ^ 1);
  expectRefused(s, write("hash.bin", h), "a snapshot of another topology");
  // A consistent file (checksum recomputed) whose time is past the case's end: refused by the
  // state's own checks.
  std::string late = s.bytes;
  const std::int64_t step = 1000000;
  std::memcpy(late.data() + kHeaderBytes, &step, sizeof step);
  const std::uint64_t sum = fnv1a(late.data() + kHeaderBytes, late.size() - kHeaderBytes);
  std::memcpy(late.data() + 32, &sum, sizeof sum);
  expectRefused(s, write("late.bin", late), "outside this case's run");
  fs::create_directory(s.dir.file("folder.bin"));
  expectRefused(s, s.dir.file("folder.bin"), "cannot be");
}

TEST(Snapshot, SnapshotTimeMustFollowTheContinuedOne) {
  Snap s;
  const Result r = microgrid({"run", "case.pbtxt", "--out", "out", "--quiet", "--from-snapshot",
                              s.file, "--snapshot-at", "0.003"},
                             s.dir.path());
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("is not after the time of --from-snapshot"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(s.dir.file("out")));
}

// A sweep naming one snapshot: its cases branch from it, and the metrics of the windows after
// the snapshot's time are those of the same sweep run from t = 0, exactly.
TEST(Snapshot, SweepBranchesFromOneSnapshot) {
  TempDir dir;
  const std::string base = (kCases / "network_demo.pbtxt").string();
  const Result settle =
      microgrid({"run", base, "--out", "settle", "--quiet", "--snapshot-at", "0.05"}, dir.path());
  ASSERT_EQ(settle.code, 0) << settle.err;
  const std::string sweep = "name: \"s\"\nbase_case: \"" + base + R"("
axes { path: "faults[f1].r_fault_ohm" values: "0.1" values: "2" }
metrics: "buses[b2].windows[fault].v_rms_V[0]"
metrics: "buses[b2].windows[postfault].v_rms_V[1]"
)";
  spit(dir.file("zero.pbtxt"), sweep);
  spit(dir.file("snap.pbtxt"), sweep + "snapshot: \"settle/snapshot.bin\"\n");
  spit(dir.file("missing.pbtxt"), sweep + "snapshot: \"nowhere.bin\"\n");
  for (const char* s : {"zero", "snap"}) {
    const Result r =
        microgrid({"sweep", std::string(s) + ".pbtxt", "--out", s, "--quiet"}, dir.path());
    ASSERT_EQ(r.code, 0) << s << ": " << r.err;
  }
  const auto zero = lines(slurp(dir.file("zero/sweep.csv")));
  const auto snap = lines(slurp(dir.file("snap/sweep.csv")));
  ASSERT_EQ(zero.size(), 3u);
  EXPECT_EQ(zero, snap);  // the same numbers, printed round-trip
  EXPECT_EQ(jsonFile(dir.file("snap/case_0001/summary.json")).at("continued_from").at("file"),
            "settle/snapshot.bin");  // resolved against the sweep file's folder, "" here
  const Result missing = microgrid({"sweep", "missing.pbtxt", "--out", "m", "--quiet"}, dir.path());
  EXPECT_EQ(missing.code, 2) << missing.err;
  EXPECT_NE(missing.err.find("missing.pbtxt: field snapshot: 'nowhere.bin' is not a file"),
            std::string::npos)
      << missing.err;
}

}  // namespace
}  // namespace mg::app::testing
