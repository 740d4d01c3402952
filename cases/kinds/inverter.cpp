// Inverters: the grid-forming units of the inverter bank (inverters/inverter_bank.h), each with
// its filter, inner loop, modulation and dc link; an outer loop (cases/kinds/outer_loop.cpp) may
// drive its reference. Probed as `inv:<name>:<signal>` (inverters/inverter.h signals).
#include <memory>

#include "cases/checker.h"
#include "cases/inverter_params.h"
#include "cases/kinds.h"
#include "cases/model.h"
#include "inverters/inverter.h"

namespace mg::cases {

namespace pb = google::protobuf;

namespace {

void validate(Checker& c) {
  const Case& s = c.spec();
  for (int i = 0; i < s.inverters_size(); ++i) {
    const auto& m = s.inverters(i);
    const P el = P()("inverters", i);
    const std::string lbl = Checker::label("inverter", "inverters", i, m.name());
    c.name(el, lbl, "inverter", m.name());
    c.bus(el, lbl, "bus", m.bus());
    if (m.name().empty() || m.bus().empty()) continue;  // reported above, in the case's words
    ProblemList list;
    inv::validate(toInverterParams(m), s.solver().dt_s(), list);
    for (const std::string& problem : list.items()) {
      // "inverter 'inv1': sampling.t_di_s = ... is invalid: ...": point at that field when it is
      // one of the case's.
      P at = el;
      const auto colon = problem.find("': ");
      const auto eq = problem.find(" = ", colon == std::string::npos ? 0 : colon);
      if (colon != std::string::npos && eq != std::string::npos) {
        const auto parts = split(problem.substr(colon + 3, eq - colon - 3), '.');
        const pb::Descriptor* d = Inverter::descriptor();
        P candidate = el;
        bool found = true;
        for (const auto& part : parts) {
          const auto* f = d ? d->FindFieldByName(part) : nullptr;
          if (!f) {
            found = false;
            break;
          }
          candidate = candidate(part.c_str());
          d = f->message_type();
        }
        if (found) at = candidate;
      }
      c.add(at, problem);
    }
  }
}

// The bank after the outer loops that drive it (sync/outer_loops.h ordering rule).
void build(Model& m) {
  if (m.spec.inverters_size() == 0) return;
  auto bank_owner = std::make_unique<inv::InverterBank>(*m.net, m.dt);
  for (const auto& i : m.spec.inverters()) bank_owner->add(toInverterParams(i));
  m.buildOuterLoops(bank_owner);
  m.bank = m.net->add(std::move(bank_owner));
  if (m.outer) m.outer->checkOrder(*m.net);
}

std::string signalNames() {
  std::string s;
  for (int k = 0; k < static_cast<int>(inv::Signal::kCount); ++k)
    s += (k ? ", " : "") + std::string(inv::signalName(static_cast<inv::Signal>(k)));
  return s;
}

std::string check(const Case&, const ProbeSpec& p) {
  try {
    const inv::Signal s = inv::signalFromName(p.quantity);
    if (!inv::perPhase(s) && p.phase >= 0)
      return "signal '" + p.quantity + "' is one per inverter; drop the phase";
  } catch (const InputError&) {
    return "no inverter signal '" + p.quantity + "' (signals: " + signalNames() + ")";
  }
  return "";
}

void resolve(const Model& m, const ProbeSpec& p, ChannelSink& out) {
  static const char* kPhase[3] = {"a", "b", "c"};
  const int k = m.bank->index(p.element);
  const inv::Signal s = inv::signalFromName(p.quantity);
  const std::string unit = inv::signalUnit(s);
  if (!inv::perPhase(s)) {
    out.push({inv::signalColumn(p.element, s, 0), m.bank->signal(k, s, 0), p.element, p.quantity,
              "", unit, p.element + "_" + p.quantity});
    return;
  }
  for (int ph = 0; ph < 3; ++ph) {
    if (p.phase >= 0 && p.phase != ph) continue;
    out.push({inv::signalColumn(p.element, s, ph), m.bank->signal(k, s, ph), p.element,
              p.quantity, kPhase[ph], unit, p.element + "_" + p.quantity});
  }
}

}  // namespace

const ElementKind kInverterKind{"inverters", "inverter", validate, nullptr, build};
const ProbeKind kInverterProbe{"inv", "inverters", "inverter", check, resolve};

}  // namespace mg::cases
