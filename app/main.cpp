// The `microgrid` command: run, validate and sweep case files (cases/README.md).
// Exit codes: 0 success, 1 a run failed (or an output could not be written), 2 invalid input
// (arguments, case or sweep files), 130 / 143 / 129 interrupted by SIGINT / SIGTERM / SIGHUP
// (128 + the signal, as shells report it).
#include <atomic>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <map>
#include <new>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "cases/build.h"
#include "cases/case_loader.h"
#include "cases/decouple.h"
#include "cases/generate.h"
#include "cases/outputs.h"
#include "cases/sweep.h"
#include "core/emergency.h"
#include "core/error.h"

namespace {

using mg::InputError;
namespace mc = mg::cases;

constexpr int kOk = 0, kRunFailed = 1, kInvalid = 2;
// An input error lists at most this many problems (a huge file can have millions), then the count.
constexpr std::size_t kMaxProblemsShown = 100;

const char* const kUsage =
    R"(microgrid: EMT simulation of three-phase microgrids with grid-forming inverters.

Usage:
  microgrid run [CASE.pbtxt] [--out DIR] [--force] [--threads N] [--set PATH=VALUE ...] [--plot] [--quiet]
  microgrid validate CASE.pbtxt [--set PATH=VALUE ...]
  microgrid sweep SWEEP.pbtxt [--out DIR] [--force] [--shard I/N] [--jobs N] [--quiet]
  microgrid sweep SWEEP.pbtxt --merge [--out DIR]
  microgrid generate radial --inverters N [--seed S] [--per-bus K] [--fidelity F] [--dt S] [--t-end S]
                            [--outer DROOP|VSM|NONE]
  microgrid decouple CASE.pbtxt [--out DIR] [--force] [--set PATH=VALUE ...] [--jobs N]
            [--from T] [--switching-dt S] [--variants a,b,...] [--quiet]
  microgrid --help | help [run|validate|sweep]

Commands:
  run       Runs a case and writes its outputs into DIR: waveforms.csv, summary.json, case.pbtxt
            (the case as run), the COMTRADE record if the case asks for one, and with --plot
            PNG plots in DIR/plots. Without CASE it runs the embedded default case, the paper's
            single three-phase SSMC inverter (Table I). Progress goes to stderr for runs longer
            than about 2 s.
  validate  Checks a case and prints its summary: buses, elements, nodes, matrix nonzeros and
            each inverter's predicted minimum dc-link voltage for precision. Runs nothing.
  sweep     Runs the grid of a sweep file, in parallel: one folder DIR/case_NNNN per case and
            DIR/sweep.csv with the axis values and the chosen metrics of every case.
  generate  Prints a synthetic case to stdout. `radial`: a radial LV feeder (110 V per phase)
            with N SSMC inverters of Table I, --per-bus K of them (default 5) behind service
            cables at each feeder bus, a load per bus; --seed S (default 1) draws the lengths
            and loads; --fidelity SWITCHING|AVERAGED|IDEAL (default SWITCHING); --dt (default
            2e-6 s), --t-end (default 0.1 s); --outer DROOP|VSM|NONE, every inverter's outer
            loop (default DROOP: 2 % P-f and 4 % Q-V droop on 5 kVA). Example:
              microgrid generate radial --inverters 1000 --seed 7 > radial1000.pbtxt

