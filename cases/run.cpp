// The run loop (build.h): steps to t_end or an interrupt, sampling the recorder, the metric
// windows and the divergence guard; then the outputs in order (summary.json from
// cases/summary.cpp, the COMTRADE record and the plots from cases/records.cpp) and the output
// folder committed (cases/outputs.h), whatever happened before.
#include <unistd.h>

#include <chrono>
#include <climits>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <new>
#include <string>
#include <vector>

#include "cases/build.h"
#include "cases/model.h"
#include "cases/outputs.h"
#include "cases/records.h"
#include "cases/snapshot.h"
#include "cases/summary.h"
#include "core/error.h"
#include "core/format.h"
#include "core/recorder.h"

namespace mg::cases {

namespace fs = std::filesystem;

namespace {

// The longest path of a plot inside an output folder: "plots/<element>_<quantity>.png" with
// names of at most 64 characters, and the files beside it.
constexpr std::size_t kLongestPlotPath = 160;
// Inverter states are checked against the divergence guard every this many steps (build.h).
constexpr std::int64_t kStateCheckSteps = 16;
constexpr std::int64_t kPollSteps = 256;  // the interrupt poll's stops (the progress line's: 1024)

// Progress on stderr: simulated time, percent, real-time factor, ETA. Silent for runs that end
// within about 2 s of wall time.
class Progress {
 public:
  Progress(bool enabled, double t_end_s)
      : enabled_(enabled),
        t_end_(t_end_s),
        tty_(isatty(fileno(stderr)) != 0),
        start_(std::chrono::steady_clock::now()) {}
  double elapsed() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }
  void update(double t_s) {
    if (!enabled_) return;
    const double wall = elapsed();
    if (wall < 1.0 || t_s <= 0) return;
    const double eta = wall * (t_end_ - t_s) / t_s;
    if (!shown_ && wall + eta < 2.0) return;
    if (shown_ && wall - last_ < (tty_ ? 0.5 : 5.0)) return;
    last_ = wall;
    shown_ = true;
    char eta_text[32];
    const long e = std::lround(eta);
    if (e >= 3600)
      std::snprintf(eta_text, sizeof eta_text, "%ld:%02ld:%02ld", e / 3600, e / 60 % 60, e % 60);
    else if (e >= 60)
      std::snprintf(eta_text, sizeof eta_text, "%ld:%02ld", e / 60, e % 60);
    else
      std::snprintf(eta_text, sizeof eta_text, "%ld s", e);
    std::fprintf(stderr, "%st = %.4f s of %g s (%.1f%%), %.3gx real time, ETA %s%s",
                 tty_ ? "\r" : "", t_s, t_end_, 100.0 * t_s / t_end_, t_s / wall, eta_text,
                 tty_ ? "   " : "\n");
    std::fflush(stderr);
  }
  void finish() {
    if (enabled_ && shown_ && tty_) std::fputc('\n', stderr);
  }

 private:
  bool enabled_;
  double t_end_;
  bool tty_;
  std::chrono::steady_clock::time_point start_;
  bool shown_ = false;
  double last_ = 0.0;
};

// Every path a run writes must fit PATH_MAX, or it would fail after the run: the working folder
// (DIR.tmp-<pid>) and the longest name inside it (COMTRADE, plots). InputError before anything.
void checkOutputPathLengths(const Case& spec, const std::string& out_dir) {
  const std::size_t inside = std::max<std::size_t>(
      spec.has_comtrade() ? spec.comtrade().path().size() + 8 : 0, kLongestPlotPath);
  const std::size_t longest = resolvedOutputDir(out_dir).size() + 16 + 1 + inside;
  if (longest >= PATH_MAX)
    throw InputError("--out '" + out_dir + "': the outputs' paths would be up to " +
                     std::to_string(longest) + " bytes long, more than the system's " +
                     std::to_string(PATH_MAX - 1) +
                     ": choose a shorter --out (or a shorter comtrade.path)");
}

// `text` naming the folder the outputs will be in instead of their working folder `work`.
std::string inFinalFolder(std::string text, const std::string& work) {
  if (work.empty()) return text;
  const std::string target = work.substr(0, work.rfind(".tmp-"));
  for (std::size_t p = 0; (p = text.find(work, p)) != std::string::npos; p += target.size())
    text.replace(p, work.size(), target);
  return text;
}

// Outputs go to DIR.tmp-<pid>, renamed to DIR however the run ends (cases/outputs.h).
struct OutputCommit {
  std::string work, dir;
  bool force = false, done = false;
  ~OutputCommit() {
    if (done || work.empty()) return;
    try {
      commitOutputDir(work, dir, force);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "microgrid: %s\n", e.what());
    }
  }
};

