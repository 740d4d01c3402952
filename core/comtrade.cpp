#include "core/comtrade.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <string_view>
#include <system_error>
#include <utility>

#include "core/error.h"
#include "core/format.h"

namespace mg::comtrade {
namespace {

constexpr double kInt16Full = 32767.0;
constexpr double kInt32Full = 2147483647.0;
constexpr std::int32_t kInt16Missing = -32768;
constexpr std::int32_t kInt32Missing = std::numeric_limits<std::int32_t>::min();
constexpr std::uint32_t kFloat32MissingBits = 0xFFFFFFFFu;  // a NaN
constexpr std::uint32_t kTimestampMissing = 0xFFFFFFFFu;
constexpr double kAsciiMissing1999 = 99999.0;
constexpr std::int64_t kMaxBinaryTimestamp = 0xFFFFFFFEll;  // 0xFFFFFFFF means missing
constexpr std::int64_t kMaxAsciiTimestamp = 9999999999ll;   // ten digits
constexpr const char* kEol = "\r\n";

// ---------------------------------------------------------------- text helpers

bool isSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; }

std::string_view trim(std::string_view s) {
  while (!s.empty() && isSpace(s.front())) s.remove_prefix(1);
  while (!s.empty() && isSpace(s.back())) s.remove_suffix(1);
  return s;
}

char upperChar(char c) { return (c >= 'a' && c <= 'z') ? static_cast<char>(c - 'a' + 'A') : c; }

std::string upper(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = upperChar(c);
  return out;
}

std::vector<std::string_view> splitFields(std::string_view line, char separator = ',') {
  std::vector<std::string_view> fields;
  std::size_t begin = 0;
  while (true) {
    const std::size_t end = line.find(separator, begin);
    if (end == std::string_view::npos) {
      fields.push_back(line.substr(begin));
      return fields;
    }
    fields.push_back(line.substr(begin, end - begin));
    begin = end + 1;
  }
}

std::string inQuotes(std::string_view s) { return "'" + std::string(s) + "'"; }

std::string formatInt(std::int64_t v) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, v);
  return std::string(buffer, result.ptr);
}

// Locale-independent; accepts a leading '+', surrounding blanks and exponents. Finite only.
std::optional<double> parseReal(std::string_view s) {
  s = trim(s);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return std::nullopt;
  double v = 0.0;
  const auto result = std::from_chars(s.data(), s.data() + s.size(), v);
  if (result.ec != std::errc() || result.ptr != s.data() + s.size() || !std::isfinite(v)) {
    return std::nullopt;
  }
  return v;
}

std::optional<std::int64_t> parseInt(std::string_view s) {
  s = trim(s);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return std::nullopt;
  std::int64_t v = 0;
  const auto result = std::from_chars(s.data(), s.data() + s.size(), v);
  if (result.ec != std::errc() || result.ptr != s.data() + s.size()) return std::nullopt;
  return v;
}

// An integer that some writers print as a real ("5.000000").
std::optional<std::int64_t> parseCount(std::string_view s) {
  if (const auto i = parseInt(s)) return i;
  const auto r = parseReal(s);
  if (!r || *r != std::floor(*r) || std::abs(*r) > 9e15) return std::nullopt;
  return static_cast<std::int64_t>(*r);
}

struct Line {
  std::string_view text;  // without the line end
  int number = 0;         // 1-based, in the file it came from
};

// Splits on LF and drops a CR before it, so CR/LF and LF-only files read alike.
std::vector<Line> splitLines(std::string_view content) {
  std::vector<Line> lines;
  std::size_t begin = 0;
  int number = 1;
  while (begin < content.size()) {
    std::size_t end = content.find('\n', begin);
    const std::size_t next = end == std::string_view::npos ? content.size() : end + 1;
    if (end == std::string_view::npos) end = content.size();
    std::string_view text = content.substr(begin, end - begin);
    if (!text.empty() && text.back() == '\r') text.remove_suffix(1);
    lines.push_back({text, number++});
    begin = next;
  }
  return lines;
}

std::string at(const std::string& path, int line) { return path + ":" + std::to_string(line); }

std::string readFile(const std::string& path, const std::string& role) {
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (file == nullptr) {
    throw InputError(path + ": cannot open " + role + ": " + std::strerror(errno));
  }
  std::string content;
  char buffer[1 << 16];
  std::size_t got = 0;
  while ((got = std::fread(buffer, 1, sizeof buffer, file)) > 0) content.append(buffer, got);
  const bool failed = std::ferror(file) != 0;
  std::fclose(file);
  if (failed) throw InputError(path + ": error reading " + role);
  return content;
}

std::optional<DataFormat> parseFormat(std::string_view name) {
  const std::string u = upper(trim(name));
  if (u == "ASCII") return DataFormat::kAscii;
  if (u == "BINARY") return DataFormat::kBinary;
  if (u == "BINARY32") return DataFormat::kBinary32;
  if (u == "FLOAT32") return DataFormat::kFloat32;
  return std::nullopt;
}

// ---------------------------------------------------------------- binary helpers

void putU16(std::string& out, std::uint16_t v) {
  out.push_back(static_cast<char>(v & 0xFF));
  out.push_back(static_cast<char>(v >> 8));
}

void putU32(std::string& out, std::uint32_t v) {
  for (int shift = 0; shift < 32; shift += 8) out.push_back(static_cast<char>((v >> shift) & 0xFF));
}

std::uint16_t getU16(const unsigned char* p) {
  return static_cast<std::uint16_t>(p[0] | (static_cast<unsigned>(p[1]) << 8));
}

std::uint32_t getU32(const unsigned char* p) {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}

std::uint32_t floatBits(float f) {
  std::uint32_t bits = 0;
  std::memcpy(&bits, &f, sizeof bits);
  return bits;
}

float bitsFloat(std::uint32_t bits) {
  float f = 0.0f;
  std::memcpy(&f, &bits, sizeof f);
  return f;
}

std::size_t analogWidth(DataFormat format) { return format == DataFormat::kBinary ? 2 : 4; }

std::size_t statusWords(std::size_t n_status) { return (n_status + 15) / 16; }

// ---------------------------------------------------------------- times

// [s] time of each of n samples from the rate stretches; the last stretch runs to sample n.
std::vector<double> timesFromRates(const std::vector<SampleRate>& rates, std::int64_t n) {
  std::vector<double> t(static_cast<std::size_t>(n), 0.0);
  std::int64_t anchor = 0;  // index of the sample the stretch counts from
  double anchor_t = 0.0;
  std::int64_t k = 0;
  for (std::size_t i = 0; i < rates.size() && k < n; ++i) {
    const std::int64_t end = i + 1 == rates.size() ? n : std::min(rates[i].last_sample, n);
    for (; k < end; ++k) {
      t[static_cast<std::size_t>(k)] =
          anchor_t + static_cast<double>(k - anchor) / rates[i].rate_Hz;
    }
    if (k > 0) {
      anchor = k - 1;
      anchor_t = t[static_cast<std::size_t>(anchor)];
    }
  }
  return t;
}

