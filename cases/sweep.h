// `microgrid sweep`: a base case and a grid of --set overrides (cases/sweep.proto), run in
// parallel threads, one output folder per case, and one row per case in sweep.csv.
//
// Sharding: --shard i/n runs the cases k of the grid with k mod n = i (i is 0-based), so a
// SLURM job array (--array=0-(n-1), --shard $SLURM_ARRAY_TASK_ID/n) spreads a sweep over
// machines with nothing else to coordinate: shards write disjoint case folders and their own
// sweep_shard_<i>_of_<n>.csv, which `microgrid sweep SWEEP --merge` joins into sweep.csv.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "cases/sweep.pb.h"

namespace mg::cases {

struct SweepCase {
  int index = 0;                       // position in the grid, 0-based
  std::vector<std::string> overrides;  // the sweep's `set`, then one PATH=VALUE per axis path
  std::vector<std::string> values;     // the axis paths' values (LoadedSweep::columns' order)
};

struct LoadedSweep {
  Sweep spec;
  std::string path;           // the sweep file
  std::string base_path;      // the base case file, resolved against the sweep file's directory
  std::string base_text;      // its content
  std::string snapshot_path;  // the snapshot every case starts from, resolved likewise ("" none)
  // The axis paths, each axis's path then its linked paths: the columns of sweep.csv after dir.
  std::vector<std::string> columns;
  std::vector<int> column_axis;        // the axis of each column
  std::vector<std::string> metric_at;  // "file:line:col" of each metric in the sweep file
  std::vector<SweepCase> grid;
};

// A sweep has at most this many cases (each is validated before any runs).
constexpr std::uint64_t kMaxSweepCases = 100000;

// Reads and checks the sweep file and its base case (every problem: InputError). The grid's size
// is counted (overflow-safe) before any case is built, and refused above kMaxSweepCases.
LoadedSweep loadSweep(const std::string& path);
// The same checks on a sweep given as a message (the Python module's sweep(dict)): messages name
// it `display_name`, without line and column; base_case and snapshot are relative to `folder`.
LoadedSweep loadSweepSpec(const Sweep& spec, const std::string& display_name,
                          const std::string& folder);

// Every case of shard `shard` of `shards` (0 <= shard < shards), in grid order.
std::vector<SweepCase> shardCases(const LoadedSweep& sweep, int shard, int shards);

struct SweepOptions {
  std::string out_dir;  // required
  int shard = 0, shards = 1;
  // Cases run at once (--jobs; 0: as many as the cores take), lowered so that jobs x the most
  // solver.threads of a case <= cores, with a note on stderr if the jobs asked for are lowered
  // (cases/jobs.h planJobs).
  int jobs = 0;
  bool quiet = false;  // no per-case lines on stderr
  bool force = false;  // replace case folders of a previous run (cases/outputs.h)
  bool plot = false;   // also plots of the metrics against the axes (or the sweep's `plot`)
  // As RunOptions::interrupt: running cases stop after their step, no further case starts.
  const std::atomic<int>* interrupt = nullptr;
};

// Validates every case of the shard first (InputError listing the problems), and resolves each
// metric path against the summary shape of the shard's first case (Simulation::summaryShape;
// InputError naming the metric's file:line:col and the names at the level that failed), then
// runs them.
// Each case folder follows the output folder rule (cases/outputs.h): all of them are checked
// before any case runs. Returns 0 if every case ran ok, 1 if any failed, 128 + the signal if
// interrupted (cases not started get status "not_run" in the CSV). With options.plot (or the
// sweep's `plot`) and no shards, the plots (sweep_plots.h) after sweep.csv; 1 if they fail.
int runSweep(const LoadedSweep& sweep, const SweepOptions& options);

// Joins <out_dir>/sweep_shard_*_of_*.csv into <out_dir>/sweep.csv, sorted by case. Returns 0,
// or 1 (with the missing cases on stderr) if the shards do not cover the grid exactly once. With
// `plot` (or the sweep's `plot`), then the sweep's plots (sweep_plots.h); 1 if they fail.
int mergeSweep(const LoadedSweep& sweep, const std::string& out_dir, bool plot = false);

// The name of case k's folder: "case_0007" (zero-padded to the grid's size, at least 4 digits).
std::string caseDirName(int index, int grid_size);

}  // namespace mg::cases
