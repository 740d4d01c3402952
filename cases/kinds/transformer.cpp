// Transformers: three-phase two-winding transformers from their nameplate, vector groups Dyn11,
// YNyn0, Yyn0 and Dd0 (network/transformer.h, network/network.h addTransformer).
#include <cmath>
#include <string>

#include "cases/checker.h"
#include "cases/kinds.h"
#include "cases/model.h"
#include "core/error.h"

namespace mg::cases {

namespace {

// A rated winding voltage further than this from its bus's nominal voltage (as a ratio either
// way) is refused: the bus's nominal voltage is the base of its metrics, its divergence guard and
// its loads' and sources' defaults, so a transformer rated far from it is a wrong bus or swapped
// `from` and `to` (a tapped or 420 V secondary is a few percent off).
constexpr double kMaxRatedToBusRatio = 1.2;
// tap_pu's open range: an off-load tap changer spans a few percent, +/- 50 % is a typo.
constexpr double kTapMin = 0.5, kTapMax = 1.5;

net::VectorGroup toVectorGroup(Transformer::VectorGroup g) {
  switch (g) {
    case Transformer::YNYN0:
      return net::VectorGroup::kYnyn0;
    case Transformer::YYN0:
      return net::VectorGroup::kYyn0;
    case Transformer::DD0:
      return net::VectorGroup::kDd0;
    default:
      return net::VectorGroup::kDyn11;
  }
}

net::TransformerParams toTransformerParams(const Transformer& t, double f_nominal_Hz) {
  net::TransformerParams p;
  p.s_rated_VA = t.s_rated_va();
  p.v1_ll_rms_V = t.v1_ll_rms_v();
  p.v2_ll_rms_V = t.v2_ll_rms_v();
  p.uk_pct = t.uk_pct();
  p.pcu_W = t.pcu_w();
  p.i0_pct = t.i0_pct();
  p.p0_W = t.p0_w();
  p.tap_pu = t.tap_pu();
  p.f_Hz = f_nominal_Hz;
  p.group = toVectorGroup(t.vector_group());
  return p;
}

// The rated voltage `v` of a winding against its bus's nominal voltage.
void ratedAgainstBus(Checker& c, const P& el, const std::string& lbl, const char* field, double v,
                     const std::string& bus_field, const std::string& bus) {
  const Case& s = c.spec();
  for (const auto& b : s.buses()) {
    if (b.name() != bus || !(b.v_ll_rms_v() > 0) || !(v > 0)) continue;
    const double ratio = v / b.v_ll_rms_v();
    if (ratio > kMaxRatedToBusRatio || ratio < 1.0 / kMaxRatedToBusRatio)
      c.add(el(field), lbl + ": field " + field + " = " + num(v) + " V is " +
                           Checker::approx(ratio) + " times the nominal voltage of its bus '" +
                           bus + "' (field " + bus_field + ", v_ll_rms_V = " + num(b.v_ll_rms_v()) +
                           " V), more than a factor " + num(kMaxRatedToBusRatio) +
                           " either way (are from and to swapped, or is it the wrong bus?)");
  }
}

void validate(Checker& c) {
  const Case& s = c.spec();
  for (int i = 0; i < s.transformers_size(); ++i) {
    const auto& t = s.transformers(i);
    const P el = P()("transformers", i);
    const std::string lbl = Checker::label("transformer", "transformers", i, t.name());
    c.name(el, lbl, "transformer", t.name());
    c.bus(el, lbl, "from", t.from());
    c.bus(el, lbl, "to", t.to());
    if (!t.from().empty() && t.from() == t.to())
      c.add(el("to"), lbl + ": fields from and to are the same bus '" + t.to() + "'");
    c.positive(el, lbl, "s_rated_VA", t.s_rated_va());
    // Unset after fill(): its bus is unknown or has no voltage, reported there.
    if (t.has_v1_ll_rms_v()) c.positive(el, lbl, "v1_ll_rms_V", t.v1_ll_rms_v());
    if (t.has_v2_ll_rms_v()) c.positive(el, lbl, "v2_ll_rms_V", t.v2_ll_rms_v());
    ratedAgainstBus(c, el, lbl, "v1_ll_rms_V", t.v1_ll_rms_v(), "from", t.from());
    ratedAgainstBus(c, el, lbl, "v2_ll_rms_V", t.v2_ll_rms_v(), "to", t.to());
    if (!(t.uk_pct() > 0 && t.uk_pct() < 100))
      c.add(el("uk_pct"), lbl + ": field uk_pct must be in (0, 100) (got " + num(t.uk_pct()) + ")");
    c.nonNegative(el, lbl, "pcu_W", t.pcu_w());
    // r = pcu/S below z = uk/100: the series reactance sqrt(z^2 - r^2) is then > 0.
    if (t.pcu_w() >= 0 && t.s_rated_va() > 0 && t.uk_pct() > 0 &&
        !(t.pcu_w() < t.uk_pct() / 100.0 * t.s_rated_va()))
      c.add(el("pcu_W"),
            lbl + ": field pcu_W = " + num(t.pcu_w()) +
                " W must be < uk_pct/100 s_rated_VA = " + num(t.uk_pct() / 100.0 * t.s_rated_va()) +
                " W (the copper losses at rated current are part of the "
                "short-circuit apparent power)");
    c.nonNegative(el, lbl, "i0_pct", t.i0_pct());
    c.nonNegative(el, lbl, "p0_W", t.p0_w());
    // g0 = p0/S at most y0 = i0/100: the magnetising susceptance sqrt(y0^2 - g0^2) is real.
    if (t.p0_w() >= 0 && t.i0_pct() >= 0 && t.s_rated_va() > 0 &&
        !(t.p0_w() <= t.i0_pct() / 100.0 * t.s_rated_va()))
      c.add(el("p0_W"), lbl + ": field p0_W = " + num(t.p0_w()) +
                            " W must be <= i0_pct/100 s_rated_VA = " +
                            num(t.i0_pct() / 100.0 * t.s_rated_va()) +
                            " W (the no-load losses are part of the no-load apparent power)");
    if (!(t.tap_pu() > kTapMin && t.tap_pu() < kTapMax))
      c.add(el("tap_pu"), lbl + ": field tap_pu must be in (" + num(kTapMin) + ", " + num(kTapMax) +
                              ") (got " + num(t.tap_pu()) + ")");
  }
}

// Its series impedance per leg at the network step, referred to winding 2 (the side where it is
// smallest against the voltage: n^2 times larger on winding 1, next to a voltage n times larger).
// The magnetising branch is orders of magnitude larger and never near the bound.
void condition(Checker& c) {
  const Case& s = c.spec();
  for (int i = 0; i < s.transformers_size(); ++i) {
    const auto& t = s.transformers(i);
    const P el = P()("transformers", i);
    const std::string lbl = Checker::label("transformer", "transformers", i, t.name());
    net::TransformerLeg leg;
    try {
      leg = net::transformerLeg(t.name(), toTransformerParams(t, s.f_nominal_hz()));
    } catch (const InputError&) {
      continue;  // reported by validate()
    }
    const bool delta2 = t.vector_group() == Transformer::DD0;
    const double v_winding = std::sqrt(2.0) * t.v2_ll_rms_v() / (delta2 ? 1.0 : std::sqrt(3.0));
    c.resolvable(el("uk_pct"), lbl,
                 "its series impedance per leg referred to winding 2 (R_s + 2 L_s / dt_s, from "
                 "uk_pct, pcu_W, s_rated_VA and v2_ll_rms_V)",
                 c.rlImpedance(leg.r_s_ohm, leg.l_s_H), std::max(c.busPeak(t.to()), v_winding),
                 "raise uk_pct or lower s_rated_VA");
  }
}

void build(Model& m) {
  for (const auto& t : m.spec.transformers()) {
    m.transformers[t.name()] = m.net->addTransformer(t.name(), t.from(), t.to(),
                                                     toTransformerParams(t, m.spec.f_nominal_hz()));
    m.transformer_taps[t.name()] = t.tap_pu();
  }
}

std::string check(const Case&, const ProbeSpec& p) {
  if (p.quantity == "tap")
    return p.phase >= 0 ? "a transformer's tap is one per transformer; drop the phase" : "";
  return p.quantity == "i1" || p.quantity == "i2"
             ? ""
             : "a transformer has quantity 'i1' (winding-1 line currents), 'i2' (winding-2 line "
               "currents) or 'tap' only";
}

// i1: the line currents drawn from bus `from`; i2: those delivered into bus `to`
// (Transformer::lineCurrent1Ptr, a delta winding's being the difference of two legs).
void resolve(const Model& m, const ProbeSpec& p, ChannelSink& out) {
  if (p.quantity == "tap") {
    out.push({p.element + "_tap_pu", &m.transformer_taps.at(p.element), p.element, "tap", "", "pu",
              p.element + "_tap"});
    return;
  }
  const net::Transformer* t = m.transformers.at(p.element);
  const bool side1 = p.quantity == "i1";
  out.phases(p, "A", [&](int k) { return side1 ? t->lineCurrent1Ptr(k) : t->lineCurrent2Ptr(k); });
}

// The buses' voltages; tap 1.
void fill(Case& c, const CaseDefaults& d) {
  for (auto& t : *c.mutable_transformers()) {
    if (!t.has_v1_ll_rms_v() && d.busVoltage(t.from()) > 0)
      t.set_v1_ll_rms_v(d.busVoltage(t.from()));
    if (!t.has_v2_ll_rms_v() && d.busVoltage(t.to()) > 0) t.set_v2_ll_rms_v(d.busVoltage(t.to()));
    if (!t.has_tap_pu()) t.set_tap_pu(1.0);
  }
}

// A YN or yn winding grounds its bus (its earthed star point is a path to ground for the bus's
// phases, through the winding). Nothing else crosses: a D or floating Y winding sees only the
// differences of its bus's phase voltages, so the common mode of that side is the network's own
// to fix (Dd0: both sides; Dyn11, Yyn0: winding 1). The transformer therefore touches both buses
// but does not join them into one island: joined, a Dyn11's winding-1 network would pass this
// check through the yn winding and then be a singular matrix.
void connect(const Case& c, Topology& t) {
  for (const auto& x : c.transformers()) {
    if (x.vector_group() == Transformer::YNYN0)
      t.ground(x.from());
    else
      t.touch(x.from());
    if (x.vector_group() == Transformer::DD0)
      t.touch(x.to());
    else
      t.ground(x.to());
  }
}

}  // namespace

// Its line currents: winding 1's drawn from bus `from` (i), winding 2's delivered into bus `to`
// (i_to): summary.json's branch of kind "transformer" (p_from_W - p_to_W its losses).
BranchCurrents transformerCurrents(const Model& m, const std::string& name) {
  BranchCurrents c;
  c.kind = "transformer";
  c.name = name;
  const net::Transformer* t = m.transformers.at(name);
  for (int k = 0; k < 3; ++k) {
    c.i[k] = t->lineCurrent1Ptr(k);
    c.i_to[k] = t->lineCurrent2Ptr(k);
  }
  for (const auto& x : m.spec.transformers())
    if (x.name() == name) {
      c.from = x.from();
      c.to = x.to();
    }
  return c;
}

const ElementKind kTransformerKind{"transformers", "transformer", fill, validate,
                                   connect,        condition,     build};
const ProbeKind kTransformerProbe{"xfmr", "transformers", "transformer", check, resolve};

}  // namespace mg::cases