// ---------------------------------------------------------------- .cfg parsing

struct Config {
  Record record;  // channels without values
  DataFormat format = DataFormat::kAscii;
  double timemult = 1.0;
  std::int64_t total_samples = 0;
  std::string samples_where;  // "path:line" of the line declaring the sample count
};

class CfgParser {
 public:
  CfgParser(const std::string& path, const std::vector<Line>& lines, int end_line)
      : path_(path), lines_(lines), end_line_(end_line) {}

  Config parse() {
    Config c;
    Record& r = c.record;
    parseIdentification(r);
    const auto [n_analog, n_status] = parseChannelCounts();
    for (std::int64_t i = 0; i < n_analog; ++i) r.analog.push_back(parseAnalog());
    for (std::int64_t i = 0; i < n_status; ++i) r.status.push_back(parseStatus());

    const Line& lf = next("line frequency");
    const auto frequency = parseReal(lf.text);
    if (!frequency || *frequency < 0.0) {
      fail(lf, "line frequency " + inQuotes(trim(lf.text)) + " is not a non-negative number [Hz]");
    }
    r.line_frequency_Hz = *frequency;
    parseRates(c);
    r.start = parseDateTime(next("start time (dd/mm/yyyy,hh:mm:ss.ssssss)"), "start time");
    r.trigger = parseDateTime(next("trigger time (dd/mm/yyyy,hh:mm:ss.ssssss)"), "trigger time");

    const Line& ft = next("data file type (ASCII, BINARY, BINARY32 or FLOAT32)");
    const auto format = parseFormat(ft.text);
    if (!format) {
      fail(ft, "data file type " + inQuotes(trim(ft.text)) +
                   " is not one of ASCII, BINARY, BINARY32, FLOAT32");
    }
    c.format = *format;

    // Some writers stop after the file type; the defaults then are what the lines would say.
    if (const Line* tm = optionalNext()) {
      const auto timemult = parseReal(tm->text);
      if (!timemult || *timemult <= 0.0) {
        fail(*tm, "time multiplier " + inQuotes(trim(tm->text)) + " is not a positive number");
      }
      c.timemult = *timemult;
    }
    if (r.revision == Revision::k2013) {
      if (const Line* codes = optionalNext()) {
        const auto f = splitFields(codes->text);
        if (f.size() != 2) fail(*codes, "expected time_code,local_code (e.g. 0,0 or -5h30,-5h30)");
        r.time_code = std::string(trim(f[0]));
        r.local_code = std::string(trim(f[1]));
      }
      if (const Line* tmq = optionalNext()) {
        const auto f = splitFields(tmq->text);
        if (f.size() != 2) fail(*tmq, "expected tmq_code,leapsec (e.g. 0,0)");
        r.tmq_code = std::string(trim(f[0]));
        const auto leap = parseInt(f[1]);
        if (!leap || *leap < 0 || *leap > 3) {
          fail(*tmq, "leap second indicator " + inQuotes(trim(f[1])) + " is not 0, 1, 2 or 3");
        }
        r.leap_second = static_cast<int>(*leap);
      }
    }
    return c;
  }

 private:
  [[noreturn]] void fail(const Line& line, const std::string& message) const {
    throw InputError(at(path_, line.number) + ": " + message);
  }

  const Line& next(const std::string& what) {
    if (pos_ >= lines_.size()) {
      throw InputError(at(path_, end_line_) + ": file ends here; expected the " + what + " line");
    }
    return lines_[pos_++];
  }

  const Line* optionalNext() {
    while (pos_ < lines_.size() && trim(lines_[pos_].text).empty()) ++pos_;
    return pos_ < lines_.size() ? &lines_[pos_++] : nullptr;
  }

  double real(const Line& line, std::string_view field, const std::string& what,
              std::optional<double> if_empty = std::nullopt) const {
    if (trim(field).empty() && if_empty) return *if_empty;
    const auto v = parseReal(field);
    if (!v) fail(line, what + " " + inQuotes(trim(field)) + " is not a number");
    return *v;
  }

