#!/usr/bin/env bash
# Builds with ASan + UBSan (MICROGRID_SANITIZE, into build-asan/) and runs the unit tests under
# them. Any sanitizer report fails its test. Extra arguments go to ctest (e.g. -R Cli).
# All tests run: on 2 cores the instrumented suite takes about 4 min after the build. To leave
# some out, set MICROGRID_SANITIZE_EXCLUDE to a ctest -E regex (e.g. "PaperClaims|Targets").
set -euo pipefail
cd "$(dirname "$0")/.."
cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMICROGRID_SANITIZE=ON \
  -DMICROGRID_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build build-asan -j"$(nproc)"
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:strict_string_checks=1:detect_stack_use_after_return=1"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
SLOW="${MICROGRID_SANITIZE_EXCLUDE:-}"
ctest --test-dir build-asan --output-on-failure -j"$(nproc)" --timeout 900 \
  ${SLOW:+-E "$SLOW"} "$@"
