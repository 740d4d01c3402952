// The fixed-step EMT loop. Per step, always in this order:
//   events due -> switches (topology change: restamp + klu_refactor) -> elements' beginStep
//   (controllers due now) -> rhs -> solve -> element updates
// So at an event instant t0 the controllers sampled in beginStep read the solution at t0, from
// before the event acted (the sample precedes the switching): at a load step they see the new
// current one sample later (cases/README.md, Events; pinned by an inverters test).
// After a topology change (and on the first step, energisation from zero) the step is taken as two
// backward-Euler half steps (critical damping adjustment), which removes the trapezoidal rule's
// undamped oscillation on discontinuities; L and C conductances are the same for both rules, so no
// extra factorisation is needed.
//
// Threads: the solver owns an Executor (executor.h) with SolverOptions::threads threads and
// hands it to the elements in every StepContext; the serial parts (events, switches, rhs
// scatter, solve, divergence guard) run on the calling thread. Elements split their per-item
// work in static chunks, so results are bit-identical for any thread count.
//
// Run loop (runSteps): the same steps, with the state between steps handed to a StepHook only at
// the steps it asks for (recording, metric windows, state checks, snapshots, progress). On the
// other steps, when no event is due at n + 1 and every element's beginStep may be fused
// (element.h), update(n) and beginStep(n + 1) run as ONE parallel phase, so such a step has one
// synchronisation; the switches of step n + 1 then advance after that phase (Switch::advance
// reads only the switch's own update and commands, and beginStep reads no topology). Results are
// bit-identical to step() by step() for any thread count and either executor backend.
//
// Small networks: a plain trapezoidal step (no topology change, no damping, no checked solve)
// may be taken by a fused kernel that a higher layer offered (small_step.h,
// SolverOptions::fused_small_network), with the same bits; the events, switches and clock stay
// here.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <vector>

#include "core/clock.h"
#include "network/network.h"

namespace mg::net {

struct SolverOptions {
  bool damp_discontinuities = true;      // critical damping adjustment after topology changes
  double residual_tol = 1e-9;            // relative residual bound checked after each factorisation
  double default_voltage_limit_V = 1e6;  // [V] divergence guard for nodes without their own limit
  int threads = 1;  // [-] >= 1: threads of the parallel element work (workers start on first use)
  // With threads > 1: time windows of kProbeSteps steps on all threads and on one, alternately
  // (after kWarmSteps, then every kReprobeSteps), and run on whichever was faster. On a machine
  // whose cores are far apart (or busy), handing data between threads every step can cost more
  // than the parallel work saves; results are bit-identical either way (elements split their
  // work in static chunks), only the wall time changes.
  bool adaptive_threads = true;
  // Executor backend (executor.h): the pool, or one persistent OpenMP region per runSteps.
  ExecutorBackend backend = ExecutorBackend::kPool;
  // Adaptive threads' clock [s] (tests inject a fake one; null: std::chrono::steady_clock).
  double (*probe_clock)(void* ctx) = nullptr;
  void* probe_clock_ctx = nullptr;
  // A network that a fused small-network step accepts (small_step.h; one inverter bank of a few
  // inverters and its loads, inverters/small_network.h) takes its plain trapezoidal steps in
  // that one kernel, with the same bits; false: always the general loop (the oracle).
  bool fused_small_network = true;
};

// Samples that runSteps takes inside its fused phases, so that the steps they sample need no stop
// of the hook (StepHook::sampler). At every step m with due(m) that is not one of the hook's
// stops, the state after update(m - 1) goes to samplePart(m, c, chunks) for every chunk c of the
// fused phase, each on chunk c's thread after its updates and before its beginSteps, then to
// endSample(m) once on the calling thread. Part c reads only what chunk c writes
// (Solver::chunkWriting) or what nothing writes in the phase; splits(chunks) false: the sampler
// cannot split so, and such a step is not fused. A step that is not fused gets samplePart(m, 0, 1)
// and endSample(m) after its update. At its stops the hook's at(m) samples them itself. The same
// bits as sampling at a stop: the parts read the same state. endSample runs with the clock at m
// (clock().step == m), so an exception it throws reaches runSteps' caller as one thrown by at(m)
// would, at the same step.
class PhaseSampler {
 public:
  virtual ~PhaseSampler() = default;
  virtual bool due(std::int64_t m) const = 0;
  virtual bool splits(int chunks) const = 0;  // true for 1
  virtual void samplePart(std::int64_t m, int part, int parts) = 0;
  virtual void endSample(std::int64_t m) = 0;
};

// What runSteps hands the state to between steps, on the calling thread.
class StepHook {
 public:
  virtual ~StepHook() = default;
  // The samples taken without a stop (null: none); asked once per runSteps.
  virtual PhaseSampler* sampler() { return nullptr; }
  // The first step m >= n at which at(m) must run (the state after step m - 1's update, before
  // step m's beginStep); a value past the run's last step: none.
  virtual std::int64_t nextStop(std::int64_t n) = 0;
  // At a stop: false ends the run there (an interrupt). May throw; the exception reaches
  // runSteps' caller.
  virtual bool at(std::int64_t n) = 0;
};

class Solver {
 public:
  Solver(Network& network, const SolverOptions& options = {});

