// IEEE C37.111 (IEC 60255-24) COMTRADE writer and reader, revisions 1999 and 2013.
//
// Written here on the C++ standard library alone: no Debian package provides a C++ COMTRADE
// library, and the format is small enough that a dependency would cost more than it saves.
//
// A record is a .cfg (text: station, channels, scaling, rates, timestamps, data format) and a
// .dat (one sample per row: sample number n, timestamp ts, the analog values, the status
// values). Data formats:
//   ASCII     text rows, analog raw values as integers;                 1999 and 2013
//   BINARY    little-endian uint32 n, uint32 ts, int16 per analog;      1999 and 2013
//   BINARY32  as BINARY with int32 per analog;                          2013 only
//   FLOAT32   as BINARY with IEEE-754 float32 per analog;               2013 only
// In every binary format the status channels are packed into uint16 words, channel 1 in bit 0.
// An analog value in engineering units is
//   value = a * raw + b                                       [unit of the channel]
// and a sample's time is t = ts * timemult [us] after the first sample of the record, or,
// when the .dat holds no timestamps (all 0 or missing), the time given by the sample rates.
// Missing values: raw -32768 (BINARY), INT32_MIN (BINARY32), NaN (FLOAT32), an empty field
// (ASCII) or 99999 (ASCII, 1999). They read back, and are written from, NaN.
//
// The writer picks a and b per channel so that the channel's range spans the raw range
// [-32767, 32767] (BINARY, ASCII) or [-2147483647, 2147483647] (BINARY32): the quantisation
// error is then at most a/2. FLOAT32 stores the value itself (a = 1, b = 0). Timestamps are
// written in microseconds (timemult 1) and every line ends in CR/LF, as the standard requires.
// ASCII uses the int16 raw range too, so an ASCII and a BINARY record of the same data hold the
// same numbers and any reader that assumes 16-bit raw values reads them.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace mg::comtrade {

enum class Revision { k1999, k2013 };

enum class DataFormat { kAscii, kBinary, kBinary32, kFloat32 };

// The name the .cfg uses: "ASCII", "BINARY", "BINARY32", "FLOAT32".
const char* formatName(DataFormat format);

// Wall-clock date and time as the .cfg writes it, dd/mm/yyyy,hh:mm:ss.ssssss.
struct DateTime {
  int day = 1;
  int month = 1;
  int year = 1970;
  int hour = 0;
  int minute = 0;
  int second = 0;
  std::int32_t nanosecond = 0;  // [ns] within the second; the 1999 writer keeps whole us
};

// The date and time `ns` nanoseconds after 01/01/1970,00:00:00 (proleptic Gregorian, no leap
// seconds), ns >= 0: a simulation's time t as a timestamp.
DateTime dateTimeAfterEpoch(std::int64_t ns);

// One stretch of samples at a fixed rate: samples up to and including `last_sample` (numbered
// from 1, counted from the start of the record) are `rate_Hz` apart.
struct SampleRate {
  double rate_Hz = 0.0;          // [Hz]
  std::int64_t last_sample = 0;  // the writers ignore it for the last stretch (see Record)
};

struct AnalogChannel {
  std::string name;        // ch_id, e.g. "VA_R1"
  std::string phase;       // ph, e.g. "A"
  std::string circuit;     // ccbm: circuit component being monitored, e.g. the bus "R1"
  std::string unit;        // uu, e.g. "V", "kA"
  double primary = 1.0;    // primary side of the transformer ratio
  double secondary = 1.0;  // secondary side of the transformer ratio
  char ps = 'P';           // 'P': values are primary quantities, 'S': secondary
  double skew_us = 0.0;    // [us] sampling skew of this channel from the sample time
  // value = a * raw + b. read() sets them from the .cfg; the writers choose their own.
  double a = 1.0;              // [unit]
  double b = 0.0;              // [unit]
  std::vector<double> values;  // [unit] one per sample; NaN marks a missing value
};

