#include "cases/case_loader.h"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <numbers>
#include <set>
#include <sstream>

#include <google/protobuf/io/tokenizer.h>
#include <google/protobuf/io/zero_copy_stream_impl_lite.h>

#include "cases/checker.h"
#include "cases/default_case.h"
#include "cases/inverter_params.h"
#include "cases/json.h"
#include "cases/kinds.h"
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

bool SourceMap::isOverridden(const FieldPath& path) const {
  return std::any_of(overrides_.begin(), overrides_.end(),
                     [&](const auto& o) { return o.first == path; });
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

CaseDefaults::CaseDefaults(const Case& c) {
  for (const auto& b : c.buses()) bus_v_.emplace(b.name(), b.v_ll_rms_v());
}

double CaseDefaults::busVoltage(const std::string& bus) const {
  const auto it = bus_v_.find(bus);
  return it == bus_v_.end() ? 0.0 : it->second;
}

void fillDefaults(Case& c, const std::string& default_name) {
  if (c.metadata().name().empty()) c.mutable_metadata()->set_name(default_name);
  if (!c.has_f_nominal_hz()) c.set_f_nominal_hz(50.0);
  auto* s = c.mutable_solver();
  if (!s->has_record_every()) s->set_record_every(1);
  if (!s->has_threads()) s->set_threads(1);
  if (!s->has_damp_discontinuities()) s->set_damp_discontinuities(true);
  if (!s->has_voltage_limit_pu()) s->set_voltage_limit_pu(10.0);
  // FLAT stays unset (it is the zero value), so that the case as run of a FLAT case is the one
  // it was before solver.init existed.
  if (!s->has_init() && (hasOuterLoops(c) || c.sources_size() > 0) &&
      (!c.has_pcc() || pccClosedAtStart(c)) && !c.has_secondary())
    s->set_init(Solver::STEADY_STATE);

  const CaseDefaults defaults(c);
  for (const ElementKind* k : elementKinds())
    if (k->fill) k->fill(c, defaults);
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
// Names

bool validElementName(std::string_view name) {
  if (name.empty()) return false;
  return std::all_of(name.begin(), name.end(), [](char ch) {
    return (ch >= 'A' && ch <= 'Z') || (ch >= 'a' && ch <= 'z') || (ch >= '0' && ch <= '9') ||
           ch == '_';
  });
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
                        const std::vector<std::string>& overrides, const std::string& default_name,
                        const std::vector<std::string>* probes) {
  LoadedCase out;
  out.sources.file = display_name;
  out.spec = parseCase(text, out.sources);
  std::vector<std::string> problems;
  for (const auto& o : overrides) {
    try {
      for (FieldPath& p : applyOverrides(out.spec, o)) out.sources.overridden(std::move(p), o);
      out.overrides.push_back(o);
    } catch (const InputError& e) {
      problems.push_back(e.what());
    }
  }
  if (probes != nullptr) {
    out.spec.clear_probes();
    const auto* field = Case::descriptor()->FindFieldByName("probes");
    for (const std::string& p : *probes) {
      const int i = out.spec.probes_size();
      *out.spec.add_probes() = p;
      out.sources.overridden({FieldRef{field, i}}, "probes[" + std::to_string(i) + "]=" + p);
    }
  }
  fillDefaults(out.spec, default_name);
  const auto found = validate(out.spec, out.sources);
  problems.insert(problems.end(), found.begin(), found.end());
  if (!problems.empty()) throw InputError(problems);
  if (tEndOverridden(out.sources)) out.shortening = shorten(out.spec);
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
  LoadedCase c = loadCaseText(text, path, overrides, std::filesystem::path(path).stem().string());
  c.path = path;
  return c;
}

LoadedCase loadDefaultCase(const std::vector<std::string>& overrides) {
  return loadCaseText(kDefaultCaseText, "<default case>", overrides, "default");
}

}  // namespace mg::cases
