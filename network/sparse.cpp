#include "network/sparse.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "core/error.h"

namespace mg::net {

void MatrixStamper::add(NodeId row, NodeId col, double g) {
  if (row < 0 || col < 0) return;
  if (recording_) {
    rows_.push_back(row);
    cols_.push_back(col);
    values_.push_back(g);
    return;
  }
  // A stamp sequence that differs from the recorded one is a bug in an element.
  MG_ASSERT(cursor_ < slot_.size() && rows_[cursor_] == row && cols_[cursor_] == col);
  ax_[slot_[cursor_++]] += g;
}

MatrixStamper& SparseMatrix::beginRecord() {
  stamper_ = MatrixStamper{};
  return stamper_;
}

void SparseMatrix::build(int n) {
  MG_ASSERT(stamper_.recording_);
  n_ = n;
  const std::size_t m = stamper_.rows_.size();
  // Sort stamps by (col, row) to build CSC; duplicates share one slot and are summed.
  std::vector<std::size_t> order(m);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    if (stamper_.cols_[a] != stamper_.cols_[b]) return stamper_.cols_[a] < stamper_.cols_[b];
    return stamper_.rows_[a] < stamper_.rows_[b];
  });
  ap_.assign(n + 1, 0);
  ai_.clear();
  ax_.clear();
  stamper_.slot_.assign(m, -1);
  int last_row = -1, last_col = -1;
  for (std::size_t k : order) {
    const int r = stamper_.rows_[k], c = stamper_.cols_[k];
    MG_ASSERT(r < n && c < n);
    if (r != last_row || c != last_col) {
      ai_.push_back(r);
      ax_.push_back(0.0);
      ++ap_[c + 1];
      last_row = r;
      last_col = c;
    }
    stamper_.slot_[k] = static_cast<int>(ax_.size()) - 1;
    ax_.back() += stamper_.values_[k];
  }
  for (int c = 0; c < n; ++c) ap_[c + 1] += ap_[c];
  row_sums_.assign(n, 0.0);
  stamper_.values_.clear();
  stamper_.values_.shrink_to_fit();
  stamper_.recording_ = false;
}

MatrixStamper& SparseMatrix::beginRestamp() {
  MG_ASSERT(!stamper_.recording_);
  std::fill(ax_.begin(), ax_.end(), 0.0);
  stamper_.cursor_ = 0;
  stamper_.ax_ = ax_.data();
  return stamper_;
}

void SparseMatrix::endRestamp() { MG_ASSERT(stamper_.cursor_ == stamper_.slot_.size()); }

void SparseMatrix::multiply(const double* x, double* y) const {
  std::fill(y, y + n_, 0.0);
  for (int c = 0; c < n_; ++c) {
    const double xc = x[c];
    for (int k = ap_[c]; k < ap_[c + 1]; ++k) y[ai_[k]] += ax_[k] * xc;
  }
}

double SparseMatrix::normInf() const {
  row_sums_.resize(n_);  // sized once at build
  std::fill(row_sums_.begin(), row_sums_.end(), 0.0);
  for (int c = 0; c < n_; ++c)
    for (int k = ap_[c]; k < ap_[c + 1]; ++k) row_sums_[ai_[k]] += std::abs(ax_[k]);
  return row_sums_.empty() ? 0.0 : *std::max_element(row_sums_.begin(), row_sums_.end());
}

KluSolver::KluSolver() {
  klu_defaults(&common_);
  common_.halt_if_singular = 1;
}

KluSolver::~KluSolver() {
  if (numeric_) klu_free_numeric(&numeric_, &common_);
  if (symbolic_) klu_free_symbolic(&symbolic_, &common_);
}

void KluSolver::analyze(const SparseMatrix& a) {
  if (symbolic_) klu_free_symbolic(&symbolic_, &common_);
  n_ = a.size();
  symbolic_ = klu_analyze(n_, const_cast<int*>(a.colPtr().data()),
                          const_cast<int*>(a.rowIdx().data()), &common_);
  if (!symbolic_)
    throw NumericalError("KLU analysis failed (status " + std::to_string(common_.status) + ")");
}

void KluSolver::factor(const SparseMatrix& a) {
  MG_ASSERT(symbolic_ != nullptr);
  if (numeric_) klu_free_numeric(&numeric_, &common_);
  numeric_ = klu_factor(const_cast<int*>(a.colPtr().data()), const_cast<int*>(a.rowIdx().data()),
                        const_cast<double*>(a.values().data()), symbolic_, &common_);
  if (!numeric_ || common_.status != KLU_OK) {
    const int col =
        common_.singular_col >= 0 && common_.singular_col < n_ ? common_.singular_col : -1;
    throw SingularMatrixError(
        "the network matrix is singular (a node without a path to ground through a conductance, "
        "or conductances so far apart that they round each other away); KLU status " +
            std::to_string(common_.status) + ", numerical rank " +
            std::to_string(common_.numerical_rank) + " of " + std::to_string(n_),
        col);
  }
  ++factorizations_;
  extract();
}

