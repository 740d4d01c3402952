// Each metric against a synthetic signal with a known answer.
#include "cases/metrics.h"

#include <gtest/gtest.h>

#include "tests/support/alloc_counter.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <numbers>
#include <span>
#include <vector>

namespace mg::cases::metrics {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDt = 1e-6;  // [s]
constexpr double kF = 50.0;   // [Hz]

// n samples of f(t) at t = k dt.
std::vector<double> sampled(std::size_t n, const std::function<double(double)>& f,
                            double dt = kDt) {
  std::vector<double> x(n);
  for (std::size_t k = 0; k < n; ++k) x[k] = f(static_cast<double>(k) * dt);
  return x;
}

TEST(Metrics, LineSpanIsTheLargestWholeNumberOfCyclesAtTheEnd) {
  EXPECT_EQ(lineSpanSamples(100001, kDt, kF), 100000u);  // 0.1 s: 5 cycles
  EXPECT_EQ(lineSpanSamples(110001, kDt, kF), 100000u);  // 0.11 s: still 5
  EXPECT_EQ(lineSpanSamples(30001, kDt, kF), 20000u);    // 0.03 s: 1 cycle
  EXPECT_EQ(lineSpanSamples(19000, kDt, kF), 0u);        // under a cycle
  const std::vector<double> x = sampled(30001, [](double t) { return t; });
  const auto span = lineSpan(x, kDt, kF);
  EXPECT_EQ(span.size(), 20000u);
  EXPECT_EQ(span.back(), x.back());  // ends at t1
}

TEST(Metrics, RmsPeakMinMean) {
  const auto x = sampled(20000, [](double t) { return 10.0 * std::sin(2 * kPi * kF * t); });
  EXPECT_NEAR(rms(x), 10.0 / std::sqrt(2.0), 1e-9);
  EXPECT_NEAR(peakAbs(x), 10.0, 1e-6);
  EXPECT_NEAR(minimum(x), -10.0, 1e-6);
  EXPECT_NEAR(mean(x), 0.0, 1e-9);
  EXPECT_TRUE(std::isnan(rms({})));
}

TEST(Metrics, HarmonicAmplitudesOfAKnownSignal) {
  const auto x = sampled(100000, [](double t) {
    const double w = 2 * kPi * kF * t;
    return 2.0 + 3.0 * std::sin(w + 0.3) + 0.5 * std::sin(3 * w - 1.0) + 0.2 * std::cos(5 * w);
  });
  EXPECT_NEAR(harmonicAmplitude(x, kDt, kF, 1), 3.0, 1e-9);
  EXPECT_NEAR(harmonicAmplitude(x, kDt, kF, 2), 0.0, 1e-9);
  EXPECT_NEAR(harmonicAmplitude(x, kDt, kF, 3), 0.5, 1e-9);
  EXPECT_NEAR(harmonicAmplitude(x, kDt, kF, 5), 0.2, 1e-9);
}

TEST(Metrics, ThdOfASineWithAKnownThirdHarmonic) {
  const auto x = sampled(60000, [](double t) {
    const double w = 2 * kPi * kF * t;
    return 100.0 * std::sin(w) + 5.0 * std::sin(3 * w + 0.7);
  });
  EXPECT_NEAR(thdPercent(x, kDt, kF), 5.0, 1e-7);
  // Harmonics above 50 do not count: a 51st harmonic leaves THD at zero.
  const auto y = sampled(60000, [](double t) {
    const double w = 2 * kPi * kF * t;
    return 100.0 * std::sin(w) + 5.0 * std::sin(51 * w);
  });
  EXPECT_NEAR(thdPercent(y, kDt, kF), 0.0, 1e-7);
}

TEST(Metrics, ThdLeavesOutHarmonicsAboveNyquist) {
  // dt = 1 ms: Nyquist 500 Hz, so harmonics 2..9 count and the 11th aliases out of the sum.
  const double dt = 1e-3;
  const auto x = sampled(
      1000,
      [](double t) { return std::sin(2 * kPi * kF * t) + 0.1 * std::sin(2 * kPi * 3 * kF * t); },
      dt);
  EXPECT_NEAR(thdPercent(x, dt, kF), 10.0, 1e-6);
}

TEST(Metrics, LineFrequencyErrorComponentUnderSwitchingRipple) {
  // e = a 0.8 V 50 Hz component plus 2 V of 20 kHz ripple plus a 0.3 V dc offset.
  const auto e = sampled(100001, [](double t) {
    return 0.3 + 0.8 * std::sin(2 * kPi * kF * t + 1.0) + 2.0 * std::sin(2 * kPi * 20000.0 * t);
  });
  EXPECT_NEAR(harmonicAmplitude(lineSpan(e, kDt, kF), kDt, kF, 1), 0.8, 1e-9);
}

TEST(Metrics, SettleTimeOfADecayingExponential) {
  const double tau = 1e-3, a = 20.0, band = 8.0;
  const auto e = sampled(
      20000, [&](double t) { return a * std::exp(-t / tau) * (std::sin(1e5 * t) >= 0 ? 1 : -1); });
  // |e| = 20 exp(-t/tau) crosses 8 V at tau ln(20/8); settle is the first sample inside for good.
  EXPECT_NEAR(settleTime(e, kDt, band), tau * std::log(a / band), 1.5 * kDt);
  EXPECT_EQ(settleTime(sampled(100, [](double) { return 1.0; }), kDt, band), 0.0);
  EXPECT_TRUE(std::isnan(
      settleTime(sampled(100, [](double t) { return t > 5e-5 ? 9.0 : 0.0; }), kDt, band)));
  EXPECT_TRUE(std::isnan(settleTime(e, kDt, 0.0)));  // no band
}

TEST(Metrics, FrequencyFromZeroCrossingsIgnoresRipple) {
  const double f = 49.7;
  const auto x = sampled(200001, [&](double t) {
    return 155.0 * std::sin(2 * kPi * f * t + 0.4) + 3.0 * std::sin(2 * kPi * 21000.0 * t);
  });
  // The ripple moves each crossing by up to 3 V over the slope 2 pi f 155 V (60 us): a fallback.
  EXPECT_NEAR(zeroCrossingFrequency(x, kDt), f, 2e-2);
  EXPECT_TRUE(std::isnan(zeroCrossingFrequency(sampled(100, [](double) { return 1.0; }), kDt)));
}

TEST(Metrics, FrequencyFromTheFundamentalPhaseDrift) {
  for (double f : {50.0, 50.3, 49.2}) {
    const auto x = sampled(200001, [&](double t) {
      return 155.0 * std::sin(2 * kPi * f * t - 2.0) + 3.0 * std::sin(2 * kPi * 21000.0 * t);
    });
    EXPECT_NEAR(fundamentalFrequency(x, kDt, kF), f, 2e-4) << f;
  }
  EXPECT_TRUE(std::isnan(
      fundamentalFrequency(sampled(30000, [](double t) { return std::sin(314 * t); }), kDt, kF)));
  // A reference frequency far above the sampling rate (an inverter's reference.f_Hz may be up to
  // 1e30) or not positive has no cycle to measure: NaN, with no cycle count converted from a
  // double beyond size_t (undefined behaviour, which scripts/sanitize.sh reports).
  const auto x = sampled(30000, [](double t) { return std::sin(2 * kPi * kF * t); });
  for (double f0 : {1e30, 1.0 / (2.4 * kDt), -50.0, 0.0})
    EXPECT_TRUE(std::isnan(fundamentalFrequency(x, kDt, f0))) << f0;
}

// A balanced set at frequency f, amplitude 155 V, with a negative-sequence share k_neg and a
// fifth harmonic (negative sequence) of share h5, n samples at kDt.
std::array<std::vector<double>, 3> threePhase(std::size_t n, double f, double k_neg, double h5) {
  std::array<std::vector<double>, 3> u;
  for (int p = 0; p < 3; ++p)
    u[p] = sampled(n, [&](double t) {
      const double th = 2 * kPi * f * t + 0.3, sh = p * 2 * kPi / 3;
      return 155.0 * (std::sin(th - sh) + k_neg * std::sin(th + sh + 1.0) +
                      h5 * std::sin(5.0 * th + sh + 0.2));
    });
  return u;
}

// spaceVectorFrequency (metrics.h) on synthetic sets of known frequency: exact to rounding for
// a balanced sinusoid at the droop frequencies of the issue, in 20 ms, 50 ms and 0.2 s windows
// (1e-9 Hz: the least squares over up to 20000 angles, each rounded to ~1e-16 rad); within the
// stated bound with 1 % negative sequence and a 3 % fifth harmonic over 0.2 s (0.76 + 0.76 mHz:
// 2 mHz); NaN under half a nominal cycle and for a collapsed or absent voltage.
TEST(Metrics, SpaceVectorFrequencyOfKnownSets) {
  for (const double f : {49.14, 49.935, 50.0, 50.3}) {
    for (const double window : {0.02, 0.05, 0.2}) {
      const auto u = threePhase(static_cast<std::size_t>(window / kDt) + 1, f, 0.0, 0.0);
      EXPECT_NEAR(spaceVectorFrequency({u[0], u[1], u[2]}, kDt, kF), f, 1e-9) << f << " " << window;
    }
  }
  const auto dirty = threePhase(200001, 49.935, 0.01, 0.03);
  EXPECT_NEAR(spaceVectorFrequency({dirty[0], dirty[1], dirty[2]}, kDt, kF), 49.935, 2e-3);
  const auto short_set = threePhase(static_cast<std::size_t>(0.4 / kF / kDt), 50.0, 0.0, 0.0);
  EXPECT_TRUE(
      std::isnan(spaceVectorFrequency({short_set[0], short_set[1], short_set[2]}, kDt, kF)));
  const std::vector<double> zero(2000, 0.0);
  EXPECT_TRUE(std::isnan(spaceVectorFrequency({zero, zero, zero}, kDt, kF)));
  auto collapsed = threePhase(4001, 50.0, 0.0, 0.0);  // the voltage collapses half-way
  for (auto& x : collapsed)
    for (std::size_t k = 2000; k < x.size(); ++k) x[k] *= 0.01;
  EXPECT_TRUE(
      std::isnan(spaceVectorFrequency({collapsed[0], collapsed[1], collapsed[2]}, kDt, kF)));
}

// The inverter window's f_Hz is the space vector's (it read 0.1-0.2 Hz high in 50 ms windows
// at droop frequencies, and 0 in a 20 ms window, from u_o,a's phase drift over cycles of the
// nominal frequency): to 1e-9 Hz for a balanced u_o at 49.14 Hz in both.
TEST(Metrics, InverterWindowFrequencyExactInShortWindows) {
  for (const double window : {0.02, 0.05}) {
    const auto u = threePhase(static_cast<std::size_t>(window / kDt) + 1, 49.14, 0.0, 0.0);
    InverterSamples s;
    for (int k = 0; k < 3; ++k) s.uo[k] = u[k];
    const InverterWindow r = inverterWindow(s, kDt, window, kF, kNaN);
    EXPECT_NEAR(r.f_Hz, 49.14, 1e-9) << window;
  }
}

TEST(Metrics, BusWindowRmsOverWholeCyclesPeakOverAll) {
  std::vector<std::vector<double>> v(3);
  for (int k = 0; k < 3; ++k)
    v[k] = sampled(45001, [&](double t) {
      return (100.0 + k) * std::sin(2 * kPi * kF * t - k * 2 * kPi / 3);
    });
  const BusWindow b = busWindow({v[0], v[1], v[2]}, kDt, kF);
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(b.v_rms_V[k], (100.0 + k) / std::sqrt(2.0), 1e-9);
    EXPECT_NEAR(b.v_peak_V[k], 100.0 + k, 1e-5);
  }
}

