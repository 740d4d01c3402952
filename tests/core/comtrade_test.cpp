#include "core/comtrade.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "core/error.h"

namespace mg::comtrade {
namespace {

namespace fs = std::filesystem;

// The reference samples (tests/data/comtrade_samples/SOURCE.md), in the source tree.
const std::string kSamples = std::string(MG_SOURCE_DIR) + "/tests/data/comtrade_samples/";

// A fresh directory per test, removed afterwards.
class TempDir {
 public:
  TempDir() {
    std::random_device random;
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = std::string("mg_comtrade_") + info->name() + "_" + std::to_string(random());
    for (char& c : name) {
      if (c == '/') c = '_';
    }
    path_ = fs::temp_directory_path() / name;
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  fs::path path_;
};

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

void spit(const std::string& path, const std::string& content) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << content;
}

// Replaces line `number` (1-based) of a text with `replacement`, keeping the line ends.
std::string replaceLine(const std::string& text, int number, const std::string& replacement) {
  std::size_t begin = 0;
  for (int i = 1; i < number; ++i) begin = text.find('\n', begin) + 1;
  std::size_t end = text.find('\n', begin);
  if (end > begin && text[end - 1] == '\r') --end;
  return text.substr(0, begin) + replacement + text.substr(end);
}

std::string errorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

constexpr double kVpeak = 230.0 * std::numbers::sqrt2;  // [V] 230 V rms phase-neutral
constexpr double kRate_Hz = 10000.0;
constexpr int kSampleCount = 400;  // 40 ms: two cycles of 50 Hz
constexpr int kBreakerCloses = 200;

// A 3-phase 50 Hz sine at 10 kHz with a breaker status stepping 0 -> 1 half way.
Record threePhaseRecord(Revision revision) {
  Record r;
  r.station_name = "MG_TEST";
  r.device_id = "MGSIM";
  r.revision = revision;
  r.line_frequency_Hz = 50.0;
  r.sample_rates = {{kRate_Hz, kSampleCount}};
  r.start = {15, 3, 2024, 12, 30, 45, 123456000};
  r.trigger = {15, 3, 2024, 12, 30, 45, 143456000};
  r.time_code = "+1";
  r.local_code = "+1";
  r.tmq_code = "0";
  r.leap_second = 0;
  const char* phases[] = {"A", "B", "C"};
  for (int p = 0; p < 3; ++p) {
    AnalogChannel ch;
    ch.name = std::string("V") + phases[p] + "_R1";
    ch.phase = phases[p];
    ch.circuit = "R1";
    ch.unit = "V";
    ch.primary = 400.0;
    ch.secondary = 1.0;
    ch.ps = 'P';
    r.analog.push_back(ch);
  }
  StatusChannel brk;
  brk.name = "BRK_S1";
  brk.circuit = "S1";
  brk.normal_state = 0;
  r.status.push_back(brk);
  for (int k = 0; k < kSampleCount; ++k) {
    const double t = k / kRate_Hz;
    r.time_s.push_back(t);
    for (int p = 0; p < 3; ++p) {
      const double angle = 2.0 * std::numbers::pi * 50.0 * t - p * 2.0 * std::numbers::pi / 3.0;
      r.analog[p].values.push_back(kVpeak * std::sin(angle));
    }
    r.status[0].values.push_back(k >= kBreakerCloses ? 1 : 0);
  }
  return r;
}

double fullScale(DataFormat format) {
  return format == DataFormat::kBinary32 ? 2147483647.0 : 32767.0;
}

// True if every LF in the text is preceded by CR.
bool allLinesEndInCrLf(const std::string& text) {
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (text[i] == '\n' && (i == 0 || text[i - 1] != '\r')) return false;
  }
  return !text.empty() && text.back() == '\n';
}

struct RoundTripCase {
  Revision revision;
  DataFormat format;
  const char* name;
};

class RoundTrip : public ::testing::TestWithParam<RoundTripCase> {};

TEST_P(RoundTrip, ValuesWithinQuantisationAndTimesExactToOneMicrosecond) {
  const auto [revision, format, name] = GetParam();
  TempDir dir;
  const Record in = threePhaseRecord(revision);
  const std::string base = dir.file("rec");
  write(in, base, format);
  const Record out = read(base + ".cfg");

  EXPECT_EQ(out.station_name, in.station_name);
  EXPECT_EQ(out.device_id, in.device_id);
  EXPECT_EQ(out.revision, revision);
  EXPECT_EQ(out.line_frequency_Hz, 50.0);
  ASSERT_EQ(out.sample_rates.size(), 1u);
  EXPECT_EQ(out.sample_rates[0].rate_Hz, kRate_Hz);
  EXPECT_EQ(out.sample_rates[0].last_sample, kSampleCount);
  EXPECT_EQ(out.start.day, 15);
  EXPECT_EQ(out.start.month, 3);
  EXPECT_EQ(out.start.year, 2024);
  EXPECT_EQ(out.start.hour, 12);
  EXPECT_EQ(out.start.minute, 30);
  EXPECT_EQ(out.start.second, 45);
  EXPECT_EQ(out.start.nanosecond, 123456000);
  EXPECT_EQ(out.trigger.nanosecond, 143456000);
  if (revision == Revision::k2013) {
    EXPECT_EQ(out.time_code, "+1");
    EXPECT_EQ(out.local_code, "+1");
  }

  ASSERT_EQ(out.time_s.size(), static_cast<std::size_t>(kSampleCount));
  for (int k = 0; k < kSampleCount; ++k) {
    EXPECT_EQ(std::llround(out.time_s[k] * 1e6), std::llround(in.time_s[k] * 1e6)) << k;
    EXPECT_LE(std::abs(out.time_s[k] - in.time_s[k]), 0.5e-6) << k;
  }

  ASSERT_EQ(out.analog.size(), 3u);
  for (int p = 0; p < 3; ++p) {
    const AnalogChannel& a_in = in.analog[p];
    const AnalogChannel& a_out = out.analog[p];
    EXPECT_EQ(a_out.name, a_in.name);
    EXPECT_EQ(a_out.phase, a_in.phase);
    EXPECT_EQ(a_out.circuit, "R1");
    EXPECT_EQ(a_out.unit, "V");
    EXPECT_EQ(a_out.primary, 400.0);
    EXPECT_EQ(a_out.secondary, 1.0);
    EXPECT_EQ(a_out.ps, 'P');
    ASSERT_EQ(a_out.values.size(), a_in.values.size());
    if (format == DataFormat::kFloat32) {
      EXPECT_EQ(a_out.a, 1.0);
      EXPECT_EQ(a_out.b, 0.0);
      for (int k = 0; k < kSampleCount; ++k) {
        EXPECT_EQ(a_out.values[k], static_cast<double>(static_cast<float>(a_in.values[k]))) << k;
      }
      continue;
    }
    // Full resolution: the channel's range spans the whole symmetric raw range.
    const auto [lo, hi] = std::minmax_element(a_in.values.begin(), a_in.values.end());
    EXPECT_NEAR(a_out.a, (*hi - *lo) / (2.0 * fullScale(format)), 1e-15 * kVpeak);
    EXPECT_NEAR(a_out.b, 0.5 * (*hi + *lo), 1e-12 * kVpeak);
    // |error| <= a/2, plus the rounding of a*raw + b in double.
    const double bound = a_out.a / 2.0 + 1e-12 * kVpeak;
    double worst = 0.0;
    for (int k = 0; k < kSampleCount; ++k) {
      worst = std::max(worst, std::abs(a_out.values[k] - a_in.values[k]));
    }
    EXPECT_LE(worst, bound) << a_in.name;
    // Not trivially exact: the integer formats do quantise.
    EXPECT_GT(worst, 0.0);
  }

  ASSERT_EQ(out.status.size(), 1u);
  EXPECT_EQ(out.status[0].name, "BRK_S1");
  EXPECT_EQ(out.status[0].circuit, "S1");
  EXPECT_EQ(out.status[0].normal_state, 0);
  EXPECT_EQ(out.status[0].values, in.status[0].values);

  // The files themselves: CR/LF line ends, timemult 1, and the 2013-only lines.
  const std::string cfg = slurp(base + ".cfg");
  EXPECT_TRUE(allLinesEndInCrLf(cfg));
  if (format == DataFormat::kAscii) {
    EXPECT_TRUE(allLinesEndInCrLf(slurp(base + ".dat")));
  }
  const std::string ft = std::string("\r\n") + formatName(format) + "\r\n1\r\n";
  if (revision == Revision::k2013) {
    EXPECT_NE(cfg.find(ft + "+1,+1\r\n0,0\r\n"), std::string::npos) << cfg;
    EXPECT_EQ(cfg.substr(0, 19), "MG_TEST,MGSIM,2013\r");
  } else {
    EXPECT_EQ(cfg.substr(cfg.size() - ft.size()), ft) << cfg;
    EXPECT_EQ(cfg.substr(0, 19), "MG_TEST,MGSIM,1999\r");
  }
  EXPECT_NE(cfg.find("\r\n15/03/2024,12:30:45.123456\r\n15/03/2024,12:30:45.143456\r\n"),
            std::string::npos);
  EXPECT_NE(cfg.find("\r\n1\r\n10000,400\r\n"), std::string::npos);
  if (format == DataFormat::kBinary || format == DataFormat::kBinary32 ||
      format == DataFormat::kFloat32) {
    const std::size_t row = 8 + 3 * (format == DataFormat::kBinary ? 2 : 4) + 2;
    EXPECT_EQ(fs::file_size(base + ".dat"), row * kSampleCount);
  }
}

INSTANTIATE_TEST_SUITE_P(
    EachRevisionAndFormat, RoundTrip,
    ::testing::Values(RoundTripCase{Revision::k1999, DataFormat::kAscii, "Rev1999Ascii"},
                      RoundTripCase{Revision::k1999, DataFormat::kBinary, "Rev1999Binary"},
                      RoundTripCase{Revision::k2013, DataFormat::kAscii, "Rev2013Ascii"},
                      RoundTripCase{Revision::k2013, DataFormat::kBinary, "Rev2013Binary"},
                      RoundTripCase{Revision::k2013, DataFormat::kBinary32, "Rev2013Binary32"},
                      RoundTripCase{Revision::k2013, DataFormat::kFloat32, "Rev2013Float32"}),
    [](const auto& test) { return std::string(test.param.name); });

// A run's time as a .cfg timestamp: dates checked against GNU date -u -d @SECONDS (a leap day
// in 2000, none in 2100, the last nanosecond of a day).
TEST(ComtradeDateTime, AfterTheEpoch) {
  auto expect = [](std::int64_t ns, int d, int mo, int y, int h, int mi, int s, int frac) {
    const DateTime t = dateTimeAfterEpoch(ns);
    EXPECT_EQ(t.day, d) << ns;
    EXPECT_EQ(t.month, mo) << ns;
    EXPECT_EQ(t.year, y) << ns;
    EXPECT_EQ(t.hour, h) << ns;
    EXPECT_EQ(t.minute, mi) << ns;
    EXPECT_EQ(t.second, s) << ns;
    EXPECT_EQ(t.nanosecond, frac) << ns;
  };
  constexpr std::int64_t kS = 1000000000;
  expect(0, 1, 1, 1970, 0, 0, 0, 0);
  expect(60 * kS / 1000, 1, 1, 1970, 0, 0, 0, 60000000);  // 60 ms: a trigger at t = 0.06 s
  expect(86400 * kS - 1, 1, 1, 1970, 23, 59, 59, 999999999);
  expect(951782400 * kS, 29, 2, 2000, 0, 0, 0, 0);
  expect(4107542399 * kS + 5, 28, 2, 2100, 23, 59, 59, 5);
  expect(4107542400 * kS, 1, 3, 2100, 0, 0, 0, 0);
}

TEST(ComtradeWriter, OffsetCentresAnAsymmetricRange) {
  TempDir dir;
  Record r;
  r.station_name = "S";
  r.device_id = "D";
  r.sample_rates = {{1000.0, 3}};
  AnalogChannel vdc;
  vdc.name = "VDC";
  vdc.unit = "V";
  vdc.values = {700.0, 750.0, 800.0};
  r.analog.push_back(vdc);
  for (const DataFormat format : {DataFormat::kBinary, DataFormat::kBinary32}) {
    write(r, dir.file("dc"), format);
    const Record out = read(dir.file("dc.cfg"));
    EXPECT_DOUBLE_EQ(out.analog[0].a, 50.0 / fullScale(format));
    EXPECT_EQ(out.analog[0].b, 750.0);
    // Times came from the sample rate, as time_s was empty.
    EXPECT_EQ(out.time_s, (std::vector<double>{0.0, 1e-3, 2e-3}));
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(out.analog[0].values[k], vdc.values[k], out.analog[0].a / 2.0 + 1e-12);
    }
  }
}

