#include "cases/case_loader.h"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>
#include <fstream>
#include <map>
#include <numbers>
#include <set>
#include <sstream>

#include <google/protobuf/io/tokenizer.h>
#include <google/protobuf/io/zero_copy_stream_impl_lite.h>

#include "cases/default_case.h"
#include "cases/inverter_params.h"
#include "cases/json.h"
#include "cases/outer_loop_params.h"
#include "cases/outputs.h"
#include "core/error.h"
#include "inverters/inverter.h"
#include "network/element.h"
#include "network/network.h"

namespace mg::cases {

namespace pb = google::protobuf;

// ---------------------------------------------------------------------------------------------
// Where fields come from

SourceMap::SourceMap() : tree_(std::make_unique<pb::TextFormat::ParseInfoTree>()) {}
SourceMap::~SourceMap() = default;
SourceMap::SourceMap(SourceMap&&) noexcept = default;
SourceMap& SourceMap::operator=(SourceMap&&) noexcept = default;

void SourceMap::overridden(FieldPath path, std::string assignment) {
  overrides_.emplace_back(std::move(path), std::move(assignment));
}

std::string SourceMap::where(const FieldPath& path) const {
  for (auto it = overrides_.rbegin(); it != overrides_.rend(); ++it)
    if (it->first == path) return "--set '" + it->second + "'";
  std::string best = file;
  const pb::TextFormat::ParseInfoTree* t = tree_.get();
  for (const FieldRef& ref : path) {
    if (!t) break;
    // The tree wants -1 for a singular field and an element index for a repeated one.
    const int index = ref.field->is_repeated() ? std::max(ref.index, 0) : -1;
    const auto loc = t->GetLocation(ref.field, index);
    if (loc.line >= 0)
      best = file + ":" + std::to_string(loc.line + 1) + ":" + std::to_string(loc.column + 1);
    t = ref.field->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE &&
                (!ref.field->is_repeated() || ref.index >= 0)
            ? t->GetTreeForNested(ref.field, index)
            : nullptr;
  }
  return best;
}

// ---------------------------------------------------------------------------------------------
// Parsing

namespace {

std::string fieldNames(const pb::Descriptor* d) {
  std::string s;
  for (int i = 0; i < d->field_count(); ++i) s += (i ? ", " : "") + d->field(i)->name();
  return s;
}

// Every enum field named `name` anywhere under `d`, with the message that holds it, for hints on a
// bad enum value.
void findEnumFields(const pb::Descriptor* d, const std::string& name,
                    std::set<const pb::Descriptor*>& seen,
                    std::vector<std::pair<const pb::Descriptor*, const pb::EnumDescriptor*>>& out) {
  if (!seen.insert(d).second) return;
  for (int i = 0; i < d->field_count(); ++i) {
    const auto* f = d->field(i);
    if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_ENUM && f->name() == name)
      out.emplace_back(d, f->enum_type());
    if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE)
      findEnumFields(f->message_type(), name, seen, out);
  }
}

// The text between `open` and the next '"' after it in `message`, or "".
std::string quotedAfter(const std::string& message, const std::string& open) {
  const auto p = message.find(open);
  if (p == std::string::npos) return "";
  const auto start = p + open.size();
  const auto end = message.find('"', start);
  return end == std::string::npos ? "" : message.substr(start, end - start);
}

// Adds what would be valid to the parser's messages for an unknown field or enum value, and
// says "end of file" where the parser says nothing.
std::string withHint(const std::string& message, const pb::Descriptor* root) {
  const std::string type = quotedAfter(message, "Message type \"");
  if (!type.empty() && message.find("has no field named") != std::string::npos) {
    if (const auto* d = pb::DescriptorPool::generated_pool()->FindMessageTypeByName(type))
      return message + " Valid fields: " + fieldNames(d) + ".";
    return message;
  }
  const std::string field = quotedAfter(message, "\" for field \"");
  if (message.rfind("Unknown enumeration value", 0) == 0 && !field.empty()) {
    std::set<const pb::Descriptor*> seen;
    std::vector<std::pair<const pb::Descriptor*, const pb::EnumDescriptor*>> enums;
    findEnumFields(root, field, seen, enums);
    std::string hint;
    for (const auto& [owner, en] : enums) {
      std::string valid;
      for (int i = 0; i < en->value_count(); ++i) valid += (i ? ", " : "") + en->value(i)->name();
      hint += (hint.empty() ? "" : "; ") + valid +
              (enums.size() > 1 ? " (in " + owner->name() + ")" : "");
    }
    return hint.empty() ? message : message + " Valid values: " + hint + ".";
  }
  if (message.size() >= 5 && message.compare(message.size() - 5, 5, "got: ") == 0)
    return message + "end of file (is a '}' missing?)";
  const std::string non_ascii = "Interpreting non ascii codepoint ";
  if (message.rfind(non_ascii, 0) == 0) {
    const int byte = std::atoi(message.c_str() + non_ascii.size());
    char hex[8];
    std::snprintf(hex, sizeof hex, "0x%02X", byte & 0xff);
    return std::string("a non-ASCII character (byte ") + hex +
           ") outside a quoted string or a comment: field names, enum names and numbers are "
           "ASCII; text such as a description goes in double quotes";
  }
  return message;
}

class Collector : public pb::io::ErrorCollector {
 public:
  Collector(const std::string& file, std::string_view text, const pb::Descriptor* root)
      : file_(file), text_(text), root_(root) {}
  void AddError(int line, pb::io::ColumnNumber column, const std::string& message) override {
    // The parser points after an unknown name; point at the name itself.
    std::string name = quotedAfter(message, "has no field named \"");
    if (name.empty()) name = quotedAfter(message, "Unknown enumeration value of \"");
    if (!name.empty()) {
      const std::string_view l = lineText(line);
      const auto p =
          l.substr(0, std::min<std::size_t>(l.size(), static_cast<std::size_t>(column) + 1))
              .rfind(name);
      if (p != std::string_view::npos) column = static_cast<pb::io::ColumnNumber>(p);
    }
    problems_.push_back(file_ + ":" + std::to_string(line + 1) + ":" + std::to_string(column + 1) +
                        ": " + withHint(message, root_));
  }
  std::vector<std::string>& problems() { return problems_; }

 private:
  std::string_view lineText(int line) const {
    std::size_t start = 0;
    for (int k = 0; k < line && start != std::string_view::npos; ++k) {
      start = text_.find('\n', start);
      if (start != std::string_view::npos) ++start;
    }
    if (start == std::string_view::npos || start > text_.size()) return {};
    const auto end = text_.find('\n', start);
    return text_.substr(start,
                        end == std::string_view::npos ? std::string_view::npos : end - start);
  }
  std::string file_;
  std::string_view text_;
  const pb::Descriptor* root_;
  std::vector<std::string> problems_;
};

}  // namespace

namespace {

// The parser reads a number it cannot hold as 0 or inf without a word (1e-400 becomes 0): every
// number token that strtod reads only with ERANGE is refused where it is.
void checkNumberTokens(std::string_view text, const std::string& file,
                       std::vector<std::string>& problems) {
  pb::io::ArrayInputStream input(text.data(), static_cast<int>(text.size()));
  struct Quiet : pb::io::ErrorCollector {
    void AddError(int, pb::io::ColumnNumber, const std::string&) override {}
  } quiet;
  pb::io::Tokenizer tokens(&input, &quiet);
  while (tokens.Next()) {
    const auto& t = tokens.current();
    if (t.type != pb::io::Tokenizer::TYPE_FLOAT && t.type != pb::io::Tokenizer::TYPE_INTEGER)
      continue;
    std::string number = t.text;
    if (!number.empty() && (number.back() == 'f' || number.back() == 'F')) number.pop_back();
    if (t.type == pb::io::Tokenizer::TYPE_INTEGER &&
        number.find_first_of("xX") != std::string::npos)
      continue;  // hexadecimal: the parser checks its range against the field
    errno = 0;
    char* end = nullptr;
    (void)std::strtod(number.c_str(), &end);
    if (errno == ERANGE)
      problems.push_back(file + ":" + std::to_string(t.line + 1) + ":" +
                         std::to_string(t.column + 1) + ": the number " + t.text +
                         " is out of range (a value is 0 or between 1e-30 and 1e30 in magnitude)");
  }
}

// proto3 enums are open: the parser takes any number for an enum field. Every enum value that is
// not one of its enum's names is refused where it is, with the valid names.
void checkEnums(const pb::Message& m, const pb::TextFormat::ParseInfoTree* tree,
                const std::string& file, const std::string& prefix,
                std::vector<std::string>& problems) {
  const auto* r = m.GetReflection();
  std::vector<const pb::FieldDescriptor*> fields;
  r->ListFields(m, &fields);
  for (const auto* f : fields) {
    const int n = f->is_repeated() ? r->FieldSize(m, f) : 1;
    for (int i = 0; i < n; ++i) {
      const int index = f->is_repeated() ? i : -1;
      const std::string name =
          prefix + f->name() + (f->is_repeated() ? "[" + std::to_string(i) + "]" : "");
      if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE) {
        checkEnums(f->is_repeated() ? r->GetRepeatedMessage(m, f, i) : r->GetMessage(m, f),
                   tree ? tree->GetTreeForNested(f, index) : nullptr, file, name + ".", problems);
        continue;
      }
      if (f->cpp_type() != pb::FieldDescriptor::CPPTYPE_ENUM) continue;
      const int v = f->is_repeated() ? r->GetRepeatedEnumValue(m, f, i) : r->GetEnumValue(m, f);
      const auto* e = f->enum_type();
      if (e->FindValueByNumber(v)) continue;
      std::string where = file;
      if (tree) {
        const auto loc = tree->GetLocation(f, index);
        if (loc.line >= 0)
          where += ":" + std::to_string(loc.line + 1) + ":" + std::to_string(loc.column + 1);
      }
      std::string valid;
      for (int k = 0; k < e->value_count(); ++k) valid += (k ? ", " : "") + e->value(k)->name();
      problems.push_back(where + ": field " + name + " = " + std::to_string(v) +
                         " is not one of its values; valid values: " + valid);
    }
  }
}

}  // namespace

