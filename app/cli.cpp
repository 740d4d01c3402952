#include "app/cli.h"

#include <CLI/CLI.hpp>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>

#include "cases/decouple.h"
#include "core/error.h"

namespace mg::app {

namespace {

using mg::InputError;

const char* const kIntro =
    "microgrid: EMT simulation of three-phase microgrids with grid-forming inverters.\n";

const char* const kSynopsis = R"(
Usage:
  microgrid run [CASE.pbtxt] [--out DIR] [--force] [--threads N] [--set PATH=VALUE ...] [--plot]
                [--snapshot-at T] [--from-snapshot FILE] [--quiet]
  microgrid validate CASE.pbtxt [--set PATH=VALUE ...]
  microgrid sweep SWEEP.pbtxt [--out DIR] [--force] [--shard I/N] [--jobs N] [--plot] [--quiet]
  microgrid sweep SWEEP.pbtxt --merge [--out DIR] [--plot] [--quiet]
  microgrid generate radial --inverters N [--seed S] [--per-bus K] [--fidelity F] [--dt S] [--t-end S]
                            [--outer DROOP|VSM|NONE]
  microgrid decouple CASE.pbtxt [--out DIR] [--force] [--set PATH=VALUE ...] [--jobs N]
            [--from T] [--switching-dt S] [--variants a,b,...] [--plot] [--quiet]
  microgrid COMMAND --help      the command's options, their bounds and defaults
  microgrid --help | help [COMMAND]
)";

const char* const kExitStatus =
    R"(Exit status: 0 success, 1 a run failed or diverged (outputs so far are kept, summary.json says
why), 2 invalid input (bad arguments, case or sweep file, an existing output folder; every
problem found is listed, the first 100 of them), 130 / 143 / 129 interrupted by SIGINT (Ctrl-C) /
SIGTERM / SIGHUP: the run stops after the current step and keeps its outputs ("status":
"interrupted"); a second signal exits at once (waveforms.csv still ends at a complete row).
)";

// Each command's description: the first lines of `microgrid COMMAND --help`, and its paragraph of
// `microgrid --help`.
const char* const kRunText =
    R"(Runs a case and writes its outputs into DIR: waveforms.csv, summary.json, case.pbtxt
(the case as run), the COMTRADE record if the case asks for one, and with --plot
PNG plots in DIR/plots. Without CASE it runs the embedded default case, the paper's
single three-phase SSMC inverter (Table I). Progress goes to stderr for runs longer
than about 2 s.)";
const char* const kValidateText =
    R"(Checks a case and prints its summary: buses, elements, nodes, matrix nonzeros and
each inverter's predicted minimum dc-link voltage for precision. Runs nothing.)";
const char* const kSweepText =
    R"(Runs the grid of a sweep file, in parallel: one folder DIR/case_NNNN per case and
DIR/sweep.csv with the axis values and the chosen metrics of every case.)";
const char* const kGenerateText =
    R"(Prints a synthetic case to stdout. `radial`: a radial LV feeder (110 V per phase)
with N SSMC inverters of Table I, K of them behind service cables at each feeder
bus, a load per bus; the seed draws the lengths and loads; --outer sets every
inverter's outer loop (DROOP: 2 % P-f and 4 % Q-V droop on 5 kVA). Example:
  microgrid generate radial --inverters 1000 --seed 7 > radial1000.pbtxt)";
const char* const kRadialText =
    R"(Prints a radial LV feeder (110 V per phase) with N SSMC inverters of Table I, K of them
behind service cables at each feeder bus, and a load per bus.)";
const char* const kDecoupleText =
    R"(The inner/outer-loop decoupling study (cases/decouple.h): runs the case with every
inverter at ideal fidelity (the reference), averaged, and switching with the SSMC,
SMC and PI inner loops, and writes per inverter the normalised RMS deviation of the
outer loop's P, Q, f and angle from the ideal run to DIR/summary.json
("decoupling") and DIR/decoupling.csv (for more than 8 inverters the spread
across them), then with --plot DIR/plots; each run in DIR/<variant>. A case
with a fault is compared up to its first fault (the ideal source has no current
limit); a variant that cannot run is reported failed (exit 1), the others run.)";
const char* const kHelpText = "Prints this help, or with COMMAND that command's options.";

