#include "network/sparse.h"

#include <gtest/gtest.h>

#include "core/error.h"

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

}  // namespace
}  // namespace mg::net
