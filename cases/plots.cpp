// Run plots: grouping, words, spread, decimation, script (plots.h).
#include "cases/plots.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <map>

#include "cases/outputs.h"

namespace mg::cases {

namespace {

struct KindRow {
  const char* kind;
  const char* what;
  const char* noun;
  const char* base_name;
};
// Every probe kind and quantity of cases/kinds/*.cpp (resolve): what it is, of what element, and
// its per-unit base (records.cpp computes the value).
constexpr KindRow kKinds[] = {
    {"bus:v", "Phase voltages", "bus", "nominal phase peak"},
    {"line:i", "Phase currents", "line", ""},
    {"source:i", "Phase currents", "source", ""},
    {"breaker:i", "Phase currents", "breaker", ""},
    {"load:i", "Phase currents", "load", ""},
    {"fault:i", "Fault currents", "fault", ""},
    {"inv:uo", "Terminal voltages u_o", "inverter", "reference phase peak"},
    {"inv:ud", "Voltage references u_d", "inverter", "reference phase peak"},
    {"inv:e", "Tracking errors e = u_o - u_d", "inverter", "reference phase peak"},
    {"inv:if", "Filter currents i_f", "inverter", "rated peak current"},
    {"inv:io", "Output currents i_o", "inverter", "rated peak current"},
    {"inv:s", "Sliding variables s", "inverter", ""},
    {"inv:serr", "SSMC compensation s_err", "inverter", ""},
    {"inv:bridge", "Bridge states E/v_dc", "inverter", ""},
    {"inv:emf", "Bridge emf E", "inverter", "reference phase peak"},
    {"inv:margin", "Precision-region margins", "inverter", "reference phase peak"},
    {"inv:vdc", "DC-link voltages", "inverter", "nominal v_dc"},
    {"inv:idc", "DC-side bridge currents", "inverter", ""},
    {"inv:p", "Instantaneous active power p", "inverter", "rating S"},
    {"inv:q", "Instantaneous reactive power q", "inverter", "rating S"},
    {"outer:P", "Active power P (filtered)", "inverter", "rating S"},
    {"outer:Q", "Reactive power Q (filtered)", "inverter", "rating S"},
    {"outer:p", "Outer-loop instantaneous p", "inverter", "rating S"},
    {"outer:q", "Outer-loop instantaneous q", "inverter", "rating S"},
    {"outer:U", "Terminal voltage U (filtered rms)", "inverter", "reference rms"},
    {"outer:E", "Reference magnitude E (rms)", "inverter", "reference rms"},
    {"outer:f", "Frequency f", "inverter", "nominal frequency"},
    {"outer:theta", "Reference angle theta", "inverter", ""},
};

// The quantity's symbol for the y axis: "u_o", "i_f", "v_dc", "P".
std::string symbolOf(const std::string& kind) {
  static const std::map<std::string, std::string> kSymbols = {
      {"uo", "u_o"},     {"ud", "u_d"},   {"if", "i_f"},   {"io", "i_o"},
      {"serr", "s_err"}, {"vdc", "v_dc"}, {"idc", "i_dc"}, {"theta", "theta"}};
  const std::string q = kind.substr(kind.find(':') + 1);
  const auto it = kSymbols.find(q);
  return it == kSymbols.end() ? q : it->second;
}

std::string unitWords(const std::string& unit) { return unit == "V_per_s" ? "V/s" : unit; }

std::string nameList(const std::vector<std::string>& names) {
  std::string s;
  for (std::size_t k = 0; k < names.size(); ++k) s += (k ? ", " : "") + names[k];
  return s;
}

std::string formatNumber(const char* format, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

// Plural of an element noun, for "of 50 inverters".
std::string plural(const std::string& noun) {
  if (noun == "bus") return "buses";
  return noun + "s";
}

}  // namespace

KindWords kindWords(const std::string& kind) {
  std::string file = kind;
  std::replace(file.begin(), file.end(), ':', '_');
  for (const auto& k : kKinds)
    if (kind == k.kind) return {k.what, k.noun, file, k.base_name};
  return {kind, "element", file, ""};
}

std::string traceLabel(const PlotSignal& s) {
  const std::string noun = kindWords(s.kind).noun;
  // Inverters are named as they are ("inv1"); other elements with their kind ("bus B2").
  std::string label = noun == "inverter" ? s.element : noun + " " + s.element;
  if (s.phase.empty()) return label;
  return label + (s.kind == "fault:i" ? " pole " : " phase ") + s.phase;
}

std::vector<RunPlot> groupRunPlots(const std::vector<PlotSignal>& signals, bool per_unit,
                                   std::size_t max_units) {
  std::vector<RunPlot> plots;
  std::map<std::string, std::size_t> index;
  for (std::size_t i = 0; i < signals.size(); ++i) {
    const auto& s = signals[i];
    auto [it, fresh] = index.emplace(s.kind, plots.size());
    if (fresh) {
      plots.emplace_back();
      plots.back().kind = s.kind;
      plots.back().per_unit = per_unit;
    }
    RunPlot& p = plots[it->second];
    p.signals.push_back(i);
    p.per_unit = p.per_unit && s.base > 0.0;
    if (std::find(p.elements.begin(), p.elements.end(), s.element) == p.elements.end())
      p.elements.push_back(s.element);
    if (std::find(p.phases.begin(), p.phases.end(), s.phase) == p.phases.end())
      p.phases.push_back(s.phase);
  }
  for (auto& p : plots) {
    const KindWords w = kindWords(p.kind);
    const PlotSignal& first = signals[p.signals.front()];
    p.aggregated = p.elements.size() > max_units;
    p.file = w.file + ".png";
    const std::string unit = p.per_unit ? "pu of " + w.base_name : unitWords(first.unit);
    const std::string where =
        p.aggregated
            ? std::to_string(p.elements.size()) + " " + plural(w.noun) + " (spread)"
            : (w.noun == "inverter" ? ""
                                    : (p.elements.size() > 1 ? plural(w.noun) : w.noun) + " ") +
                  nameList(p.elements);
    p.title = w.what + " of " + where + " [" + unit + "]";
    p.ylabel = symbolOf(p.kind) + " [" + unit + "]";
  }
  return plots;
}

Spread spreadOf(std::vector<double>& values) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (values.empty()) return {nan, nan, nan};
  const std::size_t n = values.size();
  const auto mid = values.begin() + static_cast<std::ptrdiff_t>(n / 2);
  std::nth_element(values.begin(), mid, values.end());
  double median = *mid;
  if (n % 2 == 0) median = 0.5 * (median + *std::max_element(values.begin(), mid));
  const auto [lo, hi] = std::minmax_element(values.begin(), values.end());
  return {*lo, median, *hi};
}

std::vector<std::size_t> worstUnits(const std::vector<double>& deviation, std::size_t count) {
  std::vector<std::size_t> order(deviation.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
  // NaN (a unit without samples after the start-up) sorts last: as -infinity.
  auto key = [&](std::size_t k) {
    return std::isnan(deviation[k]) ? -std::numeric_limits<double>::infinity() : deviation[k];
  };
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return key(a) > key(b); });
  order.resize(std::min(count, order.size()));
  return order;
}