// RunningBus (the bus window streamed, O(one cycle) memory) against the batch computation on
// the whole series (spaceVectorFrequency, then busWindow over the cycles of that f) on an
// unbalanced, distorted three-phase set at droop frequencies: f bit for bit (the same operations
// in the same order); the rms to 1e-12 relative (its sum is the batch sum reassociated once at
// the kept prefix, so the two differ by the sums' rounding, ~1e-16 x sqrt(2e5)). Windows shorter
// than a cycle (all samples), shorter than the prefix (two nominal cycles, kept whole) and
// longer; a set at 20 Hz (< f_nominal / 2) uses the nominal's cycles. add() never allocates.
TEST(Metrics, RunningBusEqualsTheBatchBusWindow) {
  for (const double f : {49.14, 50.3, 20.0}) {
    for (const double window : {0.015, 0.03, 0.0537, 0.2}) {
      const std::size_t n = static_cast<std::size_t>(window / kDt) + 1;
      const auto v = threePhase(n, f, 0.01, 0.03);
      RunningBus bus;
      bus.reserve(RunningBus::prefixSamples(n, kDt, kF / 2));
      const std::int64_t before = mg::test::allocationCount();
      for (std::size_t k = 0; k < n; ++k) bus.add(v[0][k], v[1][k], v[2][k]);
      EXPECT_EQ(mg::test::allocationCount(), before);
      const BusWindow r = bus.value(kDt, kF, kF / 2);
      const double f_batch = spaceVectorFrequency({v[0], v[1], v[2]}, kDt, kF);
      EXPECT_EQ(std::bit_cast<std::uint64_t>(r.f_Hz), std::bit_cast<std::uint64_t>(f_batch));
      const double f_span = std::isnan(f_batch) || f_batch < kF / 2 ? kF : f_batch;
      const BusWindow b = busWindow({v[0], v[1], v[2]}, kDt, f_span);
      for (int k = 0; k < 3; ++k)
        EXPECT_NEAR(r.v_rms_V[k], b.v_rms_V[k], 1e-12 * b.v_rms_V[k]) << f << " " << window;
    }
  }
  EXPECT_EQ(RunningBus::prefixSamples(1000, kDt, kF / 2), 1000u);
  EXPECT_EQ(RunningBus::prefixSamples(200001, kDt, kF / 2), 40002u);
}

