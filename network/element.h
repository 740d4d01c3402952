// Network elements and their companion models (Dommel).
//
// Every element is replaced, for one step of length h, by a conductance matrix (stamped once,
// stampMatrix) and a history current source (stamped every step, stampRhs):
//     i_branch(t+h) = Y v_branch(t+h) + J_hist
// Trapezoidal rule at the network step dt, or backward Euler at h = dt/2 for the two half steps
// of the critical damping adjustment after a discontinuity. Both give the same Y for L and C
// (2L/dt and 2C/dt), so the adjustment never refactors.
//
// Sign convention: a branch from node f to node t carries i from f to t; its voltage is
// v_f - v_t. A stamp adds Y to the f/t blocks and the history current as an injection.
#pragma once

#include <array>
#include <string>

#include <Eigen/Core>

#include "core/state_io.h"
#include "network/executor.h"
#include "network/phasor.h"
#include "network/sparse.h"

namespace mg::net {

enum class Integration { kTrapezoidal, kBackwardEuler };

// One integration interval [t0, t1]; h = t1 - t0 is dt, or dt/2 in a damping half step.
// `executor` (the solver's, never null inside Solver::step) runs an element's per-item work in
// parallel (executor.h); elements with little work ignore it.
struct StepContext {
  double t0_s = 0.0;
  double t1_s = 0.0;
  double h_s = 0.0;
  Integration method = Integration::kTrapezoidal;
  Executor* executor = nullptr;
  // An update inside a fused phase (Solver::fusedPhase) of this many chunks, the chunked
  // element's lead chunk lighter by the serial updates (setLeadChunkWork); 0 elsewhere.
  int phase_chunks = 0;
};

class Element {
 public:
  explicit Element(std::string name) : name_(std::move(name)) {}
  virtual ~Element() = default;
  const std::string& name() const { return name_; }

  // Conductances; called at build and after every topology change, always the same pattern.
  virtual void stampMatrix(MatrixStamper& g) const = 0;
  // Once per full network step, before any rhs: controllers due now read the last solution
  // (the state at t0) and set what they drive over [t0, t0 + dt].
  virtual void beginStep(const StepContext& step, const double* v) {}
  // History current sources for the interval; adds to rhs (indexed by node).
  virtual void stampRhs(const StepContext& step, double* rhs) = 0;
  // After the solve: branch currents and stored voltages at t1.
  virtual void update(const StepContext& step, const double* v) = 0;
  // Stored energy [J] in the element's L and C, for energy-balance checks.
  virtual double storedEnergy() const { return 0.0; }

  // Steady-state initialisation (network/phasor.h, sync/load_flow.h), separate from any
  // save/restore of the state. hasPhasorModel(): the element has the two methods below (an
  // element without them cannot be started in steady state; the load flow refuses the case).
  // stampPhasor: its admittances at at.omega_eff_rad_s and its sources' current phasors (at.v
  // is not read). setSteadyState: its state at at.t0_s from the solved node phasors, as if the
  // network had been running in that steady state, so that the next step continues it.
  virtual bool hasPhasorModel() const { return false; }
  virtual void stampPhasor(PhasorStamper& y, const PhasorSolution& at) const {}
  virtual void setSteadyState(const PhasorSolution& s) {}
  // Snapshots (cases/snapshot.h): the element's dynamic state, everything the step loop (and
  // the events and outer loops acting on it) changes and none of what the build computes from
  // the case (companion constants, parameters), written between steps and read back in the same
  // order into an element built from the same topology, so that the next step is bit-identical
  // to the uninterrupted run's. restoreState throws StateFormatError on a record that does not
  // fit. (Kept apart from any steady-state initialisation: these copy state, they compute none.)
  virtual void saveState(StateWriter& w) const = 0;
  virtual void restoreState(StateReader& r) = 0;