TEST(ComtradeWriter, MissingValuesRoundTripAsNaN) {
  TempDir dir;
  Record r = threePhaseRecord(Revision::k2013);
  r.analog[1].values[5] = std::numeric_limits<double>::quiet_NaN();
  for (const DataFormat format :
       {DataFormat::kAscii, DataFormat::kBinary, DataFormat::kBinary32, DataFormat::kFloat32}) {
    write(r, dir.file("gap"), format);
    const Record out = read(dir.file("gap.cfg"));
    EXPECT_TRUE(std::isnan(out.analog[1].values[5])) << formatName(format);
    EXPECT_FALSE(std::isnan(out.analog[1].values[4])) << formatName(format);
    EXPECT_FALSE(std::isnan(out.analog[0].values[5])) << formatName(format);
  }
  // ASCII: an empty field in 2013, the 99999 sentinel in 1999.
  write(r, dir.file("gap2013"), DataFormat::kAscii);
  EXPECT_NE(slurp(dir.file("gap2013.dat")).find("\r\n6,500,"), std::string::npos);
  const std::string dat2013 = slurp(dir.file("gap2013.dat"));
  const std::size_t row6 = dat2013.find("\r\n6,500,") + 2;
  const std::string line6 = dat2013.substr(row6, dat2013.find('\r', row6) - row6);
  EXPECT_NE(line6.find(",,"), std::string::npos) << line6;
  r.revision = Revision::k1999;
  write(r, dir.file("gap1999"), DataFormat::kAscii);
  const std::string dat1999 = slurp(dir.file("gap1999.dat"));
  const std::size_t row = dat1999.find("\r\n6,500,") + 2;
  const std::string line = dat1999.substr(row, dat1999.find('\r', row) - row);
  EXPECT_NE(line.find(",99999,"), std::string::npos) << line;
  EXPECT_TRUE(std::isnan(read(dir.file("gap1999.cfg")).analog[1].values[5]));
}