MinMaxDecimator::MinMaxDecimator(std::size_t series, std::size_t bucket)
    : bucket_(std::max<std::size_t>(bucket, 1)),
      lo_(series),
      hi_(series),
      lo_at_(series),
      hi_at_(series),
      out_(series) {}

void MinMaxDecimator::add(double t, const double* values) {
  if (bucket_ <= 2) {
    t_.push_back(t);
    for (std::size_t k = 0; k < out_.size(); ++k) out_[k].push_back(values[k]);
    return;
  }
  if (filled_ == 0) t_first_ = t;
  t_last_ = t;
  for (std::size_t k = 0; k < out_.size(); ++k) {
    // NaN never wins a comparison; the first value seeds both extremes.
    if (filled_ == 0 || values[k] < lo_[k]) lo_[k] = values[k], lo_at_[k] = filled_;
    if (filled_ == 0 || values[k] > hi_[k]) hi_[k] = values[k], hi_at_[k] = filled_;
  }
  if (++filled_ == bucket_) flush();
}

void MinMaxDecimator::flush() {
  if (filled_ == 0) return;
  t_.push_back(t_first_);
  if (filled_ > 1) t_.push_back(t_last_);
  for (std::size_t k = 0; k < out_.size(); ++k) {
    const bool lo_first = lo_at_[k] <= hi_at_[k];
    out_[k].push_back(lo_first ? lo_[k] : hi_[k]);
    if (filled_ > 1) out_[k].push_back(lo_first ? hi_[k] : lo_[k]);
  }
  filled_ = 0;
}

void MinMaxDecimator::finish() { flush(); }

std::size_t decimationBucket(std::int64_t rows, std::size_t points) {
  const std::size_t buckets = std::max<std::size_t>(points / 2, 1);
  if (rows <= static_cast<std::int64_t>(points)) return 1;
  return (static_cast<std::size_t>(rows) + buckets - 1) / buckets;
}