// How the stepping ended: "ok", "failed", "diverged" (with its diagnosis) or "interrupted".
struct Ending {
  std::string status = "ok";
  Json divergence;
};

std::string signalText(int sig) {
  return sig == SIGINT    ? "SIGINT"
         : sig == SIGTERM ? "SIGTERM"
         : sig == SIGHUP  ? "SIGHUP"
                          : "a signal";
}

// summary.json reserved first and case.pbtxt beside it; false (the result says why) when they
// cannot be written, and then nothing runs.
bool startOutputs(const Model& m, const fs::path& dir, RunResult& result, Ending& end) {
  try {
    reserveSummary((dir / "summary.json").string(), m.spec.metadata().name());
    writeTextFile((dir / "case.pbtxt").string(), printCase(m.spec, m.overrides, m.origin));
    return true;
  } catch (const OutputError& e) {
    end.status = "failed";
    result.exit_code = 1;
    result.error = e.what();
    return false;
  }
}

// The failure `e` that ended the stepping, as the result's error and the ending's status.
void recordFailure(const Model& m, const std::exception& e, RunResult& result, Ending& end) {
  end.status = "failed";
  result.exit_code = 1;
  result.error = e.what();
  if (const auto* singular = dynamic_cast<const net::SingularMatrixError*>(&e))
    result.error += " (at " + m.nodeLabel(singular->column()) + ")";
  if (const auto* bad = dynamic_cast<const std::bad_alloc*>(&e))
    result.error = std::string("out of memory during the run (") + bad->what() +
                   "): fewer inverters, a shorter window or fewer probes need less";
  if (const auto* d = dynamic_cast<const DivergenceError*>(&e)) {
    end.status = "diverged";
    end.divergence = Json::object();
    end.divergence["t_s"] = significant(d->t_s(), kPeopleDigits);
    end.divergence["where"] = d->where();
    end.divergence["quantity"] = d->quantity();
    end.divergence["value"] = numberOrNull(d->value());
  }
}

// The first multiple of `every` at or after n.
std::int64_t nextMultiple(std::int64_t n, std::int64_t every) {
  return (n + every - 1) / every * every;
}

// The recorder's channels split by the chunk of the solver's fused phase that writes each
// (Solver::chunkWriting), as the windows' signals are (Model::planWindows), the node voltages
// dealt round robin (Model::rows_in_phase; false, and the rows taken at stops, where the solver
// cannot tell for one).
bool splitRecorder(const Model& m, Recorder& recorder) {
  const int parts = m.solver->threads();
  std::vector<int> owner;
  owner.reserve(m.channels.size());
  int any = 0;
  for (const Channel& c : m.channels) {
    const int o = parts > 1 ? m.solver->chunkWriting(c.source, parts) : 0;
    if (o == net::Element::kUnknownChunk) return false;
    owner.push_back(o >= 0 ? o : any++ % parts);
  }
  recorder.setOwners(owner, parts);
  return true;
}

// The run loop's work between steps (Solver::runSteps): the recorder, the metric windows, the
// trace and the COMTRADE record, the state checks, the snapshot, the progress line and the
// interrupt poll, at the steps where any of them acts (Model::sample and Recorder::sample do
// nothing at the others), so that the steps between run fused.
class RunHook : public net::StepHook {
 public:
  RunHook(Model& m, const RunOptions& options, Recorder& recorder, const std::string& snapshot_path,
          Progress& progress)
      : m_(m),
        options_(options),
        recorder_(recorder),
        snapshot_(snapshot_path),
        progress_(progress),
        samples_(m, recorder) {}