  decouple  The inner/outer-loop decoupling study (cases/decouple.h): runs the case with every
            inverter at ideal fidelity (the reference), averaged, and switching with the SSMC,
            SMC and PI inner loops, and writes per inverter the normalised RMS deviation of the
            outer loop's P, Q, f and angle from the ideal run to DIR/summary.json
            ("decoupling"), DIR/decoupling.csv and DIR/plots; each run in DIR/<variant>.
            --from T compares from t = T s (default 0); --switching-dt S is the switching
            runs' step (default 1e-6 s); --variants picks some of averaged, switching_ssmc,
            switching_smc, switching_pi; --jobs N variants at once (default 2).

Options:
  --out DIR          Output directory (run: default out/<case name>; sweep: out/<sweep name>).
  --set PATH=VALUE   Overrides one field of the case, e.g. solver.dt_s=2e-6,
                     loads[ld1].p_W=2000, inverters[0].smc.lambda_per_s=5000,
                     loads[ld1].connection=DELTA, probes[+]=bus:b2:v. Repeatable; applied in order.
  --threads N        Worker threads of the simulation (same as --set solver.threads=N). With
                     N > 1 the solver times short windows on N threads and on one and runs on
                     the faster (results are identical either way; BENCHMARKS.md).
  --plot             Also writes PNG plots of the probed signals (gnuplot).
  --quiet            No progress or summary lines; errors still go to stderr.
  --shard I/N        Runs only the cases k with k mod N = I (I is 0-based, 0 <= I < N), e.g.
                     --shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT; writes
                     sweep_shard_I_of_N.csv instead of sweep.csv.
  --merge            Joins the shards' CSV files in DIR into sweep.csv, checking that they
                     cover the grid exactly once.
  --jobs N           Cases run at once by sweep (default: the number of cores).
  --force            Replaces output folders of a previous run (without it a non-empty DIR,
                     or a sweep's case folder, is refused). Outputs are written to
                     DIR.tmp-<pid> and renamed to DIR when the run ends, however it ends.
  --help, -h         This text.

Exit status: 0 success, 1 a run failed or diverged (outputs so far are kept, summary.json says
why), 2 invalid input (bad arguments, case or sweep file, an existing output folder; every
problem found is listed, the first 100 of them), 130 / 143 / 129 interrupted by SIGINT (Ctrl-C) /
SIGTERM / SIGHUP: the run stops after the current step and keeps its outputs ("status":
"interrupted"); a second signal exits at once (waveforms.csv still ends at a complete row).
)";

struct Args {
  std::string command;
  std::vector<std::string> positional;
  std::vector<std::string> sets;
  std::optional<std::string> out, threads, shard, jobs;
  bool plot = false, quiet = false, merge = false, help = false, force = false;
  std::map<std::string, std::string> generator;  // --inverters, --seed, ... of `generate`
  std::map<std::string, std::string> decouple;   // --from, --switching-dt, --variants
};

// Throws InputError for an unknown option or a missing value.
Args parse(int argc, char** argv) {
  Args a;
  std::vector<std::string> v(argv + 1, argv + argc);
  for (std::size_t i = 0; i < v.size(); ++i) {
    std::string arg = v[i];
    std::optional<std::string> inline_value;
    if (arg.rfind("--", 0) == 0 && arg.find('=') != std::string::npos &&
        arg.rfind("--set", 0) != 0) {
      inline_value = arg.substr(arg.find('=') + 1);
      arg = arg.substr(0, arg.find('='));
    } else if (arg.rfind("--set=", 0) == 0) {
      inline_value = arg.substr(6);
      arg = "--set";
    }
    auto value = [&]() -> std::string {
      if (inline_value) return *inline_value;
      if (i + 1 >= v.size() || (v[i + 1].rfind("--", 0) == 0 && v[i + 1].size() > 2))
        throw InputError("option " + arg + " needs a value (see microgrid --help)");
      return v[++i];
    };
    if (arg == "--help" || arg == "-h")
      a.help = true;
    else if (arg == "--set")
      a.sets.push_back(value());
    else if (arg == "--out")
      a.out = value();
    else if (arg == "--threads")
      a.threads = value();
    else if (arg == "--shard")
      a.shard = value();
    else if (arg == "--jobs")
      a.jobs = value();
    else if (arg == "--plot")
      a.plot = true;
    else if (arg == "--quiet" || arg == "-q")
      a.quiet = true;
    else if (arg == "--merge")
      a.merge = true;
    else if (arg == "--force")
      a.force = true;
    else if (arg == "--inverters" || arg == "--seed" || arg == "--per-bus" ||
             arg == "--fidelity" || arg == "--dt" || arg == "--t-end" || arg == "--outer")
      a.generator[arg] = value();
    else if (arg == "--from" || arg == "--switching-dt" || arg == "--variants")
      a.decouple[arg] = value();
    else if (arg.size() > 1 && arg[0] == '-')
      throw InputError("unknown option '" + arg + "' (see microgrid --help)");
    else if (a.command.empty())
      a.command = arg;
    else
      a.positional.push_back(arg);
  }
  return a;
}

// SIGINT, SIGTERM and SIGHUP (a closed terminal) set this flag, which the run loop polls every
// step (cases/build.h). A second one exits at once (outputs stay in DIR.tmp-<pid>), after cutting
// every open waveforms.csv back to its last complete row (core/emergency.h).
std::atomic<int> g_interrupt{0};
static_assert(std::atomic<int>::is_always_lock_free);  // safe to store from a signal handler

extern "C" void onInterrupt(int sig) {
  int none = 0;
  if (!g_interrupt.compare_exchange_strong(none, sig)) mg::emergency::truncateAndExit(128 + sig);
}

const std::atomic<int>* catchInterrupts() {
  struct sigaction action {};
  action.sa_handler = onInterrupt;
  sigemptyset(&action.sa_mask);
  for (int sig : {SIGINT, SIGTERM, SIGHUP}) sigaddset(&action.sa_mask, sig);
  action.sa_flags = 0;
  for (int sig : {SIGINT, SIGTERM, SIGHUP}) sigaction(sig, &action, nullptr);
  return &g_interrupt;
}

// A whole number in [1, most]; the bounds keep a small command line from asking for unbounded
// threads (--jobs, --threads) or output (--inverters).
int positiveInt(const std::string& text, const std::string& option, long most = 1000000) {
  char* end = nullptr;
  errno = 0;
  const long n = std::strtol(text.c_str(), &end, 10);
  if (text.empty() || *end != '\0' || errno == ERANGE || n < 1)
    throw InputError("option " + option + " expects a whole number >= 1, got '" + text + "'");
  if (n > most)
    throw InputError("option " + option + " " + text + " is more than " + std::to_string(most) +
                     ", the most it takes");
  return static_cast<int>(n);
}

// Threads (of a run) and cases run at once (by a sweep or a study): far more than any machine's
// cores.
constexpr long kMaxJobs = 1024;
// Inverters of a generated feeder: ten times the largest scale case (its text is about 37 MB).
constexpr long kMaxGeneratedInverters = 100000;

void reject(const Args& a, bool shard, bool jobs, bool out, bool threads, bool plot, bool merge,
            bool sets) {
  auto no = [&](bool given, bool allowed, const char* name) {
    if (given && !allowed)
      throw InputError("option " + std::string(name) + " does not apply to '" + a.command + "'");
  };
  no(a.shard.has_value(), shard, "--shard");
  no(a.jobs.has_value(), jobs, "--jobs");
  no(a.out.has_value(), out, "--out");
  no(a.threads.has_value(), threads, "--threads");
  no(a.plot, plot, "--plot");
  no(a.merge, merge, "--merge");
  no(!a.sets.empty(), sets, "--set");
  no(a.force, a.command == "run" || a.command == "decouple" || (a.command == "sweep" && !a.merge),
     "--force");
  if (a.command != "decouple" && !a.decouple.empty())
    throw InputError("option " + a.decouple.begin()->first + " applies only to 'decouple'");
  if (a.command != "generate" && !a.generator.empty())
    throw InputError("option " + a.generator.begin()->first + " applies only to 'generate'");
}

mc::LoadedCase load(const std::optional<std::string>& path, const std::vector<std::string>& sets) {
  return path ? mc::loadCaseFile(*path, sets) : mc::loadDefaultCase(sets);
}

int run(const Args& a) {
  reject(a, false, false, true, true, true, false, true);
  if (a.positional.size() > 1)
    throw InputError("run takes at most one case file, got " + std::to_string(a.positional.size()));
  std::vector<std::string> sets = a.sets;
  if (a.threads)
    sets.push_back("solver.threads=" + std::to_string(positiveInt(*a.threads, "--threads", kMaxJobs)));
  const std::optional<std::string> path =
      a.positional.empty() ? std::nullopt : std::optional(a.positional[0]);
  const mc::LoadedCase c = load(path, sets);
  mc::RunOptions options;
  options.out_dir = a.out ? *a.out : "out/" + c.spec.metadata().name();
  if (options.out_dir.empty()) throw InputError("option --out needs a directory");
  options.quiet = a.quiet;
  options.plot = a.plot;
  options.force = a.force;
  options.interrupt = catchInterrupts();
  mc::Simulation sim(c);
  const mc::RunResult r = sim.run(options);
  // As the user wrote it, unless the outputs stayed in the working folder.
  const std::string where = r.in_work_dir ? r.out_dir : options.out_dir;
  if (r.exit_code != 0) {
    const bool stopped = r.exit_code > 128;
    std::fprintf(stderr, "microgrid run: %s: %s: %s\n", c.spec.metadata().name().c_str(),
                 stopped ? "stopped" : "failed", r.error.c_str());
    std::fprintf(stderr, "microgrid run: outputs so far are in %s (summary.json says why)\n",
                 where.c_str());
    return stopped ? r.exit_code : kRunFailed;
  }
  if (!a.quiet) {
    const double wall = r.summary.at("wall_s").get<double>();
    const double rtf = r.summary.at("realtime_factor").get<double>();
    std::printf("%s: ok, %g s simulated in %.3g s (%.3gx real time); outputs in %s\n",
                c.spec.metadata().name().c_str(), c.spec.solver().t_end_s(), wall,
                rtf, where.c_str());
  }
  return kOk;
}

int validate(const Args& a) {
  reject(a, false, false, false, false, false, false, true);
  if (a.positional.size() != 1)
    throw InputError("validate takes one case file (see microgrid --help)");
  const mc::LoadedCase c = mc::loadCaseFile(a.positional[0], a.sets);
  mc::Simulation sim(c);
  const mc::NetworkSummary s = sim.summary();
  const auto& so = c.spec.solver();
  auto plural = [](int n, const char* one, const char* many) {
    return std::to_string(n) + " " + (n == 1 ? one : many);
  };
  std::printf("%s: valid\n", a.positional[0].c_str());
  std::printf("  case      %s%s%s\n", c.spec.metadata().name().c_str(),
              c.spec.metadata().description().empty() ? "" : ": ",
              c.spec.metadata().description().c_str());
  std::printf("  network   %s, %s, %s, %s, %s, %s, %s\n", plural(s.buses, "bus", "buses").c_str(),
              plural(s.lines, "line", "lines").c_str(), plural(s.loads, "load", "loads").c_str(),
              plural(s.sources, "source", "sources").c_str(),
              plural(s.breakers, "breaker", "breakers").c_str(),
              plural(s.faults, "fault", "faults").c_str(),
              plural(s.inverters, "inverter", "inverters").c_str());
  std::printf("  matrix    %d elements, %d nodes, %d nonzeros\n", s.elements, s.nodes, s.nonzeros);
  std::printf("  run       %lld steps of %g s to %g s; %s; %d channels every %d steps; %s\n",
              static_cast<long long>(s.steps), so.dt_s(), so.t_end_s(),
              plural(c.spec.events_size(), "event", "events").c_str(), s.channels,
              so.record_every(), plural(c.spec.windows_size(), "window", "windows").c_str());
  for (const auto& i : s.inverter_info) {
    std::printf(
        "  inverter  %s (%s, %s): predicted minimum dc-link voltage for precision %.1f V; "
        "v_dc at t = 0 is %g V (%s by %.1f V)\n",
        i.name.c_str(), i.controller.c_str(), i.fidelity.c_str(), i.vdc_min_precision_V, i.v_dc_V,
        i.v_dc_V >= i.vdc_min_precision_V ? "above" : "BELOW",
        std::abs(i.v_dc_V - i.vdc_min_precision_V));
  }
  return kOk;
}

int sweep(const Args& a) {
  reject(a, true, true, true, false, false, true, false);
  if (a.positional.size() != 1)
    throw InputError("sweep takes one sweep file (see microgrid --help)");
  // Options first: their errors name the option, whatever the file holds.
  const int jobs = a.jobs ? positiveInt(*a.jobs, "--jobs", kMaxJobs) : 0;
  const mc::LoadedSweep sw = mc::loadSweep(a.positional[0]);
  const std::string name = sw.spec.name().empty()
                               ? std::filesystem::path(a.positional[0]).stem().string()
                               : sw.spec.name();
  if (!a.out)
    if (const std::string why = mc::outputNameProblem(name, false, 200); !why.empty())
      throw InputError(a.positional[0] + ": the sweep's name '" + name + "' " + why +
                       " (without name: in the sweep file it is the file's name, and it names the "
                       "output folder out/<name>): set name: or --out");
  const std::string out = a.out ? *a.out : "out/" + name;
  if (a.merge) {
    if (a.shard || a.jobs) throw InputError("--merge takes no --shard or --jobs");
    const int code = mc::mergeSweep(sw, out);
    if (code == 0 && !a.quiet)
      std::printf("%s: merged %zu cases into %s/sweep.csv\n", name.c_str(), sw.grid.size(),
                  out.c_str());
    return code;
  }
  mc::SweepOptions options;
  options.out_dir = out;
  options.quiet = a.quiet;
  options.force = a.force;
  options.interrupt = catchInterrupts();
  if (a.shard) {
    const auto slash = a.shard->find('/');
    auto bad = [&]() {
      return InputError("option --shard expects I/N with 0 <= I < N (I is 0-based), got '" +
                        *a.shard + "'");
    };
    if (slash == std::string::npos) throw bad();
    char* end = nullptr;
    const std::string i_text = a.shard->substr(0, slash), n_text = a.shard->substr(slash + 1);
    const long i = std::strtol(i_text.c_str(), &end, 10);
    if (i_text.empty() || *end) throw bad();
    const long n = std::strtol(n_text.c_str(), &end, 10);
    if (n_text.empty() || *end || n < 1 || i < 0 || i >= n) throw bad();
    options.shard = static_cast<int>(i);
    options.shards = static_cast<int>(n);
  }
  const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
  options.jobs = a.jobs ? jobs : static_cast<int>(cores);
  const int code = mc::runSweep(sw, options);
  if (!a.quiet) {
    const auto n = mc::shardCases(sw, options.shard, options.shards).size();
    std::printf("%s: %zu case%s %s; results in %s/%s\n", name.c_str(), n, n == 1 ? "" : "s",
                code == 0 ? "ok" : code > 128 ? "run, INTERRUPTED" : "run, some FAILED", out.c_str(),
                options.shards == 1 ? "sweep.csv"
                                    : ("sweep_shard_" + std::to_string(options.shard) + "_of_" +
                                       std::to_string(options.shards) + ".csv")
                                          .c_str());
  }
  return code;
}

double positiveNumber(const std::string& text, const std::string& option) {
  char* end = nullptr;
  const double x = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || !(x > 0) || !std::isfinite(x))
    throw InputError("option " + option + " expects a number > 0, got '" + text + "'");
  return x;
}