YRange yRange(double after_lo, double after_hi, double before_lo, double before_hi) {
  YRange r;
  if (!std::isfinite(after_lo) || !std::isfinite(after_hi)) {  // no data after the start-up
    after_lo = before_lo;
    after_hi = before_hi;
    before_lo = before_hi = std::numeric_limits<double>::quiet_NaN();
  }
  if (!std::isfinite(after_lo) || !std::isfinite(after_hi)) after_lo = -1.0, after_hi = 1.0;
  double span = after_hi - after_lo;
  const double magnitude = std::max(std::abs(after_lo), std::abs(after_hi));
  if (span <= 1e-12 * magnitude || span == 0.0) span = magnitude > 0.0 ? 0.02 * magnitude : 2.0;
  const double mid = 0.5 * (after_lo + after_hi);
  const double half = 0.5 * std::max(span, after_hi - after_lo) * 1.1;  // 5% margin each side
  r.lo = mid - half;
  r.hi = mid + half;
  r.clipped = (std::isfinite(before_lo) && before_lo < r.lo) ||
              (std::isfinite(before_hi) && before_hi > r.hi);
  // Ticks are about a tenth of the range apart: enough digits to tell them apart.
  const int step_exp = static_cast<int>(std::floor(std::log10(2.0 * half / 10.0)));
  const double big = std::max(std::abs(r.lo), std::abs(r.hi));
  if (big >= 1e5 || big < 1e-3) {
    const int digits = std::max(1, static_cast<int>(std::floor(std::log10(big))) - step_exp);
    r.format = "%." + std::to_string(std::min(digits, 12)) + "e";
  } else {
    r.format = "%." + std::to_string(std::clamp(-step_exp, 0, 12)) + "f";
  }
  return r;
}

std::string unitColour(std::size_t unit) {
  // Okabe & Ito (2008), yellow last: it is the faintest on white.
  static const char* kColours[] = {"#000000", "#E69F00", "#56B4E9", "#009E73",
                                   "#0072B2", "#D55E00", "#CC79A7", "#F0E442"};
  return kColours[unit % 8];
}

std::string phaseShade(const std::string& colour, std::size_t phase) {
  if (phase % 3 == 0 || colour.size() != 7) return colour;
  int rgb[3];
  for (int k = 0; k < 3; ++k) rgb[k] = std::stoi(colour.substr(1 + 2 * k, 2), nullptr, 16);
  // b: 45% towards black, c: 55% towards white; black itself (no darker shade): 45% and 70%
  // towards white.
  const bool black = rgb[0] + rgb[1] + rgb[2] < 60;
  std::string out = "#";
  for (int c : rgb) {
    int v = 0;
    if (phase % 3 == 1)
      v = black ? static_cast<int>(c + (255 - c) * 0.45) : static_cast<int>(c * 0.55);
    else
      v = static_cast<int>(c + (255 - c) * (black ? 0.7 : 0.55));
    char hex[8];
    std::snprintf(hex, sizeof hex, "%02X", std::clamp(v, 0, 255));
    out += hex;
  }
  return out;
}

std::string phaseColour(std::size_t phase) {
  static const char* kPhases[] = {"#0072B2", "#D55E00", "#009E73"};
  return kPhases[phase % 3];
}

