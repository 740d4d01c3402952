#include "core/recorder.h"

#include <gtest/gtest.h>

#include <sys/resource.h>

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/error.h"
#include "tests/support/alloc_counter.h"

namespace mg {
namespace {

// A file in the test temp directory named after the running test, removed afterwards.
class TempCsv {
 public:
  TempCsv() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = ::testing::TempDir() + "mg_recorder_" + info->name() + ".csv";
    std::filesystem::remove(path_);
  }
  ~TempCsv() { std::filesystem::remove(path_); }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

std::vector<std::string> readLines(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

std::vector<std::string> splitCommas(const std::string& line) {
  std::vector<std::string> fields;
  std::stringstream ss(line);
  for (std::string f; std::getline(ss, f, ',');) fields.push_back(f);
  return fields;
}

// Parses the whole field as a double with std::from_chars (no locale, exact).
double parse(const std::string& field) {
  double v = 0.0;
  const auto r = std::from_chars(field.data(), field.data() + field.size(), v);
  if (r.ec != std::errc() || r.ptr != field.data() + field.size()) {
    throw std::runtime_error("not a number: '" + field + "'");
  }
  return v;
}

bool sameBits(double a, double b) {
  return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b);
}

std::string messageOf(void (*f)(Recorder&), Recorder& r) {
  try {
    f(r);
  } catch (const InputError& e) {
    return e.what();
  }
  return "no InputError";
}

TEST(Recorder, CsvHeaderAndDecimatedScaledRows) {
  TempCsv file;
  const double dt = 1e-6;
  double v = 0.0, i = 0.0;
  {
    Recorder rec;
    rec.addChannel("bus1_v_a_V", &v);
    rec.addChannel("bus1_i_a_kA", &i, 1e-3);
    rec.setDecimation(3);
    rec.openCsv(file.path());
    for (std::int64_t n = 0; n <= 10; ++n) {
      v = 0.1 * static_cast<double>(n);
      i = 1000.0 + static_cast<double>(n);
      rec.sample(n, static_cast<double>(n) * dt);
    }
    rec.close();
  }
  const auto lines = readLines(file.path());
  ASSERT_EQ(lines.size(), 5u);
  EXPECT_EQ(lines[0], "t_s,bus1_v_a_V,bus1_i_a_kA");
  const std::int64_t steps[] = {0, 3, 6, 9};
  for (int r = 0; r < 4; ++r) {
    const auto f = splitCommas(lines[r + 1]);
    ASSERT_EQ(f.size(), 3u) << lines[r + 1];
    const auto n = static_cast<double>(steps[r]);
    EXPECT_TRUE(sameBits(parse(f[0]), n * dt)) << lines[r + 1];
    EXPECT_TRUE(sameBits(parse(f[1]), 0.1 * n)) << lines[r + 1];
    EXPECT_TRUE(sameBits(parse(f[2]), (1000.0 + n) * 1e-3)) << lines[r + 1];
  }
  EXPECT_EQ(lines[1], "0,0,1");
  EXPECT_EQ(lines[2], "3e-06,0.30000000000000004,1.0030000000000001");  // 1003 * 1e-3
}

// Shortest round-trip text: every double reads back bit for bit, including -0, subnormals and
// the extremes; non-finite values are written as nan / inf / -inf.
TEST(Recorder, CsvValuesRoundTripExactly) {
  TempCsv file;
  std::vector<double> values = {0.1,
                                1.0 / 3.0,
                                -0.0,
                                3.141592653589793,
                                123456789.12345679,
                                -1e-300,
                                std::numeric_limits<double>::denorm_min(),
                                std::numeric_limits<double>::min(),
                                -std::numeric_limits<double>::max(),
                                std::numeric_limits<double>::epsilon()};
  std::mt19937_64 rng(42);
  while (values.size() < 2000) {
    const std::uint64_t bits = rng();
    double d;
    std::memcpy(&d, &bits, sizeof d);
    if (std::isfinite(d)) values.push_back(d);
  }
  double x = 0.0;
  double special[3] = {std::numeric_limits<double>::quiet_NaN(),
                       std::numeric_limits<double>::infinity(),
                       -std::numeric_limits<double>::infinity()};
  Recorder rec;
  rec.addChannel("x_V", &x);
  rec.addChannel("nan_V", &special[0]);
  rec.addChannel("inf_V", &special[1]);
  rec.addChannel("minus_inf_V", &special[2]);
  rec.openCsv(file.path());
  for (std::size_t n = 0; n < values.size(); ++n) {
    x = values[n];
    rec.sample(static_cast<std::int64_t>(n), values[values.size() - 1 - n]);
  }
  rec.close();
  const auto lines = readLines(file.path());
  ASSERT_EQ(lines.size(), values.size() + 1);
  for (std::size_t n = 0; n < values.size(); ++n) {
    const auto f = splitCommas(lines[n + 1]);
    ASSERT_EQ(f.size(), 5u);
    ASSERT_TRUE(sameBits(parse(f[0]), values[values.size() - 1 - n])) << lines[n + 1];
    ASSERT_TRUE(sameBits(parse(f[1]), values[n])) << lines[n + 1];
    ASSERT_EQ(f[2], "nan");
    ASSERT_EQ(f[3], "inf");
    ASSERT_EQ(f[4], "-inf");
  }
}

TEST(Recorder, InMemorySamplesAreReservedAndExact) {
  double a = 0.0, b = 0.0;
  Recorder rec;
  rec.addChannel("a_A", &a);
  rec.keepInMemory(10);
  rec.addChannel("b_W", &b, 2.0);
  rec.setDecimation(2);
  const double* times_data = rec.times().data();
  const double* a_data = rec.samples(0).data();
  const double* b_data = rec.samples(1).data();
  for (std::int64_t n = 0; n < 20; ++n) {
    a = std::sqrt(static_cast<double>(n));
    b = -1.5 * static_cast<double>(n);
    rec.sample(n, static_cast<double>(n) * 5e-7);
  }
  ASSERT_EQ(rec.times().size(), 10u);
  ASSERT_EQ(rec.samples(0).size(), 10u);
  ASSERT_EQ(rec.samples(1).size(), 10u);
  for (std::size_t k = 0; k < 10; ++k) {
    const auto n = static_cast<double>(2 * k);
    EXPECT_EQ(rec.times()[k], n * 5e-7);
    EXPECT_EQ(rec.samples(0)[k], std::sqrt(n));
    EXPECT_EQ(rec.samples(1)[k], -3.0 * n);
  }
  EXPECT_EQ(rec.times().data(), times_data);  // the reservation held: no reallocation
  EXPECT_EQ(rec.samples(0).data(), a_data);
  EXPECT_EQ(rec.samples(1).data(), b_data);
  EXPECT_EQ(rec.channelIndex("b_W"), 1u);
}

// Many rows (several times the text buffer) to CSV and memory at once: sample() must not
// allocate, and every row must reach the file.
TEST(Recorder, SampleDoesNotAllocateAndLongRunsAreComplete) {
  TempCsv file;
  double v[3] = {0.0, 0.0, 0.0};
  const std::int64_t rows = 60000;
  Recorder rec;
  rec.addChannel("u_V", &v[0]);
  rec.addChannel("i_A", &v[1]);
  rec.addChannel("p_W", &v[2]);
  rec.openCsv(file.path());
  rec.keepInMemory(rows);
  const std::int64_t before = test::allocationCount();
  for (std::int64_t n = 0; n < rows; ++n) {
    v[0] = std::sin(1e-3 * static_cast<double>(n)) * 325.0;
    v[1] = std::cos(1e-3 * static_cast<double>(n)) * 12.5;
    v[2] = v[0] * v[1];
    rec.sample(n, static_cast<double>(n) * 1e-6);
  }
  const std::int64_t after = test::allocationCount();
  EXPECT_EQ(after - before, 0);
  rec.close();
  const auto lines = readLines(file.path());
  ASSERT_EQ(lines.size(), static_cast<std::size_t>(rows + 1));
  EXPECT_GT(std::filesystem::file_size(file.path()), 3 * Recorder::kBufferBytes);
  for (std::size_t k = 0; k < 3; ++k) {
    const auto f = splitCommas(lines[rows]);
    EXPECT_TRUE(sameBits(parse(f[k + 1]), rec.samples(k).back()));
  }
  for (std::int64_t n = 0; n < rows; n += 997) {
    const auto f = splitCommas(lines[n + 1]);
    ASSERT_TRUE(sameBits(parse(f[3]), rec.samples(2)[n])) << "row " << n;
  }
}

TEST(Recorder, FlushPutsRowsOnDiskBeforeClose) {
  TempCsv file;
  double v = 1.25;
  Recorder rec;
  rec.addChannel("v_V", &v);
  rec.openCsv(file.path());
  EXPECT_EQ(readLines(file.path()).size(), 1u);  // the header is on disk at once
  for (std::int64_t n = 0; n < 5; ++n) rec.sample(n, 0.0);
  EXPECT_EQ(readLines(file.path()).size(), 1u);  // rows are buffered...
  rec.flush();
  const auto lines = readLines(file.path());  // ...until flushed, with the file still open
  ASSERT_EQ(lines.size(), 6u);
  EXPECT_EQ(lines[5], "0,1.25");
}

// A run that throws: the recorder's destructor pushes every row sampled so far.
TEST(Recorder, FailingRunKeepsRowsWrittenSoFar) {
  TempCsv file;
  double v = 0.0;
  try {
    Recorder rec;
    rec.addChannel("v_V", &v);
    rec.openCsv(file.path());
    for (std::int64_t n = 0; n < 3; ++n) {
      v = static_cast<double>(n);
      rec.sample(n, 0.5 * static_cast<double>(n));
    }
    throw NumericalError("diverged");
  } catch (const NumericalError&) {
  }
  const auto lines = readLines(file.path());
  ASSERT_EQ(lines.size(), 4u);
  EXPECT_EQ(lines[3], "1,2");
}

// A row taken in parts (samplePart on each part, endSample) is the row sample() takes, to the
// bit in the file and in memory, and part p reads only the channels given to it: while it
// samples, every other part's sources hold garbage.
TEST(Recorder, RowsTakenInPartsAreTheSampledRowsAndEachPartReadsOnlyItsChannels) {
  TempCsv whole_file;
  const std::string parts_path = whole_file.path() + ".parts.csv";
  constexpr int kChannels = 7, kParts = 3;
  const std::vector<int> owner = {2, 0, 1, 0, 2, 2, 1};  // channel k to part owner[k]
  double v[kChannels] = {};
  Recorder whole, parts;
  for (int k = 0; k < kChannels; ++k) {
    const std::string name = "c" + std::to_string(k) + "_V";
    whole.addChannel(name, &v[k], 0.5 + k);
    parts.addChannel(name, &v[k], 0.5 + k);
  }
  for (Recorder* r : {&whole, &parts}) {
    r->setDecimation(2);
    r->keepInMemory(40);
  }
  whole.openCsv(whole_file.path());
  parts.openCsv(parts_path);
  parts.setOwners(owner, kParts);
  auto set = [&](std::int64_t n) {
    for (int k = 0; k < kChannels; ++k) v[k] = std::sin(0.37 * static_cast<double>(n * (k + 1)));
  };
  std::mt19937 rng(5);
  for (std::int64_t n = 0; n < 80; ++n) {
    const double t = static_cast<double>(n) * 1e-5;
    set(n);
    whole.sample(n, t);
    int order[kParts] = {0, 1, 2};
    std::shuffle(order, order + kParts, rng);
    for (int p : order) {
      for (int k = 0; k < kChannels; ++k) v[k] = owner[k] == p ? v[k] : 1e300;
      parts.samplePart(n, p, kParts);
      set(n);
    }
    parts.endSample(n, t);
  }
  whole.close();
  parts.close();
  const auto a = readLines(whole_file.path()), b = readLines(parts_path);
  std::filesystem::remove(parts_path);
  ASSERT_EQ(a.size(), 41u);
  EXPECT_EQ(a, b);
  ASSERT_EQ(parts.times().size(), 40u);
  for (int k = 0; k < kChannels; ++k)
    for (std::size_t r = 0; r < 40; ++r)
      ASSERT_TRUE(sameBits(whole.samples(k)[r], parts.samples(k)[r])) << k << " " << r;
  // One part of one is the whole row.
  double x = 3.0;
  Recorder one;
  one.addChannel("x_V", &x);
  one.keepInMemory(1);
  one.samplePart(0, 0, 1);
  x = 4.0;
  one.endSample(0, 0.0);
  ASSERT_EQ(one.samples(0).size(), 1u);
  EXPECT_EQ(one.samples(0)[0], 3.0);
}

// A write that fails inside endSample (the file may not grow past a limit: EFBIG) throws there,
// as in sample(), and the file ends at a whole row: the run fails at that row's step, as it did
// when the row was taken at a stop.
TEST(Recorder, AWriteFailureInEndSampleThrowsThereAndTheFileEndsAtAWholeRow) {
  TempCsv file;
  double v = 0.0;
  Recorder rec;
  rec.addChannel("v_V", &v);
  rec.openCsv(file.path());
  rlimit old{};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &old), 0);
  void (*old_handler)(int) = std::signal(SIGXFSZ, SIG_IGN);
  rlimit small = old;
  small.rlim_cur = 64 * 1024;
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
  // Rows taken in parts only: the first write, when the 1 MiB buffer fills, is in an endSample,
  // and fails part-way.
  std::int64_t failed_at = -1;
  std::string thrown, at_close;
  for (std::int64_t n = 0; n < 100000 && failed_at < 0; ++n) {
    v = 1.0 / 3.0 + static_cast<double>(n);
    rec.samplePart(n, 0, 1);
    try {
      rec.endSample(n, static_cast<double>(n));
    } catch (const OutputError& e) {
      thrown = e.what();
      failed_at = n;
    }
  }
  try {
    rec.close();  // the text kept for a retry fails again
  } catch (const OutputError& e) {
    at_close = e.what();
  }
  ::setrlimit(RLIMIT_FSIZE, &old);
  std::signal(SIGXFSZ, old_handler);
  EXPECT_GT(failed_at, 1000);
  EXPECT_EQ(thrown.rfind("writing '" + file.path() + "' failed: File too large", 0), 0u) << thrown;
  EXPECT_EQ(at_close.rfind("writing '" + file.path() + "' failed: File too large", 0), 0u)
      << at_close;
  std::ifstream in(file.path(), std::ios::binary);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_FALSE(text.empty());
  EXPECT_EQ(text.back(), '\n');
  EXPECT_LE(text.size(), 64u * 1024u);
  const auto lines = readLines(file.path());
  EXPECT_GT(lines.size(), 1000u);
  for (std::size_t r = 1; r < lines.size(); ++r)  // every row whole, in order, from step 0
    ASSERT_TRUE(sameBits(parse(splitCommas(lines[r])[0]), static_cast<double>(r - 1))) << lines[r];
}

