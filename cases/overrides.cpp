#include "cases/overrides.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <optional>

#include "core/error.h"

namespace mg::cases {

namespace pb = google::protobuf;

namespace {

std::string fieldList(const pb::Descriptor* d) {
  std::string s;
  for (int i = 0; i < d->field_count(); ++i) s += (i ? ", " : "") + d->field(i)->name();
  return s;
}

std::string enumList(const pb::EnumDescriptor* e) {
  std::string s;
  for (int i = 0; i < e->value_count(); ++i) s += (i ? ", " : "") + e->value(i)->name();
  return s;
}

bool equalNoCase(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(a[i])) !=
        std::tolower(static_cast<unsigned char>(b[i])))
      return false;
  return true;
}

std::optional<double> parseDouble(const std::string& s) {
  if (s.empty() || std::isspace(static_cast<unsigned char>(s[0]))) return std::nullopt;
  char* end = nullptr;
  errno = 0;
  const double x = std::strtod(s.c_str(), &end);
  if (end != s.c_str() + s.size() || errno == ERANGE) return std::nullopt;
  return x;
}

// A number that strtod reads whole but cannot hold (1e-400, 1e-320, 1e400).
bool isOutOfRangeNumber(const std::string& s) {
  if (s.empty() || std::isspace(static_cast<unsigned char>(s[0]))) return false;
  char* end = nullptr;
  errno = 0;
  (void)std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size() && errno == ERANGE;
}

std::optional<long long> parseInteger(const std::string& s) {
  if (s.empty() || std::isspace(static_cast<unsigned char>(s[0]))) return std::nullopt;
  char* end = nullptr;
  errno = 0;
  const long long x = std::strtoll(s.c_str(), &end, 10);
  if (end != s.c_str() + s.size() || errno == ERANGE) return std::nullopt;
  return x;
}

std::optional<unsigned long long> parseUnsigned(const std::string& s) {
  if (s.empty() || s[0] == '-' || std::isspace(static_cast<unsigned char>(s[0])))
    return std::nullopt;
  char* end = nullptr;
  errno = 0;
  const unsigned long long x = std::strtoull(s.c_str(), &end, 10);
  if (end != s.c_str() + s.size() || errno == ERANGE) return std::nullopt;
  return x;
}

struct Segment {
  std::string name;
  bool has_selector = false;
  std::string selector;
};

// The assignment being applied: every problem is reported as "--set 'PATH=VALUE': ...".
struct Assignment {
  std::string_view text;
  [[noreturn]] void fail(const std::string& what) const {
    throw InputError("--set '" + std::string(text) + "': " + what);
  }
};

// PATH and VALUE: the '=' that separates them is the first one outside brackets; one pair of
// surrounding double quotes is removed from VALUE.
std::pair<std::string_view, std::string> splitAssignment(const Assignment& a) {
  std::size_t eq = std::string_view::npos;
  int depth = 0;
  for (std::size_t i = 0; i < a.text.size(); ++i) {
    if (a.text[i] == '[') ++depth;
    if (a.text[i] == ']') --depth;
    if (a.text[i] == '=' && depth == 0) {
      eq = i;
      break;
    }
  }
  if (eq == std::string_view::npos && depth > 0) a.fail("missing ']' in the path");
  if (eq == std::string_view::npos) a.fail("expected PATH=VALUE, e.g. solver.dt_s=2e-6");
  std::string value(a.text.substr(eq + 1));
  if (value.size() >= 2 && value.front() == '"' && value.back() == '"')
    value = value.substr(1, value.size() - 2);
  return {a.text.substr(0, eq), value};
}

// "loads[ld1].p_W" -> {loads, [ld1]}, {p_W}.
std::vector<Segment> parseSegments(const Assignment& a, std::string_view path) {
  std::vector<Segment> segments;
  for (std::size_t i = 0; i <= path.size();) {
    Segment seg;
    const std::size_t stop = path.find_first_of(".[", i);
    seg.name = std::string(
        path.substr(i, stop == std::string_view::npos ? std::string_view::npos : stop - i));
    if (seg.name.empty()) a.fail("empty field name in the path");
    i = stop == std::string_view::npos ? path.size() : stop;
    if (i < path.size() && path[i] == '[') {
      const std::size_t close = path.find(']', i);
      if (close == std::string_view::npos) a.fail("missing ']' in the path");
      seg.has_selector = true;
      seg.selector = std::string(path.substr(i + 1, close - i - 1));
      i = close + 1;
    }
    segments.push_back(std::move(seg));
    if (i >= path.size()) break;
    if (path[i] != '.') a.fail("expected '.' after ']' in the path");
    ++i;
  }
  return segments;
}