// A number of waveforms.csv at `c`, to within a few ulp (enough for a plot): its decimal digits
// (up to 19) and exponent, scaled by a power of ten. libstdc++'s std::from_chars and strtod round
// exactly and cost most of the plots' time on a long run (perf: 30 % of a 100001-row run). Other
// forms (nan, inf, more digits) go to strtod. Returns the end of the number, `c` if none.
const char* parsePlotNumber(const char* c, const char* end, double& out) {
  const char* p = c;
  const bool negative = p < end && *p == '-';
  if (negative || (p < end && *p == '+')) ++p;
  std::uint64_t mantissa = 0;
  int digits = 0, exponent = 0;
  const char* first = p;
  for (; p < end && *p >= '0' && *p <= '9'; ++p)
    if (digits < 19)
      mantissa = mantissa * 10 + static_cast<unsigned>(*p - '0'), ++digits;
    else
      ++exponent;
  if (p < end && *p == '.')
    for (++p; p < end && *p >= '0' && *p <= '9'; ++p)
      if (digits < 19)
        mantissa = mantissa * 10 + static_cast<unsigned>(*p - '0'), ++digits, --exponent;
  const bool plain = p > first && !(p == first + 1 && *first == '.');
  if (plain && p < end && (*p == 'e' || *p == 'E')) {
    const char* q = p + 1;
    const bool neg_exp = q < end && *q == '-';
    if (neg_exp || (q < end && *q == '+')) ++q;
    int e = 0;
    const char* e_first = q;
    for (; q < end && *q >= '0' && *q <= '9' && e < 10000; ++q) e = e * 10 + (*q - '0');
    if (q > e_first) exponent += neg_exp ? -e : e, p = q;
  }
  if (!plain || exponent < -300 || exponent > 300 || (p < end && *p != ',' && *p != '\r')) {
    std::string text(c, static_cast<std::size_t>(end - c));  // strtod needs a terminated string
    char* stop = nullptr;
    out = std::strtod(text.c_str(), &stop);
    return c + (stop - text.c_str());
  }
  static const auto kPowers = [] {
    std::array<double, 23> t{};
    t[0] = 1.0;
    for (std::size_t k = 1; k < t.size(); ++k) t[k] = t[k - 1] * 10.0;  // exact up to 1e22
    return t;
  }();
  double v = static_cast<double>(mantissa);
  if (exponent >= 0)
    v = exponent < 23 ? v * kPowers[static_cast<std::size_t>(exponent)]
                      : v * std::pow(10.0, exponent);
  else
    v = -exponent < 23 ? v / kPowers[static_cast<std::size_t>(-exponent)]
                       : v * std::pow(10.0, exponent);
  out = negative ? -v : v;
  return p;
}

namespace {

std::string eventMarks(const std::vector<PlotEvent>& events) {
  std::string s;
  for (std::size_t k = 0; k < events.size(); ++k) {
    const std::string t = formatNumber("%.9g", events[k].t_s);
    s += "set arrow from " + t + ", graph 0 to " + t +
         ", graph 1 nohead dashtype 2 linecolor rgb '#555555' back\n";
    // Labels of close events step down so they do not cover each other.
    s += "set label " + gnuplotQuoted(events[k].name) + " at " + t + ", graph " +
         formatNumber("%.2f", 0.96 - 0.05 * static_cast<double>(k % 4)) +
         " left offset 0.4,0 font ',9' textcolor rgb '#333333' noenhanced front\n";
  }
  return s;
}

std::string curveClause(const std::string& data, const PlotCurve& c) {
  const std::string colour = " linecolor rgb '" + c.colour + "'";
  if (c.column_hi > 0)
    return gnuplotQuoted(data) + " using 1:" + std::to_string(c.column) + ":" +
           std::to_string(c.column_hi) + " with filledcurves fillstyle transparent solid 0.25" +
           colour + " title " + gnuplotQuoted(c.title) + " noenhanced";
  return gnuplotQuoted(data) + " using 1:" + std::to_string(c.column) + " with lines linewidth " +
         formatNumber("%.3g", c.width) + colour + " title " + gnuplotQuoted(c.title) +
         " noenhanced";
}

}  // namespace

std::string runPlotScript(const std::string& terminal, const std::vector<DrawnPlot>& plots,
                          const std::vector<PlotEvent>& events) {
  std::string s = "# Rerun from this folder: gnuplot plots.gp\n";
  s += "set grid\nset key outside right top\nset xlabel 't [s]'\nset autoscale xfix\n";
  s += eventMarks(events);
  for (const auto& p : plots) {
    // libgd's png draws transparent fills (the spread's bands) only in truecolor, at about twice
    // the cost: only plots with a band ask for it.
    const bool band = std::any_of(p.curves.begin(), p.curves.end(),
                                  [](const PlotCurve& c) { return c.column_hi > 0; });
    s += "set terminal " + terminal + (band && terminal == "png" ? " truecolor" : "") +
         " size 1400,560\n";
    s += "set output " + gnuplotQuoted(p.file) + "\n";
    s += "set title " + gnuplotQuoted(p.title) + " noenhanced\n";
    s += "set ylabel " + gnuplotQuoted(p.ylabel) + " noenhanced\n";
    s += "set yrange [" + formatNumber("%.9g", p.y.lo) + ":" + formatNumber("%.9g", p.y.hi) + "]\n";
    s += "set format y " + gnuplotQuoted(p.y.format) + "\n";
    s += "plot ";
    for (std::size_t k = 0; k < p.curves.size(); ++k)
      s += (k ? ", \\\n     " : "") + curveClause(p.data, p.curves[k]);
    s += "\n";
  }
  return s;
}

}  // namespace mg::cases
