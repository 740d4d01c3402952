// Loads: balanced three-phase constant impedances from P and Q at a voltage, star (grounded,
// through a neutral resistance, or floating) or delta, series or parallel R-L(-C)
// (network/network.h addLoad). A load switched by an event, or whose current is probed, gets a
// breaker in front.
#include <cmath>
#include <set>

#include "cases/checker.h"
#include "cases/kinds.h"
#include "cases/model.h"

namespace mg::cases {

namespace {

net::LoadParams toLoadParams(const Load& l, double f_nominal_Hz) {
  net::LoadParams p;
  p.p_W = l.p_w();
  p.q_var = l.q_var();
  p.v_ll_rms_V = l.v_ll_rms_v();
  p.f_Hz = f_nominal_Hz;
  p.connection = l.connection() == Load::DELTA           ? net::LoadConnection::kDelta
                 : l.connection() == Load::STAR_FLOATING ? net::LoadConnection::kStarFloating
                                                         : net::LoadConnection::kStarGrounded;
  p.arrangement = l.arrangement() == Load::SERIES ? net::LoadArrangement::kSeries
                                                  : net::LoadArrangement::kParallel;
  p.neutral_r_ohm = l.neutral_r_ohm();
  return p;
}

void validate(Checker& c) {
  const Case& s = c.spec();
  for (int i = 0; i < s.loads_size(); ++i) {
    const auto& l = s.loads(i);
    const P el = P()("loads", i);
    const std::string lbl = Checker::label("load", "loads", i, l.name());
    c.name(el, lbl, "load", l.name());
    c.bus(el, lbl, "bus", l.bus());
    c.nonNegative(el, lbl, "p_W", l.p_w());
    c.finite(el, lbl, "q_var", l.q_var());
    if (l.p_w() == 0 && l.q_var() == 0)
      c.add(el, lbl + ": fields p_W and q_var are both 0 (a load must draw power)");
    if (l.has_v_ll_rms_v()) c.positive(el, lbl, "v_ll_rms_V", l.v_ll_rms_v());
    c.nonNegative(el, lbl, "neutral_r_ohm", l.neutral_r_ohm());
    if (l.neutral_r_ohm() != 0 && l.connection() != Load::STAR_GROUNDED)
      c.add(el("neutral_r_ohm"),
            lbl + ": field neutral_r_ohm applies to a STAR_GROUNDED load only");
  }
}

// Its legs' impedances as the network builds them (network.h loadLeg).
void condition(Checker& c) {
  const Case& s = c.spec();
  for (int i = 0; i < s.loads_size(); ++i) {
    const auto& l = s.loads(i);
    const P el = P()("loads", i);
    const std::string lbl = Checker::label("load", "loads", i, l.name());
    if (!(l.p_w() >= 0) || !(l.v_ll_rms_v() > 0) || (l.p_w() == 0 && l.q_var() == 0)) continue;
    const net::LoadParams p = toLoadParams(l, s.f_nominal_hz());  // as build() makes it
    const net::LoadLeg leg = net::loadLeg(p);
    const double v = std::max(c.busPeak(l.bus()), std::sqrt(2.0 / 3.0) * l.v_ll_rms_v());
    const std::string fix = "lower p_W and q_var or raise v_ll_rms_V";
    if (p.arrangement == net::LoadArrangement::kParallel) {
      c.resolvable(el("p_W"), lbl, "its resistance per phase (from p_W at v_ll_rms_V)", leg.r_ohm,
                   v, fix);
      if (leg.l_H > 0)
        c.resolvable(el("q_var"), lbl,
                     "the impedance of its inductance per phase (from q_var at v_ll_rms_V)",
                     c.rlImpedance(0.0, leg.l_H), v, fix);
    } else if (leg.c_F == 0) {
      c.resolvable(el("p_W"), lbl,
                   "its series R-L impedance per phase (from p_W and q_var at v_ll_rms_V)",
                   c.rlImpedance(leg.r_ohm, leg.l_H), v, fix);
    } else {
      c.resolvable(el("p_W"), lbl, "its resistance per phase (from p_W and q_var at v_ll_rms_V)",
                   leg.r_ohm, v, fix);
    }
    if (leg.c_F > 0)
      c.resolvable(el("q_var"), lbl,
                   "the impedance of its capacitance per phase (from q_var at v_ll_rms_V)",
                   c.capacitorImpedance(leg.c_F), v, fix);
    if (l.neutral_r_ohm() > 0 && l.connection() == Load::STAR_GROUNDED)
      c.resolvable(el("neutral_r_ohm"), lbl, "field neutral_r_ohm", l.neutral_r_ohm(), v,
                   "raise neutral_r_ohm, or set 0 for a solidly grounded star");
  }
}

// The loads that get a breaker in front: switched by an event, or whose current is probed.
std::set<std::string> switchedLoads(const Case& spec) {
  std::set<std::string> switched;
  for (const auto& e : spec.events()) {
    if (e.has_load_on()) switched.insert(e.load_on());
    if (e.has_load_off()) switched.insert(e.load_off());
  }
  for (const auto& p : parseProbes(spec, spec.probes(), "probes", nullptr))
    if (p.kind == &kLoadProbe) switched.insert(p.element);
  if (spec.has_comtrade())
    for (const auto& p :
         parseProbes(spec, spec.comtrade().channels(), "comtrade.channels", nullptr))
      if (p.kind == &kLoadProbe) switched.insert(p.element);
  return switched;
}

void build(Model& m) {
  // A load gets a breaker in front when it is switched, starts off, or its current is probed.
  const std::set<std::string> switched = switchedLoads(m.spec);
  for (const auto& l : m.spec.loads()) {
    std::string bus = l.bus();
    if (switched.count(l.name()) || !l.connected()) {
      // Internal names hold a '.', which element names cannot, so they never collide.
      const std::string inner = l.name() + ".sw";
      m.net->addBus(inner);
      net::SwitchParams sp;
      sp.closed = l.connected();
      m.load_switches[l.name()] = m.net->addBreaker(l.name() + ".brk", bus, inner, sp);
      bus = inner;
    }
    m.net->addLoad(l.name(), bus, toLoadParams(l, m.spec.f_nominal_hz()));
  }
}

std::string check(const Case&, const ProbeSpec& p) {
  return p.quantity == "i" ? "" : "a load has quantity 'i' only";
}

// The current of its breaker's poles.
void resolve(const Model& m, const ProbeSpec& p, ChannelSink& out) {
  const net::SwitchGroup* g = m.load_switches.at(p.element);
  out.phases(p, "A", [&](int k) { return g->poles[k]->currentPtr(); });
}

// The bus's voltage; connected at the start.
void fill(Case& c, const CaseDefaults& d) {
  for (auto& l : *c.mutable_loads()) {
    if (!l.has_v_ll_rms_v() && d.busVoltage(l.bus()) > 0) l.set_v_ll_rms_v(d.busVoltage(l.bus()));
    if (!l.has_connected()) l.set_connected(true);
  }
}

// A grounded star grounds its bus; a delta or floating star does not.
void connect(const Case& c, Topology& t) {
  for (const auto& l : c.loads()) {
    if (l.connection() == Load::STAR_GROUNDED)
      t.ground(l.bus());
    else
      t.touch(l.bus());
  }
}

}  // namespace

const ElementKind kLoadKind{"loads", "load", fill, validate, connect, condition, build};
const ProbeKind kLoadProbe{"load", "loads", "load", check, resolve};

}  // namespace mg::cases