void KluSolver::refactor(const SparseMatrix& a) {
  MG_ASSERT(numeric_ != nullptr);
  const int ok =
      klu_refactor(const_cast<int*>(a.colPtr().data()), const_cast<int*>(a.rowIdx().data()),
                   const_cast<double*>(a.values().data()), symbolic_, numeric_, &common_);
  ++refactorizations_;
  if (!ok || common_.status != KLU_OK) {
    const int col =
        common_.singular_col >= 0 && common_.singular_col < n_ ? common_.singular_col : -1;
    throw SingularMatrixError("KLU refactorisation failed (status " +
                                  std::to_string(common_.status) +
                                  "): the network matrix became singular after a topology change",
                              col);
  }
  extract();
}

void KluSolver::extract() {
  const int n = n_;
  if (n == 0) {
    factor_nnz_ = 0;
    block_.assign(1, 0);
    return;
  }
  const int lnz = numeric_->lnz, unz = numeric_->unz, nzoff = numeric_->nzoff;
  const int nblocks = symbolic_->nblocks;
  // resize() keeps the capacity, so a refactor (same sizes) allocates nothing. F gets at least
  // one slot: klu_extract skips F altogether when handed a null array.
  ex_lp_.resize(n + 1);
  ex_li_.resize(lnz);
  ex_lx_.resize(lnz);
  ex_up_.resize(n + 1);
  ex_ui_.resize(unz);
  ex_ux_.resize(unz);
  ex_fp_.resize(n + 1);
  ex_fi_.resize(std::max(nzoff, 1));
  ex_fx_.resize(std::max(nzoff, 1));
  p_.resize(n);
  q_.resize(n);
  rs_.resize(n);
  block_.resize(nblocks + 1);
  const int ok =
      klu_extract(numeric_, symbolic_, ex_lp_.data(), ex_li_.data(), ex_lx_.data(), ex_up_.data(),
                  ex_ui_.data(), ex_ux_.data(), ex_fp_.data(), ex_fi_.data(), ex_fx_.data(),
                  p_.data(), q_.data(), rs_.data(), block_.data(), &common_);
  if (!ok)
    throw NumericalError("KLU factor extraction failed (status " + std::to_string(common_.status) +
                         ")");
  MG_ASSERT(ex_lp_[n] == lnz && ex_up_[n] == unz && ex_fp_[n] == nzoff);
  factor_nnz_ = lnz + unz + nzoff;

  // Lower part, row-wise. klu_solve updates row i of block b first from the F columns of the
  // later blocks (blocks descending, columns ascending within a block), then from the strict-L
  // columns of block b (ascending); the row lists keep exactly that order.
  fill_.assign(n + 1, 0);
  for (int p = 0; p < nzoff; ++p) ++fill_[ex_fi_[p] + 1];
  for (int j = 0; j < n; ++j)
    for (int p = ex_lp_[j]; p < ex_lp_[j + 1]; ++p)
      if (ex_li_[p] != j) ++fill_[ex_li_[p] + 1];
  lp_.resize(n + 1);
  lp_[0] = 0;
  for (int i = 0; i < n; ++i) lp_[i + 1] = lp_[i] + fill_[i + 1];
  lj_.resize(lp_[n]);
  lx_.resize(lp_[n]);
  std::copy(lp_.begin(), lp_.end() - 1, fill_.begin());
  for (int blk = nblocks - 1; blk >= 0; --blk) {
    for (int j = block_[blk]; j < block_[blk + 1]; ++j) {
      for (int p = ex_fp_[j]; p < ex_fp_[j + 1]; ++p) {
        const int pos = fill_[ex_fi_[p]]++;
        lj_[pos] = j;
        lx_[pos] = ex_fx_[p];
      }
    }
  }
  for (int j = 0; j < n; ++j) {
    for (int p = ex_lp_[j]; p < ex_lp_[j + 1]; ++p) {
      const int i = ex_li_[p];
      if (i == j) continue;  // the unit diagonal
      const int pos = fill_[i]++;
      lj_[pos] = j;
      lx_[pos] = ex_lx_[p];
    }
  }

  // Upper part, row-wise: klu_solve's back substitution runs over the columns descending, so
  // row i is updated by its strict-U entries in descending column order.
  udiag_.resize(n);
  std::fill(fill_.begin(), fill_.end(), 0);
  for (int j = 0; j < n; ++j) {
    for (int p = ex_up_[j]; p < ex_up_[j + 1]; ++p) {
      if (ex_ui_[p] == j)
        udiag_[j] = ex_ux_[p];
      else
        ++fill_[ex_ui_[p] + 1];
    }
  }
  up_.resize(n + 1);
  up_[0] = 0;
  for (int i = 0; i < n; ++i) up_[i + 1] = up_[i] + fill_[i + 1];
  uj_.resize(up_[n]);
  ux_.resize(up_[n]);
  std::copy(up_.begin(), up_.end() - 1, fill_.begin());
  for (int j = n - 1; j >= 0; --j) {
    for (int p = ex_up_[j]; p < ex_up_[j + 1]; ++p) {
      const int i = ex_ui_[p];
      if (i == j) continue;
      const int pos = fill_[i]++;
      uj_[pos] = j;
      ux_[pos] = ex_ux_[p];
    }
  }
  lend_.resize(n);
  uend_.resize(n);
  lnear_.resize(n);
  unear_.resize(n);
  for (int i = 0; i < n; ++i) {
    lend_[i] = lp_[i + 1];
    lnear_[i] = 0.0;
    if (lp_[i + 1] > lp_[i] && lj_[lp_[i + 1] - 1] == i - 1) lnear_[i] = lx_[--lend_[i]];
    uend_[i] = up_[i + 1];
    unear_[i] = 0.0;
    if (up_[i + 1] > up_[i] && uj_[up_[i + 1] - 1] == i + 1) unear_[i] = ux_[--uend_[i]];
  }
  x_.resize(n);
  // The solve multiplies by these instead of dividing: a division (13+ cycles) would sit on the
  // back substitution's dependency chain at every node, and the scaling's n divisions are
  // throughput-bound.
  rs_inv_.resize(n);
  udiag_inv_.resize(n);
  for (int i = 0; i < n; ++i) {
    rs_inv_[i] = 1.0 / rs_[i];
    udiag_inv_[i] = 1.0 / udiag_[i];
  }

  // Every block 1x1: then no row has strict L or U entries, nor a neighbour term (an F column
  // lies in a later block, never at i - 1), which is what solveSingletons() relies on.
  singletons_ = nblocks == n;
  for (int i = 0; i < n && singletons_; ++i)
    singletons_ = lend_[i] == lp_[i + 1] && uend_[i] == up_[i] && up_[i + 1] == up_[i] &&
                  lnear_[i] == 0.0 && unear_[i] == 0.0;
  singleton_rows_.resize(singletons_ ? n : 0);
  scatter_in_loop_ = singletons_;
  if (singletons_) {
    // Row k is solved after rows k + 1 .. n - 1 and reads b[p[k]]: b[q[k]] can be written in
    // the same iteration unless a row still to come (j < k) reads that entry.
    std::fill(fill_.begin(), fill_.end(), 0);
    for (int k = 0; k < n; ++k) fill_[p_[k]] = k;  // p^-1
    for (int k = 0; k < n; ++k) {
      singleton_rows_[k] = {p_[k], q_[k], lp_[k], lp_[k + 1], rs_inv_[k], udiag_inv_[k]};
      if (fill_[q_[k]] < k) scatter_in_loop_ = false;
    }
  }
  singletons_diagonal_ = scatter_in_loop_ && lp_[n] == 0;
}

