// A small fork-join pool for the per-step parallel work of elements (the inverter bank's
// controllers and updates), owned by the Solver and handed to elements through StepContext.
//
// Why not OpenMP: Solver::step() returns to the caller (the case runner records between steps),
// so a parallel region cannot stay alive across steps, and a region per loop costs a libgomp
// barrier (1.0-1.4 us here, DESIGN.md section 5), more than a hundred inverters' work. This pool
// keeps its workers alive for the life of the solver and hands out work through one atomic epoch:
// a fork-join costs two cache-line transfers while the workers spin, and nothing when one thread
// is configured. Workers spin for about kSpin_us after their last task, then park on a futex
// (std::atomic::wait), so an idle solver between runs takes no CPU.
//
// Partition: parallelFor(n, f) calls f(begin, end) on threads() contiguous, static chunks,
// chunk c = [n c / T, n (c + 1) / T), the calling thread taking chunk 0. The chunks must write
// disjoint data; results then do not depend on the thread count (bit-identical). Not re-entrant:
// f must not call parallelFor.
#pragma once

#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

namespace mg::net {

class Executor {
 public:
  static constexpr int kSpin_us = 200;

  explicit Executor(int threads = 1);  // threads >= 1; workers start at the first parallel call
  ~Executor();
  Executor(const Executor&) = delete;
  Executor& operator=(const Executor&) = delete;

  int threads() const { return threads_; }

  template <class F>
  void parallelFor(int n, F&& f) {
    if (threads_ == 1 || n < 2) {
      if (n > 0) f(0, n);
      return;
    }
    using Fn = std::remove_reference_t<F>;
    run(
        n, [](void* c, int b, int e) { (*static_cast<Fn*>(c))(b, e); }, static_cast<void*>(&f));
  }

 private:
  using Body = void (*)(void*, int, int);
  void run(int n, Body body, void* ctx);
  void start();
  void work(int chunk) const;
  void workerLoop(int chunk, std::uint32_t seen);

  int threads_;
  std::vector<std::thread> workers_;
  Body body_ = nullptr;
  void* ctx_ = nullptr;
  int n_ = 0;
  bool stop_ = false;
  alignas(64) std::atomic<std::uint32_t> epoch_{0};
  alignas(64) std::atomic<int> pending_{0};
  alignas(64) std::atomic<int> sleepers_{0};
};

}  // namespace mg::net