  void parseIdentification(Record& r) {
    std::string_view text = next("station name, device id, revision").text;
    if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);  // UTF-8 byte order mark
    const auto f = splitFields(text);
    const Line& line = lines_[pos_ - 1];
    if (f.size() == 2) {
      fail(line,
           "no revision year after station name and device id: a COMTRADE 1991 file, "
           "which is not supported (expected 1999 or 2013)");
    }
    if (f.size() != 3) fail(line, "expected station_name,rec_dev_id,rev_year");
    r.station_name = std::string(trim(f[0]));
    r.device_id = std::string(trim(f[1]));
    const std::string_view year = trim(f[2]);
    // IEC 60255-24:2001 is the 1999 revision under another number.
    if (year == "1999" || year == "2001") {
      r.revision = Revision::k1999;
    } else if (year == "2013") {
      r.revision = Revision::k2013;
    } else {
      fail(line, "revision year " + inQuotes(year) + " is not supported (expected 1999 or 2013)");
    }
  }

  std::pair<std::int64_t, std::int64_t> parseChannelCounts() {
    const Line& line = next("channel count (TT,##A,##D)");
    const auto f = splitFields(line.text);
    const std::string expected =
        "expected TT,##A,##D (total, then the analog count followed by A "
        "and the status count followed by D, e.g. 4,3A,1D)";
    if (f.size() != 3) fail(line, "channel count line " + inQuotes(line.text) + ": " + expected);
    const auto counted = [&](std::string_view field, char suffix) {
      field = trim(field);
      if (field.empty() || upperChar(field.back()) != suffix) {
        fail(line, "channel count line " + inQuotes(line.text) + ": " + expected);
      }
      const auto n = parseInt(field.substr(0, field.size() - 1));
      if (!n || *n < 0) fail(line, "channel count line " + inQuotes(line.text) + ": " + expected);
      return *n;
    };
    const auto total = parseInt(f[0]);
    if (!total || *total < 0) {
      fail(line, "channel count line " + inQuotes(line.text) + ": " + expected);
    }
    const std::int64_t n_analog = counted(f[1], 'A');
    const std::int64_t n_status = counted(f[2], 'D');
    if (*total != n_analog + n_status) {
      fail(line, "channel count line " + inQuotes(line.text) + ": total " + formatInt(*total) +
                     " is not " + formatInt(n_analog) + " analog + " + formatInt(n_status) +
                     " status channels");
    }
    return {n_analog, n_status};
  }

  AnalogChannel parseAnalog() {
    const Line& line = next("analog channel");
    const auto f = splitFields(line.text);
    if (f.size() != 13) {
      fail(line,
           "analog channel line: expected 13 fields (An,ch_id,ph,ccbm,uu,a,b,skew,min,max,"
           "primary,secondary,PS), found " +
               std::to_string(f.size()));
    }
    if (!parseInt(f[0]))
      fail(line, "analog channel index " + inQuotes(trim(f[0])) + " is not an integer");
    AnalogChannel ch;
    ch.name = std::string(trim(f[1]));
    ch.phase = std::string(trim(f[2]));
    ch.circuit = std::string(trim(f[3]));
    ch.unit = std::string(trim(f[4]));
    ch.a = real(line, f[5], "multiplier a");
    ch.b = real(line, f[6], "offset b", 0.0);
    ch.skew_us = real(line, f[7], "skew", 0.0);
    real(line, f[8], "min", 0.0);
    real(line, f[9], "max", 0.0);
    ch.primary = real(line, f[10], "primary ratio", 1.0);
    ch.secondary = real(line, f[11], "secondary ratio", 1.0);
    const std::string ps = upper(trim(f[12]));
    if (ps.empty() || ps == "P") {
      ch.ps = 'P';
    } else if (ps == "S") {
      ch.ps = 'S';
    } else {
      fail(line, "primary/secondary flag " + inQuotes(trim(f[12])) + " is not P or S");
    }
    return ch;
  }

  StatusChannel parseStatus() {
    const Line& line = next("status channel");
    const auto f = splitFields(line.text);
    if (f.size() != 5) {
      fail(line, "status channel line: expected 5 fields (Dn,ch_id,ph,ccbm,y), found " +
                     std::to_string(f.size()));
    }
    if (!parseInt(f[0]))
      fail(line, "status channel index " + inQuotes(trim(f[0])) + " is not an integer");
    StatusChannel ch;
    ch.name = std::string(trim(f[1]));
    ch.phase = std::string(trim(f[2]));
    ch.circuit = std::string(trim(f[3]));
    if (!trim(f[4]).empty()) {
      const auto y = parseInt(f[4]);
      if (!y || (*y != 0 && *y != 1))
        fail(line, "normal state " + inQuotes(trim(f[4])) + " is not 0 or 1");
      ch.normal_state = static_cast<int>(*y);
    }
    return ch;
  }

  void parseRates(Config& c) {
    const Line& nrates_line = next("number of sample rates");
    const auto nrates = parseInt(nrates_line.text);
    if (!nrates || *nrates < 0) {
      fail(nrates_line, "number of sample rates " + inQuotes(trim(nrates_line.text)) +
                            " is not a non-negative integer");
    }
    // nrates 0 still has one line "0,endsamp" giving the sample count.
    const std::int64_t lines = std::max<std::int64_t>(*nrates, 1);
    std::int64_t previous_end = 0;
    for (std::int64_t i = 0; i < lines; ++i) {
      const Line& line = next("sample rate (samp,endsamp)");
      const auto f = splitFields(line.text);
      if (f.size() != 2) fail(line, "expected samp,endsamp (sample rate [Hz], last sample number)");
      const double rate = real(line, f[0], "sample rate");
      const auto end = parseCount(f[1]);
      if (!end || *end < 0)
        fail(line, "last sample number " + inQuotes(trim(f[1])) + " is not a non-negative integer");
      if (*nrates > 0) {
        if (rate <= 0.0) fail(line, "sample rate " + inQuotes(trim(f[0])) + " is not positive");
        if (*end < previous_end) {
          fail(line, "last sample number " + formatInt(*end) +
                         " is before the previous stretch's " + formatInt(previous_end));
        }
        c.record.sample_rates.push_back({rate, *end});
      }
      previous_end = *end;
      c.total_samples = *end;
      c.samples_where = at(path_, line.number);
    }
  }

  DateTime parseDateTime(const Line& line, const std::string& what) const {
    const std::string bad =
        what + " " + inQuotes(trim(line.text)) + " is not dd/mm/yyyy,hh:mm:ss.ssssss";
    const auto f = splitFields(line.text);
    if (f.size() != 2) fail(line, bad);
    const auto date = splitFields(trim(f[0]), '/');
    const auto time = splitFields(trim(f[1]), ':');
    if (date.size() != 3 || time.size() != 3) fail(line, bad);
    const auto day = parseInt(date[0]), month = parseInt(date[1]), year = parseInt(date[2]);
    const auto hour = parseInt(time[0]), minute = parseInt(time[1]);
    if (!day || !month || !year || !hour || !minute) fail(line, bad);
    const std::string_view seconds_text = trim(time[2]);
    const std::size_t dot = seconds_text.find('.');
    const auto second = parseInt(seconds_text.substr(0, dot));
    if (!second) fail(line, bad);
    std::int64_t nanosecond = 0;
    if (dot != std::string_view::npos) {
      std::string digits(seconds_text.substr(dot + 1));
      if (digits.empty() || digits.find_first_not_of("0123456789") != std::string::npos)
        fail(line, bad);
      digits.resize(9, '0');  // pads, or drops digits below 1 ns
      nanosecond = *parseInt(digits);
    }
    return {static_cast<int>(*day),
            static_cast<int>(*month),
            static_cast<int>(*year),
            static_cast<int>(*hour),
            static_cast<int>(*minute),
            static_cast<int>(*second),
            static_cast<std::int32_t>(nanosecond)};
  }

  const std::string& path_;
  const std::vector<Line>& lines_;
  int end_line_;  // the line number after the last line, for "file ends here"
  std::size_t pos_ = 0;
};

int endLine(const std::vector<Line>& lines, int if_empty) {
  return lines.empty() ? if_empty : lines.back().number + 1;
}

// ---------------------------------------------------------------- .dat parsing

// Sets record.time_s from the stored timestamps (-1: missing), or from the sample rates
// when none is stored.
void setTimes(Config& c, const std::vector<std::int64_t>& ts, const std::string& data_path) {
  Record& r = c.record;
  const bool stored = std::any_of(ts.begin(), ts.end(), [](std::int64_t t) { return t > 0; });
  const bool have_rates = !r.sample_rates.empty();
  if (!stored) {
    if (!have_rates && ts.size() > 1) {
      throw InputError(c.samples_where + ": no sample rate (nrates 0) and " + data_path +
                       " holds no timestamps, so the sample times are unknown");
    }
    r.time_s = timesFromRates(r.sample_rates, static_cast<std::int64_t>(ts.size()));
    return;
  }
  std::vector<double> from_rates;
  if (have_rates) from_rates = timesFromRates(r.sample_rates, static_cast<std::int64_t>(ts.size()));
  r.time_s.resize(ts.size());
  for (std::size_t k = 0; k < ts.size(); ++k) {
    if (ts[k] >= 0) {
      r.time_s[k] = static_cast<double>(ts[k]) * c.timemult / 1e6;
    } else if (have_rates) {
      r.time_s[k] = from_rates[k];
    } else {
      throw InputError(data_path + ": sample " + std::to_string(k + 1) +
                       " has no timestamp and the configuration gives no sample rate");
    }
  }
}