void parseTextProto(std::string_view text, const std::string& file, pb::Message& out,
                    pb::TextFormat::ParseInfoTree* tree) {
  // A UTF-8 byte-order mark (some editors write one) is not text: skip it.
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);
  if (text.size() > static_cast<std::size_t>(std::numeric_limits<int>::max()))
    throw InputError(file + ": the file is too large");
  Collector collector(file, text, out.GetDescriptor());
  pb::TextFormat::Parser parser;
  parser.RecordErrorsTo(&collector);
  pb::TextFormat::ParseInfoTree own_tree;
  if (!tree) tree = &own_tree;
  parser.WriteLocationsTo(tree);
  const bool ok = parser.ParseFromString(std::string(text), &out);
  if (!ok || !collector.problems().empty()) {
    if (collector.problems().empty())
      collector.problems().push_back(file + ": cannot parse the file");
    throw InputError(collector.problems());
  }
  std::vector<std::string> problems;
  checkNumberTokens(text, file, problems);
  checkEnums(out, tree, file, "", problems);
  if (!problems.empty()) throw InputError(problems);
  // An empty file (or one of comments only) would otherwise be reported field by field, as if
  // the fields were wrong rather than missing.
  std::vector<const pb::FieldDescriptor*> fields;
  out.GetReflection()->ListFields(out, &fields);
  if (fields.empty())
    throw InputError(file + ": the file sets no field (it is empty or holds only comments)");
}

Case parseCase(std::string_view text, SourceMap& sources) {
  Case spec;
  parseTextProto(text, sources.file, spec, sources.tree());
  return spec;
}

// ---------------------------------------------------------------------------------------------
// Defaults