// The running forms are compared with == : the window metrics of a run use them in place of the
// batch functions, and summary.json must not change by a bit.
TEST(Metrics, RunningFormsEqualTheBatchFunctionsBitForBit) {
  const auto x = sampled(47123, [](double t) {
    return 3.0 * std::sin(2 * kPi * kF * t + 0.3) + 0.2 * std::sin(2 * kPi * 19e3 * t) -
           0.5 * std::exp(-t / 5e-3);
  });
  RunningPeak peak;
  RunningMinimum low;
  RunningSum sum;
  RunningSettle settle{0.4};
  for (double v : x) {
    peak.add(v);
    low.add(v);
    sum.add(v);
    settle.add(v - 3.0 * std::sin(2 * kPi * kF * static_cast<double>(settle.n) * kDt + 0.3));
  }
  EXPECT_EQ(peak.value(), peakAbs(x));
  EXPECT_EQ(low.value(), minimum(x));
  EXPECT_EQ(sum.mean(), mean(x));
  EXPECT_EQ(sum.rms(), rms(x));
  std::vector<double> error(x.size());
  for (std::size_t k = 0; k < x.size(); ++k)
    error[k] = x[k] - 3.0 * std::sin(2 * kPi * kF * static_cast<double>(k) * kDt + 0.3);
  EXPECT_EQ(settle.value(kDt), settleTime(error, kDt, 0.4));
  EXPECT_GT(settle.value(kDt), 0.0);
  // The fundamental over the line span, with the phasor counted from the span's first sample
  // (longer than 1024 samples, so the phasor is re-anchored on the way).
  const auto span = lineSpan(x, kDt, kF);
  ASSERT_GT(span.size(), 2048u);
  Phasor z(kDt, kF, 1);
  RunningHarmonic h;
  for (double v : span) {
    h.add(v, z.z());
    z.advance();
  }
  EXPECT_EQ(h.amplitude(), harmonicAmplitude(span, kDt, kF, 1));
  // Empty: NaN, as the batch functions of an empty series.
  EXPECT_TRUE(std::isnan(RunningPeak{}.value()));
  EXPECT_TRUE(std::isnan(RunningMinimum{}.value()));
  EXPECT_TRUE(std::isnan(RunningSum{}.rms()));
  EXPECT_TRUE(std::isnan(RunningHarmonic{}.amplitude()));
  EXPECT_TRUE(std::isnan(RunningSettle{1.0}.value(kDt)));
}