void parseAsciiData(const std::vector<Line>& lines, const std::string& path, int end_line,
                    Config& c) {
  Record& r = c.record;
  const std::size_t n_analog = r.analog.size(), n_status = r.status.size();
  const std::size_t n = static_cast<std::size_t>(c.total_samples);
  const std::size_t n_fields = 2 + n_analog + n_status;
  // A .dat with fewer lines than the declared count fails below; sizing by the lines keeps a
  // corrupt count from allocating without bound first.
  const std::size_t capacity = std::min(n, lines.size());
  for (auto& ch : r.analog) ch.values.resize(capacity);
  for (auto& ch : r.status) ch.values.resize(capacity);
  std::vector<std::int64_t> ts(capacity, -1);
  const bool sentinel_99999 = r.revision == Revision::k1999;

  std::size_t k = 0;
  for (const Line& line : lines) {
    if (k == n) break;
    if (trim(line.text).empty()) continue;
    const auto fail = [&](const std::string& message) {
      throw InputError(at(path, line.number) + ": " + message);
    };
    auto f = splitFields(line.text);
    if (f.size() == n_fields + 1 && trim(f.back()).empty()) f.pop_back();  // trailing comma
    if (f.size() != n_fields) {
      fail("expected " + std::to_string(n_fields) + " fields (sample number, timestamp, " +
           std::to_string(n_analog) + " analog, " + std::to_string(n_status) + " status), found " +
           std::to_string(f.size()));
    }
    if (!parseInt(f[0])) fail("sample number " + inQuotes(trim(f[0])) + " is not an integer");
    if (!trim(f[1]).empty()) {
      const auto t = parseInt(f[1]);
      if (!t || *t < 0)
        fail("timestamp " + inQuotes(trim(f[1])) + " is not a non-negative integer");
      ts[k] = *t;
    }
    for (std::size_t i = 0; i < n_analog; ++i) {
      AnalogChannel& ch = r.analog[i];
      const std::string_view field = trim(f[2 + i]);
      if (field.empty()) {
        ch.values[k] = std::numeric_limits<double>::quiet_NaN();
        continue;
      }
      const auto raw = parseReal(field);
      if (!raw) {
        fail("analog channel " + std::to_string(i + 1) + " (" + ch.name + "): " + inQuotes(field) +
             " is not a number");
      }
      ch.values[k] = (sentinel_99999 && *raw == kAsciiMissing1999)
                         ? std::numeric_limits<double>::quiet_NaN()
                         : ch.a * *raw + ch.b;
    }
    for (std::size_t i = 0; i < n_status; ++i) {
      const auto v = parseInt(f[2 + n_analog + i]);
      if (!v || (*v != 0 && *v != 1)) {
        fail("status channel " + std::to_string(i + 1) + " (" + r.status[i].name +
             "): " + inQuotes(trim(f[2 + n_analog + i])) + " is not 0 or 1");
      }
      r.status[i].values[k] = static_cast<std::uint8_t>(*v);
    }
    ++k;
  }
  if (k < n) {
    throw InputError(at(path, end_line) + ": file ends after " + std::to_string(k) + " samples; " +
                     c.samples_where + " declares " + std::to_string(n));
  }
  setTimes(c, ts, path);
}

// `where` names the data for messages: the .dat path, or "file.cff:line" of the DAT section.
void parseBinaryData(std::string_view data, const std::string& where, Config& c) {
  Record& r = c.record;
  const std::size_t n_analog = r.analog.size(), n_status = r.status.size();
  const std::size_t n = static_cast<std::size_t>(c.total_samples);
  const std::size_t width = analogWidth(c.format);
  const std::size_t words = statusWords(n_status);
  const std::size_t sample_bytes = 8 + n_analog * width + 2 * words;
  if (data.size() / sample_bytes < n) {
    const std::size_t whole = data.size() / sample_bytes;
    throw InputError(where + ": byte " + std::to_string(data.size()) +
                     ": data ends inside sample " + std::to_string(whole + 1) + " of " +
                     std::to_string(n) + " (" + std::to_string(sample_bytes) + " bytes each, " +
                     std::to_string(n * sample_bytes) + " needed); " + c.samples_where +
                     " declares " + std::to_string(n) + " samples");
  }
  for (auto& ch : r.analog) ch.values.resize(n);
  for (auto& ch : r.status) ch.values.resize(n);
  std::vector<std::int64_t> ts(n, -1);
  const auto* p = reinterpret_cast<const unsigned char*>(data.data());
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  for (std::size_t k = 0; k < n; ++k, p += sample_bytes) {
    const std::uint32_t stamp = getU32(p + 4);
    if (stamp != kTimestampMissing) ts[k] = stamp;
    const unsigned char* v = p + 8;
    for (std::size_t i = 0; i < n_analog; ++i, v += width) {
      AnalogChannel& ch = r.analog[i];
      switch (c.format) {
        case DataFormat::kBinary: {
          const auto raw = static_cast<std::int16_t>(getU16(v));
          ch.values[k] = raw == kInt16Missing ? kNaN : ch.a * raw + ch.b;
          break;
        }
        case DataFormat::kBinary32: {
          const auto raw = static_cast<std::int32_t>(getU32(v));
          ch.values[k] = raw == kInt32Missing ? kNaN : ch.a * raw + ch.b;
          break;
        }
        case DataFormat::kFloat32: {
          const double raw = bitsFloat(getU32(v));
          ch.values[k] = std::isnan(raw) ? kNaN : ch.a * raw + ch.b;
          break;
        }
        case DataFormat::kAscii:
          MG_ASSERT(false);
      }
    }
    for (std::size_t i = 0; i < n_status; ++i) {
      const std::uint16_t word = getU16(v + 2 * (i / 16));
      r.status[i].values[k] = static_cast<std::uint8_t>((word >> (i % 16)) & 1u);
    }
  }
  setTimes(c, ts, where);
}

std::string lowerExtension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return ext;
}

// The .dat beside a .cfg: same stem, extension in the .cfg's case first, then the other case.
std::string dataPathFor(const std::string& cfg_path) {
  std::filesystem::path p(cfg_path);
  const std::string ext = p.extension().string();
  const bool upper_case = ext.size() == 4 && ext[1] == 'C';
  std::filesystem::path first = p, second = p;
  first.replace_extension(upper_case ? ".DAT" : ".dat");
  second.replace_extension(upper_case ? ".dat" : ".DAT");
  std::error_code ec;
  if (!std::filesystem::exists(first, ec) && std::filesystem::exists(second, ec)) {
    return second.string();
  }
  return first.string();
}

