// The snapshot writer and reader (core/state_io.h): a round trip gives back every bit (NaN
// payloads, -0, denormals, int64 extremes), and a reader never reads past its end or accepts a
// record of another length, a flag other than 0 or 1, or a count out of range.
#include "core/state_io.h"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace mg {
namespace {

struct Pair {
  double a = 0.0, b = 0.0;
};

StateWriter sample() {
  StateWriter w;
  w.f64(-0.0);
  w.f64(std::numeric_limits<double>::denorm_min());
  w.f64(std::bit_cast<double>(std::uint64_t{0x7ff8dead0000beefULL}));  // a NaN with a payload
  w.i64(std::numeric_limits<std::int64_t>::min());
  w.boolean(true);
  w.text("inverters");
  w.pod(Pair{1.5, -2.25});
  w.f64s({1.0, 2.0, 3.0});
  w.i64s({7, -7});
  return w;
}

TEST(StateIo, RoundTripIsBitExact) {
  const StateWriter w = sample();
  StateReader r(w.buffer().data(), w.buffer().size());
  EXPECT_EQ(std::bit_cast<std::uint64_t>(r.f64()), std::bit_cast<std::uint64_t>(-0.0));
  EXPECT_EQ(r.f64(), std::numeric_limits<double>::denorm_min());
  EXPECT_EQ(std::bit_cast<std::uint64_t>(r.f64()), 0x7ff8dead0000beefULL);
  EXPECT_EQ(r.i64(), std::numeric_limits<std::int64_t>::min());
  EXPECT_TRUE(r.boolean());
  EXPECT_EQ(r.text(), "inverters");
  Pair p;
  r.pod(p);
  EXPECT_EQ(p.a, 1.5);
  EXPECT_EQ(p.b, -2.25);
  std::vector<double> v(3);
  r.f64s(v);
  EXPECT_EQ(v, (std::vector<double>{1.0, 2.0, 3.0}));
  std::vector<std::int64_t> n(2);
  r.i64s(n);
  EXPECT_EQ(n, (std::vector<std::int64_t>{7, -7}));
  EXPECT_EQ(r.left(), 0u);
  EXPECT_THROW(r.f64(), StateFormatError);  // nothing left
}

// Every prefix of a valid buffer fails with StateFormatError at the first short read.
TEST(StateIo, EveryTruncationIsRefused) {
  const StateWriter w = sample();
  for (std::size_t n = 0; n < w.buffer().size(); ++n) {
    StateReader r(w.buffer().data(), n);
    auto readAll = [&] {
      r.f64();
      r.f64();
      r.f64();
      r.i64();
      r.boolean();
      r.text();
      Pair p;
      r.pod(p);
      std::vector<double> v(3);
      r.f64s(v);
      std::vector<std::int64_t> k(2);
      r.i64s(k);
    };
    EXPECT_THROW(readAll(), StateFormatError) << "prefix of " << n << " bytes";
  }
}

TEST(StateIo, WrongLengthsFlagsAndCountsAreRefused) {
  StateWriter w;
  w.f64s({1.0, 2.0});
  w.i64(2);                      // a flag
  w.i64(std::int64_t{1} << 40);  // an int
  w.i64(std::int64_t{1} << 60);  // a text length far beyond the buffer
  StateReader r(w.buffer().data(), w.buffer().size());
  std::vector<double> three(3);
  EXPECT_THROW(r.f64s(three), StateFormatError);  // 2 stored, 3 expected
  r.f64();
  r.f64();
  EXPECT_THROW(r.boolean(), StateFormatError);
  int k = 0;
  EXPECT_THROW(StateLoad{r}(k), StateFormatError);
  EXPECT_THROW(r.text(), StateFormatError);
}

// FNV-1a's published test vectors (64-bit): "" and "a".
TEST(StateIo, Fnv1aMatchesTheReference) {
  EXPECT_EQ(fnv1a("", 0), 0xcbf29ce484222325ULL);
  EXPECT_EQ(fnv1a("a", 1), 0xaf63dc4c8601ec8cULL);
  EXPECT_EQ(fnv1a("foobar", 6), 0x85944171f73967e8ULL);
}

}  // namespace
}  // namespace mg