void KluSolver::solveKlu(double* b) const { klu_solve(symbolic_, numeric_, n_, 1, b, &common_); }

// The per-block loops below on 1x1 blocks, operation for operation: x = b[p] * (1 / rs); the F
// entries subtracted in the same order; the L step's `acc -= lnear * prev` is -(0 * 0), which
// changes no value, so it is left out; the U step's `acc -= unear * prev` is acc - 0 * acc
// (prev is the L result of the same row), which turns -0 into +0 and inf into NaN, so it stays;
// then the product with the reciprocal of the U diagonal.
void KluSolver::solveSingletons(double* b) const {
  double* __restrict x = x_.data();
  const SingletonRow* __restrict r = singleton_rows_.data();
  const int* __restrict lj = lj_.data();
  const double* __restrict lx = lx_.data();
  if (singletons_diagonal_) {
    // No F either (a diagonal matrix after permutation): rows independent, x not needed.
    for (int k = n_ - 1; k >= 0; --k) {
      const SingletonRow& s = r[k];
      double acc = b[s.p] * s.rs_inv;
      acc -= 0.0 * acc;
      b[s.q] = acc * s.ud_inv;
    }
    return;
  }
  if (scatter_in_loop_) {
    for (int k = n_ - 1; k >= 0; --k) {
      const SingletonRow& s = r[k];
      double acc = b[s.p] * s.rs_inv;
      for (int q = s.f_begin; q < s.f_end; ++q) acc -= lx[q] * x[lj[q]];
      acc -= 0.0 * acc;
      const double xk = acc * s.ud_inv;
      x[k] = xk;
      b[s.q] = xk;
    }
    return;
  }
  for (int k = n_ - 1; k >= 0; --k) {
    const SingletonRow& s = r[k];
    double acc = b[s.p] * s.rs_inv;
    for (int q = s.f_begin; q < s.f_end; ++q) acc -= lx[q] * x[lj[q]];
    acc -= 0.0 * acc;
    x[k] = acc * s.ud_inv;
  }
  for (int k = 0; k < n_; ++k) b[r[k].q] = x[k];
}