TEST(ComtradeWriter, RejectsAnInconsistentRecordListingEveryProblem) {
  TempDir dir;
  Record r = threePhaseRecord(Revision::k1999);
  r.analog[0].name = "VA,R1";
  r.status[0].values.pop_back();
  try {
    write(r, dir.file("bad"), DataFormat::kAscii);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    ASSERT_EQ(e.problems().size(), 1u);  // sizes are checked before the layout
    EXPECT_EQ(e.problems()[0], dir.file("bad") +
                                   ".cfg: Record.status[0] (BRK_S1).values has 399 "
                                   "samples, expected 400");
  }
  r.status[0].values.push_back(1);
  try {
    write(r, dir.file("bad"), DataFormat::kBinary32);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    ASSERT_EQ(e.problems().size(), 2u);
    EXPECT_EQ(e.problems()[0], dir.file("bad") +
                                   ".cfg: data format BINARY32 needs revision 2013 "
                                   "(the 1999 revision has ASCII and BINARY only)");
    EXPECT_EQ(e.problems()[1], dir.file("bad") +
                                   ".cfg: Record.analog[0] (VA,R1).name 'VA,R1': a "
                                   "comma or line break cannot be written into a "
                                   ".cfg field");
  }
  EXPECT_FALSE(fs::exists(dir.file("bad.cfg")));
  EXPECT_FALSE(fs::exists(dir.file("bad.dat")));
}