// The element of the repeated message field `f` whose string field KEY (default name) is the
// selector's value: [ld1], [name=ld1].
int elementByKey(const Assignment& a, const pb::Message& msg, const pb::FieldDescriptor* f,
                 const Segment& seg, const std::string& here) {
  const pb::Reflection* r = msg.GetReflection();
  const std::size_t sel_eq = seg.selector.find('=');
  const std::string key = sel_eq == std::string::npos ? "name" : seg.selector.substr(0, sel_eq);
  const std::string want =
      sel_eq == std::string::npos ? seg.selector : seg.selector.substr(sel_eq + 1);
  const pb::FieldDescriptor* kf = f->message_type()->FindFieldByName(key);
  if (!kf || kf->is_repeated() || kf->cpp_type() != pb::FieldDescriptor::CPPTYPE_STRING)
    a.fail("cannot select " + here + " by '" + key + "': not a string field of its elements");
  std::string names;
  int index = -1;
  const int size = r->FieldSize(msg, f);
  for (int k = 0; k < size && index < 0; ++k) {
    const pb::Message& element = r->GetRepeatedMessage(msg, f, k);
    const std::string v = element.GetReflection()->GetString(element, kf);
    if (v == want) index = k;
    names += (k ? ", " : "") + v;
  }
  if (index < 0)
    a.fail("no element of " + here + " with " + key + " '" + want + "' (" + key +
           "s: " + (names.empty() ? "none" : names) + ")");
  return index;
}

// The element a selector picks in the repeated field `f`: [0], [+] (one past the end: appended),
// [NAME] or [KEY=VALUE].
int selectElement(const Assignment& a, const pb::Message& msg, const pb::FieldDescriptor* f,
                  const Segment& seg, const std::string& here) {
  const bool is_message = f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE;
  if (!seg.has_selector)
    a.fail(here + " is a list: select an element, e.g. " + seg.name + "[0]" +
           (is_message && f->message_type()->FindFieldByName("name") ? " or " + seg.name + "[NAME]"
                                                                     : ""));
  const int size = msg.GetReflection()->FieldSize(msg, f);
  if (seg.selector == "*")
    a.fail("[*] stands for every element of " + here + "; it is expanded by applyOverrides");
  if (seg.selector == "+") {
    if (is_message)
      a.fail("[+] appends to lists of values only; " + here + " is a list of messages");
    return size;
  }
  if (auto k = parseInteger(seg.selector)) {
    if (*k < 0 || *k >= size)
      a.fail(here + " has " + std::to_string(size) + " element" + (size == 1 ? "" : "s") +
             "; no [" + seg.selector + "] (indices start at 0)");
    return static_cast<int>(*k);
  }
  if (!is_message) a.fail(here + " is a list of values: select by index, e.g. " + seg.name + "[0]");
  return elementByKey(a, msg, f, seg, here);
}

// Where a value goes: field `f` of `msg`, appended, at `index` of a repeated field, or singular.
struct Target {
  pb::Message* msg;
  const pb::FieldDescriptor* f;
  int index;
  bool append;
};

template <typename T>
using Adder = void (pb::Reflection::*)(pb::Message*, const pb::FieldDescriptor*, T) const;
template <typename T>
using RepeatedSetter = void (pb::Reflection::*)(pb::Message*, const pb::FieldDescriptor*, int,
                                                T) const;

template <typename T>
void store(const Target& t, T x, Adder<T> add, RepeatedSetter<T> set_repeated, Adder<T> set) {
  const pb::Reflection* r = t.msg->GetReflection();
  if (t.append)
    (r->*add)(t.msg, t.f, x);
  else if (t.f->is_repeated())
    (r->*set_repeated)(t.msg, t.f, t.index, x);
  else
    (r->*set)(t.msg, t.f, x);
}

using pb::Reflection;
using CppType = pb::FieldDescriptor::CppType;

// One typed field being set: the assignment, the field's path as written and the value text.
struct Setting {
  const Assignment& a;
  const Target& t;
  const std::string& shown;
  const std::string& value;
  [[noreturn]] void bad(const std::string& expects) const {
    a.fail("field " + shown + " expects " + expects + ", got '" + value + "'");
  }
};

void setFloating(const Setting& s) {
  const auto x = parseDouble(s.value);
  if (!x && isOutOfRangeNumber(s.value))
    s.a.fail("field " + s.shown + " = " + s.value +
             " is out of range (a value is 0 or between 1e-30 and 1e30 in magnitude)");
  if (!x) s.bad("a number");
  if (s.t.f->cpp_type() == CppType::CPPTYPE_DOUBLE)
    store<double>(s.t, *x, &Reflection::AddDouble, &Reflection::SetRepeatedDouble,
                  &Reflection::SetDouble);
  else
    store<float>(s.t, static_cast<float>(*x), &Reflection::AddFloat, &Reflection::SetRepeatedFloat,
                 &Reflection::SetFloat);
}