const char* const kSetHelp =
    R"(Overrides one field of the case, e.g. solver.dt_s=2e-6,
loads[ld1].p_W=2000, inverters[0].smc.lambda_per_s=5000,
loads[ld1].connection=DELTA, probes[+]=bus:b2:v. Repeatable; applied in order.)";
const char* const kForceHelp =
    R"(Replaces output folders of a previous run (without it a non-empty DIR,
or a sweep's case folder, is refused). Outputs are written to
DIR.tmp-<pid> and renamed to DIR when the run ends, however it ends.)";
const char* const kQuietHelp = "No progress or summary lines; errors still go to stderr.";

// --- Values --------------------------------------------------------------------------------

// `--out --force` is a missing value, not the folder '--force'.
std::string notAnOption(const std::string& s) {
  return s.size() > 2 && s.rfind("--", 0) == 0 ? "needs a value, and '" + s + "' is an option" : "";
}

// A whole number in [1, most], rewritten in decimal (CLI11 would read "010" as octal). The bounds
// keep a small command line from asking for unbounded threads (--jobs, --threads) or output
// (--inverters).
CLI::Validator wholeNumber(long most) {
  return CLI::Validator(
      [most](std::string& s) -> std::string {
        if (std::string why = notAnOption(s); !why.empty()) return why;
        char* end = nullptr;
        errno = 0;
        const long n = std::strtol(s.c_str(), &end, 10);
        if (s.empty() || *end != '\0' || errno == ERANGE || n < 1)
          return "expects a whole number >= 1, got '" + s + "'";
        if (n > most) return s + " is more than " + std::to_string(most) + ", the most it takes";
        s = std::to_string(n);
        return "";
      },
      "", "whole number");
}

// A finite number > 0 (or >= 0), rewritten with 17 digits so that CLI11's conversion (strtold)
// gives exactly strtod's value.
CLI::Validator number(bool zero_allowed) {
  return CLI::Validator(
      [zero_allowed](std::string& s) -> std::string {
        if (std::string why = notAnOption(s); !why.empty()) return why;
        char* end = nullptr;
        const double x = std::strtod(s.c_str(), &end);
        if (s.empty() || *end != '\0' || !std::isfinite(x) || !(zero_allowed ? x >= 0 : x > 0))
          return std::string("expects a number ") + (zero_allowed ? ">= 0" : "> 0") + ", got '" +
                 s + "'";
        char text[32];
        std::snprintf(text, sizeof text, "%.17g", x);
        s = text;
        return "";
      },
      "", "number");
}

CLI::Validator text() {
  return CLI::Validator([](std::string& s) { return notAnOption(s); }, "", "text");
}

// --out "" names no folder.
CLI::Validator folder() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        if (s.empty()) return "needs a folder, got ''";
        return notAnOption(s);
      },
      "", "folder");
}

// `--force=false` would silently mean the opposite of `--force`.
CLI::Validator noValue() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        return s == "true" ? "" : "is a flag and takes no value (got '" + s + "')";
      },
      "", "flag");
}

struct Shard {
  long i = 0, n = 1;
};

std::optional<Shard> parseShard(const std::string& s) {
  const auto slash = s.find('/');
  if (slash == std::string::npos) return std::nullopt;
  const std::string i_text = s.substr(0, slash), n_text = s.substr(slash + 1);
  char* end = nullptr;
  Shard shard;
  shard.i = std::strtol(i_text.c_str(), &end, 10);
  if (i_text.empty() || *end) return std::nullopt;
  shard.n = std::strtol(n_text.c_str(), &end, 10);
  if (n_text.empty() || *end || shard.n < 1 || shard.i < 0 || shard.i >= shard.n)
    return std::nullopt;
  return shard;
}

CLI::Validator shardSpec() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        return parseShard(s) ? "" : "expects I/N with 0 <= I < N (I is 0-based), got '" + s + "'";
      },
      "", "shard");
}

std::vector<std::string> splitAtCommas(const std::string& list) {
  std::vector<std::string> out;
  for (std::size_t p = 0; p <= list.size();) {
    const std::size_t q = std::min(list.find(',', p), list.size());
    out.push_back(list.substr(p, q - p));
    p = q + 1;
  }
  return out;
}

