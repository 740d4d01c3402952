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

FieldPath applyOverride(pb::Message& root, std::string_view assignment) {
  auto fail = [&](const std::string& what) -> void {
    throw InputError("--set '" + std::string(assignment) + "': " + what);
  };
  // The '=' that separates PATH and VALUE is the first one outside brackets.
  std::size_t eq = std::string_view::npos;
  int depth = 0;
  for (std::size_t i = 0; i < assignment.size(); ++i) {
    if (assignment[i] == '[') ++depth;
    if (assignment[i] == ']') --depth;
    if (assignment[i] == '=' && depth == 0) {
      eq = i;
      break;
    }
  }
  if (eq == std::string_view::npos && depth > 0) fail("missing ']' in the path");
  if (eq == std::string_view::npos) fail("expected PATH=VALUE, e.g. solver.dt_s=2e-6");
  const std::string_view path = assignment.substr(0, eq);
  std::string value(assignment.substr(eq + 1));
  if (value.size() >= 2 && value.front() == '"' && value.back() == '"')
    value = value.substr(1, value.size() - 2);

  std::vector<Segment> segments;
  for (std::size_t i = 0; i <= path.size();) {
    Segment seg;
    const std::size_t stop = path.find_first_of(".[", i);
    seg.name = std::string(
        path.substr(i, stop == std::string_view::npos ? std::string_view::npos : stop - i));
    if (seg.name.empty()) fail("empty field name in the path");
    i = stop == std::string_view::npos ? path.size() : stop;
    if (i < path.size() && path[i] == '[') {
      const std::size_t close = path.find(']', i);
      if (close == std::string_view::npos) fail("missing ']' in the path");
      seg.has_selector = true;
      seg.selector = std::string(path.substr(i + 1, close - i - 1));
      i = close + 1;
    }
    segments.push_back(std::move(seg));
    if (i >= path.size()) break;
    if (path[i] != '.') fail("expected '.' after ']' in the path");
    ++i;
  }

  FieldPath out;
  pb::Message* msg = &root;
  std::string done;  // the path resolved so far
  for (std::size_t s = 0; s < segments.size(); ++s) {
    const Segment& seg = segments[s];
    const bool last = s + 1 == segments.size();
    const pb::Descriptor* d = msg->GetDescriptor();
    const pb::Reflection* r = msg->GetReflection();
    const pb::FieldDescriptor* f = d->FindFieldByName(seg.name);
    const std::string where = done.empty() ? "the case" : done;
    if (!f) fail("no field '" + seg.name + "' in " + where + "; valid fields: " + fieldList(d));
    const std::string here = done + (done.empty() ? "" : ".") + seg.name;
    const bool is_message = f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE;
    int index = -1;
    if (f->is_repeated()) {
      if (!seg.has_selector)
        fail(here + " is a list: select an element, e.g. " + seg.name + "[0]" +
             (is_message && f->message_type()->FindFieldByName("name")
                  ? " or " + seg.name + "[NAME]"
                  : ""));
      const int size = r->FieldSize(*msg, f);
      if (seg.selector == "+") {
        if (is_message)
          fail("[+] appends to lists of values only; " + here + " is a list of messages");
        index = size;
      } else if (auto k = parseInteger(seg.selector)) {
        if (*k < 0 || *k >= size)
          fail(here + " has " + std::to_string(size) + " element" + (size == 1 ? "" : "s") +
               "; no [" + seg.selector + "] (indices start at 0)");
        index = static_cast<int>(*k);
      } else {
        if (!is_message)
          fail(here + " is a list of values: select by index, e.g. " + seg.name + "[0]");
        const std::size_t sel_eq = seg.selector.find('=');
        const std::string key =
            sel_eq == std::string::npos ? "name" : seg.selector.substr(0, sel_eq);
        const std::string want =
            sel_eq == std::string::npos ? seg.selector : seg.selector.substr(sel_eq + 1);
        const pb::FieldDescriptor* kf = f->message_type()->FindFieldByName(key);
        if (!kf || kf->is_repeated() || kf->cpp_type() != pb::FieldDescriptor::CPPTYPE_STRING)
          fail("cannot select " + here + " by '" + key + "': not a string field of its elements");
        std::string names;
        for (int k = 0; k < size && index < 0; ++k) {
          const std::string v = r->GetRepeatedMessage(*msg, f, k)
                                    .GetReflection()
                                    ->GetString(r->GetRepeatedMessage(*msg, f, k), kf);
          if (v == want) index = k;
          names += (k ? ", " : "") + v;
        }
        if (index < 0)
          fail("no element of " + here + " with " + key + " '" + want + "' (" + key +
               "s: " + (names.empty() ? "none" : names) + ")");
      }
    } else if (seg.has_selector) {
      fail(here + " is not a list; drop [" + seg.selector + "]");
    }
    out.push_back({f, index});
    const std::string shown = here + (index >= 0 ? "[" + seg.selector + "]" : "");

    if (is_message) {
      if (last)
        fail(shown + " is a message; set one of its fields: " + fieldList(f->message_type()));
      msg = f->is_repeated() ? r->MutableRepeatedMessage(msg, f, index) : r->MutableMessage(msg, f);
      done = shown;
      continue;
    }
    if (!last) fail(shown + " is a value; it has no field '" + segments[s + 1].name + "'");

    const bool rep = f->is_repeated();
    const bool append = rep && index == r->FieldSize(*msg, f);
    auto bad = [&](const std::string& expects) {
      fail("field " + shown + " expects " + expects + ", got '" + value + "'");
    };
    using CppType = pb::FieldDescriptor::CppType;
    switch (f->cpp_type()) {
      case CppType::CPPTYPE_DOUBLE:
      case CppType::CPPTYPE_FLOAT: {
        const auto x = parseDouble(value);
        if (!x && isOutOfRangeNumber(value))
          fail("field " + shown + " = " + value +
               " is out of range (a value is 0 or between 1e-30 and 1e30 in magnitude)");
        if (!x) bad("a number");
        if (f->cpp_type() == CppType::CPPTYPE_DOUBLE) {
          if (append)
            r->AddDouble(msg, f, *x);
          else if (rep)
            r->SetRepeatedDouble(msg, f, index, *x);
          else
            r->SetDouble(msg, f, *x);
        } else {
          const float y = static_cast<float>(*x);
          if (append)
            r->AddFloat(msg, f, y);
          else if (rep)
            r->SetRepeatedFloat(msg, f, index, y);
          else
            r->SetFloat(msg, f, y);
        }
        break;
      }
      case CppType::CPPTYPE_INT32:
      case CppType::CPPTYPE_INT64: {
        const auto x = parseInteger(value);
        const bool is32 = f->cpp_type() == CppType::CPPTYPE_INT32;
        if (!x || (is32 && (*x < std::numeric_limits<std::int32_t>::min() ||
                            *x > std::numeric_limits<std::int32_t>::max())))
          bad(is32 ? "a whole number (int32)" : "a whole number (int64)");
        if (is32) {
          const auto y = static_cast<std::int32_t>(*x);
          if (append)
            r->AddInt32(msg, f, y);
          else if (rep)
            r->SetRepeatedInt32(msg, f, index, y);
          else
            r->SetInt32(msg, f, y);
        } else {
          const auto y = static_cast<std::int64_t>(*x);
          if (append)
            r->AddInt64(msg, f, y);
          else if (rep)
            r->SetRepeatedInt64(msg, f, index, y);
          else
            r->SetInt64(msg, f, y);
        }
        break;
      }
      case CppType::CPPTYPE_UINT32:
      case CppType::CPPTYPE_UINT64: {
        const auto x = parseUnsigned(value);
        const bool is32 = f->cpp_type() == CppType::CPPTYPE_UINT32;
        if (!x || (is32 && *x > std::numeric_limits<std::uint32_t>::max()))
          bad(is32 ? "a whole number >= 0 (uint32)" : "a whole number >= 0 (uint64)");
        if (is32) {
          const auto y = static_cast<std::uint32_t>(*x);
          if (append)
            r->AddUInt32(msg, f, y);
          else if (rep)
            r->SetRepeatedUInt32(msg, f, index, y);
          else
            r->SetUInt32(msg, f, y);
        } else {
          const auto y = static_cast<std::uint64_t>(*x);
          if (append)
            r->AddUInt64(msg, f, y);
          else if (rep)
            r->SetRepeatedUInt64(msg, f, index, y);
          else
            r->SetUInt64(msg, f, y);
        }
        break;
      }
      case CppType::CPPTYPE_BOOL: {
        bool b = false;
        if (value == "true" || value == "1")
          b = true;
        else if (value == "false" || value == "0")
          b = false;
        else
          bad("true or false");
        if (append)
          r->AddBool(msg, f, b);
        else if (rep)
          r->SetRepeatedBool(msg, f, index, b);
        else
          r->SetBool(msg, f, b);
        break;
      }
      case CppType::CPPTYPE_ENUM: {
        const pb::EnumDescriptor* e = f->enum_type();
        const pb::EnumValueDescriptor* v = nullptr;
        for (int k = 0; k < e->value_count() && !v; ++k)
          if (equalNoCase(e->value(k)->name(), value)) v = e->value(k);
        if (!v) {
          if (auto n = parseInteger(value);
              n && *n >= std::numeric_limits<int>::min() && *n <= std::numeric_limits<int>::max())
            v = e->FindValueByNumber(static_cast<int>(*n));
        }
        if (!v) bad("one of " + enumList(e));
        if (append)
          r->AddEnum(msg, f, v);
        else if (rep)
          r->SetRepeatedEnum(msg, f, index, v);
        else
          r->SetEnum(msg, f, v);
        break;
      }
      case CppType::CPPTYPE_STRING:
        if (append)
          r->AddString(msg, f, value);
        else if (rep)
          r->SetRepeatedString(msg, f, index, value);
        else
          r->SetString(msg, f, value);
        break;
      case CppType::CPPTYPE_MESSAGE:
        MG_ASSERT(false);
    }
  }
  return out;
}

}  // namespace mg::cases
