// A small pool for independent jobs of a study (sweep cases, decouple variants): `threads`
// threads, the caller's included, take jobs 0..count-1 in order from a shared counter.
#pragma once

#include <cstddef>
#include <functional>

namespace mg::cases {

// Runs job(i) once for each i in [0, count) on min(threads, count) threads (at least one: the
// caller's; fewer if the system refuses to start more). If a job throws, no further job starts,
// the jobs already running finish, every thread is joined, and the first exception is rethrown
// to the caller.
void runJobs(std::size_t count, int threads, const std::function<void(std::size_t)>& job);

}  // namespace mg::cases
