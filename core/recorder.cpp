#include "core/recorder.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <utility>

#include "core/emergency.h"
#include "core/error.h"
#include "core/format.h"

namespace mg {
namespace {

// A number in its shortest round-trip form (core/format.h), then a comma or newline.
constexpr std::size_t kMaxNumberBytes = kShortestMaxChars + 1;

bool validName(const std::string& name) {
  if (name.empty()) return false;
  return std::all_of(name.begin(), name.end(), [](char ch) {
    return (ch >= 'A' && ch <= 'Z') || (ch >= 'a' && ch <= 'z') || (ch >= '0' && ch <= '9') ||
           ch == '_';
  });
}

std::size_t editDistance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

}  // namespace

Recorder::Recorder(Recorder&& o) noexcept
    : names_(std::move(o.names_)),
      index_(std::move(o.index_)),
      sources_(std::move(o.sources_)),
      scales_(std::move(o.scales_)),
      decimation_(o.decimation_),
      samples_taken_(o.samples_taken_),
      row_(std::move(o.row_)),
      owner_parts_(o.owner_parts_),
      part_channels_(std::move(o.part_channels_)),
      part_begin_(std::move(o.part_begin_)),
      path_(std::move(o.path_)),
      fd_(std::exchange(o.fd_, -1)),
      guard_slot_(std::exchange(o.guard_slot_, -1)),
      complete_bytes_(o.complete_bytes_),
      buffer_(std::move(o.buffer_)),
      used_(std::exchange(o.used_, 0)),
      max_row_bytes_(o.max_row_bytes_),
      in_memory_(o.in_memory_),
      expected_samples_(o.expected_samples_),
      times_(std::move(o.times_)),
      values_(std::move(o.values_)) {}

Recorder::~Recorder() {
  try {
    close();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "recorder: %s\n", e.what());
  }
}

void Recorder::addChannel(std::string name, const double* source, double scale) {
  MG_ASSERT(source != nullptr);
  MG_ASSERT(fd_ < 0 && samples_taken_ == 0);  // channels are fixed before recording starts
  if (!validName(name)) {
    throw InputError("recorder channel '" + name +
                     "': invalid name: use one or more of A-Z a-z 0-9 _ and end with the SI unit, "
                     "e.g. bus1_v_a_V");
  }
  if (name == "t_s") {
    throw InputError("recorder channel 't_s': the name is taken by the time column");
  }
  if (index_.count(name) != 0) {
    throw InputError("recorder channel '" + name + "' is defined twice");
  }
  index_.emplace(name, names_.size());
  names_.push_back(std::move(name));
  sources_.push_back(source);
  scales_.push_back(scale);
  row_.push_back(0.0);
  if (in_memory_) {
    values_.emplace_back();
    values_.back().reserve(static_cast<std::size_t>(expected_samples_));
  }
}

void Recorder::setDecimation(int every_n_steps) {
  if (every_n_steps < 1) {
    throw InputError("recorder decimation " + std::to_string(every_n_steps) +
                     " is invalid: must be >= 1 (record every n-th network step)");
  }
  decimation_ = every_n_steps;
}

void Recorder::openCsv(const std::string& path) {
  close();
  // O_APPEND: after a failed write is cut back to its last whole row, the next one follows it.
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_APPEND | O_CLOEXEC, 0644);
  if (fd < 0) throw OutputError("cannot open '" + path + "' for writing: " + std::strerror(errno));
  fd_ = fd;
  path_ = path;
  complete_bytes_ = 0;
  guard_slot_ = emergency::open(fd_, 0);

  max_row_bytes_ = (names_.size() + 1) * kMaxNumberBytes;
  std::size_t header_bytes = 4;
  for (const auto& n : names_) header_bytes += n.size() + 1;
  buffer_.assign(std::max({kBufferBytes, 4 * max_row_bytes_, header_bytes}), '\0');
  used_ = 0;

  char* p = buffer_.data();
  std::memcpy(p, "t_s", 3);
  p += 3;
  for (const auto& n : names_) {
    *p++ = ',';
    std::memcpy(p, n.data(), n.size());
    p += n.size();
  }
  *p++ = '\n';
  used_ = static_cast<std::size_t>(p - buffer_.data());
  flush();
}

void Recorder::keepInMemory(std::int64_t expected_samples) {
  MG_ASSERT(expected_samples >= 0);
  in_memory_ = true;
  expected_samples_ = expected_samples;
  const auto n = static_cast<std::size_t>(expected_samples);
  times_.reserve(n);
  values_.resize(names_.size());
  for (auto& v : values_) v.reserve(n);
}

void Recorder::sample(std::int64_t step, double t_s) {
  if (!due(step)) return;
  samplePart(step, 0, 1);
  writeRow(t_s);
}

void Recorder::setOwners(const std::vector<int>& owner, int parts) {
  MG_ASSERT(parts >= 1 && owner.size() == sources_.size() && samples_taken_ == 0);
  owner_parts_ = parts;
  part_begin_.assign(static_cast<std::size_t>(parts) + 1, 0);
  for (const int o : owner) {
    MG_ASSERT(o >= 0 && o < parts);
    ++part_begin_[static_cast<std::size_t>(o) + 1];
  }
  for (std::size_t p = 1; p < part_begin_.size(); ++p) part_begin_[p] += part_begin_[p - 1];
  part_channels_.assign(owner.size(), 0);
  std::vector<std::size_t> next(part_begin_.begin(), part_begin_.end() - 1);
  for (std::size_t k = 0; k < owner.size(); ++k)
    part_channels_[next[static_cast<std::size_t>(owner[k])]++] = k;
}

