#include "core/format.h"

#include <charconv>
#include <cmath>
#include <system_error>

#include "core/error.h"

namespace mg {

char* writeShortest(char* first, char* last, double v) {
  const auto r = std::to_chars(first, last, v);
  MG_ASSERT(r.ec == std::errc());
  return r.ptr;
}

std::string shortest(double v) {
  char buf[kShortestMaxChars];
  return std::string(buf, writeShortest(buf, buf + sizeof buf, v));
}

std::string shortest(double v, double plain_below) {
  if (!(std::isfinite(v) && v == std::trunc(v) && std::abs(v) < plain_below)) return shortest(v);
  // A whole double below 1e308 in fixed notation: its integer digits (at most 309, and a sign).
  char buf[320];
  const auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::fixed);
  MG_ASSERT(r.ec == std::errc());
  return std::string(buf, r.ptr);
}

double significant(double v, int digits) {
  MG_ASSERT(digits >= 1 && digits <= 17);
  if (!std::isfinite(v)) return v;
  // Scientific with digits - 1 decimals is at most "-d.<16 digits>e-308": 24 characters.
  char buf[32];
  const auto w = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::scientific, digits - 1);
  MG_ASSERT(w.ec == std::errc());
  double r = 0.0;
  const auto p = std::from_chars(buf, w.ptr, r);
  MG_ASSERT(p.ec == std::errc() && p.ptr == w.ptr);
  return r;
}

std::string forPeople(double v) { return shortest(significant(v, kPeopleDigits)); }

}  // namespace mg