  // Parallel update (optional). An element whose update() splits into independent parts says
  // so, chunkedUpdate() true, and whether it is large enough for a fork-join to pay on its own,
  // parallelUpdate(). If any element of the network returns parallelUpdate() and the solver
  // has more than one thread, it calls updateChunk(step, v, c, chunks) for every c in
  // [0, chunks) instead of update() for every chunked element, all in ONE fork-join per interval
  // (chunk c of every element on the same thread). Chunk c writes only its own items, so the
  // result does not depend on the chunking; updateChunk never forks itself. The other elements'
  // update() then runs on the calling thread in that same fork-join, alongside the other
  // threads' chunks: update() reads the solution and writes only the element's own state, and
  // must not fork either.
  virtual bool chunkedUpdate() const { return false; }
  virtual bool parallelUpdate() const { return false; }
  // The balance of a parallel update (and fused phase): chunk 0 runs on the calling thread,
  // which also runs the serial elements' update(). updateWork() is an estimate of the element's
  // update and beginStep per step [ns of one core of the project machine, BENCHMARKS.md]; the
  // Solver (at construction) gives the chunked element with the most work the serial elements'
  // sum through setLeadChunkWork(ns), and that element may give its chunk 0 that much less of
  // its own items in the fused phase's partition (the updateChunk and beginStepChunk of a phase
  // and chunkWriting alike; fixed from then on). Only speed depends on either: each item is
  // computed the same way by whichever thread.
  virtual double updateWork() const { return 0.0; }
  virtual void setLeadChunkWork(double ns) {}
  virtual void updateChunk(const StepContext& step, const double* v, int chunk, int chunks) {
    if (chunk == 0) update(step, v);
  }
  // Who writes the double at p inside a fused phase of `chunks` chunks (Solver::chunkWriting;
  // asked between steps only): for a chunked element the chunk c whose updateChunk(c, chunks)
  // (and beginStepChunk) writes it; kNotWrittenInPhase if p is the element's but only its
  // beginStep after the phase's join, or nothing, writes it; kNotMine if p is none of the
  // element's state; kUnknownChunk if it cannot tell (the default of a chunked element: whoever
  // samples p must then not do so inside a fused phase). A serial element's own state is
  // written on chunk 0 (its update), whatever it answers other than kNotWrittenInPhase.
  static constexpr int kNotMine = -1, kUnknownChunk = -2, kNotWrittenInPhase = -3;
  virtual int chunkWriting(const double* p, int chunks) const {
    return chunkedUpdate() ? kUnknownChunk : kNotMine;
  }

  // Fused phase (Solver::runSteps): on a step where nothing acts between update(n) and
  // beginStep(n + 1) (no event due, no stop of the run's hook), the solver runs both in one
  // parallel phase: on the thread of chunk c, chunk c of every chunked update and (chunk 0) the
  // serial updates, then chunk c of the chunked beginSteps. fusedBeginStep(next) false says the
  // element's beginStep at `next` must see every element's update first and run before the
  // others' (it reads another element's state or sets what another's beginStep reads, e.g. a
  // reference or a switch command): that step is not fused. Otherwise an element whose beginStep
  // splits like its updateChunk and is large enough for a fork-join to pay (chunkedBeginStep(),
  // asked at every fused phase; only with chunkedUpdate()) gets
  // prepareBeginStepChunks(next, chunks) on the calling thread before the phase, then
  // beginStepChunk(next, v, c, chunks) for every c, each after updateChunk(c, chunks) on the same
  // thread and the same partition; any other element's beginStep(next, v) runs whole on the
  // calling thread after the phase (it reads the solution and its own state only, so the order
  // does not matter). Switches advance after the phase: beginStep must not read the topology.
  virtual bool fusedBeginStep(const StepContext& next) const { return true; }
  virtual bool chunkedBeginStep() const { return false; }
  virtual void prepareBeginStepChunks(const StepContext& next, int chunks) {}
  virtual void beginStepChunk(const StepContext& next, const double* v, int chunk, int chunks) {
    if (chunk == 0) beginStep(next, v);
  }

