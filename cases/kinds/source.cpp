// Sources: ideal three-phase voltage sources behind an R-L impedance (the grid's Thevenin
// equivalent; network/network.h addSource).
#include <cmath>
#include <numbers>

#include "cases/checker.h"
#include "cases/kinds.h"
#include "cases/model.h"

namespace mg::cases {

namespace {

net::SourceParams toSourceParams(const Source& s) {
  net::SourceParams p;
  p.v_ll_rms_V = s.v_ll_rms_v();
  p.f_Hz = s.f_hz();
  p.phase_rad = s.phase_deg() * kRadPerDeg;
  p.r_ohm = s.r_ohm();
  p.l_H = s.l_h();
  return p;
}

void validate(Checker& c) {
  const Case& spec = c.spec();
  for (int i = 0; i < spec.sources_size(); ++i) {
    const auto& s = spec.sources(i);
    const P el = P()("sources", i);
    const std::string lbl = Checker::label("source", "sources", i, s.name());
    c.name(el, lbl, "source", s.name());
    c.bus(el, lbl, "bus", s.bus());
    if (s.has_v_ll_rms_v()) c.nonNegative(el, lbl, "v_ll_rms_V", s.v_ll_rms_v());
    c.positive(el, lbl, "f_Hz", s.f_hz());
    c.finite(el, lbl, "phase_deg", s.phase_deg());
    c.nonNegative(el, lbl, "r_ohm", s.r_ohm());
    c.nonNegative(el, lbl, "l_H", s.l_h());
    if (s.r_ohm() == 0 && s.l_h() == 0)
      c.add(el("r_ohm"),
            lbl + ": fields r_ohm and l_H are both 0 (an ideal source has no Norton form)");
  }
}

void condition(Checker& c) {
  const Case& spec = c.spec();
  for (int i = 0; i < spec.sources_size(); ++i) {
    const auto& s = spec.sources(i);
    if (!(s.r_ohm() >= 0) || !(s.l_h() >= 0)) continue;
    const double v = std::max(c.busPeak(s.bus()), std::sqrt(2.0 / 3.0) * s.v_ll_rms_v());
    c.resolvable(P()("sources", i)("r_ohm"), Checker::label("source", "sources", i, s.name()),
                 "its impedance r_ohm + 2 l_H / dt_s", c.rlImpedance(s.r_ohm(), s.l_h()), v,
                 "raise r_ohm or l_H");
  }
}

void build(Model& m) {
  for (const auto& s : m.spec.sources())
    m.sources[s.name()] = m.net->addSource(s.name(), s.bus(), toSourceParams(s));
}

std::string check(const Case&, const ProbeSpec& p) {
  return p.quantity == "i" ? "" : "a source has quantity 'i' only";
}

void resolve(const Model& m, const ProbeSpec& p, ChannelSink& out) {
  const net::ThreePhaseSource* s = m.sources.at(p.element);
  out.phases(p, "A", [&](int k) { return s->currentPtr(k); });
}

// The bus's voltage, the case's nominal frequency, network/network.h's resistance.
void fill(Case& c, const CaseDefaults& d) {
  const net::SourceParams source_defaults;
  for (auto& src : *c.mutable_sources()) {
    if (!src.has_v_ll_rms_v() && d.busVoltage(src.bus()) > 0)
      src.set_v_ll_rms_v(d.busVoltage(src.bus()));
    if (!src.has_f_hz()) src.set_f_hz(c.f_nominal_hz());
    if (!src.has_r_ohm()) src.set_r_ohm(source_defaults.r_ohm);
  }
}

void connect(const Case& c, Topology& t) {
  for (const auto& s : c.sources()) t.ground(s.bus());
}

}  // namespace

// Its phase currents (as its probe records them) at its bus.
BranchCurrents sourceCurrents(const Model& m, const std::string& name) {
  BranchCurrents c;
  c.kind = "source";
  c.name = name;
  const net::ThreePhaseSource* s = m.sources.at(name);
  for (int k = 0; k < 3; ++k) c.i[k] = s->currentPtr(k);
  for (const auto& x : m.spec.sources())
    if (x.name() == name) c.from = x.bus();
  return c;
}

const ElementKind kSourceKind{"sources", "source", fill, validate, connect, condition, build};
const ProbeKind kSourceProbe{"source", "sources", "source", check, resolve};

}  // namespace mg::cases