CLI::Validator variantList() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        std::string known;  // but the reference, which always runs
        for (const auto& v : cases::decoupleVariants())
          if (v.name != "ideal") known += (known.empty() ? "" : ", ") + v.name;
        for (const std::string& name : splitAtCommas(s)) {
          bool found = false;
          for (const auto& v : cases::decoupleVariants()) found = found || v.name == name;
          if (!found) return "no variant '" + name + "' (variants: " + known + ")";
        }
        return "";
      },
      "", "variants");
}

// --- Declarations --------------------------------------------------------------------------

// A single-valued option: given twice is an error (refuseRepeats), so it takes the last only
// to let CLI11 finish parsing.
template <typename T>
CLI::Option* option(CLI::App* app, const std::string& name, T& target, const std::string& type,
                    const std::string& help, const CLI::Validator& value) {
  return app->add_option(name, target, help)
      ->type_name(type)
      ->transform(value)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
}

CLI::Option* flag(CLI::App* app, const std::string& names, bool& target, const std::string& help) {
  return app->add_flag(names, target, help)
      ->check(noValue())
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
}

// "Cases run at once, 1 to 1024 (default 2)." and the lines of `more`.
std::string bounded(const std::string& help, long most, const std::string& fallback,
                    const std::string& more = "") {
  return help + ", 1 to " + std::to_string(most) +
         (fallback.empty() ? "" : " (default " + fallback + ")") + "." +
         (more.empty() ? "" : "\n" + more);
}

// --set, repeatable; one PATH=VALUE per --set (not the arguments that follow).
void addSets(CLI::App* app, std::vector<std::string>& sets) {
  app->add_option("--set", sets, kSetHelp)
      ->type_name("PATH=VALUE")
      ->allow_extra_args(false)
      ->check(text())
      ->take_all();
}

void addFiles(CLI::App* app, std::vector<std::string>& files, const std::string& name,
              const std::string& help) {
  app->add_option(name, files, help)->type_name("")->take_all();  // counted by checkFiles
}

void declareRun(CLI::App* run, RunArgs& a) {
  addFiles(run, a.files, "CASE", "The case file (.pbtxt); without it, the embedded default case.");
  option(run, "--out", a.out, "DIR", "Output folder (default out/<case name>).", folder());
  flag(run, "--force", a.force, kForceHelp);
  option(run, "--threads", a.threads, "N",
         bounded("Worker threads of the simulation", kMaxJobs, "1",
                 "(same as --set solver.threads=N). With N > 1 the solver times short windows\n"
                 "on N threads and on one and runs on the faster (results are identical either\n"
                 "way; BENCHMARKS.md)."),
         wholeNumber(kMaxJobs));
  addSets(run, a.sets);
  flag(run, "--plot", a.plot, "Also writes PNG plots of the probed signals (gnuplot).");
  option(run, "--snapshot-at", a.snapshot_at_s, "T",
         "Writes the complete state at time T [s] to DIR/snapshot.bin (same as\n"
         "--set outputs.snapshot_at_s=T; a whole multiple of dt in (0, t_end]).",
         number(false));
  option(run, "--from-snapshot", a.from_snapshot, "FILE",
         "Starts the case from the snapshot FILE, at its time (a snapshot of the same\n"
         "topology: time step, nodes, elements); the run is bit-identical to the\n"
         "uninterrupted one from there on.",
         text());
  flag(run, "-q,--quiet", a.quiet, kQuietHelp);
}

void declareValidate(CLI::App* validate, ValidateArgs& a) {
  addFiles(validate, a.files, "CASE", "The case file (.pbtxt).");
  addSets(validate, a.sets);
}

