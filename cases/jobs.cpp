#include "cases/jobs.h"

#include <sched.h>

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <system_error>
#include <thread>
#include <vector>

namespace mg::cases {

void runJobs(std::size_t count, int threads, const std::function<void(std::size_t)>& job) {
  std::atomic<std::size_t> next{0};
  std::atomic<bool> stop{false};
  std::mutex first_mutex;
  std::exception_ptr first;
  auto worker = [&]() noexcept {
    for (std::size_t i = next++; i < count && !stop.load(); i = next++) {
      try {
        job(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(first_mutex);
        if (!first) first = std::current_exception();
        stop = true;
      }
    }
  };
  const std::size_t wanted =
      std::min<std::size_t>(count, static_cast<std::size_t>(std::max(threads, 1)));
  std::vector<std::thread> pool;
  for (std::size_t t = 1; t < wanted; ++t) {
    try {
      pool.emplace_back(worker);
    } catch (const std::system_error&) {
      break;  // the threads started so far, and this one, do the jobs
    }
  }
  worker();
  for (auto& t : pool) t.join();
  if (first) std::rethrow_exception(first);
}

int availableCores() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof set, &set) == 0 && CPU_COUNT(&set) > 0) return CPU_COUNT(&set);
  return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

JobPlan planJobs(const std::string& command, const std::string& job, int requested, int fallback,
                 int threads, int cores) {
  cores = std::max(cores, 1);
  threads = std::max(threads, 1);
  const int wanted = requested > 0 ? requested : fallback > 0 ? fallback : cores;
  JobPlan plan;
  plan.jobs = std::max(1, std::min(wanted, cores / threads));
  if (requested > 0 && plan.jobs < requested) {
    const long total = static_cast<long>(requested) * threads;
    plan.note = "microgrid " + command + ": note: --jobs " + std::to_string(requested) + " with " +
                std::to_string(threads) + " thread" + (threads == 1 ? "" : "s") + " per " + job +
                " (solver.threads) needs " + std::to_string(total) + " threads, and " +
                std::to_string(cores) + (cores == 1 ? " core is" : " cores are") +
                " available: running " + std::to_string(plan.jobs) + " " + job +
                (plan.jobs == 1 ? "" : "s") + " at once (--jobs x solver.threads <= cores" +
                (threads > cores ? "; each " + job + "'s threads alone exceed the cores" : "") +
                ")";
  }
  return plan;
}

}  // namespace mg::cases