  // The samples between stops: the state checks (checks(), split by splitChecks), the
  // recorder's rows (Model::rows_in_phase) and the windows' samples (Model::windows_in_phase;
  // their first and last steps stay stops, for the bank's counters, snapshotCounters).
  class PhaseSamples : public net::PhaseSampler {
   public:
    PhaseSamples(Model& m, Recorder& recorder)
        : m_(m), recorder_(recorder), rows_(m.rows_in_phase), checks_(splitChecks()) {}
    bool rows() const { return rows_; }
    bool checks() const { return checks_; }
    bool any() const { return checks_ || rows_ || m_.windows_in_phase; }
    bool due(std::int64_t m) const override {
      if (checks_ && m % kStateCheckSteps == 0) return true;
      if (rows_ && recorder_.due(m)) return true;
      if (m_.windows_in_phase)
        for (const auto& w : m_.windows)
          if (w.tap.sampledAt(m)) return true;
      return false;
    }
    // The rows', checks' and windows' parts are all set for the solver's threads.
    bool splits(int chunks) const override { return chunks == 1 || chunks == m_.solver->threads(); }
    void samplePart(std::int64_t m, int part, int parts) override {
      if (checks_ && m % kStateCheckSteps == 0) checkPart(part, parts);
      if (rows_) recorder_.samplePart(m, part, parts);
      if (m_.windows_in_phase)
        for (auto& w : m_.windows) w.tap.samplePart(m, part, parts);
    }
    // A state out of bounds throws first, as at a stop (checkStates before the samples): the
    // row and the windows' sample of that step are not taken. The solver's clock is at m here
    // (net::PhaseSampler): this exception, or the recorder's OutputError, reaches the caller as
    // one from a stop at m did.
    void endSample(std::int64_t m) override {
      const double t = m_.solver->t_s();
      if (checks_ && m % kStateCheckSteps == 0) throwFound(t);
      if (rows_) recorder_.endSample(m, t);
      if (m_.windows_in_phase)
        for (auto& w : m_.windows) w.tap.endSample(m);
    }

   private:
    // Inverter i's checks to the chunk that writes its filter current and dc link (the bank's
    // lanes: Solver::chunkWriting), for the solver's threads; false, and the checks at stops,
    // where the solver cannot tell or the four signals are not one chunk's.
    bool splitChecks() {
      const int parts = m_.solver->threads();
      part_inverters_.assign(static_cast<std::size_t>(parts), {});
      found_.assign(static_cast<std::size_t>(parts), {});
      for (int i = 0; i < inverters(); ++i) {
        const Model::StateNominal& n = m_.state_nominals[static_cast<std::size_t>(i)];
        int owner = parts > 1 ? m_.solver->chunkWriting(n.vdc, parts) : 0;
        for (const double* p : n.i_f)
          if (parts > 1 && m_.solver->chunkWriting(p, parts) != owner) return false;
        if (owner == net::Element::kUnknownChunk) return false;
        if (owner < 0) owner = i % parts;  // nothing writes them inside the phase
        part_inverters_[static_cast<std::size_t>(owner)].push_back(i);
      }
      return true;
    }
    int inverters() const { return m_.bank != nullptr ? m_.bank->size() : 0; }
    // Part p's first inverter (in order) with a state out of bounds, for throwFound.
    void checkPart(int part, int parts) {
      if (parts == 1) {
        for (int i = 0; i < inverters(); ++i)
          if (record(0, i)) return;
        return;
      }
      for (const int i : part_inverters_[static_cast<std::size_t>(part)])
        if (record(part, i)) return;
    }
    bool record(int part, int i) {
      const int which = m_.badState(i);
      if (which < 0) return false;
      found_[static_cast<std::size_t>(part)] = {i, which, m_.stateValue(i, which)};
      return true;
    }
    // The lowest inverter found by any part: the one checkStates would name.
    void throwFound(double t) {
      Found first;
      for (Found& f : found_) {
        if (f.inverter >= 0 && (first.inverter < 0 || f.inverter < first.inverter)) first = f;
        f = {};
      }
      if (first.inverter >= 0) m_.throwBadState(t, first.inverter, first.which, first.value);
    }

    struct Found {
      int inverter = -1, which = -1;
      double value = 0.0;
    };
    Model& m_;
    Recorder& recorder_;
    const bool rows_;
    std::vector<std::vector<int>> part_inverters_;  // [part] ascending
    std::vector<Found> found_;                      // [part], written by the part's thread
    const bool checks_;
  };
  net::PhaseSampler* sampler() override { return samples_.any() ? &samples_ : nullptr; }

