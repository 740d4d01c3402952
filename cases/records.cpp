// The COMTRADE record and the plots of a run (records.h), from what the model held in memory
// (cases/model.h) and from waveforms.csv.
#include "cases/records.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <vector>

#include "cases/kinds.h"
#include "cases/model.h"
#include "cases/outputs.h"
#include "cases/plots.h"
#include "core/error.h"

namespace mg::cases {

namespace fs = std::filesystem;

ComtradeTiming comtradeTiming(const Model& m) {
  ComtradeTiming t;
  // Steps per second as a whole number when dt is 1 / an integer to within rounding (1e-5 s:
  // 100000, not 99999.99999999999), so the rate is a quotient of integers, rounded once.
  const double per_s = 1.0 / m.dt, whole = std::round(per_s);
  const double steps_per_s = std::abs(per_s - whole) <= 1e-9 * whole ? whole : per_s;
  t.rate_Hz = steps_per_s / static_cast<double>(m.ct_every);
  // A step's time in whole nanoseconds: exact for any dt that is a whole number of ns.
  const double step_ns = m.dt * 1e9, whole_ns = std::round(step_ns);
  auto ns = [&](std::int64_t n) {
    return std::abs(step_ns - whole_ns) <= 1e-9 * whole_ns
               ? n * static_cast<std::int64_t>(whole_ns)
               : std::llround(static_cast<double>(n) * step_ns);
  };
  const std::int64_t start = m.ct_start >= 0 ? m.ct_start : m.ct_first;
  t.start_ns = ns(start);
  t.trigger_ns = ns(m.ct_trigger);
  return t;
}

std::string writeComtradeRecord(const Model& m, const fs::path& dir) {
  std::vector<ComtradeAnalog> analog;
  for (std::size_t i = 0; i < m.ct_channels.size(); ++i) {
    const auto& c = m.ct_channels[i];
    std::string phase = c.phase;
    for (char& ch : phase) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
    analog.push_back({c.column.substr(0, c.column.size() - c.unit.size() - 1), phase, c.element,
                      c.unit, &m.ct_values[i]});
  }
  std::vector<ComtradeStatus> status_channels;
  for (std::size_t i = 0; i < m.ct_switches.size(); ++i)
    status_channels.push_back(
        {m.ct_switches[i].first + "_closed", m.ct_switches[i].first, &m.ct_status[i]});
  const std::string base = (dir / m.spec.comtrade().path()).string();
  writeComtrade(m.spec.comtrade(), base, m.spec.f_nominal_hz(), comtradeTiming(m), m.ct_times,
                analog, status_channels);
  return m.spec.comtrade().path() + ".cfg";
}

namespace {

// Above this many units of one kind a plot shows their spread (plots.h).
constexpr std::size_t kMaxUnitsPerPlot = 8;
// Points per trace after decimation (min/max preserving, plots.h).
constexpr std::size_t kPointsPerTrace = 2000;
// Worst units named (and drawn) in an aggregated plot.
constexpr std::size_t kWorstUnits = 3;

// The per-unit base of channel `c` of kind `kind` (0: none; plots.h KindWords::base_name).
double perUnitBase(const Model& m, const std::string& kind, const Channel& c) {
  const double sqrt2 = std::sqrt(2.0);
  if (kind == "bus:v") {
    const auto [k, i] = findElement(m.spec, c.element);
    return i >= 0 ? m.spec.buses(i).v_ll_rms_v() * std::sqrt(2.0 / 3.0) : 0.0;
  }
  if (!m.bank || (kind.rfind("inv:", 0) != 0 && kind.rfind("outer:", 0) != 0)) return 0.0;
  const int i = m.bank->index(c.element);
  if (i < 0) return 0.0;
  const auto& p = m.bank->params(i);
  const double s_VA = std::hypot(p.rating.p_W, p.rating.q_var);
  const std::string q = kind.substr(kind.find(':') + 1);
  if (q == "uo" || q == "ud" || q == "e" || q == "emf" || q == "margin")
    return sqrt2 * p.reference.v_rms_V;
  if (q == "if" || q == "io")
    return p.reference.v_rms_V > 0 ? sqrt2 * s_VA / (3.0 * p.reference.v_rms_V) : 0.0;
  if (q == "vdc") return p.dc.v_nominal_V;
  if (q == "p" || q == "q" || q == "P" || q == "Q") return s_VA;
  if (q == "U" || q == "E") return p.reference.v_rms_V;
  if (q == "f") return m.spec.f_nominal_hz();
  return 0.0;
}

std::vector<PlotSignal> plotSignals(const Model& m) {
  std::vector<PlotSignal> out;
  for (std::size_t i = 0; i < m.channels.size(); ++i) {
    const Channel& c = m.channels[i];
    const auto [kind, index] = findElement(m.spec, c.element);
    std::string k;
    if (kind && std::string(kind->noun) == "inverter")
      k = c.quantity.rfind("outer_", 0) == 0 ? "outer:" + c.quantity.substr(6)
                                             : "inv:" + c.quantity;
    else
      k = std::string(kind ? kind->noun : "element") + ":" + c.quantity;
    out.push_back({static_cast<int>(i) + 1, k, c.element, c.phase, c.unit, 0.0});
    out.back().base = perUnitBase(m, k, c);
  }
  return out;
}

// One plot while waveforms.csv is read: its series per row, decimated, and their extremes.
struct PlotState {
  const RunPlot* plot = nullptr;
  std::vector<double> scale;  // per signal: 1 / base, or 1
  std::vector<int> phase_of;  // per signal: index into plot->phases
  std::size_t series = 0;     // aggregated: 3 per phase (min, median, max), then every signal
  MinMaxDecimator decimated{0, 1};
  std::vector<double> row, scratch, deviation;
  double after_lo = NAN, after_hi = NAN, before_lo = NAN, before_hi = NAN;
};

PlotState startPlot(const RunPlot& p, const std::vector<PlotSignal>& signals, std::size_t bucket) {
  PlotState s;
  s.plot = &p;
  for (std::size_t i : p.signals) {
    s.scale.push_back(p.per_unit ? 1.0 / signals[i].base : 1.0);
    s.phase_of.push_back(static_cast<int>(
        std::find(p.phases.begin(), p.phases.end(), signals[i].phase) - p.phases.begin()));
  }
  s.series = (p.aggregated ? 3 * p.phases.size() : 0) + p.signals.size();
  s.decimated = MinMaxDecimator(s.series, bucket);
  s.row.assign(s.series, 0.0);
  s.deviation.assign(p.signals.size(), 0.0);
  return s;
}

void extend(double& lo, double& hi, double v) {
  if (!(v >= lo)) lo = std::isnan(lo) || v < lo ? v : lo;
  if (!(v <= hi)) hi = std::isnan(hi) || v > hi ? v : hi;
}

// One row of waveforms.csv (`values`, t_s first) into the plot.
void addRow(PlotState& s, const std::vector<PlotSignal>& signals, const std::vector<double>& values,
            bool after_startup) {
  const RunPlot& p = *s.plot;
  const std::size_t first = p.aggregated ? 3 * p.phases.size() : 0;
  for (std::size_t k = 0; k < p.signals.size(); ++k)
    s.row[first + k] = values[static_cast<std::size_t>(signals[p.signals[k]].column)] * s.scale[k];
  double& lo = after_startup ? s.after_lo : s.before_lo;
  double& hi = after_startup ? s.after_hi : s.before_hi;
  if (p.aggregated) {
    for (std::size_t ph = 0; ph < p.phases.size(); ++ph) {
      s.scratch.clear();
      for (std::size_t k = 0; k < p.signals.size(); ++k)
        if (s.phase_of[k] == static_cast<int>(ph)) s.scratch.push_back(s.row[first + k]);
      const Spread sp = spreadOf(s.scratch);
      s.row[3 * ph] = sp.min, s.row[3 * ph + 1] = sp.median, s.row[3 * ph + 2] = sp.max;
      extend(lo, hi, sp.min), extend(lo, hi, sp.max);
    }
    if (after_startup)
      for (std::size_t k = 0; k < p.signals.size(); ++k)
        s.deviation[k] =
            std::max(s.deviation[k], std::abs(s.row[first + k] - s.row[3 * s.phase_of[k] + 1]));
  } else {
    for (double v : s.row) extend(lo, hi, v);
  }
  s.decimated.add(values[0], s.row.data());
}

// Reads waveforms.csv row by row into every plot.
void readWaveforms(const fs::path& csv, std::vector<PlotState>& plots,
                   const std::vector<PlotSignal>& signals, double startup_s) {
  std::ifstream in(csv, std::ios::binary);
  if (!in) throw OutputError("--plot: cannot read " + csv.string());
  std::string line;
  std::getline(in, line);  // the header
  std::vector<double> values(signals.size() + 1);
  while (std::getline(in, line)) {
    const char* c = line.data();
    const char* const end = c + line.size();
    std::size_t n = 0;
    while (c < end && n < values.size()) {
      const char* next = parsePlotNumber(c, end, values[n]);
      if (next == c) break;
      ++n;
      c = next < end && *next == ',' ? next + 1 : next;
    }
    if (n < values.size()) continue;  // a partial last line
    for (auto& p : plots) addRow(p, signals, values, values[0] >= startup_s);
  }
  for (auto& p : plots) p.decimated.finish();
}

// The curves of an aggregated plot: per phase a min/max band and the median, then the worst
// units' traces; writes the columns they use into `cols` (series indices).
std::vector<PlotCurve> spreadCurves(const PlotState& s, const std::vector<PlotSignal>& signals,
                                    std::vector<std::size_t>& cols, std::string& worst_names) {
  const RunPlot& p = *s.plot;
  std::vector<PlotCurve> curves;
  for (std::size_t ph = 0; ph < p.phases.size(); ++ph) {
    const std::string phase = p.phases[ph].empty() ? "" : " phase " + p.phases[ph];
    const std::string colour = p.phases.size() == 1 ? unitColour(4) : phaseColour(ph);
    cols.push_back(3 * ph), cols.push_back(3 * ph + 2), cols.push_back(3 * ph + 1);
    const int c = static_cast<int>(cols.size()) - 1;  // data columns: t, then cols
    curves.push_back({c, c + 1, "min-max" + phase, colour, 1.0});
    curves.push_back({c + 2, 0, "median" + phase, colour, 2.0});
  }
  const std::size_t first = 3 * p.phases.size();
  // Worst units: the largest deviation of any of their phases, each unit once.
  std::vector<double> by_unit(p.elements.size(), 0.0);
  std::vector<std::size_t> worst_signal(p.elements.size(), 0);
  for (std::size_t k = 0; k < p.signals.size(); ++k) {
    const auto u = static_cast<std::size_t>(
        std::find(p.elements.begin(), p.elements.end(), signals[p.signals[k]].element) -
        p.elements.begin());
    if (s.deviation[k] > by_unit[u]) by_unit[u] = s.deviation[k], worst_signal[u] = k;
  }
  const auto worst = worstUnits(by_unit, kWorstUnits);
  // Their traces: for one value per unit; three phases of switching ripple over the bands would
  // hide them, so per-phase kinds name the worst units only (in the title).
  const bool draw = p.phases.size() == 1;
  for (std::size_t w = 0; w < worst.size(); ++w) {
    const std::size_t k = worst_signal[worst[w]];
    char dev[64];
    std::snprintf(dev, sizeof dev, "%.3g", by_unit[worst[w]]);
    const std::string label = traceLabel(signals[p.signals[k]]);
    worst_names += (w ? ", " : "") + label + " (" + dev + ")";
    if (!draw) continue;
    cols.push_back(first + k);
    curves.push_back({static_cast<int>(cols.size()) + 1, 0,
                      label + " (max |x - median| " + dev + ")",
                      w == 0 ? "#000000" : (w == 1 ? "#CC79A7" : "#E69F00"), 1.0});
  }
  return curves;
}

// The curves of a plot of a few units: colour per unit (Okabe-Ito), shade per phase; one unit's
// phases in three Okabe-Ito colours.
std::vector<PlotCurve> unitCurves(const PlotState& s, const std::vector<PlotSignal>& signals,
                                  std::vector<std::size_t>& cols) {
  const RunPlot& p = *s.plot;
  std::vector<PlotCurve> curves;
  for (std::size_t k = 0; k < p.signals.size(); ++k) {
    const PlotSignal& sig = signals[p.signals[k]];
    const auto u = static_cast<std::size_t>(
        std::find(p.elements.begin(), p.elements.end(), sig.element) - p.elements.begin());
    const auto ph = static_cast<std::size_t>(s.phase_of[k]);
    const std::string colour = p.elements.size() == 1 && p.phases.size() > 1
                                   ? phaseColour(ph)
                                   : phaseShade(unitColour(u), ph);
    cols.push_back(k);
    curves.push_back({static_cast<int>(cols.size()) + 1, 0, traceLabel(sig), colour, 1.5});
  }
  return curves;
}

std::string dataText(const MinMaxDecimator& d, const std::vector<std::size_t>& cols) {
  std::string text;
  char buf[32];
  for (std::size_t r = 0; r < d.size(); ++r) {
    std::snprintf(buf, sizeof buf, "%.9g", d.times()[r]);
    text += buf;
    for (std::size_t c : cols) {
      std::snprintf(buf, sizeof buf, " %.10g", d.series(c)[r]);
      text += buf;
    }
    text += '\n';
  }
  return text;
}

DrawnPlot drawPlot(const PlotState& s, const std::vector<PlotSignal>& signals,
                   const fs::path& plot_dir, double startup_s) {
  const RunPlot& p = *s.plot;
  DrawnPlot d;
  d.file = p.file;
  d.data = p.file.substr(0, p.file.size() - 4) + ".dat";
  d.ylabel = p.ylabel;
  std::vector<std::size_t> cols;
  std::string worst;
  d.curves = p.aggregated ? spreadCurves(s, signals, cols, worst) : unitCurves(s, signals, cols);
  d.y = yRange(s.after_lo, s.after_hi, s.before_lo, s.before_hi);
  d.title = p.title;
  if (!worst.empty()) d.title += "\nfurthest from the median (max |x - median|): " + worst;
  if (d.y.clipped) {
    char note[96];
    std::snprintf(note, sizeof note, "\ny-range from t >= %.3g s: the start-up is clipped",
                  startup_s);
    d.title += note;
  }
  writeTextFile((plot_dir / d.data).string(), dataText(s.decimated, cols));
  return d;
}

// An event's label, or without one its action and target ("load_on ld3").
std::string eventName(const Event& e) {
  if (!e.label().empty()) return e.label();
  if (e.action_case() == Event::ACTION_NOT_SET) return "event";
  const auto* field = Event::descriptor()->FindFieldByNumber(e.action_case());
  std::string name = field->name();
  if (field->type() == google::protobuf::FieldDescriptor::TYPE_STRING)
    name += " " + e.GetReflection()->GetString(e, field);
  return name;
}

}  // namespace

Json writePlots(const Model& m, const fs::path& dir, std::int64_t rows) {
  const std::vector<PlotSignal> signals = plotSignals(m);
  const std::vector<RunPlot> plots =
      groupRunPlots(signals, m.spec.outputs().plot_per_unit(), kMaxUnitsPerPlot);
  const std::size_t bucket = decimationBucket(rows, kPointsPerTrace);
  std::vector<PlotState> states;
  for (const auto& p : plots) states.push_back(startPlot(p, signals, bucket));
  // The start-up: the first two nominal cycles (or outputs.plot_y_from_s) stay out of the
  // y-range.
  const double startup_s = m.spec.outputs().has_plot_y_from_s() ? m.spec.outputs().plot_y_from_s()
                                                                : 2.0 / m.spec.f_nominal_hz();
  readWaveforms(dir / "waveforms.csv", states, signals, startup_s);
  const fs::path plot_dir = dir / "plots";
  fs::create_directories(plot_dir);
  std::vector<DrawnPlot> drawn;
  for (const auto& s : states) drawn.push_back(drawPlot(s, signals, plot_dir, startup_s));
  std::vector<PlotEvent> events;
  for (const auto& e : m.spec.events()) {
    events.push_back({e.t_s(), eventName(e)});
  }
  runGnuplot(plot_dir.string(),
             [&](const std::string& terminal) { return runPlotScript(terminal, drawn, events); });
  Json list = Json::array();
  for (const auto& d : drawn) list.push_back(fs::relative(plot_dir / d.file, dir).string());
  return list;
}

}  // namespace mg::cases
