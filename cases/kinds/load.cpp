// Loads: constant impedances from P and Q at a voltage, on all three phases or chosen ones, star
// (grounded, through a neutral resistance, or floating) or delta, series or parallel R-L(-C)
// (network/network.h addLoad). A load switched by an event, or whose current is probed, gets a
// breaker in front.
#include <array>
#include <cmath>
#include <set>
#include <utility>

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
  if (l.has_phases()) p.phases = l.phases();
  p.per_leg = l.phase_p_w_size() > 0 || l.phase_q_var_size() > 0;
  for (int j = 0; j < 3; ++j) {
    if (j < l.phase_p_w_size()) p.leg_p_W[j] = l.phase_p_w(j);
    if (j < l.phase_q_var_size()) p.leg_q_var[j] = l.phase_q_var(j);
  }
  if (l.has_zip()) {
    p.has_zip = true;
    p.zip = {l.zip().z(), l.zip().i(), l.zip().p(),
             l.zip().has_v_min_pu() ? l.zip().v_min_pu() : net::ZipParams{}.v_min_pu};
  }
  return p;
}

// The number of its legs, 0 if its phases do not fit its connection.
int legCount(const Load& l) {
  std::array<int, 3> phase{};
  return net::legPhases(l.has_phases() ? l.phases() : "abc", l.connection() == Load::DELTA, phase);
}

// Its per-leg powers: each list one value per leg, in place of p_W and q_var.
void validatePerLeg(Checker& c, const P& el, const std::string& lbl, const Load& l, int legs) {
  if (l.p_w() != 0 || l.q_var() != 0)
    c.add(el(l.p_w() != 0 ? "p_W" : "q_var"),
          lbl + ": give either p_W and q_var or phase_p_W and phase_q_var, not both");
  for (const auto& [name, size] : {std::pair<const char*, int>{"phase_p_W", l.phase_p_w_size()},
                                   {"phase_q_var", l.phase_q_var_size()}})
    if (size > 0 && legs > 0 && size != legs)
      c.add(el(name, 0), lbl + ": field " + name + " has " + std::to_string(size) +
                             " values, one per leg is " + std::to_string(legs));
  for (int j = 0; j < l.phase_p_w_size(); ++j)
    if (!(l.phase_p_w(j) >= 0) || !std::isfinite(l.phase_p_w(j)))
      c.add(el("phase_p_W", j), lbl + ": field phase_p_W[" + std::to_string(j) +
                                    "] must be >= 0 (got " + num(l.phase_p_w(j)) + ")");
  for (int j = 0; j < l.phase_q_var_size(); ++j)
    if (!std::isfinite(l.phase_q_var(j)))
      c.add(el("phase_q_var", j), lbl + ": field phase_q_var[" + std::to_string(j) +
                                      "] must be finite (got " + num(l.phase_q_var(j)) + ")");
  for (int j = 0; j < legs; ++j) {
    const double pj = j < l.phase_p_w_size() ? l.phase_p_w(j) : 0.0;
    const double qj = j < l.phase_q_var_size() ? l.phase_q_var(j) : 0.0;
    if (pj == 0 && qj == 0 && (j < l.phase_p_w_size() || j < l.phase_q_var_size()))
      c.add(el(j < l.phase_p_w_size() ? "phase_p_W" : "phase_q_var", j),
            lbl + ": leg " + std::to_string(j) + " draws no power (P and Q both 0)");
  }
}

void validateZip(Checker& c, const P& el, const std::string& lbl, const Load::Zip& z) {
  const P zp = el("zip");
  const std::string zl = lbl + ": zip";
  c.nonNegative(zp, zl, "z", z.z());
  c.nonNegative(zp, zl, "i", z.i());
  c.nonNegative(zp, zl, "p", z.p());
  const double sum = z.z() + z.i() + z.p();
  if (!(std::abs(sum - 1.0) <= 1e-9))
    c.add(zp, zl + ": shares z + i + p must sum to 1 (got " + Checker::approx(sum) + ")");
  if (z.has_v_min_pu() && !(z.v_min_pu() > 0 && z.v_min_pu() <= 1))
    c.add(zp("v_min_pu"),
          zl + ": field v_min_pu must be in (0, 1] (got " + num(z.v_min_pu()) + ")");
}

void validate(Checker& c) {
  const Case& s = c.spec();
  for (int i = 0; i < s.loads_size(); ++i) {
    const auto& l = s.loads(i);
    const P el = P()("loads", i);
    const std::string lbl = Checker::label("load", "loads", i, l.name());
    c.name(el, lbl, "load", l.name());
    c.bus(el, lbl, "bus", l.bus());
    const int legs = legCount(l);
    if (legs == 0)
      c.add(el("phases"), lbl + ": field phases '" + printable(l.phases()) + "' does not fit " +
                              (l.connection() == Load::DELTA
                                   ? "a DELTA load (ab, bc, ca or abc)"
                                   : "a star load (a, b, c in this order: a, bc, abc, ...)"));
    if (legs == 1 && l.connection() == Load::STAR_FLOATING)
      c.add(el("phases"),
            lbl + ": a STAR_FLOATING load needs at least two phases (got '" + l.phases() + "')");
    if (l.phase_p_w_size() > 0 || l.phase_q_var_size() > 0) {
      validatePerLeg(c, el, lbl, l, legs);
    } else {
      c.nonNegative(el, lbl, "p_W", l.p_w());
      c.finite(el, lbl, "q_var", l.q_var());
      if (l.p_w() == 0 && l.q_var() == 0)
        c.add(el, lbl + ": fields p_W and q_var are both 0 (a load must draw power)");
    }
    if (l.has_v_ll_rms_v()) c.positive(el, lbl, "v_ll_rms_V", l.v_ll_rms_v());
    c.nonNegative(el, lbl, "neutral_r_ohm", l.neutral_r_ohm());
    if (l.neutral_r_ohm() != 0 && l.connection() != Load::STAR_GROUNDED)
      c.add(el("neutral_r_ohm"),
            lbl + ": field neutral_r_ohm applies to a STAR_GROUNDED load only");
    if (l.has_zip()) validateZip(c, el, lbl, l.zip());
  }
}

