// app/cli.cpp: the parsed values of every command's options, and the message of every kind of
// usage error (main turns them into exit 2; cli_test.cpp checks that through the binary).
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "app/cli.h"
#include "core/error.h"

namespace mg::app {
namespace {

CommandLine parse(std::vector<std::string> args) {
  args.insert(args.begin(), "microgrid");
  std::vector<const char*> argv;
  for (const auto& a : args) argv.push_back(a.c_str());
  return parseCommandLine(static_cast<int>(argv.size()), argv.data());
}

// The usage error's message, or "no error".
std::string error(const std::vector<std::string>& args) {
  try {
    parse(args);
  } catch (const InputError& e) {
    EXPECT_EQ(e.problems().size(), 1u);
    return e.what();
  }
  return "no error";
}

TEST(CliParse, RunOptions) {
  const CommandLine l = parse({"run", "c.pbtxt", "--out", "o", "--force", "--threads", "010",
                               "--set", "a.b=1", "--set=c[x].d=e=f", "--plot", "-q"});
  ASSERT_EQ(l.command, Command::kRun);
  EXPECT_EQ(l.run.files, std::vector<std::string>{"c.pbtxt"});
  EXPECT_EQ(l.run.out, "o");
  EXPECT_TRUE(l.run.force);
  EXPECT_EQ(l.run.threads, 10);  // decimal, not octal
  EXPECT_EQ(l.run.sets, (std::vector<std::string>{"a.b=1", "c[x].d=e=f"}));
  EXPECT_TRUE(l.run.plot);
  EXPECT_TRUE(l.run.quiet);

  const CommandLine bare = parse({"run"});
  EXPECT_TRUE(bare.run.files.empty());
  EXPECT_FALSE(bare.run.out || bare.run.threads || bare.run.force || bare.run.plot ||
               bare.run.quiet);
  // --set takes one value; the case file after it is the case file.
  const CommandLine order = parse({"run", "--set", "a=1", "c.pbtxt", "--threads=2"});
  EXPECT_EQ(order.run.sets, std::vector<std::string>{"a=1"});
  EXPECT_EQ(order.run.files, std::vector<std::string>{"c.pbtxt"});
  EXPECT_EQ(order.run.threads, 2);
}

TEST(CliParse, ValidateSweepDecoupleAndGenerateOptions) {
  const CommandLine v = parse({"validate", "c.pbtxt", "--set", "x=1"});
  ASSERT_EQ(v.command, Command::kValidate);
  EXPECT_EQ(v.validate.files, std::vector<std::string>{"c.pbtxt"});
  EXPECT_EQ(v.validate.sets, std::vector<std::string>{"x=1"});

  const CommandLine s =
      parse({"sweep", "s.pbtxt", "--shard", "3/4", "--jobs", "1024", "--out", "d", "--force"});
  ASSERT_EQ(s.command, Command::kSweep);
  EXPECT_EQ(s.sweep.shard, 3);
  EXPECT_EQ(s.sweep.shards, 4);
  EXPECT_EQ(s.sweep.jobs, 1024);
  EXPECT_EQ(s.sweep.out, "d");
  EXPECT_TRUE(s.sweep.force);
  EXPECT_FALSE(s.sweep.merge);
  EXPECT_TRUE(parse({"sweep", "s.pbtxt", "--merge", "--quiet"}).sweep.merge);

  const CommandLine d = parse({"decouple", "c.pbtxt", "--from", "0", "--switching-dt", "2e-6",
                               "--variants", "averaged,switching_pi", "--jobs", "3"});
  ASSERT_EQ(d.command, Command::kDecouple);
  EXPECT_EQ(d.decouple.from_s, 0.0);
  EXPECT_EQ(d.decouple.switching_dt_s, 2e-6);  // exactly strtod's value
  EXPECT_EQ(d.decouple.variants, (std::vector<std::string>{"averaged", "switching_pi"}));
  EXPECT_EQ(d.decouple.jobs, 3);
  EXPECT_FALSE(parse({"decouple", "c.pbtxt"}).decouple.from_s.has_value());
  EXPECT_FALSE(d.decouple.plot);  // plots only when asked
  EXPECT_TRUE(parse({"decouple", "c.pbtxt", "--plot"}).decouple.plot);

  const CommandLine g =
      parse({"generate", "radial", "--inverters", "7", "--seed", "4", "--per-bus", "3",
             "--fidelity", "AVERAGED", "--dt", "1e-5", "--t-end", "0.02", "--outer", "VSM"});
  ASSERT_EQ(g.command, Command::kGenerateRadial);
  EXPECT_EQ(g.radial.inverters, 7);
  EXPECT_EQ(g.radial.seed, 4u);
  EXPECT_EQ(g.radial.inverters_per_bus, 3);
  EXPECT_EQ(g.radial.fidelity, "AVERAGED");
  EXPECT_EQ(g.radial.dt_s, 1e-5);
  EXPECT_EQ(g.radial.t_end_s, 0.02);
  EXPECT_EQ(g.radial.outer, "VSM");
  const CommandLine defaults = parse({"generate", "radial", "--inverters", "1"});
  EXPECT_EQ(defaults.radial.seed, cases::RadialOptions{}.seed);
  EXPECT_EQ(defaults.radial.dt_s, cases::RadialOptions{}.dt_s);
}

TEST(CliParse, HelpOfEveryCommand) {
  for (const std::vector<std::string>& args :
       std::vector<std::vector<std::string>>{{"--help"}, {"-h"}, {"help"}}) {
    const CommandLine l = parse(args);
    EXPECT_EQ(l.command, Command::kHelp);
    EXPECT_EQ(l.help, usage()) << args[0];
  }
  const std::vector<std::pair<std::vector<std::string>, std::vector<std::string>>> commands = {
      {{"run"},
       {"--out DIR", "--force", "--threads N", "--set PATH=VALUE", "--plot", "-q,--quiet"}},
      {{"validate"}, {"--set PATH=VALUE"}},
      {{"sweep"}, {"--out DIR", "--force", "--shard I/N", "--jobs N", "--merge", "-q,--quiet"}},
      {{"generate", "radial"},
       {"--inverters N", "--seed S", "--per-bus K", "--fidelity F", "--dt S", "--t-end S",
        "--outer DROOP|VSM|NONE"}},
      {{"decouple"},
       {"--out DIR", "--force", "--set PATH=VALUE", "--jobs N", "--from T", "--switching-dt S",
        "--variants a,b,...", "-q,--quiet"}},
  };
  for (const auto& [command, options] : commands) {
    std::string name;
    for (const auto& c : command) name += (name.empty() ? "" : " ") + c;
    for (const char* flag : {"--help", "-h"}) {
      std::vector<std::string> args = command;
      args.push_back(flag);
      const CommandLine l = parse(args);
      EXPECT_EQ(l.command, Command::kHelp);
      EXPECT_NE(l.help.find("Usage: microgrid " + name + " [OPTIONS]"), std::string::npos)
          << l.help;
      for (const auto& o : options) EXPECT_NE(l.help.find("  " + o), std::string::npos) << o;
    }
    if (command.size() == 1) {
      EXPECT_EQ(parse({"help", command[0]}).help, parse({command[0], "-h"}).help);
    }
  }
}

struct Bad {
  std::vector<std::string> args;
  std::string message;
};

// Every kind of usage error, on every command that has the option.
TEST(CliParse, EveryUsageErrorNamesTheOptionOrCommand) {
  const std::vector<Bad> bad = {
      {{"frobnicate"},
       "unknown command 'frobnicate' (commands: run, validate, sweep, generate, decouple, help; "
       "see microgrid --help)"},
      {{"--quiet", "run"},
       "option --quiet comes before the command (it is an option of 'run', 'sweep', 'decouple'; "
       "see microgrid --help)"},
      {{"--frob"}, "unknown option '--frob' (see microgrid --help)"},
      // Unknown options, per command.
      {{"run", "--fast"}, "unknown option '--fast' for 'run' (see microgrid run --help)"},
      {{"validate", "c", "-x"},
       "unknown option '-x' for 'validate' (see microgrid validate --help)"},
      {{"sweep", "s", "--fast=1"},
       "unknown option '--fast=1' for 'sweep' (see microgrid sweep --help)"},
      {{"generate", "radial", "--inverters", "1", "--fast"},
       "unknown option '--fast' for 'generate radial' (see microgrid generate radial --help)"},
      {{"decouple", "c", "--fast"},
       "unknown option '--fast' for 'decouple' (see microgrid decouple --help)"},
      {{"run", "--", "c"}, "unknown option '--' for 'run' (see microgrid run --help)"},
      // Options of another command.
      {{"run", "--shard", "0/2"},
       "option --shard does not apply to 'run' (it is an option of 'sweep'; see microgrid run "
       "--help)"},
      {{"validate", "c", "--quiet"},
       "option --quiet does not apply to 'validate' (it is an option of 'run', 'sweep', "
       "'decouple'; see microgrid validate --help)"},
      {{"sweep", "s", "--set", "a=1"},
       "option --set does not apply to 'sweep' (it is an option of 'run', 'validate', "
       "'decouple'; see microgrid sweep --help)"},
      {{"run", "--inverters", "3"},
       "option --inverters does not apply to 'run' (it is an option of 'generate radial'; see "
       "microgrid run --help)"},
      {{"decouple", "c", "--threads=2"},
       "option --threads does not apply to 'decouple' (it is an option of 'run'; see microgrid "
       "decouple --help)"},
      // Missing values: at the end, or followed by another option.
      {{"run", "--out"}, "--out: 1 required DIR missing (see microgrid run --help)"},
      {{"run", "--out="}, "--out: 1 required DIR missing (see microgrid run --help)"},
      {{"validate", "c", "--set"},
       "--set: 1 required PATH=VALUE missing (see microgrid validate --help)"},
      {{"sweep", "s", "--jobs"}, "--jobs: 1 required N missing (see microgrid sweep --help)"},
      {{"generate", "radial", "--inverters"},
       "--inverters: 1 required N missing (see microgrid generate radial --help)"},
      {{"decouple", "c", "--from"}, "--from: 1 required T missing (see microgrid decouple --help)"},
      {{"run", "--out", "--force"},
       "--out: needs a value, and '--force' is an option (see microgrid run --help)"},
      {{"run", "--set", "--plot"},
       "--set: needs a value, and '--plot' is an option (see microgrid run --help)"},
      {{"sweep", "s", "--shard", "--jobs", "2"},
       "--shard: needs a value, and '--jobs' is an option (see microgrid sweep --help)"},
      {{"decouple", "c", "--variants", "--quiet"},
       "--variants: needs a value, and '--quiet' is an option (see microgrid decouple --help)"},
      {{"run", "--out", ""}, "--out: needs a folder, got '' (see microgrid run --help)"},
      // Values out of range or of the wrong kind.
      {{"run", "--threads", "0"},
       "--threads: expects a whole number >= 1, got '0' (see microgrid run --help)"},
      {{"run", "--threads", ""},
       "--threads: expects a whole number >= 1, got '' (see microgrid run --help)"},
      {{"run", "--threads", "-3"},
       "--threads: expects a whole number >= 1, got '-3' (see microgrid run --help)"},
      {{"run", "--threads", "0x10"},
       "--threads: expects a whole number >= 1, got '0x10' (see microgrid run --help)"},
      {{"run", "--threads", "1025"},
       "--threads: 1025 is more than 1024, the most it takes (see microgrid run --help)"},
      {{"sweep", "s", "--jobs", "100000"},
       "--jobs: 100000 is more than 1024, the most it takes (see microgrid sweep --help)"},
      {{"decouple", "c", "--jobs", "2.5"},
       "--jobs: expects a whole number >= 1, got '2.5' (see microgrid decouple --help)"},
      {{"generate", "radial", "--inverters", "100001"},
       "--inverters: 100001 is more than 100000, the most it takes (see microgrid generate radial "
       "--help)"},
      {{"generate", "radial", "--inverters", "1", "--per-bus", "0"},
       "--per-bus: expects a whole number >= 1, got '0' (see microgrid generate radial --help)"},
      {{"generate", "radial", "--inverters", "1", "--seed", "1000001"},
       "--seed: 1000001 is more than 1000000, the most it takes (see microgrid generate radial "
       "--help)"},
      {{"generate", "radial", "--inverters", "1", "--dt", "0"},
       "--dt: expects a number > 0, got '0' (see microgrid generate radial --help)"},
      {{"generate", "radial", "--inverters", "1", "--t-end", "inf"},
       "--t-end: expects a number > 0, got 'inf' (see microgrid generate radial --help)"},
      {{"decouple", "c", "--from", "-1"},
       "--from: expects a number >= 0, got '-1' (see microgrid decouple --help)"},
      {{"decouple", "c", "--switching-dt", "nan"},
       "--switching-dt: expects a number > 0, got 'nan' (see microgrid decouple --help)"},
      {{"decouple", "c", "--variants", "averaged,"},
       "--variants: no variant '' (variants: averaged, switching_ssmc, switching_smc, "
       "switching_pi) (see microgrid decouple --help)"},
      {{"sweep", "s", "--shard", "4/4"},
       "--shard: expects I/N with 0 <= I < N (I is 0-based), got '4/4' (see microgrid sweep "
       "--help)"},
      // A single option given twice, a flag given a value.
      {{"run", "--out", "a", "--out", "b"},
       "option --out is given 2 times; it takes one value (see microgrid run --help)"},
      {{"run", "--threads", "1", "--threads=2"},
       "option --threads is given 2 times; it takes one value (see microgrid run --help)"},
      {{"run", "-q", "--quiet"},
       "option --quiet is given 2 times; it takes one (see microgrid run --help)"},
      {{"sweep", "s", "--shard", "0/2", "--shard", "1/2"},
       "option --shard is given 2 times; it takes one value (see microgrid sweep --help)"},
      {{"generate", "radial", "--inverters", "1", "--inverters", "2"},
       "option --inverters is given 2 times; it takes one value (see microgrid generate radial "
       "--help)"},
      {{"decouple", "c", "--variants", "averaged", "--variants", "switching_pi"},
       "option --variants is given 2 times; it takes one value (see microgrid decouple --help)"},
      {{"run", "--force=false"},
       "--force: is a flag and takes no value (got 'false') (see microgrid run --help)"},
      {{"sweep", "s", "--merge=0"},
       "--merge: is a flag and takes no value (got '0') (see microgrid sweep --help)"},
      // Options that exclude each other; required options and files.
      {{"sweep", "s", "--merge", "--jobs", "2"},
       "option --jobs does not apply to 'sweep --merge' (see microgrid sweep --help)"},
      {{"sweep", "s", "--force", "--merge"},
       "option --force does not apply to 'sweep --merge' (see microgrid sweep --help)"},
      {{"sweep", "s", "--merge", "--shard", "0/2"},
       "option --shard does not apply to 'sweep --merge' (see microgrid sweep --help)"},
      {{"generate", "radial"}, "--inverters is required (see microgrid generate radial --help)"},
      {{"generate"}, "generate takes one generator name: radial (see microgrid generate --help)"},
      {{"generate", "mesh"},
       "generate takes one generator name: radial, got 'mesh' (see microgrid generate --help)"},
      {{"generate", "radial", "x", "--inverters", "1"},
       "unexpected argument 'x' (see microgrid generate radial --help)"},
      {{"run", "a", "b"}, "run takes at most one case file, got 2 (see microgrid run --help)"},
      {{"validate"}, "validate takes one case file, got 0 (see microgrid validate --help)"},
      {{"sweep", "a", "b"}, "sweep takes one sweep file, got 2 (see microgrid sweep --help)"},
      {{"decouple"}, "decouple takes one case file, got 0 (see microgrid decouple --help)"},
      {{"help", "frob"},
       "help: no command 'frob' (commands: run, validate, sweep, generate, decouple, help; see "
       "microgrid --help)"},
      {{"help", "run", "sweep"}, "help takes at most one command, got 2 (see microgrid --help)"},
  };
  for (const Bad& b : bad) {
    std::string shown;
    for (const auto& a : b.args) shown += " " + a;
    EXPECT_EQ(error(b.args), b.message) << shown;
  }
}

TEST(CliParse, NoCommandPrintsTheUsageAndSaysSo) {
  EXPECT_EQ(error({}), usage() + "\nmicrogrid: no command given");
}

}  // namespace
}  // namespace mg::app
