// A small pool for independent jobs of a study (sweep cases, decouple variants): `threads`
// threads, the caller's included, take jobs 0..count-1 in order from a shared counter; and how
// many jobs to run at once on the cores this process has.
#pragma once

#include <cstddef>
#include <functional>
#include <string>

namespace mg::cases {

// Runs job(i) once for each i in [0, count) on min(threads, count) threads (at least one: the
// caller's; fewer if the system refuses to start more). If a job throws, no further job starts,
// the jobs already running finish, every thread is joined, and the first exception is rethrown
// to the caller.
void runJobs(std::size_t count, int threads, const std::function<void(std::size_t)>& job);

// The cores this process may run on: the size of its CPU affinity mask (sched_getaffinity, which
// taskset, cgroup cpusets and SLURM's --cpus-per-task restrict), else
// std::thread::hardware_concurrency(); at least 1.
int availableCores();

// How many jobs of `threads` threads each (a case's solver.threads) run at once.
struct JobPlan {
  int jobs = 1;
  std::string note;  // set when the jobs asked for were lowered: what, why, the numbers
};
// `requested` is the user's --jobs (0: not given, then `fallback`, 0 meaning the cores). The jobs
// run at once are that many, lowered so that jobs x threads <= cores, and at least one (a job
// whose threads alone exceed the cores runs alone). Lowering what the user asked for is not an
// error (a SLURM job should not fail after its wait in the queue for asking more than its
// allocation): `note` says so, naming --jobs, the threads per job and the cores. A lowered
// fallback needs no note. `command` and `job` name them in the note ("sweep", "case").
JobPlan planJobs(const std::string& command, const std::string& job, int requested, int fallback,
                 int threads, int cores);

}  // namespace mg::cases
