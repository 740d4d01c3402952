// Windows: the time spans whose metrics summary.json reports (cases/metrics.h), each over the buses
// and inverters it lists (all by default). Their taps (cases/window_tap.h) record, at every step
// inside the window, exactly the signals the metrics need.
#include <algorithm>
#include <cmath>
#include <set>

#include "cases/checker.h"
#include "cases/kinds.h"
#include "cases/model.h"

namespace mg::cases {

void validateWindows(Checker& c) {
  const Case& s = c.spec();
  const double t_end = s.solver().t_end_s();
  const double half_step = 0.5 * std::max(s.solver().dt_s(), 0.0);
  // An override of t_end_s drops or clips the windows past it (Shortening).
  const bool shortened = tEndOverridden(c.sources());
  std::set<std::string> seen;
  for (int i = 0; i < s.windows_size(); ++i) {
    const auto& w = s.windows(i);
    const P el = P()("windows", i);
    const std::string lbl = Checker::label("window", "windows", i, w.name());
    if (w.name().empty())
      c.add(el, lbl + ": field name must be set");
    else if (!seen.insert(w.name()).second)
      c.add(el("name"), lbl + ": field name is already used by another window");
    if (!(w.t0_s() >= 0))
      c.add(el("t0_s"), lbl + ": field t0_s must be >= 0 (got " + num(w.t0_s()) + ")");
    if (!(w.t1_s() > w.t0_s()))
      c.add(el("t1_s"), lbl + ": field t1_s must be > t0_s = " + num(w.t0_s()) + " (got " +
                            num(w.t1_s()) + ")");
    else if (w.t1_s() > t_end + half_step && !shortened)
      c.add(el("t1_s"), lbl + ": field t1_s must be <= t_end_s = " + num(t_end) + " (got " +
                            num(w.t1_s()) + ")");
    if (w.has_band_v()) c.positive(el, lbl, "band_V", w.band_v());
    // RoCoF is the largest change of f over rocof_window_s inside the window (metrics.h); it is
    // null for a window shorter than that or shorter than one step.
    if (!(w.rocof_window_s() > 0))
      c.add(el("rocof_window_s"),
            lbl + ": field rocof_window_s must be > 0 (got " + num(w.rocof_window_s()) + ")");
    for (int k = 0; k < w.elements_size(); ++k) {
      const std::string& e = w.elements(k);
      if (!hasName(s.buses(), e) && !hasName(s.inverters(), e) && !hasName(s.lines(), e) &&
          !hasName(s.breakers(), e) && !hasName(s.sources(), e) && !hasName(s.faults(), e))
        c.add(el("elements", k), lbl + ": field elements: '" + e +
                                     "' is not a bus, an inverter, a line, a breaker, a source "
                                     "or a fault");
    }
  }
}

bool steadyWindow(const Case& c, const std::vector<Event>& applied, const Window& w) {
  if (w.has_steady()) return w.steady();
  if (!(w.t0_s() > 0)) return false;
  auto inside = [&](const Event& e) {
    const double end = e.t_s() + (e.has_dc_ramp() ? e.dc_ramp().duration_s() : 0.0);
    return e.t_s() < w.t1_s() && end >= w.t0_s();
  };
  return std::none_of(c.events().begin(), c.events().end(), inside) &&
         std::none_of(applied.begin(), applied.end(), inside);
}

std::int64_t WindowSpan::lineFrom(double f_Hz) const {
  const std::size_t m = metrics::lineSpanSamples(length, dt_s, f_Hz);
  return static_cast<std::int64_t>(m > 0 ? length - m : 0);
}

void markClipped(const Model& m, const WindowPlan& w, Json& entry) {
  for (const auto& c : m.shortening.clipped_windows)
    if (c.window == w.spec->name()) {
      entry["clipped"] = true;
      entry["t1_s_case"] = c.t1_s;
    }
}

void Model::planWindows() {
  double bytes = 0.0;
  for (const auto& w : spec.windows()) {
    WindowPlan plan;
    plan.spec = &w;
    plan.tap.n0 = std::llround(w.t0_s() / dt);
    plan.tap.n1 = std::min(std::llround(w.t1_s() / dt), static_cast<long long>(last_step));
    plan.tap.setDt(dt);
    WindowSpan span;
    span.length = static_cast<std::size_t>(plan.tap.length());
    span.dt_s = dt;
    span.band_V = w.has_band_v() ? w.band_v() : metrics::kNaN;
    const std::set<std::string> only(w.elements().begin(), w.elements().end());
    auto wanted = [&](const std::string& n) { return only.empty() || only.count(n) > 0; };
    // The memory bound counts the series kept whole (u_o, 3 per inverter, and the outer loop's f)
    // and each bus's squares of its first two nominal cycles (metrics::RunningBus); everything
    // else is reduced as it comes.
    for (int b = 0; b < spec.buses_size(); ++b)
      if (wanted(spec.buses(b).name())) tapBus(*this, plan, b, span);
    for (int i = 0; i < spec.inverters_size(); ++i)
      if (wanted(spec.inverters(i).name())) tapInverter(*this, plan, i, span);
    tapBranches(*this, plan, wanted);
    bytes += 8.0 * plan.tap.keptDoubles();
    windows.push_back(std::move(plan));
  }
  if (bytes > kMaxMetricBytes) {
    throw InputError(
        "windows: the metric windows would hold " + formatNumber(std::round(bytes / 1e8) / 10) +
        " GB of full-rate samples (at most 4 GiB): shorten them or list fewer elements in their "
        "`elements`");
  }
  // Each signal to the chunk that writes it (Solver::chunkWriting) for the solver's threads; the
  // node voltages (kAnyChunk) to any.
  const int parts = solver->threads();
  bool known = true;
  metrics::PartOf owner;
  if (parts > 1)
    owner = [&](const double* p) {
      const int c = solver->chunkWriting(p, parts);
      known = known && c != net::Element::kUnknownChunk;
      return c >= 0 ? c : metrics::kAnyPart;
    };
  for (auto& w : windows) {
    w.tap.setOwners(owner, parts);
    w.tap.reserve();
  }
  if (!known)
    for (auto& w : windows) {
      w.tap.setOwners({}, 1);
      w.tap.reserve();
    }
  windows_in_phase = known;
}

}  // namespace mg::cases
