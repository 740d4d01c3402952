#include "sync/isochronous.h"

#include <cmath>

#include <gtest/gtest.h>

#include "core/error.h"
#include "tests/sync/sync_test_util.h"

namespace mg::sync {
namespace {

using test::kTwoPi;

TEST(Isochronous, FixedFrequencyAndMagnitudeWhateverThePower) {
  const IsochronousCoeffs c = makeCoeffs(IsochronousParams{}, 1e-4);
  IsochronousState s{rotorAt(0.5, kTwoPi * 50.0)};
  OuterInputs in;
  in.setpoints.f_Hz = 50.2;
  in.setpoints.e_V = 112.0;
  for (int n = 0; n < 5000; ++n) {
    in.p_W = 1000.0 * std::sin(n * 0.01);  // anything
    const VoltageCommand out = step(c, s, in);
    ASSERT_EQ(out.w_rad_s, kTwoPi * 50.2);
    ASSERT_EQ(out.e_V, 112.0);
    ASSERT_NEAR(out.theta_rad, wrapToPi(0.5 + n * (kTwoPi * 50.2 * 1e-4)), 1e-12);
  }
}

TEST(Isochronous, SupervisoryOffsetsAdd) {
  const IsochronousCoeffs c = makeCoeffs(IsochronousParams{}, 1e-4);
  IsochronousState s{rotorAt(0.0, 0.0)};
  OuterInputs in;
  in.df_Hz = -0.1;
  in.de_V = 1.5;
  const VoltageCommand out = step(c, s, in);
  EXPECT_DOUBLE_EQ(out.w_rad_s, kTwoPi * 49.9);
  EXPECT_DOUBLE_EQ(out.e_V, 111.5);
  EXPECT_THROW(makeCoeffs(IsochronousParams{}, -1.0), InputError);
}

}  // namespace
}  // namespace mg::sync
