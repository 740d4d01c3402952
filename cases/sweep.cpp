#include "cases/sweep.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <map>
#include <mutex>
#include <set>
#include <system_error>

#include "cases/build.h"
#include "cases/case_loader.h"
#include "cases/jobs.h"
#include "cases/json.h"
#include "cases/outputs.h"
#include "cases/sweep_plots.h"
#include "core/error.h"

namespace mg::cases {

namespace fs = std::filesystem;
namespace pb = google::protobuf;

namespace {

std::string csvCell(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

std::vector<std::string> metricColumns(const Sweep& s) {
  std::vector<std::string> m(s.metrics().begin(), s.metrics().end());
  if (m.empty()) m.push_back("wall_s");
  return m;
}

std::string header(const LoadedSweep& sweep) {
  std::string h = "case,dir";
  for (const auto& c : sweep.columns) h += "," + csvCell(c);
  h += ",status";
  for (const auto& m : metricColumns(sweep.spec)) h += "," + csvCell(m);
  return h + "\n";
}

std::string shardFile(int shard, int shards) {
  return "sweep_shard_" + std::to_string(shard) + "_of_" + std::to_string(shards) + ".csv";
}

// The base case's path, resolved against the sweep file's folder, and its text.
void readBaseCase(const std::string& path, const fs::path& folder, LoadedSweep& out,
                  ProblemList& problems) {
  if (out.spec.base_case().empty()) {
    problems.add(path + ": field base_case must name the base case file");
    return;
  }
  fs::path base = out.spec.base_case();
  if (base.is_relative()) base = folder / base;
  out.base_path = base.lexically_normal().string();
  try {
    out.base_text = readInputFile(out.base_path, "base case");
  } catch (const InputError& e) {
    problems.add(path + ": field base_case: " + e.what());
  }
}

// The snapshot's path, resolved against the sweep file's folder; it must be a file (its content
// is checked by each case, against its topology).
void resolveSnapshot(const std::string& path, const fs::path& folder, LoadedSweep& out,
                     ProblemList& problems) {
  if (out.spec.snapshot().empty()) return;
  fs::path snap = out.spec.snapshot();
  if (snap.is_relative()) snap = folder / snap;
  out.snapshot_path = snap.lexically_normal().string();
  std::error_code ec;
  if (!fs::is_regular_file(out.snapshot_path, ec))
    problems.add(path + ": field snapshot: '" + out.snapshot_path + "' is not a file");
}

// "file:line:col" of element `index` of the sweep's field `field` (1-based, as the case
// loader's messages), or the file alone if the parser did not see it.
std::string whereIn(const std::string& path, const pb::TextFormat::ParseInfoTree& tree,
                    const char* field, int index) {
  const auto loc = tree.GetLocation(Sweep::descriptor()->FindFieldByName(field), index);
  if (loc.line < 0) return path;
  return path + ":" + std::to_string(loc.line + 1) + ":" + std::to_string(loc.column + 1);
}

// The number of values of an axis or a linked path (a range's count, else its values).
template <class A>
std::uint64_t valueCount(const A& a) {
  return a.has_range() ? static_cast<std::uint64_t>(std::max(a.range().count(), 0))
                       : static_cast<std::uint64_t>(a.values_size());
}

// The grid's size, counted from the axes' sizes before any value is built, without overflow:
// stop at the cap. False (and a problem) if the grid has more than kMaxSweepCases cases.
bool countGrid(const Sweep& s, const std::string& path, std::uint64_t* total,
               ProblemList& problems) {
  *total = 1;
  bool over = false;
  std::string sizes;
  for (const auto& a : s.axes()) {
    const std::uint64_t n = valueCount(a);
    sizes += (sizes.empty() ? "" : " x ") + std::to_string(n);
    if (n == 0) continue;  // reported by axisValues
    if (*total > kMaxSweepCases / n) over = true;
    if (!over) *total *= n;
  }
  if (!over && *total <= kMaxSweepCases) return true;
  problems.add(path + ": the grid has " + sizes + " cases, more than a sweep may have (" +
               std::to_string(kMaxSweepCases) +
               "): split it into several sweeps, or shard it and merge");
  return false;
}

// The values of an axis or a linked path (`lbl` names it) as --set values; a range's only if the
// grid fits (`fits`).
template <class A>
std::vector<std::string> pathValues(const A& a, const std::string& lbl, bool fits,
                                    ProblemList& problems) {
  std::vector<std::string> v(a.values().begin(), a.values().end());
  if (a.has_range()) {
    if (!v.empty()) problems.add(lbl + ": give values or range, not both");
    const auto& r = a.range();
    if (r.count() < 1) {
      problems.add(lbl + ": range: field count must be >= 1 (got " + std::to_string(r.count()) +
                   ")");
    } else if (fits) {
      v.clear();
      for (int k = 0; k < r.count(); ++k)
        v.push_back(formatNumber(
            r.count() == 1 ? r.from() : r.from() + (r.to() - r.from()) * k / (r.count() - 1)));
    }
  } else if (v.empty()) {
    problems.add(lbl + ": no values (give values or a range)");
  }
  return v;
}

// One column of the grid: an axis's path or one of its linked paths, and its values.
struct Column {
  std::string path;
  int axis = 0;
  std::vector<std::string> values;
};

// A path of axis `lbl`: set, and swept only once.
void checkPath(const std::string& p, const std::string& lbl, std::set<std::string>& paths,
               ProblemList& problems) {
  if (p.empty())
    problems.add(lbl + ": field path must be set (a --set path)");
  else if (!paths.insert(p).second)
    problems.add(lbl + ": path '" + p + "' is swept twice");
}

// Every axis path (each axis's path, then its linked paths) with its values; a linked path has
// as many values as its axis.
std::vector<Column> axisColumns(const Sweep& s, const std::string& path,
                                const pb::TextFormat::ParseInfoTree& tree, bool fits,
                                ProblemList& problems) {
  std::set<std::string> paths;
  std::vector<Column> columns;
  for (int i = 0; i < s.axes_size(); ++i) {
    const auto& a = s.axes(i);
    const std::string lbl = whereIn(path, tree, "axes", i) + ": axes[" + std::to_string(i) + "]";
    checkPath(a.path(), lbl, paths, problems);
    columns.push_back({a.path(), i, pathValues(a, lbl, fits, problems)});
    for (int l = 0; l < a.linked_size(); ++l) {
      const auto& link = a.linked(l);
      const std::string ll = lbl + ".linked[" + std::to_string(l) + "]";
      checkPath(link.path(), ll, paths, problems);
      if (valueCount(link) != valueCount(a))
        problems.add(ll + ": " + std::to_string(valueCount(link)) + " values for '" + link.path() +
                     "', its axis '" + a.path() + "' has " + std::to_string(valueCount(a)) +
                     " (linked paths move together, value k " + "with value k)");
      columns.push_back({link.path(), i, pathValues(link, ll, fits, problems)});
    }
  }
  return columns;
}

// The Cartesian product of the axes' values, last axis fastest; an axis's linked paths take the
// same value index as the axis.
std::vector<SweepCase> cartesianGrid(const Sweep& s, const std::vector<Column>& columns,
                                     std::uint64_t total) {
  std::vector<std::size_t> sizes;  // by axis
  for (const auto& c : columns)
    if (static_cast<std::size_t>(c.axis) == sizes.size()) sizes.push_back(c.values.size());
  std::vector<SweepCase> grid;
  for (std::size_t k = 0; k < total; ++k) {
    SweepCase c;
    c.index = static_cast<int>(k);
    c.overrides.assign(s.set().begin(), s.set().end());
    std::size_t rest = k;
    std::vector<std::size_t> picked(sizes.size());
    for (std::size_t a = sizes.size(); a-- > 0;) {
      picked[a] = rest % sizes[a];
      rest /= sizes[a];
    }
    for (const auto& col : columns) {
      const std::string& v = col.values[picked[static_cast<std::size_t>(col.axis)]];
      c.overrides.push_back(col.path + "=" + v);
      c.values.push_back(v);
    }
    grid.push_back(std::move(c));
  }
  return grid;
}

}  // namespace

std::string caseDirName(int index, int grid_size) {
  std::size_t width = std::max<std::size_t>(4, std::to_string(std::max(grid_size - 1, 0)).size());
  std::string n = std::to_string(index);
  return "case_" + std::string(width > n.size() ? width - n.size() : 0, '0') + n;
}

namespace {

// The checks of loadSweep on a parsed sweep `out.spec`, named `path` in messages, its relative
// paths resolved against `folder`; `tree`: where its fields are in the file.
LoadedSweep checkSweep(LoadedSweep out, const fs::path& folder,
                       const pb::TextFormat::ParseInfoTree& tree) {
  const std::string& path = out.path;
  ProblemList problems;
  const auto& s = out.spec;
  readBaseCase(path, folder, out, problems);
  resolveSnapshot(path, folder, out, problems);
  if (!s.name().empty())
    if (const std::string why = outputNameProblem(s.name(), false, 200); !why.empty())
      problems.add(path + ": field name '" + s.name() + "' " + why +
                   " (it names the output folder out/<name>)");
  if (s.axes_size() == 0) problems.add(path + ": no axes: a sweep needs at least one axis");
  std::uint64_t total = 1;
  const bool fits = countGrid(s, path, &total, problems);
  const auto columns = axisColumns(s, path, tree, fits, problems);
  for (int i = 0; i < s.metrics_size(); ++i) {
    out.metric_at.push_back(whereIn(path, tree, "metrics", i));
    if (s.metrics(i).empty())
      problems.add(out.metric_at.back() + ": metrics[" + std::to_string(i) + "] is empty");
  }
  problems.throwIfAny();
  for (const auto& c : columns) {
    out.columns.push_back(c.path);
    out.column_axis.push_back(c.axis);
  }
  out.grid = cartesianGrid(s, columns, total);
  return out;
}

}  // namespace

LoadedSweep loadSweep(const std::string& path) {
  LoadedSweep out;
  out.path = path;
  pb::TextFormat::ParseInfoTree tree;
  parseTextProto(readInputFile(path, "sweep file"), path, out.spec, &tree);
  return checkSweep(std::move(out), fs::path(path).parent_path(), tree);
}

LoadedSweep loadSweepSpec(const Sweep& spec, const std::string& display_name,
                          const std::string& folder) {
  LoadedSweep out;
  out.path = display_name;
  out.spec = spec;
  const pb::TextFormat::ParseInfoTree none;
  return checkSweep(std::move(out), fs::path(folder), none);
}

std::vector<SweepCase> shardCases(const LoadedSweep& sweep, int shard, int shards) {
  MG_ASSERT(shards >= 1 && shard >= 0 && shard < shards);
  std::vector<SweepCase> out;
  for (std::size_t k = static_cast<std::size_t>(shard); k < sweep.grid.size();
       k += static_cast<std::size_t>(shards))
    out.push_back(sweep.grid[k]);
  return out;
}

namespace {

std::string defaultName(const LoadedSweep& sweep) {
  return fs::path(sweep.base_path).stem().string();
}

// Keys of summary.json that the writers add after the run (comtrade, plots): not in the shape, so
// a metric below them is not checked.
bool writtenAfterTheRun(const std::string& metric) {
  const std::string top = metric.substr(0, metric.find_first_of(".["));
  return top == "comtrade" || top == "plots";
}

// Each metric resolved against the summary shape of case `c` (built, not run): a problem per
// path that does not exist, at its file:line:col, with what exists at the level that failed.
Json summaryShapeOf(const LoadedSweep& sweep, const SweepCase& c) {
  LoadedCase loaded =
      loadCaseText(sweep.base_text, sweep.base_path, c.overrides, defaultName(sweep));
  loaded.path = sweep.base_path;
  return Simulation(loaded).summaryShape();
}

// A metric must resolve in the first case's shape or, failing that, in the last one's (an axis
// over t_end drops later windows in its shorter cases; cases/README.md, "Shortening").
void checkMetrics(const LoadedSweep& sweep, const std::vector<SweepCase>& cases,
                  std::vector<std::string>& problems) {
  if (sweep.spec.metrics_size() == 0) return;
  const Json first = summaryShapeOf(sweep, cases.front());
  Json last;
  for (int i = 0; i < sweep.spec.metrics_size(); ++i) {
    const std::string& m = sweep.spec.metrics(i);
    std::string why;
    if (m.empty() || writtenAfterTheRun(m) || at(first, m, &why)) continue;
    if (cases.size() > 1) {
      if (last.is_null()) last = summaryShapeOf(sweep, cases.back());
      if (at(last, m, nullptr)) continue;
    }
    problems.push_back(sweep.metric_at[static_cast<std::size_t>(i)] + ": metric " + why +
                       " in the summary.json of " +
                       caseDirName(cases.front().index, static_cast<int>(sweep.grid.size())));
  }
}

// Every case is checked before any runs, so a typo costs nothing: each case loads (the first
// invalid one's problems are listed, then the count of the others) and its folder may be
// written (outputs.h). Each is loaded again when it runs rather than kept: a grid of a large base
// case would not fit in memory. Returns the most solver.threads of a case.
int checkCases(const LoadedSweep& sweep, const std::vector<SweepCase>& cases,
               const SweepOptions& options) {
  const int grid = static_cast<int>(sweep.grid.size());
  std::vector<std::string> problems;
  int bad_cases = 0, threads = 1;
  for (const auto& c : cases) {
    try {
      const LoadedCase loaded =
          loadCaseText(sweep.base_text, sweep.base_path, c.overrides, defaultName(sweep));
      threads = std::max(threads, loaded.spec.solver().threads());
    } catch (const InputError& e) {
      if (bad_cases++ == 0) {
        problems.push_back(sweep.path + ": " + caseDirName(c.index, grid) + " is invalid:");
        for (const auto& p : e.problems()) problems.push_back("  " + p);
      }
    }
  }
  if (bad_cases > 1)
    problems.push_back("(and " + std::to_string(bad_cases - 1) + " more invalid cases)");
  if (bad_cases == 0 && !cases.empty()) {
    try {
      checkMetrics(sweep, cases, problems);
    } catch (const InputError& e) {  // the case cannot be built
      problems.push_back(sweep.path + ": " + caseDirName(cases.front().index, grid) + ": " +
                         e.what());
    }
  }
  for (const auto& c : cases) {
    try {
      checkOutputDir((fs::path(options.out_dir) / caseDirName(c.index, grid)).string(),
                     options.force);
    } catch (const InputError& e) {
      problems.push_back(e.what());
    }
  }
  if (!problems.empty()) throw InputError(problems);
  return threads;
}

// NOLINT below: clang-tidy 14 reports the implicit noexcept move of this struct's nlohmann::json
// member as throwing (a false positive of its look into basic_json's move constructor).
struct CaseRun {  // NOLINT(bugprone-exception-escape)
  RunResult result;
  std::string status;  // the CSV's status column
};

// Runs case `c` in `dir` ("not_run" once the sweep is interrupted); a failure is its status.
CaseRun runSweepCase(const LoadedSweep& sweep, const SweepCase& c, const SweepOptions& options,
                     const std::string& dir) {
  CaseRun run;
  RunResult& r = run.result;
  try {
    if (options.interrupt && options.interrupt->load() != 0) {
      run.status = "not_run";
      r.exit_code = 128 + options.interrupt->load();
      r.error = "the sweep was interrupted before this case started";
      return run;
    }
    RunOptions run_options;
    run_options.out_dir = dir;
    run_options.quiet = true;
    run_options.force = options.force;
    run_options.interrupt = options.interrupt;
    run_options.from_snapshot = sweep.snapshot_path;
    LoadedCase loaded =
        loadCaseText(sweep.base_text, sweep.base_path, c.overrides, defaultName(sweep));
    loaded.path = sweep.base_path;
    Simulation sim(loaded);
    r = sim.run(run_options);
    const auto st = r.summary.find("status");
    run.status = st != r.summary.end() ? st->get<std::string>() : "failed";
  } catch (const InputError& e) {
    run.status = "invalid";
    r.exit_code = 2;
    r.error = e.what();
  } catch (const std::exception& e) {
    run.status = "failed";
    r.exit_code = 1;
    r.error = e.what();
  }
  return run;
}

// Which metric columns some case has, and why the others are missing (the first reason seen).
struct MetricsSeen {
  std::map<std::string, std::string> missing;  // metric -> why
  std::set<std::string> found;
};

// Case `c`'s row of sweep.csv, its metrics looked up in its summary.
std::string caseRow(const SweepCase& c, const std::string& dir_name, const CaseRun& run,
                    const std::vector<std::string>& metrics, MetricsSeen& seen) {
  std::string row = std::to_string(c.index) + "," + csvCell(dir_name);
  for (const auto& v : c.values) row += "," + csvCell(v);
  row += "," + run.status;
  const Json& summary = run.result.summary;
  for (const auto& m : metrics) {
    std::string why;
    const Json* v = summary.is_object() ? at(summary, m, &why) : nullptr;
    if (v)
      seen.found.insert(m);
    else
      seen.missing.emplace(m, why);
    row += "," + csvCell(v ? scalarText(*v) : "");
  }
  return row + "\n";
}

// The table written whole or not at all (a temporary file renamed): a killed sweep leaves no
// half table. False (said on stderr) if it could not be written.
bool writeTable(const LoadedSweep& sweep, const SweepOptions& options,
                const std::vector<std::string>& rows) {
  std::string csv = header(sweep);
  for (const auto& r : rows) csv += r;
  const std::string file =
      options.shards == 1 ? "sweep.csv" : shardFile(options.shard, options.shards);
  try {
    writeTextFile((fs::path(options.out_dir) / file).string(), csv);
    return true;
  } catch (const OutputError& e) {
    std::fprintf(stderr, "microgrid sweep: %s\n", e.what());
    return false;
  }
}

}  // namespace

namespace {

// The sweep's plots from its sweep.csv; false (said on stderr) if they could not be drawn.
bool drawPlots(const LoadedSweep& sweep, const std::string& out_dir) {
  try {
    (void)plotSweep(sweep, out_dir);
    return true;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "microgrid sweep: %s\n", e.what());
    return false;
  }
}

}  // namespace

bool splitCsvRow(const std::string& line, std::vector<std::string>& cells) {
  cells.clear();
  std::string cell;
  bool quoted = false, was_quoted = false;
  for (std::size_t k = 0; k < line.size(); ++k) {
    const char c = line[k];
    if (quoted) {
      if (c != '"') {
        cell += c;
      } else if (k + 1 < line.size() && line[k + 1] == '"') {
        cell += '"';
        ++k;
      } else {
        quoted = false;
      }
    } else if (c == ',') {
      cells.push_back(std::move(cell));
      cell.clear();
      was_quoted = false;
    } else if (c == '"' && cell.empty() && !was_quoted) {
      quoted = was_quoted = true;
    } else if (c == '"' || was_quoted) {
      return false;  // a quote inside an unquoted cell, or text after a closing quote
    } else {
      cell += c;
    }
  }
  if (quoted) return false;
  cells.push_back(std::move(cell));
  return true;
}

int runSweep(const LoadedSweep& sweep, const SweepOptions& options) {
  MG_ASSERT(!options.out_dir.empty());
  const auto cases = shardCases(sweep, options.shard, options.shards);
  const int grid = static_cast<int>(sweep.grid.size());
  const int threads = checkCases(sweep, cases, options);
  const JobPlan plan = planJobs("sweep", "case", options.jobs, 0, threads, availableCores());
  if (!plan.note.empty()) std::fprintf(stderr, "%s\n", plan.note.c_str());
  std::error_code ec;
  fs::create_directories(options.out_dir, ec);
  if (ec || !fs::is_directory(options.out_dir))
    throw InputError("--out '" + options.out_dir + "': cannot create the directory");

  const auto metrics = metricColumns(sweep.spec);
  std::vector<std::string> rows(cases.size());
  std::vector<int> codes(cases.size(), 0);
  std::mutex log;  // rows, codes, seen, done and stderr
  MetricsSeen seen;
  std::size_t done = 0;
  runJobs(cases.size(), plan.jobs, [&](std::size_t i) {
    const SweepCase& c = cases[i];
    const std::string dir_name = caseDirName(c.index, grid);
    const CaseRun run =
        runSweepCase(sweep, c, options, (fs::path(options.out_dir) / dir_name).string());
    std::lock_guard<std::mutex> lock(log);
    rows[i] = caseRow(c, dir_name, run, metrics, seen);
    codes[i] = run.result.exit_code;
    ++done;
    if (!options.quiet) {
      std::fprintf(stderr, "[%zu/%zu] %s %s%s%s\n", done, cases.size(), dir_name.c_str(),
                   run.status.c_str(), run.result.error.empty() ? "" : ": ",
                   run.result.error.c_str());
      // A shortened case (an axis over solver.t_end_s) says what it dropped: the metrics of a
      // dropped window are empty in its row.
      const Json& summary = run.result.summary;
      const Json* notes = summary.is_object() ? at(summary, "notes", nullptr) : nullptr;
      if (notes && notes->is_array())
        for (const auto& n : *notes)
          std::fprintf(stderr, "[%zu/%zu] %s note: %s\n", done, cases.size(), dir_name.c_str(),
                       n.get<std::string>().c_str());
    }
  });
  for (const auto& [m, why] : seen.missing)
    if (!seen.found.count(m)) std::fprintf(stderr, "microgrid sweep: metric %s\n", why.c_str());

  if (!writeTable(sweep, options, rows)) return 1;
  if (options.interrupt && options.interrupt->load() != 0) return 128 + options.interrupt->load();
  const bool failed = std::any_of(codes.begin(), codes.end(), [](int c) { return c != 0; });
  if (options.shards == 1 && (options.plot || sweep.spec.plot()) &&
      !drawPlots(sweep, options.out_dir))
    return 1;
  return failed ? 1 : 0;
}

namespace {

// The shard tables in `out_dir`, sorted by name.
std::vector<fs::path> shardTables(const std::string& out_dir) {
  std::error_code ec;
  std::vector<fs::path> files;
  for (fs::directory_iterator it(out_dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.rfind("sweep_shard_", 0) == 0 && it->path().extension() == ".csv")
      files.push_back(it->path());
  }
  if (ec) throw InputError("--out '" + out_dir + "': " + ec.message());
  std::sort(files.begin(), files.end());
  return files;
}

// The shard tables' rows joined by case, with what is wrong with them.
struct Merge {
  explicit Merge(const LoadedSweep& s) : sweep(s), want_header(header(s)) {
    std::vector<std::string> cells;
    splitCsvRow(want_header.substr(0, want_header.size() - 1), cells);
    columns = cells.size();
  }
  const LoadedSweep& sweep;
  std::string want_header;             // with its line end
  std::size_t columns = 0;             // of the header
  std::map<int, std::string> rows;     // case -> its line
  std::map<int, std::string> seen_at;  // case -> file:line, for duplicates
  std::vector<std::string> problems;   // malformed tables: input errors
  std::vector<std::string> failures;   // cases missing or given twice
};

// What makes the row of case k (`index` as written) not a row of this sweep; "" if nothing.
std::string rowMismatch(const LoadedSweep& sweep, const std::vector<std::string>& cells, int k,
                        const std::string& index) {
  static const std::set<std::string> kStatuses = {"ok",      "failed",  "diverged",
                                                  "invalid", "not_run", "interrupted"};
  const int grid = static_cast<int>(sweep.grid.size());
  const std::size_t n_axes = sweep.columns.size();
  const auto& values = sweep.grid[static_cast<std::size_t>(k)].values;
  if (cells[1] != caseDirName(k, grid))
    return "column dir is '" + cells[1] + "', case " + index + "'s folder is " +
           caseDirName(k, grid);
  for (std::size_t a = 0; a < n_axes; ++a)
    if (cells[2 + a] != values[a])
      return "column " + sweep.columns[a] + " is '" + cells[2 + a] + "', case " + index +
             " of this sweep has '" + values[a] + "'";
  if (!kStatuses.count(cells[2 + n_axes]))
    return "column status is '" + cells[2 + n_axes] + "', not a status microgrid writes";
  return "";
}

// One data row (`where`: file:line) into the merge.
void mergeRow(Merge& merge, const std::string& where, const std::string& line) {
  std::vector<std::string> cells;
  if (!splitCsvRow(line, cells)) {
    merge.problems.push_back(where + ": the row's quoting is broken");
    return;
  }
  if (cells.size() != merge.columns) {
    merge.problems.push_back(where + ": the row has " + std::to_string(cells.size()) +
                             " columns, the header " + std::to_string(merge.columns));
    return;
  }
  const int grid = static_cast<int>(merge.sweep.grid.size());
  const std::string& index = cells[0];
  const bool digits =
      !index.empty() && index.size() <= 9 &&
      std::all_of(index.begin(), index.end(), [](char c) { return c >= '0' && c <= '9'; });
  const int k = digits ? std::stoi(index) : -1;
  if (!digits || k >= grid) {
    merge.problems.push_back(where + ": column case is '" + index +
                             "', not a case of the grid (0 to " + std::to_string(grid - 1) + ")");
    return;
  }
  if (const std::string wrong = rowMismatch(merge.sweep, cells, k, index); !wrong.empty()) {
    merge.problems.push_back(where + ": " + wrong + " (is the table from another sweep?)");
    return;
  }
  if (!merge.rows.emplace(k, line + "\n").second) {
    merge.failures.push_back(where + ": case " + index + " appears twice (also " +
                             merge.seen_at[k] + ")");
    return;
  }
  merge.seen_at[k] = where;
}

// Every line of one shard table into the merge: its header, then its rows.
void mergeTable(Merge& merge, const fs::path& file) {
  const std::string shown = file.string();
  const std::string text = readInputFile(shown, "shard table");
  std::size_t start = 0;
  int line_no = 0;
  while (start < text.size()) {
    const std::size_t nl = text.find('\n', start);
    if (nl == std::string::npos) {
      merge.problems.push_back(shown + ":" + std::to_string(line_no + 1) +
                               ": the last row has no line end (the table was cut short)");
      return;
    }
    const std::string line = text.substr(start, nl - start);
    start = nl + 1;
    const std::string where = shown + ":" + std::to_string(++line_no);
    if (line_no > 1) {
      mergeRow(merge, where, line);
    } else if (line + "\n" != merge.want_header) {
      merge.problems.push_back(where + ": the header differs from this sweep's columns (" +
                               merge.want_header.substr(0, merge.want_header.size() - 1) + ")");
    }
  }
}

// The cases no table has, as a failure: their count and the first 20.
void findMissing(Merge& merge) {
  std::string missing;
  int n_missing = 0;
  for (int k = 0; k < static_cast<int>(merge.sweep.grid.size()); ++k) {
    if (merge.rows.count(k)) continue;
    if (n_missing++ < 20) missing += (missing.empty() ? "" : ", ") + std::to_string(k);
  }
  if (n_missing)
    merge.failures.push_back(std::to_string(n_missing) + " case(s) missing: " + missing +
                             (n_missing > 20 ? ", ..." : ""));
}

}  // namespace

int mergeSweep(const LoadedSweep& sweep, const std::string& out_dir, bool plot) {
  Merge merge(sweep);
  const auto tables = shardTables(out_dir);
  for (const auto& file : tables) mergeTable(merge, file);
  if (tables.empty()) throw InputError("--merge: no sweep_shard_*_of_*.csv in '" + out_dir + "'");
  if (!merge.problems.empty()) {
    merge.problems.push_back("--merge: nothing was written (" + out_dir + "/sweep.csv)");
    throw InputError(merge.problems);
  }
  findMissing(merge);
  if (!merge.failures.empty()) {
    for (const auto& p : merge.failures)
      std::fprintf(stderr, "microgrid sweep --merge: %s\n", p.c_str());
    std::fprintf(stderr, "microgrid sweep --merge: nothing was written (%s/sweep.csv)\n",
                 out_dir.c_str());
    return 1;
  }
  std::string csv = merge.want_header;
  for (const auto& [k, r] : merge.rows) csv += r;
  try {
    writeTextFile((fs::path(out_dir) / "sweep.csv").string(), csv);
  } catch (const OutputError& e) {
    std::fprintf(stderr, "microgrid sweep --merge: %s\n", e.what());
    return 1;
  }
  return (plot || sweep.spec.plot()) && !drawPlots(sweep, out_dir) ? 1 : 0;
}

}  // namespace mg::cases
