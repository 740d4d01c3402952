#include "core/error.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

namespace mg {
namespace {

// The message keeps the time and the value readable at any scale: 9 significant digits, not
// the fixed 6 decimals of std::to_string (which shows a step of 0.1 us as 0.000000).
TEST(DivergenceError, MessageShowsTimeAndValueToNineDigits) {
  const DivergenceError e(1.5e-7, "node b1.a", "voltage [V]", 1e300);
  EXPECT_STREQ(e.what(), "diverged at t = 1.5e-07 s: node b1.a voltage [V] = 1e+300");
  EXPECT_EQ(e.t_s(), 1.5e-7);
  EXPECT_EQ(e.where(), "node b1.a");
  EXPECT_EQ(e.value(), 1e300);
  const DivergenceError late(0.02001, "inverter inv1", "i_f [A]", -803.08);
  EXPECT_STREQ(late.what(), "diverged at t = 0.02001 s: inverter inv1 i_f [A] = -803.08");
  const DivergenceError nan(0.25, "node b2.c", "voltage [V]",
                            std::numeric_limits<double>::quiet_NaN());
  EXPECT_NE(std::string(nan.what()).find("= nan"), std::string::npos) << nan.what();
}

}  // namespace
}  // namespace mg