struct CffHeader {
  std::string type;  // CFG, INF, HDR, DAT
  std::optional<DataFormat> format;
  std::optional<std::int64_t> bytes;
};

// "--- file type: DAT BINARY: 90 ---" and the like, in any case.
std::optional<CffHeader> parseCffHeader(std::string_view text, const std::string& path, int line) {
  const std::string u = upper(trim(text));
  const std::string prefix = "--- FILE TYPE:";
  if (u.size() < prefix.size() + 3 || u.compare(0, prefix.size(), prefix) != 0 ||
      u.compare(u.size() - 3, 3, "---") != 0) {
    return std::nullopt;
  }
  const std::string_view inner =
      trim(std::string_view(u).substr(prefix.size(), u.size() - prefix.size() - 3));
  CffHeader h;
  const std::size_t space = inner.find(' ');
  h.type = std::string(inner.substr(0, space));
  if (h.type == "DAT") {
    const std::string_view rest = space == std::string_view::npos ? "" : trim(inner.substr(space));
    const auto parts = splitFields(rest, ':');
    h.format = parseFormat(parts[0]);
    if (!h.format) {
      throw InputError(at(path, line) + ": DAT section format " + inQuotes(trim(parts[0])) +
                       " is not one of ASCII, BINARY, BINARY32, FLOAT32");
    }
    if (parts.size() > 1) {
      const auto bytes = parseInt(parts[1]);
      if (!bytes || *bytes < 0) {
        throw InputError(at(path, line) + ": DAT section byte count " + inQuotes(trim(parts[1])) +
                         " is not a non-negative integer");
      }
      h.bytes = *bytes;
    }
  }
  return h;
}

Record readCff(const std::string& path) {
  const std::string content = readFile(path, "COMTRADE file");
  std::vector<Line> cfg_lines, dat_lines;
  std::string section;
  bool have_cfg = false, have_dat = false;
  int dat_line = 0;
  std::optional<DataFormat> dat_format;
  std::string_view binary;
  int number = 1;
  int last_line = 0;
  std::size_t pos = 0;
  const std::string_view all(content);
  while (pos < all.size()) {
    std::size_t end = all.find('\n', pos);
    const std::size_t next = end == std::string_view::npos ? all.size() : end + 1;
    if (end == std::string_view::npos) end = all.size();
    std::string_view text = all.substr(pos, end - pos);
    if (!text.empty() && text.back() == '\r') text.remove_suffix(1);
    last_line = number;
    if (const auto h = parseCffHeader(text, path, number)) {
      section = h->type;
      if (section == "CFG") have_cfg = true;
      if (section == "DAT") {
        have_dat = true;
        dat_line = number;
        dat_format = h->format;
        if (*h->format != DataFormat::kAscii) {
          // Binary data runs from the next byte to the byte count, or to the end of the file.
          const std::size_t available = all.size() - next;
          const std::size_t bytes =
              h->bytes ? std::min<std::size_t>(static_cast<std::size_t>(*h->bytes), available)
                       : available;
          binary = all.substr(next, bytes);
          break;
        }
      }
    } else if (section == "CFG") {
      cfg_lines.push_back({text, number});
    } else if (section == "DAT") {
      dat_lines.push_back({text, number});
    }
    pos = next;
    ++number;
  }
  if (!have_cfg) throw InputError(path + ": no '--- file type: CFG ---' section");
  if (!have_dat) throw InputError(path + ": no '--- file type: DAT ... ---' section");
  const int cfg_end = cfg_lines.empty() ? 1 : cfg_lines.back().number + 1;
  Config c = CfgParser(path, cfg_lines, cfg_end).parse();
  if (*dat_format != c.format) {
    throw InputError(at(path, dat_line) + ": DAT section is " + formatName(*dat_format) +
                     " but the configuration's file type says " + formatName(c.format));
  }
  if (c.format == DataFormat::kAscii) {
    parseAsciiData(dat_lines, path, endLine(dat_lines, last_line + 1), c);
  } else {
    parseBinaryData(binary, at(path, dat_line) + " (DAT section)", c);
  }
  return std::move(c.record);
}

// ---------------------------------------------------------------- writing helpers

struct Scale {
  double a = 1.0;
  double b = 0.0;
};

double fullScale(DataFormat format) {
  return format == DataFormat::kBinary32 ? kInt32Full : kInt16Full;
}

// a and b that map [range.min, range.max] onto the whole symmetric raw range.
Scale chooseScale(DataFormat format, ValueRange range) {
  if (format == DataFormat::kFloat32) return {1.0, 0.0};
  const double full = fullScale(format);
  const double b = 0.5 * range.min + 0.5 * range.max;
  const double half = 0.5 * range.max - 0.5 * range.min;
  if (half > 0.0) return {half / full, b};
  // A constant channel: raw 0 is exact; give it room for |b| either side.
  return {(b != 0.0 ? std::abs(b) : 1.0) / full, b};
}

}  // namespace

DateTime dateTimeAfterEpoch(std::int64_t ns) {
  MG_ASSERT(ns >= 0);
  constexpr std::int64_t kNsPerDay = 86400LL * 1000000000LL;
  const std::int64_t days = ns / kNsPerDay, in_day = ns % kNsPerDay;
  // Days to a civil date: H. Hinnant, "chrono-Compatible Low-Level Date Algorithms",
  // civil_from_days, for days >= 0 since 1970-01-01.
  const std::int64_t z = days + 719468, era = z / 146097, doe = z - era * 146097;
  const std::int64_t yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
  const std::int64_t doy = doe - (365 * yoe + yoe / 4 - yoe / 100), mp = (5 * doy + 2) / 153;
  DateTime t;
  t.day = static_cast<int>(doy - (153 * mp + 2) / 5 + 1);
  t.month = static_cast<int>(mp < 10 ? mp + 3 : mp - 9);
  t.year = static_cast<int>(yoe + era * 400 + (t.month <= 2 ? 1 : 0));
  const std::int64_t s = in_day / 1000000000LL;
  t.hour = static_cast<int>(s / 3600);
  t.minute = static_cast<int>(s / 60 % 60);
  t.second = static_cast<int>(s % 60);
  t.nanosecond = static_cast<std::int32_t>(in_day % 1000000000LL);
  return t;
}