// Consecutive sources with one key make a run; the rest, and runs under kMinRun, are gathered;
// slots follow the runs.
TEST(Metrics, SourceRunsGroupConsecutiveSourcesOfOneKey) {
  std::vector<double> lanes(9), pair(2), scattered(6);
  std::vector<const double*> sources;
  std::vector<int> keys;
  for (std::size_t k = 0; k < lanes.size(); ++k) {
    sources.push_back(&lanes[k]);
    keys.push_back(k < 4 ? 0 : 1);  // a run of 4 (key 0), one of 5 (key 1)
  }
  sources.push_back(&pair[1]);  // consecutive but too few: gathered, added out of order
  sources.push_back(&pair[0]);
  keys.insert(keys.end(), {1, 1});
  for (std::size_t k = 0; k < scattered.size(); k += 2) {
    sources.push_back(&scattered[k]);  // every other double: not consecutive
    keys.push_back(1);
  }
  const SourceRuns runs(sources, keys);
  ASSERT_EQ(runs.size(), sources.size());
  int consecutive = 0;
  std::size_t gathered = 0;
  for (const auto& r : runs.runs()) {
    if (r.base != nullptr) {
      ++consecutive;
      EXPECT_EQ(r.count, r.key == 0 ? 4u : 5u);
      EXPECT_EQ(r.base, &lanes[r.key == 0 ? 0 : 4]);
    } else {
      gathered += r.count;
      EXPECT_EQ(r.key, 1);
    }
    for (std::size_t k = 0; k < r.count; ++k) {
      const double* p = r.base != nullptr ? r.base + k : runs.gathered()[r.first + k];
      EXPECT_EQ(runs.gathered()[r.first + k], p);
    }
  }
  EXPECT_EQ(consecutive, 2);
  EXPECT_EQ(gathered, 5u);
  for (std::size_t i = 0; i < sources.size(); ++i)
    EXPECT_EQ(runs.gathered()[runs.slot(static_cast<int>(i))], sources[i]) << i;
}

// Bit for bit, NaN payloads included.
::testing::AssertionResult sameBits(double a, double b) {
  if (std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b))
    return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << a << " vs " << b;
}