  std::int64_t nextStop(std::int64_t n) override {
    // Every kPollSteps a stop for the interrupt poll, whatever is sampled in phase.
    std::int64_t s = std::min(nextMultiple(n, kPollSteps), std::max(n, m_.last_step));
    if (!samples_.checks()) s = std::min(s, nextMultiple(n, kStateCheckSteps));
    if (!samples_.rows()) s = std::min(s, nextMultiple(n, recorder_.decimation()));
    if (m_.trace_every > 0) s = std::min(s, nextMultiple(n, m_.trace_every));
    for (const auto& w : m_.windows) {
      if (n > w.tap.n1) continue;
      if (!m_.windows_in_phase || n <= w.tap.n0)
        s = std::min(s, std::max(n, w.tap.n0));
      else
        s = std::min(s, w.tap.n1);
    }
    if (!m_.ct_channels.empty() && n <= m_.ct_last) {
      const std::int64_t from = std::max(n, m_.ct_first);
      s = std::min(s, m_.ct_first + nextMultiple(from - m_.ct_first, m_.ct_every));
    }
    if (m_.snapshot_step >= n) s = std::min(s, m_.snapshot_step);
    return s;
  }

  bool at(std::int64_t n) override {
    const double t = m_.solver->t_s();
    if (n % kStateCheckSteps == 0 || n == m_.last_step) m_.checkStates(t);
    recorder_.sample(n, t);
    m_.sample(n);
    if (n == m_.snapshot_step && !snapshot_.empty()) {
      writeSnapshot(m_, snapshot_);
      m_.snapshot_written = true;
    }
    if ((n & 1023) == 0) progress_.update(t);
    return !interrupted(options_);
  }

  static bool interrupted(const RunOptions& o) {
    return o.interrupt && o.interrupt->load(std::memory_order_relaxed) != 0;
  }

 private:
  Model& m_;
  const RunOptions& options_;
  Recorder& recorder_;
  const std::string& snapshot_;
  Progress& progress_;
  PhaseSamples samples_;
};

// The final summary.json in place of the reserved one, then the folder moved to DIR. Never "ok"
// inside the working folder: its summary says why the outputs are there.
void finishOutputs(OutputCommit& commit, Json& s, RunResult& result, const std::string& status,
                   const std::function<void(const std::string&)>& fail) {
  const std::string summary_path = (fs::path(commit.work) / "summary.json").string();
  try {
    const std::string note = replaceReservedFile(
        summary_path, jsonText(s),
        shortSummary(s, result.error.empty() ? "summary.json: the disk is full" : result.error));
    if (!note.empty()) {  // written in place: again, saying so
      fail("summary.json: " + note);
      replaceReservedFile(summary_path, jsonText(s), shortSummary(s, result.error));
    }
  } catch (const std::exception& e) {
    fail(e.what());
  }
  commit.done = true;
  try {
    result.out_dir = commitOutputDir(commit.work, commit.dir, commit.force);
  } catch (const std::exception& e) {
    // This message names the working folder as it is.
    result.in_work_dir = true;
    if (result.exit_code == 0) result.exit_code = 1;
    result.error += (result.error.empty() ? "" : "; ") + std::string(e.what());
    if (status == "ok") s["status"] = "failed";
    s["error"] = result.error;
    try {
      replaceReservedFile(summary_path, jsonText(s), shortSummary(s, result.error));
    } catch (const std::exception&) {
    }
  }
}

// Restores the snapshot `path` into the model before its first step; the metric windows that
// begin before its time are left out (their samples are the first run's).
void continueFrom(Model& m, const std::string& path) {
  m.start_step = restoreSnapshot(m, path);
  m.continued_from = path;
  // Such a window is moved past the end of the run: it samples nothing and, never reached, is
  // not reported (the kinds' metrics report the windows with n1 <= the step reached).
  for (WindowPlan& w : m.windows)
    if (w.tap.n0 < m.start_step) w.tap.n0 = w.tap.n1 = INT64_MAX;
  if (m.snapshot_step >= 0 && m.snapshot_step <= m.start_step)
    throw InputError("outputs.snapshot_at_s = " + formatNumber(m.spec.outputs().snapshot_at_s()) +
                     " s is not after the time of --from-snapshot '" + path +
                     "', t = " + forPeople(m.solver->t_s()) + " s");
}

