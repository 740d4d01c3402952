#include "cases/json.h"

#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>

#include "core/error.h"
#include "core/format.h"

namespace mg::cases {

// Whole numbers as integers ("400000", not the shorter "4e+05"): counts read as counts.
std::string formatNumber(double x) { return shortest(x, 1e15); }

Json numberOrNull(double x) { return std::isfinite(x) ? Json(x) : Json(); }

namespace {

void writeString(std::string& out, const std::string& s) {
  out += '"';
  for (unsigned char c : s) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\r':
        out += "\\r";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (c < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", c);
          out += buf;
        } else {
          out += static_cast<char>(c);
        }
    }
  }
  out += '"';
}

// The text of a number as the summaries have always had it: every number, integer or not,
// through formatNumber of its double value.
std::string numberText(const Json& j) {
  double x = 0.0;
  if (j.is_number_integer() && !j.is_number_unsigned())
    x = static_cast<double>(j.get<std::int64_t>());
  else if (j.is_number_unsigned())
    x = static_cast<double>(j.get<std::uint64_t>());
  else
    x = j.get<double>();
  return std::isfinite(x) ? formatNumber(x) : "";
}

bool isScalarArray(const Json& array) {
  for (const auto& item : array)
    if (item.is_structured()) return false;
  return true;
}

void writeValue(std::string& out, const Json& j, int indent);

// Every element or member on its own line, indented by two more than `indent`.
template <typename WriteOne>
void writeLines(std::string& out, std::size_t n, int indent, char open, char close,
                const WriteOne& one) {
  out += open;
  out += '\n';
  const std::string pad(static_cast<std::size_t>(indent + 2), ' ');
  for (std::size_t i = 0; i < n; ++i) {
    out += pad;
    one(i);
    out += i + 1 < n ? ",\n" : "\n";
  }
  out += std::string(static_cast<std::size_t>(indent), ' ');
  out += close;
}

void writeArray(std::string& out, const Json& j, int indent) {
  if (j.empty()) {
    out += "[]";
  } else if (isScalarArray(j)) {  // [a, b, c] on one line: per-phase triples
    out += '[';
    for (std::size_t i = 0; i < j.size(); ++i) {
      if (i) out += ", ";
      writeValue(out, j[i], indent);
    }
    out += ']';
  } else {
    writeLines(out, j.size(), indent, '[', ']',
               [&](std::size_t i) { writeValue(out, j[i], indent + 2); });
  }
}

void writeObject(std::string& out, const Json& j, int indent) {
  if (j.empty()) {
    out += "{}";
    return;
  }
  auto it = j.begin();
  writeLines(out, j.size(), indent, '{', '}', [&](std::size_t) {
    writeString(out, it.key());
    out += ": ";
    writeValue(out, it.value(), indent + 2);
    ++it;
  });
}

void writeValue(std::string& out, const Json& j, int indent) {
  switch (j.type()) {
    case Json::value_t::null:
      out += "null";
      break;
    case Json::value_t::boolean:
      out += j.get<bool>() ? "true" : "false";
      break;
    case Json::value_t::number_integer:
    case Json::value_t::number_unsigned:
    case Json::value_t::number_float: {
      const std::string text = numberText(j);
      out += text.empty() ? "null" : text;
      break;
    }
    case Json::value_t::string:
      writeString(out, j.get_ref<const std::string&>());
      break;
    case Json::value_t::array:
      writeArray(out, j, indent);
      break;
    case Json::value_t::object:
      writeObject(out, j, indent);
      break;
    case Json::value_t::binary:
    case Json::value_t::discarded:
      MG_ASSERT(!"a summary holds no binary or discarded JSON value");
  }
}

}  // namespace

std::string jsonText(const Json& value) {
  std::string out;
  writeValue(out, value, 0);
  out += '\n';
  return out;
}

std::string scalarText(const Json& value) {
  switch (value.type()) {
    case Json::value_t::null:
      return "";
    case Json::value_t::boolean:
      return value.get<bool>() ? "true" : "false";
    case Json::value_t::number_integer:
    case Json::value_t::number_unsigned:
    case Json::value_t::number_float:
      return numberText(value);
    case Json::value_t::string:
      return value.get<std::string>();
    default:
      return jsonText(value);
  }
}

