// Building and running a simulation from a validated case.
//
// Build (Simulation's constructor): the network (buses, lines, loads, sources, breakers,
// faults, the inverter bank), the events scheduled on it, the solver (one factorisation), and
// every probe resolved to a typed pointer into the model, so an unknown signal is an
// InputError here, never at run time. Metrics record, at every step but only inside their
// windows, exactly the signals they need (cases/metrics.h), which bounds the memory.
//
// Run: steps to t_end, writing waveforms.csv (decimated) as it goes, with progress on stderr
// for runs longer than about 2 s; then metrics, summary.json, the COMTRADE record and the
// plots. A run that fails (a numerical error, a write error) keeps every output written so far:
// the CSV is flushed and summary.json says status "failed" with the error, or "diverged" with a
// diagnosis (time, element, quantity, value) when a state left its plausible range: a node
// voltage (network/solver.h) or, checked every kStateCheckSteps steps, an inverter's filter
// current or dc-link voltage, each NaN, Inf or beyond solver.voltage_limit_pu times its nominal
// (rated peak current; nominal dc-link voltage). An interrupted run (RunOptions::interrupt)
// stops after the current step and writes everything the same way with "interrupted".
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <exception>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "cases/case_loader.h"
#include "cases/json.h"
#include "core/recorder.h"

namespace mg::cases {

struct Model;     // cases/model.h
struct RunState;  // cases/run.cpp: a run between start() and finish()

struct NetworkSummary {
  // Elements per kind of the case (cases/kinds.h), in registry order: {"bus", "buses", 3}, ...
  struct Count {
    std::string one, many;
    int n = 0;
  };
  std::vector<Count> counts;
  int count(const std::string& many) const;  // of the kind whose list is `many`; 0 if none
  int elements = 0;  // primitive network elements (a line with shunt capacitance is three)
  int nodes = 0;     // unknowns of the nodal matrix
  int nonzeros = 0;  // of the nodal matrix
  std::int64_t steps = 0;
  int channels = 0;  // waveforms.csv columns after t_s
  struct InverterInfo {
    std::string name, controller, fidelity;
    double v_dc_V = 0.0;               // dc-link voltage at t = 0
    double vdc_min_precision_V = 0.0;  // predicted minimum for the precision region
  };
  std::vector<InverterInfo> inverter_info;
};

struct RunOptions {
  std::string out_dir;  // "" writes nothing (tests, sweeps that only want the summary)
  bool quiet = false;   // no progress on stderr
  bool plot = false;    // PNG plots (also outputs.plot in the case)
  bool force = false;   // replace a non-empty out_dir of a previous run (cases/outputs.h)
  // Polled at least every 256 steps (the run's stops): when it holds a signal number (SIGINT,
  // SIGTERM) the run stops after that step, keeps its outputs, and summary.json says "status":
  // "interrupted". May be null.
  const std::atomic<int>* interrupt = nullptr;
  // A snapshot file (cases/snapshot.h) to start from, at its time, instead of t = 0 ("" none).
  // InputError (before any output) if it is unreadable, corrupt or of another topology.
  std::string from_snapshot{};
  // Also keep every recorded row in memory (Simulation::recorder), for callers that read the
  // waveforms without a file (the Python module).
  bool keep_in_memory = false;
};

// NOLINT below: clang-tidy 14 reports the implicit noexcept move of this struct's nlohmann::json
// member as throwing (a false positive of its look into basic_json's move constructor).
struct RunResult {  // NOLINT(bugprone-exception-escape)
  // 0 ok, 1 the run failed or diverged or an output could not be written (disk full), 128 + the
  // signal number if interrupted (130 SIGINT, 143 SIGTERM, 129 SIGHUP). An InputError during
  // build or from the output folder rule is thrown before anything runs.
  int exit_code = 0;
  std::string error;    // why it failed
  Json summary;         // what summary.json holds
  std::string out_dir;  // where the outputs are: DIR, or DIR.tmp-<pid> if they could not be moved
  bool in_work_dir = false;  // they could not be moved to DIR
};

// The outer-loop signals P, Q, f, theta of every inverter with an outer loop, sampled at
// t_k = k period_s (k = 0, 1, ...; the value after the step that ends at t_k), for comparing
// runs at different dt (cases/decouple.h).
struct OuterTrace {
  enum Signal { kP, kQ, kF, kTheta, kCount };  // [W], [var], [Hz], [rad]
  double period_s = 0.0;
  std::vector<std::string> inverters;  // names, in case order
  std::vector<double> s_rated_VA;      // each one's outer_loop.s_rated_VA
  std::vector<double> t_s;
  std::vector<std::array<std::vector<double>, kCount>> values;  // [inverter][signal][k]
};

class Simulation {
 public:
  // Throws InputError if the case cannot be built (it was validated, so this is rare: e.g. the
  // metric windows would need more memory than allowed).
  explicit Simulation(const LoadedCase& loaded);
  ~Simulation();
  Simulation(const Simulation&) = delete;
  Simulation& operator=(const Simulation&) = delete;