// summary.json's account of the snapshots: the one the run continued and the one it wrote.
void snapshotSummary(const Model& m, bool written, Json& s) {
  if (!m.continued_from.empty()) {
    Json c = Json::object();
    c["file"] = m.continued_from;
    c["t_s"] = m.dt * static_cast<double>(m.start_step);
    s["continued_from"] = std::move(c);
  }
  if (written) {
    Json w = Json::object();
    w["file"] = kSnapshotFile;
    w["t_s"] = m.dt * static_cast<double>(m.snapshot_step);
    s["snapshot"] = std::move(w);
  }
}

}  // namespace

// The bank's counters at a window's first step (at_t0) and their change at its last (at_t1).
void Model::snapshotCounters(WindowPlan::InverterTap& t, bool at_t0, bool at_t1) const {
  auto mark = [&](std::int64_t c, std::int64_t& start, std::int64_t& delta) {
    if (at_t0) start = c;
    if (at_t1) delta = c - start;
  };
  for (int k = 0; k < 3; ++k) {
    mark(bank->transitions(t.inv, k), t.transitions_at_t0[k], t.transitions[k]);
    mark(bank->limiterTransitions(t.inv, k), t.limiter_at_t0[k], t.limiter[k]);
    mark(bank->samplesOutsideRegion(t.inv, k), t.outside_at_t0[k], t.outside[k]);
  }
  mark(bank->limitedSteps(t.inv), t.limited_at_t0, t.limited);
  mark(bank->samplesTaken(t.inv), t.samples_at_t0, t.samples);
}

void Model::sample(std::int64_t n) {
  if (trace_every > 0 && n % trace_every == 0) {
    trace.t_s.push_back(static_cast<double>(n) * dt);
    for (std::size_t i = 0; i < trace.values.size(); ++i) {
      const int unit = trace_units[i];
      static constexpr sync::OuterSignal kFrom[] = {sync::OuterSignal::kP, sync::OuterSignal::kQ,
                                                    sync::OuterSignal::kF,
                                                    sync::OuterSignal::kTheta};
      for (int s = 0; s < OuterTrace::kCount; ++s)
        trace.values[i][s].push_back(*outer->signal(unit, kFrom[s]));
    }
  }
  sampleWindows(n);
  for (auto& w : windows) {
    if (n == w.tap.n0 || n == w.tap.n1) {
      for (auto& t : w.inverters) snapshotCounters(t, n == w.tap.n0, n == w.tap.n1);
    }
  }
  if (!ct_channels.empty() && n >= ct_first && n <= ct_last && (n - ct_first) % ct_every == 0) {
    if (ct_start < 0) ct_start = n;
    ct_times.push_back(static_cast<double>(n - ct_start) * dt);
    for (std::size_t i = 0; i < ct_channels.size(); ++i)
      ct_values[i].push_back(*ct_channels[i].source);
    for (std::size_t i = 0; i < ct_switches.size(); ++i)
      ct_status[i].push_back(ct_switches[i].second->poles.front()->closed() ? 1 : 0);
  }
}

// The windows' samples of step n, split over the solver's threads while its steps run on more
// than one and the windows sample enough signals for a fork-join to pay (each thread its share
// of every window's signals: the same bits for any thread count, Tap::samplePart).
void Model::sampleWindows(std::int64_t n) {
  std::size_t signals = 0;
  for (const auto& w : windows)
    if (w.tap.sampledAt(n)) signals += w.tap.signals();
  if (signals == 0) return;
  net::Executor* ex = signals >= kParallelWindowSignals ? solver->parallelExecutor() : nullptr;
  if (ex != nullptr) {
    const int parts = ex->threads();
    ex->parallelFor(parts, [&](int b, int e) {
      for (int part = b; part < e; ++part)
        for (auto& w : windows) w.tap.samplePart(n, part, parts);
    });
  } else {
    for (auto& w : windows) w.tap.samplePart(n, 0, 1);
  }
  for (auto& w : windows) w.tap.endSample(n);
}

