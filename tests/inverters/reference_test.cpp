#include "inverters/reference.h"

#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

namespace mg::inv {
namespace {

// The analytic derivatives against central differences, and a balanced set a, b, c.
TEST(Reference, AnalyticDerivativesAndBalance) {
  ReferenceState r = makeReference(110.0, 50.0, 0.3);
  const double t = 0.01234, h = 1e-6;
  const ReferenceSample x = evaluate(r, t), xp = evaluate(r, t + h), xm = evaluate(r, t - h);
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(x.du_V_per_s[k], (xp.u_V[k] - xm.u_V[k]) / (2 * h), 1e-3);
    EXPECT_NEAR(x.d2u_V_per_s2[k], (xp.u_V[k] - 2 * x.u_V[k] + xm.u_V[k]) / (h * h), 20.0);
    const double th = 2 * std::numbers::pi * 50.0 * t + 0.3 - k * 2 * std::numbers::pi / 3;
    EXPECT_NEAR(x.u_V[k], std::sqrt(2.0) * 110.0 * std::sin(th), 1e-9);
  }
  EXPECT_NEAR(x.u_V.sum(), 0.0, 1e-9);
}

// A frequency change keeps the angle continuous.
TEST(Reference, AngleContinuousAcrossFrequencyChange) {
  ReferenceState r = makeReference(110.0, 50.0, 0.0);
  const double t = 0.3;
  const double before = angle(r, t);
  setFrequency(r, 2 * std::numbers::pi * 49.5, t);
  EXPECT_NEAR(std::remainder(angle(r, t) - before, 2 * std::numbers::pi), 0.0, 1e-12);
  EXPECT_NEAR(angle(r, t + 0.01) - angle(r, t), 2 * std::numbers::pi * 49.5 * 0.01, 1e-9);
}

}  // namespace
}  // namespace mg::inv