 private:
  std::string name_;
};

inline double nodeValue(const double* v, NodeId n) { return n < 0 ? 0.0 : v[n]; }
inline void inject(double* rhs, NodeId n, double i) {
  if (n >= 0) rhs[n] += i;
}

// N-phase series R-L branch with an optional series emf E (E raises the potential from f to t):
//     v_f - v_t + E = R i + L di/dt          R, L: N x N [ohm], [H] (coupled allowed)
// Companion (Y = (R + 2L/dt)^-1):
//     trapezoidal:  i1 = Y (v1 + v0 + E0 + E1) + Y (2L/dt - R) i0
//     BE (h=dt/2):  i1 = Y (v1 + E1) + Y (2L/dt) i0
// With L = 0 the branch is algebraic, i1 = Y (v1 + E1): averaging it would leave an undamped
// (-1)^n mode after any discontinuity.
// E is given for the start and the end of each interval, so a source held over the step
// (a bridge leg, E0 = E1) is integrated exactly as a zero-order hold.
template <int N>
class RlBranch : public Element {
 public:
  using Vec = Eigen::Matrix<double, N, 1>;
  using Mat = Eigen::Matrix<double, N, N>;

  RlBranch(std::string name, std::array<NodeId, N> from, std::array<NodeId, N> to, const Mat& r_ohm,
           const Mat& l_H, double dt_s);

  void stampMatrix(MatrixStamper& g) const override;
  void stampRhs(const StepContext& step, double* rhs) override;
  void update(const StepContext& step, const double* v) override;
  double storedEnergy() const override { return 0.5 * current_.dot(l_ * current_); }
  bool hasPhasorModel() const override { return true; }
  void stampPhasor(PhasorStamper& y, const PhasorSolution& at) const override;
  void setSteadyState(const PhasorSolution& s) override;
  // The current phasors from f to t in the solved steady state.
  Eigen::Matrix<Complex, N, 1> currentPhasor(const PhasorSolution& s) const;
  void saveState(StateWriter& w) const override;
  void restoreState(StateReader& r) override;

  const Vec& current() const { return current_; }  // [A] from f to t, at the last solve
  const double* currentPtr(int k) const { return &current_[k]; }
  const Vec& branchVoltage() const { return v_; }  // [V] v_f - v_t
  const std::array<NodeId, N>& from() const { return from_; }
  const std::array<NodeId, N>& to() const { return to_; }
  const Mat& resistance() const { return r_; }
  const Mat& inductance() const { return l_; }

 protected:
  // Series emf at the start and end of the interval; none by default.
  virtual void emf(const StepContext& step, Vec& e0, Vec& e1) const {
    e0.setZero();
    e1.setZero();
  }
  // The series emf's phasors in a steady state at at.omega_rad_s (none by default).
  virtual Eigen::Matrix<Complex, N, 1> emfPhasor(const PhasorSolution& at) const {
    return Eigen::Matrix<Complex, N, 1>::Zero();
  }
  Eigen::Matrix<Complex, N, N> phasorAdmittance(double omega_eff) const;

 private:
  std::array<NodeId, N> from_, to_;
  Mat r_, l_, y_, k_trap_, k_be_;
  bool algebraic_;  // L = 0: a resistor, i1 = Y (v1 + E1) with no history of its own
  // Exactly an RlBranch (no subclass, so emf() is the zero default): set at stampMatrix, lets
  // stampRhs skip the virtual emf() call. False until then (the general path is always right).
  mutable bool plain_ = false;
  Vec current_ = Vec::Zero();
  Vec v_ = Vec::Zero();
  Vec j_hist_ = Vec::Zero();
};

// Series R-L with a series emf the owner holds constant over each step (a bridge leg behind
// its filter inductor, T v_dc, or d v_dc when averaged). Changing it never touches the matrix.
template <int N>
class ControlledSource : public RlBranch<N> {
 public:
  using typename RlBranch<N>::Vec;
  using typename RlBranch<N>::Mat;
  using RlBranch<N>::RlBranch;
  void setEmf(const Vec& e) { e_ = e; }
  // Its emf is whatever the owner sets: no steady state of its own.
  bool hasPhasorModel() const override { return false; }
  const Vec& emfValue() const { return e_; }
  void saveState(StateWriter& w) const override {
    RlBranch<N>::saveState(w);
    for (int k = 0; k < N; ++k) w.f64(e_[k]);
  }
  void restoreState(StateReader& r) override {
    RlBranch<N>::restoreState(r);
    for (int k = 0; k < N; ++k) e_[k] = r.f64();
  }