  void step();  // advances the state by one dt
  // Steady-state initialisation (sync/load_flow.h), before the first step: the node voltages
  // and every element's state (Element::setSteadyState) at s.t0_s (the solver's t = 0) from the
  // solved phasors; the first step is then a plain trapezoidal step (no energisation from zero
  // to damp).
  void setSteadyState(const PhasorSolution& s);
  void runUntil(double t_end_s);  // steps until t >= t_end (to half a step)
  // Steps until clock().step == last_step or the hook ends the run (hook may be null), fusing
  // the steps between the hook's stops (see above). An exception from any thread's work, or
  // from the hook, reaches the caller; the solver is then left at a step boundary or, if the
  // throw came from a fused phase, inside it (only destruction or a snapshot restore is safe).
  void runSteps(std::int64_t last_step, StepHook* hook = nullptr);
  std::int64_t fusedSteps() const { return fused_steps_; }  // fused phases run so far

  // Snapshots (cases/snapshot.h), between steps: the step count, the solution, the topology
  // changes so far and every element's state (Element::saveState, each under its name).
  // restoreState, on a solver built from the same topology before its first step, continues
  // bit-identically: the events of the network from the restored step on are the ones still to
  // run (those before it are taken as run), and the matrix is restamped from the restored
  // switches and refactored when the topology changed, with the pivots of the first
  // factorisation as the uninterrupted run has them (after a residual fallback, a fresh
  // factorisation: identical when the fallback was at the last topology change, the usual case).
  void saveState(StateWriter& w) const;
  void restoreState(StateReader& r);

  const Clock& clock() const { return clock_; }
  double t_s() const { return clock_.t_s(); }
  const double* voltages() const { return x_.data(); }  // node voltages at t
  const double* voltagePtr(NodeId n) const { return &x_[n]; }
  double voltage(NodeId n) const { return n < 0 ? 0.0 : x_[n]; }

  // Divergence guard: after every solve each node voltage must be finite and within its limit,
  // else the step throws DivergenceError naming the node, the time and the value.
  void setVoltageLimit(NodeId n, double limit_V) { limit_[n] = limit_V; }

