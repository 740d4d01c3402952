// The COMTRADE record and the plots of a run (records.h), from what the model held in memory
// (cases/model.h) and from waveforms.csv.
#include "cases/records.h"

#include <cctype>
#include <map>
#include <vector>

#include "cases/model.h"
#include "cases/outputs.h"

namespace mg::cases {

namespace fs = std::filesystem;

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
  writeComtrade(m.spec.comtrade(), base, m.spec.f_nominal_hz(),
                m.dt * static_cast<double>(m.ct_every), m.ct_times, analog, status_channels);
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
