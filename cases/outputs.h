// Output files of a run: text files, the COMTRADE record, gnuplot PNGs.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "cases/case.pb.h"
#include "core/comtrade.h"

namespace mg::cases {

// Writes the whole file (to a temporary name, then renamed, so it is never half written).
// Throws InputError naming the path on failure.
void writeTextFile(const std::string& path, const std::string& text);

// One analog channel of a COMTRADE record: values are in the channel's unit.
struct ComtradeAnalog {
  std::string name, phase, circuit, unit;
  const std::vector<double>* values = nullptr;
};
struct ComtradeStatus {
  std::string name, circuit;
  const std::vector<std::uint8_t>* values = nullptr;
};
// Writes <base_path>.cfg/.dat of samples taken every `period_s` from t = 0 (times given).
void writeComtrade(const Comtrade& spec, const std::string& base_path, double line_frequency_Hz,
                   double period_s, const std::vector<double>& times_s,
                   const std::vector<ComtradeAnalog>& analog,
                   const std::vector<ComtradeStatus>& status);

// One plot: columns of waveforms.csv (1-based, after t_s in column 1) drawn against time.
struct PlotGroup {
  std::string file;   // PNG name, e.g. "b2_v.png"
  std::string title;  // e.g. "bus b2: v"
  std::string unit;   // y axis unit
  std::vector<int> columns;
  std::vector<std::string> titles;  // one per column, e.g. "a"
};
// Runs gnuplot on csv_path into plot_dir; returns the PNG paths written. Throws InputError if
// gnuplot is missing or fails (the message says to install gnuplot-nox).
std::vector<std::string> makePlots(const std::string& csv_path, std::int64_t rows,
                                   const std::string& plot_dir,
                                   const std::vector<PlotGroup>& groups);

}  // namespace mg::cases
