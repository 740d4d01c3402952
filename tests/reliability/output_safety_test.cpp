// The user's files are never lost and nothing is written outside the output folder (README, "When
// a run fails"; cases/outputs.h): --out resolved in full before anything is created or removed,
// --force removing only what microgrid writes, links followed and never replaced, read-only
// folders refused before the run, a full disk leaving summary.json and whole CSV rows, a second
// signal cutting waveforms.csv back to whole rows, a closed stdout. Each drives the built binary.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/mount.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <map>
#include <thread>

#include <nlohmann/json.hpp>

#include "tests/app/cli.h"
#include "tests/reliability/grid.h"

namespace mg::app::testing {
namespace {

namespace fs = std::filesystem;

// Every regular file under `dir`, relative, with its content.
std::map<std::string, std::string> tree(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (name == ".stdout" || name == ".stderr") continue;  // the test's own capture files
    if (e.is_regular_file()) out[fs::relative(e.path(), dir).string()] = slurp(e.path().string());
  }
  return out;
}

// The problem lines of stderr (no "N problems found" line).
std::vector<std::string> errLines(const Result& r) { return lines(r.err); }

bool hasLine(const Result& r, const std::string& line) {
  for (const auto& l : errLines(r))
    if (l == line) return true;
  return false;
}

// waveforms.csv: every line ends with '\n' and has the header's column count.
void expectWholeRows(const std::string& path, std::size_t* rows_out = nullptr) {
  const std::string text = slurp(path);
  ASSERT_FALSE(text.empty()) << path;
  EXPECT_EQ(text.back(), '\n') << path << " ends in the middle of a row";
  const auto rows = lines(text);
  ASSERT_GE(rows.size(), 1u);
  const auto columns = std::count(rows[0].begin(), rows[0].end(), ',');
  for (std::size_t k = 1; k < rows.size(); ++k)
    ASSERT_EQ(std::count(rows[k].begin(), rows[k].end(), ','), columns) << "row " << k;
  if (rows_out) *rows_out = rows.size() - 1;
}

TEST(OutputSafety, OutThatNormalisesToTheCurrentFolderIsRefusedAndNothingIsRemoved) {
  TempDir dir;
  spit(dir.file("case.pbtxt"), kShort);
  Result r = microgrid({"run", "case.pbtxt", "--out", "run1", "--quiet"}, dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  spit(dir.file("run1/my_notes.txt"), "mine");
  const auto before = tree(dir.file("run1"));
  // From inside an earlier run's folder: "nosuch/.." and "../run1" are that folder.
  for (const std::string out :
       {"nosuch/..", ".", "./", "../run1", "nosuch/../../run1", "..", "/"}) {
    r = microgrid({"run", "../case.pbtxt", "--out", out, "--force", "--quiet"}, dir.file("run1"));
    EXPECT_EQ(r.code, 2) << out << ": " << r.err;
    ASSERT_EQ(errLines(r).size(), 1u) << r.err;
    EXPECT_EQ(
        errLines(r)[0].rfind("--out '" + out + "': is the current folder or one above it (", 0), 0u)
        << r.err;
    EXPECT_EQ(tree(dir.file("run1")), before) << out;
    EXPECT_FALSE(fs::exists(dir.file("run1/nosuch"))) << out;
  }
  // A link to the current folder is the current folder too.
  fs::create_directory_symlink(".", dir.file("run1/here"));
  r = microgrid({"run", "../case.pbtxt", "--out", "here", "--force", "--quiet"}, dir.file("run1"));
  EXPECT_EQ(r.code, 2) << r.err;
  fs::remove(dir.file("run1/here"));
  EXPECT_EQ(tree(dir.file("run1")), before);
}

TEST(OutputSafety, ForceRemovesOnlyWhatMicrogridWritesAndNamesTheRest) {
  TempDir dir;
  spit(dir.file("case.pbtxt"), kShort + R"(comtrade { path: "rec/fault" channels: "bus:b2:v" })");
  Result r = microgrid({"run", "case.pbtxt", "--out", "o", "--plot", "--quiet"}, dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir.file("o/rec/fault.cfg")));
  // Only microgrid's files: replaced.
  r = microgrid({"run", "case.pbtxt", "--out", "o", "--force", "--quiet"}, dir.path());
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_FALSE(fs::exists(dir.file("o/plots")));  // the new run has no plots: the old ones went

  // A file of the user's anywhere in it: refused by name, nothing removed.
  for (const std::string mine : {"notes.txt", "rec/mine.dat", "plots_extra/a.png"}) {
    r = microgrid({"run", "case.pbtxt", "--out", "o2", "--plot", "--quiet"}, dir.path());
    ASSERT_EQ(r.code, 0) << r.err;
    fs::create_directories(fs::path(dir.file("o2/" + mine)).parent_path());
    spit(dir.file("o2/" + mine), "precious");
    const auto before = tree(dir.file("o2"));
    r = microgrid({"run", "case.pbtxt", "--out", "o2", "--force", "--quiet"}, dir.path());
    EXPECT_EQ(r.code, 2) << mine;
    const std::string shown =
        mine.find('/') != std::string::npos && mine.rfind("plots_extra", 0) == 0 ? "plots_extra/"
                                                                                 : mine;
    EXPECT_TRUE(hasLine(r,
                        "--out 'o2': --force replaces only what microgrid writes, and the "
                        "folder also holds " +
                            shown + ": move them away or choose another --out"))
        << r.err;
    EXPECT_EQ(tree(dir.file("o2")), before) << mine;
    fs::remove_all(dir.file("o2"));
  }
  // A folder microgrid did not write.
  fs::create_directories(dir.file("thesis"));
  spit(dir.file("thesis/main.tex"), "precious");
  r = microgrid({"run", "case.pbtxt", "--out", "thesis", "--force", "--quiet"}, dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(hasLine(r,
                      "--out 'thesis': --force replaces only what microgrid writes, and the "
                      "folder also holds main.tex: move them away or choose another --out"))
      << r.err;
  EXPECT_EQ(slurp(dir.file("thesis/main.tex")), "precious");
}

TEST(OutputSafety, LinkAsOutIsFollowedAndKeptDanglingLinkIsRefused) {
  TempDir dir;
  spit(dir.file("case.pbtxt"), kShort);
  fs::create_directories(dir.file("target"));
  fs::create_directory_symlink("target", dir.file("link"));
  Result r = microgrid({"run", "case.pbtxt", "--out", "link", "--quiet"}, dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::is_symlink(dir.file("link")));
  EXPECT_TRUE(fs::exists(dir.file("target/summary.json")));
  // --force through the link replaces the target's outputs, and the link stays.
  r = microgrid({"run", "case.pbtxt", "--out", "link", "--force", "--quiet"}, dir.path());
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::is_symlink(dir.file("link")));
  EXPECT_TRUE(fs::exists(dir.file("target/waveforms.csv")));

  fs::create_directory_symlink("nowhere", dir.file("dangling"));
  r = microgrid({"run", "case.pbtxt", "--out", "dangling", "--quiet"}, dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(hasLine(r,
                      "--out 'dangling': is a symbolic link to 'nowhere', which does not "
                      "exist: create that folder or choose another --out"))
      << r.err;
  EXPECT_TRUE(fs::is_symlink(dir.file("dangling")));
  EXPECT_FALSE(fs::exists(dir.file("nowhere")));
  for (const auto& e : fs::directory_iterator(dir.path()))
    EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();
}

// A tmpfs of `kib` KiB at `dir` (root only); unmounted by the destructor.
class SmallDisk {
 public:
  SmallDisk(const std::string& dir, int kib, bool read_only = false) : dir_(dir) {
    fs::create_directories(dir);
    const std::string size = "size=" + std::to_string(kib) + "k";
    mounted_ = ::mount("tmpfs", dir.c_str(), "tmpfs", read_only ? MS_RDONLY : 0, size.c_str()) == 0;
  }
  ~SmallDisk() {
    if (mounted_) ::umount2(dir_.c_str(), MNT_DETACH);
  }
  bool mounted() const { return mounted_; }
  bool remountReadOnly() {
    return ::mount("tmpfs", dir_.c_str(), "tmpfs", MS_REMOUNT | MS_RDONLY, nullptr) == 0;
  }

 private:
  std::string dir_;
  bool mounted_ = false;
};

TEST(OutputSafety, FullDiskKeepsSummaryAndWholeRowsAndExitsOne) {
  TempDir dir;
  SmallDisk disk(dir.file("disk"), 512);
  if (!disk.mounted()) GTEST_SKIP() << "needs root to mount a small tmpfs";
  spit(dir.file("case.pbtxt"), kLong);
  const Result r = microgrid({"run", "case.pbtxt", "--out", "disk/o", "--quiet"}, dir.path());
  EXPECT_EQ(r.code, 1) << r.err;
  const std::string text = slurp(dir.file("disk/o/summary.json"));
  ASSERT_FALSE(text.empty()) << r.err;
  const nlohmann::json summary = nlohmann::json::parse(text);
  EXPECT_EQ(summary.at("status"), "failed") << text;
  EXPECT_NE(summary.at("error").get<std::string>().find("No space left on device"),
            std::string::npos)
      << text;
  std::size_t rows = 0;
  expectWholeRows(dir.file("disk/o/waveforms.csv"), &rows);
  EXPECT_GT(rows, 1000u);  // the run wrote until the disk was full
  EXPECT_NE(r.err.find("No space left on device"), std::string::npos) << r.err;
}

TEST(OutputSafety, ForceOntoAReadOnlyFolderIsRefusedBeforeTheRun) {
  TempDir dir;
  SmallDisk disk(dir.file("ro"), 1024);
  if (!disk.mounted()) GTEST_SKIP() << "needs root to mount a small tmpfs";
  spit(dir.file("case.pbtxt"), kShort);
  Result r = microgrid({"run", "case.pbtxt", "--out", "ro/o", "--quiet"}, dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  ASSERT_TRUE(disk.remountReadOnly());
  const auto start = std::chrono::steady_clock::now();
  r = microgrid({"run", "case.pbtxt", "--out", "ro/o", "--force", "--quiet"}, dir.path());
  EXPECT_EQ(r.code, 2) << r.err;
  ASSERT_EQ(errLines(r).size(), 1u) << r.err;
  EXPECT_EQ(errLines(r)[0].rfind("--out 'ro/o': its parent folder '", 0), 0u) << r.err;
  EXPECT_NE(errLines(r)[0].find("Read-only file system"), std::string::npos) << r.err;
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5));
  // A new folder on it is refused before the run too.
  r = microgrid({"run", "case.pbtxt", "--out", "ro/new", "--quiet"}, dir.path());
  EXPECT_EQ(r.code, 2) << r.err;
}

// `microgrid run` on the long case in `dir`, with `signals` sent after about 1 s.
int runLongAndSignal(const TempDir& dir, const std::vector<int>& signals,
                     std::chrono::microseconds gap) {
  spit(dir.file("case.pbtxt"), kLong);
  return runAndSignal(dir.path(), {"run", "case.pbtxt", "--out", "out", "--quiet"}, signals,
                      std::chrono::milliseconds(1000), gap);
}

TEST(OutputSafety, SighupIsHandledLikeSigtermExits129) {
  TempDir dir;
  EXPECT_EQ(runLongAndSignal(dir, {SIGHUP}, std::chrono::microseconds(0)), 129)
      << slurp(dir.file(".stderr"));
  const nlohmann::json s = nlohmann::json::parse(slurp(dir.file("out/summary.json")));
  EXPECT_EQ(s.at("status"), "interrupted") << s;
  EXPECT_EQ(s.at("error").get<std::string>().rfind("interrupted by SIGHUP at t = ", 0), 0u) << s;
  expectWholeRows(dir.file("out/waveforms.csv"));
}

TEST(OutputSafety, SecondSigintStillLeavesWholeRows) {
  // Back to back, the second signal lands while the first is being handled or while the
  // outputs are written: either way every waveforms.csv ends at a whole row.
  for (int gap_us : {0, 200, 2000}) {
    TempDir dir;
    const int code = runLongAndSignal(dir, {SIGINT, SIGINT}, std::chrono::microseconds(gap_us));
    EXPECT_EQ(code, 130) << slurp(dir.file(".stderr"));
    bool found = false;
    for (const auto& e : fs::directory_iterator(dir.path())) {
      const std::string name = e.path().filename().string();
      if (name != "out" && name.rfind("out.tmp-", 0) != 0) continue;
      if (!fs::exists(e.path() / "waveforms.csv")) continue;
      found = true;
      expectWholeRows((e.path() / "waveforms.csv").string());
    }
    EXPECT_TRUE(found);
  }
}

TEST(OutputSafety, ClosedStdoutDoesNotTurnAGoodRunIntoExit141) {
  TempDir dir;
  spit(dir.file("case.pbtxt"), kShort);
  // `true` exits at once: the run's closing line goes to a closed pipe.
  const std::string cmd = "cd " + shellQuote(dir.path()) + " && bash -c " +
                          shellQuote(shellQuote(MICROGRID_BIN) +
                                     " run case.pbtxt --out o 2>/dev/null | (exec 0<&-; true); "
                                     "exit ${PIPESTATUS[0]}");
  const int status = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
  EXPECT_TRUE(fs::exists(dir.file("o/summary.json")));
}

}  // namespace
}  // namespace mg::app::testing
