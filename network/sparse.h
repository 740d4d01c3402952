// Conductance matrix with a pattern fixed at build time, and its KLU factorisation.
//
// Elements stamp (row, col, value) triplets in a fixed order. The first pass records the
// pattern and builds the CSC arrays with a map from each stamp to its CSC slot; later passes
// (after a switch changes state) write the values through that map, so the pattern, the KLU
// symbolic analysis and the memory never change during a run.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include <klu.h>

namespace mg::net {

using NodeId = int;
constexpr NodeId kGround = -1;  // the grounded reference; never a matrix row

class MatrixStamper {
 public:
  // Adds g at (row, col); ground rows and columns are dropped.
  void add(NodeId row, NodeId col, double g);
  // A conductance g between nodes f and t (either may be ground).
  void conductance(NodeId f, NodeId t, double g) {
    add(f, f, g);
    add(t, t, g);
    add(f, t, -g);
    add(t, f, -g);
  }
  // An N-port admittance Y between node sets f and t: i_f = Y (v_f - v_t), i_t = -i_f.
  template <int N>
  void admittance(const NodeId* f, const NodeId* t, const Eigen::Matrix<double, N, N>& y) {
    for (int r = 0; r < N; ++r) {
      for (int c = 0; c < N; ++c) {
        add(f[r], f[c], y(r, c));
        add(t[r], t[c], y(r, c));
        add(f[r], t[c], -y(r, c));
        add(t[r], f[c], -y(r, c));
      }
    }
  }

 private:
  friend class SparseMatrix;
  bool recording_ = true;
  std::vector<NodeId> rows_, cols_;  // recorded pattern, one entry per stamp
  std::vector<double> values_;       // recorded values (first pass only)
  std::vector<int> slot_;            // stamp -> CSC value index
  std::size_t cursor_ = 0;           // restamp position
  double* ax_ = nullptr;             // restamp target
};

// Square CSC matrix (KLU's int layout) built from a recorded stamp sequence.
class SparseMatrix {
 public:
  // Recording pass: the caller stamps into stamper() and then calls build(n).
  MatrixStamper& beginRecord();
  void build(int n);
  // Restamp pass: values are zeroed; the caller stamps exactly the same sequence, then endRestamp().
  MatrixStamper& beginRestamp();
  void endRestamp();

  int size() const { return n_; }
  int nonZeros() const { return static_cast<int>(ax_.size()); }
  const std::vector<int>& colPtr() const { return ap_; }
  const std::vector<int>& rowIdx() const { return ai_; }
  const std::vector<double>& values() const { return ax_; }
  std::vector<double>& values() { return ax_; }

  // y = A x (no allocation).
  void multiply(const double* x, double* y) const;
  double normInf() const;  // max row sum of |a_ij| (no allocation)

 private:
  int n_ = 0;
  mutable std::vector<double> row_sums_;
  std::vector<int> ap_, ai_;
  std::vector<double> ax_;
  MatrixStamper stamper_;
};

// KLU: analyse once, factor once, refactor on topology change, solve every step.
class KluSolver {
 public:
  KluSolver();
  ~KluSolver();
  KluSolver(const KluSolver&) = delete;
  KluSolver& operator=(const KluSolver&) = delete;

  void analyze(const SparseMatrix& a);
  void factor(const SparseMatrix& a);    // full numeric factorisation (new pivoting)
  void refactor(const SparseMatrix& a);  // same pivot order, new values
  void solve(double* b) const;           // in place, one right-hand side

  int factorizations() const { return factorizations_; }
  int refactorizations() const { return refactorizations_; }
  double rcond() const;  // crude reciprocal condition estimate of the current factors

 private:
  mutable klu_common common_;
  klu_symbolic* symbolic_ = nullptr;
  klu_numeric* numeric_ = nullptr;
  int n_ = 0;
  int factorizations_ = 0;
  int refactorizations_ = 0;
};

// The matrix, its factors, and the residual guard. After every (re)factorisation the first
// solve is checked: ||b - A x||_inf <= tol (||A||_inf ||x||_inf + ||b||_inf). A refactor keeps
// the old pivot order, which can go silently wrong when values change a lot (a line trip); on a
// failed check the matrix is factored afresh with new pivots and the solve repeated, and if that
// fails too the run stops with a NumericalError.
class LinearSystem {
 public:
  SparseMatrix& matrix() { return a_; }
  const SparseMatrix& matrix() const { return a_; }
  // After the matrix is built: analyse and factor.
  void initialise(double residual_tol = 1e-9);
  // After a restamp: refactor (same pivots).
  void refactor();
  // Solves A x = b in place. No allocation.
  void solve(double* b);

  int factorizations() const { return klu_.factorizations(); }
  int refactorizations() const { return klu_.refactorizations(); }
  int residualFallbacks() const { return fallbacks_; }
  double lastCheckedResidual() const { return last_residual_; }

 private:
  double relativeResidual(const double* x) const;
  SparseMatrix a_;
  KluSolver klu_;
  double tol_ = 1e-9;
  double norm_a_ = 0.0;
  bool check_next_ = false;
  bool fresh_factor_ = false;
  int fallbacks_ = 0;
  double last_residual_ = 0.0;
  std::vector<double> b_copy_, work_;
};

}  // namespace mg::net