namespace {

std::string formatDateTime(const DateTime& t, Revision revision) {
  char buffer[64];
  const bool nanoseconds = revision == Revision::k2013 && t.nanosecond % 1000 != 0;
  if (nanoseconds) {
    std::snprintf(buffer, sizeof buffer, "%02d/%02d/%04d,%02d:%02d:%02d.%09d", t.day, t.month,
                  t.year, t.hour, t.minute, t.second, static_cast<int>(t.nanosecond));
  } else {
    std::snprintf(buffer, sizeof buffer, "%02d/%02d/%04d,%02d:%02d:%02d.%06d", t.day, t.month,
                  t.year, t.hour, t.minute, t.second, static_cast<int>(t.nanosecond / 1000));
  }
  return buffer;
}

void checkText(ProblemList& problems, const std::string& field, const std::string& value) {
  if (value.find_first_of(",\r\n") != std::string::npos) {
    problems.add(field + " " + inQuotes(value) +
                 ": a comma or line break cannot be written into a .cfg field");
  }
}

void checkDateTime(ProblemList& problems, const std::string& field, const DateTime& t) {
  if (t.day < 1 || t.day > 31 || t.month < 1 || t.month > 12 || t.year < 0 || t.year > 9999 ||
      t.hour < 0 || t.hour > 23 || t.minute < 0 || t.minute > 59 || t.second < 0 || t.second > 60 ||
      t.nanosecond < 0 || t.nanosecond > 999999999) {
    problems.add(field +
                 ": not a valid date and time (day 1-31, month 1-12, year 0-9999, hour "
                 "0-23, minute 0-59, second 0-60, nanosecond 0-999999999)");
  }
}

}  // namespace

const char* formatName(DataFormat format) {
  switch (format) {
    case DataFormat::kAscii:
      return "ASCII";
    case DataFormat::kBinary:
      return "BINARY";
    case DataFormat::kBinary32:
      return "BINARY32";
    case DataFormat::kFloat32:
      return "FLOAT32";
  }
  return "?";
}

// ---------------------------------------------------------------- read

Record read(const std::string& path) {
  if (lowerExtension(path) == ".cff") return readCff(path);
  const std::string cfg_text = readFile(path, "configuration file");
  const std::vector<Line> cfg_lines = splitLines(cfg_text);
  Config c = CfgParser(path, cfg_lines, endLine(cfg_lines, 1)).parse();
  const std::string data_path = dataPathFor(path);
  const std::string data = readFile(data_path, "data file (for " + path + ")");
  if (c.format == DataFormat::kAscii) {
    const std::vector<Line> lines = splitLines(data);
    parseAsciiData(lines, data_path, endLine(lines, 1), c);
  } else {
    parseBinaryData(data, data_path, c);
  }
  return std::move(c.record);
}

// ---------------------------------------------------------------- StreamWriter

struct StreamWriter::State {
  std::string cfg_path;
  std::string dat_path;
  DataFormat format = DataFormat::kAscii;
  Revision revision = Revision::k2013;
  std::size_t n_analog = 0;
  std::size_t n_status = 0;
  // The .cfg around the parts that depend on the samples written (the FLOAT32 min/max and the
  // sample count): head, each analog line as prefix + min,max + suffix, middle, rates, tail.
  std::string cfg_head;
  std::vector<std::string> analog_prefix;
  std::vector<std::string> analog_suffix;
  std::string cfg_middle;
  std::vector<SampleRate> rates;
  std::string cfg_tail;
  std::vector<Scale> scales;
  std::vector<double> observed_min;  // FLOAT32: the .cfg min/max are the values written
  std::vector<double> observed_max;
  std::ofstream dat;
  std::string row;  // scratch for one sample
  std::int64_t samples = 0;
  std::int64_t clipped = 0;
  bool open = false;
};

StreamWriter::StreamWriter() = default;

StreamWriter::~StreamWriter() {
  if (!isOpen()) return;
  try {
    close();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "comtrade: closing %s failed: %s\n", state_->cfg_path.c_str(), e.what());
  }
}

StreamWriter::StreamWriter(StreamWriter&&) noexcept = default;

StreamWriter& StreamWriter::operator=(StreamWriter&& other) noexcept {
  if (this != &other) {
    StreamWriter closing(std::move(*this));  // closes what this held, as its destructor runs
    state_ = std::move(other.state_);
  }
  return *this;
}

bool StreamWriter::isOpen() const { return state_ && state_->open; }
std::int64_t StreamWriter::sampleCount() const { return state_ ? state_->samples : 0; }
std::int64_t StreamWriter::clippedCount() const { return state_ ? state_->clipped : 0; }

double StreamWriter::multiplier(std::size_t channel) const {
  MG_ASSERT(state_ && channel < state_->scales.size());
  return state_->scales[channel].a;
}

double StreamWriter::offset(std::size_t channel) const {
  MG_ASSERT(state_ && channel < state_->scales.size());
  return state_->scales[channel].b;
}

