#include "cases/json.h"

#include <charconv>
#include <cmath>
#include <cstdio>

#include "core/error.h"

namespace mg::cases {

std::string formatNumber(double x) {
  char buf[32];
  // Whole numbers as integers ("400000", not the shorter "4e+05"): counts read as counts.
  const bool whole = std::isfinite(x) && x == std::trunc(x) && std::abs(x) < 1e15;
  const auto r = whole ? std::to_chars(buf, buf + sizeof buf, x, std::chars_format::fixed)
                       : std::to_chars(buf, buf + sizeof buf, x);
  MG_ASSERT(r.ec == std::errc());
  return std::string(buf, r.ptr);
}

Json Json::numberOrNull(double x) { return std::isfinite(x) ? Json(x) : Json(); }

Json& Json::push(Json value) {
  MG_ASSERT(type_ == Type::kArray);
  items_.push_back(std::move(value));
  return items_.back();
}

Json& Json::set(const std::string& key, Json value) {
  MG_ASSERT(type_ == Type::kObject);
  for (auto& [k, v] : members_) {
    if (k == key) {
      v = std::move(value);
      return v;
    }
  }
  members_.emplace_back(key, std::move(value));
  return members_.back().second;
}

const Json* Json::find(std::string_view key) const {
  for (const auto& [k, v] : members_)
    if (k == key) return &v;
  return nullptr;
}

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

bool isScalarArray(const std::vector<Json>& items) {
  for (const auto& i : items)
    if (i.type() == Json::Type::kArray || i.type() == Json::Type::kObject) return false;
  return true;
}

}  // namespace

void Json::write(std::string& out, int indent) const {
  const std::string pad(static_cast<std::size_t>(indent + 2), ' ');
  const std::string close_pad(static_cast<std::size_t>(indent), ' ');
  switch (type_) {
    case Type::kNull:
      out += "null";
      break;
    case Type::kBool:
      out += bool_ ? "true" : "false";
      break;
    case Type::kNumber:
      out += std::isfinite(number_) ? formatNumber(number_) : "null";
      break;
    case Type::kString:
      writeString(out, string_);
      break;
    case Type::kArray:
      if (items_.empty()) {
        out += "[]";
      } else if (isScalarArray(items_)) {  // [a, b, c] on one line: per-phase triples
        out += '[';
        for (std::size_t i = 0; i < items_.size(); ++i) {
          if (i) out += ", ";
          items_[i].write(out, indent);
        }
        out += ']';
      } else {
        out += "[\n";
        for (std::size_t i = 0; i < items_.size(); ++i) {
          out += pad;
          items_[i].write(out, indent + 2);
          out += i + 1 < items_.size() ? ",\n" : "\n";
        }
        out += close_pad + "]";
      }
      break;
    case Type::kObject:
      if (members_.empty()) {
        out += "{}";
        break;
      }
      out += "{\n";
      for (std::size_t i = 0; i < members_.size(); ++i) {
        out += pad;
        writeString(out, members_[i].first);
        out += ": ";
        members_[i].second.write(out, indent + 2);
        out += i + 1 < members_.size() ? ",\n" : "\n";
      }
      out += close_pad + "}";
      break;
  }
}

std::string Json::dump() const {
  std::string out;
  write(out, 0);
  out += '\n';
  return out;
}

std::string Json::scalarText() const {
  switch (type_) {
    case Type::kNull:
      return "";
    case Type::kBool:
      return bool_ ? "true" : "false";
    case Type::kNumber:
      return std::isfinite(number_) ? formatNumber(number_) : "";
    case Type::kString:
      return string_;
    default:
      return dump();
  }
}

namespace {

std::string listKeys(const Json& j) {
  std::string s;
  for (const auto& [k, v] : j.members()) s += (s.empty() ? "" : ", ") + k;
  return s.empty() ? "(none)" : s;
}

std::string listNames(const Json& j) {
  std::string s;
  for (const auto& item : j.items()) {
    const Json* n = item.find("name");
    if (!n) n = item.find("phase");
    if (n && n->type() == Json::Type::kString) s += (s.empty() ? "" : ", ") + n->string();
  }
  return s;
}

}  // namespace

const Json* Json::at(std::string_view path, std::string* error) const {
  const Json* cur = this;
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
      if (cur->type() != Type::kArray)
        return fail((done.empty() ? "the top" : done) + " is not a list");
      const Json* next = nullptr;
      const bool numeric = !sel.empty() && sel.find_first_not_of("0123456789") == std::string::npos;
      if (numeric) {
        const std::size_t k = std::stoul(sel);
        if (k >= cur->items_.size())
          return fail(done + " has " + std::to_string(cur->items_.size()) + " elements, no [" +
                      sel + "]");
        next = &cur->items_[k];
      } else {
        const std::size_t eq = sel.find('=');
        const std::string key = eq == std::string::npos ? "" : sel.substr(0, eq);
        const std::string value = eq == std::string::npos ? sel : sel.substr(eq + 1);
        for (const auto& item : cur->items_) {
          for (const char* k : {"name", "phase"}) {
            if (!key.empty() && key != k) continue;
            const Json* n = item.find(key.empty() ? k : key);
            if (n && n->type() == Type::kString && n->string() == value) {
              next = &item;
              break;
            }
          }
          if (next) break;
        }
        if (!next)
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
    if (cur->type() != Type::kObject) return fail(done + " has no fields");
    const Json* next = cur->find(key);
    if (!next)
      return fail("no '" + key + "' in " + (done.empty() ? "the summary" : done) +
                  " (it has: " + listKeys(*cur) + ")");
    done += (done.empty() ? "" : ".") + key;
    cur = next;
  }
  return cur;
}

}  // namespace mg::cases
