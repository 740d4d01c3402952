// Run plots (cases/plots.h): grouping and words, spread across units, worst units, min/max
// decimation, y-range and tick format, palette.
#include "cases/plots.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <string>
#include <vector>

#include "cases/outputs.h"

namespace mg::cases {
namespace {

PlotSignal sig(int column, const std::string& kind, const std::string& element,
               const std::string& phase, const std::string& unit, double base = 0.0) {
  return {column, kind, element, phase, unit, base};
}

TEST(Plots, GroupsByKindInOrderOfFirstAppearance) {
  const std::vector<PlotSignal> s = {
      sig(1, "inv:if", "inv1", "a", "A", 20.0),   sig(2, "inv:if", "inv1", "b", "A", 20.0),
      sig(3, "outer:P", "inv1", "", "W", 5000.0), sig(4, "inv:if", "inv2", "a", "A", 20.0),
      sig(5, "bus:v", "B2", "a", "V", 325.0),     sig(6, "outer:P", "inv2", "", "W", 5000.0)};
  const auto plots = groupRunPlots(s, false, 8);
  ASSERT_EQ(plots.size(), 3u);
  EXPECT_EQ(plots[0].file, "inv_if.png");
  EXPECT_EQ(plots[0].signals, (std::vector<std::size_t>{0, 1, 3}));
  EXPECT_EQ(plots[0].elements, (std::vector<std::string>{"inv1", "inv2"}));
  EXPECT_EQ(plots[0].phases, (std::vector<std::string>{"a", "b"}));
  EXPECT_EQ(plots[0].title, "Filter currents i_f of inv1, inv2 [A]");
  EXPECT_EQ(plots[0].ylabel, "i_f [A]");
  EXPECT_FALSE(plots[0].aggregated);
  EXPECT_EQ(plots[1].file, "outer_P.png");
  EXPECT_EQ(plots[1].signals, (std::vector<std::size_t>{2, 5}));
  EXPECT_EQ(plots[2].title, "Phase voltages of bus B2 [V]");
  EXPECT_EQ(traceLabel(s[0]), "inv1 phase a");
  EXPECT_EQ(traceLabel(s[2]), "inv1");
  EXPECT_EQ(traceLabel(s[4]), "bus B2 phase a");
  EXPECT_EQ(traceLabel(sig(7, "fault:i", "f1", "ag", "A")), "fault f1 pole ag");
}

TEST(Plots, PerUnitOnlyWhereEverySignalHasABase) {
  const std::vector<PlotSignal> s = {sig(1, "inv:if", "inv1", "a", "A", 20.0),
                                     sig(2, "line:i", "L1", "a", "A", 0.0),
                                     sig(3, "inv:if", "inv2", "a", "A", 0.0)};
  const auto plots = groupRunPlots(s, true, 8);
  ASSERT_EQ(plots.size(), 2u);
  EXPECT_FALSE(plots[0].per_unit);  // inv2 has no base: the whole kind stays in A
  EXPECT_EQ(plots[0].ylabel, "i_f [A]");
  const auto pu = groupRunPlots({s[0]}, true, 8);
  EXPECT_TRUE(pu[0].per_unit);
  EXPECT_EQ(pu[0].ylabel, "i_f [pu of rated peak current]");
}

TEST(Plots, ManyUnitsAreAggregated) {
  std::vector<PlotSignal> s;
  for (int k = 0; k < 9; ++k)
    s.push_back(sig(k + 1, "outer:P", "inv" + std::to_string(k), "", "W"));
  EXPECT_TRUE(groupRunPlots(s, false, 9).size() == 1 && !groupRunPlots(s, false, 9)[0].aggregated);
  const auto plots = groupRunPlots(s, false, 8);
  ASSERT_EQ(plots.size(), 1u);
  EXPECT_TRUE(plots[0].aggregated);
  EXPECT_EQ(plots[0].title, "Active power P (filtered) of 9 inverters (spread) [W]");
}

TEST(Plots, SpreadOfKnownSamples) {
  std::vector<double> odd = {5.0, -1.0, 3.0, 9.0, 2.0};
  const Spread a = spreadOf(odd);
  EXPECT_EQ(a.min, -1.0);
  EXPECT_EQ(a.median, 3.0);
  EXPECT_EQ(a.max, 9.0);
  std::vector<double> even = {4.0, 1.0, 10.0, 2.0};
  const Spread b = spreadOf(even);
  EXPECT_EQ(b.min, 1.0);
  EXPECT_EQ(b.median, 3.0);  // (2 + 4) / 2
  EXPECT_EQ(b.max, 10.0);
  std::vector<double> none;
  EXPECT_TRUE(std::isnan(spreadOf(none).median));
}

TEST(Plots, WorstUnitsLargestFirst) {
  EXPECT_EQ(worstUnits({0.5, 3.0, 1.0, 3.0, 2.0}, 3), (std::vector<std::size_t>{1, 3, 4}));
  EXPECT_EQ(worstUnits({0.5, NAN, 1.0}, 5), (std::vector<std::size_t>{2, 0, 1}));
}

TEST(Plots, DecimationKeepsEachBucketsExtremesInOrder) {
  // Bucket of 4 rows: (t 0..3) values 1, 5, -2, 0 -> min -2 at row 2 after max 5 at row 1: the
  // points are (0, 5) then (3, -2). The second bucket (t 4..5, partial): 7, 6 -> (4, 7), (5, 6).
  MinMaxDecimator d(2, 4);
  const double a[] = {1, 5, -2, 0, 7, 6};
  for (int r = 0; r < 6; ++r) {
    const double v[2] = {a[r], -a[r]};
    d.add(r, v);
  }
  d.finish();
  EXPECT_EQ(d.times(), (std::vector<double>{0, 3, 4, 5}));
  EXPECT_EQ(d.series(0), (std::vector<double>{5, -2, 7, 6}));
  EXPECT_EQ(d.series(1), (std::vector<double>{-5, 2, -7, -6}));
  EXPECT_EQ(decimationBucket(3000, 3000), 1u);
  EXPECT_EQ(decimationBucket(40001, 3000), 27u);  // ceil(40001 / 1500): <= 2 * 1500 points
}

TEST(Plots, YRangeFromAfterTheStartUpWithDistinctTicks) {
  // 4800 W +- 0.02 W: ticks 0.004 apart need three decimals (the docs' P plots had "4800" seven
  // times with gnuplot's %g).
  const YRange p = yRange(4799.98, 4800.02, 4700.0, 4800.0);
  EXPECT_NEAR(p.lo, 4800.0 - 0.022, 1e-9);
  EXPECT_NEAR(p.hi, 4800.0 + 0.022, 1e-9);
  EXPECT_TRUE(p.clipped);  // the start-up's 4700 is outside
  EXPECT_EQ(p.format, "%.3f");
  const YRange v = yRange(-325.0, 325.0, -300.0, 300.0);
  EXPECT_FALSE(v.clipped);
  EXPECT_EQ(v.format, "%.0f");
  const YRange flat = yRange(50.0, 50.0, NAN, NAN);  // constant: a 2% band around it
  EXPECT_NEAR(flat.hi - flat.lo, 1.1, 1e-12);
}

TEST(Plots, PaletteIsOkabeItoWithPhaseShades) {
  EXPECT_EQ(unitColour(1), "#E69F00");
  EXPECT_EQ(unitColour(9), "#E69F00");  // cycles over 8
  EXPECT_EQ(phaseShade("#E69F00", 0), "#E69F00");
  EXPECT_EQ(phaseShade("#E69F00", 1), "#7E5700");  // 55% of each channel
  EXPECT_EQ(phaseShade("#E69F00", 2), "#F3D38C");  // 55% towards white
  EXPECT_EQ(phaseShade("#000000", 1), "#727272");  // black: shades towards white
  EXPECT_EQ(phaseColour(1), "#D55E00");
}

TEST(Plots, ParsesCsvNumbersToWithinAFewUlp) {
  // Shortest exact forms as waveforms.csv writes them, and the forms strtod takes over.
  for (const std::string text :
       {"0", "-0", "1", "0.019600000000000003", "-255.9504", "1163.8167199130035", "1e-05",
        "2.5e-300", "-3.75E+12", "123456789012345678901234", "49.41809203209548", "nan", "inf",
        "-inf", "1e400"}) {
    double parsed = 0.0;
    const char* end = parsePlotNumber(text.data(), text.data() + text.size(), parsed);
    EXPECT_EQ(end, text.data() + text.size()) << text;
    const double exact = std::strtod(text.c_str(), nullptr);
    if (std::isnan(exact)) {
      EXPECT_TRUE(std::isnan(parsed)) << text;
    } else if (std::isinf(exact) || exact == 0.0) {
      EXPECT_EQ(parsed, exact) << text;
    } else {
      // Decimal digits times one power of ten: two roundings of 2^-53 each, 4e-16 with margin.
      EXPECT_NEAR(parsed / exact, 1.0, 4e-16) << text;
    }
  }
  double v = 7.0;
  const std::string bad = "x1";
  EXPECT_EQ(parsePlotNumber(bad.data(), bad.data() + bad.size(), v), bad.data());
}

// The one quoting of every plot script (run, sweep and decouple plots): gnuplot doubles a quote
// inside single quotes and cannot hold a new line there; the shell closes and reopens its quote.
TEST(PlotScripts, QuotingOfGnuplotStringsAndShellWords) {
  EXPECT_EQ(gnuplotQuoted("inv1's P"), "'inv1''s P'");
  EXPECT_EQ(gnuplotQuoted("a\nb"), "'a'.\"\\n\".'b'");
  EXPECT_EQ(gnuplotQuoted(""), "''");
  EXPECT_EQ(shellQuoted("out/it's"), "'out/it'\\''s'");
}

}  // namespace
}  // namespace mg::cases