 protected:
  void emf(const StepContext&, Vec& e0, Vec& e1) const override {
    e0 = e_;
    e1 = e_;
  }

 private:
  Vec e_ = Vec::Zero();
};

// N-port shunt or series capacitance: i = C d(v_f - v_t)/dt, C N x N [F] (Maxwell matrix).
//     trapezoidal:  i1 = Gc (v1 - v0) - i0,   Gc = 2C/dt
//     BE (h=dt/2):  i1 = Gc (v1 - v0)
template <int N>
class Capacitor : public Element {
 public:
  using Vec = Eigen::Matrix<double, N, 1>;
  using Mat = Eigen::Matrix<double, N, N>;

  Capacitor(std::string name, std::array<NodeId, N> from, std::array<NodeId, N> to, const Mat& c_F,
            double dt_s);

  void stampMatrix(MatrixStamper& g) const override;
  void stampRhs(const StepContext& step, double* rhs) override;
  void update(const StepContext& step, const double* v) override;
  double storedEnergy() const override { return 0.5 * v_.dot(c_ * v_); }
  bool hasPhasorModel() const override { return true; }
  void stampPhasor(PhasorStamper& y, const PhasorSolution& at) const override;
  void setSteadyState(const PhasorSolution& s) override;
  void saveState(StateWriter& w) const override;
  void restoreState(StateReader& r) override;

  const Vec& current() const { return current_; }
  const Vec& voltage() const { return v_; }
  const double* currentPtr(int k) const { return &current_[k]; }

 private:
  std::array<NodeId, N> from_, to_;
  Mat c_, gc_;
  Vec current_ = Vec::Zero();
  Vec v_ = Vec::Zero();
  Vec j_hist_ = Vec::Zero();
};

// A switch pole: a resistance r_closed or r_open between two nodes. Opening waits for the
// current's zero crossing when interrupt_at_zero is set (as a real breaker does, and as PSCAD's
// breaker model does), so the trapezoidal rule never has to chop an inductive current.
struct SwitchParams {
  double r_closed_ohm = 1e-4;  // [ohm]
  double r_open_ohm = 1e8;     // [ohm]
  bool interrupt_at_zero = true;
  bool closed = false;  // initial state
};

class Switch : public Element {
 public:
  Switch(std::string name, NodeId from, NodeId to, const SwitchParams& params);

  void stampMatrix(MatrixStamper& g) const override;
  void stampRhs(const StepContext&, double*) override {}
  void update(const StepContext& step, const double* v) override;
  void saveState(StateWriter& w) const override;
  void restoreState(StateReader& r) override;

  void command(bool close);  // takes effect at the next step (an open may wait for a zero)
  bool hasPhasorModel() const override { return true; }
  void stampPhasor(PhasorStamper& y, const PhasorSolution& at) const override;
  void setSteadyState(const PhasorSolution& s) override;  // its initial state, no command
  // Applies a pending command at the start of a step; true if the conductance changed.
  bool advance();
  bool closed() const { return closed_; }
  double current() const { return current_; }
  const double* currentPtr() const { return &current_; }
  int operations() const { return operations_; }

 private:
  NodeId from_, to_;
  SwitchParams params_;
  bool closed_;
  bool pending_ = false;
  bool target_ = false;
  double current_ = 0.0;
  double previous_current_ = 0.0;
  int operations_ = 0;
};

}  // namespace mg::net