  NetworkSummary summary() const;
  // Whether the metric windows' samples are taken inside the solver's fused phases, each signal
  // by the thread whose chunk writes it (net::PhaseSampler; false: at stops of the run, when the
  // solver cannot tell which chunk writes some signal). The same bits either way.
  bool windowsSampledInPhase() const;
  // After start(): the same for the recorder's rows (waveforms.csv and the in-memory samples).
  bool rowsRecordedInPhase() const;
  // The solver's fused phases so far (net::Solver::fusedSteps): the steps that took one
  // synchronisation, the others took two (a stop of the run, an event, the last step).
  std::int64_t fusedSteps() const;
  // Before run(): the summary.json this case will write, every window reported, its metrics
  // computed from no samples (nulls): the keys and lists that a sweep's metric paths are checked
  // against before any case runs. It is runSummary's own output, so it cannot drift from what a
  // run writes; only "comtrade" and "plots", added by the writers after the run, are not in it.
  Json summaryShape() const;
  // Runs to t_end once. Writes the outputs into options.out_dir (created if needed). The same as
  // start(options), advance(last step), finish().
  RunResult run(const RunOptions& options);

  // The run in parts, for a caller that acts between steps (the Python step API): start once,
  // then advance and apply any number of times, then finish once. The result is bit for bit the
  // one run() gives, whatever the steps advanced to (the solver continues from a step boundary:
  // network/solver.h runSteps), plus the events applied.
  // start: InputError before anything runs if the output folder is refused (outputs.h) or a
  // snapshot cannot be restored; a failure to write the first outputs ends the stepping (finish
  // reports it).
  void start(const RunOptions& options);
  // Steps until step() == min(step, lastStep()), the run fails or diverges, or
  // options.interrupt holds a signal. False once the stepping has ended (any of those, or the
  // last step reached): later calls do nothing.
  bool advance(std::int64_t step);
  // Between steps: `e` acts now, as an event of the case at this step would (before this step's
  // controllers sample, network/solver.h); its t_s must be unset or this step's time. InputError
  // naming the event and the field (nothing acts) if it is not valid for this case, or once the
  // stepping has ended. summary.json lists the events applied ("applied_events": t_s and the
  // event as text).
  void apply(const Event& e);
  // The outputs (summary.json, COMTRADE, plots) and the folder committed, as run() ends. A run
  // finished before its last step without a failure or a signal is "interrupted" (exit code 1,
  // "finished at t = ... before solver.t_end_s").
  RunResult finish();
  bool stepping() const;          // after start(): the stepping can go on
  std::int64_t step() const;      // steps taken (the clock: t = step dt)
  std::int64_t lastStep() const;  // the step of solver.t_end_s
  double dt_s() const;
  double t_s() const;
  // The channels of the probes (case.proto Case.probes syntax, or the shorthands), resolved
  // against this model; their sources may be read between steps. InputError naming the probe.
  std::vector<std::pair<std::string, const double*>> channels(const std::string& probe) const;
  // The recorded rows: during a run those so far, after finish() all of them (in memory only
  // with RunOptions::keep_in_memory; else just the column names). Null before start().
  const Recorder* recorder() const;
  // Before run(): record an OuterTrace every period_s (a whole multiple of dt_s).
  void traceOuterLoops(double period_s);
  const OuterTrace& outerTrace() const;
  // After run(): the trace, moved out (outerTrace() is empty afterwards).
  OuterTrace takeOuterTrace();

 private:
  void stepFailed(const std::exception& e);
  std::unique_ptr<Model> model_;
  std::unique_ptr<RunState> run_;
  std::unique_ptr<Recorder> recorded_;  // the run's recorder after finish()
};

// Loads, builds and runs: what `microgrid run` does. Throws InputError for invalid input.
RunResult runCase(const LoadedCase& loaded, const RunOptions& options);

}  // namespace mg::cases
