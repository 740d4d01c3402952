// A metric window's buffers (internal to cases/): the series the window's metrics need whole and
// the running reductions of the signals they only reduce (cases/metrics.h).
#pragma once

#include <sys/mman.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <span>
#include <utility>
#include <vector>

#include "cases/metrics.h"

namespace mg::cases {

// One window [n0, n1] (steps): the series the metrics need whole (kept in memory), and the
// running reductions (metrics::RunningBank) of the signals the metrics only reduce, which give bit
// for bit what the batch metrics give on the whole series. A reduction may start `from` steps into
// the window (the line span, which the window's length fixes).
// A step's samples of the series go into a row of a small block (contiguous writes, a copy per run
// of consecutive sources); every kBlockRows steps the block is transposed into the series, each
// one contiguous ([series][sample]), so a step touches a few cache lines instead of one page per
// series.
class Tap {
 public:
  std::int64_t n0 = 0, n1 = 0;

  std::int64_t length() const { return std::max<std::int64_t>(0, n1 - n0 + 1); }
  int add(const double* p) {
    series_sources_.push_back(p);
    return static_cast<int>(series_sources_.size()) - 1;
  }
  int addPeak(const double* p) { return bank_.addPeak(p); }
  int addMinimum(const double* p) { return bank_.addMinimum(p); }
  int addSum(const double* p, std::int64_t from) { return bank_.addSum(p, from); }
  // All the reductions of an inverter's e over the window: peak and settle over all of it, sum of
  // squares (rms) and, if `fundamental`, the fundamental of f_Hz from `from` on. One read of e.
  int addError(const double* p, std::int64_t from, double band, bool fundamental, double f_Hz) {
    return bank_.addError(p, from, band, fundamental, f_Hz);
  }
  // Means of consecutive blocks of `block` steps from the window's start (cycle means,
  // window_health.h), kept as they complete: a sum per source in the step loop, a mean stored
  // every `block` steps into room reserve() allocates.
  int addBlockMean(const double* p, std::int64_t block) {
    blocks_.push_back({p, std::max<std::int64_t>(block, 1)});
    return static_cast<int>(blocks_.size()) - 1;
  }
  std::span<const double> blockMeans(int i) const {
    const Blocks& b = blocks_[static_cast<std::size_t>(i)];
    return {block_means_.data() + b.offset, b.stored};
  }
  // A bus's three phase voltages streamed into a metrics::RunningBus keeping the squares of the
  // first `prefix` samples (RunningBus::prefixSamples).
  int addBus(const std::array<const double*, 3>& v, std::size_t prefix) {
    buses_.push_back({v, prefix, {}});
    return static_cast<int>(buses_.size()) - 1;
  }
  const metrics::RunningBus& bus(int i) const { return buses_[static_cast<std::size_t>(i)].stream; }
  void setDt(double dt_s) { bank_.setDt(dt_s); }
  // Series kept whole (one double per step each); the reductions hold a few doubles apiece.
  std::size_t seriesCount() const { return series_sources_.size(); }
  // Doubles held in proportion to the window's length or a cycle: the series and the buses'
  // kept squares.
  double keptDoubles() const {
    double d = static_cast<double>(seriesCount()) * static_cast<double>(length());
    for (const Bus& b : buses_) d += 3.0 * static_cast<double>(b.prefix);
    return d;
  }