// The bank against the batch functions and the one-signal running forms, on sources of every
// kind: a lane array (runs of consecutive doubles, of odd length, so the two-lane loops leave a
// scalar tail), the fields of an array of structs (gathered), a pair of consecutive doubles (too
// short for a run: gathered), reductions with different starts (runs split at the boundary), one
// start never reached; with NaN, -0, inf and a first sample NaN among the values.
TEST(Metrics, RunningBankEqualsTheBatchFunctionsBitForBit) {
  constexpr std::size_t kSteps = 3000, kLanes = 12;
  constexpr std::int64_t kFrom = 1000, kLateFrom = 1700, kNever = 5000;
  constexpr double kBand = 0.4;
  struct Unit {
    double p, pad, q;
  };
  std::vector<double> lanes(kLanes), pair(2);
  std::vector<Unit> units(3);
  std::vector<const double*> sources;
  for (auto& v : lanes) sources.push_back(&v);
  for (auto& u : units) {
    sources.push_back(&u.p);
    sources.push_back(&u.q);
  }
  for (auto& v : pair) sources.push_back(&v);
  const std::size_t count = sources.size();
  auto value = [&](std::size_t s, std::size_t j) {
    const double t = static_cast<double>(j) * kDt;
    // The odd ones decay into the band.
    const double envelope = s % 2 == 1 ? std::exp(-t / 5e-4) : 1.0;
    double v = envelope * (1.0 + 0.1 * static_cast<double>(s)) *
                   std::sin(2 * kPi * kF * t + 0.2 * static_cast<double>(s)) +
               0.3 * std::exp(-t / 4e-4) * std::cos(2 * kPi * 7e3 * t) +
               (s % 3 == 0 ? 1e-3 * static_cast<double>(j % 17) : 0.0);
    if (s == 1 && j == 0) v = kNaN;  // the first sample of a minimum
    if (s == 2 && j == 40) v = kNaN;
    if (s == 3 && j % 500 == 7) v = -0.0;
    if (s == 4 && j == 1200) v = std::numeric_limits<double>::infinity();
    if (s == kLanes + 1 && j == 2100) v = -kNaN;
    return v;
  };

  RunningBank bank;
  bank.setDt(kDt);
  struct Reduction {
    int id;
    std::size_t source;
    std::int64_t from;
    bool fundamental;
    double f_Hz;
  };
  std::vector<Reduction> peaks, minima, sums, errors;
  for (std::size_t s = 0; s < count; ++s) {
    peaks.push_back({bank.addPeak(sources[s]), s, 0, false, 0});
    minima.push_back({bank.addMinimum(sources[s]), s, 0, false, 0});
    // Lanes 0-4 from the start, 5-11 from kFrom, the gathered ones from kLateFrom; lane 0 again,
    // from a start never reached (no samples: NaN).
    const std::int64_t from = s < 5 ? 0 : s < kLanes ? kFrom : kLateFrom;
    sums.push_back({bank.addSum(sources[s], from), s, from, false, 0});
    // Errors: lanes 0-4 the fundamental of kF from kFrom, 5-11 that of 60 Hz from kLateFrom,
    // the gathered ones no fundamental.
    const bool lane = s < kLanes;
    const std::int64_t error_from = s < 5 ? kFrom : kLateFrom;
    const double f_Hz = s < 5 ? kF : 60.0;
    errors.push_back(
        {bank.addError(sources[s], error_from, kBand, lane, f_Hz), s, error_from, lane, f_Hz});
  }
  sums.push_back({bank.addSum(sources[0], kNever), 0, kNever, false, 0});
  bank.reserve();

  std::vector<std::vector<double>> series(count);
  const std::int64_t before = test::allocationCount();
  for (std::size_t j = 0; j < kSteps; ++j) {
    for (std::size_t s = 0; s < count; ++s) *const_cast<double*>(sources[s]) = value(s, j);
    bank.sample(static_cast<std::int64_t>(j));
  }
  EXPECT_EQ(test::allocationCount(), before) << "sample() allocates";
  for (std::size_t j = 0; j < kSteps; ++j)
    for (std::size_t s = 0; s < count; ++s) series[s].push_back(value(s, j));

  auto from = [&](const Reduction& r) {
    const auto& x = series[r.source];
    const auto f = std::min<std::size_t>(static_cast<std::size_t>(r.from), x.size());
    return std::span<const double>(x).subspan(f);
  };
  for (const Reduction& r : peaks) {
    EXPECT_TRUE(sameBits(bank.peak(r.id).value(), peakAbs(series[r.source]))) << r.source;
    EXPECT_EQ(bank.peak(r.id).n, kSteps);
  }
  for (const Reduction& r : minima) {
    RunningMinimum low;
    for (double v : series[r.source]) low.add(v);
    EXPECT_TRUE(sameBits(bank.minimum(r.id).value(), low.value())) << r.source;
    if (r.source != 1) {
      EXPECT_TRUE(sameBits(bank.minimum(r.id).value(), minimum(series[r.source])));
    }
  }
  EXPECT_TRUE(std::isnan(bank.minimum(minima[1].id).value()));  // NaN first: as RunningMinimum
  for (const Reduction& r : sums) {
    const RunningSum sum = bank.sum(r.id);
    EXPECT_EQ(sum.n, from(r).size()) << r.source;
    EXPECT_TRUE(sameBits(sum.mean(), mean(from(r)))) << r.source << " from " << r.from;
    EXPECT_TRUE(sameBits(sum.rms(), rms(from(r)))) << r.source << " from " << r.from;
  }
  EXPECT_TRUE(std::isnan(bank.sum(sums.back().id).mean()));
  for (const Reduction& r : errors) {
    const RunningError e = bank.error(r.id);
    EXPECT_TRUE(sameBits(e.peak.value(), peakAbs(series[r.source]))) << r.source;
    EXPECT_TRUE(sameBits(e.settle.value(kDt), settleTime(series[r.source], kDt, kBand)))
        << r.source;
    EXPECT_TRUE(sameBits(e.sum.rms(), rms(from(r)))) << r.source;
    if (r.fundamental) {
      EXPECT_TRUE(sameBits(e.fundamental.amplitude(), harmonicAmplitude(from(r), kDt, r.f_Hz, 1)))
          << r.source;
    } else {
      EXPECT_TRUE(std::isnan(e.fundamental.amplitude()));
    }
  }
  // The test means something: the values are not all NaN, and some settle inside the window.
  EXPECT_GT(bank.error(errors[0].id).sum.rms(), 0.5);
  EXPECT_GT(bank.error(errors[0].id).fundamental.amplitude(), 0.5);
  EXPECT_GT(bank.error(errors[5].id).settle.value(kDt), 0.0);
}

