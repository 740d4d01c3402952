// A small JSON value: what summary.json and sweep.csv need, and no more (no parser).
//
// Written here rather than taken from a library: the outputs only need a tree that keeps key
// order, numbers in their shortest round-trip form, null for NaN, and a path look-up for sweep
// metrics; that is less code than wiring a dependency for it.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace mg::cases {

class Json {
 public:
  enum class Type { kNull, kBool, kNumber, kString, kArray, kObject };

  Json() = default;  // null
  Json(std::nullptr_t) {}
  Json(bool b) : type_(Type::kBool), bool_(b) {}
  Json(double x) : type_(Type::kNumber), number_(x) {}
  Json(int x) : Json(static_cast<double>(x)) {}
  Json(std::int64_t x) : Json(static_cast<double>(x)) {}
  Json(std::string s) : type_(Type::kString), string_(std::move(s)) {}
  Json(const char* s) : Json(std::string(s)) {}
  static Json array() { return Json(Type::kArray); }
  static Json object() { return Json(Type::kObject); }
  // A number, or null when x is NaN (a metric that has no value).
  static Json numberOrNull(double x);

  Type type() const { return type_; }
  bool isNull() const { return type_ == Type::kNull; }
  double number() const { return number_; }
  bool boolean() const { return bool_; }
  const std::string& string() const { return string_; }

  // Arrays.
  Json& push(Json value);
  const std::vector<Json>& items() const { return items_; }
  // Objects: keys keep their insertion order; set() replaces an existing key.
  Json& set(const std::string& key, Json value);
  const Json* find(std::string_view key) const;
  const std::vector<std::pair<std::string, Json>>& members() const { return members_; }

  // Pretty-printed with two-space indentation, ending in a newline.
  std::string dump() const;
  // Single-line text of a scalar (strings unquoted), for CSV cells.
  std::string scalarText() const;

  // Look-up by path: keys separated by '.', array elements by [index] or by [value], the
  // element whose "name" (or "phase") is value, or [key=value]. E.g.
  //   inverters[inv1].windows[steady].phases[a].e_line_V,  buses[0].windows[w].v_rms_V[2]
  // Returns nullptr and sets *error (saying which part is missing and what exists) if absent.
  const Json* at(std::string_view path, std::string* error) const;

 private:
  explicit Json(Type t) : type_(t) {}
  void write(std::string& out, int indent) const;

  Type type_ = Type::kNull;
  bool bool_ = false;
  double number_ = 0.0;
  std::string string_;
  std::vector<Json> items_;
  std::vector<std::pair<std::string, Json>> members_;
};

// Shortest text that reads back to the same double ("0.1", "2e-06", "inf").
std::string formatNumber(double x);

}  // namespace mg::cases
