// Breakers: three single-pole switches between two buses, each with its closed and open
// resistance, opening at the current's zero crossing if asked (network/network.h addBreaker).
#include "cases/checker.h"
#include "cases/kinds.h"
#include "cases/model.h"

namespace mg::cases {

namespace {

net::SwitchParams toSwitchParams(const Breaker& b) {
  net::SwitchParams p;
  p.closed = b.closed();
  p.r_closed_ohm = b.r_closed_ohm();
  p.r_open_ohm = b.r_open_ohm();
  p.interrupt_at_zero = b.interrupt_at_zero();
  return p;
}

void validate(Checker& c) {
  const Case& s = c.spec();
  for (int i = 0; i < s.breakers_size(); ++i) {
    const auto& b = s.breakers(i);
    const P el = P()("breakers", i);
    const std::string lbl = Checker::label("breaker", "breakers", i, b.name());
    c.name(el, lbl, "breaker", b.name());
    c.bus(el, lbl, "from", b.from());
    c.bus(el, lbl, "to", b.to());
    if (!b.from().empty() && b.from() == b.to())
      c.add(el("to"), lbl + ": fields from and to are the same bus '" + b.to() + "'");
    c.positive(el, lbl, "r_closed_ohm", b.r_closed_ohm());
    if (b.r_closed_ohm() > 0 && !(b.r_open_ohm() > b.r_closed_ohm()))
      c.add(el("r_open_ohm"), lbl + ": field r_open_ohm must be > r_closed_ohm = " +
                                  num(b.r_closed_ohm()) + " (got " + num(b.r_open_ohm()) + ")");
  }
}

void condition(Checker& c) {
  const Case& s = c.spec();
  for (int i = 0; i < s.breakers_size(); ++i) {
    const auto& b = s.breakers(i);
    c.resolvable(P()("breakers", i)("r_closed_ohm"),
                 Checker::label("breaker", "breakers", i, b.name()), "field r_closed_ohm",
                 b.r_closed_ohm(), std::max(c.busPeak(b.from()), c.busPeak(b.to())),
                 "raise r_closed_ohm");
  }
}

void build(Model& m) {
  for (const auto& b : m.spec.breakers())
    m.breakers[b.name()] = m.net->addBreaker(b.name(), b.from(), b.to(), toSwitchParams(b));
}

std::string check(const Case&, const ProbeSpec& p) {
  return p.quantity == "i" ? "" : "a breaker has quantity 'i' only";
}

void resolve(const Model& m, const ProbeSpec& p, ChannelSink& out) {
  const net::SwitchGroup* g = m.breakers.at(p.element);
  out.phases(p, "A", [&](int k) { return g->poles[k]->currentPtr(); });
}

// network/network.h's switch defaults.
void fill(Case& c, const CaseDefaults&) {
  const net::SwitchParams switch_defaults;
  for (auto& b : *c.mutable_breakers()) {
    if (!b.has_r_closed_ohm()) b.set_r_closed_ohm(switch_defaults.r_closed_ohm);
    if (!b.has_r_open_ohm()) b.set_r_open_ohm(switch_defaults.r_open_ohm);
    if (!b.has_interrupt_at_zero()) b.set_interrupt_at_zero(switch_defaults.interrupt_at_zero);
  }
}

// Open or closed, a breaker joins its buses (its open resistance is finite).
void connect(const Case& c, Topology& t) {
  for (const auto& b : c.breakers()) t.join(b.from(), b.to());
}

}  // namespace

// Its poles' currents, from `from` to `to`; P and Q at `from` (a closed breaker's two ends
// differ only by its r_closed_ohm).
BranchCurrents breakerCurrents(const Model& m, const std::string& name) {
  BranchCurrents c;
  c.kind = "breaker";
  c.name = name;
  const net::SwitchGroup* g = m.breakers.at(name);
  for (int k = 0; k < 3; ++k) c.i[k] = g->poles[k]->currentPtr();
  for (const auto& x : m.spec.breakers())
    if (x.name() == name) c.from = x.from();
  return c;
}

const ElementKind kBreakerKind{"breakers", "breaker", fill, validate, connect, condition, build};
const ProbeKind kBreakerProbe{"breaker", "breakers", "breaker", check, resolve};

}  // namespace mg::cases
