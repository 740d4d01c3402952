#include "sync/angle.h"

#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include "tests/sync/sync_test_util.h"

namespace mg::sync {
namespace {

TEST(WrapToPi, MapsOntoPrincipalRange) {
  EXPECT_DOUBLE_EQ(wrapToPi(0.5), 0.5);
  EXPECT_NEAR(wrapToPi(0.5 + 4.0 * kTwoPi), 0.5, 1e-14);
  EXPECT_NEAR(wrapToPi(-0.5 - 3.0 * kTwoPi), -0.5, 1e-14);
  EXPECT_NEAR(wrapToPi(3.5), 3.5 - 2.0 * 3.14159265358979323846, 1e-15);
}

// Integrating a constant frequency for 10^6 samples (100 s at 10 kHz, 5030 wraps): the
// compensated accumulator stays within about an ulp of the exactly wrapped sum, however long.
TEST(PhaseAccumulator, IntegratesWithoutDrift) {
  const double ts = 1e-4;
  const double w = kTwoPi * 50.3;
  const double inc = w * ts;
  const long double two_pi_l = 6.283185307179586476925286766559005768L;
  PhaseAccumulator acc = makePhase(0.25);
  double naive = 0.25;
  double worst = 0.0, worst_naive = 0.0;
  const long n_steps = 1'000'000;
  for (long n = 1; n <= n_steps; ++n) {
    advance(acc, inc);
    naive += inc;
    if (naive >= kPi) naive -= kTwoPi;
    ASSERT_GE(acc.hi, -kPi);
    ASSERT_LT(acc.hi, kPi);
    if (n % 1000 == 0) {
      // Reference in long double (64-bit mantissa): n inc + 0.25 wrapped; error ~1e-15 rad.
      long double ref = std::fmod(0.25L + static_cast<long double>(n) * inc, two_pi_l);
      if (ref >= two_pi_l / 2) ref -= two_pi_l;
      worst = std::max(worst, static_cast<double>(std::fabs(acc.hi - ref)));
      long double dn = naive - ref;
      dn -= two_pi_l * std::nearbyint(dn / two_pi_l);
      worst_naive = std::max(worst_naive, static_cast<double>(std::fabs(dn)));
    }
  }
  std::printf("[ measured ] compensated max error %.3g rad, plain double %.3g rad\n", worst,
              worst_naive);
  EXPECT_LT(worst, 4e-15);
  // The analytic integral w t: the only difference is the one rounding of inc = w Ts.
  const double t = n_steps * ts;
  long double exact = std::fmod(0.25L + static_cast<long double>(w) * t, two_pi_l);
  if (exact >= two_pi_l / 2) exact -= two_pi_l;
  EXPECT_LT(std::fabs(acc.hi - exact), 1e-16 * w * t + 4e-15);
}

TEST(PhaseAccumulator, NegativeFrequencyAndInitialWrap) {
  PhaseAccumulator a = makePhase(7.0);
  EXPECT_NEAR(a.hi, 7.0 - 6.283185307179586477, 1e-15);
  for (int n = 0; n < 10000; ++n) advance(a, -0.1);
  long double ref = 7.0L - 1000.0L;
  const long double two_pi_l = 6.283185307179586476925286766559005768L;
  ref = ref - two_pi_l * std::floor((ref + two_pi_l / 2) / two_pi_l);
  EXPECT_NEAR(a.hi, static_cast<double>(ref), 1e-13);  // -0.1 itself is inexact: 1e4 x 5.5e-18
  EXPECT_GE(a.hi, -kPi);
  EXPECT_LT(a.hi, kPi);
}

TEST(Frames, ParkOfBalancedSetIsConstant) {
  for (double theta : {0.0, 0.3, 2.0, -2.5}) {
    double u[3];
    test::balanced(110.0, theta, u);
    const AlphaBeta ab = clarke(u[0], u[1], u[2]);
    EXPECT_NEAR(ab.alpha, std::sqrt(2.0) * 110.0 * std::sin(theta), 1e-12);
    EXPECT_NEAR(ab.beta, -std::sqrt(2.0) * 110.0 * std::cos(theta), 1e-12);
    const double phi = theta - 0.2;  // estimate lagging by 0.2 rad
    const Dq dq = park(ab, std::sin(phi), std::cos(phi));
    EXPECT_NEAR(dq.d, std::sqrt(2.0) * 110.0 * std::cos(0.2), 1e-12);
    EXPECT_NEAR(dq.q, std::sqrt(2.0) * 110.0 * std::sin(0.2), 1e-12);
  }
}

TEST(Rotor, FirstSampleKeepsInitialAngleThenAdvancesByHeldFrequency) {
  Rotor r = rotorAt(1.0, 100.0);
  EXPECT_EQ(advanceRotor(r, 1e-3), 1.0);
  r.w_rad_s = 200.0;
  EXPECT_NEAR(advanceRotor(r, 1e-3), 1.2, 1e-15);
  Rotor c = rotorContinuing(1.2, 200.0);
  EXPECT_NEAR(advanceRotor(c, 1e-3), 1.4, 1e-15);
}

}  // namespace
}  // namespace mg::sync