TEST(Recorder, BadNamesAreRejected) {
  double v = 0.0;
  Recorder rec;
  rec.addChannel("bus1_v_a_V", &v);
  const char* invalid[] = {"", "bus 1_V", "v-a_V", "v.a_V", "\xc3\xbc_V"};
  for (const char* name : invalid) {
    EXPECT_THROW(rec.addChannel(name, &v), InputError) << "'" << name << "'";
  }
  try {
    rec.addChannel("bus1 v_V", &v);
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "recorder channel 'bus1 v_V': invalid name: use one or more of A-Z a-z 0-9 _ and end "
              "with the SI unit, e.g. bus1_v_a_V");
  }
  try {
    rec.addChannel("bus1_v_a_V", &v);
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), "recorder channel 'bus1_v_a_V' is defined twice");
  }
  EXPECT_THROW(rec.addChannel("t_s", &v), InputError);
  EXPECT_EQ(rec.channelCount(), 1u);
  EXPECT_EQ(rec.names(), std::vector<std::string>{"bus1_v_a_V"});
}

TEST(Recorder, UnknownChannelListsCloseNames) {
  double v = 0.0;
  Recorder rec;
  for (const char* name : {"bus1_v_a_V", "bus1_v_b_V", "bus2_v_a_V", "inv1_p_W"}) {
    rec.addChannel(name, &v);
  }
  EXPECT_EQ(rec.channelIndex("bus2_v_a_V"), 2u);
  try {
    rec.channelIndex("bus1_v_a");
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "unknown recorder channel 'bus1_v_a'; close names: bus1_v_a_V, bus1_v_b_V, "
              "bus2_v_a_V");
  }
  try {
    rec.channelIndex("zzz");
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "unknown recorder channel 'zzz'; no close names among the 4 channels, e.g. "
              "bus1_v_a_V, bus1_v_b_V, bus2_v_a_V, inv1_p_W");
  }
}

TEST(Recorder, UnopenableFileIsAnOutputErrorBadDecimationAnInputError) {
  Recorder rec;
  try {
    rec.openCsv("/nonexistent_mg_dir/waveforms.csv");
    FAIL() << "no OutputError";
  } catch (const OutputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "cannot open '/nonexistent_mg_dir/waveforms.csv' for writing: No such file or "
              "directory");
  }
  EXPECT_EQ(messageOf([](Recorder& r) { r.setDecimation(0); }, rec),
            "recorder decimation 0 is invalid: must be >= 1 (record every n-th network step)");
  EXPECT_EQ(rec.decimation(), 1);
}

}  // namespace
}  // namespace mg
