// Runs the microgrid binary and captures its exit code, stdout and stderr.
#pragma once

#include <sys/wait.h>

#include <cstdlib>
#include <string>
#include <vector>

#include "tests/cases/test_dir.h"

namespace mg::app::testing {

using mg::cases::testing::slurp;
using mg::cases::testing::spit;
using mg::cases::testing::TempDir;

struct Result {
  int code = -1;
  std::string out, err;
};

inline std::string shellQuote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// Runs `microgrid args...` in directory `cwd`.
inline Result microgrid(const std::vector<std::string>& args, const std::string& cwd) {
  std::string cmd = "cd " + shellQuote(cwd) + " && " + shellQuote(MICROGRID_BIN);
  for (const auto& a : args) cmd += " " + shellQuote(a);
  const std::string out = cwd + "/.stdout", err = cwd + "/.stderr";
  cmd += " >" + shellQuote(out) + " 2>" + shellQuote(err);
  const int status = std::system(cmd.c_str());
  Result r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

inline std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (start < text.size()) {
    const auto end = text.find('\n', start);
    out.push_back(text.substr(start, end == std::string::npos ? std::string::npos : end - start));
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return out;
}

}  // namespace mg::app::testing
