// All passive R, L and C items of a network in one element (issue 6), instead of one virtual
// RlBranch or Capacitor per item with Eigen products that are not inlined.
//
// The companion models are those of element.h, item by item, computed by the companion kernel
// (companion.h, the one place their equations are written; Y = (R + 2L/dt)^-1, Gc = 2C/dt):
//     R-L, trapezoidal:  i1 = Y v1 + J,  J = Y v0 + Y (2L/dt - R) i0
//     R-L, BE (h=dt/2):  J = Y (2L/dt) i0
//     R alone:           i1 = Y v1       (algebraic, no history)
//     C, trapezoidal:    i1 = Gc v1 + J, J = -Gc v0 - i0
//     C, BE (h=dt/2):    J = -Gc v0
// with the same conductances stamped, in the order the items were added.
//
// Kinds, each in its own flat arrays (structure of arrays): scalar resistors, scalar R-L (pure L
// or R+L), scalar capacitors, coupled three-phase R-L (transposed: its companion from the two
// sequences' scalar companions) and three-phase capacitances, the 3x3 matrices as plain
// row-major double[9] with the products written out.
//
// Work split: update() computes the currents at t1 and, from them, the trapezoidal history of the
// next interval, so stampRhs() in a trapezoidal interval only scatters J (serial, fixed order);
// a backward-Euler half step recomputes J there. The update runs on the solver's executor
// (updateChunk, in the solver's one update fork-join), chunk c of T taking the c-th static slice
// of every kind: each item is computed the same way by whichever thread, so results are
// bit-identical for any thread count.
#pragma once

#include <array>
#include <cstdint>
#include <deque>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "network/companion.h"
#include "network/element.h"

namespace mg::net {

// Phase-domain matrix of a transposed three-phase element from its sequence values: self
// (2 positive + zero) / 3, mutual (zero - positive) / 3; its eigenvalues are `positive` (twice)
// and `zero` (on (1, 1, 1)).
Eigen::Matrix3d sequenceToPhase(double positive, double zero);

// The per-phase series current of a coupled three-phase R-L item [A], from f to t, at the last
// solve. The addresses stay valid for the life of the bank (the recorder reads them every step).
class LineProbe {
 public:
  LineProbe() = default;
  explicit LineProbe(const double* current) : current_(current) {}
  const double* currentPtr(int k) const { return current_ + k; }
  Eigen::Vector3d current() const { return {current_[0], current_[1], current_[2]}; }

 private:
  const double* current_ = nullptr;
};

class PassiveBank : public Element {
 public:
  // From this many items the update is worth a fork-join of its own (parallelUpdate()). The
  // serial update costs about 1.75 ns of CPU per item (BM_PassiveBankUpdate,
  // bench/network_bench.cpp); a fork-join costs 0.5-1 us on the 2-vCPU project machine, so it
  // pays from about 1000 items, and clearly from 2000. Below, it is not chunked at all: the
  // solver updates it on its calling thread inside the other elements' fork-join (solver.cpp
  // updateAll), so its items stay in the cache of the thread whose serial stampRhs reads them.
  // (Splitting a few hundred items over two threads cost more in cache-line transfers between
  // the cores than it saved: BM_SwitchingAllThreads.)
  static constexpr int kParallelItems = 2000;

  enum class Kind { kResistor, kRl, kCapacitor, kRl3, kCapacitor3 };
  // An item of the bank, for reading back its state.
  struct Item {
    Kind kind;
    int index;  // within its kind
  };

  PassiveBank(std::string name, double dt_s) : Element(std::move(name)), dt_s_(dt_s) {}

  // The conductance an item stamps at the step dt (its companion): 1 / (R + 2L/dt) for a series
  // R-L, 2C/dt for a capacitor. The validator bounds it (net::kMinImpedanceOhmPerVolt).
  static double rlConductance(double r_ohm, double l_H, double dt_s) {
    return companion::rlConstants(r_ohm, l_H, dt_s).y;
  }
  static double capacitorConductance(double c_F, double dt_s) {
    return companion::capacitorConductance(c_F, dt_s);
  }

  // Scalar series R-L from f to t (R > 0 or L > 0): a resistor when L = 0.
  Item addRl(NodeId f, NodeId t, double r_ohm, double l_H);
  Item addCapacitor(NodeId f, NodeId t, double c_F);  // C > 0
  // Coupled three-phase series R-L of a transposed element from its sequence data: positive
  // r1, l1 and zero r0, l0 (R_k >= 0, L_k >= 0, R_k > 0 or L_k > 0 for each sequence). The
  // companion is computed in the sequence domain, where it is diagonal, one scalar companion per
  // sequence (Y_k = 1 / (R_k + 2 L_k/dt), ...), and taken to the phases by sequenceToPhase: no
  // 3x3 inverse or determinant, so no cancellation between self and mutual terms can make Y
  // indefinite or overflow however far apart the two sequences are (issue 12).
  Item addRl3(const std::array<NodeId, 3>& f, const std::array<NodeId, 3>& t, double r1_ohm,
              double l1_H, double r0_ohm, double l0_H);
  // N-port capacitance (the Maxwell matrix c_F).
  Item addCapacitor3(const std::array<NodeId, 3>& f, const std::array<NodeId, 3>& t,
                     const Eigen::Matrix3d& c_F);
  LineProbe probe(Item rl3) const;

