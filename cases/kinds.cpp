// The registries of element and probe kinds (kinds.h), and what is generic over them: element
// look-up by name, and the parsing of probes.
#include "cases/kinds.h"

#include <algorithm>
#include <set>

#include "cases/checker.h"
#include "cases/model.h"

namespace mg::cases {

namespace pb = google::protobuf;

namespace {

constexpr const ElementKind* kElementKinds[] = {&kBusKind,    &kLineKind,     &kLoadKind,
                                                &kSourceKind, &kBreakerKind,  &kTransformerKind,
                                                &kFaultKind,  &kInverterKind, &kOuterLoopKind};
constexpr const ProbeKind* kProbeKinds[] = {&kBusProbe,     &kLineProbe,        &kSourceProbe,
                                            &kBreakerProbe, &kTransformerProbe, &kLoadProbe,
                                            &kFaultProbe,   &kInverterProbe,    &kOuterProbe};

const ProbeKind* probeKind(const std::string& name) {
  for (const ProbeKind* k : kProbeKinds)
    if (name == k->name) return k;
  return nullptr;
}

std::string probeKindNames() {
  std::string s;
  for (const ProbeKind* k : kProbeKinds) s += (s.empty() ? "" : ", ") + std::string(k->name);
  return s;
}

// The shorthands: every bus's v, every source's i, every inverter's u_o, e, i_f and v_dc.
bool expandShorthand(const Case& c, const std::string& text, std::vector<ProbeSpec>& out) {
  if (text == "all_buses") {
    for (const auto& b : c.buses()) out.push_back({&kBusProbe, b.name(), "v", -1});
  } else if (text == "all_sources") {
    for (const auto& s : c.sources()) out.push_back({&kSourceProbe, s.name(), "i", -1});
  } else if (text == "all_inverters") {
    for (const auto& inv : c.inverters())
      for (const char* q : {"uo", "e", "if", "vdc"})
        out.push_back({&kInverterProbe, inv.name(), q, -1});
  } else {
    return false;
  }
  return true;
}

// One probe's text, or why it is not one.
std::string parseProbe(const Case& c, const std::string& text, ProbeSpec& p) {
  const auto parts = split(text, ':');
  if (parts.size() < 3 || parts.size() > 4)
    return "expected <kind>:<element>:<quantity>[:<phase>] (e.g. bus:b1:v, inv:inv1:uo) or "
           "all_buses, all_sources, all_inverters";
  if (parts.size() == 4) {
    if (parts[3].size() != 1 || parts[3][0] < 'a' || parts[3][0] > 'c')
      return "phase '" + parts[3] + "' must be a, b or c";
    p.phase = parts[3][0] - 'a';
  }
  p.kind = probeKind(parts[0]);
  if (!p.kind) return "unknown kind '" + parts[0] + "' (kinds: " + probeKindNames() + ")";
  p.element = parts[1];
  p.quantity = parts[2];
  const std::vector<std::string> names = elementNames(c, p.kind->list);
  if (std::find(names.begin(), names.end(), p.element) == names.end())
    return "no " + std::string(p.kind->noun) + " '" + p.element + "' (" + p.kind->list + ": " +
           nameList(names) + ")";
  return p.kind->check(c, p);
}

}  // namespace

std::span<const ElementKind* const> elementKinds() { return kElementKinds; }
std::span<const ProbeKind* const> probeKinds() { return kProbeKinds; }

std::vector<std::string> elementNames(const Case& c, const char* list) {
  std::vector<std::string> names;
  const pb::FieldDescriptor* field = Case::descriptor()->FindFieldByName(list);
  MG_ASSERT(field != nullptr && field->is_repeated());
  const pb::Reflection* r = c.GetReflection();
  for (int i = 0; i < r->FieldSize(c, field); ++i) {
    const pb::Message& e = r->GetRepeatedMessage(c, field, i);
    const pb::FieldDescriptor* name = e.GetDescriptor()->FindFieldByName("name");
    MG_ASSERT(name != nullptr);
    names.push_back(e.GetReflection()->GetString(e, name));
  }
  return names;
}

std::pair<const ElementKind*, int> findElement(const Case& c, const std::string& name) {
  for (const ElementKind* k : kElementKinds) {
    if (!k->list) continue;
    const std::vector<std::string> names = elementNames(c, k->list);
    const auto it = std::find(names.begin(), names.end(), name);
    if (it != names.end()) return {k, static_cast<int>(it - names.begin())};
  }
  return {nullptr, -1};
}

std::vector<ProbeSpec> parseProbeList(const Case& c,
                                      const pb::RepeatedPtrField<std::string>& probes,
                                      const std::string& label,
                                      std::vector<std::pair<int, std::string>>* problems) {
  std::vector<ProbeSpec> out;
  for (int i = 0; i < probes.size(); ++i) {
    const std::string& text = probes[i];
    if (expandShorthand(c, text, out)) continue;
    ProbeSpec p;
    const std::string why = parseProbe(c, text, p);
    if (why.empty()) {
      out.push_back(std::move(p));
    } else if (problems) {
      problems->emplace_back(i, label + "[" + std::to_string(i) + "]: '" + text + "': " + why);
    }
  }
  return out;
}

std::vector<ProbeSpec> parseProbes(const Case& c, const pb::RepeatedPtrField<std::string>& probes,
                                   const std::string& label, std::vector<std::string>* problems) {
  std::vector<std::pair<int, std::string>> found;
  auto out = parseProbeList(c, probes, label, &found);
  if (problems)
    for (auto& [i, p] : found) problems->push_back(std::move(p));
  return out;
}

void ChannelSink::push(Channel c) {
  if (seen_.insert(c.column).second) out_.push_back(std::move(c));
}

void ChannelSink::phases(const ProbeSpec& p, const std::string& unit,
                         const std::function<const double*(int)>& pointer) {
  static const char* kPhase[3] = {"a", "b", "c"};
  for (int k = 0; k < 3; ++k) {
    if (p.phase >= 0 && p.phase != k) continue;
    push({p.element + "_" + p.quantity + "_" + kPhase[k] + "_" + unit, pointer(k), p.element,
          p.quantity, kPhase[k], unit, p.element + "_" + p.quantity});
  }
}

std::vector<Channel> ChannelSink::take() { return std::move(out_); }

std::vector<Channel> Model::resolve(const std::vector<ProbeSpec>& probes) const {
  ChannelSink sink;
  for (const auto& p : probes) p.kind->resolve(*this, p, sink);
  return sink.take();
}

}  // namespace mg::cases