namespace {

// Copies every field with presence that `dst` lacks from `defaults`, recursively.
void mergeMissing(pb::Message& dst, const pb::Message& defaults) {
  const auto* r = dst.GetReflection();
  const auto* d = dst.GetDescriptor();
  for (int i = 0; i < d->field_count(); ++i) {
    const auto* f = d->field(i);
    if (f->is_repeated() || !r->HasField(defaults, f)) continue;
    if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE) {
      mergeMissing(*r->MutableMessage(&dst, f), r->GetMessage(defaults, f));
      continue;
    }
    if (!f->has_presence() || r->HasField(dst, f)) continue;
    using T = pb::FieldDescriptor;
    switch (f->cpp_type()) {
      case T::CPPTYPE_DOUBLE:
        r->SetDouble(&dst, f, r->GetDouble(defaults, f));
        break;
      case T::CPPTYPE_FLOAT:
        r->SetFloat(&dst, f, r->GetFloat(defaults, f));
        break;
      case T::CPPTYPE_INT32:
        r->SetInt32(&dst, f, r->GetInt32(defaults, f));
        break;
      case T::CPPTYPE_INT64:
        r->SetInt64(&dst, f, r->GetInt64(defaults, f));
        break;
      case T::CPPTYPE_UINT32:
        r->SetUInt32(&dst, f, r->GetUInt32(defaults, f));
        break;
      case T::CPPTYPE_UINT64:
        r->SetUInt64(&dst, f, r->GetUInt64(defaults, f));
        break;
      case T::CPPTYPE_BOOL:
        r->SetBool(&dst, f, r->GetBool(defaults, f));
        break;
      case T::CPPTYPE_ENUM:
        r->SetEnumValue(&dst, f, r->GetEnumValue(defaults, f));
        break;
      case T::CPPTYPE_STRING:
        r->SetString(&dst, f, r->GetString(defaults, f));
        break;
      case T::CPPTYPE_MESSAGE:
        break;
    }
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

}  // namespace

void fillDefaults(Case& c, const std::string& default_name) {
  if (c.metadata().name().empty()) c.mutable_metadata()->set_name(default_name);
  if (!c.has_f_nominal_hz()) c.set_f_nominal_hz(50.0);
  auto* s = c.mutable_solver();
  if (!s->has_record_every()) s->set_record_every(1);
  if (!s->has_threads()) s->set_threads(1);
  if (!s->has_damp_discontinuities()) s->set_damp_discontinuities(true);
  if (!s->has_voltage_limit_pu()) s->set_voltage_limit_pu(10.0);

  std::map<std::string, double> bus_v;
  for (const auto& b : c.buses()) bus_v.emplace(b.name(), b.v_ll_rms_v());
  auto busVoltage = [&](const std::string& bus) {
    auto it = bus_v.find(bus);
    return it == bus_v.end() ? 0.0 : it->second;
  };
  for (auto& l : *c.mutable_loads()) {
    if (!l.has_v_ll_rms_v() && busVoltage(l.bus()) > 0) l.set_v_ll_rms_v(busVoltage(l.bus()));
    if (!l.has_connected()) l.set_connected(true);
  }
  const net::SourceParams source_defaults;
  for (auto& src : *c.mutable_sources()) {
    if (!src.has_v_ll_rms_v() && busVoltage(src.bus()) > 0)
      src.set_v_ll_rms_v(busVoltage(src.bus()));
    if (!src.has_f_hz()) src.set_f_hz(c.f_nominal_hz());
    if (!src.has_r_ohm()) src.set_r_ohm(source_defaults.r_ohm);
  }
  const net::SwitchParams switch_defaults;
  for (auto& b : *c.mutable_breakers()) {
    if (!b.has_r_closed_ohm()) b.set_r_closed_ohm(switch_defaults.r_closed_ohm);
    if (!b.has_r_open_ohm()) b.set_r_open_ohm(switch_defaults.r_open_ohm);
    if (!b.has_interrupt_at_zero()) b.set_interrupt_at_zero(switch_defaults.interrupt_at_zero);
  }
  const net::FaultParams fault_defaults;
  for (auto& f : *c.mutable_faults()) {
    if (!f.has_phases()) f.set_phases(defaultPhases(f.kind()));
    if (!f.has_r_fault_ohm()) f.set_r_fault_ohm(fault_defaults.r_fault_ohm);
    if (!f.has_interrupt_at_zero()) f.set_interrupt_at_zero(fault_defaults.interrupt_at_zero);
  }
  if (c.inverters_size() > 0) {
    Inverter defaults = fromInverterParams(inv::InverterParams{});
    defaults.clear_name();
    defaults.clear_bus();
    for (auto& i : *c.mutable_inverters()) mergeMissing(i, defaults);
  }
  fillOuterLoopDefaults(c);
  for (auto& w : *c.mutable_windows())
    if (!w.has_rocof_window_s()) w.set_rocof_window_s(0.1);
  if (c.has_comtrade()) {
    auto* ct = c.mutable_comtrade();
    if (!ct->has_revision()) ct->set_revision(2013);
    if (!ct->has_path()) ct->set_path("comtrade");
    if (!ct->has_record_every()) ct->set_record_every(s->record_every());
    if (ct->station_name().empty()) ct->set_station_name(c.metadata().name());
    if (!ct->has_switch_status()) ct->set_switch_status(true);
  }
  if (!c.outputs().has_waveforms_csv()) c.mutable_outputs()->set_waveforms_csv(true);
}

// ---------------------------------------------------------------------------------------------
// Probes

// Names prefix output columns and COMTRADE channels: long enough for any real name.
constexpr std::size_t kMaxNameLength = 64;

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

bool validElementName(std::string_view name) {
  if (name.empty()) return false;
  return std::all_of(name.begin(), name.end(), [](char ch) {
    return (ch >= 'A' && ch <= 'Z') || (ch >= 'a' && ch <= 'z') || (ch >= '0' && ch <= '9') ||
           ch == '_';
  });
}

namespace {

template <class List>
std::string nameList(const List& list) {
  std::string s;
  int n = 0;
  for (const auto& e : list) {
    if (++n > 12) {
      s += ", ...";
      break;
    }
    s += (s.empty() ? "" : ", ") + e.name();
  }
  return s.empty() ? "none" : s;
}

template <class List>
bool hasName(const List& list, const std::string& name) {
  return std::any_of(list.begin(), list.end(), [&](const auto& e) { return e.name() == name; });
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (true) {
    const auto p = s.find(sep, start);
    out.push_back(s.substr(start, p == std::string::npos ? std::string::npos : p - start));
    if (p == std::string::npos) break;
    start = p + 1;
  }
  return out;
}

std::string inverterSignalNames() {
  std::string s;
  for (int k = 0; k < static_cast<int>(inv::Signal::kCount); ++k)
    s += (k ? ", " : "") + std::string(inv::signalName(static_cast<inv::Signal>(k)));
  return s;
}

}  // namespace

namespace {

std::vector<ProbeSpec> parseProbeList(const Case& c,
                                      const pb::RepeatedPtrField<std::string>& probes,
                                      const std::string& label,
                                      std::vector<std::pair<int, std::string>>* problems) {
  std::vector<ProbeSpec> out;
  for (int i = 0; i < probes.size(); ++i) {
    const std::string& text = probes[i];
    auto bad = [&](const std::string& what) {
      if (problems)
        problems->emplace_back(i, label + "[" + std::to_string(i) + "]: '" + text + "': " + what);
    };
    if (text == "all_buses") {
      for (const auto& b : c.buses()) out.push_back({"bus", b.name(), "v", -1});
      continue;
    }
    if (text == "all_sources") {
      for (const auto& s : c.sources()) out.push_back({"source", s.name(), "i", -1});
      continue;
    }
    if (text == "all_inverters") {
      for (const auto& inv : c.inverters())
        for (const char* q : {"uo", "e", "if", "vdc"}) out.push_back({"inv", inv.name(), q, -1});
      continue;
    }
    const auto parts = split(text, ':');
    if (parts.size() < 3 || parts.size() > 4) {
      bad("expected <kind>:<element>:<quantity>[:<phase>] (e.g. bus:b1:v, inv:inv1:uo) or "
          "all_buses, "
          "all_sources, all_inverters");
      continue;
    }
    ProbeSpec p{parts[0], parts[1], parts[2], -1};
    if (parts.size() == 4) {
      if (parts[3].size() == 1 && parts[3][0] >= 'a' && parts[3][0] <= 'c') {
        p.phase = parts[3][0] - 'a';
      } else {
        bad("phase '" + parts[3] + "' must be a, b or c");
        continue;
      }
    }
    auto needQuantity = [&](const char* q) {
      if (p.quantity == q) return true;
      bad("a " + p.kind + " has quantity '" + q + "' only");
      return false;
    };
    if (p.kind == "bus") {
      if (!hasName(c.buses(), p.element)) {
        bad("no bus '" + p.element + "' (buses: " + nameList(c.buses()) + ")");
        continue;
      }
      if (!needQuantity("v")) continue;
    } else if (p.kind == "line") {
      if (!hasName(c.lines(), p.element)) {
        bad("no line '" + p.element + "' (lines: " + nameList(c.lines()) + ")");
        continue;
      }
      if (!needQuantity("i")) continue;
    } else if (p.kind == "source") {
      if (!hasName(c.sources(), p.element)) {
        bad("no source '" + p.element + "' (sources: " + nameList(c.sources()) + ")");
        continue;
      }
      if (!needQuantity("i")) continue;
    } else if (p.kind == "breaker") {
      if (!hasName(c.breakers(), p.element)) {
        bad("no breaker '" + p.element + "' (breakers: " + nameList(c.breakers()) + ")");
        continue;
      }
      if (!needQuantity("i")) continue;
    } else if (p.kind == "load") {
      if (!hasName(c.loads(), p.element)) {
        bad("no load '" + p.element + "' (loads: " + nameList(c.loads()) + ")");
        continue;
      }
      if (!needQuantity("i")) continue;
    } else if (p.kind == "fault") {
      if (!hasName(c.faults(), p.element)) {
        bad("no fault '" + p.element + "' (faults: " + nameList(c.faults()) + ")");
        continue;
      }
      if (!needQuantity("i")) continue;
      if (p.phase >= 0) {
        bad("a fault probe records all its poles; drop the phase");
        continue;
      }
    } else if (p.kind == "inv") {
      if (!hasName(c.inverters(), p.element)) {
        bad("no inverter '" + p.element + "' (inverters: " + nameList(c.inverters()) + ")");
        continue;
      }
      try {
        const inv::Signal s = inv::signalFromName(p.quantity);
        if (!inv::perPhase(s) && p.phase >= 0) {
          bad("signal '" + p.quantity + "' is one per inverter; drop the phase");
          continue;
        }
      } catch (const InputError&) {
        bad("no inverter signal '" + p.quantity + "' (signals: " + inverterSignalNames() + ")");
        continue;
      }
    } else if (p.kind == "outer") {
      const auto m = std::find_if(c.inverters().begin(), c.inverters().end(),
                                   [&](const Inverter& i) { return i.name() == p.element; });
      if (m == c.inverters().end()) {
        bad("no inverter '" + p.element + "' (inverters: " + nameList(c.inverters()) + ")");
        continue;
      }
      if (!hasOuterLoop(*m)) {
        bad("inverter '" + p.element + "' has no outer loop (outer_loop.mode is NONE)");
        continue;
      }
      bool known = false;
      std::string names;
      for (int k = 0; k < static_cast<int>(sync::OuterSignal::kCount); ++k) {
        const char* n = sync::signalName(static_cast<sync::OuterSignal>(k));
        known = known || p.quantity == n;
        names += (k ? ", " : "") + std::string(n);
      }
      if (!known) {
        bad("no outer-loop signal '" + p.quantity + "' (signals: " + names + ")");
        continue;
      }
      if (p.phase >= 0) {
        bad("an outer-loop signal is one per inverter; drop the phase");
        continue;
      }
    } else {
      bad("unknown kind '" + p.kind +
          "' (kinds: bus, line, source, breaker, load, fault, inv, outer)");
      continue;
    }
    out.push_back(std::move(p));
  }
  return out;
}

}  // namespace

std::vector<ProbeSpec> parseProbes(const Case& c, const pb::RepeatedPtrField<std::string>& probes,
                                   const std::string& label, std::vector<std::string>* problems) {
  std::vector<std::pair<int, std::string>> found;
  auto out = parseProbeList(c, probes, label, &found);
  if (problems)
    for (auto& [i, p] : found) problems->push_back(std::move(p));
  return out;
}

// ---------------------------------------------------------------------------------------------
// Validation

namespace {

// A field path built by name from the top of the case: P()("lines", 2)("r1_ohm_per_km").
class P {
 public:
  P() : d_(Case::descriptor()) {}
  P operator()(const char* name, int index = -1) const {
    P out = *this;
    const auto* f = d_->FindFieldByName(name);
    MG_ASSERT(f != nullptr);
    out.path_.push_back({f, index});
    out.d_ = f->message_type();
    return out;
  }
  const FieldPath& path() const { return path_; }

 private:
  FieldPath path_;
  const pb::Descriptor* d_;
};

std::string num(double x) { return formatNumber(x); }

// `s` with control characters as \xNN, for messages.
std::string printable(const std::string& s) {
  std::string out;
  for (unsigned char c : s) {
    if (c < 0x20 || c == 0x7f) {
      char hex[8];
      std::snprintf(hex, sizeof hex, "\\x%02X", c);
      out += hex;
    } else {
      out += static_cast<char>(c);
    }
  }
  return out;
}

class Checker {
 public:
  Checker(const Case& c, const SourceMap& s) : c_(c), s_(s) {}
  std::vector<std::string> run();

