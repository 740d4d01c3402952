#include "network/executor.h"

#include <chrono>

#include "core/error.h"

#if defined(MG_HAVE_OPENMP)
#include <omp.h>
#endif

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define MG_PAUSE() _mm_pause()
#else
#define MG_PAUSE() std::this_thread::yield()
#endif

namespace mg::net {

bool Executor::openMpAvailable() {
#if defined(MG_HAVE_OPENMP)
  return true;
#else
  return false;
#endif
}

Executor::Executor(int threads, ExecutorBackend backend)
    : threads_(threads), backend_(backend), errors_(threads) {
  MG_ASSERT(threads >= 1);
  if (backend == ExecutorBackend::kOpenMp && !openMpAvailable())
    throw InputError("executor: this build has no OpenMP (the openmp backend is unavailable)");
}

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

// A throw ends the chunk and is kept for the calling thread (rethrowFirst after the join):
// escaping a worker thread or an OpenMP region would call std::terminate.
void Executor::work(int chunk) noexcept {
  const std::int64_t n = n_, t = threads_;
  const int b = static_cast<int>(n * chunk / t), e = static_cast<int>(n * (chunk + 1) / t);
  if (e <= b) return;
  try {
    body_(ctx_, b, e);
  } catch (...) {
    errors_[chunk] = std::current_exception();
  }
}

// After the join: the lowest chunk's exception, whatever the order the chunks threw in.
void Executor::rethrowFirst() {
  for (auto& e : errors_) {
    if (!e) continue;
    std::exception_ptr first = std::move(e);
    for (auto& rest : errors_) rest = nullptr;
    std::rethrow_exception(first);
  }
}

void Executor::run(int n, Body body, void* ctx) {
  if (backend_ == ExecutorBackend::kOpenMp)
    runOpenMp(n, body, ctx);
  else
    runPool(n, body, ctx);
  rethrowFirst();
}

void Executor::runPool(int n, Body body, void* ctx) {
  using Clock = std::chrono::steady_clock;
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
  // Spin while a join is near; past kJoinSpin_us a worker was descheduled (a busy host): yield
  // the core to it rather than spin against it.
  int spins = 0;
  Clock::time_point spin_start{};
  while (pending_.load(std::memory_order_acquire) != 0) {
    if (++spins < 1024) {
      MG_PAUSE();
      continue;
    }
    if (spins == 1024) spin_start = Clock::now();
    if ((spins & 63) == 0 && Clock::now() - spin_start > std::chrono::microseconds(kJoinSpin_us)) {
      std::this_thread::yield();
    } else {
      MG_PAUSE();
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

#if defined(MG_HAVE_OPENMP)
// Chunks by team member: member m takes chunks m, m + team, ... (a runtime that gives fewer
// threads than asked still covers every chunk, with the same partition and so the same bits).
namespace {
template <class W>
void chunksOfMember(int threads, W&& work) {
  const int team = omp_get_num_threads();
  for (int c = omp_get_thread_num(); c < threads; c += team) work(c);
}
}  // namespace

void Executor::runOpenMp(int n, Body body, void* ctx) {
  body_ = body;
  ctx_ = ctx;
  n_ = n;
  if (holding_) {  // on the master of holdRegion's team: release, chunks, join
#pragma omp barrier
    chunksOfMember(threads_, [this](int c) { work(c); });
#pragma omp barrier
    return;
  }
#pragma omp parallel num_threads(threads_)
  chunksOfMember(threads_, [this](int c) { work(c); });
}

void Executor::holdRegion(void (*master)(void*), void* ctx) {
  std::exception_ptr error;
  holding_ = true;
#pragma omp parallel num_threads(threads_)
  {
    if (omp_get_thread_num() == 0) {
      try {
        master(ctx);
      } catch (...) {
        error = std::current_exception();
      }
      body_ = nullptr;  // the team leaves at the next release
#pragma omp barrier
    } else {
      for (;;) {
#pragma omp barrier
        if (body_ == nullptr) break;
        chunksOfMember(threads_, [this](int c) { work(c); });
#pragma omp barrier
      }
    }
  }
  holding_ = false;
  if (error) std::rethrow_exception(error);
}
#else
void Executor::runOpenMp(int n, Body body, void* ctx) { MG_ASSERT(false); }
void Executor::holdRegion(void (*master)(void*), void* ctx) { master(ctx); }
#endif

}  // namespace mg::net