// ------------------------------------------------------------------ StreamWriter

Record streamLayout() {
  Record layout = threePhaseRecord(Revision::k2013);
  layout.time_s.clear();
  for (auto& ch : layout.analog) ch.values.clear();
  for (auto& ch : layout.status) ch.values.clear();
  return layout;
}

const std::vector<ValueRange> kVoltageRanges(3, ValueRange{-400.0, 400.0});

TEST(ComtradeStreamWriter, FlushLeavesAReadableRecordOfTheSamplesSoFar) {
  TempDir dir;
  const std::string base = dir.file("run");
  StreamWriter writer;
  writer.open(base, DataFormat::kBinary, streamLayout(), kVoltageRanges);
  EXPECT_EQ(read(base + ".cfg").time_s.size(), 0u);  // a valid, empty record from the start
  EXPECT_DOUBLE_EQ(writer.multiplier(0), 400.0 / 32767.0);
  EXPECT_EQ(writer.offset(0), 0.0);
  const Record full = threePhaseRecord(Revision::k2013);
  const auto sample = [&](int k) {
    const double analog[3] = {full.analog[0].values[k], full.analog[1].values[k],
                              full.analog[2].values[k]};
    const std::uint8_t status[1] = {full.status[0].values[k]};
    writer.append(full.time_s[k], analog, status);
  };
  for (int k = 0; k < 150; ++k) sample(k);
  writer.flush();
  for (int k = 150; k < 170; ++k) sample(k);  // written to the .dat but not yet declared

  const Record partial = read(base + ".cfg");
  ASSERT_EQ(partial.time_s.size(), 150u);
  EXPECT_EQ(partial.sample_rates[0].last_sample, 150);
  EXPECT_NEAR(partial.analog[2].values[149], full.analog[2].values[149], writer.multiplier(2));

  for (int k = 170; k < kSampleCount; ++k) sample(k);
  EXPECT_EQ(writer.sampleCount(), kSampleCount);
  writer.close();
  EXPECT_FALSE(writer.isOpen());
  EXPECT_FALSE(fs::exists(base + ".cfg.tmp"));
  const Record done = read(base + ".cfg");
  ASSERT_EQ(done.time_s.size(), static_cast<std::size_t>(kSampleCount));
  EXPECT_EQ(done.status[0].values, full.status[0].values);
  EXPECT_EQ(writer.clippedCount(), 0);
}

TEST(ComtradeStreamWriter, AFailedRunKeepsWhatItWrote) {
  TempDir dir;
  const std::string base = dir.file("failed");
  try {
    StreamWriter writer;
    writer.open(base, DataFormat::kAscii, streamLayout(), kVoltageRanges);
    const double analog[3] = {1.0, 2.0, 3.0};
    const std::uint8_t status[1] = {1};
    for (int k = 0; k < 7; ++k) writer.append(k * 1e-4, analog, status);
    throw std::runtime_error("solver diverged");
  } catch (const std::runtime_error&) {
  }
  const Record r = read(base + ".cfg");
  ASSERT_EQ(r.time_s.size(), 7u);
  EXPECT_NEAR(r.analog[1].values[6], 2.0, r.analog[1].a / 2.0 + 1e-12);
  EXPECT_EQ(r.status[0].values[6], 1);
}