 private:
  void add(const P& at, const std::string& message) {
    problems_.push_back(s_.where(at.path()) + ": " + message);
  }
  // "<what> '<name>'", or "<list>[i]" when the element has no name.
  static std::string label(const char* what, const char* list, int i, const std::string& name) {
    return name.empty() ? std::string(list) + "[" + std::to_string(i) + "]"
                        : std::string(what) + " '" + name + "'";
  }
  void positive(const P& el, const std::string& lbl, const char* field, double v) {
    if (!(v > 0)) add(el(field), lbl + ": field " + field + " must be > 0 (got " + num(v) + ")");
  }
  void nonNegative(const P& el, const std::string& lbl, const char* field, double v) {
    if (!(v >= 0)) add(el(field), lbl + ": field " + field + " must be >= 0 (got " + num(v) + ")");
  }
  void finite(const P& el, const std::string& lbl, const char* field, double v) {
    if (!std::isfinite(v))
      add(el(field), lbl + ": field " + field + " must be finite (got " + num(v) + ")");
  }
  void name(const P& el, const std::string& lbl, const char* kind, const std::string& n);
  void bus(const P& el, const std::string& lbl, const char* field, const std::string& b);
  void ranges(const pb::Message& m, FieldPath& path);
  void metadata();
  void solver();
  void network();
  void connectivity();
  void conditioning();
  void threads();
  void resolvable(const P& at, const std::string& lbl, const std::string& what, double z_ohm,
                  double v_peak_V, const std::string& fix);
  static std::string approx(double x);  // 4 significant digits, for derived values
  void inverters();
  void outerLoops();
  void events();
  void windows();
  void comtrade();

