// Shortening (case_loader.h): an override of solver.t_end_s drops the events and windows the
// run no longer reaches and clips the windows it ends inside, saying so once.
#include <cmath>

#include "cases/checker.h"
#include "core/format.h"

namespace mg::cases {

namespace pb = google::protobuf;

bool tEndOverridden(const SourceMap& sources) {
  return sources.isOverridden(P()("solver")("t_end_s").path());
}

std::string eventName(const Event& e, int index) {
  if (!e.label().empty()) return "event '" + e.label() + "'";
  std::string name = "events[" + std::to_string(index) + "]";
  const pb::FieldDescriptor* f = Event::descriptor()->FindFieldByNumber(e.action_case());
  if (!f) return name;
  const pb::Reflection* r = e.GetReflection();
  std::string target;
  if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_STRING) {
    target = r->GetString(e, f);
  } else if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE) {
    const pb::Message& m = r->GetMessage(e, f);
    for (const char* key : {"source", "inverter"})
      if (const auto* k = m.GetDescriptor()->FindFieldByName(key))
        target = m.GetReflection()->GetString(m, k);
  }
  return name + " (" + f->name() + (target.empty() ? "" : " '" + target + "'") + ")";
}

namespace {

std::string seconds(double t) { return forPeople(t) + " s"; }

// Keeps the elements of `list` for which keep(element, index) is true, in order.
template <class T, class Keep>
void keepIf(pb::RepeatedPtrField<T>& list, Keep keep) {
  pb::RepeatedPtrField<T> kept;
  for (int i = 0; i < list.size(); ++i)
    if (keep(*list.Mutable(i), i)) *kept.Add() = list.Get(i);
  list.Swap(&kept);
}

}  // namespace

Shortening shorten(Case& spec) {
  Shortening out;
  const double dt = spec.solver().dt_s();
  const double t_end = spec.solver().t_end_s();
  out.t_end_s = t_end;
  const long long last = std::llround(t_end / dt);
  // Steps, as the run counts them (Model::build, planWindows): no rounding of times decides.
  auto step = [dt](double t) { return std::llround(t / dt); };
  keepIf(*spec.mutable_events(), [&](const Event& e, int i) {
    if (step(e.t_s()) < last) return true;
    out.dropped_events.push_back({eventName(e, i), "", e.t_s(), e.t_s(), ""});
    return false;
  });
  const double cycle_s = 1.0 / spec.f_nominal_hz();
  keepIf(*spec.mutable_windows(), [&](Window& w, int) {
    const Shortening::Item item{"window '" + w.name() + "'", w.name(), w.t0_s(), w.t1_s(), ""};
    if (step(w.t0_s()) >= last) {
      out.dropped_windows.push_back(item);
      return false;
    }
    if (step(w.t1_s()) <= last) return true;
    // Less than a whole nominal cycle left (with half a step for the rounding of t0 to a step).
    if (static_cast<double>(last - step(w.t0_s())) * dt < cycle_s - 0.5 * dt) {
      out.dropped_windows.push_back(item);
      out.dropped_windows.back().why = "clipped to " + seconds(t_end - w.t0_s()) +
                                       ", less than one nominal cycle (" + seconds(cycle_s) + ")";
      return false;
    }
    out.clipped_windows.push_back(item);
    w.set_t1_s(t_end);
    return true;
  });
  return out;
}

std::string Shortening::note() const {
  if (empty()) return "";
  std::string s = "solver.t_end_s = " + seconds(t_end_s) + " (set by an override) ends the run";
  std::string dropped;
  for (const auto& e : dropped_events)
    dropped += (dropped.empty() ? "" : ", ") + e.name + " at " + seconds(e.t0_s);
  for (const auto& w : dropped_windows)
    dropped += (dropped.empty() ? "" : ", ") + w.name + " [" + forPeople(w.t0_s) + ", " +
               seconds(w.t1_s) + "]" + (w.why.empty() ? "" : " (" + w.why + ")");
  if (!dropped.empty()) s += " before " + dropped + ": dropped";
  std::string clipped;
  for (const auto& w : clipped_windows)
    clipped += (clipped.empty() ? "" : ", ") + w.name + " [" + forPeople(w.t0_s) + ", " +
               seconds(w.t1_s) + "]";
  if (!clipped.empty())
    s += std::string(dropped.empty() ? "" : ";") + " inside " + clipped + ": clipped to end at " +
         seconds(t_end_s);
  return s;
}

}  // namespace mg::cases
