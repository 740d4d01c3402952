// cases/window_tap.h: a window's samples split over threads (Tap::samplePart, as
// Model::sampleWindows runs them on the solver's threads) give the same bits as one sample() per
// step, for every kind the tap keeps: whole series, peaks, minima, sums, errors with and without
// their fundamental, cycle means and buses.
#include "cases/window_tap.h"

#include <gtest/gtest.h>

#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <limits>
#include <numbers>
#include <vector>

#include "network/executor.h"

namespace mg::cases {
namespace {

constexpr double kDt = 1e-5;  // [s]
constexpr double kF = 50.0;   // [Hz]
constexpr std::int64_t kN0 = 100, kN1 = 1300, kLast = 1400;

bool sameBits(double a, double b) {
  return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b);
}

// The sources: 23 lanes of one array (runs of consecutive doubles, of odd length, so the two-lane
// loops leave a scalar tail and a part boundary falls inside a run) and two fields of each of 5
// structs (gathered).
struct Signals {
  struct Unit {
    double a, pad, b;
  };
  std::vector<double> lanes = std::vector<double>(23);
  std::vector<Unit> units = std::vector<Unit>(5);

  std::vector<const double*> all() const {
    std::vector<const double*> out;
    for (const double& v : lanes) out.push_back(&v);
    for (const Unit& u : units) {
      out.push_back(&u.a);
      out.push_back(&u.b);
    }
    return out;
  }
  void set(std::int64_t n) {
    const auto sources = all();
    const double t = static_cast<double>(n) * kDt;
    for (std::size_t s = 0; s < sources.size(); ++s) {
      const double k = static_cast<double>(s);
      // Three consecutive sources a positive-sequence set (a bus), amplitudes and phases spread.
      const double phase = -2 * std::numbers::pi / 3 * static_cast<double>(s % 3) + 0.01 * k;
      double v = (1.0 + 0.1 * k) * std::sin(2 * std::numbers::pi * kF * t + phase) +
                 (s % 2 == 1 ? 0.8 * std::exp(-t / 2e-3) : 0.0) + 1e-3 * static_cast<double>(n % 7);
      if (s == 3 && n == 400) v = std::numeric_limits<double>::quiet_NaN();
      if (s == 24 && n == kN0) v = -0.0;
      *const_cast<double*>(sources[s]) = v;
    }
  }
};

struct Ids {
  std::vector<int> series, peaks, minima, sums, errors, blocks, buses;
};

// With `owner`: the parts by owner (Tap::setOwners, 3 parts). Buses only with `buses`.
Ids plan(Tap& tap, const Signals& signals, const metrics::PartOf& owner = {}, bool buses = true) {
  tap.n0 = kN0;
  tap.n1 = kN1;
  tap.setDt(kDt);
  Ids ids;
  const auto sources = signals.all();
  for (std::size_t s = 0; s < sources.size(); ++s) {
    const double* p = sources[s];
    ids.series.push_back(tap.add(p));
    ids.peaks.push_back(tap.addPeak(p));
    ids.minima.push_back(tap.addMinimum(p));
    ids.sums.push_back(tap.addSum(p, static_cast<std::int64_t>(s % 3) * 200));
    ids.errors.push_back(tap.addError(p, 300, 0.3, s % 2 == 0, kF));
    ids.blocks.push_back(tap.addBlockMean(p, 20 + static_cast<std::int64_t>(s % 7)));
  }
  if (buses)
    for (std::size_t b = 0; b + 3 <= sources.size(); b += 3)
      ids.buses.push_back(tap.addBus({sources[b], sources[b + 1], sources[b + 2]}, 50));
  if (owner) tap.setOwners(owner, 3);
  tap.reserve();
  return ids;
}

// Every value the tap gives, in order.
std::vector<double> valuesOf(const Tap& tap, const Ids& ids) {
  std::vector<double> out;
  for (int i : ids.series)
    for (double v : tap.span(i)) out.push_back(v);
  for (int i : ids.peaks) out.push_back(tap.peak(i).value());
  for (int i : ids.minima) out.push_back(tap.minimum(i).value());
  for (int i : ids.sums) {
    out.push_back(tap.sum(i).mean());
    out.push_back(tap.sum(i).rms());
  }
  for (int i : ids.errors) {
    const auto e = tap.error(i);
    out.push_back(e.peak.value());
    out.push_back(e.settle.value(kDt));
    out.push_back(e.sum.rms());
    out.push_back(e.fundamental.amplitude());
  }
  for (int i : ids.blocks)
    for (double v : tap.blockMeans(i)) out.push_back(v);
  for (int i : ids.buses) {
    const auto w = tap.bus(i).value(kDt, kF, 45.0);
    for (int k = 0; k < 3; ++k) out.push_back(w.v_rms_V[static_cast<std::size_t>(k)]);
    out.push_back(w.f_Hz);
  }
  return out;
}

TEST(WindowTap, SampledInPartsOnThreadsEqualsOneSampleBitForBit) {
  Signals signals;
  Tap whole, threaded, reversed;
  const Ids ids = plan(whole, signals);
  plan(threaded, signals);
  plan(reversed, signals);
  net::Executor ex(3);
  for (std::int64_t n = 0; n <= kLast; ++n) {
    signals.set(n);
    whole.sample(n);
    // Three parts on three threads (the executor's static chunks: one part each).
    ex.parallelFor(3, [&](int b, int e) {
      for (int part = b; part < e; ++part) threaded.samplePart(n, part, 3);
    });
    threaded.endSample(n);
    // Two parts, the second first: the parts do not depend on each other.
    reversed.samplePart(n, 1, 2);
    reversed.samplePart(n, 0, 2);
    reversed.endSample(n);
  }
  const std::vector<double> want = valuesOf(whole, ids);
  for (const Tap* t : {&threaded, &reversed}) {
    const std::vector<double> got = valuesOf(*t, ids);
    ASSERT_EQ(got.size(), want.size());
    for (std::size_t k = 0; k < want.size(); ++k)
      ASSERT_TRUE(sameBits(got[k], want[k]))
          << "value " << k << ": " << got[k] << " vs " << want[k];
  }
  // The test means something: whole series of the window's length, reductions that are numbers
  // (the NaN sample of lane 3 reaches its peak and minimum, as a single sample() gives it).
  EXPECT_EQ(whole.span(ids.series[0]).size(), static_cast<std::size_t>(kN1 - kN0 + 1));
  EXPECT_GT(whole.peak(ids.peaks[0]).value(), 0.9);
  EXPECT_GT(whole.error(ids.errors[0]).fundamental.amplitude(), 0.5);
  EXPECT_TRUE(std::isnan(whole.error(ids.errors[1]).fundamental.amplitude()));  // none asked
  EXPECT_NEAR(whole.bus(ids.buses[0]).value(kDt, kF, 45.0).f_Hz, kF, 1.0);
  EXPECT_FALSE(whole.blockMeans(ids.blocks[0]).empty());
}

// Parts by owner (Tap::setOwners, as the solver's fused phase samples them: part c on the thread
// of chunk c, Solver::PhaseSampler): part c reads only the signals its owner gives it, and the
// kAnyPart ones dealt in turn, with the same bits as one sample() per step. Checked by making
// every signal of the other owners garbage while a part samples.
TEST(WindowTap, SampledByOwnerReadsOnlyItsOwnSignalsAndGivesTheSameBits) {
  Signals signals;
  const auto sources = signals.all();
  // Lanes 0-7 owner 2, 8-15 owner 0, 16-22 owner 1 (a part boundary inside a run, owners not in
  // address order); the structs' fields: unit u's a owner u % 3, its b any part.
  auto ownerOf = [&](const double* p) {
    for (std::size_t k = 0; k < signals.lanes.size(); ++k)
      if (p == &signals.lanes[k]) return k < 8 ? 2 : k < 16 ? 0 : 1;
    for (std::size_t u = 0; u < signals.units.size(); ++u) {
      if (p == &signals.units[u].a) return static_cast<int>(u % 3);
      if (p == &signals.units[u].b) return metrics::kAnyPart;
    }
    ADD_FAILURE() << "not a source";
    return 0;
  };
  Tap whole, owned;
  // No buses: they read their sources in equal shares (in a run, node voltages: any part).
  const Ids ids = plan(whole, signals, {}, false);
  plan(owned, signals, ownerOf, false);
  // Step n's samples into `tap`, part by part in `order`: while part p samples, the signals of
  // every other owner hold garbage (the any-part ones stay true).
  auto sampleByParts = [&](Tap& tap, std::int64_t n, std::initializer_list<int> order) {
    signals.set(n);
    std::vector<double> truth;
    for (const double* p : sources) truth.push_back(*p);
    for (int part : order) {
      for (std::size_t s = 0; s < sources.size(); ++s) {
        const int o = ownerOf(sources[s]);
        *const_cast<double*>(sources[s]) = o == part || o == metrics::kAnyPart ? truth[s] : 1e300;
      }
      tap.samplePart(n, part, 3);
    }
    tap.endSample(n);
  };
  for (std::int64_t n = 0; n <= kLast; ++n) {
    signals.set(n);
    whole.sample(n);
    sampleByParts(owned, n, {1, 0, 2});
  }
  const std::vector<double> want = valuesOf(whole, ids);
  const std::vector<double> got = valuesOf(owned, ids);
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t k = 0; k < want.size(); ++k)
    ASSERT_TRUE(sameBits(got[k], want[k])) << "value " << k << ": " << got[k] << " vs " << want[k];
  // A split by equal shares (no owners) would read garbage: the test can fail.
  Tap shares;
  plan(shares, signals, {}, false);
  sampleByParts(shares, kN0, {0, 1, 2});
  EXPECT_EQ(shares.peak(ids.peaks[0]).value(), 1e300);  // lane 0 (owner 2) read by part 0
}

// The signals Model::sampleWindows weighs against the fork-join: every kind counted.
TEST(WindowTap, SignalsCountsEveryKind) {
  Signals signals;
  Tap tap;
  const Ids ids = plan(tap, signals);
  const std::size_t sources = signals.all().size();
  // Series, block means; peak, minimum, sum, error in the bank; 8 per bus.
  EXPECT_EQ(tap.signals(), 2 * sources + 4 * sources + 8 * ids.buses.size());
  EXPECT_FALSE(tap.sampledAt(kN0 - 1));
  EXPECT_TRUE(tap.sampledAt(kN0));
  EXPECT_TRUE(tap.sampledAt(kN1));
  EXPECT_FALSE(tap.sampledAt(kN1 + 1));
}

}  // namespace
}  // namespace mg::cases
