#include "network/sparse.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <map>
#include <numeric>
#include <random>
#include <utility>
#include <vector>

#include "core/error.h"
#include "tests/support/alloc_counter.h"

namespace mg::net {
namespace {

TEST(SparseMatrix, BuildsCscAndSumsDuplicateStamps) {
  SparseMatrix a;
  MatrixStamper& g = a.beginRecord();
  g.conductance(0, 1, 2.0);
  g.conductance(1, kGround, 3.0);
  g.add(0, 0, 1.0);  // duplicate of (0,0)
  a.build(2);
  EXPECT_EQ(a.nonZeros(), 4);
  const double x[2] = {1.0, 2.0};
  double y[2];
  a.multiply(x, y);
  // [[3, -2], [-2, 5]] * [1, 2]
  EXPECT_DOUBLE_EQ(y[0], 3.0 - 4.0);
  EXPECT_DOUBLE_EQ(y[1], -2.0 + 10.0);
  EXPECT_DOUBLE_EQ(a.normInf(), 7.0);
}

TEST(SparseMatrix, RestampKeepsPatternAndReplacesValues) {
  SparseMatrix a;
  auto stamp = [](MatrixStamper& g, double gsw) {
    g.conductance(0, kGround, 1.0);
    g.conductance(0, 1, gsw);
    g.conductance(1, kGround, 1.0);
  };
  stamp(a.beginRecord(), 1e-8);
  a.build(2);
  const auto pattern = a.rowIdx();
  stamp(a.beginRestamp(), 1e4);
  a.endRestamp();
  EXPECT_EQ(a.rowIdx(), pattern);
  EXPECT_DOUBLE_EQ(a.values()[0], 1.0 + 1e4);
}

TEST(SparseMatrixDeathTest, RestampWithAnotherPatternIsABug) {
  SparseMatrix a;
  a.beginRecord().conductance(0, 1, 1.0);
  a.build(2);
  EXPECT_DEATH(
      {
        a.beginRestamp().add(0, 0, 1.0);
        a.beginRestamp().add(1, 0, 1.0);  // (1,0) where (0,0) was recorded
      },
      "assertion failed");
}

// A refactor keeps the pivot order of the first factorisation. Here the first matrix is
// factored with a large (0,0) pivot; the new values make that pivot tiny, so the refactored
// factors are inaccurate. The residual guard must notice and factor afresh.
TEST(LinearSystem, ResidualGuardRecoversFromABadRefactor) {
  LinearSystem sys;
  double a00 = 1.0;
  auto stamp = [&](MatrixStamper& g) {
    g.add(0, 0, a00);
    g.add(0, 1, 1.0);
    g.add(1, 0, 1.0);
    g.add(1, 1, 1.0 + 1e-3);
  };
  stamp(sys.matrix().beginRecord());
  sys.matrix().build(2);
  sys.initialise(1e-12);
  double b[2] = {1.0, 2.0};
  sys.solve(b);
  EXPECT_EQ(sys.residualFallbacks(), 0);

  a00 = 1e-19;
  stamp(sys.matrix().beginRestamp());
  sys.matrix().endRestamp();
  sys.refactor();
  double x[2] = {1.0, 2.0};
  sys.solve(x);
  EXPECT_EQ(sys.residualFallbacks(), 1);
  EXPECT_EQ(sys.factorizations(), 2);
  // Exact solution of [[~0, 1], [1, 1.001]] x = [1, 2]: x1 = 1, x0 = 2 - 1.001.
  EXPECT_NEAR(x[1], 1.0, 1e-12);
  EXPECT_NEAR(x[0], 2.0 - 1.001, 1e-12);
  EXPECT_LE(sys.lastCheckedResidual(), 1e-12);
}

TEST(LinearSystem, SingularNetworkIsReported) {
  LinearSystem sys;
  sys.matrix().beginRecord().conductance(0, 1, 1.0);  // floating pair, no path to ground
  sys.matrix().build(2);
  EXPECT_THROW(sys.initialise(), NumericalError);
}

// The error names the column (node) KLU found without a pivot, so the caller can name the node,
// its element and where it is in the case file.
TEST(LinearSystem, SingularNetworkNamesTheColumnWithoutAPivot) {
  LinearSystem sys;
  // Nodes 0 and 2 are grounded; 1 and 3 float together.
  MatrixStamper& g = sys.matrix().beginRecord();
  g.conductance(0, -1, 1.0);
  g.conductance(2, -1, 2.0);
  g.conductance(1, 3, 1.0);
  sys.matrix().build(4);
  try {
    sys.initialise();
    FAIL() << "factored a singular matrix";
  } catch (const SingularMatrixError& e) {
    EXPECT_TRUE(e.column() == 1 || e.column() == 3) << e.column();
  }
}

// ---------------------------------------------------------------------------------------------
// The fast solve (repacked klu_extract factors) against klu_solve.

using Triplets = std::map<std::pair<int, int>, double>;

void record(SparseMatrix& a, const Triplets& t, int n) {
  MatrixStamper& g = a.beginRecord();
  for (const auto& [rc, v] : t) g.add(rc.first, rc.second, v);
  a.build(n);
}

void restamp(SparseMatrix& a, const Triplets& t) {
  MatrixStamper& g = a.beginRestamp();
  for (const auto& [rc, v] : t) g.add(rc.first, rc.second, v);
  a.endRestamp();
}

// The 3-phase block chain of the 1000-inverter benchmark: `buses` buses, full 3x3 coupling.
Triplets blockChain(int buses) {
  Triplets m;
  for (int b = 0; b < buses; ++b) {
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        m[{3 * b + i, 3 * b + j}] += (i == j ? 10.0 : 1.0);
        if (b + 1 < buses) {
          m[{3 * b + i, 3 * (b + 1) + j}] -= (i == j ? 4.0 : 0.5);
          m[{3 * (b + 1) + i, 3 * b + j}] -= (i == j ? 4.0 : 0.5);
        }
      }
    }
  }
  return m;
}