TEST(ComtradeStreamWriter, ClipsValuesOutsideTheDeclaredRange) {
  TempDir dir;
  const std::string base = dir.file("clip");
  StreamWriter writer;
  writer.open(base, DataFormat::kBinary, streamLayout(), kVoltageRanges);
  const double analog[3] = {1000.0, -1000.0, 100.0};
  const std::uint8_t status[1] = {0};
  writer.append(0.0, analog, status);
  EXPECT_EQ(writer.clippedCount(), 2);
  writer.close();
  const Record r = read(base + ".cfg");
  EXPECT_NEAR(r.analog[0].values[0], 400.0, 1e-9);
  EXPECT_NEAR(r.analog[1].values[0], -400.0, 1e-9);
  EXPECT_NEAR(r.analog[2].values[0], 100.0, r.analog[2].a / 2.0 + 1e-12);
}

TEST(ComtradeStreamWriter, RejectsATimeTheTimestampCannotHold) {
  TempDir dir;
  const std::string base = dir.file("late");
  StreamWriter writer;
  writer.open(base, DataFormat::kBinary, streamLayout(), kVoltageRanges);
  const double analog[3] = {0.0, 0.0, 0.0};
  const std::uint8_t status[1] = {0};
  EXPECT_EQ(errorOf([&] { writer.append(5000.0, analog, status); }),
            base +
                ".dat: sample 1: time 5000 s is outside what the BINARY timestamp holds in "
                "microseconds (0 to 4294.967294 s after the start)");
  EXPECT_EQ(errorOf([&] { writer.append(-1e-6, analog, status); }).substr(0, base.size() + 20),
            base + ".dat: sample 1: time");
  writer.append(0.0, analog, status);
  EXPECT_EQ(writer.sampleCount(), 1);
}

// ------------------------------------------------------------------ reference files

TEST(ComtradeReader, SampleBinDecodesToTheValuesInSourceMd) {
  const Record r = read(kSamples + "sample_bin.cfg");
  EXPECT_EQ(r.station_name, "station");
  EXPECT_EQ(r.device_id, "equipment");
  EXPECT_EQ(r.revision, Revision::k1999);
  EXPECT_EQ(r.line_frequency_Hz, 60.0);
  ASSERT_EQ(r.analog.size(), 4u);
  ASSERT_EQ(r.status.size(), 16u);
  const char* names[] = {"VA", "VB", "VC", "VN"};
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(r.analog[i].name, names[i]);
    EXPECT_EQ(r.analog[i].unit, "kV");
  }
  EXPECT_EQ(r.analog[0].a, 0.000361849);
  EXPECT_EQ(r.analog[0].primary, 120.0);
  EXPECT_EQ(r.status[0].name, "ST_1");
  EXPECT_EQ(r.status[15].name, "ST_16");
  ASSERT_EQ(r.sample_rates.size(), 1u);
  EXPECT_EQ(r.sample_rates[0].rate_Hz, 15360.0);
  ASSERT_EQ(r.time_s.size(), 5u);
  // The stored timestamps are all 0: time comes from the sample rate.
  for (int k = 0; k < 5; ++k) EXPECT_DOUBLE_EQ(r.time_s[k], k / 15360.0);
  // SOURCE.md gives six decimals.
  EXPECT_NEAR(r.analog[0].values[0], -9.038626, 5e-7);
  EXPECT_NEAR(r.analog[1].values[0], -1.428285, 5e-7);
  EXPECT_NEAR(r.analog[2].values[0], 10.302122, 5e-7);
  EXPECT_NEAR(r.analog[3].values[0], 0.203078, 5e-7);
  EXPECT_NEAR(r.analog[0].values[4], -8.246539, 5e-7);
  for (const auto& ch : r.status) EXPECT_EQ(ch.values, std::vector<std::uint8_t>(5, 0));
}