void setSigned(const Setting& s) {
  const auto x = parseInteger(s.value);
  const bool is32 = s.t.f->cpp_type() == CppType::CPPTYPE_INT32;
  if (!x || (is32 && (*x < std::numeric_limits<std::int32_t>::min() ||
                      *x > std::numeric_limits<std::int32_t>::max())))
    s.bad(is32 ? "a whole number (int32)" : "a whole number (int64)");
  if (is32)
    store<std::int32_t>(s.t, static_cast<std::int32_t>(*x), &Reflection::AddInt32,
                        &Reflection::SetRepeatedInt32, &Reflection::SetInt32);
  else
    store<std::int64_t>(s.t, static_cast<std::int64_t>(*x), &Reflection::AddInt64,
                        &Reflection::SetRepeatedInt64, &Reflection::SetInt64);
}

void setUnsigned(const Setting& s) {
  const auto x = parseUnsigned(s.value);
  const bool is32 = s.t.f->cpp_type() == CppType::CPPTYPE_UINT32;
  if (!x || (is32 && *x > std::numeric_limits<std::uint32_t>::max()))
    s.bad(is32 ? "a whole number >= 0 (uint32)" : "a whole number >= 0 (uint64)");
  if (is32)
    store<std::uint32_t>(s.t, static_cast<std::uint32_t>(*x), &Reflection::AddUInt32,
                         &Reflection::SetRepeatedUInt32, &Reflection::SetUInt32);
  else
    store<std::uint64_t>(s.t, static_cast<std::uint64_t>(*x), &Reflection::AddUInt64,
                         &Reflection::SetRepeatedUInt64, &Reflection::SetUInt64);
}

void setBool(const Setting& s) {
  bool b = false;
  if (s.value == "true" || s.value == "1")
    b = true;
  else if (s.value != "false" && s.value != "0")
    s.bad("true or false");
  store<bool>(s.t, b, &Reflection::AddBool, &Reflection::SetRepeatedBool, &Reflection::SetBool);
}

// By name (any case) or number.
void setEnum(const Setting& s) {
  const pb::EnumDescriptor* e = s.t.f->enum_type();
  const pb::EnumValueDescriptor* v = nullptr;
  for (int k = 0; k < e->value_count() && !v; ++k)
    if (equalNoCase(e->value(k)->name(), s.value)) v = e->value(k);
  if (!v) {
    if (auto n = parseInteger(s.value);
        n && *n >= std::numeric_limits<int>::min() && *n <= std::numeric_limits<int>::max())
      v = e->FindValueByNumber(static_cast<int>(*n));
  }
  if (!v) s.bad("one of " + enumList(e));
  store<const pb::EnumValueDescriptor*>(s.t, v, &Reflection::AddEnum, &Reflection::SetRepeatedEnum,
                                        &Reflection::SetEnum);
}

void setString(const Setting& s) {
  store<std::string>(s.t, s.value, &Reflection::AddString, &Reflection::SetRepeatedString,
                     &Reflection::SetString);
}

// Reads `value` as the field's type and stores it.
void setValue(const Setting& s) {
  using Setter = void (*)(const Setting&);
  static const std::pair<CppType, Setter> kSetters[] = {
      {CppType::CPPTYPE_DOUBLE, setFloating}, {CppType::CPPTYPE_FLOAT, setFloating},
      {CppType::CPPTYPE_INT32, setSigned},    {CppType::CPPTYPE_INT64, setSigned},
      {CppType::CPPTYPE_UINT32, setUnsigned}, {CppType::CPPTYPE_UINT64, setUnsigned},
      {CppType::CPPTYPE_BOOL, setBool},       {CppType::CPPTYPE_ENUM, setEnum},
      {CppType::CPPTYPE_STRING, setString},
  };
  for (const auto& [type, setter] : kSetters)
    if (type == s.t.f->cpp_type()) return setter(s);
  MG_ASSERT(false);  // a message is descended into, never set
}

}  // namespace

std::string pathText(const FieldPath& path) {
  std::string s;
  for (const auto& ref : path) {
    if (!s.empty()) s += '.';
    s += ref.field->name();
    if (ref.index >= 0) s += "[" + std::to_string(ref.index) + "]";
  }
  return s;
}

