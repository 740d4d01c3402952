#!/usr/bin/env bash
# Builds with ThreadSanitizer (MICROGRID_TSAN, into build-tsan/) and runs the threaded tests under
# it: those that start a second thread (the solver's fork-join pool, sweeps and decouple studies
# on several jobs) and the signal tests. Any report fails: halt_on_error makes the process exit
# 66, which fails an in-process test and, for the tests that drive the microgrid binary (also
# built with TSan), its exit-code check; the script also fails if any report file was written.
# Extra arguments go to ctest (e.g. -V, --repeat until-fail:5). Only the test programs are
# built (and microgrid, which the CLI tests drive; no benchmarks): on 2 cores about 8 min from
# scratch, then the tests about 20 s.
# No suppression file: no report so far has needed one. A report inside an uninstrumented Debian
# library (protobuf, KLU, libstdc++) would get an entry, with a comment, in a tsan.supp passed
# as suppressions= below; a race in our code is fixed, never suppressed.
# TSan needs the kernel's mmap randomisation at most 28 bits (Debian 12's default); where it
# says "unexpected memory mapping", run as `setarch -R scripts/tsan.sh`.
set -euo pipefail
cd "$(dirname "$0")/.."
# -O1 -g1: line tables are all a report needs; they compile in about half the time of -O2 -g.
cmake -S . -B build-tsan -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" -DMICROGRID_TSAN=ON \
  -DMICROGRID_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build build-tsan -j"$(nproc)" --target network_tests inverters_tests sync_tests \
  cases_tests app_tests reliability_tests

# The threaded tests, by exact ctest name, and what each runs on more than one thread.
tests=(
  # network/executor: chunks on 2 and 3 threads (3 on 2 cores: a worker descheduled), n < threads.
  Executor.CoversEveryIndexOnceInStaticChunks
  # 5000 fork-joins back to back, then a worker parked on the futex and woken again.
  Executor.ManyForkJoinsAndWakeUpAfterParking
  # The lines' and loads' chunked update (2151 items) on 2 and 3 threads, across refactors.
  PassiveBank.BitIdenticalForAnyThreadCount
  # An exception in a worker's chunk rethrown on the caller after the join (pool only here:
  # the TSan build has no OpenMP, network/CMakeLists.txt says why).
  Executor.ExceptionInAChunkIsRethrownAfterTheJoinAndTheExecutorStaysUsable
  # Solver::runSteps: update(n) and beginStep(n + 1) fused in one fork-join, 1-3 threads, with a
  # hook's stops, an event and a topology change; with adaptive threads; a throw from chunk 1.
  SolverRun.FusedBitIdenticalToStepByStepForOneTwoThreeThreadsAndBothBackends
  SolverRun.AdaptiveThreadsFusedBitIdentical
  SolverRun.ExceptionInAWorkersChunkReachesTheCaller
  # Samples taken inside the fused phase by the chunk that writes them (PhaseSampler), 1-3
  # threads: part c reads only chunk c's items, before chunk c's beginStep.
  SolverRun.SamplesInsideTheFusedPhaseEqualAStopsAndKeepTheStepsFused
  # The bank's beginStep and update chunks forced parallel, 10 inverters on 2 and 3 threads
  # (step by step and fused through runSteps).
  inverters.InverterBank.BitIdenticalForOneTwoAndThreeThreads
  # 300 inverters on 2 and 3 threads with adaptive threads on (switching to the serial
  # executor and back while the workers park); the allocation counter read from every thread.
  inverters.InverterBank.BitIdenticalOn300InvertersAndNoAllocationInParallel
  # The rhs by node: nodes summed by the thread owning them, straddling ones by stampRhs.
  inverters.InverterBank.RhsByNodeBitIdenticalWithBusesAcrossChunkBoundaries
  # Fused runs with chunk 0 lighter (it also updates the passive bank), unfused steps between.
  inverters.InverterBank.FusedRunsWithTheLeadChunkLighterBitIdenticalToOneThread
  # The passive bank's next rhs summed ahead on the calling thread, copied after the join.
  PassiveBank.RhsSummedAheadGivesTheScattersBits
  # The outer loops' units on the executor, then the bank, in the same steps; 2 threads.
  sync.OuterLoops.BitIdenticalForAnyThreadCount
  # A metric window's samples split over 3 threads (Tap::samplePart, Model::sampleWindows).
  WindowTap.SampledInPartsOnThreadsEqualsOneSampleBitForBit
  # cases/jobs.h runJobs: 0-64 jobs on 1-100 threads, the atomic index; an exception in a job
  # stored under the mutex and rethrown after every join.
  RunJobs.EveryJobRunsOnceForAnyCountAndThreads
  RunJobs.AnExceptionReachesTheCallerAfterEveryThreadIsJoined
  # runSweep in this process on 2 jobs: worker threads, the atomic `next`, the `log` mutex.
  Sweep.RunsShardsAndMergesThem
  # runDecouple in this process: 5 variants on 2 jobs.
  Decouple.WritesEveryVariantAndIdealAgainstItselfIsZero
  # microgrid run --threads 2 on 300 inverters: the whole run loop (the recorder's rows, the
  # state checks and the window's samples inside the fused phase, by the chunk that writes each).
  GenerateCli.OneAndTwoThreadsGiveIdenticalSummaryAndWaveforms
  # The same in this process: rows of signals of every chunk at every step, and a state check
  # that fails the run inside the fused phase (the parts' findings read after the join).
  GenerateRadial.RowsAreRecordedInsideTheFusedPhaseWithTheBitsOfOneThread
  GenerateRadial.AStateCheckInsideTheFusedPhaseFailsTheRunAtItsStep
  # microgrid sweep --jobs 2; the shards on the default jobs (one per core).
  Cli.SweepAndShardsCoverTheGridOnce
  # microgrid sweep --jobs 2, again with --force.
  OutputFolder.SweepCaseFoldersFollowTheSameRule
  # SIGINT during a sweep on 2 jobs: the signal flag read by two run loops and the workers.
  SweepInterrupt.TwoJobsStopTheirRunningCasesAndStartNoMore
  # SIGINT during a run: the handler against the run loop's poll (SIGTERM takes the same path).
  Interruption.SigintStopsAtTheNextStepKeepsOutputsExits130
)
# A renamed or removed test would otherwise drop out of the run without a word.
listed=$(ctest --test-dir build-tsan -N)
for t in "${tests[@]}"; do
  grep -qE "^ *Test +#[0-9]+: ${t//./\\.}\$" <<<"$listed" ||
    { echo "tsan.sh: no test named $t (renamed? update the list)" >&2; exit 1; }
done
regex="^($(IFS='|'; echo "${tests[*]//./\\.}"))\$"
# Reports also go to files (log_path, one per process): a report in a microgrid process whose
# exit code some test did not check still fails this script.
reports=build-tsan/tsan-reports
rm -rf "$reports" && mkdir -p "$reports"
export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:log_path=$PWD/$reports/tsan"
status=0
ctest --test-dir build-tsan --output-on-failure -j"$(nproc)" --timeout 600 -R "$regex" "$@" ||
  status=$?
if compgen -G "$reports/tsan.*" >/dev/null; then
  cat "$reports"/tsan.*
  echo "tsan.sh: ThreadSanitizer reports above (files in $reports/)" >&2
  exit 1
fi
exit "$status"