void expectMinimal1999(const Record& r) {
  EXPECT_EQ(r.station_name, "MG_EXAMPLE");
  EXPECT_EQ(r.device_id, "MGSIM");
  EXPECT_EQ(r.revision, Revision::k1999);
  EXPECT_EQ(r.line_frequency_Hz, 50.0);
  ASSERT_EQ(r.analog.size(), 3u);
  ASSERT_EQ(r.status.size(), 1u);
  const char* names[] = {"VA_R1", "VB_R1", "VC_R1"};
  const char* phases[] = {"A", "B", "C"};
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(r.analog[i].name, names[i]);
    EXPECT_EQ(r.analog[i].phase, phases[i]);
    EXPECT_EQ(r.analog[i].circuit, "R1");
    EXPECT_EQ(r.analog[i].unit, "V");
    EXPECT_EQ(r.analog[i].a, 0.02);
    EXPECT_EQ(r.analog[i].b, 0.0);
    EXPECT_EQ(r.analog[i].ps, 'P');
  }
  EXPECT_EQ(r.status[0].name, "BRK_S1");
  EXPECT_EQ(r.status[0].circuit, "S1");
  EXPECT_EQ(r.status[0].normal_state, 0);
  ASSERT_EQ(r.sample_rates.size(), 1u);
  EXPECT_EQ(r.sample_rates[0].rate_Hz, 10000.0);
  EXPECT_EQ(r.sample_rates[0].last_sample, 8);
  EXPECT_EQ(r.start.year, 2024);
  EXPECT_EQ(r.start.nanosecond, 0);
  EXPECT_EQ(r.trigger.nanosecond, 400000);
  ASSERT_EQ(r.time_s.size(), 8u);
  for (int k = 0; k < 8; ++k) {
    EXPECT_DOUBLE_EQ(r.time_s[k], k * 1e-4);
    // 230 V rms sines, stored at a = 0.02 V.
    for (int p = 0; p < 3; ++p) {
      const double angle =
          2.0 * std::numbers::pi * 50.0 * r.time_s[k] - p * 2.0 * std::numbers::pi / 3.0;
      EXPECT_NEAR(r.analog[p].values[k], kVpeak * std::sin(angle), 0.01 + 1e-9) << k << " " << p;
    }
  }
  EXPECT_NEAR(r.analog[0].values[0], 0.0, 1e-12);
  EXPECT_NEAR(r.analog[0].values[1], 10.22, 1e-9);
  EXPECT_NEAR(r.analog[0].values[2], 20.42, 1e-9);
  EXPECT_EQ(r.status[0].values, (std::vector<std::uint8_t>{0, 0, 0, 0, 1, 1, 1, 1}));
}

TEST(ComtradeReader, Minimal1999AsciiAsDescribedInSourceMd) {
  expectMinimal1999(read(kSamples + "minimal_1999_ascii.cfg"));
}

TEST(ComtradeReader, Minimal1999BinaryAsDescribedInSourceMd) {
  expectMinimal1999(read(kSamples + "minimal_1999_binary.cfg"));
}

void expectSampleAscii(const Record& r) {
  EXPECT_EQ(r.station_name, "SMARTSTATION");
  EXPECT_EQ(r.device_id, "IED123");
  EXPECT_EQ(r.revision, Revision::k2013);
  EXPECT_EQ(r.line_frequency_Hz, 60.0);
  ASSERT_EQ(r.analog.size(), 4u);
  ASSERT_EQ(r.status.size(), 4u);
  const char* analog_names[] = {"IA", "IB", "IC", "3I0"};
  const char* status_names[] = {"51A", "51B", "51C", "51N"};
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(r.analog[i].name, analog_names[i]);  // the file pads "IA " with a blank
    EXPECT_EQ(r.analog[i].unit, "A");
    EXPECT_EQ(r.analog[i].circuit, "Line123");
    EXPECT_EQ(r.analog[i].a, 0.1138916015625);
    EXPECT_EQ(r.analog[i].b, 0.05694580078125);
    EXPECT_EQ(r.analog[i].primary, 933.0);
    EXPECT_EQ(r.analog[i].ps, 'S');
    EXPECT_EQ(r.status[i].name, status_names[i]);
  }
  ASSERT_EQ(r.sample_rates.size(), 1u);
  EXPECT_EQ(r.sample_rates[0].rate_Hz, 1200.0);
  EXPECT_EQ(r.sample_rates[0].last_sample, 40);
  EXPECT_EQ(r.start.day, 12);
  EXPECT_EQ(r.start.month, 1);
  EXPECT_EQ(r.start.year, 2011);
  EXPECT_EQ(r.start.nanosecond, 75011000);
  EXPECT_EQ(r.time_code, "-5h30");
  EXPECT_EQ(r.local_code, "-5h30");
  EXPECT_EQ(r.tmq_code, "B");
  EXPECT_EQ(r.leap_second, 3);
  ASSERT_EQ(r.time_s.size(), 40u);
  EXPECT_DOUBLE_EQ(r.time_s[0], 0.0725);
  EXPECT_DOUBLE_EQ(r.time_s[1], 0.073333);
  EXPECT_DOUBLE_EQ(r.time_s[39], 0.105);
  const double a = 0.1138916015625, b = 0.05694580078125;
  EXPECT_DOUBLE_EQ(r.analog[0].values[0], -83 * a + b);
  EXPECT_DOUBLE_EQ(r.analog[3].values[0], -8 * a + b);
  EXPECT_DOUBLE_EQ(r.analog[1].values[39], 41 * a + b);
  EXPECT_EQ(r.status[3].values[9], 0);
  EXPECT_EQ(r.status[3].values[10], 1);
  EXPECT_EQ(r.status[0].values[12], 0);
  EXPECT_EQ(r.status[0].values[13], 1);
  EXPECT_EQ(r.status[2].values, std::vector<std::uint8_t>(40, 0));
}