void StreamWriter::open(const std::string& base_path, DataFormat format, const Record& layout,
                        std::span<const ValueRange> analog_ranges) {
  if (isOpen()) close();
  const bool is2013 = layout.revision == Revision::k2013;
  ProblemList problems;
  const std::string where = base_path + ".cfg: ";
  if (!is2013 && (format == DataFormat::kBinary32 || format == DataFormat::kFloat32)) {
    problems.add(where + "data format " + formatName(format) +
                 " needs revision 2013 (the 1999 revision has ASCII and BINARY only)");
  }
  checkText(problems, where + "Record.station_name", layout.station_name);
  checkText(problems, where + "Record.device_id", layout.device_id);
  if (!std::isfinite(layout.line_frequency_Hz) || layout.line_frequency_Hz < 0.0) {
    problems.add(where + "Record.line_frequency_Hz " + shortest(layout.line_frequency_Hz) +
                 ": must be a non-negative number");
  }
  for (std::size_t i = 0; i < layout.sample_rates.size(); ++i) {
    const SampleRate& s = layout.sample_rates[i];
    const std::string field = where + "Record.sample_rates[" + std::to_string(i) + "]";
    if (!std::isfinite(s.rate_Hz) || s.rate_Hz <= 0.0) {
      problems.add(field + ".rate_Hz " + shortest(s.rate_Hz) + ": must be positive");
    }
    if (i + 1 < layout.sample_rates.size() &&
        (s.last_sample < 1 || (i > 0 && s.last_sample <= layout.sample_rates[i - 1].last_sample))) {
      problems.add(field + ".last_sample " + formatInt(s.last_sample) +
                   ": must be at least 1 and after the previous stretch's last sample");
    }
  }
  checkDateTime(problems, where + "Record.start", layout.start);
  checkDateTime(problems, where + "Record.trigger", layout.trigger);
  if (is2013) {
    checkText(problems, where + "Record.time_code", layout.time_code);
    checkText(problems, where + "Record.local_code", layout.local_code);
    if (layout.tmq_code.size() != 1 ||
        !std::isxdigit(static_cast<unsigned char>(layout.tmq_code[0]))) {
      problems.add(where + "Record.tmq_code " + inQuotes(layout.tmq_code) +
                   ": must be one hexadecimal digit 0-F");
    }
    if (layout.leap_second < 0 || layout.leap_second > 3) {
      problems.add(where + "Record.leap_second " + std::to_string(layout.leap_second) +
                   ": must be 0, 1, 2 or 3");
    }
  }
  if (analog_ranges.size() != layout.analog.size()) {
    problems.add(where + "analog_ranges has " + std::to_string(analog_ranges.size()) +
                 " entries for " + std::to_string(layout.analog.size()) + " analog channels");
  }
  for (std::size_t i = 0; i < layout.analog.size(); ++i) {
    const AnalogChannel& ch = layout.analog[i];
    const std::string field = where + "Record.analog[" + std::to_string(i) + "] (" + ch.name + ")";
    checkText(problems, field + ".name", ch.name);
    checkText(problems, field + ".phase", ch.phase);
    checkText(problems, field + ".circuit", ch.circuit);
    checkText(problems, field + ".unit", ch.unit);
    if (upperChar(ch.ps) != 'P' && upperChar(ch.ps) != 'S') {
      problems.add(field + ".ps " + inQuotes(std::string(1, ch.ps)) + ": must be 'P' or 'S'");
    }
    if (!std::isfinite(ch.primary) || !std::isfinite(ch.secondary) || !std::isfinite(ch.skew_us)) {
      problems.add(field + ": primary, secondary and skew_us must be finite");
    }
    if (i < analog_ranges.size()) {
      const ValueRange& range = analog_ranges[i];
      if (!std::isfinite(range.min) || !std::isfinite(range.max) || range.min > range.max) {
        problems.add(where + "analog_ranges[" + std::to_string(i) + "] (" + ch.name + ") [" +
                     shortest(range.min) + ", " + shortest(range.max) +
                     "]: must be finite with min <= max");
      }
    }
  }
  for (std::size_t i = 0; i < layout.status.size(); ++i) {
    const StatusChannel& ch = layout.status[i];
    const std::string field = where + "Record.status[" + std::to_string(i) + "] (" + ch.name + ")";
    checkText(problems, field + ".name", ch.name);
    checkText(problems, field + ".phase", ch.phase);
    checkText(problems, field + ".circuit", ch.circuit);
    if (ch.normal_state != 0 && ch.normal_state != 1) {
      problems.add(field + ".normal_state " + std::to_string(ch.normal_state) + ": must be 0 or 1");
    }
  }
  problems.throwIfAny();

  auto s = std::make_unique<State>();
  s->cfg_path = base_path + ".cfg";
  s->dat_path = base_path + ".dat";
  s->format = format;
  s->revision = layout.revision;
  s->n_analog = layout.analog.size();
  s->n_status = layout.status.size();
  s->rates = layout.sample_rates;

  s->cfg_head = layout.station_name + "," + layout.device_id + "," + (is2013 ? "2013" : "1999") +
                kEol + std::to_string(s->n_analog + s->n_status) + "," +
                std::to_string(s->n_analog) + "A," + std::to_string(s->n_status) + "D" + kEol;
  for (std::size_t i = 0; i < s->n_analog; ++i) {
    const AnalogChannel& ch = layout.analog[i];
    const Scale scale = chooseScale(format, analog_ranges[i]);
    s->scales.push_back(scale);
    s->analog_prefix.push_back(std::to_string(i + 1) + "," + ch.name + "," + ch.phase + "," +
                               ch.circuit + "," + ch.unit + "," + shortest(scale.a) + "," +
                               shortest(scale.b) + "," + shortest(ch.skew_us) + ",");
    s->analog_suffix.push_back("," + shortest(ch.primary) + "," + shortest(ch.secondary) + "," +
                               std::string(1, upperChar(ch.ps)) + kEol);
  }
  s->observed_min.assign(s->n_analog, std::numeric_limits<double>::infinity());
  s->observed_max.assign(s->n_analog, -std::numeric_limits<double>::infinity());
  for (std::size_t i = 0; i < s->n_status; ++i) {
    const StatusChannel& ch = layout.status[i];
    s->cfg_middle += std::to_string(i + 1) + "," + ch.name + "," + ch.phase + "," + ch.circuit +
                     "," + std::to_string(ch.normal_state) + kEol;
  }
  s->cfg_middle += shortest(layout.line_frequency_Hz) + kEol;
  s->cfg_tail = formatDateTime(layout.start, layout.revision) + kEol +
                formatDateTime(layout.trigger, layout.revision) + kEol + formatName(format) + kEol +
                "1" + kEol;
  if (is2013) {
    s->cfg_tail += layout.time_code + "," + layout.local_code + kEol;
    s->cfg_tail += upper(layout.tmq_code) + "," + std::to_string(layout.leap_second) + kEol;
  }

  s->dat.open(s->dat_path, std::ios::binary | std::ios::trunc);
  if (!s->dat) {
    throw InputError(s->dat_path + ": cannot open for writing: " + std::strerror(errno));
  }
  s->open = true;
  state_ = std::move(s);
  try {
    writeCfg();
  } catch (...) {
    state_->open = false;
    state_->dat.close();
    throw;
  }
}

void StreamWriter::append(double t_s, std::span<const double> analog,
                          std::span<const std::uint8_t> status) {
  MG_ASSERT(isOpen());
  State& s = *state_;
  MG_ASSERT(analog.size() == s.n_analog);
  MG_ASSERT(status.size() == s.n_status);

  const bool ascii = s.format == DataFormat::kAscii;
  const std::int64_t limit = ascii ? kMaxAsciiTimestamp : kMaxBinaryTimestamp;
  const std::int64_t n = s.samples + 1;
  if (!(t_s >= 0.0) || !(t_s * 1e6 <= static_cast<double>(limit))) {
    throw InputError(s.dat_path + ": sample " + std::to_string(n) + ": time " + shortest(t_s) +
                     " s is outside what the " + formatName(s.format) +
                     " timestamp holds in microseconds (0 to " +
                     shortest(static_cast<double>(limit) / 1e6) + " s after the start)");
  }
  const std::int64_t ts = std::llround(t_s * 1e6);

  std::string& row = s.row;
  row.clear();
  if (ascii) {
    row += formatInt(n);
    row += ',';
    row += formatInt(ts);
  } else {
    putU32(row, static_cast<std::uint32_t>(n));
    putU32(row, static_cast<std::uint32_t>(ts));
  }
  const double full = fullScale(s.format);
  for (std::size_t i = 0; i < s.n_analog; ++i) {
    const double v = analog[i];
    if (s.format == DataFormat::kFloat32) {
      float f = static_cast<float>(v);
      if (std::isinf(f)) {  // beyond float range: the .cfg min/max must stay numbers
        f = f > 0 ? std::numeric_limits<float>::max() : std::numeric_limits<float>::lowest();
        ++s.clipped;
      }
      if (std::isnan(f)) {
        putU32(row, kFloat32MissingBits);
      } else {
        putU32(row, floatBits(f));
        s.observed_min[i] = std::min(s.observed_min[i], static_cast<double>(f));
        s.observed_max[i] = std::max(s.observed_max[i], static_cast<double>(f));
      }
      continue;
    }
    std::optional<std::int64_t> raw;
    if (!std::isnan(v)) {
      double q = std::nearbyint((v - s.scales[i].b) / s.scales[i].a);
      if (!(q <= full && q >= -full)) {
        q = q > 0 ? full : -full;
        ++s.clipped;
      }
      raw = static_cast<std::int64_t>(q);
    }
    switch (s.format) {
      case DataFormat::kAscii:
        row += ',';
        if (raw) {
          row += formatInt(*raw);
        } else if (s.revision == Revision::k1999) {
          row += "99999";
        }
        break;
      case DataFormat::kBinary:
        putU16(row, static_cast<std::uint16_t>(raw ? *raw : kInt16Missing));
        break;
      case DataFormat::kBinary32:
        putU32(row, static_cast<std::uint32_t>(raw ? *raw : kInt32Missing));
        break;
      case DataFormat::kFloat32:
        break;
    }
  }
  if (ascii) {
    for (std::size_t i = 0; i < s.n_status; ++i) row += status[i] != 0 ? ",1" : ",0";
    row += kEol;
  } else {
    for (std::size_t w = 0; w < statusWords(s.n_status); ++w) {
      std::uint16_t word = 0;
      for (std::size_t bit = 0; bit < 16 && 16 * w + bit < s.n_status; ++bit) {
        if (status[16 * w + bit] != 0) word = static_cast<std::uint16_t>(word | (1u << bit));
      }
      putU16(row, word);
    }
  }
  s.dat.write(row.data(), static_cast<std::streamsize>(row.size()));
  if (!s.dat) throw InputError(s.dat_path + ": write failed at sample " + std::to_string(n));
  s.samples = n;
}

