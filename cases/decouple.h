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
// over the samples t_k in [from_s, t_end] (t_k = k period, the outer loops' period).
// The switching variants run at dt = switching_dt_s (default 1 us) with t_di = 10 us (Table I),
// or the case's t_di if it is smaller and a multiple of that dt; the others at the case's dt, or
// at the first inverter's t_di if that is longer.
// Outputs in DIR: <variant>/ (a complete run folder each), decoupling.csv (t_s and P, Q, f of
// every variant and inverter), summary.json (status and the `decoupling` block), and
// plots/<inverter>_<P|Q|f>.png (gnuplot; skipped with a note if gnuplot is missing).
#pragma once

#include <string>
#include <vector>

#include "cases/build.h"
#include "cases/case_loader.h"
#include "cases/json.h"

namespace mg::cases {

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
  bool force = false;  // replace the variants' run folders of a previous study
  bool plot = true;
  double switching_dt_s = 1e-6;   // [s]
  double from_s = 0.0;            // [s] start of the comparison
  int jobs = 2;                   // variants run at once
  std::vector<std::string> only;  // variant names to run (the reference always runs); empty: all
};

// The case as the variant runs it (every inverter's fidelity and controller; dt, t_di and
// record_every for switching).
Case variantCase(const Case& base, const DecoupleVariant& v, double switching_dt_s);

struct Deviation {
  double p_nrmsd, q_nrmsd, f_nrmsd, f_rmsd_Hz, theta_rmsd_deg;
};
// Of inverter i of `v` against `ref` over t >= from_s; df_n_Hz <= 0 gives f_nrmsd NaN. Throws
// InputError if the traces do not share their time grid.
Deviation outerDeviation(const OuterTrace& ref, const OuterTrace& v, int i, double s_rated_VA,
                         double df_n_Hz, double from_s);

// NOLINT below: clang-tidy 14 reports the implicit noexcept move of this struct's nlohmann::json
// member as throwing (a false positive of its look into basic_json's move constructor).
struct DecoupleResult {  // NOLINT(bugprone-exception-escape)
  int exit_code = 0;     // 0 ok, 1 a variant failed
  Json summary;          // what summary.json holds
};
// Throws InputError if the case has no inverter with an outer loop.
DecoupleResult runDecouple(const LoadedCase& loaded, const DecoupleOptions& options);

}  // namespace mg::cases
