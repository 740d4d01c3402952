// Lines and cables: three-phase pi sections with their positive- and zero-sequence data, per km
// inline or from a line type (network/network.h addLine).
#include <cmath>
#include <map>
#include <numbers>
#include <set>

#include "cases/checker.h"
#include "cases/kinds.h"
#include "cases/model.h"

namespace mg::cases {

net::LineParams toLineParams(const Line& l, const LineType* t, double f_nominal_Hz) {
  const double w = 2.0 * std::numbers::pi * f_nominal_Hz;
  auto get = [&](double (LineType::*tf)() const, double (Line::*lf)() const) {
    return (t ? (t->*tf)() : (l.*lf)()) * l.length_km();
  };
  net::LineParams p;
  p.r1_ohm = get(&LineType::r1_ohm_per_km, &Line::r1_ohm_per_km);
  p.l1_H = get(&LineType::x1_ohm_per_km, &Line::x1_ohm_per_km) / w;
  p.r0_ohm = get(&LineType::r0_ohm_per_km, &Line::r0_ohm_per_km);
  p.l0_H = get(&LineType::x0_ohm_per_km, &Line::x0_ohm_per_km) / w;
  p.c1_F = get(&LineType::c1_nf_per_km, &Line::c1_nf_per_km) * 1e-9;
  p.c0_F = get(&LineType::c0_nf_per_km, &Line::c0_nf_per_km) * 1e-9;
  return p;
}

namespace {

void validate(Checker& c) {
  const Case& s = c.spec();
  std::set<std::string> types;
  for (int i = 0; i < s.line_types_size(); ++i) {
    const auto& t = s.line_types(i);
    const P el = P()("line_types", i);
    const std::string lbl = Checker::label("line type", "line_types", i, t.name());
    if (t.name().empty())
      c.add(el, lbl + ": field name must be set");
    else if (!types.insert(t.name()).second)
      c.add(el("name"), lbl + ": field name is already used by another line type");
    c.nonNegative(el, lbl, "r1_ohm_per_km", t.r1_ohm_per_km());
    c.nonNegative(el, lbl, "x1_ohm_per_km", t.x1_ohm_per_km());
    c.nonNegative(el, lbl, "r0_ohm_per_km", t.r0_ohm_per_km());
    c.nonNegative(el, lbl, "x0_ohm_per_km", t.x0_ohm_per_km());
    c.nonNegative(el, lbl, "c1_nF_per_km", t.c1_nf_per_km());
    c.nonNegative(el, lbl, "c0_nF_per_km", t.c0_nf_per_km());
    if (t.r1_ohm_per_km() == 0 && t.x1_ohm_per_km() == 0)
      c.add(el,
            lbl + ": r1_ohm_per_km and x1_ohm_per_km are both 0 (a line needs a series impedance)");
  }
  for (int i = 0; i < s.lines_size(); ++i) {
    const auto& l = s.lines(i);
    const P el = P()("lines", i);
    const std::string lbl = Checker::label("line", "lines", i, l.name());
    c.name(el, lbl, "line", l.name());
    c.bus(el, lbl, "from", l.from());
    c.bus(el, lbl, "to", l.to());
    if (!l.from().empty() && l.from() == l.to())
      c.add(el("to"), lbl + ": fields from and to are the same bus '" + l.to() + "'");
    c.positive(el, lbl, "length_km", l.length_km());
    const bool inline_data = l.r1_ohm_per_km() != 0 || l.x1_ohm_per_km() != 0 ||
                             l.r0_ohm_per_km() != 0 || l.x0_ohm_per_km() != 0 ||
                             l.c1_nf_per_km() != 0 || l.c0_nf_per_km() != 0;
    if (!l.line_type().empty()) {
      if (!types.count(l.line_type()))
        c.add(el("line_type"), lbl + ": field line_type: no line type '" + l.line_type() +
                                   "' (line types: " + nameList(s.line_types()) + ")");
      if (inline_data)
        c.add(el("line_type"),
              lbl + ": give either line_type or the per-km data (r1_ohm_per_km, ...), not both");
    } else {
      c.nonNegative(el, lbl, "r1_ohm_per_km", l.r1_ohm_per_km());
      c.nonNegative(el, lbl, "x1_ohm_per_km", l.x1_ohm_per_km());
      c.nonNegative(el, lbl, "r0_ohm_per_km", l.r0_ohm_per_km());
      c.nonNegative(el, lbl, "x0_ohm_per_km", l.x0_ohm_per_km());
      c.nonNegative(el, lbl, "c1_nF_per_km", l.c1_nf_per_km());
      c.nonNegative(el, lbl, "c0_nF_per_km", l.c0_nf_per_km());
      if (l.r1_ohm_per_km() == 0 && l.x1_ohm_per_km() == 0)
        c.add(el,
              lbl +
                  ": r1_ohm_per_km and x1_ohm_per_km are both 0 (give the series impedance or a "
                  "line_type)");
    }
  }
}

// Its series impedances and shunt capacitances per sequence, as the network builds them
// (network.h lineSequences, PassiveBank::rlConductance and capacitorConductance).
void condition(Checker& c) {
  const Case& s = c.spec();
  std::map<std::string, const LineType*> types;
  for (const auto& t : s.line_types()) types[t.name()] = &t;
  for (int i = 0; i < s.lines_size(); ++i) {
    const auto& l = s.lines(i);
    const P el = P()("lines", i);
    const std::string lbl = Checker::label("line", "lines", i, l.name());
    const LineType* t = nullptr;
    if (!l.line_type().empty()) {
      const auto it = types.find(l.line_type());
      if (it == types.end()) continue;  // reported by validate()
      t = it->second;
    }
    const net::LineParams p = toLineParams(l, t, s.f_nominal_hz());  // as build() builds it
    if (!(p.r1_ohm >= 0 && p.l1_H >= 0 && p.r0_ohm >= 0 && p.l0_H >= 0 && p.c1_F >= 0 &&
          p.c0_F >= 0 && (p.r1_ohm > 0 || p.l1_H > 0)))
      continue;  // reported by validate()
    const net::LineSequences seq = net::lineSequences(p);
    const double v = std::max(c.busPeak(l.from()), c.busPeak(l.to()));
    const P at = t ? el("line_type") : el("r1_ohm_per_km");
    const double z1 = c.rlImpedance(seq.positive.r_ohm, seq.positive.l_H),
                 z0 = c.rlImpedance(seq.zero.r_ohm, seq.zero.l_H);
    c.resolvable(at, lbl,
                 "its positive-sequence series impedance (r1 + x1 / (pi f dt_s)) times length_km",
                 z1, v, "raise r1_ohm_per_km, x1_ohm_per_km or length_km");
    if (p.r0_ohm != 0 || p.l0_H != 0)  // else the zero sequence is the positive one
      c.resolvable(at, lbl,
                   "its zero-sequence series impedance (r0 + x0 / (pi f dt_s)) times length_km", z0,
                   v, "raise r0_ohm_per_km, x0_ohm_per_km or length_km");
    const double ratio = std::max(z0 / z1, z1 / z0);
    if (ratio > net::kMaxSequenceRatio)
      c.add(at,
            lbl + ": its zero- and positive-sequence series impedances at the network step (" +
                Checker::approx(z0) + " and " + Checker::approx(z1) + " ohm) are a factor " +
                Checker::approx(ratio) + " apart, more than " + num(net::kMaxSequenceRatio) +
                " (the phase matrices hold both sequences, so the weaker one would be lost in "
                "the rounding of the stronger; real lines and cables stay within a factor 100)");
    if (seq.positive.c_F > 0) {
      // Half of the shunt capacitance at each end.
      const P at_c = t ? el("line_type") : el("c1_nF_per_km");
      c.resolvable(at_c, lbl, "the impedance of its positive-sequence shunt capacitance",
                   c.capacitorImpedance(0.5 * seq.positive.c_F), v,
                   "lower c1_nF_per_km or length_km");
      if (p.c0_F > 0)  // else the zero sequence is the positive one
        c.resolvable(at_c, lbl, "the impedance of its zero-sequence shunt capacitance",
                     c.capacitorImpedance(0.5 * seq.zero.c_F), v,
                     "lower c0_nF_per_km or length_km");
      const double c_ratio =
          std::max(seq.zero.c_F / seq.positive.c_F, seq.positive.c_F / seq.zero.c_F);
      if (c_ratio > net::kMaxSequenceRatio)
        c.add(at_c, lbl + ": its zero- and positive-sequence shunt capacitances (" +
                        Checker::approx(seq.zero.c_F) + " and " +
                        Checker::approx(seq.positive.c_F) + " F) are a factor " +
                        Checker::approx(c_ratio) + " apart, more than " +
                        num(net::kMaxSequenceRatio) +
                        " (the weaker sequence would be lost in the rounding of the stronger; real "
                        "lines and cables stay within a factor 10)");
    }
  }
}

void build(Model& m) {
  std::map<std::string, const LineType*> types;
  for (const auto& t : m.spec.line_types()) types[t.name()] = &t;
  for (const auto& l : m.spec.lines()) {
    const LineType* t = l.line_type().empty() ? nullptr : types.at(l.line_type());
    m.lines[l.name()] =
        m.net->addLine(l.name(), l.from(), l.to(), toLineParams(l, t, m.spec.f_nominal_hz()));
  }
}

std::string check(const Case&, const ProbeSpec& p) {
  return p.quantity == "i" ? "" : "a line has quantity 'i' only";
}

void resolve(const Model& m, const ProbeSpec& p, ChannelSink& out) {
  const net::LineProbe& l = m.lines.at(p.element);
  out.phases(p, "A", [&](int k) { return l.currentPtr(k); });
}

// A line joins its buses; its shunt capacitance (if any) grounds both ends.
void connect(const Case& c, Topology& t) {
  std::map<std::string, bool> type_shunt;
  for (const auto& lt : c.line_types()) type_shunt[lt.name()] = lt.c1_nf_per_km() > 0;
  for (const auto& l : c.lines()) {
    t.join(l.from(), l.to());
    const bool shunt = l.line_type().empty() ? l.c1_nf_per_km() > 0 : type_shunt[l.line_type()];
    if (shunt) {
      t.ground(l.from());
      t.ground(l.to());
    }
  }
}

}  // namespace

// Its series current, from `from` to `to` (network/passive_bank.h LineProbe).
BranchCurrents lineCurrents(const Model& m, const std::string& name) {
  BranchCurrents c;
  c.kind = "line";
  c.name = name;
  const net::LineProbe& l = m.lines.at(name);
  for (int k = 0; k < 3; ++k) c.i[k] = l.currentPtr(k);
  for (const auto& x : m.spec.lines())
    if (x.name() == name) {
      c.from = x.from();
      c.to = x.to();
    }
  return c;
}

const ElementKind kLineKind{"lines", "line", nullptr, validate, connect, condition, build};
const ProbeKind kLineProbe{"line", "lines", "line", check, resolve};

}  // namespace mg::cases
