// The team of threads for the per-step parallel work of elements (the inverter bank's
// controllers and updates), owned by the Solver and handed to elements through StepContext.
// Two backends, chosen at construction, with the same partition and so the same bits:
//
// kPool (default): a small fork-join pool whose workers live as long as the solver and take
// work through one atomic epoch: a fork-join costs two cache-line transfers while the workers
// spin, and nothing when one thread is configured. Workers spin for about kSpin_us after their
// last task, then park on a futex (std::atomic::wait), so an idle solver between runs takes no
// CPU; the calling thread waiting for a join spins about kJoinSpin_us, then yields its core
// (a worker descheduled by a busy host must not be spun against for a whole run).
//
// kOpenMp: one persistent OpenMP parallel region per run. Solver::runSteps runs its step loop
// inside hold(): the calling thread is the region's master and runs the loop, the other team
// members wait at `#pragma omp barrier`; a parallelFor is two barriers (release, join) with the
// master's serial work between them. Outside hold() a parallelFor opens a region of its own
// (about 1 us, DESIGN.md section 5), correct but slow: Solver::step() pays that per fork.
//
// Why the pool is the default (it used to say "why not OpenMP: a region cannot stay open
// across steps", which runSteps has made untrue): with the run loop inside one region, a step
// that has a serial solve between its parallel phases needs two barriers (release after the
// solve, join after the phase), where the pool's fork is one store the spinning workers see and
// its join one counter. Measured on the 2-vCPU project machine (issue 16, BM_SwitchingRun, 1000
// switching inverters at dt 2 us, fused steps, two threads; two sets of interleaved runs, 6 and
// 4 rounds, the host busy with four other builds, load 6-10): pool min 158 / 481 us per step,
// OpenMP min 304 / 261 us; medians pool 811 / 487, OpenMP 1827 / 1251 us. Over all ten rounds
// the minimum is the pool's 158 us against OpenMP's 261 (1.65x), and OpenMP's median is 2.3-2.6x
// the pool's: with the other core busy, libgomp's barriers (spin, then futex) cost far more than
// the pool's fork-join. These are busy-host figures; a quiet host was not available.
// The rule (OpenMP unless more than 3 % slower) keeps the pool.
//
// Partition: parallelFor(n, f) calls f(begin, end) on threads() contiguous, static chunks,
// chunk c = [n c / T, n (c + 1) / T), the calling thread taking chunk 0. The chunks must write
// disjoint data; results then do not depend on the thread count (bit-identical). Not re-entrant:
// f must not call parallelFor.
//
// Exceptions: a chunk that throws ends that chunk; parallelFor still waits for every other
// chunk to finish, then rethrows on the calling thread the exception of the lowest-numbered
// chunk that threw (deterministic whatever the timing); the executor stays usable.
#pragma once

#include <atomic>
#include <cstdint>
#include <exception>
#include <thread>
#include <vector>

namespace mg::net {

enum class ExecutorBackend { kPool, kOpenMp };

class Executor {
 public:
  static constexpr int kSpin_us = 200;
  static constexpr int kJoinSpin_us = 50;

  // threads >= 1; pool workers start at the first parallel call. kOpenMp throws InputError
  // when the build has no OpenMP (openMpAvailable()).
  explicit Executor(int threads = 1, ExecutorBackend backend = ExecutorBackend::kPool);
  ~Executor();
  Executor(const Executor&) = delete;
  Executor& operator=(const Executor&) = delete;

  int threads() const { return threads_; }
  ExecutorBackend backend() const { return backend_; }
  static bool openMpAvailable();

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

  // Runs f() on the calling thread with the team held ready for it: with kOpenMp inside one
  // parallel region (f's parallelFor calls are barriers of that region); with kPool (or one
  // thread) simply f(). An exception from f reaches the caller after the team has left.
  template <class F>
  void hold(F&& f) {
    if (backend_ != ExecutorBackend::kOpenMp || threads_ == 1 || holding_) {
      f();
      return;
    }
    using Fn = std::remove_reference_t<F>;
    holdRegion([](void* c) { (*static_cast<Fn*>(c))(); }, static_cast<void*>(&f));
  }

 private:
  using Body = void (*)(void*, int, int);
  void run(int n, Body body, void* ctx);
  void runPool(int n, Body body, void* ctx);
  void runOpenMp(int n, Body body, void* ctx);
  void holdRegion(void (*master)(void*), void* ctx);
  void start();
  void work(int chunk) noexcept;
  void workerLoop(int chunk, std::uint32_t seen);
  void rethrowFirst();

  int threads_;
  ExecutorBackend backend_;
  std::vector<std::thread> workers_;
  std::vector<std::exception_ptr> errors_;  // per chunk, sized at construction
  Body body_ = nullptr;
  void* ctx_ = nullptr;
  int n_ = 0;
  bool stop_ = false;
  bool holding_ = false;  // kOpenMp: inside holdRegion, on its master
  bool failed_ = false;   // some chunk threw in the current parallelFor
  alignas(64) std::atomic<std::uint32_t> epoch_{0};
  alignas(64) std::atomic<int> pending_{0};
  alignas(64) std::atomic<int> sleepers_{0};
};

}  // namespace mg::net
