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

// Output folders (`run --out DIR`, and each case folder of a sweep). The rule:
//  - DIR must not exist, or be an empty folder; a non-empty DIR is refused (InputError) unless
//    `force`, and even then only if it holds a previous run's case.pbtxt or is a sweep folder
//    holding case_* folders (so --force never wipes a folder microgrid did not write);
//  - the run writes into the sibling DIR.tmp-<pid> and renames it to DIR when it ends, whether
//    it ended ok, failed, diverged or was interrupted: outputs are always found at DIR. Only a
//    killed process (SIGKILL, power loss) leaves DIR.tmp-<pid> behind.
// Throws InputError if `dir` may not be written (the message says what to do).
void checkOutputDir(const std::string& dir, bool force);
// Checks `dir`, then creates and returns its working folder DIR.tmp-<pid> (a stale one of the
// same name, left by a killed process with this pid, is removed first).
std::string beginOutputDir(const std::string& dir, bool force);
// Moves the working folder to `dir` (removing `dir` first if `force`, or if it is empty).
// Throws InputError naming both folders if that fails; the outputs then stay in `work`.
void commitOutputDir(const std::string& work, const std::string& dir, bool force);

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