// thdPercent computes its harmonics several at a time; each must equal harmonicAmplitude's.
TEST(Metrics, ThdEqualsItsDefinitionBitForBit) {
  const auto x = sampled(40000, [](double t) {
    return 155.0 * std::sin(2 * kPi * kF * t + 0.1) + 3.0 * std::sin(2 * kPi * 5 * kF * t) +
           0.7 * std::sin(2 * kPi * 19e3 * t);
  });
  for (int max_harmonic : {1, 2, 9, 17, 50}) {
    const double fundamental = harmonicAmplitude(x, kDt, kF, 1);
    double sum = 0.0;
    for (int h = 2; h <= max_harmonic && h * kF < 0.5 / kDt; ++h) {
      const double a = harmonicAmplitude(x, kDt, kF, h);
      sum += a * a;
    }
    EXPECT_EQ(thdPercent(x, kDt, kF, max_harmonic), 100.0 * std::sqrt(sum) / fundamental)
        << max_harmonic;
  }
}

TEST(Metrics, InverterWindow) {
  const std::size_t n = 100001;  // 0.1 s
  const double window_s = 0.1;
  std::vector<std::vector<double>> uo(3), e(3), i_f(3), margin(3);
  for (int k = 0; k < 3; ++k) {
    const double shift = k * 2 * kPi / 3;
    uo[k] = sampled(n, [&](double t) {
      return 155.0 * std::sin(2 * kPi * kF * t - shift) +
             1.55 * std::sin(3 * (2 * kPi * kF * t - shift));
    });
    e[k] = sampled(n, [&](double t) {
      return 10.0 * std::exp(-t / 1e-5) + 0.5 * std::sin(2 * kPi * kF * t) +
             1.0 * std::sin(2 * kPi * 20e3 * t);
    });
    i_f[k] = sampled(n, [&](double t) { return (20.0 + k) * std::sin(2 * kPi * kF * t); });
    margin[k] = sampled(n, [&](double t) { return 50.0 - k + 10 * std::cos(2 * kPi * kF * t); });
  }
  const auto p =
      sampled(n, [](double t) { return 4800.0 + 100.0 * std::sin(2 * kPi * 100.0 * t); });
  const auto q = sampled(n, [](double) { return 2400.0; });
  InverterSamples s;
  for (int k = 0; k < 3; ++k) {
    s.uo[k] = uo[k];
    s.e[k] = e[k];
    s.i_f[k] = i_f[k];
    s.margin[k] = margin[k];
  }
  s.p = p;
  s.q = q;
  s.transitions = {4000, 4200, 4400};
  const InverterWindow w = inverterWindow(s, kDt, window_s, kF, 2.0);
  for (int k = 0; k < 3; ++k) {
    const auto& ph = w.phases[k];
    // The exponential adds about 2 * 10 V * tau / T = 2e-3 V to the DFT.
    EXPECT_NEAR(ph.e_line_V, 0.5, 3e-3) << k;
    EXPECT_NEAR(ph.thd_pct, 1.0, 1e-6) << k;
    EXPECT_NEAR(ph.fsw_Hz, (4000.0 + 200 * k) / 2 / window_s, 1e-9);
    EXPECT_NEAR(ph.precision_margin_min_V, 40.0 - k, 1e-6);
    EXPECT_NEAR(ph.e_peak_V, 10.0, 0.2);
    // |e| <= 0.5 + 1 + 10 exp(-t/tau) stays within 2 V after at most tau ln(10 / 0.5).
    EXPECT_GT(ph.settle_s, 0.0);
    EXPECT_LT(ph.settle_s, 1e-5 * std::log(10.0 / 0.5) + 2e-6);
  }
  EXPECT_NEAR(w.p_W, 4800.0, 1e-6);
  EXPECT_NEAR(w.q_var, 2400.0, 1e-9);
  EXPECT_NEAR(w.f_Hz, 50.0, 1e-6);
  EXPECT_NEAR(w.i_peak_A, 22.0, 1e-4);
}