  void stampMatrix(MatrixStamper& g) const override;
  void stampRhs(const StepContext& step, double* rhs) override;
  void update(const StepContext& step, const double* v) override;
  // An item's update and its rhs terms summed ahead per step [ns], an average over the kinds,
  // calibrated on the feeder of BM_SwitchingRun/n:1000/threads:2 (1797 items: 2, 3 and 4 ns
  // within noise, 3 the best; BENCHMARKS.md, sixth round).
  static constexpr double kItemWorkNs = 3.0;
  double updateWork() const override { return kItemWorkNs * size(); }
  bool chunkedUpdate() const override { return size() >= parallel_items_; }
  bool parallelUpdate() const override { return size() >= parallel_items_; }
  void updateChunk(const StepContext&, const double* v, int chunk, int chunks) override {
    if (chunk == 0) ahead_valid_ = false;  // one chunk writes it (the chunks run concurrently)
    updateSlice(chunk, chunks, v);
  }
  int chunkWriting(const double* p, int chunks) const override;
  double storedEnergy() const override;
  bool hasPhasorModel() const override { return true; }
  void stampPhasor(PhasorStamper& y, const PhasorSolution& at) const override;
  void setSteadyState(const PhasorSolution& s) override;
  void saveState(StateWriter& w) const override;
  void restoreState(StateReader& r) override;

  // The threshold itself, for the benchmark that places it. Set it before the Solver is built
  // (the solver sorts the elements by chunkedUpdate() once), or call update() directly: a bank
  // that turns parallel after that would fork from inside the solver's update fork-join.
  void setParallelItems(int items) { parallel_items_ = items; }
  int size() const { return static_cast<int>(order_.size()); }
  // The stampRhs calls that copied the rhs summed ahead (below) instead of scattering.
  std::int64_t rhsAheadStamps() const { return ahead_stamps_; }
  int count(Kind k) const;
  // Branch current [A] (from f to t) and branch voltage [V] (v_f - v_t) at the last solve;
  // phase k of a three-phase item, k = 0 for a scalar one.
  double current(Item item, int k = 0) const;
  double voltage(Item item, int k = 0) const;

 private:
  struct Rl3 {
    std::array<NodeId, 3> f, t;
    double y[9], k_trap[9], k_be[9], l[9];
    double r1, l1, r0, l0;  // the sequence data, for the phasor model
    double v[3], j[3];
    double* i;  // in rl3_current_, stable
    bool algebraic;
  };
  struct C3 {
    std::array<NodeId, 3> f, t;
    double gc[9], c[9];
    double v[3], i[3], j[3];
    bool shunt;  // t all ground (a line's shunt capacitance)
  };

  // Slice c of T of every kind: the currents at t1 and the next trapezoidal history.
  void updateSlice(int c, int threads, const double* v);
  // The scalar kinds' arrays as the companion kernel takes them.
  companion::RlItems rlItems() {
    return {rl_f_.data(),    rl_t_.data(), rl_y_.data(), rl_k_trap_.data(),
            rl_k_be_.data(), rl_v_.data(), rl_i_.data(), rl_j_.data()};
  }
  companion::CItems cItems() {
    return {c_f_.data(), c_t_.data(), c_gc_.data(), c_v_.data(), c_i_.data(), c_j_.data()};
  }

  static constexpr unsigned bit(Kind k) { return 1u << static_cast<unsigned>(k); }

  double dt_s_;
  int parallel_items_ = kParallelItems;
  // The kinds with at least one item (bit(kind)): a small network has one or two, and the
  // per-step loops skip the others with one test each.
  unsigned kinds_ = 0;
  std::vector<Item> order_;  // insertion order, for the matrix stamps

  // Scalar resistors: i = g v.
  std::vector<NodeId> r_f_, r_t_;
  std::vector<double> r_g_, r_v_, r_i_;
  // Scalar R-L with L > 0.
  std::vector<NodeId> rl_f_, rl_t_;
  std::vector<double> rl_y_, rl_k_trap_, rl_k_be_, rl_l_, rl_r_, rl_v_, rl_i_, rl_j_;
  // Scalar capacitors.
  std::vector<NodeId> c_f_, c_t_;
  std::vector<double> c_gc_, c_c_, c_v_, c_i_, c_j_;
  // Three-phase items.
  std::vector<Rl3> rl3_;
  std::deque<std::array<double, 3>> rl3_current_;
  // chunkWriting's index of rl3_ by the address of its current (built on first use).
  mutable std::vector<std::pair<const double*, std::size_t>> rl3_by_address_;
  std::vector<C3> c3_;

  // The rhs summed ahead (issue 16, the serial part of a step): a serial update() inside a
  // fused phase of several chunks (on the solver's chunk 0) also sums the next interval's scatter
  // into rhs_ahead_ (by node, from +0.0, rhs_nodes_ the nodes it reaches), and stampRhs copies it
  // where every one of those nodes still holds +0.0 (the bank stamps them first: the same sums),
  // else scatters as before (and stops summing ahead). Invalid after a chunked update, a
  // backward-Euler half step, setSteadyState and restoreState.
  void scatterHistory(double* rhs) const;
  void layOutRhsAhead() const;  // by stampMatrix, once every item is added
  void sumRhsAhead();
  mutable std::vector<NodeId> rhs_nodes_;
  mutable std::vector<double> rhs_ahead_;
  mutable std::size_t rhs_items_ = ~std::size_t{0};  // the items rhs_nodes_ is laid out for
  bool ahead_valid_ = false;
  bool ahead_enabled_ = true;
  std::int64_t ahead_stamps_ = 0;
};

}  // namespace mg::net