void StreamWriter::flush() {
  MG_ASSERT(isOpen());
  state_->dat.flush();
  if (!state_->dat) throw InputError(state_->dat_path + ": write failed");
  writeCfg();
}

void StreamWriter::close() {
  if (!isOpen()) return;
  State& s = *state_;
  s.open = false;  // even if what follows throws, the writer is closed
  s.dat.close();
  if (!s.dat) throw InputError(s.dat_path + ": write failed on close");
  writeCfg();
}

void StreamWriter::writeCfg() {
  const State& s = *state_;
  std::string cfg = s.cfg_head;
  for (std::size_t i = 0; i < s.n_analog; ++i) {
    cfg += s.analog_prefix[i];
    if (s.format == DataFormat::kFloat32) {
      const bool any = s.observed_min[i] <= s.observed_max[i];
      cfg +=
          shortest(any ? s.observed_min[i] : 0.0) + "," + shortest(any ? s.observed_max[i] : 0.0);
    } else {
      const std::string full = formatInt(static_cast<std::int64_t>(fullScale(s.format)));
      cfg += "-" + full + "," + full;
    }
    cfg += s.analog_suffix[i];
  }
  cfg += s.cfg_middle;
  // The stretches that hold samples so far; the last one ends at the last sample written.
  if (s.rates.empty()) {
    cfg += std::string("0") + kEol + "0," + formatInt(s.samples) + kEol;
  } else {
    std::string lines;
    std::size_t count = 0;
    for (std::size_t i = 0; i < s.rates.size(); ++i) {
      const bool last = i + 1 == s.rates.size() || s.rates[i].last_sample >= s.samples;
      // A whole rate in plain digits ("100000", not "1e+05"), as readers expect a real there.
      lines += shortest(s.rates[i].rate_Hz, 1e15) + "," +
               formatInt(last ? s.samples : s.rates[i].last_sample) + kEol;
      ++count;
      if (last) break;
    }
    cfg += std::to_string(count) + kEol + lines;
  }
  cfg += s.cfg_tail;

  const std::string tmp_path = s.cfg_path + ".tmp";
  {
    std::ofstream out(tmp_path, std::ios::binary | std::ios::trunc);
    if (!out) throw InputError(tmp_path + ": cannot open for writing: " + std::strerror(errno));
    out.write(cfg.data(), static_cast<std::streamsize>(cfg.size()));
    out.close();
    if (!out) throw InputError(tmp_path + ": write failed");
  }
  std::error_code ec;
  std::filesystem::rename(tmp_path, s.cfg_path, ec);
  if (ec) throw InputError(s.cfg_path + ": cannot replace with " + tmp_path + ": " + ec.message());
}

// ---------------------------------------------------------------- write

void write(const Record& record, const std::string& base_path, DataFormat format) {
  ProblemList problems;
  const std::string where = base_path + ".cfg: ";
  std::size_t n = record.time_s.size();
  if (record.time_s.empty()) {
    if (!record.analog.empty()) {
      n = record.analog.front().values.size();
    } else if (!record.status.empty()) {
      n = record.status.front().values.size();
    }
    if (n > 0 && record.sample_rates.empty()) {
      problems.add(where +
                   "Record.time_s is empty and Record.sample_rates gives no rate to "
                   "derive the sample times from");
    }
  }
  for (std::size_t i = 0; i < record.analog.size(); ++i) {
    const auto& ch = record.analog[i];
    if (ch.values.size() != n) {
      problems.add(where + "Record.analog[" + std::to_string(i) + "] (" + ch.name +
                   ").values has " + std::to_string(ch.values.size()) + " samples, expected " +
                   std::to_string(n));
    }
  }
  for (std::size_t i = 0; i < record.status.size(); ++i) {
    const auto& ch = record.status[i];
    if (ch.values.size() != n) {
      problems.add(where + "Record.status[" + std::to_string(i) + "] (" + ch.name +
                   ").values has " + std::to_string(ch.values.size()) + " samples, expected " +
                   std::to_string(n));
    }
  }
  problems.throwIfAny();

  std::vector<ValueRange> ranges;
  for (const auto& ch : record.analog) {
    double lo = std::numeric_limits<double>::infinity();
    double hi = -lo;
    for (const double v : ch.values) {
      if (std::isfinite(v)) {
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
    }
    ranges.push_back(lo <= hi ? ValueRange{lo, hi} : ValueRange{0.0, 0.0});
  }
  const std::vector<double> derived =
      record.time_s.empty() ? timesFromRates(record.sample_rates, static_cast<std::int64_t>(n))
                            : std::vector<double>{};
  const std::vector<double>& times = record.time_s.empty() ? derived : record.time_s;

  StreamWriter writer;
  writer.open(base_path, format, record, ranges);
  std::vector<double> analog(record.analog.size());
  std::vector<std::uint8_t> status(record.status.size());
  for (std::size_t k = 0; k < n; ++k) {
    for (std::size_t i = 0; i < analog.size(); ++i) analog[i] = record.analog[i].values[k];
    for (std::size_t i = 0; i < status.size(); ++i) status[i] = record.status[i].values[k];
    writer.append(times[k], analog, status);
  }
  writer.close();
}

}  // namespace mg::comtrade