TEST(Metrics, WindowShorterThanACycleHasNoLineQuantities) {
  InverterSamples s;
  std::vector<double> x = sampled(5001, [](double t) { return std::sin(314.159 * t); });
  for (int k = 0; k < 3; ++k) s.uo[k] = s.e[k] = s.i_f[k] = s.margin[k] = x;
  s.p = s.q = x;
  const InverterWindow w = inverterWindow(s, kDt, 0.005, kF, 0.0);
  EXPECT_TRUE(std::isnan(w.phases[0].e_line_V));
  EXPECT_TRUE(std::isnan(w.phases[0].thd_pct));
  EXPECT_TRUE(std::isnan(w.phases[0].settle_s));  // no band
  EXPECT_FALSE(std::isnan(w.phases[0].e_rms_V));  // over the whole window instead
}

}  // namespace
}  // namespace mg::cases::metrics

namespace mg::cases::metrics {
namespace {

// Fortescue on phasors built from known sequence sets: each set comes back exactly (to rounding,
// 1e-12 of unit phasors).
TEST(Metrics, SequenceComponentsOfKnownSets) {
  const std::complex<double> a = std::polar(1.0, 2.0 * std::numbers::pi / 3.0);
  const std::complex<double> x0 = std::polar(0.3, 0.4), x1 = std::polar(1.0, -0.2),
                             x2 = std::polar(0.5, 2.5);
  // Phase a, b, c of the sum of a zero-, a positive- and a negative-sequence set.
  const std::array<std::complex<double>, 3> abc{x0 + x1 + x2, x0 + a * a * x1 + a * x2,
                                                x0 + a * x1 + a * a * x2};
  const Sequence s = sequenceComponents(abc);
  EXPECT_NEAR(std::abs(s.zero - x0), 0.0, 1e-12);
  EXPECT_NEAR(std::abs(s.positive - x1), 0.0, 1e-12);
  EXPECT_NEAR(std::abs(s.negative - x2), 0.0, 1e-12);
  // An SLG fault's currents (I_a only): I0 = I1 = I2 = I_a / 3.
  const Sequence slg = sequenceComponents({std::complex<double>(3.0, -1.5), 0.0, 0.0});
  for (const auto& x : {slg.zero, slg.positive, slg.negative})
    EXPECT_NEAR(std::abs(x - std::complex<double>(1.0, -0.5)), 0.0, 1e-15);
  EXPECT_TRUE(std::isnan(angleDeg(0.0)));
  EXPECT_NEAR(angleDeg(std::complex<double>(0.0, 2.0)), 90.0, 1e-12);
}

// The rms phasor of sqrt2 X cos(w t + phi) over whole cycles is X at angle phi (referred to cos
// at the first sample), exact to rounding: 1e-9 of X over 200000 samples; a 3rd harmonic and a
// dc component over whole cycles add nothing (the DFT's orthogonality over whole cycles).
TEST(Metrics, FundamentalPhasorOverWholeCycles) {
  const double phi = 0.7;
  const auto x = sampled(200000, [&](double t) {
    return std::numbers::sqrt2 * 10.0 * std::cos(2 * kPi * kF * t + phi) +
           3.0 * std::sin(6 * kPi * kF * t) + 4.0;
  });
  const std::complex<double> p = fundamentalPhasor(x, kDt, kF);
  EXPECT_NEAR(std::abs(p), 10.0, 1e-8);
  EXPECT_NEAR(std::arg(p), phi, 1e-9);
}

// The moving one-cycle mean of i(t) = A sin(w t + b) + D exp(-t / tau) from t = 0: the
// sinusoid's sum over any whole cycle of N = 1 / (f dt) samples is 0 (to rounding), so the largest
// |mean| is the first cycle's, D (1/N) sum_{k<N} exp(-k dt / tau), a geometric sum computed here.
// A window shorter than a cycle has none (NaN).
TEST(Metrics, DcOffsetPeakIsTheFirstCycleMeanOfTheDecay) {
  const double amp = 100.0, d = -60.0, tau = 0.03, dt = 1e-5;
  const auto x = sampled(
      20000,
      [&](double t) { return amp * std::sin(2 * kPi * kF * t + 0.3) + d * std::exp(-t / tau); },
      dt);
  const std::size_t n = 2000;  // one cycle
  const double r = std::exp(-dt / tau);
  const double expected = std::abs(d) * (1.0 - std::pow(r, n)) / (1.0 - r) / static_cast<double>(n);
  EXPECT_NEAR(dcOffsetPeak(x, dt, kF), expected, 1e-9 * amp);
  // The continuous limit (tau / T)(1 - exp(-T / tau)) is within dt / (2 tau) of it.
  EXPECT_NEAR(expected / std::abs(d), tau / 0.02 * (1.0 - std::exp(-0.02 / tau)), 0.5 * dt / tau);
  // A pure sinusoid has no offset (rounding: 1e-10 of its amplitude).
  const auto s = sampled(
      20000, [&](double t) { return amp * std::sin(2 * kPi * kF * t + 1.1); }, dt);
  EXPECT_NEAR(dcOffsetPeak(s, dt, kF), 0.0, 1e-10 * amp);
  EXPECT_TRUE(std::isnan(dcOffsetPeak(std::span<const double>(x).first(1999), dt, kF)));
}

// A branch window on synthetic currents and voltages: a balanced set v (230 V rms at 48 Hz, off
// the 50 Hz nominal, 2500 samples a cycle) and i lagging by 30 degrees (10 A rms) with a
// negative-sequence part (2 A), over 0.1 s (12001 samples, 4.8 cycles: a line span of the last 4,
// 10000 samples): rms per phase, peak, the sequence currents at the measured frequency (48 Hz to
// 1e-9 Hz, so the phasors are exact to rounding; the angle reference is cos at the span's first
// sample, where v_a's own angle is 0 by construction), and P, Q = 3 V I1 cos / sin 30 degrees (the
// negative-sequence current does no mean power with a positive-sequence voltage over whole
// cycles).
TEST(Metrics, BranchWindowOfAKnownSet) {
  const double f = 48.0, dt = 1.0 / (48.0 * 2500.0), v = 230.0, i1 = 10.0, i2 = 2.0, lag = kPi / 6;
  const std::size_t n = 12001;
  const double t_span = static_cast<double>(n - 10000) * dt;
  std::array<std::vector<double>, 3> vs, is;
  for (int k = 0; k < 3; ++k) {
    const double shift = -2.0 * kPi / 3.0 * k;  // positive sequence a, b, c
    vs[k] = sampled(
        n,
        [&](double t) {
          return std::numbers::sqrt2 * v * std::cos(2 * kPi * f * (t - t_span) + shift);
        },
        dt);
    is[k] = sampled(
        n,
        [&](double t) {
          const double w = 2 * kPi * f * (t - t_span);
          return std::numbers::sqrt2 * (i1 * std::cos(w - lag + shift) + i2 * std::cos(w - shift));
        },
        dt);
  }
  BranchSamples s;
  for (int k = 0; k < 3; ++k) {
    s.v_from[k] = vs[k];
    s.v_to[k] = vs[k];
    s.i[k] = is[k];
  }
  const BranchWindow r = branchWindow(s, dt, 50.0);
  EXPECT_NEAR(r.f_Hz, f, 1e-9);
  EXPECT_NEAR(std::abs(r.sequence.positive), i1, 1e-9);
  EXPECT_NEAR(angleDeg(r.sequence.positive), -30.0, 1e-7);
  EXPECT_NEAR(std::abs(r.sequence.negative), i2, 1e-9);
  EXPECT_NEAR(angleDeg(r.sequence.negative), 0.0, 1e-7);
  EXPECT_NEAR(std::abs(r.sequence.zero), 0.0, 1e-9);
  // Phase rms from the two sequences: |I1 e^{-j lag} + I2 a^{+-k}|.
  for (int k = 0; k < 3; ++k) {
    const double shift = -2.0 * kPi / 3.0 * k;
    const double expected = std::abs(std::polar(i1, -lag + shift) + std::polar(i2, -shift));
    EXPECT_NEAR(r.i_rms_A[k], expected, 1e-9) << k;
    EXPECT_NEAR(r.i_peak_A[k], std::numbers::sqrt2 * expected, 1e-3) << k;  // sampled peak
  }
  EXPECT_NEAR(r.p_from_W, 3 * v * i1 * std::cos(lag), 1e-6);
  EXPECT_NEAR(r.q_from_var, 3 * v * i1 * std::sin(lag), 1e-6);
  EXPECT_EQ(r.p_to_W, r.p_from_W);
  // Bus sequence voltages of the same set: V1 = 230 at 0 degrees, no V2, V0.
  const BusSequence b = busSequence(s.v_from, dt, 50.0);
  EXPECT_NEAR(std::abs(b.v.positive), v, 1e-9);
  EXPECT_NEAR(angleDeg(b.v.positive), 0.0, 1e-7);
  EXPECT_NEAR(b.unbalance, 0.0, 1e-12);
}

}  // namespace
}  // namespace mg::cases::metrics