int generate(const Args& a) {
  reject(a, false, false, false, false, false, false, false);
  if (a.positional.size() != 1 || a.positional[0] != "radial")
    throw InputError("generate takes one generator name: radial (see microgrid --help)");
  if (!a.generator.count("--inverters"))
    throw InputError("generate radial needs --inverters N");
  mc::RadialOptions o;
  for (const auto& [option, text] : a.generator) {
    if (option == "--inverters") o.inverters = positiveInt(text, option, kMaxGeneratedInverters);
    if (option == "--per-bus") o.inverters_per_bus = positiveInt(text, option);
    if (option == "--seed") o.seed = static_cast<std::uint64_t>(positiveInt(text, option));
    if (option == "--fidelity") o.fidelity = text;
    if (option == "--dt") o.dt_s = positiveNumber(text, option);
    if (option == "--t-end") o.t_end_s = positiveNumber(text, option);
    if (option == "--outer") o.outer = text;
  }
  std::fputs(mc::printCase(mc::generateRadial(o), {}, "microgrid generate radial").c_str(), stdout);
  return kOk;
}

int decouple(const Args& a) {
  reject(a, false, true, true, false, false, false, true);
  if (a.positional.size() != 1)
    throw InputError("decouple takes one case file (see microgrid --help)");
  const mc::LoadedCase c = mc::loadCaseFile(a.positional[0], a.sets);
  mc::DecoupleOptions o;
  o.out_dir = a.out ? *a.out : "out/" + c.spec.metadata().name() + "_decouple";
  o.quiet = a.quiet;
  o.force = a.force;
  if (a.jobs) o.jobs = positiveInt(*a.jobs, "--jobs", kMaxJobs);
  auto number = [&](const std::string& option) {
    const std::string& text = a.decouple.at(option);
    char* end = nullptr;
    const double x = std::strtod(text.c_str(), &end);
    if (text.empty() || *end != '\0' || !(x >= 0) || !std::isfinite(x))
      throw InputError("option " + option + " expects a number >= 0, got '" + text + "'");
    return x;
  };
  const double t_end = c.spec.solver().t_end_s();
  if (a.decouple.count("--from")) {
    o.from_s = number("--from");
    if (!(o.from_s < t_end))
      throw InputError("option --from " + a.decouple.at("--from") +
                       ": must be before the case's end, solver.t_end_s = " +
                       mc::formatNumber(t_end) + " s (nothing would be compared)");
  }
  if (a.decouple.count("--switching-dt")) {
    o.switching_dt_s = positiveNumber(a.decouple.at("--switching-dt"), "--switching-dt");
    if (!(o.switching_dt_s <= t_end))
      throw InputError("option --switching-dt " + a.decouple.at("--switching-dt") +
                       ": must be at most the case's solver.t_end_s = " +
                       mc::formatNumber(t_end) + " s");
  }
  if (a.decouple.count("--variants")) {
    std::string list = a.decouple.at("--variants");
    for (std::size_t p = 0; p <= list.size();) {
      const std::size_t q = std::min(list.find(',', p), list.size());
      const std::string name = list.substr(p, q - p);
      bool known = false;
      for (const auto& v : mc::decoupleVariants()) known = known || v.name == name;
      if (!known)
        throw InputError("option --variants: no variant '" + name +
                         "' (variants: averaged, switching_ssmc, switching_smc, switching_pi)");
      o.only.push_back(name);
      p = q + 1;
    }
  }
  const mc::DecoupleResult r = mc::runDecouple(c, o);
  if (!a.quiet) {
    const mc::Json* closest =
        mc::at(r.summary, "decoupling.closest_switching_inner_loop", nullptr);
    std::printf("%s: decoupling %s; closest switching inner loop %s; results in %s/summary.json\n",
                c.spec.metadata().name().c_str(), r.exit_code == 0 ? "ok" : "FAILED (see summary)",
                closest && closest->is_string() ? closest->get_ref<const std::string&>().c_str()
                                                : "-",
                o.out_dir.c_str());
  }
  return r.exit_code == 0 ? kOk : kRunFailed;
}

