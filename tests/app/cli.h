// Runs the microgrid binary and captures its exit code, stdout and stderr.
#pragma once

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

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

// Starts `microgrid args...` in `cwd` (stderr to cwd/.stderr), sends each of `signals` after
// about `delay`, `gap` apart, and returns the exit code (-100 - the signal if it was killed). A
// process still running 60 s after the signals is killed and fails the test.
inline int runAndSignal(const std::string& cwd, const std::vector<std::string>& args,
                        const std::vector<int>& signals,
                        std::chrono::milliseconds delay = std::chrono::milliseconds(1000),
                        std::chrono::microseconds gap = std::chrono::microseconds(0)) {
  std::vector<char*> argv{const_cast<char*>(MICROGRID_BIN)};
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    if (chdir(cwd.c_str()) != 0) _exit(120);
    if (!freopen(".stderr", "w", stderr)) _exit(121);
    execv(MICROGRID_BIN, argv.data());
    _exit(127);
  }
  std::this_thread::sleep_for(delay);
  for (int sig : signals) {
    kill(pid, sig);
    std::this_thread::sleep_for(gap);
  }
  int status = 0;
  const auto start = std::chrono::steady_clock::now();
  while (waitpid(pid, &status, WNOHANG) == 0) {
    if (std::chrono::steady_clock::now() - start > std::chrono::seconds(60)) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      ADD_FAILURE() << "microgrid did not stop within 60 s of the signals";
      return -1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : -100 - WTERMSIG(status);
}

// A JSON output (summary.json), parsed: tests compare its values, never its text.
inline nlohmann::json jsonFile(const std::string& path) {
  return nlohmann::json::parse(slurp(path));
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
