// Sweep plots (sweep_plots.h): data files and a gnuplot script in <out>/plots/, run there.
#include "cases/sweep_plots.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <optional>

#include "cases/case_loader.h"
#include "cases/json.h"
#include "cases/outputs.h"
#include "core/error.h"

namespace mg::cases {

namespace fs = std::filesystem;

namespace {

std::optional<double> number(const std::string& s) {
  if (s.empty()) return std::nullopt;
  char* end = nullptr;
  const double x = std::strtod(s.c_str(), &end);
  if (end != s.c_str() + s.size() || !std::isfinite(x)) return std::nullopt;
  return x;
}

// A file name from a metric path: letters, digits and '_' ("sharing_window_after_step_p_error").
std::string slug(const std::string& path) {
  std::string s;
  for (char c : path) {
    const bool keep = std::isalnum(static_cast<unsigned char>(c)) != 0;
    if (keep)
      s += c;
    else if (!s.empty() && s.back() != '_')
      s += '_';
  }
  while (!s.empty() && s.back() == '_') s.pop_back();
  return s.substr(0, 80);
}

// The Okabe-Ito colours (distinguishable with the common colour-vision deficiencies), black
// last; a point marker of its own per line.
const char* const kPalette =
    "set linetype 1 lc rgb '#0072B2' lw 2 pt 7\nset linetype 2 lc rgb '#E69F00' lw 2 pt 5\n"
    "set linetype 3 lc rgb '#009E73' lw 2 pt 9\nset linetype 4 lc rgb '#CC79A7' lw 2 pt 11\n"
    "set linetype 5 lc rgb '#56B4E9' lw 2 pt 13\nset linetype 6 lc rgb '#D55E00' lw 2 pt 7\n"
    "set linetype 7 lc rgb '#F0E442' lw 2 pt 5\nset linetype 8 lc rgb '#000000' lw 2 pt 9\n"
    "set linetype cycle 8\n";

// sweep.csv as cells: the header, then one row per case.
struct Table {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
};

Table readTable(const std::string& file) {
  const std::string text = readInputFile(file, "sweep table");
  Table t;
  std::size_t start = 0;
  while (start < text.size()) {
    std::size_t nl = text.find('\n', start);
    if (nl == std::string::npos) nl = text.size();
    std::vector<std::string> cells;
    if (!splitCsvRow(text.substr(start, nl - start), cells))
      throw InputError(file + ": a row's quoting is broken");
    if (t.header.empty())
      t.header = std::move(cells);
    else if (cells.size() == t.header.size())
      t.rows.push_back(std::move(cells));
    start = nl + 1;
  }
  return t;
}

// Where each thing is in the table, and how the points are grouped.
struct Layout {
  std::size_t x = 2, status = 0;            // columns
  std::vector<std::size_t> series_columns;  // the first column of each axis after the first
  bool numeric_x = true;
  std::vector<std::string> x_values;  // categorical x: in order of first appearance
  std::vector<std::string> series;    // labels, in order of first appearance
  std::map<std::string, std::size_t> series_of;
  std::string xlabel, key_title;
};

// A series' label: its axes' values (the key's title names the axes).
std::string seriesLabel(const Layout& l, const std::vector<std::string>& row) {
  std::string s;
  for (std::size_t c : l.series_columns) s += (s.empty() ? "" : ", ") + row[c];
  return s;
}

Layout layout(const LoadedSweep& sweep, const Table& t) {
  Layout l;
  l.status = 2 + sweep.columns.size();
  l.xlabel = sweep.columns[0];
  std::string linked;
  for (std::size_t c = 0; c < sweep.columns.size(); ++c) {
    const int axis = sweep.column_axis[c];
    if (axis == 0 && c > 0) linked += (linked.empty() ? "" : ", ") + sweep.columns[c];
    if (axis > 0 && (c == 0 || sweep.column_axis[c - 1] != axis)) {
      l.series_columns.push_back(2 + c);
      l.key_title += (l.key_title.empty() ? "" : ", ") + sweep.columns[c];
    }
  }
  if (!linked.empty()) l.xlabel += " (with " + linked + ")";
  for (const auto& row : t.rows) {
    if (!number(row[l.x])) l.numeric_x = false;
    if (std::find(l.x_values.begin(), l.x_values.end(), row[l.x]) == l.x_values.end())
      l.x_values.push_back(row[l.x]);
    const std::string label = seriesLabel(l, row);
    if (l.series_of.emplace(label, l.series.size()).second) l.series.push_back(label);
  }
  return l;
}

// The metric in column `m` is plotted if it is a number in some case and nothing else in any.
bool plottable(const Table& t, std::size_t m) {
  bool any = false;
  for (const auto& row : t.rows) {
    if (row[m].empty()) continue;
    if (!number(row[m])) return false;
    any = true;
  }
  return any;
}

// The data of metric column `m`: one block per series, rows "x y label"; y NaN (no point) where
// the case did not end ok or has no value. A label with a line end would end its row: it is a
// space there.
std::vector<std::string> seriesData(const Layout& l, const Table& t, std::size_t m) {
  std::vector<std::string> blocks(l.series.size());
  for (const auto& row : t.rows) {
    const std::size_t s = l.series_of.at(seriesLabel(l, row));
    const auto y = row[l.status] == "ok" ? number(row[m]) : std::nullopt;
    const std::size_t xi =
        std::find(l.x_values.begin(), l.x_values.end(), row[l.x]) - l.x_values.begin();
    std::string quoted = "\"";
    for (char c : row[l.x]) quoted += c == '"' ? '\'' : (c == '\n' || c == '\r') ? ' ' : c;
    blocks[s] += (l.numeric_x ? row[l.x] : std::to_string(xi)) + " " +
                 (y ? formatNumber(*y) : std::string("NaN")) + " " + quoted + "\"\n";
  }
  return blocks;
}

// The commands that draw metric column `m` from `data` into `png`.
std::string plotCommands(const Layout& l, const Table& t, std::size_t m, const std::string& stem) {
  // The points as gnuplot data blocks in the script itself ($d<M>_<series>), so the plots folder
  // holds only the PNGs, plots.gp and gnuplot.log (the output folder rule, outputs.h).
  const std::vector<std::string> blocks = seriesData(l, t, m);
  const std::string data = "$d" + std::to_string(m);
  std::string s;
  for (std::size_t k = 0; k < blocks.size(); ++k)
    s += data + "_" + std::to_string(k) + " << EOD\n# " +
         (l.series[k].empty() ? std::string("all cases") : l.series[k]) + "\n" + blocks[k] +
         "EOD\n";
  const std::string png = stem + ".png";
  s += "set output " + gnuplotQuoted(png) + "\nset title " + gnuplotQuoted(t.header[m]) +
       " noenhanced\n";
  s += "set xlabel " + gnuplotQuoted(l.xlabel) + " noenhanced\nset ylabel " +
       gnuplotQuoted(t.header[m].substr(t.header[m].find_last_of('.') + 1)) + " noenhanced\n";
  s += l.series.size() > 1
           ? "set key outside right title " + gnuplotQuoted(l.key_title) + " noenhanced\n"
           : "unset key\n";
  s += l.numeric_x ? "set offsets 0, 0, 0, 0\n" : "set offsets 0.25, 0.25, 0, 0\n";
  s += "plot ";
  const std::string using_x = l.numeric_x ? "1:2" : "1:2:xticlabels(3)";
  for (std::size_t k = 0; k < l.series.size(); ++k)
    s += std::string(k ? ", " : "") + data + "_" + std::to_string(k) + " using " + using_x +
         " with linespoints title " + gnuplotQuoted(l.series[k]) + " noenhanced";
  return s + "\n";
}

}  // namespace

std::vector<std::string> plotSweep(const LoadedSweep& sweep, const std::string& out_dir) {
  const Table t = readTable((fs::path(out_dir) / "sweep.csv").string());
  if (t.rows.empty() || sweep.columns.empty()) return {};
  const Layout l = layout(sweep, t);
  const fs::path dir = fs::path(out_dir) / "plots";
  fs::create_directories(dir);
  std::string body;
  std::vector<std::string> pngs;
  for (std::size_t m = l.status + 1; m < t.header.size(); ++m) {
    if (!plottable(t, m)) continue;
    const std::string stem = std::to_string(m - l.status) + "_" + slug(t.header[m]);
    body += plotCommands(l, t, m, stem);
    pngs.push_back((dir / (stem + ".png")).string());
  }
  if (pngs.empty()) return {};
  // pngcairo draws anti-aliased lines; the libgd png terminal is the fallback.
  for (const char* terminal : {"pngcairo", "png"}) {
    writeTextFile((dir / "plots.gp").string(),
                  "# Redraw: cd into this folder, then gnuplot plots.gp\nset terminal " +
                      std::string(terminal) +
                      " size 1000,600\nset termoption noenhanced\nset grid\n" + kPalette + body);
    const std::string command =
        "cd " + shellQuoted(dir.string()) + " && gnuplot plots.gp 2>gnuplot.log";
    if (std::system(command.c_str()) == 0) return pngs;
  }
  throw InputError(
      "sweep plots: gnuplot failed (is it installed? scripts/setup.sh installs "
      "gnuplot-nox); see " +
      (dir / "gnuplot.log").string());
}

}  // namespace mg::cases
