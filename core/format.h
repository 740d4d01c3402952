// Numbers as text, the one implementation every layer uses (messages, CSV, COMTRADE, JSON).
//   shortest(v)              the shortest text that reads back (std::from_chars, strtod) to
//                            exactly v: std::to_chars's round-trip form, fixed or scientific,
//                            whichever is shorter ("0.1", "2e-06", "1e+05", "1000", "-0", "inf",
//                            "nan", "0.3333333333333333", "5e-324").
//   shortest(v, plain_below) the same, except a whole number of magnitude below plain_below is
//                            written in plain digits ("100000", not "1e+05": counts and round
//                            values read as such); shortest(1e9, 1e9) is "1e+09".
//   writeShortest            shortest(v) into a caller's buffer, for the recorder's rows.
//   significant(v, digits)   v rounded to `digits` significant digits (1..17): the double nearest
//                            the decimal of that many digits (printf %.*g read back), so
//                            shortest() of it has at most that many; significant(
//                            0.39999999999999997, 9) is 0.4. Not finite: v.
//   forPeople(v)             shortest(significant(v, 9)): times and ratios in messages and in
//                            summary.json ("5.633505", not "5.6335049999999995"). Nine digits
//                            keep a step of 1 us distinct up to t = 1000 s.
#pragma once

#include <cstddef>
#include <string>

namespace mg {

// The longest text shortest(v) can be: "-2.2250738585072014e-308".
inline constexpr std::size_t kShortestMaxChars = 24;

std::string shortest(double v);
std::string shortest(double v, double plain_below);

// Writes shortest(v) at first (last - first must be at least kShortestMaxChars) and returns the
// end of what it wrote. Never allocates.
char* writeShortest(char* first, char* last, double v);

inline constexpr int kPeopleDigits = 9;
double significant(double v, int digits);
std::string forPeople(double v);

}  // namespace mg