TEST(ComtradeReader, SampleAscii2013WithLfLineEnds) {
  expectSampleAscii(read(kSamples + "sample_ascii.cfg"));
}

TEST(ComtradeReader, SampleAsciiCffMatchesTheCfgDatPair) {
  const Record cff = read(kSamples + "sample_ascii.cff");
  expectSampleAscii(cff);
  const Record pair = read(kSamples + "sample_ascii.cfg");
  EXPECT_EQ(cff.time_s, pair.time_s);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(cff.analog[i].values, pair.analog[i].values);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(cff.status[i].values, pair.status[i].values);
}

TEST(ComtradeReader, BinaryCffMatchesTheCfgDatPair) {
  TempDir dir;
  const std::string base = dir.file("bin");
  write(threePhaseRecord(Revision::k2013), base, DataFormat::kBinary32);
  const std::string dat = slurp(base + ".dat");
  spit(dir.file("bin.cff"), "--- file type: CFG ---\r\n" + slurp(base + ".cfg") +
                                "--- file type: INF ---\r\n--- file type: HDR ---\r\n"
                                "written by a test\r\n--- file type: DAT binary32: " +
                                std::to_string(dat.size()) + " ---\r\n" + dat);
  const Record cff = read(dir.file("bin.cff"));
  const Record pair = read(base + ".cfg");
  EXPECT_EQ(cff.time_s, pair.time_s);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(cff.analog[i].values, pair.analog[i].values);
  EXPECT_EQ(cff.status[0].values, pair.status[0].values);
}

TEST(ComtradeReader, LowercaseFormatNameAndLfOnly) {
  TempDir dir;
  std::string cfg = slurp(kSamples + "minimal_1999_binary.cfg");
  cfg = replaceLine(cfg, 12, "binary");
  std::string lf_only;
  for (const char c : cfg) {
    if (c != '\r') lf_only += c;
  }
  spit(dir.file("m.cfg"), lf_only);
  spit(dir.file("m.dat"), slurp(kSamples + "minimal_1999_binary.dat"));
  expectMinimal1999(read(dir.file("m.cfg")));
}

TEST(ComtradeReader, TimesFromSeveralSampleRatesWhenTimestampsAreZero) {
  TempDir dir;
  spit(dir.file("multi.cfg"),
       "ST,DEV,2013\n2,1A,1D\n1,I,,,A,0.5,1,0,-32767,32767,1,1,P\n1,TRIP,,,0\n50\n2\n"
       "1000,3\n500,5\n01/01/2024,00:00:00.000000\n01/01/"
       "2024,00:00:00.000000\nascii\n1\n0,0\n0,0\n");
  spit(dir.file("multi.dat"), "1,0,0,0\n2,0,2,0\n3,,4,1\n4,0,,1\n5,0,8,1\n");
  const Record r = read(dir.file("multi.cfg"));
  ASSERT_EQ(r.sample_rates.size(), 2u);
  ASSERT_EQ(r.time_s.size(), 5u);
  EXPECT_DOUBLE_EQ(r.time_s[0], 0.0);
  EXPECT_DOUBLE_EQ(r.time_s[1], 1e-3);
  EXPECT_DOUBLE_EQ(r.time_s[2], 2e-3);
  EXPECT_DOUBLE_EQ(r.time_s[3], 4e-3);
  EXPECT_DOUBLE_EQ(r.time_s[4], 6e-3);
  EXPECT_EQ(r.analog[0].values[1], 2.0);           // 0.5 * 2 + 1
  EXPECT_TRUE(std::isnan(r.analog[0].values[3]));  // an empty field is a missing value
  EXPECT_EQ(r.status[0].values, (std::vector<std::uint8_t>{0, 0, 1, 1, 1}));
}

// ------------------------------------------------------------------ malformed input

TEST(ComtradeReader, MissingConfigurationFileNamesIt) {
  const std::string path = "/nonexistent/dir/none.cfg";
  EXPECT_EQ(errorOf([&] { read(path); }),
            path + ": cannot open configuration file: No such file or directory");
}

TEST(ComtradeReader, MissingDataFileNamesItAndTheConfiguration) {
  TempDir dir;
  spit(dir.file("lonely.cfg"), slurp(kSamples + "minimal_1999_ascii.cfg"));
  EXPECT_EQ(errorOf([&] { read(dir.file("lonely.cfg")); }),
            dir.file("lonely.dat") + ": cannot open data file (for " + dir.file("lonely.cfg") +
                "): No such file or directory");
}