void Recorder::samplePart(std::int64_t step, int part, int parts) {
  if (!due(step)) return;
  if (parts == 1) {
    for (std::size_t i = 0; i < sources_.size(); ++i) row_[i] = *sources_[i];
    return;
  }
  MG_ASSERT(parts == owner_parts_ && part >= 0 && part < parts);
  const auto p = static_cast<std::size_t>(part);
  for (std::size_t j = part_begin_[p]; j < part_begin_[p + 1]; ++j) {
    const std::size_t i = part_channels_[j];
    row_[i] = *sources_[i];
  }
}

void Recorder::endSample(std::int64_t step, double t_s) {
  if (due(step)) writeRow(t_s);
}

void Recorder::writeRow(double t_s) {
  ++samples_taken_;
  const std::size_t n = sources_.size();
  const bool csv = fd_ >= 0;
  if (csv && buffer_.size() - used_ < max_row_bytes_) writeBuffer();
  char* p = buffer_.data() + used_;
  char* const end = buffer_.data() + buffer_.size();
  if (csv) p = writeShortest(p, end, t_s);
  if (in_memory_) times_.push_back(t_s);
  for (std::size_t i = 0; i < n; ++i) {
    const double v = row_[i] * scales_[i];
    if (csv) {
      *p++ = ',';
      p = writeShortest(p, end, v);
    }
    if (in_memory_) values_[i].push_back(v);
  }
  if (csv) {
    *p++ = '\n';
    used_ = static_cast<std::size_t>(p - buffer_.data());
  }
}

void Recorder::writeBuffer() {
  if (used_ == 0) return;
  // The buffer holds whole rows only (sample() writes it out before a row could not fit).
  std::size_t written = 0;
  int err = 0;
  emergency::beginWrite(guard_slot_);
  while (written < used_) {
    const ssize_t n = ::write(fd_, buffer_.data() + written, used_ - written);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      err = n < 0 ? errno : ENOSPC;
      break;
    }
    written += static_cast<std::size_t>(n);
  }
  if (err == 0) {
    complete_bytes_ += static_cast<std::int64_t>(used_);
    used_ = 0;
    emergency::endWrite(guard_slot_, complete_bytes_);
    return;
  }
  // Keep the whole rows that went out, cut the file back to them, and keep the rest for a retry
  // (or the destructor), so no row is lost, repeated or left half written.
  std::size_t whole = written;
  while (whole > 0 && buffer_[whole - 1] != '\n') --whole;
  complete_bytes_ += static_cast<std::int64_t>(whole);
  std::string also;
  if (whole != written && ::ftruncate(fd_, static_cast<off_t>(complete_bytes_)) != 0)
    also =
        std::string("; cutting it back to its last whole row failed too: ") + std::strerror(errno);
  emergency::endWrite(guard_slot_, complete_bytes_);
  std::memmove(buffer_.data(), buffer_.data() + whole, used_ - whole);
  used_ -= whole;
  throw OutputError("writing '" + path_ + "' failed: " + std::strerror(err) +
                    " (the file ends at its last whole row)" + also);
}

void Recorder::flush() {
  if (fd_ < 0) return;
  writeBuffer();
}

void Recorder::close() {
  if (fd_ < 0) return;
  // Release the file even if the last write fails, and report the first failure.
  std::string error;
  try {
    flush();
  } catch (const OutputError& e) {
    error = e.what();
  }
  used_ = 0;
  emergency::close(std::exchange(guard_slot_, -1));
  if (::close(std::exchange(fd_, -1)) != 0 && error.empty())
    error = "closing '" + path_ + "' failed: " + std::strerror(errno);
  if (!error.empty()) throw OutputError(error);
}

const std::vector<double>& Recorder::samples(std::size_t channel) const {
  MG_ASSERT(in_memory_ && channel < values_.size());
  return values_[channel];
}

std::size_t Recorder::channelIndex(const std::string& name) const {
  const auto it = index_.find(name);
  if (it != index_.end()) return it->second;

  std::vector<std::pair<std::size_t, const std::string*>> close_names;
  const std::size_t limit = std::max<std::size_t>(3, name.size() / 3);
  for (const auto& n : names_) {
    const bool contains =
        !name.empty() && (n.find(name) != std::string::npos || name.find(n) != std::string::npos);
    const std::size_t d = editDistance(name, n);
    if (d <= limit || contains) close_names.emplace_back(contains ? std::min(d, limit) : d, &n);
  }
  std::stable_sort(close_names.begin(), close_names.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  std::string msg = "unknown recorder channel '" + name + "'";
  if (names_.empty()) {
    msg += ": no channels are defined";
  } else if (close_names.empty()) {
    msg += "; no close names among the " + std::to_string(names_.size()) + " channels, e.g. ";
    for (std::size_t i = 0; i < std::min<std::size_t>(5, names_.size()); ++i) {
      msg += (i ? ", " : "") + names_[i];
    }
  } else {
    msg += "; close names: ";
    for (std::size_t i = 0; i < std::min<std::size_t>(5, close_names.size()); ++i) {
      msg += (i ? ", " : "") + *close_names[i].second;
    }
  }
  throw InputError(msg);
}

}  // namespace mg