  // Before reserve(): samplePart(n, p, parts) then takes the signals `owner` gives to part p
  // (metrics::PartOf: the thread whose work writes them, so that it can sample them inside its
  // share of the solver's fused phase, Solver::PhaseSampler); the buses' voltages, which nothing
  // writes then, in equal shares.
  void setOwners(metrics::PartOf owner, int parts) {
    owner_ = std::move(owner);
    owner_parts_ = parts;
  }
  // Allocates everything sample() writes (it never allocates).
  void reserve() {
    series_runs_ = metrics::SourceRuns(series_sources_, std::vector<int>(series_sources_.size(), 0),
                                       owner_, owner_parts_);
    series_.allocate(series_sources_.size() * static_cast<std::size_t>(length()));
    block_.assign(series_sources_.size() * kBlockRows, 0.0);
    bank_.reserve(owner_, owner_parts_);
    // The block means' sources as one more kind of slots (keys: their index), by owner.
    std::vector<const double*> block_sources;
    for (const Blocks& b : blocks_) block_sources.push_back(b.source);
    block_runs_ = metrics::SourceRuns(block_sources, std::vector<int>(blocks_.size(), 0), owner_,
                                      owner_parts_);
    block_order_.assign(blocks_.size(), 0);
    for (std::size_t i = 0; i < blocks_.size(); ++i)
      block_order_[block_runs_.slot(static_cast<int>(i))] = i;
    for (Bus& b : buses_) b.stream.reserve(b.prefix);
    std::size_t offset = 0;
    for (Blocks& b : blocks_) {
      b.offset = offset;
      offset += static_cast<std::size_t>(length() / b.block);
    }
    block_means_.assign(offset, 0.0);
  }
  void sample(std::int64_t n) {
    samplePart(n, 0, 1);
    endSample(n);
  }
  bool sampledAt(std::int64_t n) const { return n >= n0 && n <= n1; }
  // The signals a step samples (what splitting the sample over threads weighs).
  std::size_t signals() const {
    return series_sources_.size() + bank_.signals() + 8 * buses_.size() + blocks_.size();
  }
  // sample(n) split for threads (RunningBank::samplePart): samplePart(n, part, parts) for every
  // part in [0, parts), concurrently, each writing only its share of every kind's signals, then
  // endSample(n) once. The same bits for any `parts`.
  void samplePart(std::int64_t n, int part, int parts) {
    if (!sampledAt(n)) return;
    double* row = block_.data() + static_cast<std::size_t>(rows_) * series_sources_.size();
    const auto [lo, hi] = series_runs_.part(part, parts);
    for (const metrics::SourceRuns::Run& whole : series_runs_.runs()) {
      const metrics::SourceRuns::Run r = metrics::SourceRuns::clip(whole, lo, hi);
      if (r.base != nullptr) {
        std::copy_n(r.base, r.count, row + r.first);
      } else {
        const double* const* p = series_runs_.gathered() + r.first;
        for (std::size_t k = 0; k < r.count; ++k) row[r.first + k] = *p[k];
      }
    }
    if (fills(n)) flushSlots(lo, hi, static_cast<std::size_t>(rows_) + 1);
    bank_.samplePart(n - n0, part, parts);
    const auto [bus_lo, bus_hi] = metrics::partSlots(buses_.size(), part, parts);
    for (std::size_t i = bus_lo; i < bus_hi; ++i) {
      Bus& b = buses_[i];
      b.stream.add(*b.v[0], *b.v[1], *b.v[2]);
    }
    const auto [block_lo, block_hi] = block_runs_.part(part, parts);
    for (std::size_t slot = block_lo; slot < block_hi; ++slot) {
      Blocks& b = blocks_[block_order_[slot]];
      b.sum += *b.source;
      if (++b.in_block == b.block) {
        block_means_[b.offset + b.stored++] = b.sum / static_cast<double>(b.block);
        b.sum = 0.0;
        b.in_block = 0;
      }
    }
  }
  void endSample(std::int64_t n) {
    if (!sampledAt(n)) return;
    bank_.endSample(n - n0);
    if (++rows_ == kBlockRows || n == n1) {
      stored_ += static_cast<std::size_t>(rows_);
      rows_ = 0;
    }
  }
  // Complete once the step n1 is sampled.
  std::span<const double> span(int i) const {
    return {series_.data() + series_runs_.slot(i) * static_cast<std::size_t>(length()), stored_};
  }
  metrics::RunningPeak peak(int i) const { return bank_.peak(i); }
  metrics::RunningMinimum minimum(int i) const { return bank_.minimum(i); }
  metrics::RunningSum sum(int i) const { return bank_.sum(i); }
  metrics::RunningError error(int i) const { return bank_.error(i); }

