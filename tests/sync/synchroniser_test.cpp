#include "sync/synchroniser.h"

#include <cmath>
#include <cstdint>
#include <cstdio>

#include <gtest/gtest.h>

#include "core/error.h"
#include "sync/droop.h"
#include "tests/sync/sync_test_util.h"

namespace mg::sync {
namespace {

using test::kTwoPi;
constexpr double kTs = 1e-4;

// An island formed by one droop unit with a constant 400 W load (49.8 Hz, 110 V on its own),
// to be closed onto a grid at 50.2 Hz, 60 degrees ahead, 113 V. Closed-form: the local voltage
// is the droop unit's reference.
class Island {
 public:
  Island() : dc_(makeCoeffs(DroopParams{}, kTs)), ds_{rotorAt(0.0, kTwoPi * 49.8)} {
    cmd_ = {110.0, kTwoPi * 49.8, -kTwoPi * 49.8 * kTs};
  }
  // The local voltage at this sample (the last reference advanced to t_n), then the unit's step.
  void localVoltage(double* u) const {
    test::balanced(cmd_.e_V, cmd_.theta_rad + cmd_.w_rad_s * kTs, u);
  }
  void stepUnit(double df, double de) {
    OuterInputs in;
    in.p_W = 400.0;
    in.df_Hz = df;
    in.de_V = de;
    cmd_ = step(dc_, ds_, in);
  }
  const VoltageCommand& command() const { return cmd_; }

 private:
  DroopCoeffs dc_;
  DroopState ds_;
  VoltageCommand cmd_;
};

struct Grid {
  double rms = 113.0, f_Hz = 50.2, theta0 = kTwoPi / 6.0;
  double angle(double t) const { return theta0 + kTwoPi * f_Hz * t; }
};

struct SyncRun {
  PllCoeffs pc = makeCoeffs(PllParams{}, kTs);
  SynchroniserCoeffs sc = makeCoeffs(SynchroniserParams{}, kTs);
  PllState grid_pll = makePllState(pc), local_pll = makePllState(pc);
  SynchroniserState ss;
  Island island;
  Grid grid;
  SynchroniserOutputs out;

  void sample(int n) {
    const double t = n * kTs;
    PllInputs gi, li;
    test::balanced(grid.rms, grid.angle(t), gi.u_V);
    island.localVoltage(li.u_V);
    const PllOutputs go = step(pc, grid_pll, gi), lo = step(pc, local_pll, li);
    out = step(sc, ss, go, lo);
    island.stepUnit(out.df_Hz, out.de_V);
  }
};

// Stated: ready to close within 3 s; at that instant the true angle, frequency and magnitude
// differences are within the closing window (2 degrees, 0.1 Hz, 3 V).
TEST(Synchroniser, BringsAnIslandOntoTheGridWithinStatedTime) {
  SyncRun r;
  int n = 0;
  for (; n < 30000 && !r.out.ready; ++n) r.sample(n);
  ASSERT_TRUE(r.out.ready) << "not ready after 3 s";
  const double t = (n - 1) * kTs;
  const VoltageCommand& c = r.island.command();
  const double dtheta = wrapToPi(r.grid.angle(t) - c.theta_rad);
  const double df = r.grid.f_Hz - c.w_rad_s / kTwoPi;
  const double dv = r.grid.rms - c.e_V;
  std::printf(
      "[ measured ] ready at %.3f s: dtheta %.4f rad, df %.5f Hz, dU %.4f V, offsets "
      "%.4f Hz %.4f V\n",
      t, dtheta, df, dv, r.out.df_Hz, r.out.de_V);
  EXPECT_LT(std::abs(dtheta), 2.0 * kPi / 180.0);
  EXPECT_LT(std::abs(df), 0.1);
  EXPECT_LT(std::abs(dv), 3.0);
  EXPECT_NEAR(r.out.df_Hz, 0.4, 0.1);  // 50.2 - 49.8 Hz
  EXPECT_NEAR(r.out.de_V, 3.0, 3.0);
}

// After closing the offsets decay with release_tau (1 s); matching restarts from them.
TEST(Synchroniser, ReleaseDecaysOffsetsAndStartResumesMatching) {
  SyncRun r;
  int n = 0;
  for (; n < 30000 && !r.out.ready; ++n) r.sample(n);
  ASSERT_TRUE(r.out.ready);
  release(r.ss);
  const double df0 = r.out.df_Hz;
  for (int k = 0; k < 10000; ++k) r.sample(n++);
  EXPECT_FALSE(r.out.ready);
  EXPECT_NEAR(r.out.df_Hz, df0 * std::exp(-1.0), 1e-3 * std::abs(df0));
  start(r.sc, r.ss);
  const int n_start = n;
  for (; n < n_start + 40000 && !r.out.ready; ++n) r.sample(n);
  std::printf("[ measured ] ready again %.3f s after restart\n", (n - n_start) * kTs);
  EXPECT_TRUE(r.out.ready);
}

// A dwell of 1e30 s (1e34 samples, beyond int64) is held at 2^62 samples: never ready, where the
// unclamped conversion was undefined (on x86 negative: ready at once).
TEST(Synchroniser, DwellBeyondAnyRunIsNeverReached) {
  SynchroniserParams p;
  p.dwell_s = 1e30;
  const SynchroniserCoeffs c = makeCoeffs(p, kTs);
  EXPECT_EQ(c.dwell_samples, std::int64_t{1} << 62);
  SyncRun r;
  r.sc = c;
  bool ready = false;
  for (int n = 0; n < 30000; ++n) {
    r.sample(n);
    ready = ready || r.out.ready;
  }
  EXPECT_FALSE(ready);
}

TEST(Synchroniser, InvalidParametersAreAllReported) {
  SynchroniserParams p;
  p.df_max_Hz = -1.0;
  p.release_tau_s = 0.0;
  try {
    makeCoeffs(p, kTs);
    FAIL();
  } catch (const InputError& e) {
    ASSERT_EQ(e.problems().size(), 2u);
    EXPECT_EQ(e.problems()[0],
              "SynchroniserParams.df_max_Hz = -1 is invalid: must be finite and > 0");
    EXPECT_EQ(e.problems()[1],
              "SynchroniserParams.release_tau_s = 0 is invalid: must be finite and > 0");
  }
}

}  // namespace
}  // namespace mg::sync
