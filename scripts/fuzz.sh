#!/usr/bin/env bash
# Builds the libFuzzer target fuzz/case_fuzzer (clang, ASan + UBSan, into build-fuzz/) and runs
# it for a bounded time on the committed seed corpus fuzz/corpus/. New inputs it finds go to
# build-fuzz/corpus/ (not committed); a crash is saved as build-fuzz/crash-* and fails the run.
#   scripts/fuzz.sh [--seconds N]        (default 60)
# Reproduce a finding: build-fuzz/bin/case_fuzzer build-fuzz/crash-<hash>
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
CC=clang CXX=clang++ cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DMICROGRID_FUZZ=ON -DMICROGRID_BUILD_TESTS=OFF -DMICROGRID_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build build-fuzz -j"$(nproc)" --target case_fuzzer
mkdir -p build-fuzz/corpus
export ASAN_OPTIONS="detect_leaks=1"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
# -max_len: the shipped cases are under 8 KB; longer inputs only slow the search down.
build-fuzz/bin/case_fuzzer build-fuzz/corpus fuzz/corpus \
  -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=10 -max_len=16384 \
  -artifact_prefix=build-fuzz/ -print_final_stats=1