  const Case& c_;
  const SourceMap& s_;
  std::vector<std::string> problems_;
  std::map<std::string, std::pair<std::string, std::string>> names_;  // name -> (kind, where)
};

void Checker::name(const P& el, const std::string& lbl, const char* kind, const std::string& n) {
  if (n.empty()) {
    add(el, lbl + ": field name must be set (every element needs a unique name)");
    return;
  }
  if (n.size() > kMaxNameLength) {
    add(el("name"), lbl.substr(0, 40) + "...: field name is " + std::to_string(n.size()) +
                        " characters long (at most " + std::to_string(kMaxNameLength) +
                        ": it prefixes output columns)");
    return;
  }
  if (!validElementName(n)) {
    add(el("name"), lbl + ": field name '" + n +
                        "' may hold only letters, digits and '_' (it prefixes output columns)");
    return;
  }
  auto [it, fresh] =
      names_.emplace(n, std::make_pair(std::string(kind), s_.where(el("name").path())));
  if (!fresh)
    add(el("name"), lbl + ": field name '" + n + "' is already used by " + it->second.first + " '" +
                        n + "' (" + it->second.second + ")");
}

void Checker::bus(const P& el, const std::string& lbl, const char* field, const std::string& b) {
  if (b.empty()) {
    add(el(field),
        lbl + ": field " + field + " must name a bus (buses: " + nameList(c_.buses()) + ")");
  } else if (!hasName(c_.buses(), b)) {
    add(el(field),
        lbl + ": field " + field + ": no bus '" + b + "' (buses: " + nameList(c_.buses()) + ")");
  }
}

void Checker::metadata() {
  const std::string& n = c_.metadata().name();
  if (const std::string why = outputNameProblem(n, false, 200); !why.empty())
    add(P()("metadata")("name"),
        "metadata: field name '" + printable(n) + "' " + why +
            " (it names the output folder out/<name>; without metadata.name it is the case "
            "file's name)");
}

void Checker::solver() {
  const P s = P()("solver");
  const auto& v = c_.solver();
  if (!(v.dt_s() > 0)) add(s("dt_s"), "solver: field dt_s must be > 0 (got " + num(v.dt_s()) + ")");
  if (!(v.t_end_s() > 0))
    add(s("t_end_s"), "solver: field t_end_s must be > 0 (got " + num(v.t_end_s()) + ")");
  if (v.dt_s() > 0 && v.t_end_s() > 0 && v.dt_s() > v.t_end_s())
    add(s("dt_s"),
        "solver: field dt_s = " + num(v.dt_s()) + " is longer than t_end_s = " + num(v.t_end_s()));
  if (v.dt_s() > 0 && v.t_end_s() / v.dt_s() > 1e11)
    add(s("t_end_s"),
        "solver: t_end_s / dt_s = " + num(v.t_end_s() / v.dt_s()) + " steps is more than 1e11");
  if (v.record_every() < 1)
    add(s("record_every"),
        "solver: field record_every must be >= 1 (got " + std::to_string(v.record_every()) + ")");
  if (!(v.voltage_limit_pu() > 1))
    add(s("voltage_limit_pu"),
        "solver: field voltage_limit_pu must be > 1 (got " + num(v.voltage_limit_pu()) + ")");
  if (v.threads() < 1)
    add(s("threads"),
        "solver: field threads must be >= 1 (got " + std::to_string(v.threads()) + ")");
  if (!(c_.f_nominal_hz() > 0))
    add(P()("f_nominal_Hz"),
        "case: field f_nominal_Hz must be > 0 (got " + num(c_.f_nominal_hz()) + ")");
}

void Checker::network() {
  if (c_.buses_size() == 0) add(P()("buses"), "case: no buses: a case needs at least one bus");
  for (int i = 0; i < c_.buses_size(); ++i) {
    const auto& b = c_.buses(i);
    const P el = P()("buses", i);
    const std::string lbl = label("bus", "buses", i, b.name());
    name(el, lbl, "bus", b.name());
    positive(el, lbl, "v_ll_rms_V", b.v_ll_rms_v());
  }
  std::set<std::string> types;
  for (int i = 0; i < c_.line_types_size(); ++i) {
    const auto& t = c_.line_types(i);
    const P el = P()("line_types", i);
    const std::string lbl = label("line type", "line_types", i, t.name());
    if (t.name().empty())
      add(el, lbl + ": field name must be set");
    else if (!types.insert(t.name()).second)
      add(el("name"), lbl + ": field name is already used by another line type");
    nonNegative(el, lbl, "r1_ohm_per_km", t.r1_ohm_per_km());
    nonNegative(el, lbl, "x1_ohm_per_km", t.x1_ohm_per_km());
    nonNegative(el, lbl, "r0_ohm_per_km", t.r0_ohm_per_km());
    nonNegative(el, lbl, "x0_ohm_per_km", t.x0_ohm_per_km());
    nonNegative(el, lbl, "c1_nF_per_km", t.c1_nf_per_km());
    nonNegative(el, lbl, "c0_nF_per_km", t.c0_nf_per_km());
    if (t.r1_ohm_per_km() == 0 && t.x1_ohm_per_km() == 0)
      add(el,
          lbl + ": r1_ohm_per_km and x1_ohm_per_km are both 0 (a line needs a series impedance)");
  }
  for (int i = 0; i < c_.lines_size(); ++i) {
    const auto& l = c_.lines(i);
    const P el = P()("lines", i);
    const std::string lbl = label("line", "lines", i, l.name());
    name(el, lbl, "line", l.name());
    bus(el, lbl, "from", l.from());
    bus(el, lbl, "to", l.to());
    if (!l.from().empty() && l.from() == l.to())
      add(el("to"), lbl + ": fields from and to are the same bus '" + l.to() + "'");
    positive(el, lbl, "length_km", l.length_km());
    const bool inline_data = l.r1_ohm_per_km() != 0 || l.x1_ohm_per_km() != 0 ||
                             l.r0_ohm_per_km() != 0 || l.x0_ohm_per_km() != 0 ||
                             l.c1_nf_per_km() != 0 || l.c0_nf_per_km() != 0;
    if (!l.line_type().empty()) {
      if (!types.count(l.line_type()))
        add(el("line_type"), lbl + ": field line_type: no line type '" + l.line_type() +
                                 "' (line types: " + nameList(c_.line_types()) + ")");
      if (inline_data)
        add(el("line_type"),
            lbl + ": give either line_type or the per-km data (r1_ohm_per_km, ...), not both");
    } else {
      nonNegative(el, lbl, "r1_ohm_per_km", l.r1_ohm_per_km());
      nonNegative(el, lbl, "x1_ohm_per_km", l.x1_ohm_per_km());
      nonNegative(el, lbl, "r0_ohm_per_km", l.r0_ohm_per_km());
      nonNegative(el, lbl, "x0_ohm_per_km", l.x0_ohm_per_km());
      nonNegative(el, lbl, "c1_nF_per_km", l.c1_nf_per_km());
      nonNegative(el, lbl, "c0_nF_per_km", l.c0_nf_per_km());
      if (l.r1_ohm_per_km() == 0 && l.x1_ohm_per_km() == 0)
        add(el, lbl +
                    ": r1_ohm_per_km and x1_ohm_per_km are both 0 (give the series impedance or a "
                    "line_type)");
    }
  }
  for (int i = 0; i < c_.loads_size(); ++i) {
    const auto& l = c_.loads(i);
    const P el = P()("loads", i);
    const std::string lbl = label("load", "loads", i, l.name());
    name(el, lbl, "load", l.name());
    bus(el, lbl, "bus", l.bus());
    nonNegative(el, lbl, "p_W", l.p_w());
    finite(el, lbl, "q_var", l.q_var());
    if (l.p_w() == 0 && l.q_var() == 0)
      add(el, lbl + ": fields p_W and q_var are both 0 (a load must draw power)");
    if (l.has_v_ll_rms_v()) positive(el, lbl, "v_ll_rms_V", l.v_ll_rms_v());
    nonNegative(el, lbl, "neutral_r_ohm", l.neutral_r_ohm());
    if (l.neutral_r_ohm() != 0 && l.connection() != Load::STAR_GROUNDED)
      add(el("neutral_r_ohm"), lbl + ": field neutral_r_ohm applies to a STAR_GROUNDED load only");
  }
  for (int i = 0; i < c_.sources_size(); ++i) {
    const auto& s = c_.sources(i);
    const P el = P()("sources", i);
    const std::string lbl = label("source", "sources", i, s.name());
    name(el, lbl, "source", s.name());
    bus(el, lbl, "bus", s.bus());
    if (s.has_v_ll_rms_v()) nonNegative(el, lbl, "v_ll_rms_V", s.v_ll_rms_v());
    positive(el, lbl, "f_Hz", s.f_hz());
    finite(el, lbl, "phase_deg", s.phase_deg());
    nonNegative(el, lbl, "r_ohm", s.r_ohm());
    nonNegative(el, lbl, "l_H", s.l_h());
    if (s.r_ohm() == 0 && s.l_h() == 0)
      add(el("r_ohm"),
          lbl + ": fields r_ohm and l_H are both 0 (an ideal source has no Norton form)");
  }
  for (int i = 0; i < c_.breakers_size(); ++i) {
    const auto& b = c_.breakers(i);
    const P el = P()("breakers", i);
    const std::string lbl = label("breaker", "breakers", i, b.name());
    name(el, lbl, "breaker", b.name());
    bus(el, lbl, "from", b.from());
    bus(el, lbl, "to", b.to());
    if (!b.from().empty() && b.from() == b.to())
      add(el("to"), lbl + ": fields from and to are the same bus '" + b.to() + "'");
    positive(el, lbl, "r_closed_ohm", b.r_closed_ohm());
    if (b.r_closed_ohm() > 0 && !(b.r_open_ohm() > b.r_closed_ohm()))
      add(el("r_open_ohm"), lbl + ": field r_open_ohm must be > r_closed_ohm = " +
                                num(b.r_closed_ohm()) + " (got " + num(b.r_open_ohm()) + ")");
  }
  for (int i = 0; i < c_.faults_size(); ++i) {
    const auto& f = c_.faults(i);
    const P el = P()("faults", i);
    const std::string lbl = label("fault", "faults", i, f.name());
    name(el, lbl, "fault", f.name());
    bus(el, lbl, "bus", f.bus());
    positive(el, lbl, "r_fault_ohm", f.r_fault_ohm());
    const std::size_t want = f.kind() == Fault::SLG                              ? 1
                             : (f.kind() == Fault::LL || f.kind() == Fault::LLG) ? 2
                                                                                 : 3;
    std::set<char> ph(f.phases().begin(), f.phases().end());
    const bool letters = std::all_of(f.phases().begin(), f.phases().end(),
                                     [](char ch) { return ch >= 'a' && ch <= 'c'; });
    if (f.phases().size() != want || ph.size() != want || !letters)
      add(el("phases"), lbl + ": field phases '" + f.phases() + "' does not fit kind " +
                            Fault::Kind_Name(f.kind()) + " (needs " + std::to_string(want) +
                            " distinct phases of a, b, c)");
  }
}

// Every island of buses needs a path to ground, or the nodal matrix is singular.
void Checker::connectivity() {
  std::map<std::string, int> index;
  for (const auto& b : c_.buses())
    if (!b.name().empty()) index.emplace(b.name(), static_cast<int>(index.size()));
  const int n = static_cast<int>(index.size());
  if (n == 0) return;
  std::vector<int> parent(n);
  for (int i = 0; i < n; ++i) parent[i] = i;
  auto find = [&](int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  auto id = [&](const std::string& b) {
    auto it = index.find(b);
    return it == index.end() ? -1 : it->second;
  };
  auto join = [&](const std::string& a, const std::string& b) {
    const int x = id(a), y = id(b);
    if (x >= 0 && y >= 0) parent[find(x)] = find(y);
  };
  std::vector<bool> grounded(n, false), touched(n, false);
  auto ground = [&](const std::string& b) {
    if (id(b) >= 0) grounded[id(b)] = touched[id(b)] = true;
  };
  auto touch = [&](const std::string& b) {
    if (id(b) >= 0) touched[id(b)] = true;
  };
  std::map<std::string, bool> type_shunt;
  for (const auto& t : c_.line_types()) type_shunt[t.name()] = t.c1_nf_per_km() > 0;
  for (const auto& l : c_.lines()) {
    join(l.from(), l.to());
    touch(l.from());
    touch(l.to());
    const bool shunt = l.line_type().empty() ? l.c1_nf_per_km() > 0 : type_shunt[l.line_type()];
    if (shunt) {
      ground(l.from());
      ground(l.to());
    }
  }
  for (const auto& b : c_.breakers()) {
    join(b.from(), b.to());
    touch(b.from());
    touch(b.to());
  }
  for (const auto& l : c_.loads()) {
    if (l.connection() == Load::STAR_GROUNDED)
      ground(l.bus());
    else
      touch(l.bus());
  }
  for (const auto& s : c_.sources()) ground(s.bus());
  for (const auto& i : c_.inverters()) ground(i.bus());
  for (const auto& f : c_.faults()) touch(f.bus());
  std::map<int, bool> island_grounded;
  for (int i = 0; i < n; ++i) island_grounded[find(i)] = island_grounded[find(i)] || grounded[i];
  std::map<int, std::vector<std::string>> floating;
  for (int i = 0; i < c_.buses_size(); ++i) {
    const auto& b = c_.buses(i);
    const int k = id(b.name());
    if (k < 0) continue;
    if (!touched[k]) {
      add(P()("buses", i),
          "bus '" + b.name() +
              "' is connected to nothing (its rows of the nodal matrix would be empty)");
    } else if (!island_grounded[find(k)]) {
      floating[find(k)].push_back(b.name());
    }
  }
  for (const auto& island : floating) {
    const std::vector<std::string>& buses = island.second;
    const std::string& first = buses.front();
    std::string list;
    for (const auto& b : buses) list += (list.empty() ? "'" : ", '") + b + "'";
    add(P()("buses",
            static_cast<int>(std::find_if(c_.buses().begin(), c_.buses().end(),
                                          [&](const Bus& b) { return b.name() == first; }) -
                             c_.buses().begin())),
        (buses.size() == 1 ? "bus " : "buses ") + list + (buses.size() == 1 ? " has" : " have") +
            " no path to ground (add a source, an inverter, a grounded load or line capacitance)");
  }
}

std::string Checker::approx(double x) {
  char text[32];
  std::snprintf(text, sizeof text, "%.4g", x);
  return text;
}

// An item whose companion impedance z is below net::kMinImpedanceOhmPerVolt times the peak
// phase voltage at its nodes has a current made of the node voltages' rounding.
void Checker::resolvable(const P& at, const std::string& lbl, const std::string& what,
                         double z_ohm, double v_peak_V, const std::string& fix) {
  const double z_min = net::kMinImpedanceOhmPerVolt * v_peak_V;
  if (!(z_ohm > 0) || !(v_peak_V > 0) || !(z_ohm < z_min)) return;  // 0, NaN: reported elsewhere
  add(at, lbl + ": " + what + " is " + approx(z_ohm) + " ohm at the network step, below " +
              approx(z_min) + " ohm, the smallest impedance whose current the solver resolves next to " +
              approx(v_peak_V) + " V peak phase voltage (" + num(net::kMinImpedanceOhmPerVolt) +
              " ohm per volt: the current is the voltage across the item over its impedance, and "
              "with the node voltages exact to a few 1e-16 of their size its rounding error is "
              "about 3e-16 V / z, 3e-6 A at the bound); " + fix);
}

// Values each in range that the models cannot compute to any accuracy (issue 12): an impedance
// so small next to its voltage that its current drowns in the rounding of the node voltages
// (net::kMinImpedanceOhmPerVolt), and a line whose zero and positive sequences are so far apart
// that the weaker drowns in the rounding of the stronger in the phase-domain matrices
// (net::kMaxSequenceRatio). The impedances are the companions the builders stamp (network.h
// lineSequences and loadLeg, PassiveBank::rlConductance and capacitorConductance), from the case
// values as cases/build.cpp passes them.
void Checker::conditioning() {
  const double dt = c_.solver().dt_s();
  const double f = c_.f_nominal_hz();
  if (!(dt > 0) || !(f > 0)) return;  // reported by solver()
  const double peak_per_ll = std::sqrt(2.0 / 3.0);  // peak phase voltage per line-to-line rms
  std::map<std::string, double> bus_peak;
  for (const auto& b : c_.buses())
    if (b.v_ll_rms_v() > 0) bus_peak[b.name()] = peak_per_ll * b.v_ll_rms_v();
  auto peak = [&](const std::string& bus) {
    const auto it = bus_peak.find(bus);
    return it == bus_peak.end() ? 0.0 : it->second;
  };
  auto rl = [&](double r_ohm, double l_H) {
    return 1.0 / net::PassiveBank::rlConductance(r_ohm, l_H, dt);
  };
  auto cap = [&](double c_F) { return 1.0 / net::PassiveBank::capacitorConductance(c_F, dt); };

  std::map<std::string, const LineType*> types;
  for (const auto& t : c_.line_types()) types[t.name()] = &t;
  for (int i = 0; i < c_.lines_size(); ++i) {
    const auto& l = c_.lines(i);
    const P el = P()("lines", i);
    const std::string lbl = label("line", "lines", i, l.name());
    const LineType* t = nullptr;
    if (!l.line_type().empty()) {
      const auto it = types.find(l.line_type());
      if (it == types.end()) continue;  // reported by network()
      t = it->second;
    }
    const net::LineParams p = toLineParams(l, t, f);  // as cases/build.cpp builds it
    if (!(p.r1_ohm >= 0 && p.l1_H >= 0 && p.r0_ohm >= 0 && p.l0_H >= 0 && p.c1_F >= 0 &&
          p.c0_F >= 0 && (p.r1_ohm > 0 || p.l1_H > 0)))
      continue;  // reported by network()
    const net::LineSequences s = net::lineSequences(p);
    const double v = std::max(peak(l.from()), peak(l.to()));
    const P at = t ? el("line_type") : el("r1_ohm_per_km");
    const double z1 = rl(s.positive.r_ohm, s.positive.l_H), z0 = rl(s.zero.r_ohm, s.zero.l_H);
    resolvable(at, lbl, "its positive-sequence series impedance (r1 + x1 / (pi f dt_s)) times length_km", z1, v,
               "raise r1_ohm_per_km, x1_ohm_per_km or length_km");
    if (p.r0_ohm != 0 || p.l0_H != 0)  // else the zero sequence is the positive one
      resolvable(at, lbl, "its zero-sequence series impedance (r0 + x0 / (pi f dt_s)) times length_km", z0, v,
                 "raise r0_ohm_per_km, x0_ohm_per_km or length_km");
    const double ratio = std::max(z0 / z1, z1 / z0);
    if (ratio > net::kMaxSequenceRatio)
      add(at, lbl + ": its zero- and positive-sequence series impedances at the network step (" +
                  approx(z0) + " and " + approx(z1) + " ohm) are a factor " + approx(ratio) +
                  " apart, more than " + num(net::kMaxSequenceRatio) +
                  " (the phase matrices hold both sequences, so the weaker one would be lost in "
                  "the rounding of the stronger; real lines and cables stay within a factor 100)");
    if (s.positive.c_F > 0) {
      // Half of the shunt capacitance at each end.
      const P at_c = t ? el("line_type") : el("c1_nF_per_km");
      resolvable(at_c, lbl, "the impedance of its positive-sequence shunt capacitance", cap(0.5 * s.positive.c_F), v,
                 "lower c1_nF_per_km or length_km");
      if (p.c0_F > 0)  // else the zero sequence is the positive one
        resolvable(at_c, lbl, "the impedance of its zero-sequence shunt capacitance", cap(0.5 * s.zero.c_F), v,
                   "lower c0_nF_per_km or length_km");
      const double c_ratio = std::max(s.zero.c_F / s.positive.c_F, s.positive.c_F / s.zero.c_F);
      if (c_ratio > net::kMaxSequenceRatio)
        add(at_c, lbl + ": its zero- and positive-sequence shunt capacitances (" +
                      approx(s.zero.c_F) + " and " + approx(s.positive.c_F) + " F) are a factor " +
                      approx(c_ratio) + " apart, more than " + num(net::kMaxSequenceRatio) +
                      " (the weaker sequence would be lost in the rounding of the stronger; real "
                      "lines and cables stay within a factor 10)");
    }
  }
  for (int i = 0; i < c_.loads_size(); ++i) {
    const auto& l = c_.loads(i);
    const P el = P()("loads", i);
    const std::string lbl = label("load", "loads", i, l.name());
    if (!(l.p_w() >= 0) || !(l.v_ll_rms_v() > 0) || (l.p_w() == 0 && l.q_var() == 0)) continue;
    // As cases/build.cpp makes the load.
    net::LoadParams p;
    p.p_W = l.p_w();
    p.q_var = l.q_var();
    p.v_ll_rms_V = l.v_ll_rms_v();
    p.f_Hz = f;
    p.connection = l.connection() == Load::DELTA           ? net::LoadConnection::kDelta
                   : l.connection() == Load::STAR_FLOATING ? net::LoadConnection::kStarFloating
                                                           : net::LoadConnection::kStarGrounded;
    p.arrangement = l.arrangement() == Load::SERIES ? net::LoadArrangement::kSeries
                                                    : net::LoadArrangement::kParallel;
    const net::LoadLeg leg = net::loadLeg(p);
    const double v = std::max(peak(l.bus()), peak_per_ll * l.v_ll_rms_v());
    const std::string fix = "lower p_W and q_var or raise v_ll_rms_V";
    if (p.arrangement == net::LoadArrangement::kParallel) {
      resolvable(el("p_W"), lbl, "its resistance per phase (from p_W at v_ll_rms_V)", leg.r_ohm, v, fix);
      if (leg.l_H > 0)
        resolvable(el("q_var"), lbl, "the impedance of its inductance per phase (from q_var at v_ll_rms_V)", rl(0.0, leg.l_H), v, fix);
    } else if (leg.c_F == 0) {
      resolvable(el("p_W"), lbl, "its series R-L impedance per phase (from p_W and q_var at v_ll_rms_V)", rl(leg.r_ohm, leg.l_H), v, fix);
    } else {
      resolvable(el("p_W"), lbl, "its resistance per phase (from p_W and q_var at v_ll_rms_V)", leg.r_ohm, v, fix);
    }
    if (leg.c_F > 0)
      resolvable(el("q_var"), lbl, "the impedance of its capacitance per phase (from q_var at v_ll_rms_V)", cap(leg.c_F), v, fix);
    if (l.neutral_r_ohm() > 0 && l.connection() == Load::STAR_GROUNDED)
      resolvable(el("neutral_r_ohm"), lbl, "field neutral_r_ohm", l.neutral_r_ohm(), v,
                 "raise neutral_r_ohm, or set 0 for a solidly grounded star");
  }
  for (int i = 0; i < c_.sources_size(); ++i) {
    const auto& s = c_.sources(i);
    if (!(s.r_ohm() >= 0) || !(s.l_h() >= 0)) continue;
    const double v = std::max(peak(s.bus()), peak_per_ll * s.v_ll_rms_v());
    resolvable(P()("sources", i)("r_ohm"), label("source", "sources", i, s.name()),
               "its impedance r_ohm + 2 l_H / dt_s", rl(s.r_ohm(), s.l_h()), v,
               "raise r_ohm or l_H");
  }
  for (int i = 0; i < c_.breakers_size(); ++i) {
    const auto& b = c_.breakers(i);
    resolvable(P()("breakers", i)("r_closed_ohm"), label("breaker", "breakers", i, b.name()),
               "field r_closed_ohm", b.r_closed_ohm(), std::max(peak(b.from()), peak(b.to())),
               "raise r_closed_ohm");
  }
  for (int i = 0; i < c_.faults_size(); ++i) {
    const auto& f = c_.faults(i);
    resolvable(P()("faults", i)("r_fault_ohm"), label("fault", "faults", i, f.name()),
               "field r_fault_ohm", f.r_fault_ohm(), peak(f.bus()), "raise r_fault_ohm");
  }
}

// The solver starts one worker thread per thread asked for (network/executor.h) the first time
// work is split: tens of thousands fail to start (std::system_error, "Resource temporarily
// unavailable", after the run has begun), and beyond the machine's cores they only spin.
void Checker::threads() {
  constexpr int kMaxThreads = 1024;
  const int n = c_.solver().threads();
  if (n > kMaxThreads)
    add(P()("solver")("threads"), "solver: field threads = " + std::to_string(n) +
                                      " is more than " + std::to_string(kMaxThreads) +
                                      " (one worker thread each; more than the machine's cores "
                                      "only wait for one another)");
}

void Checker::inverters() {
  for (int i = 0; i < c_.inverters_size(); ++i) {
    const auto& m = c_.inverters(i);
    const P el = P()("inverters", i);
    const std::string lbl = label("inverter", "inverters", i, m.name());
    name(el, lbl, "inverter", m.name());
    bus(el, lbl, "bus", m.bus());
    if (m.name().empty() || m.bus().empty()) continue;  // reported above, in the case's words
    ProblemList list;
    inv::validate(toInverterParams(m), c_.solver().dt_s(), list);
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
      add(at, problem);
    }
  }
}

void Checker::outerLoops() {
  for (const auto& p : validateOuterLoops(c_)) {
    P at = p.inverter >= 0 ? P()("inverters", p.inverter)(p.block.c_str()) : P()(p.block.c_str());
    const pb::Descriptor* d = p.inverter >= 0  ? OuterLoop::descriptor()
                              : p.block == "pcc" ? Pcc::descriptor()
                                                 : Secondary::descriptor();
    P candidate = at;
    bool found = !p.field.empty();
    for (const auto& part : split(p.field, '.')) {
      const auto* f = d ? d->FindFieldByName(part) : nullptr;
      if (!f) {
        found = false;
        break;
      }
      candidate = candidate(part.c_str());
      d = f->message_type();
    }
    add(found ? candidate : at, p.message);
  }
}

void Checker::events() {
  const double t_end = c_.solver().t_end_s();
  const double half_step = 0.5 * std::max(c_.solver().dt_s(), 0.0);
  for (int i = 0; i < c_.events_size(); ++i) {
    const auto& e = c_.events(i);
    const P el = P()("events", i);
    const std::string lbl =
        "events[" + std::to_string(i) + "]" + (e.label().empty() ? "" : " ('" + e.label() + "')");
    if (!(e.t_s() >= 0 && e.t_s() <= t_end + half_step))
      add(el("t_s"), lbl + ": field t_s must be in [0, t_end_s = " + num(t_end) + "] (got " +
                         num(e.t_s()) + ")");
    auto ref = [&](const char* field, const std::string& target, const char* kind, bool exists,
                   const std::string& list) {
      if (exists) return;
      std::string also;
      if (names_.count(target)) also = " ('" + target + "' is a " + names_.at(target).first + ")";
      add(el(field), lbl + ": field " + field + ": no " + kind + " '" + target + "'" + also + " (" +
                         kind + "s: " + list + ")");
    };
    switch (e.action_case()) {
      case Event::ACTION_NOT_SET:
        add(el, lbl +
                    ": no action (set one of source, load_on, load_off, breaker_open, "
                    "breaker_close, fault_apply, "
                    "fault_clear, dc_step, dc_ramp, reference)");
        break;
      case Event::kSource: {
        const auto& s = e.source();
        const P a = el("source");
        ref("source", s.source(), "source", hasName(c_.sources(), s.source()),
            nameList(c_.sources()));
        if (!s.has_v_ll_rms_v() && !s.has_f_hz() && !s.has_phase_deg())
          add(a, lbl + ": field source: set at least one of v_ll_rms_V, f_Hz, phase_deg");
        if (s.has_v_ll_rms_v()) nonNegative(a, lbl + ": source", "v_ll_rms_V", s.v_ll_rms_v());
        if (s.has_f_hz()) positive(a, lbl + ": source", "f_Hz", s.f_hz());
        if (s.has_phase_deg()) finite(a, lbl + ": source", "phase_deg", s.phase_deg());
        break;
      }
      case Event::kLoadOn:
        ref("load_on", e.load_on(), "load", hasName(c_.loads(), e.load_on()), nameList(c_.loads()));
        break;
      case Event::kLoadOff:
        ref("load_off", e.load_off(), "load", hasName(c_.loads(), e.load_off()),
            nameList(c_.loads()));
        break;
      case Event::kBreakerOpen:
        ref("breaker_open", e.breaker_open(), "breaker", hasName(c_.breakers(), e.breaker_open()),
            nameList(c_.breakers()));
        break;
      case Event::kBreakerClose:
        ref("breaker_close", e.breaker_close(), "breaker",
            hasName(c_.breakers(), e.breaker_close()), nameList(c_.breakers()));
        break;
      case Event::kFaultApply:
        ref("fault_apply", e.fault_apply(), "fault", hasName(c_.faults(), e.fault_apply()),
            nameList(c_.faults()));
        break;
      case Event::kFaultClear:
        ref("fault_clear", e.fault_clear(), "fault", hasName(c_.faults(), e.fault_clear()),
            nameList(c_.faults()));
        break;
      case Event::kDcStep: {
        const auto& d = e.dc_step();
        const P a = el("dc_step");
        if (!hasName(c_.inverters(), d.inverter()))
          add(a("inverter"), lbl + ": dc_step: field inverter: no inverter '" + d.inverter() +
                                 "' (inverters: " + nameList(c_.inverters()) + ")");
        positive(a, lbl + ": dc_step", "v_dc_V", d.v_dc_v());
        break;
      }
      case Event::kDcRamp: {
        const auto& d = e.dc_ramp();
        const P a = el("dc_ramp");
        if (!hasName(c_.inverters(), d.inverter()))
          add(a("inverter"), lbl + ": dc_ramp: field inverter: no inverter '" + d.inverter() +
                                 "' (inverters: " + nameList(c_.inverters()) + ")");
        positive(a, lbl + ": dc_ramp", "v_dc_V", d.v_dc_v());
        positive(a, lbl + ": dc_ramp", "duration_s", d.duration_s());
        break;
      }
      case Event::kReference: {
        const auto& r = e.reference();
        const P a = el("reference");
        if (!hasName(c_.inverters(), r.inverter()))
          add(a("inverter"), lbl + ": reference: field inverter: no inverter '" + r.inverter() +
                                 "' (inverters: " + nameList(c_.inverters()) + ")");
        if (!r.has_v_rms_v() && !r.has_f_hz() && !r.has_phase_deg())
          add(a, lbl + ": field reference: set at least one of v_rms_V, f_Hz, phase_deg");
        if (r.has_v_rms_v()) nonNegative(a, lbl + ": reference", "v_rms_V", r.v_rms_v());
        if (r.has_f_hz()) positive(a, lbl + ": reference", "f_Hz", r.f_hz());
        if (r.has_phase_deg()) finite(a, lbl + ": reference", "phase_deg", r.phase_deg());
        break;
      }
    }
  }
}

void Checker::windows() {
  const double t_end = c_.solver().t_end_s();
  const double half_step = 0.5 * std::max(c_.solver().dt_s(), 0.0);
  std::set<std::string> seen;
  for (int i = 0; i < c_.windows_size(); ++i) {
    const auto& w = c_.windows(i);
    const P el = P()("windows", i);
    const std::string lbl = label("window", "windows", i, w.name());
    if (w.name().empty())
      add(el, lbl + ": field name must be set");
    else if (!seen.insert(w.name()).second)
      add(el("name"), lbl + ": field name is already used by another window");
    if (!(w.t0_s() >= 0))
      add(el("t0_s"), lbl + ": field t0_s must be >= 0 (got " + num(w.t0_s()) + ")");
    if (!(w.t1_s() > w.t0_s()))
      add(el("t1_s"),
          lbl + ": field t1_s must be > t0_s = " + num(w.t0_s()) + " (got " + num(w.t1_s()) + ")");
    else if (w.t1_s() > t_end + half_step)
      add(el("t1_s"),
          lbl + ": field t1_s must be <= t_end_s = " + num(t_end) + " (got " + num(w.t1_s()) + ")");
    if (w.has_band_v()) positive(el, lbl, "band_V", w.band_v());
    // RoCoF is the largest change of f over rocof_window_s inside the window (metrics.h); it is
    // null for a window shorter than that or shorter than one step.
    if (!(w.rocof_window_s() > 0))
      add(el("rocof_window_s"),
          lbl + ": field rocof_window_s must be > 0 (got " + num(w.rocof_window_s()) + ")");
    for (int k = 0; k < w.elements_size(); ++k) {
      const std::string& e = w.elements(k);
      if (!hasName(c_.buses(), e) && !hasName(c_.inverters(), e))
        add(el("elements", k), lbl + ": field elements: '" + e + "' is not a bus or an inverter");
    }
  }
}

void Checker::comtrade() {
  if (!c_.has_comtrade()) return;
  const auto& ct = c_.comtrade();
  const P el = P()("comtrade");
  if (ct.revision() != 1999 && ct.revision() != 2013)
    add(el("revision"), "comtrade: field revision must be 1999 or 2013 (got " +
                            std::to_string(ct.revision()) + ")");
  if (ct.revision() == 1999 &&
      (ct.format() == Comtrade::BINARY32 || ct.format() == Comtrade::FLOAT32))
    add(el("format"), "comtrade: field format " + Comtrade::Format_Name(ct.format()) +
                          " needs revision 2013 (1999 knows ASCII and BINARY)");
  if (ct.record_every() < 1)
    add(el("record_every"), "comtrade: field record_every must be >= 1 (got " +
                                std::to_string(ct.record_every()) + ")");
  if (const std::string why = outputNameProblem(ct.path(), true, 1024); !why.empty())
    add(el("path"), "comtrade: field path '" + printable(ct.path()) + "' " + why +
                        " (it is a file name, or folders and a file name, inside the output "
                        "folder)");
  if (ct.channels_size() == 0 && c_.probes_size() == 0)
    add(el("channels"), "comtrade: no channels and no probes to record");
  std::vector<std::pair<int, std::string>> problems;
  parseProbeList(c_, ct.channels(), "comtrade.channels", &problems);
  for (const auto& [k, p] : problems) add(el("channels", k), p);
}

// Every number of the case: finite, and 0 or within [1e-30, 1e30] in magnitude, so no product
// or determinant of them over- or underflows into an assertion or a silent Inf in the matrix.
void Checker::ranges(const pb::Message& m, FieldPath& path) {
  std::vector<const pb::FieldDescriptor*> fields;
  const auto* r = m.GetReflection();
  r->ListFields(m, &fields);
  for (const auto* f : fields) {
    const int n = f->is_repeated() ? r->FieldSize(m, f) : 1;
    for (int i = 0; i < n; ++i) {
      path.push_back({f, f->is_repeated() ? i : -1});
      if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE) {
        ranges(f->is_repeated() ? r->GetRepeatedMessage(m, f, i) : r->GetMessage(m, f), path);
      } else if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_DOUBLE ||
                 f->cpp_type() == pb::FieldDescriptor::CPPTYPE_FLOAT) {
        const double v =
            f->cpp_type() == pb::FieldDescriptor::CPPTYPE_DOUBLE
                ? (f->is_repeated() ? r->GetRepeatedDouble(m, f, i) : r->GetDouble(m, f))
                : (f->is_repeated() ? r->GetRepeatedFloat(m, f, i) : r->GetFloat(m, f));
        if (!std::isfinite(v))
          problems_.push_back(s_.where(path) + ": " + pathText(path) + " must be finite (got " +
                              num(v) + ")");
        else if (v != 0 && (std::abs(v) < 1e-30 || std::abs(v) > 1e30))
          problems_.push_back(s_.where(path) + ": " + pathText(path) + " = " + num(v) +
                              " is out of range (a value is 0 or between 1e-30 and 1e30 in "
                              "magnitude)");
      }
      path.pop_back();
    }
  }
}

