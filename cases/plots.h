// The plots of a run (`microgrid run --plot`): the probed signals grouped by quantity kind, one
// PNG per kind overlaying every probed unit of it, or for many units one PNG of their spread.
// The grouping, the words, the spread across units, the decimation and the gnuplot script are pure
// functions here (tested in tests/cases/plots_test.cpp); cases/records.cpp feeds them the model's
// channels and waveforms.csv.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace mg::cases {

// One column of waveforms.csv as the plots see it.
struct PlotSignal {
  int column = 0;       // 0-based column of waveforms.csv (0 is t_s)
  std::string kind;     // quantity kind "<probe>:<quantity>": "bus:v", "inv:if", "outer:P", ...
  std::string element;  // "inv1"
  std::string phase;    // "a", "b", "c", a fault pole ("ag"), or "" (one value per element)
  std::string unit;     // "V", "A", "W", "var", "Hz", "V_per_s", "pu", "rad"
  double base = 0.0;    // per-unit base in `unit` (0: none, the plot stays in `unit`)
};

// What a quantity kind is, in words.
struct KindWords {
  std::string what;       // "Filter currents i_f"
  std::string noun;       // "inverter" (the element kind, for legends and titles)
  std::string file;       // PNG stem: "inv_if"
  std::string base_name;  // what the per-unit base is: "rated peak current", "" if none
};
KindWords kindWords(const std::string& kind);

// The legend entry of a signal: "inv1 phase a", "bus B2 phase a", "fault f1 pole ag", "inv1".
std::string traceLabel(const PlotSignal& s);

// One PNG: the signals of one kind.
struct RunPlot {
  std::string kind;
  std::string file;    // "inv_if.png"
  std::string title;   // "Filter currents i_f of inv1, inv2 [A]"
  std::string ylabel;  // "i_f [A]" or "i_f [pu of rated peak current]"
  bool per_unit = false;
  bool aggregated = false;            // more than max_units units: their spread
  std::vector<std::size_t> signals;   // indices into the signal list, in its order
  std::vector<std::string> elements;  // the units, in order of first appearance
  std::vector<std::string> phases;    // the phases, in order of first appearance ("" for none)
};
// One plot per kind, in order of first appearance; a kind with more than `max_units` units is
// aggregated. `per_unit`: every kind whose signals all have a base is drawn in per unit.
std::vector<RunPlot> groupRunPlots(const std::vector<PlotSignal>& signals, bool per_unit,
                                   std::size_t max_units);

// The spread of one sample across units.
struct Spread {
  double min = 0.0, median = 0.0, max = 0.0;  // median: the mean of the middle two if even
};
// `values` is reordered. Empty: NaNs.
Spread spreadOf(std::vector<double>& values);

// The indices of the (at most) `count` largest deviations, largest first (ties: lower index).
std::vector<std::size_t> worstUnits(const std::vector<double>& deviation, std::size_t count);

// Min/max-preserving decimation of series sampled together: rows are taken in buckets of
// `bucket` rows; each bucket gives two points, at its first and last time, holding each
// series's minimum and maximum over the bucket in the order they occurred (so a switching ripple's
// envelope stays as wide as in the data). bucket <= 2 keeps every row.
class MinMaxDecimator {
 public:
  MinMaxDecimator(std::size_t series, std::size_t bucket);
  void add(double t, const double* values);  // `series` values
  void finish();                             // flushes a partial bucket
  const std::vector<double>& times() const { return t_; }
  const std::vector<double>& series(std::size_t k) const { return out_[k]; }
  std::size_t size() const { return t_.size(); }

 private:
  void flush();
  std::size_t bucket_;
  std::size_t filled_ = 0;
  double t_first_ = 0.0, t_last_ = 0.0;
  std::vector<double> lo_, hi_;
  std::vector<std::size_t> lo_at_, hi_at_;
  std::vector<double> t_;
  std::vector<std::vector<double>> out_;
};
// Rows per bucket so that `rows` rows give at most about 2 * `points` / 2 points per trace.
std::size_t decimationBucket(std::int64_t rows, std::size_t points);

// The y-axis range of a plot: from the data after the start-up, with a margin.
struct YRange {
  double lo = 0.0, hi = 0.0;
  bool clipped = false;  // the start-up went outside it
  std::string format;    // gnuplot tick format with enough digits for the range ("%.3f")
};
// `after_*`: the extremes after the start-up; `before_*`: during it (NaN if none).
YRange yRange(double after_lo, double after_hi, double before_lo, double before_hi);

// Colours: Okabe-Ito (colour-blind safe) for units; shades for phases.
std::string unitColour(std::size_t unit);  // "#E69F00", ... cycles over 8
// Phase k of a unit: a full colour, b darker, c lighter.
std::string phaseShade(const std::string& colour, std::size_t phase);
std::string phaseColour(std::size_t phase);  // one unit's phases: blue, vermillion, bluish green

// A drawn plot: its data file (columns: t, then one per curve or two per band) and curves.
struct PlotCurve {
  int column = 0;     // 1-based in the data file
  int column_hi = 0;  // a band's upper edge (then `column` is its lower edge); 0: a line
  std::string title, colour;
  double width = 1.0;
};
struct DrawnPlot {
  std::string file, data, title, ylabel;  // file names relative to the plots folder
  std::vector<PlotCurve> curves;
  YRange y;
};
struct PlotEvent {
  double t_s = 0.0;
  std::string name;
};
// The gnuplot script, run from the plots folder (every path in it is relative to it).
std::string runPlotScript(const std::string& terminal, const std::vector<DrawnPlot>& plots,
                          const std::vector<PlotEvent>& events);
// Parses the number at `c` (before `end`) of waveforms.csv into `out`, to within a few ulp (a
// plot's need; about 4x faster than strtod, which rounds exactly). Returns the end of the number,
// `c` if there is none.
const char* parsePlotNumber(const char* c, const char* end, double& out);

}  // namespace mg::cases