void declareSweep(CLI::App* sweep, SweepArgs& a) {
  addFiles(sweep, a.files, "SWEEP", "The sweep file (.pbtxt).");
  option(sweep, "--out", a.out, "DIR", "Output folder (default out/<sweep name>).", folder());
  flag(sweep, "--force", a.force, kForceHelp);
  sweep
      ->add_option_function<std::string>(
          "--shard",
          [&a](const std::string& s) {
            const Shard shard = *parseShard(s);
            a.shard = static_cast<int>(shard.i);
            a.shards = static_cast<int>(shard.n);
          },
          "Runs only the cases k with k mod N = I (I is 0-based, 0 <= I < N), e.g.\n"
          "--shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT; writes\n"
          "sweep_shard_I_of_N.csv instead of sweep.csv.")
      ->type_name("I/N")
      ->check(text())
      ->check(shardSpec())
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  option(sweep, "--jobs", a.jobs, "N",
         bounded("Cases run at once", kMaxJobs, "the number of cores",
                 "Lowered so that N x solver.threads <= the cores this process may use\n"
                 "(its CPU affinity: taskset, SLURM --cpus-per-task), with a note on stderr."),
         wholeNumber(kMaxJobs));
  flag(sweep, "--merge", a.merge,
       "Joins the shards' CSV files in DIR into sweep.csv, checking that they\n"
       "cover the grid exactly once (takes no --shard, --jobs or --force).");
  flag(sweep, "--plot", a.plot,
       "Also one PNG per metric against the axes in DIR/plots (gnuplot), after\n"
       "sweep.csv; with shards, at --merge. Or `plot: true` in the sweep file.");
  flag(sweep, "-q,--quiet", a.quiet, kQuietHelp);
}

void declareRadial(CLI::App* radial, cases::RadialOptions& o) {
  option(radial, "--inverters", o.inverters, "N",
         bounded("Inverters of the feeder", kMaxGeneratedInverters, ""),
         wholeNumber(kMaxGeneratedInverters))
      ->required();
  option(radial, "--seed", o.seed, "S",
         bounded("Seed of the lengths and loads", kMaxWholeNumber, "1"),
         wholeNumber(kMaxWholeNumber));
  option(radial, "--per-bus", o.inverters_per_bus, "K",
         bounded("Inverters per feeder bus", kMaxWholeNumber, "5"), wholeNumber(kMaxWholeNumber));
  option(radial, "--fidelity", o.fidelity, "F",
         "Every inverter's bridge: SWITCHING (default), AVERAGED or IDEAL.", text());
  option(radial, "--dt", o.dt_s, "S", "Network step [s], > 0 (default 2e-6).", number(false));
  option(radial, "--t-end", o.t_end_s, "S", "End of the run [s], > 0 (default 0.1).",
         number(false));
  option(radial, "--outer", o.outer, "DROOP|VSM|NONE",
         "Every inverter's outer loop (default DROOP; NONE: fixed references).", text());
}

void declareDecouple(CLI::App* decouple, DecoupleArgs& a) {
  addFiles(decouple, a.files, "CASE", "The case file (.pbtxt).");
  option(decouple, "--out", a.out, "DIR", "Output folder (default out/<case name>_decouple).",
         folder());
  flag(decouple, "--force", a.force, kForceHelp);
  addSets(decouple, a.sets);
  option(decouple, "--jobs", a.jobs, "N",
         bounded("Variants run at once", kMaxJobs, "2",
                 "Lowered so that N x solver.threads <= the cores this process may use,\n"
                 "with a note on stderr."),
         wholeNumber(kMaxJobs));
  option(decouple, "--from", a.from_s, "T",
         "Compares from t = T s (default 0), >= 0 and before the case's end.", number(true));
  option(decouple, "--switching-dt", a.switching_dt_s, "S",
         "The switching runs' step [s] (default 1e-6), > 0 and at most the case's end.",
         number(false));
  decouple
      ->add_option_function<std::string>(
          "--variants", [&a](const std::string& s) { a.variants = splitAtCommas(s); },
          "Runs only some of averaged, switching_ssmc, switching_smc, switching_pi\n"
          "(comma-separated; the ideal reference always runs).")
      ->type_name("a,b,...")
      ->check(text())
      ->check(variantList())
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  flag(decouple, "--plot", a.plot,
       "Also writes PNG plots (gnuplot) after summary.json and decoupling.csv: per\n"
       "inverter, or for more than 8 the spread across them per quantity.");
  flag(decouple, "-q,--quiet", a.quiet, kQuietHelp);
}

// --- The program's commands ------------------------------------------------------------------

struct Program {
  CLI::App app{"", "microgrid"};
  CommandLine line;
  std::vector<std::string> help_topics;
  CLI::App* run = nullptr;
  CLI::App* validate = nullptr;
  CLI::App* sweep = nullptr;
  CLI::App* generate = nullptr;
  CLI::App* radial = nullptr;
  CLI::App* decouple = nullptr;
  CLI::App* help = nullptr;