std::vector<std::string> Checker::run() {
  {
    FieldPath path;
    ranges(c_, path);
  }
  // A value that is not finite or out of range would make every check that uses it (steps, event
  // times against t_end_s, ...) report other fields falsely: report those values alone.
  if (!problems_.empty()) return problems_;
  metadata();
  solver();
  network();
  inverters();
  outerLoops();
  connectivity();
  conditioning();
  threads();
  events();
  windows();
  {
    std::vector<std::pair<int, std::string>> problems;
    parseProbeList(c_, c_.probes(), "probes", &problems);
    for (const auto& [k, p] : problems) add(P()("probes", k), p);
  }
  comtrade();
  return problems_;
}

}  // namespace

std::vector<std::string> validate(const Case& spec, const SourceMap& sources) {
  return Checker(spec, sources).run();
}

// ---------------------------------------------------------------------------------------------
// Loading

std::string printCase(const Case& spec, const std::vector<std::string>& overrides,
                      const std::string& origin) {
  std::string text;
  pb::TextFormat::Printer printer;
  printer.SetUseShortRepeatedPrimitives(false);
  printer.PrintToString(spec, &text);
  // Comment lines end at a newline: control characters in the origin or an override would end
  // them early and break the file, so they are written as \xNN.
  std::string header = "# Case as run by microgrid: " + printable(origin) + "\n";
  for (const auto& o : overrides) header += "#   --set " + printable(o) + "\n";
  header += "# Defaults are filled in; `microgrid run` on this file repeats the run.\n";
  return header + text;
}

