// Output files of a run: text files, the COMTRADE record, gnuplot PNGs.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "cases/case.pb.h"
#include "core/comtrade.h"

namespace mg::cases {

// Writes the whole file (to a temporary name, then renamed, so it is never half written).
// Throws OutputError naming the path and the reason (disk full, ...) on failure.
void writeTextFile(const std::string& path, const std::string& text);

// summary.json is written when a run starts, padded with spaces to `reserve_bytes` (JSON allows
// trailing white space), so a disk that fills up during the run cannot leave it without one.
// Throws OutputError.
void reserveTextFile(const std::string& path, const std::string& text, std::size_t reserve_bytes);
// Replaces a reserved file with `text`: atomically (writeTextFile) when the disk has room; if not,
// in place inside the reserved bytes; if `text` does not fit there, `short_text` in place. Returns
// "" when `text` was written atomically, else what happened (for the run's error). Throws
// OutputError only if nothing could be written.
std::string replaceReservedFile(const std::string& path, const std::string& text,
                                const std::string& short_text);

// Output folders (`run --out DIR`, `decouple --out DIR`, and each case folder of a sweep).
// The rule, checked before anything is created or removed:
//  - DIR is resolved in full: made absolute, `.` and `..` applied, and symbolic links followed on
//    the part that exists. A DIR that is the current folder or one above it is refused, however it
//    is spelled (`nosuch/..`, a link to `..`). A link as DIR (or in it) is followed: the outputs go
//    into its target and the link stays; a link whose target does not exist is refused.
//  - DIR must not exist, or be an empty folder. A non-empty DIR is refused unless `force`, and
//    even then only if everything in it is something microgrid writes: case.pbtxt, summary.json,
//    waveforms.csv, decoupling.csv, sweep.csv, sweep_shard_I_of_N.csv, plots/ (its PNGs,
//    .dat data, plots.gp, gnuplot.log), the COMTRADE files its case.pbtxt names, the case_* and
//    variant folders of sweeps and decouple studies (each by the same rule), and the *.tmp files of
//    those. Anything else is refused by name, and nothing is removed.
//  - DIR (or the folder that would hold it) must be writable, and a DIR to replace must not be a
//    mount point, so a folder that cannot be replaced is refused before the run, not after it.
//  - The run writes into the sibling DIR.tmp-<pid> and renames it to DIR when it ends, whether it
//    ended ok, failed, diverged or was interrupted: outputs are always found at DIR. Only a killed
//    process (SIGKILL, a second Ctrl-C, power loss) leaves DIR.tmp-<pid> behind.
// Throws InputError if `dir` may not be written (the message says what to do).
void checkOutputDir(const std::string& dir, bool force);
// The absolute folder `dir` names, resolved as checkOutputDir does (InputError if refused).
std::string resolvedOutputDir(const std::string& dir);
// Checks `dir`, then creates and returns its working folder DIR.tmp-<pid> (a stale one of the
// same name, left by a killed process with this pid, is removed first). InputError as above;
// OutputError if the folder cannot be created for want of space.
std::string beginOutputDir(const std::string& dir, bool force);
// Moves the working folder to `dir` (replacing an empty `dir`, or with `force` a microgrid one,
// which is removed only after the new outputs are in place) and returns where the outputs are.
// Throws OutputError naming both folders if that fails; the outputs then stay in `work`.
std::string commitOutputDir(const std::string& work, const std::string& dir, bool force);

// A name from the case or sweep that becomes a file or folder name inside an output folder
// (metadata.name, a sweep's name, each part of comtrade.path): empty if `name` is a plain name,
// else why not (absolute, `..`, `.`, a hidden name, a separator, a control character, too long).
// `allow_slash`: `name` may be a relative path of such names.
std::string outputNameProblem(const std::string& name, bool allow_slash, std::size_t max_bytes);

// One analog channel of a COMTRADE record: values are in the channel's unit.
struct ComtradeAnalog {
  std::string name, phase, circuit, unit;
  const std::vector<double>* values = nullptr;
};
struct ComtradeStatus {
  std::string name, circuit;
  const std::vector<std::uint8_t>* values = nullptr;
};
// When a record's samples were taken: their rate [Hz] (from whole step counts, so 50000 and not
// 49999.99999999999) and the run's times of the first sample and of the trigger, each a whole
// number of nanoseconds after t = 0 (the .cfg's timestamps after 01/01/1970,00:00:00).
struct ComtradeTiming {
  double rate_Hz = 0.0;
  std::int64_t start_ns = 0, trigger_ns = 0;
};
// Writes <base_path>.cfg/.dat of samples at times_s [s] after the start.
void writeComtrade(const Comtrade& spec, const std::string& base_path, double line_frequency_Hz,
                   const ComtradeTiming& timing, const std::vector<double>& times_s,
                   const std::vector<ComtradeAnalog>& analog,
                   const std::vector<ComtradeStatus>& status);

// A gnuplot single-quoted string (a new line in it joined as "\n"), for every plot script.
std::string gnuplotQuoted(const std::string& s);
// A POSIX shell single-quoted word.
std::string shellQuoted(const std::string& s);

// One plot: columns of waveforms.csv (1-based, after t_s in column 1) drawn against time.
struct PlotGroup {
  std::string file;   // PNG name, e.g. "b2_v.png"
  std::string title;  // e.g. "bus b2: v"
  std::string unit;   // y axis unit
  std::vector<int> columns;
  std::vector<std::string> titles;  // one per column, e.g. "a"
};
// Writes `script_for(terminal)` to plot_dir/plots.gp and runs gnuplot on it from plot_dir (so
// plots.gp reruns there: its paths are relative), trying the png terminal, then pngcairo. Throws
// InputError if gnuplot is missing or fails (the message says to install gnuplot-nox).
void runGnuplot(const std::string& plot_dir,
                const std::function<std::string(const std::string& terminal)>& script_for);
// Runs gnuplot on csv_path into plot_dir; returns the PNG paths written. Throws InputError if
// gnuplot is missing or fails (the message says to install gnuplot-nox).
std::vector<std::string> makePlots(const std::string& csv_path, std::int64_t rows,
                                   const std::string& plot_dir,
                                   const std::vector<PlotGroup>& groups);

}  // namespace mg::cases