class MalformedMinimal : public ::testing::Test {
 protected:
  // Copies minimal_1999_<kind> into the temp dir with line `number` of the .cfg replaced.
  std::string copyWithCfgLine(const std::string& kind, int number, const std::string& text) {
    std::string cfg = dir_.file("m.cfg");
    spit(cfg, replaceLine(slurp(kSamples + "minimal_1999_" + kind + ".cfg"), number, text));
    spit(dir_.file("m.dat"), slurp(kSamples + "minimal_1999_" + kind + ".dat"));
    return cfg;
  }
  TempDir dir_;
};

TEST_F(MalformedMinimal, ChannelCountLineNamesFileAndLine) {
  const std::string cfg = copyWithCfgLine("ascii", 2, "4,3A,2D");
  EXPECT_EQ(errorOf([&] { read(cfg); }),
            cfg + ":2: channel count line '4,3A,2D': total 4 is not 3 analog + 2 status channels");
  copyWithCfgLine("ascii", 2, "4,3,1D");
  EXPECT_EQ(errorOf([&] { read(cfg); }),
            cfg +
                ":2: channel count line '4,3,1D': expected TT,##A,##D (total, then the analog "
                "count followed by A and the status count followed by D, e.g. 4,3A,1D)");
}

TEST_F(MalformedMinimal, AnalogLineFormatAndRevisionNameFileAndLine) {
  std::string cfg = copyWithCfgLine("ascii", 4, "2,VB_R1,B,R1,V,zero,0,0,-99999,99998,1,1,P");
  EXPECT_EQ(errorOf([&] { read(cfg); }), cfg + ":4: multiplier a 'zero' is not a number");
  cfg = copyWithCfgLine("ascii", 12, "BINARY64");
  EXPECT_EQ(errorOf([&] { read(cfg); }),
            cfg + ":12: data file type 'BINARY64' is not one of ASCII, BINARY, BINARY32, FLOAT32");
  cfg = copyWithCfgLine("ascii", 1, "MG_EXAMPLE,MGSIM");
  EXPECT_EQ(errorOf([&] { read(cfg); }),
            cfg +
                ":1: no revision year after station name and device id: a COMTRADE 1991 file, "
                "which is not supported (expected 1999 or 2013)");
}

TEST_F(MalformedMinimal, TruncatedConfigurationNamesTheLineWhereItEnds) {
  const std::string cfg = dir_.file("m.cfg");
  const std::string full = slurp(kSamples + "minimal_1999_ascii.cfg");
  spit(cfg, full.substr(0, full.find("10000,8")));  // ends after line 8 (nrates)
  EXPECT_EQ(errorOf([&] { read(cfg); }),
            cfg + ":9: file ends here; expected the sample rate (samp,endsamp) line");
}

TEST_F(MalformedMinimal, TruncatedAsciiDataNamesFileAndLine) {
  const std::string cfg = copyWithCfgLine("ascii", 1, "MG_EXAMPLE,MGSIM,1999");
  const std::string dat = slurp(kSamples + "minimal_1999_ascii.dat");
  spit(dir_.file("m.dat"), dat.substr(0, dat.find("7,600")));  // 6 of 8 samples
  EXPECT_EQ(errorOf([&] { read(cfg); }),
            dir_.file("m.dat") + ":7: file ends after 6 samples; " + cfg + ":9 declares 8");
  spit(dir_.file("m.dat"), replaceLine(dat, 3, "3,200,1021,-14567,1"));
  EXPECT_EQ(errorOf([&] { read(cfg); }),
            dir_.file("m.dat") +
                ":3: expected 6 fields (sample number, timestamp, 3 analog, 1 "
                "status), found 5");
  spit(dir_.file("m.dat"), replaceLine(dat, 2, "2,100,511,-14333,13822,2"));
  EXPECT_EQ(errorOf([&] { read(cfg); }),
            dir_.file("m.dat") + ":2: status channel 1 (BRK_S1): '2' is not 0 or 1");
}

TEST_F(MalformedMinimal, TruncatedBinaryDataNamesFileSampleAndDeclaringLine) {
  const std::string cfg = copyWithCfgLine("binary", 1, "MG_EXAMPLE,MGSIM,1999");
  // 16 bytes a sample: uint32 n, uint32 ts, 3 x int16, one uint16 status word.
  const std::string dat = slurp(kSamples + "minimal_1999_binary.dat");
  ASSERT_EQ(dat.size(), 8u * 16u);
  spit(dir_.file("m.dat"), dat.substr(0, 7 * 16 + 5));
  EXPECT_EQ(errorOf([&] { read(cfg); }),
            dir_.file("m.dat") +
                ": byte 117: data ends inside sample 8 of 8 (16 bytes each, 128 "
                "needed); " +
                cfg + ":9 declares 8 samples");
}

}  // namespace
}  // namespace mg::comtrade