int help(const Args& a) {
  std::fputs(kUsage, stdout);
  return kOk;
}

}  // namespace

int main(int argc, char** argv) {
  // A closed stdout (`microgrid run | head`) must not kill a good run with SIGPIPE: writes to it
  // fail instead, and are not the run's outputs.
  std::signal(SIGPIPE, SIG_IGN);
  try {
    const Args a = parse(argc, argv);
    if (a.help || a.command == "help") return help(a);
    if (a.command.empty()) {
      std::fputs(kUsage, stderr);
      std::fprintf(stderr, "\nmicrogrid: no command given\n");
      return kInvalid;
    }
    if (a.command == "run") return run(a);
    if (a.command == "validate") return validate(a);
    if (a.command == "sweep") return sweep(a);
    if (a.command == "generate") return generate(a);
    if (a.command == "decouple") return decouple(a);
    throw InputError("unknown command '" + a.command +
                     "' (commands: run, validate, sweep, generate; see microgrid --help)");
  } catch (const InputError& e) {
    const auto& problems = e.problems();
    for (std::size_t k = 0; k < problems.size() && k < kMaxProblemsShown; ++k)
      std::fprintf(stderr, "%s\n", problems[k].c_str());
    if (problems.size() > kMaxProblemsShown)
      std::fprintf(stderr, "microgrid: %zu problems found; the first %zu are shown\n",
                   problems.size(), kMaxProblemsShown);
    else if (problems.size() > 1)
      std::fprintf(stderr, "microgrid: %zu problems found\n", problems.size());
    return kInvalid;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr,
                 "microgrid: failed: out of memory (the case needs more memory than this machine "
                 "has: fewer inverters, shorter metric windows or fewer probes need less)\n");
    return kRunFailed;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "microgrid: failed: %s\n", e.what());
    return kRunFailed;
  }
}