  int factorizations() const { return system_.factorizations(); }
  int refactorizations() const { return system_.refactorizations(); }
  int topologyChanges() const { return topology_changes_; }
  int residualFallbacks() const { return system_.residualFallbacks(); }
  const LinearSystem& system() const { return system_; }
  Executor& executor() { return *executor_; }
  int threads() const { return executor_->threads(); }
  // Which chunk of a fused phase of `chunks` chunks writes the double at p (PhaseSampler): that
  // of the chunked element whose state it is (Element::chunkWriting), 0 for the others' (their
  // update runs on chunk 0), kAnyChunk for the node voltages (written only by the solve) and
  // what no element writes inside the phase (Element::kNotWrittenInPhase), or
  // Element::kUnknownChunk.
  static constexpr int kAnyChunk = Element::kNotWrittenInPhase;
  int chunkWriting(const double* p, int chunks) const;
  // Whether the current steps run on all threads (false while adaptive threads found one
  // thread faster, SolverOptions::adaptive_threads).
  bool runningParallel() const { return use_parallel_ && executor_->threads() > 1; }
  // The executor of the current steps while they run on more than one thread (null: on one),
  // for work between steps that splits like the elements' (a StepHook's, on its calling thread).
  Executor* parallelExecutor() { return runningParallel() ? executor_.get() : nullptr; }
  // A fused small-network step was accepted (SolverOptions::fused_small_network), and the steps
  // it took so far.
  bool smallNetwork() const { return small_ != nullptr; }
  std::int64_t smallNetworkSteps() const { return small_steps_; }
  static constexpr std::int64_t kWarmSteps = 64, kProbeSteps = 256, kReprobeSteps = 1 << 15;

 private:
  void assemble(bool first);
  void solveInterval(const StepContext& ctx);
  void solveOnly(const StepContext& ctx);  // rhs, solve, divergence guard
  // The divergence guard's throw, out of the step's way.
  [[noreturn, gnu::cold, gnu::noinline]] void diverged(const StepContext& ctx,
                                                       std::size_t node) const;

  // Update phase: the elements updated serially, then those with a parallel update
  // (element.h) in one fork-join.
  void updateAll(const StepContext& ctx);
  void adaptThreads(std::int64_t n);
  double probeNow() const;
  bool eventsAndSwitches(std::int64_t n);       // step n's events and switch advances: changed?
  void beginAll(std::int64_t n, Executor* ex);  // every element's beginStep of step n
  // Step n whole in the fused small-network kernel when it applies (no topology change, no
  // damping, the kernel ready): true if it was taken.
  bool smallNetworkStep(std::int64_t n, bool changed, Executor* ex);
  bool canFuse(std::int64_t next, const StepContext& next_ctx) const;
  // False (nothing done) if `sampler`, due at the phase's step, cannot split into its chunks.
  bool fusedPhase(const StepContext& up, const StepContext& next, Executor* ex,
                  PhaseSampler* sampler);
  void runLoop(std::int64_t last_step, StepHook* hook);
  Executor* currentExecutor() { return use_parallel_ ? executor_.get() : serial_.get(); }

  Network& network_;
  SolverOptions options_;
  std::vector<Element*> serial_updates_, chunked_updates_;
  std::vector<Element*> chunked_begins_;  // fusedPhase's: chunkedBeginStep() and chunkedUpdate()
  std::vector<Element*> other_begins_;    // and the rest, in element order
  std::int64_t fused_steps_ = 0;
  double watch_t0_ = 0.0;  // adaptive threads' watch of the parallel steps between probes
  double probe_serial_s_ = 0.0;
  std::int64_t watch_from_ = 0;   // the step the last probe ended at
  bool parallel_update_ = false;  // some chunked element is worth a fork-join
  std::unique_ptr<Executor> executor_;
  std::unique_ptr<Executor> serial_;  // one thread, for adaptive threads
  bool use_parallel_ = true;
  bool adaptive_ = false;  // options_.adaptive_threads with more than one thread
  enum class Probe { kNone, kParallel, kSerial };
  Probe probe_ = Probe::kNone;
  std::int64_t next_probe_ = kWarmSteps;
  double probe_t0_ = 0.0;
  double probe_parallel_s_ = 0.0;
  Clock clock_;
  LinearSystem system_;
  std::vector<double> x_;
  std::vector<double> limit_;
  std::size_t next_event_ = 0;
  int topology_changes_ = 0;
  bool steady_start_ = false;         // setSteadyState ran: step 0 is no discontinuity
  std::unique_ptr<FusedStep> small_;  // small_step.h; null: the general loop only
  std::int64_t small_steps_ = 0;
};

}  // namespace mg::net