LoadedCase loadCaseText(std::string_view text, const std::string& display_name,
                        const std::vector<std::string>& overrides,
                        const std::string& default_name) {
  LoadedCase out;
  out.sources.file = display_name;
  out.spec = parseCase(text, out.sources);
  std::vector<std::string> problems;
  for (const auto& o : overrides) {
    try {
      FieldPath p = applyOverride(out.spec, o);
      out.sources.overridden(std::move(p), o);
      out.overrides.push_back(o);
    } catch (const InputError& e) {
      problems.push_back(e.what());
    }
  }
  fillDefaults(out.spec, default_name);
  const auto found = validate(out.spec, out.sources);
  problems.insert(problems.end(), found.begin(), found.end());
  if (!problems.empty()) throw InputError(problems);
  return out;
}

std::string readInputFile(const std::string& path, const std::string& what) {
  // stat before open: opening a FIFO would block, and /dev/zero never ends.
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0)
    throw InputError("cannot read " + what + " '" + path + "': " +
                     (errno == ENOENT ? std::string("no such file") : std::strerror(errno)));
  if (S_ISDIR(st.st_mode))
    throw InputError("cannot read " + what + " '" + path + "': it is a folder, not a file");
  if (!S_ISREG(st.st_mode))
    throw InputError("cannot read " + what + " '" + path +
                     "': it is not a regular file (a device, a pipe or a socket)");
  auto tooLarge = [&](const std::string& size) {
    return InputError("cannot read " + what + " '" + path + "': it is " + size +
                      " bytes long, more than the " + std::to_string(kMaxInputBytes >> 20) +
                      " MiB an input file may have (a generated 10000-inverter feeder is 3.7 MB)");
  };
  if (static_cast<std::uint64_t>(st.st_size) > kMaxInputBytes)
    throw tooLarge(std::to_string(st.st_size));
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw InputError("cannot read " + what + " '" + path + "': " + std::strerror(errno));
  std::string text;
  char buffer[1 << 16];
  std::size_t n = 0;
  // Bounded even if the file grows while it is read.
  while ((n = std::fread(buffer, 1, sizeof buffer, f)) > 0 && text.size() <= kMaxInputBytes)
    text.append(buffer, n);
  const bool failed = std::ferror(f) != 0;
  std::fclose(f);
  if (failed) throw InputError("cannot read " + what + " '" + path + "': read error");
  if (text.size() > kMaxInputBytes) throw tooLarge("more than " + std::to_string(kMaxInputBytes));
  return text;
}

LoadedCase loadCaseFile(const std::string& path, const std::vector<std::string>& overrides) {
  const std::string text = readInputFile(path, "case file");
  LoadedCase c =
      loadCaseText(text, path, overrides, std::filesystem::path(path).stem().string());
  c.path = path;
  return c;
}

LoadedCase loadDefaultCase(const std::vector<std::string>& overrides) {
  return loadCaseText(kDefaultCaseText, "<default case>", overrides, "default");
}

}  // namespace mg::cases
