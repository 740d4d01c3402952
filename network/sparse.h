// Conductance matrix with a pattern fixed at build time, and its KLU factorisation.
//
// Elements stamp (row, col, value) triplets in a fixed order. The first pass records the
// pattern and builds the CSC arrays with a map from each stamp to its CSC slot; later passes
// (after a switch changes state) write the values through that map, so the pattern, the KLU
// symbolic analysis and the memory never change during a run.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include <klu.h>

#include "core/error.h"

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
  // Restamp pass: values are zeroed; the caller stamps exactly the same sequence, then
  // endRestamp().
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
//
// The per-step solve does not call klu_solve. After every factor() and refactor() the factors
// are taken out once with klu_extract (P, Q, the row scale factors Rs, the BTF block
// boundaries, L, U and the off-diagonal blocks F) and repacked row-wise: per row of the
// permuted matrix, its F entries then its strict-L entries (in the order klu_solve subtracts
// them) and, separately, its strict-U entries (columns descending) with the U diagonal apart.
// solve() then runs klu_solve's substitution in the same order - x = P (R \ b), per BTF block
// from the last to the first a forward and a back substitution by the U diagonal, then b = Q x -
// but as dot products in registers instead of scatters through KLU's packed column storage,
// without its per-call overhead, and multiplying by the reciprocals of Rs and of the U diagonal
// (taken once per factorisation) where klu_solve divides: the back substitution is a chain of
// dependent operations through the network, and a division on it costs 13 or more cycles per
// node (the 1000-inverter benchmark feeder steps 5-10 % faster). The result equals klu_solve to
// rounding (a few ulp per operation; the tests bound the difference at 1e-10 relative and the
// backward error at 4 times klu_solve's), not bit for bit. klu_solve stays available as
// solveKlu() and SolveMethod::kKlu.
//
// When every BTF block is 1x1 (the matrix is triangular after permutation: a small network
// whose nodes are coupled only to ground, like one inverter and its load on one bus) there is
// no L and no U off the diagonal, only F. solveFast() then runs one flat loop over packed
// per-row records, the last row first: x[k] = (b[p[k]] / rs[k] - F x) / U[k][k] (by the
// reciprocals, like the block loops), fusing the
// scaling (and the final b = Q x when the permutations allow it) with the substitution. The
// arithmetic is that of the per-block loops (solveBlocks()) on 1x1 blocks, operation for
// operation, so the result is bit-identical to it.
// The matrix is singular: `column` (a node id, 0-based) is the column of the matrix whose pivot
// is zero (KLU's singular_col), -1 if KLU did not say. Callers name the node and its element.
class SingularMatrixError : public NumericalError {
 public:
  SingularMatrixError(const std::string& message, int column)
      : NumericalError(message), column_(column) {}
  int column() const { return column_; }

 private:
  int column_;
};

class KluSolver {
 public:
  enum class SolveMethod {
    kFast,  // repacked factors, the default
    kKlu,   // klu_solve (reference)
  };

  KluSolver();
  ~KluSolver();
  KluSolver(const KluSolver&) = delete;
  KluSolver& operator=(const KluSolver&) = delete;

  void analyze(const SparseMatrix& a);
  void factor(const SparseMatrix& a);    // full numeric factorisation (new pivoting)
  void refactor(const SparseMatrix& a);  // same pivot order, new values
  // In place, one right-hand side, by solveMethod().
  void solve(double* b) const {
    if (method_ == SolveMethod::kFast)
      solveFast(b);
    else
      solveKlu(b);
  }
  // Repacked factors (no allocation).
  void solveFast(double* b) const {
    if (singletons_)
      solveSingletons(b);
    else
      solveBlocks(b);
  }
  void solveKlu(double* b) const;  // klu_solve
  // The per-block substitution of solveFast() whatever the block sizes (solveFast() takes the
  // flat loop instead when every block is 1x1; both give the same bits).
  void solveBlocks(double* b) const;
  bool allBlocksOneByOne() const { return singletons_; }
  // Every block 1x1: row k of the permuted matrix, its F entries lj_/lx_[f_begin, f_end).
  struct SingletonRow {
    int p, q, f_begin, f_end;
    double rs_inv, ud_inv;
  };
  // A diagonal matrix after permutation (every block 1x1, no F, the scatter in the loop): then
  // solveFast() is, for k from n - 1 down to 0 with r = singletonRows()[k],
  //     acc = b[r.p] * r.rs_inv;  acc -= 0.0 * acc;  b[r.q] = acc * r.ud_inv;
  // which a fused step (small_step.h) may run inline for the same bits. Valid until the next
  // factor or refactor.
  bool singletonsDiagonal() const { return singletons_diagonal_; }
  const SingletonRow* singletonRows() const { return singleton_rows_.data(); }
  int size() const { return n_; }