// The inverter half of the divergence guard (build.h): NaN, Inf, or beyond voltage_limit_pu
// times the nominal. Read-only, between steps, so the engine stays free of it.
void Model::checkStates(double t_s) const {
  if (!bank) return;
  for (int i = 0; i < bank->size(); ++i)
    if (const int which = badState(i); which >= 0)
      throwBadState(t_s, i, which, stateValue(i, which));
}

int Model::badState(int i) const {
  const double multiple = spec.solver().voltage_limit_pu();
  const StateNominal& nominal = state_nominals[static_cast<std::size_t>(i)];
  auto bad = [&](double v, double nominal_value) {
    return !std::isfinite(v) || (nominal_value > 0 && std::abs(v) > multiple * nominal_value);
  };
  for (int k = 0; k < 3; ++k)
    if (bad(*nominal.i_f[k], nominal.i_A)) return k;
  return bad(*nominal.vdc, nominal.vdc_V) ? 3 : -1;
}

double Model::stateValue(int i, int which) const {
  const StateNominal& nominal = state_nominals[static_cast<std::size_t>(i)];
  return which < 3 ? *nominal.i_f[static_cast<std::size_t>(which)] : *nominal.vdc;
}

void Model::throwBadState(double t_s, int i, int which, double value) const {
  const double multiple = spec.solver().voltage_limit_pu();
  const StateNominal& nominal = state_nominals[static_cast<std::size_t>(i)];
  const std::string where = "inverter '" + bank->params(i).name + "'";
  if (which < 3)
    throw DivergenceError(t_s, where,
                          std::string("filter current i_f,") + "abc"[which] + " [A] (limit " +
                              formatNumber(multiple * nominal.i_A) + ")",
                          value);
  throw DivergenceError(
      t_s, where, "dc-link voltage v_dc [V] (limit " + formatNumber(multiple * nominal.vdc_V) + ")",
      value);
}

// A run between Simulation::start and Simulation::finish: its output folder, the recorder, the
// hook and how the stepping ended so far.
struct RunState {
  explicit RunState(const RunOptions& o, double t_end_s)
      : options(o), progress(!o.quiet, t_end_s) {}
  RunOptions options;
  OutputCommit commit;
  RunResult result;
  Ending end;
  Progress progress;
  Recorder recorder;
  std::string snapshot_path;
  std::unique_ptr<RunHook> hook;
  bool write = false, plot = false;
  bool stepping = false;  // the stepping may go on (not failed, interrupted or at the end)
};

namespace {

// The rows a run keeps in memory (RunOptions::keep_in_memory): the steps from its start to its
// end that are multiples of record_every.
std::int64_t memoryRows(const Model& m) {
  const std::int64_t every = m.spec.solver().record_every();
  return m.last_step / every - (m.start_step + every - 1) / every + 1;
}

// InputError if they would need more memory than the metric windows may have.
void checkMemoryRows(const Model& m) {
  const std::int64_t rows = memoryRows(m);
  const double bytes = static_cast<double>(rows) * 8.0 * static_cast<double>(m.channels.size() + 1);
  if (bytes > kMaxMetricBytes)
    throw InputError("the recorded waveforms would need " + forPeople(bytes / 1e9) +
                     " GB in memory (" + std::to_string(rows) + " rows of " +
                     std::to_string(m.channels.size()) +
                     " channels): record fewer probes or raise solver.record_every");
}

// summary.json's "applied_events": when each acted and what it was.
Json appliedEventsJson(const Model& m) {
  Json applied = Json::array();
  for (const Event& e : m.applied_events) {
    Json a = Json::object();
    a["t_s"] = e.t_s();
    Event text = e;
    text.clear_t_s();
    a["event"] = eventText(text);
    applied.push_back(std::move(a));
  }
  return applied;
}

}  // namespace

// Here, where RunState is complete (the members' destructors need it).
Simulation::Simulation(const LoadedCase& loaded) : model_(std::make_unique<Model>()) {
  model_->build(loaded);
}

Simulation::~Simulation() = default;

bool Simulation::stepping() const { return run_ != nullptr && run_->stepping; }
std::int64_t Simulation::step() const { return model_->solver->clock().step; }
std::int64_t Simulation::lastStep() const { return model_->last_step; }
double Simulation::dt_s() const { return model_->dt; }
double Simulation::t_s() const { return model_->solver->t_s(); }

