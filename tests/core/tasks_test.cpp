#include "core/tasks.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <set>
#include <string>
#include <utility>

#include "core/clock.h"
#include "core/error.h"

namespace mg {
namespace {

// Due exactly at o, o + k, o + 2k, ...: built by stepping, not by the remainder under test.
TEST(Rate, DuePattern) {
  const std::pair<std::int64_t, std::int64_t> cases[] = {{1, 0}, {2, 1}, {3, 0},
                                                         {3, 2}, {7, 4}, {10, 0}};
  for (const auto& [every, offset] : cases) {
    const Rate rate{every, offset};
    std::set<std::int64_t> expected;
    for (std::int64_t n = offset; n < 200; n += every) expected.insert(n);
    for (std::int64_t n = 0; n < 200; ++n) {
      EXPECT_EQ(rate.due(n), expected.count(n) == 1)
          << "every " << every << " offset " << offset << " step " << n;
    }
  }
}

TEST(Rate, FromPeriod) {
  const Clock us{1e-6};
  EXPECT_EQ(rateFor("inner", 10e-6, us).every, 10);
  EXPECT_EQ(rateFor("outer", 100e-6, us).every, 100);
  EXPECT_EQ(rateFor("bridge", 1e-6, us).every, 1);
  EXPECT_EQ(rateFor("inner", 2e-6, Clock{0.5e-6}).every, 4);
  EXPECT_EQ(rateFor("inner", 0.3e-6, Clock{1e-7}).every, 3);  // 0.3e-6 / 1e-7 = 2.9999999999999996

  const Rate staggered = rateFor("outer", 10e-6, us, 3);
  EXPECT_EQ(staggered.offset, 3);
  EXPECT_TRUE(staggered.due(3));
  EXPECT_TRUE(staggered.due(13));
  EXPECT_FALSE(staggered.due(10));
  EXPECT_DOUBLE_EQ(staggered.period_s(us), 10e-6);
}

std::string messageOf(std::string_view task, double period_s, const Clock& clock,
                      std::int64_t offset = 0) {
  try {
    rateFor(task, period_s, clock, offset);
  } catch (const InputError& e) {
    return e.what();
  }
  return "no InputError";
}

TEST(Rate, PeriodThatIsNotAMultipleOfDtNamesTheTask) {
  const Clock us{1e-6};
  EXPECT_EQ(messageOf("inv1_inner", 2.5e-6, us),
            "task 'inv1_inner': period 2.5e-06 s is not a whole multiple of the network step "
            "dt = 1e-06 s; nearest valid periods: 2e-06 s or 3e-06 s");
  EXPECT_EQ(messageOf("inv1_inner", 0.5e-6, us),
            "task 'inv1_inner': period 5e-07 s is not a whole multiple of the network step "
            "dt = 1e-06 s; nearest valid periods: 1e-06 s");
  EXPECT_EQ(messageOf("pll", 0.0, us), "task 'pll': period 0 s is invalid: must be finite and > 0");
  EXPECT_EQ(messageOf("pll", 10e-6, us, 10),
            "task 'pll': offset 10 steps is invalid: must be in [0, 9] for a period of 10 steps");
}

}  // namespace
}  // namespace mg
