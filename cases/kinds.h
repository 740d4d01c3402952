// One descriptor per kind of element and of probe (internal to cases/).
//
// An element kind (bus, line, load, source, breaker, transformer, fault, inverter, outer loop) is a
// list of the case (case.proto) with its own file in cases/kinds/ holding everything about it: its
// defaults, the checks of its fields (validation), what it joins or grounds (the grounding check),
// the impedances the solver must resolve (conditioning), how it is built into the network, its
// window metrics if it has any, and the probe kinds that record it. The registries below list
// them in the order the case is filled, validated and built; the validator's grounding check,
// defaults, the build, `microgrid validate`'s counts and the node labels all loop over them.
//
// Adding an element kind: its message and list in case.proto; its file in cases/kinds/ defining
// its ElementKind (and ProbeKind, if it is probed); its extern below; one line in each registry
// (cases/kinds.cpp); one line in cases/CMakeLists.txt; its field names in fuzz/case.dict; its
// tests, and an element of it in tests/cases/kinds_test.cpp's everyKind(). kinds_test fails for a
// list of named elements, a probe kind or an event action without its descriptor, and the fuzz
// dictionary test for a missing name. A probe that needs a breaker in front (as a probed load
// has) also needs its map of switch groups in cases/model.h.
#pragma once

#include <functional>
#include <map>
#include <set>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "cases/case_loader.h"

namespace mg::cases {

class Checker;
class P;
class Topology;
struct Model;
struct Channel;

// What a kind's defaults may depend on: its bus's voltage (a load's voltage is its bus's).
class CaseDefaults {
 public:
  explicit CaseDefaults(const Case& c);
  double busVoltage(const std::string& bus) const;  // its v_ll_rms_V, 0 if no such bus

 private:
  std::map<std::string, double> bus_v_;
};

// Copies every field with presence that `dst` lacks from `defaults`, recursively
// (cases/case_loader.cpp).
void mergeMissing(google::protobuf::Message& dst, const google::protobuf::Message& defaults);

struct ElementKind {
  const char* list;  // its list in the case: "buses", "lines", ...
  const char* noun;  // one of them, in messages: "bus", "line", ...
  // Fills the fields its elements leave out with their defaults (case_loader.h fillDefaults).
  // May be null.
  void (*fill)(Case& c, const CaseDefaults& d);
  // Its fields and references (Checker::add for each problem). May be null.
  void (*validate)(Checker& c);
  // What its elements join, ground or only touch, for the check that every island of buses has
  // a path to ground (cases/validate.cpp). May be null.
  void (*connect)(const Case& c, Topology& t);
  // Its companion impedances against the solver's resolution (issue 12). May be null.
  void (*condition)(Checker& c);
  // Adds its elements to the model's network (cases/model.h). May be null.
  void (*build)(Model& m);
};

// The channels a probe kind resolves to: each column once, in order.
class ChannelSink {
 public:
  void push(Channel c);
  // One channel per phase a, b, c (only `p.phase` if set): <element>_<quantity>_<phase>_<unit>.
  void phases(const ProbeSpec& p, const std::string& unit,
              const std::function<const double*(int)>& pointer);
  std::vector<Channel> take();

 private:
  std::vector<Channel> out_;
  std::set<std::string> seen_;
};

// A probe "<kind>:<element>:<quantity>[:<phase>]" (case.proto, Case.probes).
struct ProbeKind {
  const char* name;  // "bus", "line", ..., "inv", "outer"
  const char* list;  // the case list its element is in
  const char* noun;  // "bus", ..., "inverter"
  // Why this quantity (and phase) does not fit the element, or "" if it does.
  std::string (*check)(const Case& c, const ProbeSpec& p);
  // The channels the probe records (after Simulation's build).
  void (*resolve)(const Model& m, const ProbeSpec& p, ChannelSink& out);
};

// Element kinds in validation and build order.
std::span<const ElementKind* const> elementKinds();
// Probe kinds, in the order messages list them.
std::span<const ProbeKind* const> probeKinds();

// The element kind whose list holds the element named `name`, and its index there; {nullptr, -1}
// if none does.
std::pair<const ElementKind*, int> findElement(const Case& c, const std::string& name);
// The names of the elements in list `list` of the case (by reflection: every element has a name).
std::vector<std::string> elementNames(const Case& c, const char* list);

// Parses `probes` (parseProbes, case_loader.h) with each problem's index in the list.
std::vector<ProbeSpec> parseProbeList(const Case& c,
                                      const google::protobuf::RepeatedPtrField<std::string>& probes,
                                      const std::string& label,
                                      std::vector<std::pair<int, std::string>>* problems);

// An event kind: one field of Event's `action` oneof (cases/kinds/event.cpp), its checks and the
// action it schedules.
using EventAction = std::function<void(double t_s)>;
struct EventKind {
  Event::ActionCase action;
  void (*validate)(Checker& c, const Event& e, const P& el, const std::string& lbl);
  EventAction (*schedule)(Model& m, const Event& e);
};
std::span<const EventKind> eventKinds();

// The case's events and metric windows (cases/kinds/event.cpp, cases/kinds/window.cpp).
void validateEvents(Checker& c);
void validateWindows(Checker& c);
// Whether the health verdict treats window `w` as steady (case.proto Window.steady): no event of
// the case, nor one applied between steps (`applied`, each with its time), acts inside it.
bool steadyWindow(const Case& c, const std::vector<Event>& applied, const Window& w);

// The descriptors, each defined in its file of cases/kinds/.
extern const ElementKind kBusKind, kLineKind, kLoadKind, kSourceKind, kBreakerKind,
    kTransformerKind, kFaultKind, kInverterKind, kOuterLoopKind;
extern const ProbeKind kBusProbe, kLineProbe, kSourceProbe, kBreakerProbe, kTransformerProbe,
    kLoadProbe, kFaultProbe, kInverterProbe, kOuterProbe;

}  // namespace mg::cases