// Random unsymmetric pattern, strictly diagonally dominant by rows, then rows scaled over six
// decades (so KLU's row scaling Rs matters) and the diagonal moved off the diagonal by a
// random row permutation (so partial pivoting and BTF have work to do).
Triplets randomDominant(int n, std::uint32_t seed, double density) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> val(-1.0, 1.0), unit(0.0, 1.0), dec(-3.0, 3.0);
  std::vector<int> perm(n);
  std::iota(perm.begin(), perm.end(), 0);
  std::shuffle(perm.begin(), perm.end(), rng);
  Triplets m;
  for (int i = 0; i < n; ++i) {
    double off = 0.0;
    std::vector<std::pair<int, double>> row;
    for (int j = 0; j < n; ++j) {
      if (j == i || unit(rng) > density) continue;
      const double v = val(rng);
      row.emplace_back(j, v);
      off += std::abs(v);
    }
    row.emplace_back(i, (off + 0.5 + unit(rng)) * (val(rng) < 0 ? -1.0 : 1.0));
    const double scale = std::pow(10.0, dec(rng));
    for (const auto& [j, v] : row) m[{perm[i], j}] = v * scale;
  }
  return m;
}

std::vector<double> randomRhs(int n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> val(-1.0, 1.0);
  std::vector<double> b(n);
  for (double& v : b) v = val(rng);
  return b;
}

double maxAbs(const std::vector<double>& v) {
  double m = 0.0;
  for (double x : v) m = std::max(m, std::abs(x));
  return m;
}

// Normwise backward error of x: ||b - A x|| / (||A|| ||x|| + ||b||), infinity norms.
double backwardError(const SparseMatrix& a, const std::vector<double>& x,
                     const std::vector<double>& b) {
  std::vector<double> ax(a.size());
  a.multiply(x.data(), ax.data());
  double r = 0.0;
  for (int i = 0; i < a.size(); ++i) r = std::max(r, std::abs(ax[i] - b[i]));
  return r / (a.normInf() * maxAbs(x) + maxAbs(b));
}