namespace {

std::string listKeys(const Json& j) {
  std::string s;
  for (const auto& [k, v] : j.items()) s += (s.empty() ? "" : ", ") + k;
  return s.empty() ? "(none)" : s;
}

// The string `key` of an object, or nullptr.
const std::string* stringField(const Json& item, const char* key) {
  const auto it = item.find(key);
  return it != item.end() && it->is_string() ? &it->get_ref<const std::string&>() : nullptr;
}

// The fields that name the elements of a summary list, in the order [value] tries them: an
// element's "name" (inverters, buses, windows), "phase" (phases) or "window" (sharing).
constexpr const char* kNameKeys[] = {"name", "phase", "window"};

// What names `item` for [value]: its first string field of kNameKeys, or nullptr.
const std::string* itemName(const Json& item) {
  if (!item.is_object()) return nullptr;
  for (const char* k : kNameKeys)
    if (const std::string* n = stringField(item, k)) return n;
  return nullptr;
}

// The names [value] selects by, or, for a list whose elements have none, its indices and the
// scalar fields [key=value] may select by.
std::string listNames(const Json& j) {
  std::string s;
  for (const auto& item : j)
    if (const std::string* n = itemName(item)) s += (s.empty() ? "" : ", ") + *n;
  if (!s.empty()) return s;
  if (j.empty()) return "no elements";
  s = "[0] to [" + std::to_string(j.size() - 1) + "]";
  std::string keys;
  if (j.front().is_object())
    for (const auto& [k, v] : j.front().items())
      if (v.is_primitive()) keys += (keys.empty() ? "" : ", ") + k;
  return keys.empty() ? s : s + "; [key=value] by " + keys;
}

// The element of `list` that [sel] names: [key=value], the element whose field `key` (a
// string, number or bool) reads as value; [value], the one named value (itemName).
const Json* selectByValue(const Json& list, const std::string& sel) {
  const std::size_t eq = sel.find('=');
  if (eq == std::string::npos) {
    for (const auto& item : list)
      if (const std::string* n = itemName(item); n && *n == sel) return &item;
    return nullptr;
  }
  const std::string key = sel.substr(0, eq), value = sel.substr(eq + 1);
  for (const auto& item : list) {
    if (!item.is_object()) continue;
    const auto it = item.find(key);
    if (it != item.end() && it->is_primitive() && !it->is_null() && scalarText(*it) == value)
      return &item;
  }
  return nullptr;
}

}  // namespace

const Json* at(const Json& root, std::string_view path, std::string* error) {
  const Json* cur = &root;
  std::string done;  // the part of the path resolved so far, for messages
  std::size_t i = 0;
  auto fail = [&](const std::string& what) -> const Json* {
    if (error) *error = "'" + std::string(path) + "': " + what;
    return nullptr;
  };
  while (i < path.size()) {
    if (path[i] == '.') ++i;
    if (i < path.size() && path[i] == '[') {
      const std::size_t close = path.find(']', i);
      if (close == std::string_view::npos) return fail("missing ']'");
      const std::string sel(path.substr(i + 1, close - i - 1));
      i = close + 1;
      if (!cur->is_array()) return fail((done.empty() ? "the top" : done) + " is not a list");
      const Json* next = nullptr;
      if (!sel.empty() && sel.find_first_not_of("0123456789") == std::string::npos) {
        // An index too large for size_t is as absent as any other past the end.
        std::size_t k = std::numeric_limits<std::size_t>::max();
        std::from_chars(sel.data(), sel.data() + sel.size(), k);
        if (k >= cur->size())
          return fail(done + " has " + std::to_string(cur->size()) + " elements, no [" + sel + "]");
        next = &(*cur)[k];
      } else if (!(next = selectByValue(*cur, sel))) {
        return fail(done + " has no element [" + sel + "] (it has: " + listNames(*cur) + ")");
      }
      done += "[" + sel + "]";
      cur = next;
      continue;
    }
    const std::size_t end = path.find_first_of(".[", i);
    const std::string key(
        path.substr(i, end == std::string_view::npos ? std::string_view::npos : end - i));
    i = end == std::string_view::npos ? path.size() : end;
    if (key.empty()) return fail("empty key after '" + done + "'");
    if (!cur->is_object()) return fail(done + " has no fields");
    const auto next = cur->find(key);
    if (next == cur->end())
      return fail("no '" + key + "' in " + (done.empty() ? "the summary" : done) +
                  " (it has: " + listKeys(*cur) + ")");
    done += (done.empty() ? "" : ".") + key;
    cur = &*next;
  }
  return cur;
}

}  // namespace mg::cases
