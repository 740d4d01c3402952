// The command line of `microgrid`: every command's options, declared once with their type,
// bounds and help (CLI11), parsed into one plain struct per command.
//
// Usage errors throw InputError whose message names the option and ends with the command's
// `--help` (main turns it into exit 2): an unknown option, an option of another command, a
// missing or out-of-range value, a single option given twice, a value given to a flag.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "cases/generate.h"

namespace mg::app {

// Threads (of a run) and cases run at once (by a sweep or a study): far more than any machine's
// cores.
constexpr long kMaxJobs = 1024;
// Inverters of a generated feeder: ten times the largest scale case (its text is about 37 MB).
constexpr long kMaxGeneratedInverters = 100000;
// Bound of the other whole-number options (--per-bus, --seed).
constexpr long kMaxWholeNumber = 1000000;

enum class Command { kHelp, kRun, kValidate, kSweep, kGenerateRadial, kDecouple };

struct RunArgs {
  std::vector<std::string> files;  // at most one case file; none: the embedded default case
  std::optional<std::string> out;
  std::optional<int> threads;  // [1, kMaxJobs]
  std::vector<std::string> sets;
  std::optional<double> snapshot_at_s;  // --snapshot-at T: outputs.snapshot_at_s=T
  std::optional<std::string> from_snapshot;
  bool force = false, plot = false, quiet = false;
};

struct ValidateArgs {
  std::vector<std::string> files;  // exactly one
  std::vector<std::string> sets;
};

struct SweepArgs {
  std::vector<std::string> files;  // exactly one
  std::optional<std::string> out;
  std::optional<int> jobs;           // [1, kMaxJobs]
  std::optional<int> shard, shards;  // --shard I/N: 0 <= I < N
  bool merge = false, force = false, quiet = false, plot = false;
};

struct DecoupleArgs {
  std::vector<std::string> files;  // exactly one
  std::optional<std::string> out;
  std::optional<int> jobs;  // [1, kMaxJobs]
  std::vector<std::string> sets;
  std::optional<double> from_s;          // >= 0; checked against the case's end by the command
  std::optional<double> switching_dt_s;  // > 0; likewise
  std::vector<std::string> variants;     // names of cases::decoupleVariants()
  bool force = false, quiet = false, plot = false;
};

struct CommandLine {
  Command command = Command::kHelp;
  std::string help;  // kHelp: the text to print (stdout, exit 0)
  RunArgs run;
  ValidateArgs validate;
  SweepArgs sweep;
  cases::RadialOptions radial;
  DecoupleArgs decouple;
};

// The whole help (`microgrid --help`): usage, commands, exit status.
std::string usage();

// Parses argv. Throws InputError for any usage error; with no command at all, its message is
// the usage followed by "microgrid: no command given".
CommandLine parseCommandLine(int argc, const char* const* argv);

}  // namespace mg::app
