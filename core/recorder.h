// Recorder of probed signals: every `decimation` network steps it reads each channel's source,
//   value = *source * scale   [unit named by the channel's suffix, e.g. _V, _A, _W]
// and appends (t_s, values...) to a CSV file and/or to in-memory vectors.
// CSV: header "t_s,<names...>", one row per sample, each number in the shortest text that
// reads back to the identical double (mg::shortest, core/format.h), so the file is exact. Text is
// formatted into one large buffer and written with write(2) when the buffer fills, on flush() and
// on close; the destructor flushes, so a run that fails (throws) keeps every row sampled so far.
// The file always ends at a complete row: a write that fails part-way (disk full) is cut back
// to the last whole row it wrote, and the file is registered with core/emergency.h so a
// process killed by a second signal cuts it back too.
// sample() does not allocate (the in-memory vectors are reserved by keepInMemory; they only grow
// if more samples come than were announced).
// A row can also be taken in parts, inside the solver's fused phases (net::PhaseSampler): each
// part reads its own channels into the row on its thread, then one thread writes the row, with
// the same bits as sample().
#pragma once

#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

namespace mg {

class Recorder {
 public:
  Recorder() = default;
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;
  Recorder(Recorder&& other) noexcept;
  Recorder& operator=(Recorder&&) = delete;  // would have to flush and close this one first
  ~Recorder();

  // `name` must carry its SI unit suffix, e.g. "bus1_v_a_V"; `source` must stay valid for the run.
  // Throws InputError on a duplicate name or one that is not [A-Za-z0-9_]+ ("t_s" is taken by the
  // time column). All channels are added before openCsv and before the first sample.
  void addChannel(std::string name, const double* source, double scale = 1.0);
  // Record at the steps that are multiples of `every_n_steps` (>= 1, else InputError).
  void setDecimation(int every_n_steps);
  // Writes the header "t_s,<names...>"; throws OutputError naming the path if it cannot be opened
  // or written.
  void openCsv(const std::string& path);
  // Also keep samples in memory, reserved up front for `expected_samples` samples.
  void keepInMemory(std::int64_t expected_samples);
  // Records when step % decimation == 0; no allocation. Throws OutputError if a write fails.
  void sample(std::int64_t step, double t_s);
  // The same row in parts. setOwners (before the first sample) gives channel k to part owner[k]
  // of `parts`. At a step that sample() records, samplePart(step, p, parts) reads part p's
  // channels (all of them for parts == 1) into the row, concurrently for every part, then
  // endSample(step, t_s) writes it, on one thread, and throws OutputError as sample() does.
  void setOwners(const std::vector<int>& owner, int parts);
  bool due(std::int64_t step) const { return step % decimation_ == 0; }
  void samplePart(std::int64_t step, int part, int parts);
  void endSample(std::int64_t step, double t_s);
  // Pushes buffered CSV text to the file. Throws OutputError naming the path if a write fails.
  void flush();
  // Flushes and closes the CSV file; idempotent (the file is released even if the last write
  // fails, and that failure is thrown). In-memory samples stay available.
  void close();
  // Bytes of whole rows in the file (header included).
  std::int64_t bytesWritten() const { return complete_bytes_; }

  std::size_t channelCount() const { return names_.size(); }
  int decimation() const { return decimation_; }
  const std::vector<std::string>& names() const { return names_; }
  const std::vector<double>& times() const { return times_; }     // [s] in memory
  const std::vector<double>& samples(std::size_t channel) const;  // in memory
  // Throws InputError listing close names if `name` is not a channel.
  std::size_t channelIndex(const std::string& name) const;

  static constexpr std::size_t kBufferBytes = std::size_t{1} << 20;  // CSV text buffer, at least

 private:
  void writeBuffer();         // write(2) the pending text, throws OutputError on failure
  void writeRow(double t_s);  // row_ as one row; throws OutputError if a write fails

  std::vector<std::string> names_;
  std::unordered_map<std::string, std::size_t> index_;
  std::vector<const double*> sources_;
  std::vector<double> scales_;
  int decimation_ = 1;
  std::int64_t samples_taken_ = 0;
  std::vector<double> row_;  // [channel] the unscaled values of the row being taken

  // setOwners: part p's channels are part_channels_[part_begin_[p] .. part_begin_[p + 1]).
  int owner_parts_ = 1;
  std::vector<std::size_t> part_channels_, part_begin_;

  std::string path_;
  int fd_ = -1;
  int guard_slot_ = -1;              // core/emergency.h
  std::int64_t complete_bytes_ = 0;  // whole rows in the file
  std::vector<char> buffer_;
  std::size_t used_ = 0;           // bytes of buffer_ holding pending text
  std::size_t max_row_bytes_ = 0;  // bound on one row's text

  bool in_memory_ = false;
  std::int64_t expected_samples_ = 0;
  std::vector<double> times_;
  std::vector<std::vector<double>> values_;  // [channel][sample]
};

}  // namespace mg