// Solves with both paths on the current factors; returns max|fast - klu| / max|klu|. The klu
// answer must solve A x = b (so the reference is not vacuous) and the fast one as well as it
// (backward error at most 4 times klu_solve's, or 1e-13, both far below the 1e-9 of the
// solver's own residual check): the fast path multiplies by
// reciprocals where klu_solve divides, so the two differ by rounding, which the substitution
// carries forward (the condition number times a few ulp; the callers' bound, 1e-10 relative, is
// far above that and far below any real error).
double compareSolves(const KluSolver& klu, const SparseMatrix& a, const std::vector<double>& b) {
  const int n = a.size();
  std::vector<double> x_klu = b, x_fast = b;
  klu.solveKlu(x_klu.data());
  klu.solveFast(x_fast.data());
  const double klu_error = backwardError(a, x_klu, b);
  EXPECT_LE(klu_error, 1e-10);
  EXPECT_LE(backwardError(a, x_fast, b), std::max(4.0 * klu_error, 1e-13));
  double d = 0.0;
  for (int i = 0; i < n; ++i) d = std::max(d, std::abs(x_fast[i] - x_klu[i]));
  const double scale = maxAbs(x_klu);
  return scale > 0.0 ? d / scale : d;
}

void expectFastMatchesKlu(const Triplets& t, int n, int rhs_seed = 7) {
  SparseMatrix a;
  record(a, t, n);
  KluSolver klu;
  klu.analyze(a);
  klu.factor(a);
  for (std::uint32_t s = 0; s < 3; ++s)
    EXPECT_LE(compareSolves(klu, a, randomRhs(n, rhs_seed + s)), 1e-10) << "n " << n;
}

TEST(KluSolverFast, BlockChainOfTheInverterBenchmark) {
  const Triplets t = blockChain(200);
  SparseMatrix a;
  record(a, t, 600);
  KluSolver klu;
  klu.analyze(a);
  klu.factor(a);
  EXPECT_EQ(klu.blocks(), 1);
  EXPECT_EQ(klu.offBlockNonZeros(), 0);
  EXPECT_GT(klu.factorNonZeros(), 2 * 600);
  for (std::uint32_t s = 0; s < 3; ++s) EXPECT_LE(compareSolves(klu, a, randomRhs(600, s)), 1e-10);
}

TEST(KluSolverFast, RandomDiagonallyDominantUnsymmetric) {
  for (int n : {1, 2, 3, 10, 200}) {
    for (std::uint32_t seed = 1; seed <= 4; ++seed) {
      const double density = n <= 10 ? 0.5 : 0.03;
      expectFastMatchesKlu(randomDominant(n, seed * 101 + n, density), n, seed);
    }
  }
}

// Block upper triangular after a hidden symmetric permutation: BTF finds several diagonal
// blocks (including singletons) and the coupling above them ends up in F.
Triplets reducible(std::uint32_t seed, std::vector<int> sizes, int* n_out) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> val(-1.0, 1.0), unit(0.0, 1.0);
  std::vector<int> start{0};
  for (int s : sizes) start.push_back(start.back() + s);
  const int n = start.back();
  std::vector<int> perm(n);
  std::iota(perm.begin(), perm.end(), 0);
  std::shuffle(perm.begin(), perm.end(), rng);
  Triplets m;
  for (std::size_t b = 0; b < sizes.size(); ++b) {
    for (int i = start[b]; i < start[b + 1]; ++i) {
      // Irreducible diagonal block: a dense one; strong diagonal.
      for (int j = start[b]; j < start[b + 1]; ++j)
        m[{perm[i], perm[j]}] = (i == j ? 4.0 * sizes[b] : 0.0) + val(rng);
      // Coupling to later blocks only (upper block triangle).
      for (int j = start[b + 1]; j < n; ++j)
        if (unit(rng) < 0.3) m[{perm[i], perm[j]}] = 3.0 * val(rng);
    }
  }
  *n_out = n;
  return m;
}