 private:
  static constexpr int kBlockRows = 32;
  struct Bus {
    std::array<const double*, 3> v;
    std::size_t prefix;  // allocated by reserve()
    metrics::RunningBus stream;
  };
  std::vector<Bus> buses_;

  // Uninitialised doubles on large pages where the system offers them: a long window is
  // gigabytes, and 4 KiB pages would cost one fault and one TLB entry each.
  class Buffer {
   public:
    Buffer() = default;
    Buffer(const Buffer&) = delete;
    Buffer& operator=(const Buffer&) = delete;
    Buffer(Buffer&& o) noexcept : data_(std::exchange(o.data_, nullptr)) {}
    Buffer& operator=(Buffer&&) = delete;
    ~Buffer() { std::free(data_); }
    void allocate(std::size_t n) {
      std::free(data_);
      data_ = nullptr;
      if (n == 0) return;
      constexpr std::size_t kAlign = std::size_t{2} << 20;
      const std::size_t bytes = (n * sizeof(double) + kAlign - 1) / kAlign * kAlign;
      data_ = static_cast<double*>(std::aligned_alloc(kAlign, bytes));
      if (data_ == nullptr) throw std::bad_alloc();
#ifdef MADV_HUGEPAGE
      madvise(data_, bytes, MADV_HUGEPAGE);  // advice only: a refusal leaves 4 KiB pages
#endif
    }
    const double* data() const { return data_; }
    double* data() { return data_; }

   private:
    double* data_ = nullptr;
  };

  // Whether step n's row completes the block (its samplePart then also moves its share of the
  // block into the series, endSample counts the rows moved).
  bool fills(std::int64_t n) const { return rows_ + 1 == kBlockRows || n == n1; }
  // Slots [lo, hi) of the block's `rows` rows to series lo .. hi - 1 from stored_ on, four series
  // per pass (four loads of a row's neighbouring doubles, four stores into four series). The
  // first write of a series' pages is here: the page faults are split like the slots.
  void flushSlots(std::size_t lo, std::size_t hi, std::size_t rows) {
    const std::size_t count = series_sources_.size();
    const auto len = static_cast<std::size_t>(length());
    const double* block = block_.data();
    std::size_t i = lo;
    for (; i + 4 <= hi; i += 4) {
      double* to = series_.data() + i * len + stored_;
      for (std::size_t r = 0; r < rows; ++r) {
        const double* from = block + r * count + i;
        to[r] = from[0];
        to[len + r] = from[1];
        to[2 * len + r] = from[2];
        to[3 * len + r] = from[3];
      }
    }
    for (; i < hi; ++i) {
      double* to = series_.data() + i * len + stored_;
      for (std::size_t r = 0; r < rows; ++r) to[r] = block[r * count + i];
    }
  }

  std::vector<const double*> series_sources_;
  metrics::SourceRuns series_runs_;  // series slots: the rows of the block, the series of series_
  Buffer series_;                    // [series][sample]
  std::vector<double> block_;        // [row][series], the last rows_ steps not yet in series_
  int rows_ = 0;
  std::size_t stored_ = 0;  // samples per series in series_
  metrics::RunningBank bank_;
  struct Blocks {
    const double* source;
    std::int64_t block;
    double sum = 0.0;
    std::int64_t in_block = 0;
    std::size_t offset = 0, stored = 0;  // in block_means_
  };
  std::vector<Blocks> blocks_;
  metrics::SourceRuns block_runs_;        // the blocks' slots, by owner
  std::vector<std::size_t> block_order_;  // by slot: the index into blocks_
  std::vector<double> block_means_;
  metrics::PartOf owner_;  // setOwners
  int owner_parts_ = 1;
};

}  // namespace mg::cases
