// Outer loops: the droop, VSM and isochronous laws that set an inverter's reference from its P, Q
// and |u| (sync/outer_loops.h), with the case's secondary control and PCC synchroniser
// (cases/outer_loop_params.h maps their fields). Built with the bank (kinds/inverter.cpp).
// Probed as `outer:<inverter>:<signal>`.
#include <memory>

#include "cases/checker.h"
#include "cases/kinds.h"
#include "cases/model.h"
#include "cases/outer_loop_params.h"

namespace mg::cases {

namespace pb = google::protobuf;

namespace {

void validate(Checker& c) {
  for (const auto& p : validateOuterLoops(c.spec())) {
    P at = p.inverter >= 0 ? P()("inverters", p.inverter)(p.block.c_str()) : P()(p.block.c_str());
    const std::optional<P> field = p.field.empty() ? std::nullopt : at.dotted(p.field);
    c.add(field ? *field : at, p.message);
  }
}

std::string check(const Case& c, const ProbeSpec& p) {
  const auto m = std::find_if(c.inverters().begin(), c.inverters().end(),
                              [&](const Inverter& i) { return i.name() == p.element; });
  if (!hasOuterLoop(*m))
    return "inverter '" + p.element + "' has no outer loop (outer_loop.mode is NONE)";
  bool known = false;
  std::string names;
  for (int k = 0; k < static_cast<int>(sync::OuterSignal::kCount); ++k) {
    const char* n = sync::signalName(static_cast<sync::OuterSignal>(k));
    known = known || p.quantity == n;
    names += (k ? ", " : "") + std::string(n);
  }
  if (!known) return "no outer-loop signal '" + p.quantity + "' (signals: " + names + ")";
  if (p.phase >= 0) return "an outer-loop signal is one per inverter; drop the phase";
  return "";
}

void resolve(const Model& m, const ProbeSpec& p, ChannelSink& out) {
  const int unit = m.outer->unitOf(m.bank->index(p.element));
  for (int s = 0; s < static_cast<int>(sync::OuterSignal::kCount); ++s) {
    const auto sig = static_cast<sync::OuterSignal>(s);
    if (p.quantity != sync::signalName(sig)) continue;
    const std::string unit_name = sync::signalUnit(sig);
    out.push({p.element + "_outer_" + p.quantity + "_" + unit_name, m.outer->signal(unit, sig),
              p.element, "outer_" + p.quantity, "", unit_name, p.element + "_outer_" + p.quantity});
  }
}

// cases/outer_loop_params.h: the mode's defaults, the secondary control's and the PCC's.
void fill(Case& c, const CaseDefaults&) { fillOuterLoopDefaults(c); }

}  // namespace

// The outer loops go into the network before the bank (sync/outer_loops.h ordering rule).
void Model::buildOuterLoops(std::unique_ptr<inv::InverterBank>& bank_owner) {
  if (!hasOuterLoops(spec)) return;
  outer_target = std::make_unique<sync::InverterBankTarget>(*bank_owner);
  auto loops = std::make_unique<sync::OuterLoops>("outer_loops", *outer_target, dt,
                                                  toOuterLoopsParams(spec));
  for (int i = 0; i < spec.inverters_size(); ++i)
    if (hasOuterLoop(spec.inverters(i)))
      loops->add(toOuterLoopParams(spec.inverters(i), i, spec.f_nominal_hz()));
  if (spec.has_pcc()) {
    const auto& p = spec.pcc();
    const Breaker* b = nullptr;
    for (const auto& k : spec.breakers())
      if (k.name() == p.breaker()) b = &k;
    MG_ASSERT(b != nullptr);  // validated
    sync::PccParams pp;
    pp.grid_nodes = net->bus(p.grid_bus()).nodes;
    pp.local_nodes = net->bus(b->from() == p.grid_bus() ? b->to() : b->from()).nodes;
    pp.pll = toPllParams(p.pll(), spec.f_nominal_hz());
    pp.sync = toSynchroniserParams(p.synchroniser());
    pp.matching = p.matching();
    pp.auto_close = p.auto_close();
    loops->setPcc(pp, breakers.at(p.breaker()));
  }
  outer = net->add(std::move(loops));
}

// A field of each inverter, not a list of its own (list null: its names are the inverters').
const ElementKind kOuterLoopKind{nullptr, "outer loop", fill, validate, nullptr, nullptr, nullptr};
const ProbeKind kOuterProbe{"outer", "inverters", "inverter", check, resolve};

}  // namespace mg::cases