void KluSolver::solveBlocks(double* b) const {
  const int n = n_;
  if (n == 0) return;
  double* __restrict x = x_.data();
  const int* __restrict p = p_.data();
  // x = P (R \ b), by the reciprocals of the scale factors.
  const double* __restrict rsi = rs_inv_.data();
  for (int k = 0; k < n; ++k) x[k] = b[p[k]] * rsi[k];
  const int* __restrict lp = lp_.data();
  const int* __restrict lj = lj_.data();
  const double* __restrict lx = lx_.data();
  const int* __restrict lend = lend_.data();
  const double* __restrict lnear = lnear_.data();
  const int* __restrict up = up_.data();
  const int* __restrict uj = uj_.data();
  const double* __restrict ux = ux_.data();
  const int* __restrict uend = uend_.data();
  const double* __restrict unear = unear_.data();
  const double* __restrict ud = udiag_inv_.data();
  for (int blk = static_cast<int>(block_.size()) - 2; blk >= 0; --blk) {
    const int k1 = block_[blk], k2 = block_[blk + 1];
    // F (later blocks, already solved) and unit-lower L; `prev` is x[i - 1] (the block's first
    // row has no L entry, so its start value is never used).
    double prev = 0.0;
    for (int i = k1; i < k2; ++i) {
      double acc = x[i];
      for (int q = lp[i], e = lend[i]; q < e; ++q) acc -= lx[q] * x[lj[q]];
      acc -= lnear[i] * prev;
      x[i] = acc;
      prev = acc;
    }
    // Upper U, by the reciprocal of its diagonal; `prev` is x[i + 1].
    for (int i = k2 - 1; i >= k1; --i) {
      double acc = x[i];
      for (int q = up[i], e = uend[i]; q < e; ++q) acc -= ux[q] * x[uj[q]];
      acc -= unear[i] * prev;
      prev = acc * ud[i];
      x[i] = prev;
    }
  }
  // b = Q x.
  const int* __restrict qq = q_.data();
  for (int k = 0; k < n; ++k) b[qq[k]] = x[k];
}

double KluSolver::rcond() const {
  klu_rcond(symbolic_, numeric_, &common_);
  return common_.rcond;
}

void LinearSystem::initialise(double residual_tol) {
  tol_ = residual_tol;
  b_copy_.assign(a_.size(), 0.0);
  work_.assign(a_.size(), 0.0);
  klu_.analyze(a_);
  klu_.factor(a_);
  norm_a_ = a_.normInf();
  check_next_ = true;
  fresh_factor_ = true;
}

void LinearSystem::refactor() {
  klu_.refactor(a_);
  norm_a_ = a_.normInf();
  check_next_ = true;
  fresh_factor_ = false;
}

void LinearSystem::factorAfresh() {
  klu_.factor(a_);
  norm_a_ = a_.normInf();
  check_next_ = true;
  fresh_factor_ = true;
}

double LinearSystem::relativeResidual(const double* x) const {
  const int n = a_.size();
  double* ax = const_cast<double*>(work_.data());
  a_.multiply(x, ax);
  double r = 0.0, nx = 0.0, nb = 0.0;
  for (int i = 0; i < n; ++i) {
    r = std::max(r, std::abs(b_copy_[i] - ax[i]));
    nx = std::max(nx, std::abs(x[i]));
    nb = std::max(nb, std::abs(b_copy_[i]));
  }
  const double scale = norm_a_ * nx + nb;
  return scale > 0.0 ? r / scale : r;
}

void LinearSystem::solveChecked(double* b) {
  check_next_ = false;
  const int n = a_.size();
  std::copy(b, b + n, b_copy_.begin());
  klu_.solve(b);
  last_residual_ = relativeResidual(b);
  if (last_residual_ <= tol_ && std::isfinite(last_residual_)) return;
  if (!fresh_factor_) {
    // The refactor's pivot order no longer suits the values: factor afresh.
    ++fallbacks_;
    klu_.factor(a_);
    fresh_factor_ = true;
    std::copy(b_copy_.begin(), b_copy_.end(), b);
    klu_.solve(b);
    last_residual_ = relativeResidual(b);
    if (last_residual_ <= tol_ && std::isfinite(last_residual_)) return;
  }
  throw NumericalError("network solve inaccurate: relative residual " +
                       std::to_string(last_residual_) + " exceeds " + std::to_string(tol_) +
                       " after a fresh factorisation (ill-conditioned network matrix)");
}

}  // namespace mg::net
