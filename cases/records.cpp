// The COMTRADE record and the plots of a run (records.h), from what the model held in memory
// (cases/model.h) and from waveforms.csv.
#include "cases/records.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>
#include <vector>

#include "cases/model.h"
#include "cases/outputs.h"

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

Json writePlots(const Model& m, const fs::path& dir, std::int64_t rows) {
  std::vector<PlotGroup> groups;
  std::map<std::string, std::size_t> index;
  for (std::size_t i = 0; i < m.channels.size(); ++i) {
    const auto& c = m.channels[i];
    auto [it, fresh] = index.emplace(c.group, groups.size());
    if (fresh) groups.push_back({c.group + ".png", c.element + ": " + c.quantity, c.unit, {}, {}});
    groups[it->second].columns.push_back(static_cast<int>(i) + 2);
    groups[it->second].titles.push_back(c.phase.empty() ? c.quantity : c.phase);
  }
  const auto files =
      makePlots((dir / "waveforms.csv").string(), rows, (dir / "plots").string(), groups);
  Json list = Json::array();
  for (const auto& f : files) list.push_back(fs::relative(f, dir).string());
  return list;
}

}  // namespace mg::cases