const Recorder* Simulation::recorder() const {
  if (run_) return &run_->recorder;
  return recorded_.get();
}

std::vector<std::pair<std::string, const double*>> Simulation::channels(
    const std::string& probe) const {
  const Model& m = *model_;
  google::protobuf::RepeatedPtrField<std::string> list;
  *list.Add() = probe;
  std::vector<std::string> problems;
  const std::vector<ProbeSpec> specs = parseProbes(m.spec, list, "probe", &problems);
  if (!problems.empty()) throw InputError(problems);
  std::vector<std::pair<std::string, const double*>> out;
  for (const Channel& c : m.resolve(specs)) out.emplace_back(c.column, c.source);
  return out;
}

void Simulation::start(const RunOptions& options) {
  Model& m = *model_;
  MG_ASSERT(!m.ran);  // a Simulation runs once: build another for another run
  m.ran = true;
  const auto& so = m.spec.solver();
  if (m.spec.outputs().snapshot_at_s() > 0)
    m.snapshot_step = m.solver->clock().stepsIn(m.spec.outputs().snapshot_at_s());
  if (!options.from_snapshot.empty()) continueFrom(m, options.from_snapshot);
  const bool write = !options.out_dir.empty();
  const bool plot = options.plot || m.spec.outputs().plot();
  const bool csv = write && m.spec.outputs().waveforms_csv();
  if (plot && write && !csv)
    throw InputError("--plot draws from waveforms.csv: set outputs { waveforms_csv: true }");
  if (write) checkOutputPathLengths(m.spec, options.out_dir);
  if (options.keep_in_memory) checkMemoryRows(m);
  auto r = std::make_unique<RunState>(options, so.t_end_s());
  r->write = write;
  r->plot = plot;
  if (write) {
    r->commit.work = beginOutputDir(options.out_dir, options.force);
    r->commit.dir = options.out_dir;
    r->commit.force = options.force;
  }
  const fs::path dir = r->commit.work;
  r->result.out_dir = r->commit.work;
  const bool can_run = !write || startOutputs(m, dir, r->result, r->end);
  r->snapshot_path = write ? (dir / kSnapshotFile).string() : "";
  run_ = std::move(r);
  RunState& s = *run_;
  try {
    if (!can_run) throw OutputError(s.result.error);
    for (const auto& c : m.channels) s.recorder.addChannel(c.column, c.source);
    s.recorder.setDecimation(so.record_every());
    if (options.keep_in_memory) s.recorder.keepInMemory(memoryRows(m));
    if (csv) s.recorder.openCsv((dir / "waveforms.csv").string());
    m.rows_in_phase = splitRecorder(m, s.recorder);
    s.recorder.sample(m.start_step, m.solver->t_s());
    m.sample(m.start_step);
    s.hook = std::make_unique<RunHook>(m, s.options, s.recorder, s.snapshot_path, s.progress);
    s.stepping = !RunHook::interrupted(s.options);
  } catch (const std::exception& e) {
    stepFailed(e);
  }
}

// The stepping ended by `e`: the failure recorded, and the CSV closed with what it has.
void Simulation::stepFailed(const std::exception& e) {
  RunState& s = *run_;
  s.stepping = false;
  recordFailure(*model_, e, s.result, s.end);
  try {
    s.recorder.close();
  } catch (const std::exception& e2) {
    if (s.result.error.find(e2.what()) == std::string::npos)  // not the same failure again
      s.result.error += std::string("; and waveforms.csv: ") + e2.what();
  }
}

bool Simulation::advance(std::int64_t step) {
  MG_ASSERT(run_ != nullptr);  // after start()
  RunState& s = *run_;
  Model& m = *model_;
  if (!s.stepping) return false;
  const std::int64_t target = std::min(step, m.last_step);
  try {
    if (target > m.solver->clock().step) m.solver->runSteps(target, s.hook.get());
  } catch (const std::exception& e) {
    stepFailed(e);
    return false;
  }
  const std::int64_t reached = m.solver->clock().step;
  if (reached < target || RunHook::interrupted(s.options) || reached == m.last_step)
    s.stepping = false;
  return s.stepping;
}

