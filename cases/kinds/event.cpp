// Events: actions at a time, one kind per field of Event's `action` oneof (case.proto), each with
// its checks and the action it schedules on the network (network/network.h schedule). The
// table below is the only place that dispatches on the kind; a test checks it covers the oneof.
#include <cmath>
#include <functional>
#include <string>

#include <google/protobuf/text_format.h>

#include "cases/checker.h"
#include "cases/kinds.h"
#include "cases/model.h"
#include "core/error.h"

namespace mg::cases {

namespace {

// Field `field` of the event names an element of `list`.
void reference(Checker& c, const P& el, const std::string& lbl, const char* field,
               const std::string& target, const ElementKind& kind) {
  const std::vector<std::string> names = elementNames(c.spec(), kind.list);
  if (std::find(names.begin(), names.end(), target) != names.end()) return;
  std::string also;
  if (const std::string* k = c.kindOf(target)) also = " ('" + target + "' is a " + *k + ")";
  c.add(el(field), lbl + ": field " + field + ": no " + kind.noun + " '" + target + "'" + also +
                       " (" + kind.noun + "s: " + nameList(names) + ")");
}

// Field `block`.inverter of the event names an inverter.
void inverterReference(Checker& c, const P& a, const std::string& lbl, const char* block,
                       const std::string& target) {
  if (!hasName(c.spec().inverters(), target))
    c.add(a("inverter"), lbl + ": " + block + ": field inverter: no inverter '" + target +
                             "' (inverters: " + nameList(c.spec().inverters()) + ")");
}

void checkSource(Checker& c, const Event& e, const P& el, const std::string& lbl) {
  const auto& s = e.source();
  const P a = el("source");
  reference(c, el, lbl, "source", s.source(), kSourceKind);
  if (!s.has_v_ll_rms_v() && !s.has_f_hz() && !s.has_phase_deg())
    c.add(a, lbl + ": field source: set at least one of v_ll_rms_V, f_Hz, phase_deg");
  if (s.has_v_ll_rms_v()) c.nonNegative(a, lbl + ": source", "v_ll_rms_V", s.v_ll_rms_v());
  if (s.has_f_hz()) c.positive(a, lbl + ": source", "f_Hz", s.f_hz());
  if (s.has_phase_deg()) c.finite(a, lbl + ": source", "phase_deg", s.phase_deg());
}

EventAction scheduleSource(Model& m, const Event& e) {
  net::ThreePhaseSource* s = m.sources.at(e.source().source());
  return [s, c = e.source()](double t) {
    if (c.has_v_ll_rms_v()) s->setAmplitude(c.v_ll_rms_v());
    if (c.has_f_hz()) s->setFrequency(c.f_hz(), t);
    if (c.has_phase_deg()) s->setPhase(c.phase_deg() * kRadPerDeg);
  };
}

// load_on, load_off, breaker_open, ...: a switch group closed or opened.
template <const std::string& (Event::*target)() const, const ElementKind& kind>
void checkSwitch(Checker& c, const Event& e, const P& el, const std::string& lbl) {
  const auto* field = Event::descriptor()->FindFieldByNumber(e.action_case());
  reference(c, el, lbl, field->name().c_str(), (e.*target)(), kind);
}

template <const std::string& (Event::*target)() const,
          std::map<std::string, net::SwitchGroup*> Model::*groups, bool close>
EventAction scheduleSwitch(Model& m, const Event& e) {
  net::SwitchGroup* g = (m.*groups).at((e.*target)());
  return [g](double) { g->command(close); };
}

void checkDcStep(Checker& c, const Event& e, const P& el, const std::string& lbl) {
  const auto& d = e.dc_step();
  const P a = el("dc_step");
  inverterReference(c, a, lbl, "dc_step", d.inverter());
  c.positive(a, lbl + ": dc_step", "v_dc_V", d.v_dc_v());
}

EventAction scheduleDcStep(Model& m, const Event& e) {
  inv::InverterBank* b = m.bank;
  const int k = b->index(e.dc_step().inverter());
  const double v = e.dc_step().v_dc_v();
  return [b, k, v](double) { b->setDcVoltage(k, v); };
}

void checkDcRamp(Checker& c, const Event& e, const P& el, const std::string& lbl) {
  const auto& d = e.dc_ramp();
  const P a = el("dc_ramp");
  inverterReference(c, a, lbl, "dc_ramp", d.inverter());
  c.positive(a, lbl + ": dc_ramp", "v_dc_V", d.v_dc_v());
  c.positive(a, lbl + ": dc_ramp", "duration_s", d.duration_s());
}

EventAction scheduleDcRamp(Model& m, const Event& e) {
  inv::InverterBank* b = m.bank;
  const int k = b->index(e.dc_ramp().inverter());
  const double v = e.dc_ramp().v_dc_v(), len = e.dc_ramp().duration_s();
  return [b, k, v, len](double t) { b->rampDcVoltage(k, v, t, len); };
}

void checkReference(Checker& c, const Event& e, const P& el, const std::string& lbl) {
  const auto& r = e.reference();
  const P a = el("reference");
  inverterReference(c, a, lbl, "reference", r.inverter());
  if (!r.has_v_rms_v() && !r.has_f_hz() && !r.has_phase_deg())
    c.add(a, lbl + ": field reference: set at least one of v_rms_V, f_Hz, phase_deg");
  if (r.has_v_rms_v()) c.nonNegative(a, lbl + ": reference", "v_rms_V", r.v_rms_v());
  if (r.has_f_hz()) c.positive(a, lbl + ": reference", "f_Hz", r.f_hz());
  if (r.has_phase_deg()) c.finite(a, lbl + ": reference", "phase_deg", r.phase_deg());
}

EventAction scheduleReference(Model& m, const Event& e) {
  inv::InverterBank* b = m.bank;
  const int k = b->index(e.reference().inverter());
  return [b, k, c = e.reference()](double t) {
    if (c.has_v_rms_v()) b->setMagnitude(k, c.v_rms_v());
    if (c.has_f_hz()) b->setFrequency(k, c.f_hz(), t);
    if (c.has_phase_deg()) b->setPhase(k, c.phase_deg() * kRadPerDeg);
  };
}

using M = Model;
constexpr EventKind kEventKinds[] = {
    {Event::kSource, checkSource, scheduleSource},
    {Event::kLoadOn, checkSwitch<&Event::load_on, kLoadKind>,
     scheduleSwitch<&Event::load_on, &M::load_switches, true>},
    {Event::kLoadOff, checkSwitch<&Event::load_off, kLoadKind>,
     scheduleSwitch<&Event::load_off, &M::load_switches, false>},
    {Event::kBreakerOpen, checkSwitch<&Event::breaker_open, kBreakerKind>,
     scheduleSwitch<&Event::breaker_open, &M::breakers, false>},
    {Event::kBreakerClose, checkSwitch<&Event::breaker_close, kBreakerKind>,
     scheduleSwitch<&Event::breaker_close, &M::breakers, true>},
    {Event::kFaultApply, checkSwitch<&Event::fault_apply, kFaultKind>,
     scheduleSwitch<&Event::fault_apply, &M::faults, true>},
    {Event::kFaultClear, checkSwitch<&Event::fault_clear, kFaultKind>,
     scheduleSwitch<&Event::fault_clear, &M::faults, false>},
    {Event::kDcStep, checkDcStep, scheduleDcStep},
    {Event::kDcRamp, checkDcRamp, scheduleDcRamp},
    {Event::kReference, checkReference, scheduleReference},
};

const EventKind& kindOf(const Event& e) {
  for (const EventKind& k : kEventKinds)
    if (k.action == e.action_case()) return k;
  MG_ASSERT(false);  // eventKinds() covers the oneof (tests/cases/kinds_test.cpp)
}

// The event's action checked by its kind; an event without one is a problem listing the actions.
void checkAction(Checker& c, const Event& e, const P& el, const std::string& lbl) {
  if (e.action_case() != Event::ACTION_NOT_SET) {
    kindOf(e).validate(c, e, el, lbl);
    return;
  }
  std::string actions;
  for (const EventKind& k : kEventKinds)
    actions +=
        (actions.empty() ? "" : ", ") + Event::descriptor()->FindFieldByNumber(k.action)->name();
  c.add(el, lbl + ": no action (set one of " + actions + ")");
}

}  // namespace

std::span<const EventKind> eventKinds() { return kEventKinds; }

void validateEvents(Checker& c) {
  const Case& s = c.spec();
  const double t_end = s.solver().t_end_s();
  const double half_step = 0.5 * std::max(s.solver().dt_s(), 0.0);
  // An override of t_end_s drops the events after it (Shortening); they are still checked.
  const double t_max = tEndOverridden(c.sources()) ? HUGE_VAL : t_end + half_step;
  for (int i = 0; i < s.events_size(); ++i) {
    const auto& e = s.events(i);
    const P el = P()("events", i);
    const std::string lbl =
        "events[" + std::to_string(i) + "]" + (e.label().empty() ? "" : " ('" + e.label() + "')");
    if (!(e.t_s() >= 0 && e.t_s() <= t_max))
      c.add(el("t_s"), lbl + ": field t_s must be in [0, t_end_s = " + num(t_end) + "] (got " +
                           num(e.t_s()) + ")");
    checkAction(c, e, el, lbl);
  }
}

void applyEvent(Model& m, const Event& e, double t_s) {
  const std::string lbl = e.label().empty() ? "event" : "event '" + e.label() + "'";
  SourceMap sources;
  sources.file = "apply";
  Checker c(m.spec, sources);
  const P el = P()("events", 0);
  const double half_step = 0.5 * m.dt;
  if (e.t_s() != 0 && std::abs(e.t_s() - t_s) > half_step)
    c.add(el("t_s"), lbl + ": field t_s is " + num(e.t_s()) +
                         " s, but an applied event acts now, " + "at t = " + num(t_s) +
                         " s (leave t_s out)");
  checkAction(c, e, el, lbl);
  const std::string& load = e.has_load_on() ? e.load_on() : e.load_off();
  if ((e.has_load_on() || e.has_load_off()) && c.problems().empty() && !m.load_switches.count(load))
    c.add(el, lbl + ": load '" + load + "' has no switch in this model (a load gets one when an " +
                  "event of the case switches it, it starts off, or its current is probed: " +
                  "probe 'load:" + load + ":i')");
  if (!c.problems().empty()) throw InputError(c.problems());
  kindOf(e).schedule(m, e)(t_s);
}

std::string eventText(const Event& e) {
  std::string text;
  google::protobuf::TextFormat::Printer printer;
  printer.SetSingleLineMode(true);
  printer.PrintToString(e, &text);
  while (!text.empty() && text.back() == ' ') text.pop_back();
  return text;
}

void Model::scheduleEvents() {
  for (const auto& e : spec.events()) {
    MG_ASSERT(e.action_case() != Event::ACTION_NOT_SET);  // validated
    const std::string label = e.label().empty()
                                  ? Event::descriptor()->FindFieldByNumber(e.action_case())->name()
                                  : e.label();
    net->schedule(e.t_s(), label, kindOf(e).schedule(*this, e));
  }
}

}  // namespace mg::cases
