// Buses: three-phase nodes (a, b, c; the neutral is ground) with a nominal line-to-line voltage.
#include "cases/checker.h"
#include "cases/kinds.h"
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

}  // namespace

const ElementKind kBusKind{"buses", "bus", validate, nullptr, build};
const ProbeKind kBusProbe{"bus", "buses", "bus", check, resolve};

}  // namespace mg::cases
