#include "cases/jobs.h"

#include <gtest/gtest.h>
#include <sched.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>
#include <vector>

namespace mg::cases {
namespace {

TEST(RunJobs, EveryJobRunsOnceForAnyCountAndThreads) {
  for (std::size_t count : {0u, 1u, 2u, 3u, 7u, 64u}) {
    for (int threads : {-1, 0, 1, 2, 3, 8, 100}) {
      std::vector<std::atomic<int>> runs(count);
      runJobs(count, threads, [&](std::size_t i) { ++runs[i]; });
      for (std::size_t i = 0; i < count; ++i)
        EXPECT_EQ(runs[i].load(), 1) << "job " << i << " of " << count << ", " << threads;
    }
  }
}

TEST(RunJobs, UsesUpToThreadsThreadsTheCallersIncluded) {
  // Each job waits until `threads` jobs run at once (or a second passes): with 3 threads, 3 jobs
  // overlap, never more.
  const int threads = 3;
  std::atomic<int> running{0}, most{0};
  std::mutex m;
  std::set<std::thread::id> ids;
  runJobs(12, threads, [&](std::size_t) {
    const int now = ++running;
    for (int seen = most.load(); now > seen && !most.compare_exchange_weak(seen, now);) {
    }
    {
      std::lock_guard<std::mutex> lock(m);
      ids.insert(std::this_thread::get_id());
    }
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(1);
    while (most.load() < threads && std::chrono::steady_clock::now() < until)
      std::this_thread::yield();
    --running;
  });
  EXPECT_EQ(most.load(), threads);
  EXPECT_EQ(ids.size(), static_cast<std::size_t>(threads));
  EXPECT_EQ(ids.count(std::this_thread::get_id()), 1u);  // the caller works too
}

TEST(RunJobs, AnExceptionReachesTheCallerAfterEveryThreadIsJoined) {
  for (int threads : {1, 2, 4}) {
    std::atomic<int> started{0}, finished{0};
    std::atomic<bool> thrown{false};
    try {
      runJobs(50, threads, [&](std::size_t i) {
        ++started;
        if (i == 3) {
          thrown = true;
          throw std::runtime_error("job 3 failed");
        }
        // The jobs after it wait for the failure (a second at most): still running, they are
        // joined before runJobs returns.
        const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(1);
        while (i > 3 && !thrown && std::chrono::steady_clock::now() < until)
          std::this_thread::yield();
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
        ++finished;
      });
      ADD_FAILURE() << "no exception with " << threads << " threads";
    } catch (const std::runtime_error& e) {
      EXPECT_STREQ(e.what(), "job 3 failed");
    }
    // Every job that started has finished (its thread was joined) but the one that threw, and
    // no job started after the failure was seen: far fewer than the 50.
    EXPECT_EQ(finished.load(), started.load() - 1) << threads;
    EXPECT_LT(started.load(), 50) << threads;
    if (threads == 1) {
      EXPECT_EQ(started.load(), 4);  // jobs 0..3, in order
    }
  }
}

TEST(RunJobs, OnlyTheFirstOfSeveralExceptionsIsRethrown) {
  try {
    runJobs(8, 1, [](std::size_t i) {
      if (i >= 2) throw std::runtime_error("job " + std::to_string(i));
    });
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "job 2");
  }
}

TEST(PlanJobs, JobsTimesThreadsStayWithinTheCores) {
  for (int cores : {1, 2, 3, 8, 64})
    for (int threads : {1, 2, 3, 5, 100})
      for (int requested : {0, 1, 2, 7, 1024}) {
        const JobPlan p = planJobs("sweep", "case", requested, 0, threads, cores);
        const int wanted = requested > 0 ? requested : cores;
        const int fit = std::max(1, cores / threads);
        EXPECT_EQ(p.jobs, std::min(wanted, fit)) << cores << " " << threads << " " << requested;
        EXPECT_TRUE(p.jobs * threads <= cores || p.jobs == 1);
        // A note exactly when what the user asked for was lowered.
        EXPECT_EQ(p.note.empty(), requested == 0 || p.jobs == requested);
      }
}

TEST(PlanJobs, FallbackIsLoweredWithoutANote) {
  const JobPlan p = planJobs("decouple", "variant", 0, 2, 2, 2);
  EXPECT_EQ(p.jobs, 1);
  EXPECT_TRUE(p.note.empty());
  EXPECT_EQ(planJobs("decouple", "variant", 0, 2, 1, 8).jobs, 2);
}

TEST(PlanJobs, NoteNamesTheOptionsAndTheNumbers) {
  EXPECT_EQ(planJobs("sweep", "case", 4, 0, 2, 2).note,
            "microgrid sweep: note: --jobs 4 with 2 threads per case (solver.threads) needs 8 "
            "threads, and 2 cores are available: running 1 case at once (--jobs x "
            "solver.threads <= cores)");
  EXPECT_EQ(planJobs("decouple", "variant", 3, 2, 3, 2).note,
            "microgrid decouple: note: --jobs 3 with 3 threads per variant (solver.threads) "
            "needs 9 threads, and 2 cores are available: running 1 variant at once (--jobs x "
            "solver.threads <= cores; each variant's threads alone exceed the cores)");
  EXPECT_EQ(planJobs("sweep", "case", 9, 0, 1, 4).note,
            "microgrid sweep: note: --jobs 9 with 1 thread per case (solver.threads) needs 9 "
            "threads, and 4 cores are available: running 4 cases at once (--jobs x "
            "solver.threads <= cores)");
}

TEST(AvailableCores, IsTheAffinityMaskOrAtLeastOne) {
  cpu_set_t set;
  CPU_ZERO(&set);
  ASSERT_EQ(sched_getaffinity(0, sizeof set, &set), 0);
  EXPECT_EQ(availableCores(), CPU_COUNT(&set));
  EXPECT_GE(availableCores(), 1);
}

}  // namespace
}  // namespace mg::cases