TEST(KluSolverFast, ReducibleMatrixWithSeveralBtfBlocks) {
  int n = 0;
  const Triplets t = reducible(5, {3, 1, 4, 1, 1, 6, 2}, &n);
  SparseMatrix a;
  record(a, t, n);
  KluSolver klu;
  klu.analyze(a);
  klu.factor(a);
  EXPECT_EQ(klu.blocks(), 7);
  EXPECT_GT(klu.offBlockNonZeros(), 0);
  for (std::uint32_t s = 0; s < 4; ++s) EXPECT_LE(compareSolves(klu, a, randomRhs(n, s)), 1e-10);
}

TEST(KluSolverFast, RefactorWithChangedValues) {
  auto scaled = [](Triplets t, std::uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> f(0.5, 2.0);
    for (auto& [rc, v] : t) v *= (rc.first == rc.second ? 2.0 : 1.0) * f(rng);
    return t;
  };
  int n = 0;
  const Triplets red = reducible(9, {2, 5, 1, 3}, &n);
  for (const auto& [t0, size] : {std::pair{blockChain(20), 60}, std::pair{red, n},
                                 std::pair{randomDominant(50, 3, 0.1), 50}}) {
    SparseMatrix a;
    record(a, t0, size);
    KluSolver klu;
    klu.analyze(a);
    klu.factor(a);
    const std::vector<double> b = randomRhs(size, 11);
    std::vector<double> x0 = b;
    klu.solveFast(x0.data());
    for (std::uint32_t round = 1; round <= 3; ++round) {
      restamp(a, scaled(t0, round));
      const std::int64_t before = test::allocationCount();
      klu.refactor(a);  // re-extracts into the existing arrays
      EXPECT_EQ(test::allocationCount(), before);
      EXPECT_LE(compareSolves(klu, a, b), 1e-10);
      std::vector<double> x = b;
      klu.solveFast(x.data());
      EXPECT_GT(std::abs(x[0] - x0[0]) + std::abs(x[size - 1] - x0[size - 1]), 1e-6)
          << "the fast path still uses the old factors";
    }
    EXPECT_EQ(klu.refactorizations(), 3);
  }
}

TEST(KluSolverFast, OneByOneAndDiagonalSystems) {
  expectFastMatchesKlu(Triplets{{{0, 0}, 3.7}}, 1);
  {
    SparseMatrix a;
    record(a, Triplets{{{0, 0}, -0.25}}, 1);
    KluSolver klu;
    klu.analyze(a);
    klu.factor(a);
    double b = 2.0;
    klu.solveFast(&b);
    EXPECT_DOUBLE_EQ(b, -8.0);
  }
  Triplets diag;
  for (int i = 0; i < 40; ++i) diag[{i, i}] = std::pow(10.0, (i % 13) - 6) * (i % 2 ? -1.0 : 1.0);
  SparseMatrix a;
  record(a, diag, 40);
  KluSolver klu;
  klu.analyze(a);
  klu.factor(a);
  EXPECT_EQ(klu.blocks(), 40);
  const std::vector<double> b = randomRhs(40, 3);
  std::vector<double> x = b;
  klu.solveFast(x.data());
  for (int i = 0; i < 40; ++i) {
    const double want = b[i] / diag[{i, i}];
    EXPECT_NEAR(x[i], want, 1e-14 * std::abs(want)) << i;
  }
  EXPECT_LE(compareSolves(klu, a, b), 1e-10);
}

// ---------------------------------------------------------------------------------------------
// Every BTF block 1x1: solveFast() takes the flat singleton loop, which must give the bits of
// the per-block loops (solveBlocks()), including -0, inf and NaN.

bool sameBits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

