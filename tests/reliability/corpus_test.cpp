// The invalid corpus (corpus/*.pbtxt, expectations in invalid_corpus.tsv): every file is refused
// by `validate` and by `run` with exit code 2 and its pinned message, within a time limit, and
// `run` leaves no output folder behind. Never a signal, an internal error or a silent default.
#include <gtest/gtest.h>

#include <filesystem>
#include <set>
#include <sstream>

#include "tests/app/cli.h"

namespace mg::app::testing {
namespace {

namespace fs = std::filesystem;

const fs::path kCorpus = fs::path(MG_SOURCE_DIR) / "tests/reliability/corpus";

struct Expected {
  std::string file;
  int code = 2;
  std::vector<std::string> args;
  std::string text;
};

std::vector<Expected> table() {
  std::vector<Expected> out;
  for (const auto& line : lines(slurp((kCorpus.parent_path() / "invalid_corpus.tsv").string()))) {
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> cols;
    std::size_t start = 0;
    for (int k = 0; k < 3; ++k) {
      const auto tab = line.find('\t', start);
      if (tab == std::string::npos) break;
      cols.push_back(line.substr(start, tab - start));
      start = tab + 1;
    }
    cols.push_back(line.substr(start));
    EXPECT_EQ(cols.size(), 4u) << line;
    if (cols.size() != 4) continue;
    Expected e{cols[0], std::stoi(cols[1]), {}, cols[3]};
    std::istringstream args(cols[2]);
    for (std::string a; args >> a;) e.args.push_back(a);
    out.push_back(e);
  }
  return out;
}

// `microgrid args...` killed after 60 s (exit 124 from timeout(1)), so a hang fails the test.
Result bounded(const std::vector<std::string>& args, const std::string& cwd) {
  std::vector<std::string> all = {"--kill-after=5", "60", MICROGRID_BIN};
  all.insert(all.end(), args.begin(), args.end());
  std::string cmd = "cd " + shellQuote(cwd) + " && timeout";
  for (const auto& a : all) cmd += " " + shellQuote(a);
  cmd += " >" + shellQuote(cwd + "/.stdout") + " 2>" + shellQuote(cwd + "/.stderr");
  const int status = std::system(cmd.c_str());
  Result r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(cwd + "/.stdout");
  r.err = slurp(cwd + "/.stderr");
  return r;
}

TEST(InvalidCorpus, TableListsEveryFileOnce) {
  std::set<std::string> files, listed;
  for (const auto& e : fs::directory_iterator(kCorpus)) files.insert(e.path().filename().string());
  for (const auto& e : table()) EXPECT_TRUE(listed.insert(e.file).second) << e.file;
  EXPECT_EQ(files, listed);
  EXPECT_GE(listed.size(), 40u);
}

TEST(InvalidCorpus, EachIsRefusedWithExitTwoAndItsMessage) {
  TempDir dir;
  for (const auto& e : table()) {
    const std::string file = (kCorpus / e.file).string();
    for (const char* command : {"validate", "run"}) {
      std::vector<std::string> args = {command, file};
      if (std::string(command) == "run") args.insert(args.end(), {"--out", "out", "--quiet"});
      args.insert(args.end(), e.args.begin(), e.args.end());
      const Result r = bounded(args, dir.path());
      EXPECT_EQ(r.code, e.code) << command << " " << e.file << ":\n" << r.err.substr(0, 2000);
      EXPECT_NE(r.err.find(e.text), std::string::npos)
          << command << " " << e.file << "\nwant: " << e.text << "\ngot:\n"
          << r.err.substr(0, 2000);
      EXPECT_EQ(r.err.find("internal error"), std::string::npos) << e.file;
      EXPECT_TRUE(r.out.empty()) << command << " " << e.file << ": " << r.out.substr(0, 500);
      EXPECT_FALSE(fs::exists(dir.file("out"))) << "run " << e.file << " left an output folder";
    }
  }
}

}  // namespace
}  // namespace mg::app::testing