  Program() {
    app.allow_extras();
    app.require_subcommand(0, 1);
    auto add = [&](CLI::App* parent, const char* name, const char* description) {
      // The blank line separates it from CLI11's "Usage:" line in `COMMAND --help`.
      CLI::App* sub = parent->add_subcommand(name, description + std::string("\n"));
      sub->allow_extras();
      sub->require_subcommand(0, 1);
      sub->get_formatter()->column_width(24);
      return sub;
    };
    declareRun(run = add(&app, "run", kRunText), line.run);
    declareValidate(validate = add(&app, "validate", kValidateText), line.validate);
    declareSweep(sweep = add(&app, "sweep", kSweepText), line.sweep);
    generate = add(&app, "generate", kGenerateText);
    declareRadial(radial = add(generate, "radial", kRadialText), line.radial);
    declareDecouple(decouple = add(&app, "decouple", kDecoupleText), line.decouple);
    help = add(&app, "help", kHelpText);
    help->add_option("COMMAND", help_topics, "A command: its options.")->type_name("")->take_all();
  }
};

// The selected command and its selected subcommand: ["run"], ["generate", "radial"].
std::vector<const CLI::App*> selected(const CLI::App& app) {
  std::vector<const CLI::App*> chain;
  for (const CLI::App* a = &app; !a->get_subcommands().empty();) {
    a = a->get_subcommands().front();
    chain.push_back(a);
  }
  return chain;
}

std::string commandName(const std::vector<const CLI::App*>& chain) {
  std::string name;
  for (const CLI::App* a : chain) name += (name.empty() ? "" : " ") + a->get_name();
  return name;
}

// " (see microgrid run --help)", or with `why` " (why; see microgrid run --help)".
std::string seeHelp(const std::string& command, const std::string& why = "") {
  return " (" + (why.empty() ? "" : why + "; ") + "see microgrid " +
         (command.empty() ? "" : command + " ") + "--help)";
}

std::string commandList(const CLI::App& app) {
  std::string list;
  for (const CLI::App* sub : app.get_subcommands({}))
    list += (list.empty() ? "" : ", ") + sub->get_name();
  return list;
}

// The commands (at any depth) that have the option `name`.
void commandsWith(const CLI::App& app, const std::string& name, const std::string& prefix,
                  std::string& out) {
  for (const CLI::App* sub : app.get_subcommands({})) {
    const std::string full = prefix + (prefix.empty() ? "" : " ") + sub->get_name();
    if (sub->get_option_no_throw(name) != nullptr && name != "-h" && name != "--help")
      out += (out.empty() ? "'" : ", '") + full + "'";
    commandsWith(*sub, name, full, out);
  }
}

// The arguments CLI11 did not place: unknown options, options of other commands, an unknown
// command or generator.
void refuseExtras(const CLI::App& root, const CLI::App& app, const std::string& command) {
  for (const std::string& extra : app.remaining(false)) {
    if (extra.size() > 1 && extra[0] == '-') {
      const std::string name = extra.substr(0, extra.find('='));
      std::string owners;
      commandsWith(root, name, "", owners);
      const std::string of = owners.empty() ? "" : "it is an option of " + owners;
      if (!owners.empty() && command.empty())
        throw InputError("option " + name + " comes before the command" + seeHelp(command, of));
      if (!owners.empty())
        throw InputError("option " + name + " does not apply to '" + command + "'" +
                         seeHelp(command, of));
      throw InputError("unknown option '" + extra + "'" +
                       (command.empty() ? "" : " for '" + command + "'") + seeHelp(command));
    }
    if (command.empty())
      throw InputError("unknown command '" + extra + "' (commands: " + commandList(root) +
                       "; see microgrid --help)");
    if (command == "generate")
      throw InputError("generate takes one generator name: radial, got '" + extra + "'" +
                       seeHelp(command));
    throw InputError("unexpected argument '" + extra + "'" + seeHelp(command));
  }
}

// A single-valued option or flag given twice.
void refuseRepeats(const CLI::App& app, const std::string& command) {
  for (const CLI::Option* o : app.get_options()) {
    if (o->count() > 1 && o->get_multi_option_policy() != CLI::MultiOptionPolicy::TakeAll)
      throw InputError("option " + o->get_name() + " is given " + std::to_string(o->count()) +
                       " times; it takes one" + (o->get_items_expected_max() == 0 ? "" : " value") +
                       seeHelp(command));
  }
}

