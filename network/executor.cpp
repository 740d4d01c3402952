#include "network/executor.h"

#include <chrono>

#include "core/error.h"

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define MG_PAUSE() _mm_pause()
#else
#define MG_PAUSE() std::this_thread::yield()
#endif

namespace mg::net {

Executor::Executor(int threads) : threads_(threads) { MG_ASSERT(threads >= 1); }

Executor::~Executor() {
  if (workers_.empty()) return;
  stop_ = true;
  epoch_.fetch_add(1, std::memory_order_seq_cst);
  epoch_.notify_all();
  for (auto& w : workers_) w.join();
}

void Executor::start() {
  workers_.reserve(threads_ - 1);
  // The epoch a worker starts from is read here, not in the thread: run() moves it on before a
  // new thread may have looked.
  const std::uint32_t now = epoch_.load(std::memory_order_relaxed);
  for (int c = 1; c < threads_; ++c) workers_.emplace_back([this, c, now] { workerLoop(c, now); });
}

void Executor::work(int chunk) const {
  const std::int64_t n = n_, t = threads_;
  const int b = static_cast<int>(n * chunk / t), e = static_cast<int>(n * (chunk + 1) / t);
  if (e > b) body_(ctx_, b, e);
}

void Executor::run(int n, Body body, void* ctx) {
  if (workers_.empty()) start();
  body_ = body;
  ctx_ = ctx;
  n_ = n;
  pending_.store(threads_ - 1, std::memory_order_relaxed);
  // seq_cst pairs with the worker's sleepers_ increment: either it sees the new epoch or we see
  // it asleep and wake it.
  epoch_.fetch_add(1, std::memory_order_seq_cst);
  if (sleepers_.load(std::memory_order_seq_cst) > 0) epoch_.notify_all();
  work(0);
  int spins = 0;
  while (pending_.load(std::memory_order_acquire) != 0) {
    if (++spins < 4096) {
      MG_PAUSE();
    } else {
      std::this_thread::yield();  // a worker was descheduled (an oversubscribed machine)
    }
  }
}

void Executor::workerLoop(int chunk, std::uint32_t seen) {
  using Clock = std::chrono::steady_clock;
  for (;;) {
    std::uint32_t e;
    auto spin_start = Clock::now();
    int spins = 0;
    while ((e = epoch_.load(std::memory_order_acquire)) == seen) {
      MG_PAUSE();
      if ((++spins & 255) != 0) continue;
      if (Clock::now() - spin_start < std::chrono::microseconds(kSpin_us)) continue;
      sleepers_.fetch_add(1, std::memory_order_seq_cst);
      if (epoch_.load(std::memory_order_seq_cst) == seen)
        epoch_.wait(seen, std::memory_order_seq_cst);
      sleepers_.fetch_sub(1, std::memory_order_seq_cst);
      spin_start = Clock::now();
    }
    seen = e;
    if (stop_) return;
    work(chunk);
    pending_.fetch_sub(1, std::memory_order_release);
  }
}

}  // namespace mg::net
