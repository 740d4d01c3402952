// One solve of the network matrix on its current factors: klu_solve against KluSolver's own
// substitution on the klu_extract factors (the default). The matrix is the 3-phase block chain
// of the inverter benchmark (N buses of fully coupled 3x3 blocks, one BTF block), N = 1, 20,
// 200, 1200 (3, 60, 600, 3600 nodes). Counters: ns per node and ns per stored factor entry
// (nnz(L) + nnz(U) with diagonals + nnz(F), as KLU counts them).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <map>
#include <utility>
#include <vector>

#include "network/sparse.h"

namespace {

using namespace mg::net;

void buildChain(SparseMatrix& a, int buses) {
  std::map<std::pair<int, int>, double> m;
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
  MatrixStamper& g = a.beginRecord();
  for (const auto& [rc, v] : m) g.add(rc.first, rc.second, v);
  a.build(3 * buses);
}

void solveBench(benchmark::State& state, KluSolver::SolveMethod method) {
  SparseMatrix a;
  buildChain(a, static_cast<int>(state.range(0)));
  KluSolver klu;
  klu.analyze(a);
  klu.factor(a);
  klu.setSolveMethod(method);
  const int n = a.size();
  // A fresh right-hand side each time: solving in place over and over would shrink b into
  // subnormals. The copy (n doubles) is the same for both methods.
  std::vector<double> rhs(n), b(n);
  for (int i = 0; i < n; ++i) rhs[i] = 1.0 + 0.001 * i;
  for (auto _ : state) {
    std::copy(rhs.begin(), rhs.end(), b.begin());
    klu.solve(b.data());
    benchmark::DoNotOptimize(b.data());
    benchmark::ClobberMemory();
  }
  const auto per = benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert;
  state.counters["nodes"] = n;
  state.counters["nnz"] = klu.factorNonZeros();
  state.counters["t_node"] = benchmark::Counter(n, per);
  state.counters["t_nnz"] = benchmark::Counter(klu.factorNonZeros(), per);
}

void BM_KluSolve(benchmark::State& state) { solveBench(state, KluSolver::SolveMethod::kKlu); }
void BM_FastSolve(benchmark::State& state) { solveBench(state, KluSolver::SolveMethod::kFast); }

BENCHMARK(BM_KluSolve)->Arg(1)->Arg(20)->Arg(200)->Arg(1200);
BENCHMARK(BM_FastSolve)->Arg(1)->Arg(20)->Arg(200)->Arg(1200);

}  // namespace

BENCHMARK_MAIN();