// `sweep --merge` runs nothing (CLI11's excludes() would list them in help in pointer order).
void refuseWithMerge(const CLI::App& sweep) {
  if (sweep.get_option("--merge")->count() == 0) return;
  for (const char* name : {"--shard", "--jobs", "--force"})
    if (sweep.get_option(name)->count() > 0)
      throw InputError("option " + std::string(name) + " does not apply to 'sweep --merge'" +
                       seeHelp("sweep"));
}

void checkFiles(const std::vector<std::string>& files, std::size_t least, std::size_t most,
                const std::string& command, const std::string& what) {
  if (files.size() >= least && files.size() <= most) return;
  throw InputError(command + " takes " + (least == 0 ? "at most " : "") + "one " + what + ", got " +
                   std::to_string(files.size()) + seeHelp(command));
}

std::string helpOf(const Program& p) {
  if (p.help_topics.size() > 1)
    throw InputError("help takes at most one command, got " + std::to_string(p.help_topics.size()) +
                     seeHelp(""));
  if (p.help_topics.empty()) return usage();
  const std::string& topic = p.help_topics[0];
  for (const CLI::App* sub : p.app.get_subcommands({}))
    if (sub->get_name() == topic && sub != p.help) return sub->help("microgrid");
  throw InputError("help: no command '" + topic + "' (commands: " + commandList(p.app) +
                   "; see microgrid --help)");
}

// After CLI11 has placed the arguments: which command, and its own checks.
void finish(Program& p) {
  const std::vector<const CLI::App*> chain = selected(p.app);
  refuseExtras(p.app, p.app, "");
  for (std::size_t k = 0; k < chain.size(); ++k) {
    std::vector<const CLI::App*> upto(chain.begin(), chain.begin() + static_cast<long>(k) + 1);
    refuseExtras(p.app, *chain[k], commandName(upto));
    refuseRepeats(*chain[k], commandName(upto));
  }
  const CLI::App* command = chain.empty() ? nullptr : chain.back();
  CommandLine& line = p.line;
  if (command == nullptr) throw InputError(usage() + "\nmicrogrid: no command given");
  if (command == p.help) {
    line.command = Command::kHelp;
    line.help = helpOf(p);
  } else if (command == p.run) {
    line.command = Command::kRun;
    checkFiles(line.run.files, 0, 1, "run", "case file");
  } else if (command == p.validate) {
    line.command = Command::kValidate;
    checkFiles(line.validate.files, 1, 1, "validate", "case file");
  } else if (command == p.sweep) {
    line.command = Command::kSweep;
    checkFiles(line.sweep.files, 1, 1, "sweep", "sweep file");
    refuseWithMerge(*p.sweep);
  } else if (command == p.radial) {
    line.command = Command::kGenerateRadial;
  } else if (command == p.decouple) {
    line.command = Command::kDecouple;
    checkFiles(line.decouple.files, 1, 1, "decouple", "case file");
  } else {
    throw InputError("generate takes one generator name: radial" + seeHelp("generate"));
  }
}

}  // namespace

std::string usage() {
  std::string text = std::string(kIntro) + kSynopsis + "\nCommands:\n";
  const Program p;
  for (const CLI::App* sub : p.app.get_subcommands({})) {
    std::string name = sub->get_name();
    name.resize(10, ' ');
    std::string paragraph = "  " + name;
    std::string description = sub->get_description();
    description.pop_back();  // the blank line of `COMMAND --help`
    for (const char c : description) paragraph += c == '\n' ? "\n            " : std::string(1, c);
    text += paragraph + "\n";
  }
  return text + "\n" + kExitStatus;
}

CommandLine parseCommandLine(int argc, const char* const* argv) {
  auto p = std::make_unique<Program>();
  try {
    p->app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    const auto chain = selected(p->app);
    CommandLine line;
    line.help = chain.empty() ? usage() : p->app.help();
    return line;
  } catch (const CLI::ParseError& e) {
    throw InputError(std::string(e.what()) + seeHelp(commandName(selected(p->app))));
  }
  finish(*p);
  return p->line;
}

}  // namespace mg::app