// Its legs' impedances as the network builds them (network.h loadLeg).
void condition(Checker& c) {
  const Case& s = c.spec();
  for (int i = 0; i < s.loads_size(); ++i) {
    const auto& l = s.loads(i);
    const P el = P()("loads", i);
    const std::string lbl = Checker::label("load", "loads", i, l.name());
    const bool per_leg = l.phase_p_w_size() > 0 || l.phase_q_var_size() > 0;
    if (!(l.v_ll_rms_v() > 0) || legCount(l) == 0) continue;
    if (per_leg ? (l.phase_p_w_size() > legCount(l) || l.phase_q_var_size() > legCount(l))
                : (!(l.p_w() >= 0) || (l.p_w() == 0 && l.q_var() == 0)))
      continue;
    const net::LoadParams p = toLoadParams(l, s.f_nominal_hz());  // as build() makes it
    const net::LoadLegs legs = net::loadLegs(p);
    const double v = std::max(c.busPeak(l.bus()), std::sqrt(2.0 / 3.0) * l.v_ll_rms_v());
    const std::string fix = per_leg ? "lower phase_p_W and phase_q_var or raise v_ll_rms_V"
                                    : "lower p_W and q_var or raise v_ll_rms_V";
    // A load's legs split equally are alike: one check for all.
    for (int j = 0; j < (per_leg ? legs.count : std::min(legs.count, 1)); ++j) {
      const net::LoadLeg& leg = legs.leg[j];
      if (per_leg && (!(legs.p_W[j] >= 0) || (legs.p_W[j] == 0 && legs.q_var[j] == 0))) continue;
      const P pf = per_leg ? el("phase_p_W", j) : el("p_W");
      const P qf = per_leg ? el("phase_q_var", j) : el("q_var");
      const std::string per = per_leg ? " of leg " + std::to_string(j) : " per phase";
      const std::string at = per_leg ? " (from phase_p_W" : " (from p_W";
      const std::string both =
          per_leg ? " (from phase_p_W and phase_q_var" : " (from p_W and q_var";
      if (p.arrangement == net::LoadArrangement::kParallel) {
        if (leg.r_ohm > 0)
          c.resolvable(pf, lbl, "its resistance" + per + at + " at v_ll_rms_V)", leg.r_ohm, v, fix);
        if (leg.l_H > 0)
          c.resolvable(qf, lbl,
                       "the impedance of its inductance" + per +
                           (per_leg ? " (from phase_q_var" : " (from q_var") + " at v_ll_rms_V)",
                       c.rlImpedance(0.0, leg.l_H), v, fix);
      } else if (leg.c_F == 0) {
        c.resolvable(pf, lbl, "its series R-L impedance" + per + both + " at v_ll_rms_V)",
                     c.rlImpedance(leg.r_ohm, leg.l_H), v, fix);
      } else {
        c.resolvable(pf, lbl, "its resistance" + per + both + " at v_ll_rms_V)", leg.r_ohm, v, fix);
      }
      if (leg.c_F > 0)
        c.resolvable(qf, lbl,
                     "the impedance of its capacitance" + per +
                         (per_leg ? " (from phase_q_var" : " (from q_var") + " at v_ll_rms_V)",
                     c.capacitorImpedance(leg.c_F), v, fix);
    }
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

}  // namespace

// Its breaker's poles' currents into the load, at its bus (window metrics: per-phase P and Q).
BranchCurrents loadCurrents(const Model& m, const std::string& name) {
  BranchCurrents c;
  c.kind = "load";
  c.name = name;
  const net::SwitchGroup* g = m.load_switches.at(name);
  for (int k = 0; k < 3; ++k) c.i[k] = g->poles[k]->currentPtr();
  for (const auto& l : m.spec.loads())
    if (l.name() == name) c.from = l.bus();
  return c;
}

namespace {

// The bus's voltage; connected at the start; a ZIP law's threshold 0.7 pu.
void fill(Case& c, const CaseDefaults& d) {
  for (auto& l : *c.mutable_loads()) {
    if (!l.has_v_ll_rms_v() && d.busVoltage(l.bus()) > 0) l.set_v_ll_rms_v(d.busVoltage(l.bus()));
    if (!l.has_connected()) l.set_connected(true);
    if (l.has_zip() && !l.zip().has_v_min_pu()) l.mutable_zip()->set_v_min_pu(0.7);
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
