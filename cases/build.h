// Building and running a simulation from a validated case.
//
// Build (Simulation's constructor): the network (buses, lines, loads, sources, breakers,
// faults, the inverter bank), the events scheduled on it, the solver (one factorisation), and
// every probe resolved to a typed pointer into the model, so an unknown signal is an
// InputError here, never at run time. Metrics record, at every step but only inside their
// windows, exactly the signals they need (cases/metrics.h), which bounds the memory.
//
// Run: steps to t_end, writing waveforms.csv (decimated) as it goes, with progress on stderr
// for runs longer than about 2 s; then metrics, summary.json, the COMTRADE record and the
// plots. A run that fails (a numerical error, a write error) keeps every output written so far:
// the CSV is flushed and summary.json says status "failed" with the error.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "cases/case_loader.h"
#include "cases/json.h"

namespace mg::cases {

struct NetworkSummary {
  int buses = 0, lines = 0, loads = 0, sources = 0, breakers = 0, faults = 0, inverters = 0;
  int elements = 0;  // primitive network elements (a line with shunt capacitance is three)
  int nodes = 0;     // unknowns of the nodal matrix
  int nonzeros = 0;  // of the nodal matrix
  std::int64_t steps = 0;
  int channels = 0;  // waveforms.csv columns after t_s
  struct InverterInfo {
    std::string name, controller, fidelity;
    double v_dc_V = 0.0;               // dc-link voltage at t = 0
    double vdc_min_precision_V = 0.0;  // predicted minimum for the precision region
  };
  std::vector<InverterInfo> inverter_info;
};

struct RunOptions {
  std::string out_dir;  // "" writes nothing (tests, sweeps that only want the summary)
  bool quiet = false;   // no progress on stderr
  bool plot = false;    // PNG plots (also outputs.plot in the case)
};

struct RunResult {
  int exit_code = 0;  // 0 ok, 1 the run failed (InputError during build is thrown, not returned)
  std::string error;  // why it failed
  Json summary;       // what summary.json holds
};

class Simulation {
 public:
  // Throws InputError if the case cannot be built (it was validated, so this is rare: e.g. the
  // metric windows would need more memory than allowed).
  explicit Simulation(const LoadedCase& loaded);
  ~Simulation();
  Simulation(const Simulation&) = delete;
  Simulation& operator=(const Simulation&) = delete;

  NetworkSummary summary() const;
  // Runs to t_end once. Writes the outputs into options.out_dir (created if needed).
  RunResult run(const RunOptions& options);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Loads, builds and runs: what `microgrid run` does. Throws InputError for invalid input.
RunResult runCase(const LoadedCase& loaded, const RunOptions& options);

}  // namespace mg::cases
