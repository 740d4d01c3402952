// The custom mutation of the text-format fuzz targets (case_fuzzer, sweep_fuzzer): libFuzzer's
// byte-level mutations seldom turn "0.2" into "1e19" or "SSMC" into "9", and those are the inputs
// that reach a model's preconditions (values inside the parser's range that the model cannot
// take) and the enum fields' unknown numbers. So with some probability one number token of the
// text is replaced by an extreme number, or one enum-like name (an upper-case identifier) by a
// number; otherwise libFuzzer's own mutation runs (which also uses the -dict tokens).
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <iterator>
#include <random>
#include <string>
#include <string_view>
#include <vector>

extern "C" std::size_t LLVMFuzzerMutate(std::uint8_t* data, std::size_t size, std::size_t max_size);

namespace mg::fuzz {

// Numbers at the edges of what the parser and the validator accept, and beyond: the accepted
// magnitude range is 0 or [1e-30, 1e30], int32 fields, subnormals, the double extremes.
inline constexpr const char* kExtremeNumbers[] = {
    "0",
    "-0",
    "1e19",
    "-1e19",
    "1e-20",
    "1e30",
    "-1e30",
    "1e-30",
    "-1e-30",
    "1e31",
    "1e-31",
    "9.99e29",
    "1.01e-30",
    "4.9e-324",
    "2.2250738585072014e-308",
    "1e308",
    "1.7976931348623157e308",
    "-1.7976931348623157e308",
    "1e-300",
    "1e300",
    "nan",
    "inf",
    "-inf",
    "9",
    "-1",
    "2",
    "3",
    "65536",
    "2147483647",
    "-2147483648",
    "2147483648",
    "4294967295",
    "9223372036854775807",
    "-9223372036854775808",
    "18446744073709551615",
    "1e8",
    "1e11",
    "1e12",
    "0x7fffffff",
    "1e-15",
    "1e15",
};

// Numbers for an enum field: just outside the declared values, and the int32 extremes.
inline constexpr const char* kEnumNumbers[] = {"-1", "3",  "4",          "5",
                                               "9",  "99", "2147483647", "-2147483648"};

struct Token {
  std::size_t begin, end;
  bool number;  // else an upper-case identifier (an enum value name)
};

// The number tokens ([-+]digits[.digits][e[-+]digits], also inside quotes: --set values) and
// the upper-case identifiers of at least two characters (enum value names) of the text.
inline std::vector<Token> tokens(std::string_view s) {
  std::vector<Token> out;
  auto digit = [](char c) { return c >= '0' && c <= '9'; };
  auto letter = [](char c) { return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || c == '_'; };
  std::size_t i = 0;
  while (i < s.size()) {
    const char c = s[i];
    if (letter(c)) {  // a whole identifier: field names keep their digits (r1_ohm_per_km)
      std::size_t j = i + 1;
      bool upper = c >= 'A' && c <= 'Z';
      while (j < s.size() && (letter(s[j]) || digit(s[j]))) {
        upper = upper && !(s[j] >= 'a' && s[j] <= 'z');
        ++j;
      }
      if (upper && j - i >= 2) out.push_back({i, j, false});
      i = j;
    } else if (digit(c) || ((c == '-' || c == '+' || c == '.') && i + 1 < s.size() &&
                            (digit(s[i + 1]) || s[i + 1] == '.'))) {
      std::size_t j = i + 1;
      while (j < s.size() &&
             (digit(s[j]) || s[j] == '.' || s[j] == 'e' || s[j] == 'E' || s[j] == 'x' ||
              s[j] == 'X' ||
              ((s[j] == '-' || s[j] == '+') && (s[j - 1] == 'e' || s[j - 1] == 'E'))))
        ++j;
      out.push_back({i, j, true});
      i = j;
    } else {
      ++i;
    }
  }
  return out;
}

// With probability 1/3 a token replacement (if the text has a token and the result fits in
// max_size), else LLVMFuzzerMutate.
inline std::size_t mutateText(std::uint8_t* data, std::size_t size, std::size_t max_size,
                              unsigned seed) {
  std::minstd_rand rng(seed);
  if (rng() % 3 == 0) {
    const std::string_view text(reinterpret_cast<const char*>(data), size);
    const std::vector<Token> found = tokens(text);
    if (!found.empty()) {
      const Token& t = found[rng() % found.size()];
      std::string_view by;
      if (t.number) {
        by = kExtremeNumbers[rng() % std::size(kExtremeNumbers)];
      } else {
        by = kEnumNumbers[rng() % std::size(kEnumNumbers)];
      }
      const std::size_t out_size = size - (t.end - t.begin) + by.size();
      if (out_size <= max_size) {
        std::string out;
        out.reserve(out_size);
        out.append(text.substr(0, t.begin));
        out.append(by);
        out.append(text.substr(t.end));
        std::memcpy(data, out.data(), out.size());
        return out.size();
      }
    }
  }
  return LLVMFuzzerMutate(data, size, max_size);
}

}  // namespace mg::fuzz