struct StatusChannel {
  std::string name;
  std::string phase;
  std::string circuit;
  int normal_state = 0;              // 0 or 1: the state when the equipment is at rest
  std::vector<std::uint8_t> values;  // 0 or 1, one per sample
};

struct Record {
  std::string station_name;
  std::string device_id;
  Revision revision = Revision::k2013;
  double line_frequency_Hz = 50.0;  // [Hz]
  // Empty: no fixed rate, the timestamps carry the time. The writers end the last stretch at
  // the last sample written, whatever its last_sample says.
  std::vector<SampleRate> sample_rates;
  DateTime start;    // time of the first sample
  DateTime trigger;  // time of the trigger point
  // 2013 only. Offset of the recorded times from UTC and of local time from UTC, "[+-]h[hmm]"
  // e.g. "0", "-5h30"; tmq_code is one hex digit (0: clock locked, F: clock failed);
  // leap_second 0 none, 1 added, 2 subtracted, 3 the time source cannot say.
  std::string time_code = "0";
  std::string local_code = "0";
  std::string tmq_code = "0";
  int leap_second = 0;
  // [s] time of each sample after `start`. write() derives it from sample_rates when empty.
  std::vector<double> time_s;
  std::vector<AnalogChannel> analog;
  std::vector<StatusChannel> status;
};

// Expected range of an analog channel for the streaming writer, in the channel's unit. Values
// outside it are clipped to it in the integer formats, and FLOAT32 clips at the float range;
// StreamWriter::clippedCount counts them.
struct ValueRange {
  double min = 0.0;
  double max = 0.0;
};

// Writes base_path.cfg and base_path.dat. Throws mg::InputError naming the element and field
// if the record is inconsistent (sample counts differ, a comma in a name, BINARY32 with 1999,
// ...) or the files cannot be written.
void write(const Record& record, const std::string& base_path, DataFormat format);

// Reads a .cfg and the .dat beside it (same name, extension .dat or .DAT), or a single-file
// .cff (2013). Accepts CR/LF and LF line ends and format names in any case. Every problem
// throws mg::InputError with "path:line: what is wrong" (binary data: path, byte and sample).
Record read(const std::string& path);

// Records while the simulation runs. open() writes a .cfg for zero samples at once; append()
// writes one sample to the .dat; flush() pushes the .dat to disk and rewrites the .cfg with the
// samples so far (written to a temporary file and renamed, so the .cfg on disk is always whole);
// close() (or the destructor, so also while an exception unwinds) does the same a last time.
// A run that dies between flushes leaves a readable record up to the last flush: the .dat may
// then hold more samples than the .cfg declares, and readers read the declared ones.
class StreamWriter {
 public:
  StreamWriter();
  ~StreamWriter();  // closes; an error here is printed to stderr, never thrown
  StreamWriter(StreamWriter&&) noexcept;
  StreamWriter& operator=(StreamWriter&&) noexcept;
  StreamWriter(const StreamWriter&) = delete;
  StreamWriter& operator=(const StreamWriter&) = delete;

  // `layout` gives everything but the samples (its time_s and values are ignored);
  // analog_ranges[i] is the expected range of layout.analog[i] and sets its a and b.
  void open(const std::string& base_path, DataFormat format, const Record& layout,
            std::span<const ValueRange> analog_ranges);
  // t_s: [s] after layout.start, >= 0; one value per analog and per status channel.
  void append(double t_s, std::span<const double> analog, std::span<const std::uint8_t> status);
  void flush();
  void close();

  bool isOpen() const;
  std::int64_t sampleCount() const;   // samples appended since open()
  std::int64_t clippedCount() const;  // analog values clipped to their range since open()
  // a and b chosen for analog channel i (value = a * raw + b).
  double multiplier(std::size_t channel) const;
  double offset(std::size_t channel) const;

 private:
  struct State;
  void writeCfg();
  std::unique_ptr<State> state_;
};

}  // namespace mg::comtrade
