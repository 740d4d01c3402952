// JSON values are nlohmann::ordered_json (key order kept as inserted); here only what the library
// does not do for us: null for a metric without a value, our text layout, CSV cells, and the
// path look-up of sweep metrics.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

namespace mg::cases {

using Json = nlohmann::ordered_json;

// A number, or null when x is NaN or infinite (a metric that has no value).
Json numberOrNull(double x);

// Pretty-printed with two-space indentation, ending in a newline. Our own writer rather than
// Json::dump so that summary.json stays byte-identical to earlier releases: dump() prints no
// inline arrays (our per-phase triples are `[a, b, c]`), writes 230.0 for a whole double and
// escapes differently. Numbers as formatNumber (integers too), null for NaN and infinity.
std::string jsonText(const Json& value);

// Single-line text of a scalar (strings unquoted, null and non-finite numbers empty), for CSV
// cells; an array or object as jsonText gives it.
std::string scalarText(const Json& value);

// Look-up by path: keys separated by '.', array elements by [index] or by [value], the
// element whose "name" (or "phase") is value, or [key=value]. E.g.
//   inverters[inv1].windows[steady].phases[a].e_line_V,  buses[0].windows[w].v_rms_V[2]
// Returns nullptr and sets *error (if given; saying which part is missing and what exists) if
// absent.
const Json* at(const Json& root, std::string_view path, std::string* error);

// Shortest text that reads back to the same double ("0.1", "2e-06", "inf").
std::string formatNumber(double x);

}  // namespace mg::cases
