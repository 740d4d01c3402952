// Faults: switched resistances from a bus's phases to each other and to ground (SLG, LL, LLG,
// three-phase with or without ground; network/network.h addFault), applied and cleared by events.
#include <algorithm>
#include <set>

#include "cases/checker.h"
#include "cases/kinds.h"
#include "cases/model.h"

namespace mg::cases {

namespace {

net::FaultParams toFaultParams(const Fault& f) {
  net::FaultParams p;
  using K = net::FaultParams::Kind;
  switch (f.kind()) {
    case Fault::LL:
      p.kind = K::kLl;
      break;
    case Fault::LLG:
      p.kind = K::kLlg;
      break;
    case Fault::THREE_PHASE:
      p.kind = K::kThreePhase;
      break;
    case Fault::THREE_PHASE_GROUND:
      p.kind = K::kThreePhaseGround;
      break;
    default:
      p.kind = K::kSlg;
      break;
  }
  p.phases = f.phases();
  p.r_fault_ohm = f.r_fault_ohm();
  p.interrupt_at_zero = f.interrupt_at_zero();
  return p;
}

void validate(Checker& c) {
  const Case& s = c.spec();
  for (int i = 0; i < s.faults_size(); ++i) {
    const auto& f = s.faults(i);
    const P el = P()("faults", i);
    const std::string lbl = Checker::label("fault", "faults", i, f.name());
    c.name(el, lbl, "fault", f.name());
    c.bus(el, lbl, "bus", f.bus());
    c.positive(el, lbl, "r_fault_ohm", f.r_fault_ohm());
    const std::size_t want = f.kind() == Fault::SLG                              ? 1
                             : (f.kind() == Fault::LL || f.kind() == Fault::LLG) ? 2
                                                                                 : 3;
    std::set<char> ph(f.phases().begin(), f.phases().end());
    const bool letters = std::all_of(f.phases().begin(), f.phases().end(),
                                     [](char ch) { return ch >= 'a' && ch <= 'c'; });
    if (f.phases().size() != want || ph.size() != want || !letters)
      c.add(el("phases"), lbl + ": field phases '" + f.phases() + "' does not fit kind " +
                              Fault::Kind_Name(f.kind()) + " (needs " + std::to_string(want) +
                              " distinct phases of a, b, c)");
  }
}

void condition(Checker& c) {
  const Case& s = c.spec();
  for (int i = 0; i < s.faults_size(); ++i) {
    const auto& f = s.faults(i);
    c.resolvable(P()("faults", i)("r_fault_ohm"), Checker::label("fault", "faults", i, f.name()),
                 "field r_fault_ohm", f.r_fault_ohm(), c.busPeak(f.bus()), "raise r_fault_ohm");
  }
}

void build(Model& m) {
  for (const auto& f : m.spec.faults())
    m.faults[f.name()] = m.net->addFault(f.name(), f.bus(), toFaultParams(f));
}

std::string check(const Case&, const ProbeSpec& p) {
  if (p.quantity != "i") return "a fault has quantity 'i' only";
  if (p.phase >= 0) return "a fault probe records all its poles; drop the phase";
  return "";
}

// One channel per pole, named by its phases ("a", "ab", "g").
void resolve(const Model& m, const ProbeSpec& p, ChannelSink& out) {
  for (const net::Switch* pole : m.faults.at(p.element)->poles) {
    const std::string& n = pole->name();
    const std::string label = n.substr(n.rfind('.') + 1);
    out.push({p.element + "_i_" + label + "_A", pole->currentPtr(), p.element, "i", label, "A",
              p.element + "_i"});
  }
}

const char* defaultPhases(Fault::Kind kind) {
  switch (kind) {
    case Fault::SLG:
      return "a";
    case Fault::LL:
    case Fault::LLG:
      return "ab";
    default:
      return "abc";
  }
}

// Phases from the kind ("a", "ab", "abc"), network/network.h's resistance and interruption.
void fill(Case& c, const CaseDefaults&) {
  const net::FaultParams fault_defaults;
  for (auto& f : *c.mutable_faults()) {
    if (!f.has_phases()) f.set_phases(defaultPhases(f.kind()));
    if (!f.has_r_fault_ohm()) f.set_r_fault_ohm(fault_defaults.r_fault_ohm);
    if (!f.has_interrupt_at_zero()) f.set_interrupt_at_zero(fault_defaults.interrupt_at_zero);
  }
}

// Until it is applied a fault only touches its bus.
void connect(const Case& c, Topology& t) {
  for (const auto& f : c.faults()) t.touch(f.bus());
}

}  // namespace

// The current of each phase into the fault, from its poles (network.h addFault): a pole to
// ground or to the star point carries its phase's current; an LL fault's one pole carries the
// first phase's current and minus the second's; a phase not in the fault carries none.
BranchCurrents faultCurrents(const Model& m, const std::string& name) {
  BranchCurrents c;
  c.kind = "fault";
  c.name = name;
  const net::SwitchGroup* g = m.faults.at(name);
  for (const auto& f : m.spec.faults()) {
    if (f.name() != name) continue;
    c.from = f.bus();
    const std::string& ph = f.phases();
    auto phase = [](char x) { return x - 'a'; };
    if (f.kind() == Fault::LL) {
      c.i[phase(ph[0])] = g->poles[0]->currentPtr();
      c.i[phase(ph[1])] = g->poles[0]->currentPtr();
      c.sign[phase(ph[1])] = -1.0;
    } else {
      for (std::size_t k = 0; k < ph.size(); ++k) c.i[phase(ph[k])] = g->poles[k]->currentPtr();
    }
  }
  return c;
}

const ElementKind kFaultKind{"faults", "fault", fill, validate, connect, condition, build};
const ProbeKind kFaultProbe{"fault", "faults", "fault", check, resolve};

}  // namespace mg::cases