void Simulation::apply(const Event& e) {
  Model& m = *model_;
  if (!m.ran) throw InputError("apply: the run has not started: no event can act on it yet");
  if (!run_ || !run_->stepping)
    throw InputError("apply: the run has ended (at t = " + forPeople(m.solver->t_s()) +
                     " s): no event can act on it");
  const double t = m.solver->t_s();
  applyEvent(m, e, t);  // InputError before it acts if the event is not valid for this case
  // Its time as a case would write it (0.2, not the clock's 0.19999999999999998), so a window
  // that ends where it acts is told apart as for the case's own events (steadyWindow).
  char text[32];
  std::snprintf(text, sizeof text, "%.12g", t);
  m.applied_events.push_back(e);
  m.applied_events.back().set_t_s(std::strtod(text, nullptr));
}

RunResult Simulation::finish() {
  MG_ASSERT(run_ != nullptr);  // after start()
  Model& m = *model_;
  RunState& st = *run_;
  RunResult& result = st.result;
  const RunOptions& options = st.options;
  const auto& so = m.spec.solver();
  if (st.end.status == "ok") {
    try {
      st.recorder.close();
    } catch (const std::exception& e) {
      stepFailed(e);
    }
  }
  if (st.end.status == "ok" && m.solver->clock().step < m.last_step) {
    const int sig = options.interrupt ? options.interrupt->load() : 0;
    st.end.status = "interrupted";
    if (sig != 0) {
      result.exit_code = 128 + sig;
      result.error =
          "interrupted by " + signalText(sig) + " at t = " + forPeople(m.solver->t_s()) + " s";
    } else {
      result.exit_code = 1;
      result.error = "finished at t = " + forPeople(m.solver->t_s()) +
                     " s, before solver.t_end_s = " + forPeople(so.t_end_s()) + " s";
    }
  }
  st.stepping = false;
  st.progress.finish();
  const double wall = st.progress.elapsed();
  OutputCommit& commit = st.commit;
  const fs::path dir = commit.work;
  // waveforms.csv rows: the steps in [start, reached] that are multiples of record_every.
  const std::int64_t every = so.record_every();
  const std::int64_t rows = m.solver->clock().step / every - (m.start_step + every - 1) / every + 1;

  // Messages name the folder the outputs will be in, not the working folder (if moving them
  // fails, that failure says where they are).
  result.error = inFinalFolder(result.error, commit.work);
  bool metrics_ok = true;
  Json s = runSummary(m, st.end.status, result.error, st.end.divergence, wall, &metrics_ok);
  if (!metrics_ok) result.exit_code = 1;
  snapshotSummary(m, m.snapshot_written, s);
  if (!m.applied_events.empty()) s["applied_events"] = appliedEventsJson(m);
  // A later failure keeps "diverged" or "interrupted", which say more, and their exit code.
  auto fail = [&](const std::string& what) {
    if (result.exit_code == 0) result.exit_code = 1;
    result.error += (result.error.empty() ? "" : "; ") + inFinalFolder(what, commit.work);
    if (st.end.status == "ok") s["status"] = "failed";
    s["error"] = result.error;
  };
  if (st.write && m.spec.has_comtrade()) {
    try {
      s["comtrade"] = writeComtradeRecord(m, dir);
    } catch (const std::exception& e) {
      fail(std::string("comtrade: ") + e.what());
    }
  }
  if (st.write && st.plot && !m.channels.empty()) {
    try {
      s["plots"] = writePlots(m, dir, rows);
    } catch (const std::exception& e) {
      fail(e.what());
    }
  }
  if (st.write) finishOutputs(commit, s, result, st.end.status, fail);
  result.summary = std::move(s);
  RunResult out = std::move(result);
  recorded_ = std::make_unique<Recorder>(std::move(st.recorder));
  run_.reset();
  return out;
}

RunResult Simulation::run(const RunOptions& options) {
  start(options);
  advance(model_->last_step);
  return finish();
}

Json Simulation::summaryShape() const {
  const Model& m = *model_;
  bool metrics_ok = true;
  Json s = runSummary(m, "ok", "", Json(), 0.0, &metrics_ok, kAllWindows);
  snapshotSummary(m, m.spec.outputs().snapshot_at_s() > 0, s);
  return s;
}

RunResult runCase(const LoadedCase& loaded, const RunOptions& options) {
  Simulation sim(loaded);
  return sim.run(options);
}

}  // namespace mg::cases
