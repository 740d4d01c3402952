#!/usr/bin/env bash
# Builds the libFuzzer targets fuzz/case_fuzzer and fuzz/sweep_fuzzer (clang, ASan + UBSan, into
# build-fuzz/) and runs them one after the other within a total time budget: two thirds for the
# case target, one third for the sweep target. Their seeds are made by the build from the files
# they copy (fuzz/seeds.cmake): build-fuzz/fuzz_seeds/case/ (tests/reliability/corpus/ and every
# shipped case and sweep) and build-fuzz/fuzz_seeds/sweep/ (the shipped sweeps, fuzz/sweep_seeds/).
# Both use the dictionary fuzz/case.dict and the custom mutator of fuzz/text_mutator.h (extreme
# numbers, numbers for enum names). New inputs go to build-fuzz/corpus/ and
# build-fuzz/sweep_corpus/ (not committed); a finding is saved as build-fuzz/crash-*, oom-*,
# timeout-* (case target) or build-fuzz/sweep-crash-*, ... (sweep target) and fails the run.
#   scripts/fuzz.sh [--seconds N]        (default 60, the total for both targets)
# Reproduce a finding: build-fuzz/bin/case_fuzzer build-fuzz/crash-<hash>
#                      build-fuzz/bin/sweep_fuzzer build-fuzz/sweep-crash-<hash>
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=60
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds="$2"; shift 2 ;;
    --seconds=*) seconds="${1#*=}"; shift ;;
    *) echo "usage: scripts/fuzz.sh [--seconds N]" >&2; exit 2 ;;
  esac
done
case "$seconds" in
  ''|*[!0-9]*) echo "fuzz.sh: --seconds needs a whole number of seconds (got '$seconds')" >&2; exit 2 ;;
esac
if [ "$seconds" -lt 3 ]; then
  echo "fuzz.sh: --seconds must be at least 3 (one for each target and one to share)" >&2
  exit 2
fi
case_seconds=$((seconds * 2 / 3))
sweep_seconds=$((seconds - case_seconds))
CC=clang CXX=clang++ cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DMICROGRID_FUZZ=ON -DMICROGRID_BUILD_TESTS=OFF -DMICROGRID_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build build-fuzz -j"$(nproc)" --target case_fuzzer sweep_fuzzer mg_fuzz_seeds
mkdir -p build-fuzz/corpus build-fuzz/sweep_corpus
export ASAN_OPTIONS="detect_leaks=1"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
# -max_len: the shipped cases are under 8 KB and the sweeps under 2 KB; longer inputs only slow
# the search down. -timeout and -rss_limit_mb make a hang or runaway memory a finding.
common=(-rss_limit_mb=2048 -timeout=10 -dict=fuzz/case.dict -print_final_stats=1)
status=0
build-fuzz/bin/case_fuzzer build-fuzz/corpus build-fuzz/fuzz_seeds/case "${common[@]}" \
  -max_total_time="$case_seconds" -max_len=16384 -artifact_prefix=build-fuzz/ || status=$?
build-fuzz/bin/sweep_fuzzer build-fuzz/sweep_corpus build-fuzz/fuzz_seeds/sweep "${common[@]}" \
  -max_total_time="$sweep_seconds" -max_len=4096 -artifact_prefix=build-fuzz/sweep- || status=$?
exit "$status"
