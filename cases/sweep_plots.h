// Sweep plots (cases/README.md, "Sweep plots"): one PNG per numeric metric of sweep.csv against
// the sweep's first axis, a line per value of the other axes (their combinations, if more than
// one), drawn by gnuplot from one script that holds the points, <out>/plots/plots.gp, so that
// `cd <out>/plots && gnuplot plots.gp` redraws them.
#pragma once

#include <string>
#include <vector>

#include "cases/sweep.h"

namespace mg::cases {

// Reads <out_dir>/sweep.csv (as runSweep or mergeSweep wrote it) and draws the plots. Returns the
// PNG paths written; a metric that is not a number in any case (a status, health.verdict) gets
// no plot. Throws InputError if gnuplot is missing or fails (the message names gnuplot.log).
std::vector<std::string> plotSweep(const LoadedSweep& sweep, const std::string& out_dir);

// The cells of one CSV row as sweep.csv writes them (quoted cells with doubled quotes); false if
// the quoting is broken.
bool splitCsvRow(const std::string& line, std::vector<std::string>& cells);

}  // namespace mg::cases