namespace {

// The path of `segments` as text, segment `s`'s selector replaced by `selector`.
std::string segmentsText(const std::vector<Segment>& segments, std::size_t s,
                         const std::string& selector) {
  std::string text;
  for (std::size_t k = 0; k < segments.size(); ++k) {
    text += (k ? "." : "") + segments[k].name;
    if (segments[k].has_selector) text += "[" + (k == s ? selector : segments[k].selector) + "]";
  }
  return text;
}

// The assignments that `[*]` in segment `s` (of the repeated field `f` of `msg`) stands for: one
// per element, [*] replaced by its index; none matched is an error.
std::vector<std::string> expandWildcard(const Assignment& a, const pb::Message& msg,
                                        const pb::FieldDescriptor* f,
                                        const std::vector<Segment>& segments, std::size_t s,
                                        std::string_view raw_value, const std::string& here) {
  const int size = msg.GetReflection()->FieldSize(msg, f);
  if (size == 0) a.fail("[*] matches nothing: " + here + " has no elements");
  std::vector<std::string> out;
  for (int k = 0; k < size; ++k)
    out.push_back(segmentsText(segments, s, std::to_string(k)) + "=" + std::string(raw_value));
  return out;
}

}  // namespace

std::vector<FieldPath> applyOverrides(pb::Message& root, std::string_view assignment) {
  const Assignment a{assignment};
  const auto split = splitAssignment(a);
  const std::string_view path = split.first;
  const std::vector<Segment> segments = parseSegments(a, path);
  const std::string_view raw_value = assignment.substr(path.size() + 1);
  // Descend to the first [*]: its list's size says what it stands for.
  pb::Message* msg = &root;
  std::string done;
  for (std::size_t s = 0; s < segments.size(); ++s) {
    const pb::FieldDescriptor* f = msg->GetDescriptor()->FindFieldByName(segments[s].name);
    if (!f) break;  // applyOverride says what is wrong
    const std::string here = done + (done.empty() ? "" : ".") + segments[s].name;
    if (f->is_repeated() && segments[s].has_selector && segments[s].selector == "*") {
      std::vector<FieldPath> out;
      for (const auto& one : expandWildcard(a, *msg, f, segments, s, raw_value, here)) {
        try {
          auto paths = applyOverrides(root, one);
          out.insert(out.end(), paths.begin(), paths.end());
        } catch (const InputError& e) {  // named by the assignment as written, and the element
          const std::string inner = e.what(), prefix = "--set '" + one + "': ";
          a.fail("at " + one.substr(0, one.find('=', here.size())) + ": " +
                 (inner.rfind(prefix, 0) == 0 ? inner.substr(prefix.size()) : inner));
        }
      }
      return out;
    }
    if (f->cpp_type() != pb::FieldDescriptor::CPPTYPE_MESSAGE || s + 1 == segments.size()) break;
    const pb::Reflection* r = msg->GetReflection();
    if (f->is_repeated()) {
      const std::string& sel = segments[s].selector;
      if (!segments[s].has_selector || sel == "+") break;
      const int index = selectElement(a, *msg, f, segments[s], here);
      msg = r->MutableRepeatedMessage(msg, f, index);
      done = here + "[" + sel + "]";
    } else {
      if (segments[s].has_selector) break;
      msg = r->MutableMessage(msg, f);
      done = here;
    }
  }
  return {applyOverride(root, assignment)};
}

FieldPath applyOverride(pb::Message& root, std::string_view assignment) {
  const Assignment a{assignment};
  const auto [path, value] = splitAssignment(a);
  const std::vector<Segment> segments = parseSegments(a, path);
  FieldPath out;
  pb::Message* msg = &root;
  std::string done;  // the path resolved so far
  for (std::size_t s = 0; s < segments.size(); ++s) {
    const Segment& seg = segments[s];
    const bool last = s + 1 == segments.size();
    const pb::Descriptor* d = msg->GetDescriptor();
    const pb::FieldDescriptor* f = d->FindFieldByName(seg.name);
    if (!f)
      a.fail("no field '" + seg.name + "' in " + (done.empty() ? "the case" : done) +
             "; valid fields: " + fieldList(d));
    const std::string here = done + (done.empty() ? "" : ".") + seg.name;
    if (!f->is_repeated() && seg.has_selector)
      a.fail(here + " is not a list; drop [" + seg.selector + "]");
    const int index = f->is_repeated() ? selectElement(a, *msg, f, seg, here) : -1;
    out.push_back({f, index});
    const std::string shown = here + (index >= 0 ? "[" + seg.selector + "]" : "");
    if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE) {
      if (last)
        a.fail(shown + " is a message; set one of its fields: " + fieldList(f->message_type()));
      const pb::Reflection* r = msg->GetReflection();
      msg = f->is_repeated() ? r->MutableRepeatedMessage(msg, f, index) : r->MutableMessage(msg, f);
      done = shown;
      continue;
    }
    if (!last) a.fail(shown + " is a value; it has no field '" + segments[s + 1].name + "'");
    const bool append = f->is_repeated() && index == msg->GetReflection()->FieldSize(*msg, f);
    setValue({a, {msg, f, index, append}, shown, value});
  }
  return out;
}

}  // namespace mg::cases
