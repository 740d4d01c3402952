// Kinds of failure (STYLE.md, "Errors"):
//  - an internal invariant broken (a bug): MG_ASSERT aborts with file and line;
//  - bad user input: throw InputError naming the file:line:column or the element and field,
//    and saying what would be valid. Validation collects many problems into one InputError;
//  - an output that cannot be written (OutputError) and a numerical failure of a valid case
//    (NumericalError, DivergenceError): the run fails and says why.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

namespace mg {

class InputError : public std::runtime_error {
 public:
  explicit InputError(const std::string& message)
      : std::runtime_error(message), problems_{message} {}
  explicit InputError(std::vector<std::string> problems)
      : std::runtime_error(join(problems)), problems_(std::move(problems)) {}
  const std::vector<std::string>& problems() const { return problems_; }

 private:
  static std::string join(const std::vector<std::string>& problems) {
    std::string out;
    for (const auto& p : problems) {
      if (!out.empty()) out += '\n';
      out += p;
    }
    return out;
  }
  std::vector<std::string> problems_;
};

// Writing an output failed (disk full, I/O error, a folder that cannot be renamed): the input
// was fine, the run fails (exit 1, never 2). The message names the file and the reason.
class OutputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A numerical failure during a run (singular matrix, residual too large, divergence).
class NumericalError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The run left the physically plausible range (NaN, Inf, or a state beyond its limit).
// Carries where and when, for the diagnosis in summary.json.
class DivergenceError : public NumericalError {
 public:
  DivergenceError(double t_s, std::string where, std::string quantity, double value)
      : NumericalError("diverged at t = " + number(t_s) + " s: " + where + " " + quantity + " = " +
                       number(value)),
        t_s_(t_s),
        where_(std::move(where)),
        quantity_(std::move(quantity)),
        value_(value) {}
  double t_s() const { return t_s_; }
  const std::string& where() const { return where_; }
  const std::string& quantity() const { return quantity_; }
  double value() const { return value_; }

 private:
  // Nine significant digits (std::to_string's "%f" shows 1e-7 s as 0.000000 and 1e300 with 300
  // digits).
  static std::string number(double x) {
    char text[32];
    std::snprintf(text, sizeof text, "%.9g", x);
    return text;
  }
  double t_s_;
  std::string where_, quantity_;
  double value_;
};

// Collects every problem found before reporting, so a user fixes a file once.
class ProblemList {
 public:
  void add(std::string problem) { problems_.push_back(std::move(problem)); }
  bool empty() const { return problems_.empty(); }
  const std::vector<std::string>& items() const { return problems_; }
  void throwIfAny() const {
    if (!problems_.empty()) throw InputError(problems_);
  }

 private:
  std::vector<std::string> problems_;
};

[[noreturn]] inline void assertionFailed(const char* expr, const char* file, int line) {
  std::fprintf(stderr, "internal error: %s:%d: assertion failed: %s\n", file, line, expr);
  std::abort();
}

}  // namespace mg

// Checked in every build type: these guard invariants whose failure would give wrong numbers.
#define MG_ASSERT(expr) \
  ((expr) ? static_cast<void>(0) : ::mg::assertionFailed(#expr, __FILE__, __LINE__))