// Right-hand sides that matter for the singleton loop's `acc - 0 * acc` term: zeros of both
// signs, inf, NaN, subnormals, besides random values.
std::vector<std::vector<double>> specialRhs(int n) {
  std::vector<std::vector<double>> out;
  for (std::uint32_t s = 0; s < 3; ++s) out.push_back(randomRhs(n, 40 + s));
  constexpr double kInf = std::numeric_limits<double>::infinity();
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  constexpr double kTiny = std::numeric_limits<double>::denorm_min();
  const double specials[] = {0.0, -0.0, kInf, -kInf, kNaN, kTiny, 1e300};
  for (double v : specials) out.push_back(std::vector<double>(n, v));
  for (int k = 0; k < n; ++k) {  // one special entry among ordinary ones
    std::vector<double> b = randomRhs(n, 77 + k);
    b[k] = specials[k % 7];
    out.push_back(b);
  }
  return out;
}

void expectSingletonsMatchBlocks(const Triplets& t, int n, bool want_singletons) {
  SparseMatrix a;
  record(a, t, n);
  KluSolver klu;
  klu.analyze(a);
  klu.factor(a);
  ASSERT_EQ(klu.allBlocksOneByOne(), want_singletons);
  if (want_singletons) {
    EXPECT_EQ(klu.blocks(), n);
  }
  for (const auto& b : specialRhs(n)) {
    std::vector<double> x_fast = b, x_blocks = b;
    klu.solveFast(x_fast.data());
    klu.solveBlocks(x_blocks.data());
    EXPECT_TRUE(sameBits(x_fast, x_blocks)) << "n " << n << ", b[0] " << b[0];
  }
  EXPECT_LE(compareSolves(klu, a, randomRhs(n, 5)), 1e-10);
}

// A triangular matrix hidden behind random row and column permutations: BTF makes every block
// 1x1 and puts the off-diagonal entries into F. Row-only permutations make b[q[k]] an entry a
// later row still reads, so both variants of the loop (scatter at once or at the end) run.
Triplets hiddenTriangular(int n, std::uint32_t seed, double density, bool permute_columns) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> val(-1.0, 1.0), unit(0.0, 1.0), dec(-3.0, 3.0);
  std::vector<int> pr(n), pc(n);
  std::iota(pr.begin(), pr.end(), 0);
  std::iota(pc.begin(), pc.end(), 0);
  std::shuffle(pr.begin(), pr.end(), rng);
  if (permute_columns) std::shuffle(pc.begin(), pc.end(), rng);
  Triplets m;
  for (int i = 0; i < n; ++i) {
    m[{pr[i], pc[i]}] = (1.0 + unit(rng)) * std::pow(10.0, dec(rng)) * (val(rng) < 0 ? -1.0 : 1.0);
    for (int j = i + 1; j < n; ++j)
      if (unit(rng) < density) m[{pr[i], pc[j]}] = val(rng);
  }
  return m;
}

TEST(KluSolverSingletons, DiagonalMatchesTheBlockLoopsBitForBit) {
  for (int n : {1, 2, 3, 7, 40}) {
    Triplets diag;
    for (int i = 0; i < n; ++i) diag[{i, i}] = std::pow(10.0, (i % 13) - 6) * (i % 2 ? -1.0 : 1.0);
    expectSingletonsMatchBlocks(diag, n, true);
  }
}

TEST(KluSolverSingletons, PermutedDiagonalMatchesTheBlockLoopsBitForBit) {
  for (std::uint32_t seed = 1; seed <= 5; ++seed)
    for (int n : {2, 3, 9})
      expectSingletonsMatchBlocks(hiddenTriangular(n, seed, 0.0, seed % 2), n, true);
}

TEST(KluSolverSingletons, TriangularWithOffBlockEntriesMatchesTheBlockLoopsBitForBit) {
  for (std::uint32_t seed = 1; seed <= 6; ++seed) {
    for (int n : {2, 3, 5, 30}) {
      const Triplets t = hiddenTriangular(n, 100 * seed + n, 0.4, seed % 2 == 0);
      expectSingletonsMatchBlocks(t, n, true);
    }
  }
}

TEST(KluSolverSingletons, MixedBlockSizesTakeTheBlockLoops) {
  int n = 0;
  const Triplets t = reducible(5, {3, 1, 4, 1, 1, 6, 2}, &n);
  expectSingletonsMatchBlocks(t, n, false);
  const Triplets one_big = reducible(6, {1, 1, 2, 1}, &n);
  expectSingletonsMatchBlocks(one_big, n, false);
}

