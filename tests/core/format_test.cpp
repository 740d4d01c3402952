#include "core/format.h"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <random>
#include <string>

namespace mg {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kDenormMin = std::numeric_limits<double>::denorm_min();

// strtod reads every form shortest() writes ("1e+05", "inf", "-nan").
double readBack(const std::string& text) {
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  EXPECT_EQ(end, text.c_str() + text.size()) << text;
  return v;
}

TEST(Shortest, WritesTheShortestRoundTripText) {
  EXPECT_EQ(shortest(0.1), "0.1");
  EXPECT_EQ(shortest(2e-06), "2e-06");
  EXPECT_EQ(shortest(100000.0), "1e+05");
  EXPECT_EQ(shortest(1000.0), "1000");
  EXPECT_EQ(shortest(1e9), "1e+09");
  EXPECT_EQ(shortest(0.0001), "1e-04");
  EXPECT_EQ(shortest(0.0), "0");
  EXPECT_EQ(shortest(-0.0), "-0");
  EXPECT_EQ(shortest(kInf), "inf");
  EXPECT_EQ(shortest(-kInf), "-inf");
  EXPECT_EQ(shortest(kNaN), "nan");
  EXPECT_EQ(shortest(-kNaN), "-nan");
  EXPECT_EQ(shortest(1.0 / 3.0), "0.3333333333333333");
  EXPECT_EQ(shortest(kDenormMin), "5e-324");
  EXPECT_EQ(shortest(std::numeric_limits<double>::min() - kDenormMin), "2.225073858507201e-308");
  EXPECT_EQ(shortest(-std::numeric_limits<double>::min()), "-2.2250738585072014e-308");
  EXPECT_EQ(shortest(-std::numeric_limits<double>::max()), "-1.7976931348623157e+308");
  EXPECT_EQ(shortest(-std::numeric_limits<double>::min()).size(), kShortestMaxChars);
}

TEST(Shortest, PlainBelowWritesWholeNumbersInDigitsUpToTheBound) {
  EXPECT_EQ(shortest(100000.0, 1e9), "100000");
  EXPECT_EQ(shortest(-123456789.0, 1e9), "-123456789");
  EXPECT_EQ(shortest(999999999.0, 1e9), "999999999");
  EXPECT_EQ(shortest(1e9, 1e9), "1e+09");
  EXPECT_EQ(shortest(1e9, 1e15), "1000000000");
  EXPECT_EQ(shortest(1e14, 1e15), "100000000000000");
  EXPECT_EQ(shortest(1e15, 1e15), "1e+15");
  EXPECT_EQ(shortest(-0.0, 1e9), "-0");
  EXPECT_EQ(shortest(0.1, 1e9), "0.1");
  EXPECT_EQ(shortest(2.5, 1e9), "2.5");
  EXPECT_EQ(shortest(2e-06, 1e9), "2e-06");
  EXPECT_EQ(shortest(kInf, kInf), "inf");
  EXPECT_EQ(shortest(kNaN, kInf), "nan");
  EXPECT_EQ(shortest(kDenormMin, 1e9), "5e-324");
  // A bound of infinity writes every finite whole double in full: 309 digits for the largest.
  const std::string max = shortest(std::numeric_limits<double>::max(), kInf);
  EXPECT_EQ(max.size(), 309u);
  EXPECT_EQ(readBack(max), std::numeric_limits<double>::max());
}

TEST(Shortest, WriteShortestWritesTheSameTextIntoABuffer) {
  char buf[kShortestMaxChars];
  for (double v : {0.1, -2.2250738585072014e-308, -kNaN, 123.0}) {
    char* end = writeShortest(buf, buf + sizeof buf, v);
    EXPECT_EQ(std::string(buf, end), shortest(v));
  }
}

// Random bit patterns (every exponent, denormals included): the text reads back to the same bits
// and is no longer than the shortest scientific text that does. Whole numbers below the bound are
// their own integer digits.
TEST(Shortest, RoundTripsRandomDoublesAndIsShortest) {
  std::mt19937_64 random(20261216);
  int checked = 0;
  for (int k = 0; k < 20000; ++k) {
    const double v = std::bit_cast<double>(random());
    if (!std::isfinite(v)) continue;
    const std::string text = shortest(v);
    ASSERT_EQ(std::bit_cast<std::uint64_t>(readBack(text)), std::bit_cast<std::uint64_t>(v))
        << text;
    ASSERT_LE(text.size(), kShortestMaxChars);
    // The shortest scientific text that reads back, by printf: the fewest digits that do.
    std::string scientific;
    for (int precision = 0; precision <= 16 && scientific.empty(); ++precision) {
      char text_e[64];
      std::snprintf(text_e, sizeof text_e, "%.*e", precision, v);
      if (readBack(text_e) == v) scientific = text_e;
    }
    ASSERT_FALSE(scientific.empty());
    // shortest() is never longer, and when it is scientific it is that text (a fixed text can be
    // as long: to_chars prefers fixed on a tie, and writes a large whole number in full).
    ASSERT_LE(text.size(), scientific.size()) << text << " vs " << scientific;
    if (text.find('e') != std::string::npos) {
      ASSERT_EQ(text, scientific);
    }
    ++checked;
  }
  EXPECT_GT(checked, 19000);
  // Whole numbers: random magnitudes below 1e9 in plain digits, equal to their integer text.
  std::uniform_int_distribution<long long> whole(-999999999, 999999999);
  for (int k = 0; k < 10000; ++k) {
    const long long n = whole(random);
    ASSERT_EQ(shortest(static_cast<double>(n), 1e9), std::to_string(n));
  }
}

}  // namespace
}  // namespace mg
