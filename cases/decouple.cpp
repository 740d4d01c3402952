#include "cases/decouple.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <numbers>
#include <sstream>

#include "cases/jobs.h"
#include "cases/outer_loop_params.h"
#include "cases/outputs.h"
#include "core/error.h"

namespace mg::cases {

namespace fs = std::filesystem;

std::vector<DecoupleVariant> decoupleVariants() {
  return {
      {"ideal", Inverter::IDEAL, Inverter::SSMC, true},
      {"averaged", Inverter::AVERAGED, Inverter::SSMC, true},
      {"switching_ssmc", Inverter::SWITCHING, Inverter::SSMC, false},
      {"switching_smc", Inverter::SWITCHING, Inverter::SMC, false},
      {"switching_pi", Inverter::SWITCHING, Inverter::PI, false},
  };
}

Case variantCase(const Case& base, const DecoupleVariant& v, double switching_dt_s) {
  Case c = base;
  c.mutable_metadata()->set_name(base.metadata().name() + "_" + v.name);
  const double dt = base.solver().dt_s();
  const bool switching = v.fidelity == Inverter::SWITCHING;
  if (switching && switching_dt_s < dt) {
    auto* s = c.mutable_solver();
    s->set_dt_s(switching_dt_s);
    s->set_record_every(
        std::max<int>(1, static_cast<int>(std::llround(s->record_every() * dt / switching_dt_s))));
  }
  // An ideal or averaged inverter needs no step below its decision interval (it would only cost
  // time: the ideal source's start against the filter capacitor no longer rings at 1-2 us).
  const double t_di = base.inverters_size() > 0 ? base.inverters(0).sampling().t_di_s() : dt;
  if (!switching && t_di > dt) {
    auto* s = c.mutable_solver();
    s->set_dt_s(t_di);
    s->set_record_every(
        std::max<int>(1, static_cast<int>(std::llround(s->record_every() * dt / t_di))));
  }
  const double new_dt = c.solver().dt_s();
  for (auto& m : *c.mutable_inverters()) {
    m.set_fidelity(v.fidelity);
    if (!v.keep_controller) m.set_controller(v.controller);
    if (switching) {
      const double t_di = m.sampling().t_di_s();
      const double ratio = t_di / new_dt;
      const bool fits = t_di <= 10e-6 && std::abs(ratio - std::round(ratio)) < 1e-9 * ratio;
      if (!fits) m.mutable_sampling()->set_t_di_s(10e-6);
    }
  }
  return c;
}

Deviation outerDeviation(const OuterTrace& ref, const OuterTrace& v, int i, double s_rated_VA,
                         double df_n_Hz, double from_s, double to_s) {
  const std::size_t n = std::min(ref.t_s.size(), v.t_s.size());
  if (ref.period_s != v.period_s)
    throw InputError("decouple: outer-loop traces at different periods");
  double sp = 0, sq = 0, sf = 0, sa = 0;
  std::size_t count = 0;
  const auto& r = ref.values[static_cast<std::size_t>(i)];
  const auto& x = v.values[static_cast<std::size_t>(i)];
  for (std::size_t k = 0; k < n; ++k) {
    if (std::abs(ref.t_s[k] - v.t_s[k]) > 1e-9 * std::max(1.0, ref.t_s[k]))
      throw InputError("decouple: outer-loop traces on different time grids");
    if (ref.t_s[k] < from_s - 1e-12) continue;
    if (ref.t_s[k] >= to_s - 1e-12 * std::max(1.0, to_s)) break;
    const double dp = x[OuterTrace::kP][k] - r[OuterTrace::kP][k];
    const double dq = x[OuterTrace::kQ][k] - r[OuterTrace::kQ][k];
    const double df = x[OuterTrace::kF][k] - r[OuterTrace::kF][k];
    double da = x[OuterTrace::kTheta][k] - r[OuterTrace::kTheta][k];
    da = std::remainder(da, 2.0 * std::numbers::pi);
    sp += dp * dp;
    sq += dq * dq;
    sf += df * df;
    sa += da * da;
    ++count;
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (count == 0) return {nan, nan, nan, nan, nan};
  const double c = static_cast<double>(count);
  Deviation d;
  d.p_nrmsd = std::sqrt(sp / c) / s_rated_VA;
  d.q_nrmsd = std::sqrt(sq / c) / s_rated_VA;
  d.f_rmsd_Hz = std::sqrt(sf / c);
  d.f_nrmsd = df_n_Hz > 0 ? d.f_rmsd_Hz / df_n_Hz : nan;
  d.theta_rmsd_deg = std::sqrt(sa / c) * 180.0 / std::numbers::pi;
  return d;
}

std::array<double, 3> minMedianMax(std::vector<double> x) {
  MG_ASSERT(!x.empty());
  const auto [lo, hi] = std::minmax_element(x.begin(), x.end());
  const double low = *lo, high = *hi;
  const auto h = static_cast<std::ptrdiff_t>(x.size() / 2);
  std::nth_element(x.begin(), x.begin() + h, x.end());
  double median = x[static_cast<std::size_t>(h)];
  if (x.size() % 2 == 0) median = 0.5 * (median + *std::max_element(x.begin(), x.begin() + h));
  return {low, median, high};
}

namespace {

// The frequency range of an inverter's P-f characteristic from 0 to S_n [Hz]; 0: none.
double droopRange(const Inverter& m, double f_nominal_Hz) {
  const auto& o = m.outer_loop();
  switch (o.mode()) {
    case OuterLoop::DROOP:
      return o.droop().p_droop_pct() / 100.0 * f_nominal_Hz;
    case OuterLoop::VSM:
      return o.vsm().damping_pu() > 0 ? f_nominal_Hz / o.vsm().damping_pu() : 0.0;
    default:
      return 0.0;
  }
}

constexpr int kQuantities = 3;  // P, Q, f: the deviations of the spread table and its plots
constexpr const char* kSig[] = {"P", "Q", "f"};
constexpr const char* kUnit[] = {"W", "var", "Hz"};
constexpr const char* kSpreadUnit[] = {"pu", "pu", "Hz"};
constexpr const char* kStat[] = {"min", "median", "max"};

// What a variant leaves once compared with the reference (its trace is dropped for many units):
// each inverter's deviation, the spread of its deviation across inverters per sample
// (spread[3 q + s][k], s: min, median, max; P and Q per unit of S_n, f in Hz), and per quantity
// the inverter with the largest rms deviation and that inverter's signal.
struct Reduced {
  std::vector<Deviation> deviations;
  std::array<std::vector<double>, 3 * kQuantities> spread;
  std::array<int, kQuantities> worst{};
  std::array<std::vector<double>, kQuantities> worst_signal;
};

struct VariantRun {
  DecoupleVariant variant;
  LoadedCase loaded;
  RunResult result;
  OuterTrace trace;  // kept whole for at most kAggregateAbove inverters, else dropped
  Reduced reduced;
  bool compared = false;  // reduced holds the comparison with the reference
  std::string error;      // why the variant failed (it could not be built, run or finish)
  double wall_s = 0.0;
};

// The variants to run (the reference first), each case validated and its dt a divisor of the
// outer-loop period. A variant that cannot be built so is kept with its error (it is reported
// as failed and does not run).
std::vector<VariantRun> prepareVariants(const LoadedCase& base, const DecoupleOptions& options,
                                        double period) {
  std::vector<VariantRun> runs;
  for (const auto& v : decoupleVariants()) {
    if (!options.only.empty() && v.name != "ideal" &&
        std::find(options.only.begin(), options.only.end(), v.name) == options.only.end())
      continue;
    VariantRun r;
    r.variant = v;
    r.loaded.spec = variantCase(base.spec, v, options.switching_dt_s);
    r.loaded.path = base.path;
    r.loaded.overrides = base.overrides;
    r.loaded.overrides.push_back("decouple: variant " + v.name);
    for (const auto& x : validate(r.loaded.spec, base.sources))
      r.error += (r.error.empty() ? "cannot run: " : "; ") + x;
    const double ratio = period / r.loaded.spec.solver().dt_s();
    if (r.error.empty() && std::abs(ratio - std::round(ratio)) > 1e-9 * ratio)
      r.error = "cannot run: the outer-loop period " + formatNumber(period) +
                " s is not a whole multiple of dt " + formatNumber(r.loaded.spec.solver().dt_s()) +
                " s";
    if (!r.error.empty()) r.result.exit_code = 1;
    runs.push_back(std::move(r));
  }
  return runs;
}

// The study's folder follows the output folder rule (outputs.h) before anything runs; its
// variant folders are run folders inside it, each checked again by its run.
void makeStudyDir(const DecoupleOptions& options) {
  if (options.out_dir.empty()) return;
  checkOutputDir(options.out_dir, options.force);
  std::error_code ec;
  fs::create_directories(options.out_dir, ec);
  if (ec || !fs::is_directory(options.out_dir))
    throw InputError("--out '" + options.out_dir + "': cannot create the folder (" + ec.message() +
                     ")");
}

// The comparison of `v` with the reference `ref` (same grid; checked by outerDeviation).
Reduced reduce(const OuterTrace& ref, const OuterTrace& v, const std::vector<double>& df_n_Hz,
               const DecoupleOptions& options, double to_s) {
  Reduced r;
  const std::size_t units = ref.inverters.size();
  for (std::size_t i = 0; i < units; ++i)
    r.deviations.push_back(outerDeviation(ref, v, static_cast<int>(i), ref.s_rated_VA[i],
                                          df_n_Hz[i], options.from_s, to_s));
  for (int q = 0; q < kQuantities; ++q) {
    double worst = -1.0;
    for (std::size_t i = 0; i < units; ++i) {
      const Deviation& d = r.deviations[i];
      const double x = q == 0 ? d.p_nrmsd : q == 1 ? d.q_nrmsd : d.f_rmsd_Hz;
      if (std::isfinite(x) && x > worst) {
        worst = x;
        r.worst[static_cast<std::size_t>(q)] = static_cast<int>(i);
      }
    }
    r.worst_signal[static_cast<std::size_t>(q)] =
        v.values[static_cast<std::size_t>(r.worst[static_cast<std::size_t>(q)])]
                [static_cast<std::size_t>(q)];
  }
  const std::size_t n = std::min(ref.t_s.size(), v.t_s.size());
  for (auto& s : r.spread) s.resize(n);
  std::vector<double> x(units);
  for (std::size_t k = 0; k < n; ++k)
    for (int q = 0; q < kQuantities; ++q) {
      for (std::size_t i = 0; i < units; ++i)
        x[i] = (v.values[i][static_cast<std::size_t>(q)][k] -
                ref.values[i][static_cast<std::size_t>(q)][k]) /
               (q == 2 ? 1.0 : ref.s_rated_VA[i]);
      const std::array<double, 3> m = minMedianMax(x);
      for (int s = 0; s < 3; ++s)
        r.spread[3 * static_cast<std::size_t>(q) + static_cast<std::size_t>(s)][k] = m[s];
    }
  return r;
}

// What every comparison needs: the reference's trace and each inverter's df_n, the end of the
// compared span, the options.
struct Comparison {
  std::vector<std::string> names;  // the inverters with an outer loop, in case order (traced)
  const VariantRun* ref = nullptr;
  std::vector<double> df_n_Hz;
  double to_s = 0.0;
  bool aggregate = false;  // more than kAggregateAbove inverters: traces are dropped once reduced
  const DecoupleOptions* options = nullptr;
};

// Runs one variant with its outer loops traced and compares it with the reference (if that ran);
// a failure is the variant's error, not thrown.
void runVariant(VariantRun& r, double period, const Comparison& cmp, std::mutex& print) {
  const DecoupleOptions& options = *cmp.options;
  const auto start = std::chrono::steady_clock::now();
  if (r.error.empty()) try {
      Simulation sim(r.loaded);
      sim.traceOuterLoops(period);
      RunOptions ro;
      ro.quiet = true;
      ro.force = options.force;
      if (!options.out_dir.empty())
        ro.out_dir = (fs::path(options.out_dir) / r.variant.name).string();
      r.result = sim.run(ro);
      r.trace = sim.takeOuterTrace();
      if (r.result.exit_code != 0) r.error = r.result.error.empty() ? "failed" : r.result.error;
    } catch (const std::exception& e) {
      r.error = e.what();
      r.result.exit_code = 1;
    }
  if (r.error.empty() && cmp.ref != nullptr && cmp.ref->error.empty()) try {
      r.reduced = reduce(cmp.ref->trace, r.trace, cmp.df_n_Hz, options, cmp.to_s);
      r.compared = true;
      if (cmp.aggregate) r.trace = OuterTrace{};
    } catch (const std::exception& e) {
      r.error = std::string("not compared: ") + e.what();
    }
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (!options.quiet) {
    std::lock_guard<std::mutex> lock(print);
    std::fprintf(stderr, "decouple: %-15s %s in %.1f s%s%s\n", r.variant.name.c_str(),
                 r.error.empty() ? "ok" : "FAILED", r.wall_s, r.error.empty() ? "" : ": ",
                 r.error.c_str());
  }
}

constexpr const char* kDeviationKeys[] = {"p_nrmsd", "q_nrmsd", "f_nrmsd", "f_rmsd_Hz",
                                          "theta_rmsd_deg"};
using Worst = std::array<double, 5>;  // of each deviation over the inverters, kDeviationKeys

// One variant's entry in the `variants` list: its run, each inverter's deviation from the
// reference (null if the variant or the reference failed), and their worst in *worst (0 where
// none is finite).
Json variantJson(const VariantRun& r, const VariantRun& ref, const std::vector<std::string>& names,
                 const DecoupleOptions& options, Worst* worst) {
  Json j = Json::object();
  j["name"] = r.variant.name;
  j["fidelity"] = Inverter::Fidelity_Name(r.loaded.spec.inverters(0).fidelity());
  j["controller"] = Inverter::Controller_Name(r.loaded.spec.inverters(0).controller());
  j["dt_s"] = r.loaded.spec.solver().dt_s();
  j["t_di_s"] = r.loaded.spec.inverters(0).sampling().t_di_s();
  j["status"] = r.error.empty() ? "ok" : "failed";
  if (!r.error.empty()) j["error"] = r.error;
  if (r.error.empty() && !ref.error.empty())
    j["error"] = "not compared: the reference (ideal) failed";
  j["wall_s"] = r.wall_s;
  if (!options.out_dir.empty() && fs::exists(fs::path(options.out_dir) / r.variant.name))
    j["run"] = r.variant.name;
  Json invs = Json::array();
  worst->fill(0.0);
  for (std::size_t i = 0; i < names.size(); ++i) {
    Json ij = Json::object();
    ij["name"] = names[i];
    const Deviation nan{NAN, NAN, NAN, NAN, NAN};
    const Deviation& d = r.compared ? r.reduced.deviations[i] : nan;
    const double v[5] = {d.p_nrmsd, d.q_nrmsd, d.f_nrmsd, d.f_rmsd_Hz, d.theta_rmsd_deg};
    for (int s = 0; s < 5; ++s) {
      ij[kDeviationKeys[s]] = numberOrNull(v[s]);
      if (std::isfinite(v[s])) (*worst)[s] = std::max((*worst)[s], v[s]);
    }
    invs.push_back(std::move(ij));
  }
  j["inverters"] = std::move(invs);
  Json mx = Json::object();
  for (int s = 0; s < 5; ++s) mx[kDeviationKeys[s]] = r.compared ? Json((*worst)[s]) : Json();
  j["max"] = std::move(mx);
  if (r.compared && &r != &ref && names.size() > kAggregateAbove) {
    Json w = Json::object();
    for (int q = 0; q < kQuantities; ++q)
      w[kSig[q]] = names[static_cast<std::size_t>(r.reduced.worst[q])];
    j["worst_inverter"] = std::move(w);
  }
  return j;
}

// The `decoupling` block: every variant against the reference, and the switching variant
// closest to it. Clears *ok if a variant failed.
Json decouplingBlock(const std::vector<VariantRun>& runs, const LoadedCase& base,
                     const std::vector<std::string>& names, const DecoupleOptions& options,
                     double period, double to_s, bool* ok) {
  const VariantRun& ref = runs.front();
  Json variants = Json::array();
  std::string closest;
  double closest_score = 0.0;
  *ok = true;
  for (const auto& r : runs) {
    Worst worst;
    variants.push_back(variantJson(r, ref, names, options, &worst));
    // Closest inner loop: smallest sum of the worst normalised P and Q deviations among the
    // switching variants (the ones with a real inner loop).
    if (r.compared && r.variant.fidelity == Inverter::SWITCHING) {
      const double score = worst[0] + worst[1];
      if (closest.empty() || score < closest_score) {
        closest = r.variant.name;
        closest_score = score;
      }
    }
    if (!r.error.empty()) *ok = false;
  }
  Json block = Json::object();
  block["reference"] = "ideal";
  block["trace_period_s"] = period;
  block["from_s"] = options.from_s;
  block["to_s"] = std::isfinite(to_s) ? to_s : base.spec.solver().t_end_s();
  block["t_end_s"] = base.spec.solver().t_end_s();
  block["inverter_count"] = names.size();
  block["definitions"] =
      "p_nrmsd, q_nrmsd: rms deviation from the ideal run / S_n; f_nrmsd: rms(f - f_ideal) "
      "/ (p_droop_pct/100 f_n), or f_n/D for VSM; theta_rmsd_deg: rms of the wrapped "
      "angle difference; over from_s <= t <= to_s (t < to_s if to_s is a fault); 'max' over the "
      "inverters";
  block["variants"] = std::move(variants);
  block["closest_switching_inner_loop"] = closest.empty() ? Json() : Json(closest);
  return block;
}

// The first fault_apply event (time and fault), if the case has one.
const Event* firstFault(const Case& c) {
  const Event* first = nullptr;
  for (const auto& e : c.events())
    if (e.action_case() == Event::kFaultApply && (first == nullptr || e.t_s() < first->t_s()))
      first = &e;
  return first;
}

// The end of the compared span (excluded): infinity (to t_end included), or the first fault. The
// ideal reference has no current limit (fidelity IDEAL, inverters/inverter_bank.h: the engine has
// no limited ideal source), so from a fault on it is not the case's: its units feed the fault
// unlimited (the three_droop_400v fault: 13 kW from a 5 kVA unit, f down to 47.3 Hz). Throws
// InputError if nothing would be compared.
double comparisonEnd(const LoadedCase& base, const DecoupleOptions& options, std::string* note) {
  const Event* fault = firstFault(base.spec);
  if (fault == nullptr) return std::numeric_limits<double>::infinity();  // t_end included
  const double to_s = fault->t_s();
  *note = "compared up to the first fault, '" + fault->fault_apply() + "' at " +
          formatNumber(to_s) +
          " s: the ideal reference has no current limit, so from there on it is not the case";
  if (!(options.from_s < to_s))
    throw InputError("option --from " + formatNumber(options.from_s) + ": " + base.path +
                     " applies fault '" + fault->fault_apply() + "' at " + formatNumber(to_s) +
                     " s, where the comparison ends (the ideal reference has no current limit); "
                     "--from must be before it");
  return to_s;
}

// decoupling.csv for at most kAggregateAbove inverters: t_s, then P, Q, f of each variant and
// inverter on the reference's grid (empty cells where a failed variant has none); the plot of
// each inverter's signal in *groups.
std::string tracesCsv(const std::vector<VariantRun>& runs, std::vector<PlotGroup>* groups) {
  const VariantRun& ref = runs.front();
  std::ostringstream csv;
  csv.precision(10);
  csv << "t_s";
  int column = 2;
  for (std::size_t i = 0; i < ref.trace.inverters.size(); ++i)
    for (int q = 0; q < kQuantities; ++q) {
      PlotGroup g;
      g.file = ref.trace.inverters[i] + "_" + kSig[q] + ".png";
      g.title = ref.trace.inverters[i] + ": outer-loop " + kSig[q] + " per variant";
      g.unit = kUnit[q];
      for (const auto& r : runs) {
        csv << "," << r.variant.name << "_" << ref.trace.inverters[i] << "_" << kSig[q] << "_"
            << kUnit[q];
        g.columns.push_back(column++);
        g.titles.push_back(r.variant.name);
      }
      groups->push_back(std::move(g));
    }
  csv << "\n";
  for (std::size_t k = 0; k < ref.trace.t_s.size(); ++k) {
    csv << ref.trace.t_s[k];
    for (std::size_t i = 0; i < ref.trace.inverters.size(); ++i)
      for (int q = 0; q < kQuantities; ++q)
        for (const auto& r : runs) {
          csv << ",";
          if (i < r.trace.values.size() && k < r.trace.values[i][q].size())
            csv << r.trace.values[i][q][k];
        }
    csv << "\n";
  }
  return csv.str();
}

// decoupling.csv for more than kAggregateAbove inverters (bounded: it does not grow with their
// number): t_s; per compared variant and quantity the min, median and max across inverters of
// its deviation from the reference (P, Q per unit of S_n, f in Hz); then per quantity and
// variant the signal of the variant's worst inverter and the reference's signal there. One plot
// per quantity (the spread of every variant, the worst inverters named) in *groups.
std::string spreadCsv(const std::vector<VariantRun>& runs, std::vector<PlotGroup>* groups) {
  const VariantRun& ref = runs.front();
  const std::size_t units = ref.trace.inverters.size();
  std::vector<const VariantRun*> cmp;
  for (const auto& r : runs)
    if (r.compared && &r != &ref) cmp.push_back(&r);
  std::ostringstream csv;
  csv.precision(10);
  csv << "t_s";
  int column = 2;
  for (int q = 0; q < kQuantities; ++q) {
    PlotGroup g;
    g.file = std::string("spread_") + kSig[q] + ".png";
    g.title = std::string(kSig[q]) + " - " + kSig[q] + "_ideal" + (q == 2 ? "" : " / S_n") +
              " across " + std::to_string(units) + " inverters: min, median, max per sample";
    g.unit = kSpreadUnit[q];
    for (const VariantRun* r : cmp)
      for (int s = 0; s < 3; ++s) {
        csv << "," << r->variant.name << "_d" << kSig[q] << "_" << kSpreadUnit[q] << "_"
            << kStat[s];
        g.columns.push_back(column++);
        const std::string& worst =
            ref.trace.inverters[static_cast<std::size_t>(r->reduced.worst[q])];
        g.titles.push_back(r->variant.name + " " + kStat[s] +
                           (s == 2 ? " (worst rms: " + worst + ")" : ""));
      }
    groups->push_back(std::move(g));
  }
  for (int q = 0; q < kQuantities; ++q)
    for (const VariantRun* r : cmp) {
      const std::string& worst = ref.trace.inverters[static_cast<std::size_t>(r->reduced.worst[q])];
      csv << "," << r->variant.name << "_" << worst << "_" << kSig[q] << "_" << kUnit[q]
          << ",ideal_" << worst << "_" << kSig[q] << "_" << kUnit[q];
    }
  csv << "\n";
  for (std::size_t k = 0; k < ref.trace.t_s.size(); ++k) {
    csv << ref.trace.t_s[k];
    for (int q = 0; q < kQuantities; ++q)
      for (const VariantRun* r : cmp)
        for (int s = 0; s < 3; ++s) csv << "," << r->reduced.spread[3 * q + s][k];
    for (int q = 0; q < kQuantities; ++q)
      for (const VariantRun* r : cmp)
        csv << "," << r->reduced.worst_signal[q][k] << ","
            << ref.trace.values[static_cast<std::size_t>(r->reduced.worst[q])][q][k];
    csv << "\n";
  }
  return csv.str();
}

// decoupling.csv and summary.json in the study's folder, then (asked for) the plots, their files
// or why there are none added to the summary `s`, which is written again.
void writeStudyFiles(const std::vector<VariantRun>& runs, bool aggregate,
                     const DecoupleOptions& options, Json& s) {
  const fs::path dir = options.out_dir;
  std::vector<PlotGroup> groups;
  writeTextFile((dir / "decoupling.csv").string(),
                aggregate ? spreadCsv(runs, &groups) : tracesCsv(runs, &groups));
  writeTextFile((dir / "summary.json").string(), jsonText(s));
  const std::size_t n = runs.front().trace.t_s.size();
  if (!options.plot || n == 0) return;
  if (!options.quiet)
    std::fprintf(stderr, "decouple: summary.json and decoupling.csv written; plotting %zu PNGs\n",
                 groups.size());
  const auto start = std::chrono::steady_clock::now();
  try {
    const auto files = makePlots((dir / "decoupling.csv").string(), static_cast<std::int64_t>(n),
                                 (dir / "plots").string(), groups);
    Json list = Json::array();
    for (const auto& f : files) list.push_back(fs::relative(f, dir).string());
    s["plots"] = std::move(list);
  } catch (const std::exception& e) {
    s["plots_error"] = std::string(e.what());
  }
  s["plot_wall_s"] =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  writeTextFile((dir / "summary.json").string(), jsonText(s));
}

}  // namespace

DecoupleResult runDecouple(const LoadedCase& base, const DecoupleOptions& options) {
  if (!hasOuterLoops(base.spec))
    throw InputError(base.path +
                     ": decouple compares outer loops: the case has no inverter with "
                     "an outer_loop (mode DROOP, VSM or ISOCHRONOUS)");
  const double period = toOuterLoopsParams(base.spec).ts_s;
  std::string note;
  const double to_s = comparisonEnd(base, options, &note);
  std::vector<VariantRun> runs = prepareVariants(base, options, period);
  const JobPlan plan = planJobs("decouple", "variant", options.jobs, 2,
                                base.spec.solver().threads(), availableCores());
  if (!plan.note.empty()) std::fprintf(stderr, "%s\n", plan.note.c_str());
  makeStudyDir(options);
  std::mutex print;
  // The reference first, alone: every other variant is compared with it as soon as it ends, and
  // for many inverters only that comparison is kept (memory: the reference and `jobs` traces).
  Comparison cmp;
  cmp.options = &options;
  cmp.to_s = to_s;
  for (const auto& m : base.spec.inverters())
    if (hasOuterLoop(m)) {
      cmp.names.push_back(m.name());
      cmp.df_n_Hz.push_back(droopRange(m, base.spec.f_nominal_hz()));
    }
  cmp.aggregate = cmp.names.size() > kAggregateAbove;
  runVariant(runs.front(), period, cmp, print);
  cmp.ref = &runs.front();
  if (runs.front().error.empty()) {
    runs.front().reduced =
        reduce(runs.front().trace, runs.front().trace, cmp.df_n_Hz, options, to_s);
    runs.front().compared = true;
  }
  runJobs(runs.size() - 1, plan.jobs,
          [&](std::size_t k) { runVariant(runs[k + 1], period, cmp, print); });

  DecoupleResult out;
  bool ok = true;
  Json block = decouplingBlock(runs, base, cmp.names, options, period, to_s, &ok);
  if (!note.empty()) block["notes"] = Json::array({note});
  out.exit_code = ok ? 0 : 1;
  Json s = Json::object();
  s["case"] = base.spec.metadata().name();
  s["status"] = ok ? "ok" : "failed";
  s["decoupling"] = std::move(block);
  if (!options.out_dir.empty()) writeStudyFiles(runs, cmp.aggregate, options, s);
  out.summary = std::move(s);
  return out;
}

}  // namespace mg::cases