// The singleton loop's differences from klu_solve: it multiplies by the reciprocals of the scale
// factor and of the diagonal where klu_solve divides, and first subtracts 0 * x (the neighbour
// term of its block loops). On ordinary values both agree to a few ulp per entry.
TEST(KluSolverSingletons, AgreesWithKluSolveToAFewUlpOnOrdinaryValues) {
  const Triplets t = hiddenTriangular(12, 9, 0.3, true);
  SparseMatrix a;
  record(a, t, 12);
  KluSolver klu;
  klu.analyze(a);
  klu.factor(a);
  ASSERT_TRUE(klu.allBlocksOneByOne());
  for (std::uint32_t s = 0; s < 5; ++s) {
    std::vector<double> x_fast = randomRhs(12, s), x_klu = x_fast;
    klu.solveFast(x_fast.data());
    klu.solveKlu(x_klu.data());
    for (int i = 0; i < 12; ++i)
      EXPECT_LE(std::abs(x_fast[i] - x_klu[i]), 1e-14 * std::abs(x_klu[i])) << s << " " << i;
  }
}

TEST(KluSolverSingletons, RefactorUpdatesTheRowsWithoutAllocating) {
  const Triplets t0 = hiddenTriangular(10, 3, 0.3, true);
  SparseMatrix a;
  record(a, t0, 10);
  KluSolver klu;
  klu.analyze(a);
  klu.factor(a);
  ASSERT_TRUE(klu.allBlocksOneByOne());
  const std::vector<double> b = randomRhs(10, 2);
  std::vector<double> x0 = b;
  klu.solveFast(x0.data());
  Triplets t1 = t0;
  for (auto& [rc, v] : t1) v *= 1.5 + 0.01 * rc.first;
  restamp(a, t1);
  const std::int64_t before = test::allocationCount();
  klu.refactor(a);
  EXPECT_EQ(test::allocationCount(), before);
  std::vector<double> x = b, x_blocks = b;
  klu.solveFast(x.data());
  klu.solveBlocks(x_blocks.data());
  EXPECT_TRUE(sameBits(x, x_blocks));
  EXPECT_FALSE(sameBits(x, x0)) << "the singleton loop still uses the old factors";
  EXPECT_LE(compareSolves(klu, a, b), 1e-10);
}

TEST(KluSolverFast, IsTheDefaultAndSolveDoesNotAllocate) {
  LinearSystem sys;
  record(sys.matrix(), blockChain(30), 90);
  sys.initialise();
  EXPECT_EQ(sys.solver().solveMethod(), KluSolver::SolveMethod::kFast);
  std::vector<double> b = randomRhs(90, 1), x_ref = b;
  sys.solver().solveKlu(x_ref.data());
  std::vector<double> x = b;
  sys.solve(x.data());  // the checked first solve
  double d = 0.0;
  for (int i = 0; i < 90; ++i) d = std::max(d, std::abs(x[i] - x_ref[i]));
  EXPECT_LE(d, 1e-12 * maxAbs(x_ref));
  const std::int64_t before = test::allocationCount();
  for (int r = 0; r < 100; ++r) {
    x = b;  // same size: no allocation
    sys.solve(x.data());
    sys.solver().solveFast(x.data());
  }
  EXPECT_EQ(test::allocationCount(), before);
}

TEST(KluSolverFast, KluMethodStillAvailable) {
  LinearSystem sys;
  record(sys.matrix(), randomDominant(25, 4, 0.2), 25);
  sys.setSolveMethod(KluSolver::SolveMethod::kKlu);
  sys.initialise();
  const std::vector<double> b = randomRhs(25, 2);
  std::vector<double> x = b, x_ref = b;
  sys.solve(x.data());
  sys.solver().solveKlu(x_ref.data());
  EXPECT_EQ(x, x_ref);  // the same function on the same factors
}

}  // namespace
}  // namespace mg::net