  void setSolveMethod(SolveMethod m) { method_ = m; }
  SolveMethod solveMethod() const { return method_; }

  int factorizations() const { return factorizations_; }
  int refactorizations() const { return refactorizations_; }
  double rcond() const;  // crude reciprocal condition estimate of the current factors
  int blocks() const { return static_cast<int>(block_.size()) - 1; }  // BTF diagonal blocks
  // Stored factor entries as klu_solve uses them: nnz(L) + nnz(U) (both with their
  // diagonals, as KLU counts lnz and unz) + nnz(F).
  int factorNonZeros() const { return factor_nnz_; }
  int offBlockNonZeros() const { return ex_fp_.empty() ? 0 : ex_fp_.back(); }  // nnz(F)

 private:
  void extract();  // klu_extract and repack, after every factor/refactor; no allocation
                   // when the factor sizes are unchanged (every refactor)
  void solveSingletons(double* b) const;

  mutable klu_common common_;
  klu_symbolic* symbolic_ = nullptr;
  klu_numeric* numeric_ = nullptr;
  int n_ = 0;
  int factorizations_ = 0;
  int refactorizations_ = 0;
  int factor_nnz_ = 0;
  SolveMethod method_ = SolveMethod::kFast;

  // klu_extract output (CSC, permuted indices; L with its unit diagonal first in each column,
  // U with its diagonal last), kept to avoid allocation on refactor.
  std::vector<int> ex_lp_, ex_li_, ex_up_, ex_ui_, ex_fp_, ex_fi_;
  std::vector<double> ex_lx_, ex_ux_, ex_fx_;
  // Repacked factors.
  std::vector<int> p_, q_;    // x[k] = b[p_[k]] / rs_[k];  b[q_[k]] = x[k]
  std::vector<double> rs_;    // row scale factors in pivotal order (1 when unscaled)
  std::vector<int> block_;    // BTF block k spans rows block_[k] .. block_[k + 1] - 1
  std::vector<int> lp_, lj_;  // per row: F entries (later blocks first), then strict L
  std::vector<double> lx_;
  std::vector<int> up_, uj_;  // per row: strict U, columns descending
  std::vector<double> ux_;
  std::vector<double> udiag_;
  std::vector<double> rs_inv_, udiag_inv_;  // 1 / rs_, 1 / udiag_: the solve multiplies
  // The last entry of a row is usually the neighbour just computed (column i - 1 in L, i + 1
  // in U); it is taken apart (coefficient, 0 if absent) so that value comes from a register
  // instead of a store-to-load round trip on the substitution's critical path. The row lists
  // then end at lend_/uend_.
  std::vector<int> lend_, uend_;
  std::vector<double> lnear_, unear_;
  std::vector<int> fill_;  // repack scratch
  bool singletons_ = false;
  bool scatter_in_loop_ = false;      // b[q[k]] may be written as soon as x[k] is known
  bool singletons_diagonal_ = false;  // that, and no F: the rows are independent
  std::vector<SingletonRow> singleton_rows_;
  mutable std::vector<double> x_;  // solve work vector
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
  // Factor afresh with new pivots (a snapshot's restore after a residual fallback).
  void factorAfresh();
  void setResidualFallbacks(int n) { fallbacks_ = n; }
  // Solves A x = b in place. No allocation.
  void solve(double* b) {
    if (check_next_)
      solveChecked(b);
    else
      klu_.solve(b);
  }
  // KluSolver::SolveMethod::kFast (default) or kKlu (klu_solve, the reference).
  void setSolveMethod(KluSolver::SolveMethod m) { klu_.setSolveMethod(m); }
  const KluSolver& solver() const { return klu_; }
  // The next solve is the checked one (after a (re)factorisation), which a fused step must leave
  // to solve().
  bool checkPending() const { return check_next_; }

  int factorizations() const { return klu_.factorizations(); }
  int refactorizations() const { return klu_.refactorizations(); }
  int residualFallbacks() const { return fallbacks_; }
  double lastCheckedResidual() const { return last_residual_; }

 private:
  double relativeResidual(const double* x) const;
  void solveChecked(double* b);  // the first solve after a (re)factorisation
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
