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
                         double df_n_Hz, double from_s) {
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

struct VariantRun {
  DecoupleVariant variant;
  LoadedCase loaded;
  RunResult result;
  OuterTrace trace;
  std::string error;
  double wall_s = 0.0;
};

// The variants to run (the reference first), each case validated and its dt a divisor of the
// outer-loop period; InputError otherwise, before anything runs.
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
    const auto problems = validate(r.loaded.spec, base.sources);
    if (!problems.empty()) {
      std::vector<std::string> p;
      for (const auto& x : problems) p.push_back("decouple variant " + v.name + ": " + x);
      throw InputError(p);
    }
    const double ratio = period / r.loaded.spec.solver().dt_s();
    if (std::abs(ratio - std::round(ratio)) > 1e-9 * ratio)
      throw InputError("decouple variant " + v.name + ": the outer-loop period " +
                       formatNumber(period) + " s is not a whole multiple of dt " +
                       formatNumber(r.loaded.spec.solver().dt_s()) + " s");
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

// Runs one variant with its outer loops traced; a failure is the variant's error, not thrown.
void runVariant(VariantRun& r, double period, const DecoupleOptions& options, std::mutex& print) {
  const auto start = std::chrono::steady_clock::now();
  try {
    Simulation sim(r.loaded);
    sim.traceOuterLoops(period);
    RunOptions ro;
    ro.quiet = true;
    ro.force = options.force;
    if (!options.out_dir.empty())
      ro.out_dir = (fs::path(options.out_dir) / r.variant.name).string();
    r.result = sim.run(ro);
    r.trace = sim.outerTrace();
    if (r.result.exit_code != 0) r.error = r.result.error;
  } catch (const std::exception& e) {
    r.error = e.what();
    r.result.exit_code = 1;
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
// reference, and their worst (0 where none is finite) in *worst.
Json variantJson(const VariantRun& r, const VariantRun& ref, const LoadedCase& base,
                 const std::vector<int>& case_index, const DecoupleOptions& options, bool usable,
                 Worst* worst) {
  Json j = Json::object();
  j["name"] = r.variant.name;
  j["fidelity"] = Inverter::Fidelity_Name(r.loaded.spec.inverters(0).fidelity());
  j["controller"] = Inverter::Controller_Name(r.loaded.spec.inverters(0).controller());
  j["dt_s"] = r.loaded.spec.solver().dt_s();
  j["t_di_s"] = r.loaded.spec.inverters(0).sampling().t_di_s();
  j["status"] = r.error.empty() ? "ok" : "failed";
  if (!r.error.empty()) j["error"] = r.error;
  j["wall_s"] = r.wall_s;
  if (!options.out_dir.empty()) j["run"] = r.variant.name;
  Json invs = Json::array();
  worst->fill(0.0);
  for (std::size_t i = 0; usable && i < ref.trace.inverters.size(); ++i) {
    const Inverter& m = base.spec.inverters(case_index[i]);
    const Deviation d =
        outerDeviation(ref.trace, r.trace, static_cast<int>(i), ref.trace.s_rated_VA[i],
                       droopRange(m, base.spec.f_nominal_hz()), options.from_s);
    const double v[5] = {d.p_nrmsd, d.q_nrmsd, d.f_nrmsd, d.f_rmsd_Hz, d.theta_rmsd_deg};
    Json ij = Json::object();
    ij["name"] = ref.trace.inverters[i];
    for (int s = 0; s < 5; ++s) {
      ij[kDeviationKeys[s]] = numberOrNull(v[s]);
      if (std::isfinite(v[s])) (*worst)[s] = std::max((*worst)[s], v[s]);
    }
    invs.push_back(std::move(ij));
  }
  j["inverters"] = std::move(invs);
  Json mx = Json::object();
  for (int s = 0; s < 5; ++s) mx[kDeviationKeys[s]] = (*worst)[s];
  j["max"] = std::move(mx);
  return j;
}

// The `decoupling` block: every variant against the reference, and the switching variant
// closest to it. Clears *ok if a variant failed.
Json decouplingBlock(const std::vector<VariantRun>& runs, const LoadedCase& base,
                     const DecoupleOptions& options, double period, bool* ok) {
  const VariantRun& ref = runs.front();
  std::vector<int> case_index;  // trace inverter -> case inverter
  for (const auto& name : ref.trace.inverters)
    for (int i = 0; i < base.spec.inverters_size(); ++i)
      if (base.spec.inverters(i).name() == name) case_index.push_back(i);
  Json variants = Json::array();
  std::string closest;
  double closest_score = 0.0;
  *ok = true;
  for (const auto& r : runs) {
    const bool usable = ref.error.empty() && r.trace.t_s.size() > 0;
    Worst worst;
    variants.push_back(variantJson(r, ref, base, case_index, options, usable, &worst));
    // Closest inner loop: smallest sum of the worst normalised P and Q deviations among the
    // switching variants (the ones with a real inner loop).
    if (usable && r.error.empty() && r.variant.fidelity == Inverter::SWITCHING) {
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
  block["t_end_s"] = base.spec.solver().t_end_s();
  block["definitions"] =
      "p_nrmsd, q_nrmsd: rms deviation from the ideal run / S_n; f_nrmsd: rms(f - f_ideal) "
      "/ (p_droop_pct/100 f_n), or f_n/D for VSM; theta_rmsd_deg: rms of the wrapped "
      "angle difference; 'max' over the inverters";
  block["variants"] = std::move(variants);
  block["closest_switching_inner_loop"] = closest.empty() ? Json() : Json(closest);
  return block;
}

constexpr const char* kSig[] = {"P", "Q", "f"};
constexpr const char* kUnit[] = {"W", "var", "Hz"};

// decoupling.csv: t_s, then P, Q, f of each variant and inverter on the reference's grid; the
// plot of each inverter's signal in *groups.
std::string decouplingCsv(const std::vector<VariantRun>& runs, std::vector<PlotGroup>* groups) {
  const VariantRun& ref = runs.front();
  std::ostringstream csv;
  csv.precision(10);
  csv << "t_s";
  int column = 2;
  for (std::size_t i = 0; i < ref.trace.inverters.size(); ++i)
    for (int sidx = 0; sidx < 3; ++sidx) {
      PlotGroup g;
      g.file = ref.trace.inverters[i] + "_" + kSig[sidx] + ".png";
      g.title = ref.trace.inverters[i] + ": outer-loop " + kSig[sidx] + " per variant";
      g.unit = kUnit[sidx];
      for (const auto& r : runs) {
        csv << "," << r.variant.name << "_" << ref.trace.inverters[i] << "_" << kSig[sidx] << "_"
            << kUnit[sidx];
        g.columns.push_back(column++);
        g.titles.push_back(r.variant.name);
      }
      groups->push_back(std::move(g));
    }
  csv << "\n";
  for (std::size_t k = 0; k < ref.trace.t_s.size(); ++k) {
    csv << ref.trace.t_s[k];
    for (std::size_t i = 0; i < ref.trace.inverters.size(); ++i)
      for (int sidx = 0; sidx < 3; ++sidx)
        for (const auto& r : runs) {
          csv << ",";
          if (i < r.trace.values.size() && k < r.trace.values[i][sidx].size())
            csv << r.trace.values[i][sidx][k];
        }
    csv << "\n";
  }
  return csv.str();
}

// decoupling.csv, its plots (their files, or why there are none, in the summary `s`), and
// summary.json, in the study's folder.
void writeStudyFiles(const std::vector<VariantRun>& runs, const DecoupleOptions& options, Json& s) {
  const fs::path dir = options.out_dir;
  std::vector<PlotGroup> groups;
  writeTextFile((dir / "decoupling.csv").string(), decouplingCsv(runs, &groups));
  const std::size_t n = runs.front().trace.t_s.size();
  if (options.plot && n > 0) {
    try {
      const auto files = makePlots((dir / "decoupling.csv").string(), static_cast<std::int64_t>(n),
                                   (dir / "plots").string(), groups);
      Json list = Json::array();
      for (const auto& f : files) list.push_back(fs::relative(f, dir).string());
      s["plots"] = std::move(list);
    } catch (const std::exception& e) {
      s["plots_error"] = std::string(e.what());
    }
  }
  writeTextFile((dir / "summary.json").string(), jsonText(s));
}

}  // namespace

DecoupleResult runDecouple(const LoadedCase& base, const DecoupleOptions& options) {
  if (!hasOuterLoops(base.spec))
    throw InputError(base.path +
                     ": decouple compares outer loops: the case has no inverter with "
                     "an outer_loop (mode DROOP, VSM or ISOCHRONOUS)");
  const double period = toOuterLoopsParams(base.spec).ts_s;
  std::vector<VariantRun> runs = prepareVariants(base, options, period);
  makeStudyDir(options);
  std::mutex print;
  runJobs(runs.size(), options.jobs,
          [&](std::size_t k) { runVariant(runs[k], period, options, print); });

  DecoupleResult out;
  bool ok = true;
  Json block = decouplingBlock(runs, base, options, period, &ok);
  out.exit_code = ok ? 0 : 1;
  Json s = Json::object();
  s["case"] = base.spec.metadata().name();
  s["status"] = ok ? "ok" : "failed";
  s["decoupling"] = std::move(block);
  if (!options.out_dir.empty()) writeStudyFiles(runs, options, s);
  out.summary = std::move(s);
  return out;
}

}  // namespace mg::cases
