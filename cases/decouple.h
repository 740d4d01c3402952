// The inner/outer-loop decoupling study (`microgrid decouple`): one case run with every inverter
// at `ideal` fidelity (the ideal voltage source the outer-loop literature assumes: the
// reference), at `averaged` fidelity, and at `switching` fidelity with the SSMC, SMC and PI
// inner loops. Each variant's outer-loop signals P, Q, f and theta (OuterTrace, build.h) are
// compared with the reference run's on the same time grid, per inverter:
//
//   p_nrmsd     = rms(P_v - P_ideal) / S_n           (S_n: outer_loop.s_rated_VA)
//   q_nrmsd     = rms(Q_v - Q_ideal) / S_n
//   f_nrmsd     = rms(f_v - f_ideal) / df_n,  df_n = p_droop_pct/100 f_n (droop), f_n/D (VSM):
//                 the frequency range of the P-f characteristic from 0 to S_n; null (isochronous)
//   f_rmsd_Hz   = rms(f_v - f_ideal)
//   theta_rmsd_deg = rms(wrap(theta_v - theta_ideal))
//
// over the samples t_k in [from_s, to_s) (t_k = k period, the outer loops' period); to_s is the
// case's end, or its first fault_apply event: the ideal reference has no current limit (the
// engine has no ideal source behind a limiter), so from a fault on it is not the case (its units
// feed the fault unlimited) and nothing after it is compared (a note in summary.json says so).
// The switching variants run at dt = switching_dt_s (default 1 us) with t_di = 10 us (Table I),
// or the case's t_di if it is smaller and a multiple of that dt; the others at the case's dt, or
// at the first inverter's t_di if that is longer.
// A variant that cannot be built (its case does not validate at that fidelity) or whose run
// fails or diverges is reported with status "failed", its error and null deviations; the others
// run and are compared; the study's status is then "failed" (exit code 1). If the reference
// fails, every deviation is null.
// Outputs in DIR, summary.json and decoupling.csv first (before any plot):
//  - <variant>/: a complete run folder each;
//  - summary.json: status and the `decoupling` block;
//  - decoupling.csv: for at most kAggregateAbove inverters, t_s and P, Q, f of every variant and
//    inverter; for more, bounded whatever their number: t_s, the min, median and max across the
//    inverters of each variant's deviation (P - P_ideal, Q - Q_ideal per unit of S_n, f - f_ideal
//    in Hz) per sample, and the P, Q, f of each variant's worst inverter (largest p_nrmsd,
//    q_nrmsd, f_rmsd_Hz; named in summary.json `worst_inverter`) with the reference's there;
//  - with options.plot (`--plot`) then: plots/<inverter>_<P|Q|f>.png per inverter, or for more
//    than kAggregateAbove inverters plots/spread_<P|Q|f>.png (the spread of every variant, the
//    worst inverters named in the legend); summary.json is rewritten with their list (or
//    plots_error if gnuplot is missing) and plot_wall_s.
// Memory: the reference's trace, and for more than kAggregateAbove inverters each other
// variant's trace only until it is compared (at most `jobs` at once).
#pragma once

#include <array>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "cases/build.h"
#include "cases/case_loader.h"
#include "cases/json.h"

namespace mg::cases {

// Above this many inverters decoupling.csv and the plots are aggregated across inverters.
inline constexpr std::size_t kAggregateAbove = 8;

struct DecoupleVariant {
  std::string name;  // "ideal", "averaged", "switching_ssmc", ...
  Inverter::Fidelity fidelity;
  Inverter::Controller controller;
  bool keep_controller = false;  // averaged: the case's own controller
};
// ideal (the reference, first), averaged, switching_ssmc, switching_smc, switching_pi.
std::vector<DecoupleVariant> decoupleVariants();

struct DecoupleOptions {
  std::string out_dir;  // "" writes nothing
  bool quiet = false;
  bool force = false;            // replace the variants' run folders of a previous study
  bool plot = false;             // `--plot`: the PNGs, after summary.json and decoupling.csv
  double switching_dt_s = 1e-6;  // [s]
  double from_s = 0.0;           // [s] start of the comparison
  // Variants run at once (--jobs; 0: 2), lowered so that jobs x the case's solver.threads <=
  // cores, with a note on stderr if the jobs asked for are lowered (cases/jobs.h planJobs).
  int jobs = 0;
  std::vector<std::string> only;  // variant names to run (the reference always runs); empty: all
};

// The case as the variant runs it (every inverter's fidelity and controller; dt, t_di and
// record_every for switching).
Case variantCase(const Case& base, const DecoupleVariant& v, double switching_dt_s);

struct Deviation {
  double p_nrmsd, q_nrmsd, f_nrmsd, f_rmsd_Hz, theta_rmsd_deg;
};
// Of inverter i of `v` against `ref` over from_s <= t < to_s; df_n_Hz <= 0 gives f_nrmsd NaN,
// no sample in the span all NaN. Throws InputError if the traces do not share their time grid.
Deviation outerDeviation(const OuterTrace& ref, const OuterTrace& v, int i, double s_rated_VA,
                         double df_n_Hz, double from_s,
                         double to_s = std::numeric_limits<double>::infinity());

// The smallest, the median (the mean of the two middle values for an even count) and the largest
// of x (not empty): the spread across inverters of decoupling.csv.
std::array<double, 3> minMedianMax(std::vector<double> x);

// NOLINT below: clang-tidy 14 reports the implicit noexcept move of this struct's nlohmann::json
// member as throwing (a false positive of its look into basic_json's move constructor).
struct DecoupleResult {  // NOLINT(bugprone-exception-escape)
  int exit_code = 0;     // 0 ok, 1 a variant failed
  Json summary;          // what summary.json holds
};
// Throws InputError if the case has no inverter with an outer loop.
DecoupleResult runDecouple(const LoadedCase& loaded, const DecoupleOptions& options);

}  // namespace mg::cases
