// ZIP loads (network/zip_load.h): the power drawn against the ZIP law, the fall-back to constant
// impedance below v_min, stability at a bolted fault, snapshots, no allocation per step.
#include "network/zip_load.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <memory>

#include "network/network.h"
#include "network/solver.h"
#include "tests/support/alloc_counter.h"

namespace mg::net {
namespace {

constexpr double kF = 50.0, kVll = 400.0, kDt = 10e-6;
constexpr double kP0 = 3e3, kQ0 = 1e3;

struct Rig {
  std::unique_ptr<Network> net;
  ThreePhaseSource* src = nullptr;
  ZipLoad* zip = nullptr;
  SwitchGroup* fault = nullptr;
};

// A source (stiff unless given an impedance) at v_pu of 400 V feeding the ZIP load at bus b.
Rig rig(const ZipParams& z, double v_pu, double r_src = 1e-6, double l_src = 0.0,
        LoadArrangement a = LoadArrangement::kParallel) {
  Rig r;
  r.net = std::make_unique<Network>(kDt);
  r.net->addBus("b");
  r.src = r.net->addSource("grid", "b", SourceParams{v_pu * kVll, kF, 0.0, r_src, l_src});
  LoadParams lp{kP0, kQ0, kVll, kF, LoadConnection::kStarGrounded, a, 0.0};
  lp.has_zip = true;
  lp.zip = z;
  r.zip = r.net->addLoad("ld", "b", lp);
  FaultParams fp;
  fp.kind = FaultParams::Kind::kThreePhaseGround;
  fp.phases = "abc";
  fp.r_fault_ohm = 1e-3;
  r.fault = r.net->addFault("flt", "b", fp);
  return r;
}

// P and Q into the bus from the source over the next whole cycle (the load's, less the source's
// own resistance's negligible loss at r = 1 uohm).
struct Pq {
  double p_W = 0.0, q_var = 0.0;
};
Pq measure(Solver& s, const Rig& r) {
  const int n = static_cast<int>(std::llround(1.0 / kF / kDt));
  const Nodes3 b = r.net->bus("b").nodes;
  Pq m;
  for (int k = 0; k < n; ++k) {
    s.step();
    const Vec3 v(s.voltage(b[0]), s.voltage(b[1]), s.voltage(b[2]));
    const Vec3 i = r.src->current();
    m.p_W += v.dot(i);
    m.q_var +=
        ((v[1] - v[2]) * i[0] + (v[2] - v[0]) * i[1] + (v[0] - v[1]) * i[2]) / std::sqrt(3.0);
  }
  m.p_W /= n;
  m.q_var /= n;
  return m;
}

const ZipParams kMix{0.3, 0.3, 0.4, 0.7};

double law(const ZipParams& z, double x) { return z.z * x * x + z.i * x + z.p; }

// The lag's error: i_comp uses the nominal current extrapolated by the recurrence of a sinusoid
// at f0, 2 cos(w0 dt) i(n) - i(n-1), exact at the source's 50 Hz; the window rms is exact (2000
// steps a cycle). Measured within 6.3e-7 of P0 of the law (5e-6 with the linear extrapolation
// 2 i(n) - i(n-1), whose error is (w dt)^2 = 1e-5 of the current). Tolerance 2e-6 of P0.
TEST(ZipLoad, DrawsTheZipLawAt09And10And11Pu) {
  for (const double x : {0.9, 1.0, 1.1}) {
    Rig r = rig(kMix, x);
    Solver s(*r.net);
    s.runUntil(0.1);
    const Pq m = measure(s, r);
    std::printf("ZIP at %.1f pu: P = %.4f W (law %.4f), Q = %.4f var (law %.4f)\n", x, m.p_W,
                kP0 * law(kMix, x), m.q_var, kQ0 * law(kMix, x));
    EXPECT_NEAR(m.p_W, kP0 * law(kMix, x), 2e-6 * kP0) << x;
    EXPECT_NEAR(m.q_var, kQ0 * law(kMix, x), 2e-6 * kP0) << x;
  }
}

TEST(ZipLoad, SeriesArrangementFollowsTheLawToo) {
  Rig r = rig(kMix, 0.9, 1e-6, 0.0, LoadArrangement::kSeries);
  Solver s(*r.net);
  s.runUntil(0.1);
  const Pq m = measure(s, r);
  EXPECT_NEAR(m.p_W, kP0 * law(kMix, 0.9), 2e-6 * kP0);
  EXPECT_NEAR(m.q_var, kQ0 * law(kMix, 0.9), 2e-6 * kP0);
}

// Below v_min the I and P parts are impedances at k(v_min): P = P0 k(v_min) (V/V0)^2.
TEST(ZipLoad, BelowVminIsConstantImpedanceAtTheFactorOfVmin) {
  const double k_min = kMix.z + kMix.i / 0.7 + kMix.p / (0.7 * 0.7);
  for (const double x : {0.5, 0.3}) {
    Rig r = rig(kMix, x);
    Solver s(*r.net);
    s.runUntil(0.1);
    const Pq m = measure(s, r);
    std::printf("ZIP at %.1f pu: P = %.4f W (impedance at k(0.7) %.4f)\n", x, m.p_W,
                kP0 * k_min * x * x);
    EXPECT_NEAR(m.p_W, kP0 * k_min * x * x, 2e-5 * kP0) << x;
    EXPECT_NEAR(m.q_var, kQ0 * k_min * x * x, 2e-5 * kP0) << x;
  }
}

// A bolted three-phase fault at the load's bus behind a 0.05 ohm + 0.5 mH source, a pure
// constant-power load: under the fault the window's V falls below v_min, k freezes at
// k(v_min) = 1/0.49, the impedance the legs have in the matrix, and the compensation is exactly 0
// (the load is a constant impedance, its current bounded by the faulted voltage); over 20 cycles
// of fault nothing grows; after clearing the load draws its power again. (With the legs at their
// nominal impedance and a compensation adding (k - 1) i_nom, this case diverged 4 ms after the
// clearing: the source's companion impedance 2L/dt = 100 ohm against the leg's 53 ohm closes a
// loop of gain 3 (k - 1) 100 || 53 / 53 = 2 per step. The legs at k(v_min) make every
// compensation a current given back, -(1 - k/k(v_min)) i, whose loop gain is below 1 for any
// passive network beside the leg.)
TEST(ZipLoad, StableAtABoltedFaultAndRecovers) {
  const ZipParams pure_p{0.0, 0.0, 1.0, 0.7};
  Rig r = rig(pure_p, 1.0, 0.05, 0.5e-3);
  Solver s(*r.net);
  s.runUntil(0.1);
  const Pq before = measure(s, r);
  r.fault->command(true);
  s.runUntil(0.14);
  const Nodes3 b = r.net->bus("b").nodes;
  auto peaks = [&](double t_end) {
    std::array<double, 2> m{0.0, 0.0};  // |i_comp|, |v_bus|
    while (s.t_s() < t_end - 0.5 * kDt) {
      s.step();
      for (int j = 0; j < r.zip->legs(); ++j) {
        m[0] = std::max(m[0], std::abs(r.zip->compensation(j)));
        m[1] = std::max(m[1], std::abs(s.voltage(b[j])));
      }
    }
    return m;
  };
  const auto early = peaks(0.16);
  s.runUntil(0.5);
  const auto late = peaks(0.52);
  std::printf("ZIP at a fault: compensation %.3e A, bus voltage peak %.3e V early, %.3e V late\n",
              late[0], early[1], late[1]);
  EXPECT_EQ(early[0], 0.0);
  EXPECT_EQ(late[0], 0.0);
  EXPECT_LE(late[1], early[1]);
  for (int j = 0; j < r.zip->legs(); ++j) EXPECT_EQ(r.zip->legFactor(j), 1.0 / 0.49);
  r.fault->command(false);
  s.runUntil(0.7);
  const Pq after = measure(s, r);
  std::printf("ZIP after clearing: P %.4f W (before %.4f W)\n", after.p_W, before.p_W);
  // A constant-power load draws P0 and Q0 at any voltage above v_min: to the lag's 2e-5, and the
  // 1e-5 the dc offsets of the zero start (their L/R of seconds behind 0.05 ohm) still add.
  for (const Pq& m : {before, after}) {
    EXPECT_NEAR(m.p_W, kP0, 3e-5 * kP0);
    EXPECT_NEAR(m.q_var, kQ0, 3e-5 * kP0);
  }
}

// A weak source (5 ohm + 5 mH: its companion impedance 2L/dt = 1000 ohm, twenty times the leg's),
// the pure constant-power load at about 0.9 pu: the compensation's loop stays stable (bounded,
// settled P).
TEST(ZipLoad, StableBehindAWeakSource) {
  Rig r = rig(ZipParams{0.0, 0.0, 1.0, 0.7}, 1.0, 5.0, 5e-3);
  Solver s(*r.net);
  s.runUntil(1.0);  // the zero start's dc offsets decay with L/R = 54 ms
  const Pq a = measure(s, r);
  s.runUntil(1.5);
  const Pq b = measure(s, r);
  std::printf("ZIP behind a weak source: P %.4f W then %.4f W\n", a.p_W, b.p_W);
  EXPECT_NEAR(a.p_W, b.p_W, 1e-6 * kP0);
  EXPECT_NEAR(b.p_W, kP0, 2e-5 * kP0);
  EXPECT_NEAR(b.q_var, kQ0, 2e-5 * kP0);
}

// From the zero state the window fills over a cycle with k = 1, then the law applies.
TEST(ZipLoad, FactorIsOneUntilTheWindowHoldsACycle) {
  Rig r = rig(kMix, 0.9);
  Solver s(*r.net);
  s.runUntil(0.015);
  EXPECT_EQ(r.zip->legFactor(0), 1.0);
  s.runUntil(0.1);
  EXPECT_NEAR(r.zip->legFactor(0), law(kMix, 0.9) / 0.81, 1e-6);
}

TEST(ZipLoad, SnapshotContinuesBitIdentically) {
  Rig a = rig(kMix, 0.9, 0.05, 0.5e-3);
  Solver sa(*a.net);
  sa.runUntil(0.05);
  StateWriter w;
  sa.saveState(w);
  Rig b = rig(kMix, 0.9, 0.05, 0.5e-3);
  Solver sb(*b.net);
  StateReader rd(w.buffer().data(), w.buffer().size());
  sb.restoreState(rd);
  a.fault->command(true);
  b.fault->command(true);
  const Nodes3 n = a.net->bus("b").nodes;
  for (int k = 0; k < 3000; ++k) {
    sa.step();
    sb.step();
    for (int ph = 0; ph < 3; ++ph) ASSERT_EQ(sa.voltage(n[ph]), sb.voltage(n[ph])) << k;
  }
}

// The ZIP element's work is serial (beginStep on the calling thread, after the fused phase): any
// thread count gives the same bits.
TEST(ZipLoad, BitIdenticalForAnyThreadCount) {
  Rig a = rig(kMix, 0.9, 0.05, 0.5e-3);
  Rig b = rig(kMix, 0.9, 0.05, 0.5e-3);
  SolverOptions two;
  two.threads = 2;
  two.adaptive_threads = false;
  Solver sa(*a.net);
  Solver sb(*b.net, two);
  const Nodes3 n = a.net->bus("b").nodes;
  for (int k = 0; k < 6000; ++k) {
    if (k == 3000) {
      a.fault->command(true);
      b.fault->command(true);
    }
    sa.step();
    sb.step();
    for (int ph = 0; ph < 3; ++ph) ASSERT_EQ(sa.voltage(n[ph]), sb.voltage(n[ph])) << k;
  }
}

TEST(ZipLoad, StepLoopDoesNotAllocate) {
  Rig r = rig(kMix, 0.9);
  Solver s(*r.net);
  s.runUntil(0.03);
  const auto before = test::allocationCount();
  for (int k = 0; k < 1000; ++k) s.step();
  EXPECT_EQ(test::allocationCount(), before);
}

TEST(ZipLoad, PeriodNotAWholeNumberOfStepsErrsBelowDtOverT) {
  // dt = 7 us: T/dt = 2857.14; the fractional weight leaves V^2 within dt/T (3.5e-4).
  Network net(7e-6);
  net.addBus("b");
  net.addSource("grid", "b", SourceParams{0.9 * kVll, kF, 0.0, 1e-6, 0.0});
  LoadParams lp{kP0, kQ0, kVll, kF, LoadConnection::kStarGrounded, LoadArrangement::kParallel, 0.0};
  lp.has_zip = true;
  lp.zip = kMix;
  ZipLoad* z = net.addLoad("ld", "b", lp);
  Solver s(net);
  double worst = 0.0;
  s.runUntil(0.05);
  while (s.t_s() < 0.09) {
    s.step();
    const double v = z->legRms(0) / (0.9 * kVll / std::sqrt(3.0));
    worst = std::max(worst, std::abs(v * v - 1.0));
  }
  std::printf("rms window at T/dt = 2857.14: |V^2/V^2_true - 1| <= %.3e\n", worst);
  EXPECT_LT(worst, 7e-6 * kF);
}

}  // namespace
}  // namespace mg::net
