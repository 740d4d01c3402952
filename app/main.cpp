// The `microgrid` command: run, validate, sweep, generate and decouple (cases/README.md); its
// options are declared in app/cli.cpp.
// Exit codes: 0 success, 1 a run failed (or an output could not be written), 2 invalid input
// (arguments, case or sweep files), 130 / 143 / 129 interrupted by SIGINT / SIGTERM / SIGHUP
// (128 + the signal, as shells report it).
#include <algorithm>
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <new>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "app/cli.h"
#include "cases/build.h"
#include "cases/case_loader.h"
#include "cases/decouple.h"
#include "cases/generate.h"
#include "cases/health.h"
#include "cases/outputs.h"
#include "cases/sweep.h"
#include "core/emergency.h"
#include "core/error.h"

namespace {

using mg::InputError;
namespace mc = mg::cases;
namespace app = mg::app;

constexpr int kOk = 0, kRunFailed = 1, kInvalid = 2;
// An input error lists at most this many problems (a huge file can have millions), then the count.
constexpr std::size_t kMaxProblemsShown = 100;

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

// The fields of summary.json the commands print (the only use of cases::Json here).
struct RunFigures {
  double wall_s = 0, realtime_factor = 0;
};
RunFigures runFigures(const mc::Json& summary) {
  return {summary.at("wall_s").get<double>(), summary.at("realtime_factor").get<double>()};
}
// The decoupling block's closest_switching_inner_loop, or "-".
std::string closestInnerLoop(const mc::Json& summary) {
  const mc::Json* closest = mc::at(summary, "decoupling.closest_switching_inner_loop", nullptr);
  return closest && closest->is_string() ? closest->get<std::string>() : "-";
}

// The health findings (summary.json "health") as warnings on stderr; the exit code stays. At
// most kFindingsShown of one kind are printed, in their order; the rest of each kind as one line
// (a 1000-inverter feeder would print a finding per inverter), all of them being in summary.json.
void printHealth(const std::string& name, const mc::Json& summary) {
  constexpr int kFindingsShown = 5;
  const mc::Json* findings = mc::at(summary, "health.findings", nullptr);
  if (findings == nullptr || !findings->is_array()) return;
  std::vector<std::pair<std::string, int>> kinds;  // in the order they first appear
  for (const auto& f : *findings) {
    const std::string kind = f.at("kind").get<std::string>();
    auto it =
        std::find_if(kinds.begin(), kinds.end(), [&](const auto& k) { return k.first == kind; });
    if (it == kinds.end()) it = kinds.insert(kinds.end(), {kind, 0});
    if (++it->second <= kFindingsShown)
      std::fprintf(stderr, "microgrid run: %s: warning: %s\n", name.c_str(),
                   f.at("message").get<std::string>().c_str());
  }
  for (const auto& [kind, count] : kinds)
    if (count > kFindingsShown)
      std::fprintf(stderr,
                   "microgrid run: %s: warning: %d more %s findings (summary.json health.findings "
                   "lists all %d)\n",
                   name.c_str(), count - kFindingsShown, kind.c_str(), count);
  if (!findings->empty())
    std::fprintf(stderr, "microgrid run: %s: health verdict suspect (%zu findings)\n", name.c_str(),
                 findings->size());
}

// The one note on what an override of solver.t_end_s dropped or clipped (case_loader.h).
void printShortening(const char* command, const mc::LoadedCase& c) {
  if (!c.shortening.empty())
    std::fprintf(stderr, "microgrid %s: %s: note: %s\n", command, c.spec.metadata().name().c_str(),
                 c.shortening.note().c_str());
}

mc::LoadedCase load(const std::optional<std::string>& path, const std::vector<std::string>& sets) {
  return path ? mc::loadCaseFile(*path, sets) : mc::loadDefaultCase(sets);
}

int run(const app::RunArgs& a) {
  std::vector<std::string> sets = a.sets;
  if (a.threads) sets.push_back("solver.threads=" + std::to_string(*a.threads));
  if (a.snapshot_at_s)
    sets.push_back("outputs.snapshot_at_s=" + mc::formatNumber(*a.snapshot_at_s));
  const std::optional<std::string> path =
      a.files.empty() ? std::nullopt : std::optional(a.files[0]);
  const mc::LoadedCase c = load(path, sets);
  printShortening("run", c);
  mc::RunOptions options;
  options.out_dir = a.out ? *a.out : "out/" + c.spec.metadata().name();
  options.quiet = a.quiet;
  options.plot = a.plot;
  options.force = a.force;
  options.plot = a.plot;
  options.interrupt = catchInterrupts();
  if (a.from_snapshot) options.from_snapshot = *a.from_snapshot;
  mc::Simulation sim(c);
  const mc::RunResult r = sim.run(options);
  // As the user wrote it, unless the outputs stayed in the working folder.
  const std::string where = r.in_work_dir ? r.out_dir : options.out_dir;
  printHealth(c.spec.metadata().name(), r.summary);
  if (r.exit_code != 0) {
    const bool stopped = r.exit_code > 128;
    std::fprintf(stderr, "microgrid run: %s: %s: %s\n", c.spec.metadata().name().c_str(),
                 stopped ? "stopped" : "failed", r.error.c_str());
    std::fprintf(stderr, "microgrid run: outputs so far are in %s (summary.json says why)\n",
                 where.c_str());
    return stopped ? r.exit_code : kRunFailed;
  }
  if (!a.quiet) {
    const RunFigures f = runFigures(r.summary);
    std::printf("%s: ok, %g s simulated in %.3g s (%.3gx real time); outputs in %s\n",
                c.spec.metadata().name().c_str(), c.spec.solver().t_end_s(), f.wall_s,
                f.realtime_factor, where.c_str());
  }
  return kOk;
}

std::string plural(int n, const char* one, const char* many) {
  return std::to_string(n) + " " + (n == 1 ? one : many);
}

int validate(const app::ValidateArgs& a) {
  const mc::LoadedCase c = mc::loadCaseFile(a.files[0], a.sets);
  printShortening("validate", c);
  mc::Simulation sim(c);
  const mc::NetworkSummary s = sim.summary();
  const auto& so = c.spec.solver();
  std::printf("%s: valid\n", a.files[0].c_str());
  std::printf("  case      %s%s%s\n", c.spec.metadata().name().c_str(),
              c.spec.metadata().description().empty() ? "" : ": ",
              c.spec.metadata().description().c_str());
  std::string network;
  for (const auto& k : s.counts)
    network += (network.empty() ? "" : ", ") + plural(k.n, k.one.c_str(), k.many.c_str());
  std::printf("  network   %s\n", network.c_str());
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
  std::fflush(stdout);  // the warnings after the report, also when both go to one terminal
  for (const std::string& w : mc::designWarnings(c.spec))
    std::fprintf(stderr, "%s: warning: %s\n", a.files[0].c_str(), w.c_str());
  return kOk;
}

// The sweep's name: its name: field, else the file's; it names the default folder out/<name>.
std::string sweepName(const app::SweepArgs& a, const mc::LoadedSweep& sw) {
  const std::string& file = a.files[0];
  std::string name =
      sw.spec.name().empty() ? std::filesystem::path(file).stem().string() : sw.spec.name();
  if (!a.out)
    if (const std::string why = mc::outputNameProblem(name, false, 200); !why.empty())
      throw InputError(file + ": the sweep's name '" + name + "' " + why +
                       " (without name: in the sweep file it is the file's name, and it names the "
                       "output folder out/<name>): set name: or --out");
  return name;
}

int sweep(const app::SweepArgs& a) {
  const mc::LoadedSweep sw = mc::loadSweep(a.files[0]);
  const std::string name = sweepName(a, sw);
  const std::string out = a.out ? *a.out : "out/" + name;
  if (a.merge) {
    const int code = mc::mergeSweep(sw, out, a.plot);
    if (code == 0 && !a.quiet)
      std::printf("%s: merged %zu cases into %s/sweep.csv\n", name.c_str(), sw.grid.size(),
                  out.c_str());
    return code;
  }
  mc::SweepOptions options;
  options.out_dir = out;
  options.quiet = a.quiet;
  options.force = a.force;
  options.plot = a.plot;
  options.interrupt = catchInterrupts();
  options.shard = a.shard.value_or(0);
  options.shards = a.shards.value_or(1);
  options.jobs = a.jobs.value_or(0);  // 0: as many as the cores take (cases/jobs.h)
  const int code = mc::runSweep(sw, options);
  if (!a.quiet) {
    const auto n = mc::shardCases(sw, options.shard, options.shards).size();
    std::printf("%s: %zu case%s %s; results in %s/%s\n", name.c_str(), n, n == 1 ? "" : "s",
                code == 0    ? "ok"
                : code > 128 ? "run, INTERRUPTED"
                             : "run, some FAILED",
                out.c_str(),
                options.shards == 1 ? "sweep.csv"
                                    : ("sweep_shard_" + std::to_string(options.shard) + "_of_" +
                                       std::to_string(options.shards) + ".csv")
                                          .c_str());
  }
  return code;
}

int generate(const mc::RadialOptions& o) {
  std::fputs(mc::printCase(mc::generateRadial(o), {}, "microgrid generate radial").c_str(), stdout);
  return kOk;
}

// The study's options; --from and --switching-dt are checked against the case's end here.
mc::DecoupleOptions decoupleOptions(const app::DecoupleArgs& a, const mc::LoadedCase& c) {
  mc::DecoupleOptions o;
  o.out_dir = a.out ? *a.out : "out/" + c.spec.metadata().name() + "_decouple";
  o.quiet = a.quiet;
  o.force = a.force;
  o.plot = a.plot;
  if (a.jobs) o.jobs = *a.jobs;
  const double t_end = c.spec.solver().t_end_s();
  if (a.from_s) {
    o.from_s = *a.from_s;
    if (!(o.from_s < t_end))
      throw InputError("option --from " + mc::formatNumber(o.from_s) +
                       ": must be before the case's end, solver.t_end_s = " +
                       mc::formatNumber(t_end) + " s (nothing would be compared)");
  }
  if (a.switching_dt_s) {
    o.switching_dt_s = *a.switching_dt_s;
    if (!(o.switching_dt_s <= t_end))
      throw InputError("option --switching-dt " + mc::formatNumber(o.switching_dt_s) +
                       ": must be at most the case's solver.t_end_s = " + mc::formatNumber(t_end) +
                       " s");
  }
  o.only = a.variants;
  return o;
}

int decouple(const app::DecoupleArgs& a) {
  const mc::LoadedCase c = mc::loadCaseFile(a.files[0], a.sets);
  const mc::DecoupleOptions o = decoupleOptions(a, c);
  const mc::DecoupleResult r = mc::runDecouple(c, o);
  if (!a.quiet)
    std::printf("%s: decoupling %s; closest switching inner loop %s; results in %s/summary.json\n",
                c.spec.metadata().name().c_str(), r.exit_code == 0 ? "ok" : "FAILED (see summary)",
                closestInnerLoop(r.summary).c_str(), o.out_dir.c_str());
  return r.exit_code == 0 ? kOk : kRunFailed;
}

int dispatch(const app::CommandLine& line) {
  switch (line.command) {
    case app::Command::kHelp:
      std::fputs(line.help.c_str(), stdout);
      return kOk;
    case app::Command::kRun:
      return run(line.run);
    case app::Command::kValidate:
      return validate(line.validate);
    case app::Command::kSweep:
      return sweep(line.sweep);
    case app::Command::kGenerateRadial:
      return generate(line.radial);
    case app::Command::kDecouple:
      return decouple(line.decouple);
  }
  MG_ASSERT(false);
  return kInvalid;
}

int reportInputError(const InputError& e) {
  const auto& problems = e.problems();
  for (std::size_t k = 0; k < problems.size() && k < kMaxProblemsShown; ++k)
    std::fprintf(stderr, "%s\n", problems[k].c_str());
  if (problems.size() > kMaxProblemsShown)
    std::fprintf(stderr, "microgrid: %zu problems found; the first %zu are shown\n",
                 problems.size(), kMaxProblemsShown);
  else if (problems.size() > 1)
    std::fprintf(stderr, "microgrid: %zu problems found\n", problems.size());
  return kInvalid;
}

}  // namespace

int main(int argc, char** argv) {
  // A closed stdout (`microgrid run | head`) must not kill a good run with SIGPIPE: writes to it
  // fail instead, and are not the run's outputs.
  std::signal(SIGPIPE, SIG_IGN);
  try {
    return dispatch(app::parseCommandLine(argc, argv));
  } catch (const InputError& e) {
    return reportInputError(e);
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
