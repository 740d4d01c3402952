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

// The two values of issue 15: a time n * dt and an interrupt time, each the double next to a
// short decimal, and the texts a person should see.
TEST(ForPeople, RoundsTimesToNineSignificantDigits) {
  const double t_reached = 400000 * 1e-6;  // 0.39999999999999997 as shortest() writes it
  ASSERT_NE(t_reached, 0.4);
  EXPECT_EQ(shortest(t_reached), "0.39999999999999997");
  EXPECT_EQ(significant(t_reached, 9), 0.4);
  EXPECT_EQ(forPeople(t_reached), "0.4");
  EXPECT_EQ(forPeople(5.6335049999999995), "5.633505");
  EXPECT_EQ(forPeople(0.010000000000000009), "0.01");
  // Nine digits, not fewer: a step of 1 us stays distinct at t = 999.999999 s.
  EXPECT_EQ(forPeople(999.999999), "999.999999");
  EXPECT_EQ(forPeople(123456789.4), "123456789");
  EXPECT_EQ(forPeople(1.0 / 3.0), "0.333333333");
  EXPECT_EQ(forPeople(2e-6), "2e-06");
  EXPECT_EQ(forPeople(-0.0), "-0");
  EXPECT_EQ(forPeople(kInf), "inf");
  EXPECT_TRUE(std::isnan(significant(kNaN, 9)));
  EXPECT_EQ(significant(kDenormMin, 9), kDenormMin);
}

// Property: significant(v, d) has at most d significant digits and is within half a unit of the
// d-th digit of v (the rounding of a decimal, plus the double's own half ulp).
TEST(ForPeople, SignificantIsTheNearestDecimalOfThatManyDigits) {
  std::mt19937_64 rng(15);
  std::uniform_real_distribution<double> mantissa(1.0, 10.0);
  std::uniform_int_distribution<int> exponent(-12, 12);
  for (int k = 0; k < 20000; ++k) {
    const double v = mantissa(rng) * std::pow(10.0, exponent(rng));
    for (int d : {1, 6, 9, 15}) {
      const double r = significant(v, d);
      const double unit = std::pow(10.0, std::floor(std::log10(std::abs(v))) - d + 1);
      ASSERT_LE(std::abs(r - v), 0.5 * unit * (1 + 1e-12) + std::abs(v) * 1e-16) << v << " " << d;
      std::string text = shortest(r);
      const std::size_t e = text.find('e');
      if (e != std::string::npos) text.resize(e);
      int digits = 0;
      bool leading = true;
      for (char c : text)
        if (c >= '0' && c <= '9' && !(leading && c == '0')) {
          leading = false;
          ++digits;
        }
      // Trailing zeros of a whole number ("1000") are not significant.
      while (!text.empty() && text.find('.') == std::string::npos && text.back() == '0') {
        text.pop_back();
        --digits;
      }
      ASSERT_LE(digits, d) << v << " -> " << shortest(r);
    }
  }
}

}  // namespace
}  // namespace mg
