#include "sync/secondary.h"

#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include "core/error.h"
#include "sync/droop.h"
#include "tests/sync/sync_test_util.h"

namespace mg::sync {
namespace {

using test::kTwoPi;
constexpr double kTs = 1e-4;

// Droop units carrying a constant load: f = f* + df - m_p (P - P*), so with the secondary PI
// (kp = 0) f - f_n decays as exp(-ki t) to zero, here to within the exponential's change over
// the two samples the loop takes (the PI output acts on the next sample's set-point).
TEST(Secondary, RestoresNominalFrequencyWithItsTimeConstant) {
  const SecondaryParams sp;  // ki = 1 /s
  const SecondaryCoeffs sc = makeCoeffs(sp, kTs);
  const DroopCoeffs dc = makeCoeffs(DroopParams{}, kTs);
  SecondaryState ss;
  DroopState ds{rotorAt(0.0, kTwoPi * 50.0)};
  OuterInputs in;
  in.p_W = 1000.0;  // f = 49.5 Hz without restoration
  double df = 0.0, worst = 0.0;
  for (int n = 0; n < 200000; ++n) {  // 20 s = 20 time constants
    in.df_Hz = df;
    const double f = step(dc, ds, in).w_rad_s / kTwoPi;
    const double expected = 50.0 - 0.5 * std::exp(-sp.ki_per_s * n * kTs);
    worst = std::max(worst, std::abs(f - expected));
    if (n == 10000) {
      EXPECT_NEAR(f, 50.0 - 0.5 * std::exp(-1.0), 1e-4);  // one time constant
    }
    df = step(sc, ss, f);
  }
  std::printf("[ measured ] max deviation from 50 - 0.5 exp(-ki t): %.3g Hz\n", worst);
  EXPECT_LT(worst, 0.5 * sp.ki_per_s * 2.0 * kTs);
  EXPECT_NEAR(df, 0.5, 1e-6);
}

TEST(Secondary, OutputIsLimitedWithoutWindup) {
  SecondaryParams sp;
  sp.df_max_Hz = 0.2;
  const SecondaryCoeffs sc = makeCoeffs(sp, kTs);
  SecondaryState ss;
  double df = 0.0;
  for (int n = 0; n < 50000; ++n) df = step(sc, ss, 49.0);
  EXPECT_DOUBLE_EQ(df, 0.2);
  EXPECT_DOUBLE_EQ(ss.pi.integral, 0.2);
  // The error reverses: the output leaves the limit on the next sample (no wound-up integral).
  step(sc, ss, 50.1);
  df = step(sc, ss, 50.1);
  EXPECT_LT(df, 0.2);
}

TEST(Secondary, InvalidParametersAreAllReported) {
  SecondaryParams sp;
  sp.ki_per_s = -1.0;
  sp.df_max_Hz = 0.0;
  try {
    makeCoeffs(sp, kTs);
    FAIL();
  } catch (const InputError& e) {
    ASSERT_EQ(e.problems().size(), 2u);
    EXPECT_EQ(e.problems()[0], "SecondaryParams.ki_per_s = -1 is invalid: must be finite and >= 0");
    EXPECT_EQ(e.problems()[1], "SecondaryParams.df_max_Hz = 0 is invalid: must be finite and > 0");
  }
}

}  // namespace
}  // namespace mg::sync
