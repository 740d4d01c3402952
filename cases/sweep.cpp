#include "cases/sweep.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include "cases/build.h"
#include "cases/case_loader.h"
#include "cases/json.h"
#include "cases/outputs.h"
#include "core/error.h"

namespace mg::cases {

namespace fs = std::filesystem;

namespace {

std::string readFile(const std::string& path, const std::string& what) {
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw InputError("cannot read " + what + " '" + path + "': no such file or not readable");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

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
  for (const auto& a : sweep.spec.axes()) h += "," + csvCell(a.path());
  h += ",status";
  for (const auto& m : metricColumns(sweep.spec)) h += "," + csvCell(m);
  return h + "\n";
}

std::string shardFile(int shard, int shards) {
  return "sweep_shard_" + std::to_string(shard) + "_of_" + std::to_string(shards) + ".csv";
}

}  // namespace

std::string caseDirName(int index, int grid_size) {
  std::size_t width = std::max<std::size_t>(4, std::to_string(std::max(grid_size - 1, 0)).size());
  std::string n = std::to_string(index);
  return "case_" + std::string(width > n.size() ? width - n.size() : 0, '0') + n;
}

LoadedSweep loadSweep(const std::string& path) {
  LoadedSweep out;
  out.path = path;
  parseTextProto(readFile(path, "sweep file"), path, out.spec);
  ProblemList problems;
  const auto& s = out.spec;
  if (s.base_case().empty()) {
    problems.add(path + ": field base_case must name the base case file");
  } else {
    fs::path base = s.base_case();
    if (base.is_relative()) base = fs::path(path).parent_path() / base;
    out.base_path = base.lexically_normal().string();
    try {
      out.base_text = readFile(out.base_path, "base case");
    } catch (const InputError& e) {
      problems.add(path + ": field base_case: " + e.what());
    }
  }
  if (s.axes_size() == 0) problems.add(path + ": no axes: a sweep needs at least one axis");
  std::set<std::string> paths;
  std::vector<std::vector<std::string>> values;
  for (int i = 0; i < s.axes_size(); ++i) {
    const auto& a = s.axes(i);
    const std::string lbl = path + ": axes[" + std::to_string(i) + "]";
    if (a.path().empty())
      problems.add(lbl + ": field path must be set (a --set path)");
    else if (!paths.insert(a.path()).second)
      problems.add(lbl + ": path '" + a.path() + "' is swept twice");
    std::vector<std::string> v(a.values().begin(), a.values().end());
    if (a.has_range()) {
      if (!v.empty()) problems.add(lbl + ": give values or range, not both");
      const auto& r = a.range();
      if (r.count() < 1) {
        problems.add(lbl + ": range: field count must be >= 1 (got " + std::to_string(r.count()) +
                     ")");
      } else {
        for (int k = 0; k < r.count(); ++k)
          v.push_back(formatNumber(
              r.count() == 1 ? r.from() : r.from() + (r.to() - r.from()) * k / (r.count() - 1)));
      }
    } else if (v.empty()) {
      problems.add(lbl + ": no values (give values or a range)");
    }
    values.push_back(std::move(v));
  }
  for (int i = 0; i < s.metrics_size(); ++i)
    if (s.metrics(i).empty()) problems.add(path + ": metrics[" + std::to_string(i) + "] is empty");
  problems.throwIfAny();

  // Cartesian product, last axis fastest.
  std::size_t total = 1;
  for (const auto& v : values) total *= v.size();
  if (total > 1000000)
    throw InputError(path + ": the grid has " + std::to_string(total) + " cases (at most 1000000)");
  for (std::size_t k = 0; k < total; ++k) {
    SweepCase c;
    c.index = static_cast<int>(k);
    c.overrides.assign(s.set().begin(), s.set().end());
    std::size_t rest = k;
    std::vector<std::string> picked(values.size());
    for (std::size_t a = values.size(); a-- > 0;) {
      picked[a] = values[a][rest % values[a].size()];
      rest /= values[a].size();
    }
    for (std::size_t a = 0; a < values.size(); ++a) {
      c.overrides.push_back(s.axes(static_cast<int>(a)).path() + "=" + picked[a]);
      c.values.push_back(picked[a]);
    }
    out.grid.push_back(std::move(c));
  }
  return out;
}

std::vector<SweepCase> shardCases(const LoadedSweep& sweep, int shard, int shards) {
  MG_ASSERT(shards >= 1 && shard >= 0 && shard < shards);
  std::vector<SweepCase> out;
  for (std::size_t k = static_cast<std::size_t>(shard); k < sweep.grid.size();
       k += static_cast<std::size_t>(shards))
    out.push_back(sweep.grid[k]);
  return out;
}

int runSweep(const LoadedSweep& sweep, const SweepOptions& options) {
  MG_ASSERT(!options.out_dir.empty());
  const auto cases = shardCases(sweep, options.shard, options.shards);
  const int grid = static_cast<int>(sweep.grid.size());
  const std::string default_name = fs::path(sweep.base_path).stem().string();

  // Every case is checked before any runs, so a typo costs nothing.
  std::vector<LoadedCase> loaded;
  loaded.reserve(cases.size());
  std::vector<std::string> problems;
  int bad_cases = 0;
  for (const auto& c : cases) {
    try {
      loaded.push_back(loadCaseText(sweep.base_text, sweep.base_path, c.overrides, default_name));
      loaded.back().path = sweep.base_path;
    } catch (const InputError& e) {
      if (bad_cases++ == 0) {
        problems.push_back(sweep.path + ": " + caseDirName(c.index, grid) + " is invalid:");
        for (const auto& p : e.problems()) problems.push_back("  " + p);
      }
    }
  }
  if (bad_cases > 1)
    problems.push_back("(and " + std::to_string(bad_cases - 1) + " more invalid cases)");
  for (const auto& c : cases) {
    try {
      checkOutputDir((fs::path(options.out_dir) / caseDirName(c.index, grid)).string(),
                     options.force);
    } catch (const InputError& e) {
      problems.push_back(e.what());
    }
  }
  if (!problems.empty()) throw InputError(problems);

  std::error_code ec;
  fs::create_directories(options.out_dir, ec);
  if (ec || !fs::is_directory(options.out_dir))
    throw InputError("--out '" + options.out_dir + "': cannot create the directory");

  const auto metrics = metricColumns(sweep.spec);
  std::vector<std::string> rows(cases.size());
  std::vector<int> codes(cases.size(), 0);
  std::atomic<std::size_t> next{0};
  std::atomic<int> done{0};
  std::mutex log;
  std::map<std::string, std::string> missing_metrics;  // metric -> why, when no case has it
  std::set<std::string> found_metrics;
  auto worker = [&]() {
    for (std::size_t i = next++; i < cases.size(); i = next++) {
      const SweepCase& c = cases[i];
      const std::string dir_name = caseDirName(c.index, grid);
      const std::string dir = (fs::path(options.out_dir) / dir_name).string();
      RunResult r;
      std::string status;
      const bool interrupted = options.interrupt && options.interrupt->load() != 0;
      try {
        if (interrupted) {
          status = "not_run";
          r.exit_code = 128 + options.interrupt->load();
          r.error = "the sweep was interrupted before this case started";
        } else {
          RunOptions run_options;
          run_options.out_dir = dir;
          run_options.quiet = true;
          run_options.force = options.force;
          run_options.interrupt = options.interrupt;
          Simulation sim(loaded[i]);
          r = sim.run(run_options);
          const Json* st = r.summary.find("status");
          status = st ? st->string() : "failed";
        }
      } catch (const InputError& e) {
        status = "invalid";
        r.exit_code = 2;
        r.error = e.what();
      } catch (const std::exception& e) {
        status = "failed";
        r.exit_code = 1;
        r.error = e.what();
      }
      std::string row = std::to_string(c.index) + "," + csvCell(dir_name);
      for (const auto& v : c.values) row += "," + csvCell(v);
      row += "," + status;
      std::lock_guard<std::mutex> lock(log);
      for (const auto& m : metrics) {
        std::string why;
        const Json* v = r.summary.type() == Json::Type::kObject ? r.summary.at(m, &why) : nullptr;
        if (v)
          found_metrics.insert(m);
        else
          missing_metrics.emplace(m, why);
        row += "," + csvCell(v ? v->scalarText() : "");
      }
      rows[i] = row + "\n";
      codes[i] = r.exit_code;
      ++done;
      if (!options.quiet) {
        std::fprintf(stderr, "[%d/%zu] %s %s%s%s\n", done.load(), cases.size(), dir_name.c_str(),
                     status.c_str(), r.error.empty() ? "" : ": ", r.error.c_str());
      }
    }
  };
  const int jobs = std::max(1, std::min<int>(options.jobs, static_cast<int>(cases.size())));
  std::vector<std::thread> threads;
  for (int j = 1; j < jobs; ++j) threads.emplace_back(worker);
  worker();
  for (auto& t : threads) t.join();

  for (const auto& [m, why] : missing_metrics)
    if (!found_metrics.count(m)) std::fprintf(stderr, "microgrid sweep: metric %s\n", why.c_str());

  std::string csv = header(sweep);
  for (const auto& r : rows) csv += r;
  const std::string file =
      options.shards == 1 ? "sweep.csv" : shardFile(options.shard, options.shards);
  // Written whole or not at all (a temporary file renamed): a killed sweep leaves no half table.
  try {
    writeTextFile((fs::path(options.out_dir) / file).string(), csv);
  } catch (const InputError& e) {
    std::fprintf(stderr, "microgrid sweep: %s\n", e.what());
    return 1;
  }
  if (options.interrupt && options.interrupt->load() != 0) return 128 + options.interrupt->load();
  return std::any_of(codes.begin(), codes.end(), [](int c) { return c != 0; }) ? 1 : 0;
}

int mergeSweep(const LoadedSweep& sweep, const std::string& out_dir) {
  const std::string want_header = header(sweep);
  std::map<int, std::string> rows;
  std::vector<std::string> problems;
  int files = 0;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(out_dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("sweep_shard_", 0) != 0 || entry.path().extension() != ".csv") continue;
    ++files;
    std::ifstream in(entry.path());
    std::string line;
    std::getline(in, line);
    if (line + "\n" != want_header) {
      problems.push_back(name + ": its header differs from this sweep's columns");
      continue;
    }
    while (std::getline(in, line)) {
      if (line.empty()) continue;
      const int k = std::stoi(line.substr(0, line.find(',')));
      if (!rows.emplace(k, line + "\n").second)
        problems.push_back(name + ": case " + std::to_string(k) + " appears twice");
    }
  }
  if (ec) throw InputError("--out '" + out_dir + "': " + ec.message());
  if (files == 0) throw InputError("--merge: no sweep_shard_*_of_*.csv in '" + out_dir + "'");
  const int grid = static_cast<int>(sweep.grid.size());
  std::string missing;
  int n_missing = 0;
  for (int k = 0; k < grid; ++k) {
    if (rows.count(k)) continue;
    if (n_missing++ < 20) missing += (missing.empty() ? "" : ", ") + std::to_string(k);
  }
  if (n_missing)
    problems.push_back(std::to_string(n_missing) + " case(s) missing: " + missing +
                       (n_missing > 20 ? ", ..." : ""));
  for (const auto& [k, r] : rows)
    if (k < 0 || k >= grid) problems.push_back("case " + std::to_string(k) + " is not in the grid");
  std::string csv = want_header;
  for (const auto& [k, r] : rows) csv += r;
  bool written = true;
  try {
    writeTextFile((fs::path(out_dir) / "sweep.csv").string(), csv);
  } catch (const InputError& e) {
    problems.push_back(e.what());
    written = false;
  }
  for (const auto& p : problems) std::fprintf(stderr, "microgrid sweep --merge: %s\n", p.c_str());
  return problems.empty() && written ? 0 : 1;
}

}  // namespace mg::cases
