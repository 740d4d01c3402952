// Buses: three-phase nodes (a, b, c; the neutral is ground) with a nominal line-to-line voltage.
#include <array>
#include <cmath>
#include <span>
#include <utility>
#include <vector>

#include "cases/checker.h"
#include "cases/kinds.h"
#include "cases/metrics.h"
#include "cases/model.h"

namespace mg::cases {

namespace {

void validate(Checker& c) {
  const Case& s = c.spec();
  if (s.buses_size() == 0) c.add(P()("buses"), "case: no buses: a case needs at least one bus");
  for (int i = 0; i < s.buses_size(); ++i) {
    const auto& b = s.buses(i);
    const P el = P()("buses", i);
    const std::string lbl = Checker::label("bus", "buses", i, b.name());
    c.name(el, lbl, "bus", b.name());
    c.positive(el, lbl, "v_ll_rms_V", b.v_ll_rms_v());
  }
}

void build(Model& m) {
  for (const auto& b : m.spec.buses()) m.net->addBus(b.name());
}

std::string check(const Case&, const ProbeSpec& p) {
  return p.quantity == "v" ? "" : "a bus has quantity 'v' only";
}

void resolve(const Model& m, const ProbeSpec& p, ChannelSink& out) {
  const auto& nodes = m.net->bus(p.element).nodes;
  out.phases(p, "V", [&](int k) { return m.solver->voltagePtr(nodes[k]); });
}

Json triple(const std::array<double, 3>& x) {
  Json list = Json::array();
  for (double v : x) list.push_back(numberOrNull(v));
  return list;
}

// The lowest measured frequency whose cycles make a bus's rms span (below it, the nominal's):
// it sizes the squares each bus window keeps (metrics::RunningBus).
double lowestBusFrequency(const Model& m) { return 0.5 * m.spec.f_nominal_hz(); }

// A bus's window: its frequency (metrics::spaceVectorFrequency of the three voltages) and the rms
// over the whole cycles of that frequency ending at t1 (the nominal's where it is undefined or
// below f_nominal / 2), both streamed in the window (metrics::RunningBus), and the peak from the
// tap's running reduction.
Json busWindowJson(const Model& m, const WindowPlan& w, const WindowPlan::BusTap& t) {
  metrics::BusWindow r =
      w.tap.bus(t.stream).value(m.dt, m.spec.f_nominal_hz(), lowestBusFrequency(m));
  for (int k = 0; k < 3; ++k) r.v_peak_V[k] = w.tap.peak(t.v_peak[k]).value();
  Json j = Json::object();
  j["name"] = w.spec->name();
  markClipped(m, w, j);
  j["v_rms_V"] = triple(r.v_rms_V);
  j["v_peak_V"] = triple(r.v_peak_V);
  j["f_Hz"] = numberOrNull(r.f_Hz);
  // A probed bus's sequence voltages, from the voltage series its window keeps.
  if (const auto* v = busVoltageSeries(w, t.bus); v && probedBus(m, m.spec.buses(t.bus).name())) {
    const std::array<std::span<const double>, 3> series{w.tap.span((*v)[0]), w.tap.span((*v)[1]),
                                                        w.tap.span((*v)[2])};
    const metrics::BusSequence s = metrics::busSequence(series, m.dt, m.spec.f_nominal_hz());
    sequenceJson(s.v, "v", "V", j);
    j["unbalance"] = numberOrNull(s.unbalance);
  }
  return j;
}

}  // namespace

// A window's stream of the bus's phase voltages (frequency and rms over its cycles, O(one cycle)
// memory) and their peak reductions.
void tapBus(const Model& m, WindowPlan& plan, int b, const WindowSpan& span) {
  WindowPlan::BusTap t;
  t.bus = b;
  const auto& nodes = m.net->bus(m.spec.buses(b).name()).nodes;
  std::array<const double*, 3> v{};
  for (int k = 0; k < 3; ++k) {
    v[k] = m.solver->voltagePtr(nodes[k]);
    t.v_peak[k] = plan.tap.addPeak(v[k]);
  }
  t.stream = plan.tap.addBus(
      v, metrics::RunningBus::prefixSamples(span.length, span.dt_s, lowestBusFrequency(m)));
  plan.buses.push_back(t);
}

Json busesJson(const Model& m, std::int64_t reached) {
  // Each bus's taps in the windows reached, in window and tap order.
  std::vector<std::vector<std::pair<const WindowPlan*, const WindowPlan::BusTap*>>> taps(
      static_cast<std::size_t>(m.spec.buses_size()));
  for (const auto& w : m.windows) {
    if (w.tap.n1 > reached) continue;
    for (const auto& t : w.buses) taps[static_cast<std::size_t>(t.bus)].emplace_back(&w, &t);
  }
  Json buses = Json::array();
  for (int b = 0; b < m.spec.buses_size(); ++b) {
    Json bus = Json::object();
    bus["name"] = m.spec.buses(b).name();
    Json list = Json::array();
    for (const auto& [w, t] : taps[static_cast<std::size_t>(b)])
      list.push_back(busWindowJson(m, *w, *t));
    bus["windows"] = std::move(list);
    buses.push_back(std::move(bus));
  }
  return buses;
}

const ElementKind kBusKind{"buses", "bus", nullptr, validate, nullptr, nullptr, build};
const ProbeKind kBusProbe{"bus", "buses", "bus", check, resolve};

}  // namespace mg::cases
