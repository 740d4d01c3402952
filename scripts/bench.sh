#!/usr/bin/env bash
# The issue-16 benchmarks: this tree against a baseline commit, interleaved, with the ratios.
#
#   scripts/bench.sh            full: builds build/ (Release, this tree) and build-base/ (the
#                               baseline, MG_BENCH_BASE, default a029c11: `git archive` into
#                               build-base/<commit>/src, built into build-base/<commit>/build
#                               once and reused; build*/ is ignored by git), then
#                               MG_BENCH_ROUNDS rounds (default 4) of base, this tree, base, this
#                               tree ... of inverter_bench (each binary run
#                               --benchmark_min_time=MG_BENCH_MIN_TIME, default 0.2 s, on the
#                               benchmarks matching MG_BENCH_FILTER, default all); prints per
#                               benchmark the minimum and median of each side and their ratios
#                               (base / this tree: > 1 is faster now). Then `microgrid run` on a
#                               generated 1000-inverter droop feeder (both binaries, interleaved,
#                               MG_BENCH_CLI_ROUNDS, default 2; this tree's one-thread run right
#                               after its bench step, MG_BENCH_STEP_1000), 1000 and 10000 inverters
#                               from a flat start (this tree: wall per inverter-step, peak RSS,
#                               snapshot bytes per inverter), and the table of the issue's targets.
#   scripts/bench.sh --no-base  the same without the baseline (this tree only; no ratios to it).
#   scripts/bench.sh --smoke    CI: this tree only, tiny cases, one short round, no baseline build;
#                               fails only if a benchmark or a run cannot run (build error, crash,
#                               missing output), never on timing.
# Environment: MG_BENCH_BASE (commit), MG_BENCH_ROUNDS, MG_BENCH_MIN_TIME, MG_BENCH_FILTER
# (regex of benchmark names), MG_BENCH_STEP_1000 / MG_BENCH_STEP_1000_T2 / MG_BENCH_STEP_ONE (the
# benchmark of this tree that the targets take for the 1000-inverter step on one and two threads
# and for one inverter, e.g. a benchmark stepping through Solver::runSteps; default the benchmark
# of the same name as the baseline's), MG_BENCH_CLI_ROUNDS, MG_BENCH_CLI_T_END (simulated seconds
# of the 1000-inverter run, default 0.02), MG_BENCH_10K_T_END (default 0.004).
# Arguments after the mode go to both benchmark binaries (e.g. --benchmark_filter=Switching).
# The JSON of Google Benchmark (--benchmark_format=json) is read by python3's json module.
set -euo pipefail
cd "$(dirname "$0")/.."
mode=full
case "${1:-}" in
  --smoke) mode=smoke; shift ;;
  --no-base) mode=nobase; shift ;;
esac
rounds="${MG_BENCH_ROUNDS:-4}"
min_time="${MG_BENCH_MIN_TIME:-0.2}"
filter="${MG_BENCH_FILTER:-.}"
base_rev="${MG_BENCH_BASE:-a029c11}"
cli_rounds="${MG_BENCH_CLI_ROUNDS:-2}"
cli_t_end="${MG_BENCH_CLI_T_END:-0.02}"
big_t_end="${MG_BENCH_10K_T_END:-0.004}"
big_n=10000
if [[ $mode == smoke ]]; then
  rounds=1
  min_time=0.01
  filter='BM_OneInverter1us|BM_(Switching|Averaged)/n:(1|10)/|BM_ForkJoin'
  cli_rounds=1
  cli_t_end=0.002
  big_t_end=0.0004
  big_n=150  # above the load flow's dense limit (100 units): its sparse path runs too
fi
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)

cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc)" --target inverter_bench microgrid >/dev/null
new_bench=build/bin/inverter_bench
new_cli=build/bin/microgrid

# The baseline: its sources from git (never a checkout of this tree), built once.
base_bench="" base_cli=""
if [[ $mode == full ]]; then
  base_sha="$(git rev-parse --verify "$base_rev^{commit}")"
  base_dir="build-base/${base_sha:0:12}"
  if [[ "$(cat "$base_dir/src/.commit" 2>/dev/null)" != "$base_sha" ]]; then
    rm -rf "$base_dir/src"  # an interrupted extraction
    mkdir -p "$base_dir/src"
    git archive "$base_sha" | tar -x -C "$base_dir/src"
    echo "$base_sha" >"$base_dir/src/.commit"
  fi
  cmake -S "$base_dir/src" -B "$base_dir/build" -DCMAKE_BUILD_TYPE=Release "${launcher[@]}" \
    >/dev/null
  cmake --build "$base_dir/build" -j"$(nproc)" --target inverter_bench microgrid >/dev/null
  base_bench="$base_dir/build/bin/inverter_bench"
  base_cli="$base_dir/build/bin/microgrid"
fi

out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT

# --- inverter_bench, interleaved ----------------------------------------------------------
for ((r = 0; r < rounds; ++r)); do
  for side in base new; do
    bin="$new_bench"
    if [[ $side == base ]]; then
      [[ -n $base_bench ]] || continue
      bin="$base_bench"
    fi
    if ! "$bin" --benchmark_filter="$filter" --benchmark_min_time="$min_time" "$@" \
      --benchmark_out="$out/bench_${side}_$r.json" --benchmark_out_format=json \
      >/dev/null 2>"$out/bench.err"; then
      cat "$out/bench.err" >&2
      echo "bench.sh: $bin failed" >&2
      exit 1
    fi
  done
done

# --- microgrid run on generated feeders ---------------------------------------------------
# One run: its summary.json's wall per step [s], the peak RSS [KB] and the whole process's
# elapsed time [s] (GNU time's %M and %e: loading, the load flow and the outputs included).
run_case() {  # run_case BINARY CASE OUT_DIR THREADS EXTRA...
  local bin="$1" case_file="$2" dir="$3" threads="$4"
  shift 4
  if ! /usr/bin/time -f "%M %e" -o "$dir.rss" "$bin" run "$case_file" --out "$dir" --force --quiet \
    --threads "$threads" "$@" >/dev/null 2>"$dir.err"; then
    tail -5 "$dir.err" >&2
    echo "bench.sh: $bin run $case_file failed" >&2
    return 1
  fi
  python3 - "$dir/summary.json" $(cat "$dir.rss") <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
if s.get("status") != "ok" or not s.get("steps"):
    sys.exit(f"bench.sh: {sys.argv[1]}: status {s.get('status')}")
print(s["wall_s"] / s["steps"], sys.argv[2], sys.argv[3])
PY
}
cli_n=1000
step_bench="${MG_BENCH_STEP_1000:-BM_Switching/n:1000/threads:1}"
if [[ $mode == smoke ]]; then
  cli_n=10
  step_bench=BM_Switching/n:10/threads:1
fi
for side in base new; do
  bin="$new_cli"
  [[ $side == base ]] && bin="$base_cli"
  [[ -n $bin ]] || continue
  "$bin" generate radial --inverters "$cli_n" --dt 2e-6 --t-end "$cli_t_end" >"$out/droop_$side.pbtxt"
done
: >"$out/cli.txt"
for ((r = 0; r < cli_rounds; ++r)); do
  for side in base new; do
    bin="$new_cli"
    [[ $side == base ]] && bin="$base_cli"
    [[ -n $bin ]] || continue
    # This tree's bench step right before its one-thread run: the pair the 1.15x target compares.
    if [[ $side == new ]] && ! "$new_bench" --benchmark_filter="^$step_bench(/real_time)?\$" \
      --benchmark_min_time="$min_time" --benchmark_out="$out/step_$r.json" \
      --benchmark_out_format=json >/dev/null 2>"$out/bench.err"; then
      cat "$out/bench.err" >&2
      exit 1
    fi
    for t in 1 2; do
      res="$(run_case "$bin" "$out/droop_$side.pbtxt" "$out/droop_${side}_$t" "$t")"
      echo "droop $side $t $res" >>"$out/cli.txt"
    done
  done
done
# 1000 and 10000 (--smoke: 100) inverters from a flat start (the step loop from the zero state)
# and from their steady state (the generated cases' default: the load flow's sparse path above
# 100 units, sync/load_flow.h, then the same steps; its cost is in the elapsed time). The flat
# ones also without their metric window (the generated case's window over the second half keeps
# four series per inverter whole and reduces a dozen signals per inverter each step): the step
# loop alone.
for n in "$cli_n" "$big_n"; do
  "$new_cli" generate radial --inverters "$n" --dt 2e-6 --t-end "$big_t_end" >"$out/flat_$n.pbtxt"
  python3 - "$out/flat_$n.pbtxt" "$out/nowin_$n.pbtxt" <<'PY'
import re, sys
text = open(sys.argv[1]).read()
stripped = re.sub(r"(?m)^windows \{\n(?:  .*\n)*\}\n", "", text)
if stripped == text:
    sys.exit(f"bench.sh: no window in {sys.argv[1]}")
open(sys.argv[2], "w").write(stripped)
PY
  for kind in flat nowin; do
    res="$(run_case "$new_cli" "$out/${kind}_$n.pbtxt" "$out/${kind}_$n" 1 --set solver.init=FLAT \
      --snapshot-at "$big_t_end")"
    echo "$kind $n 1 $res $(stat -c %s "$out/${kind}_$n/snapshot.bin")" >>"$out/cli.txt"
  done
  echo "steady $n 1 $(run_case "$new_cli" "$out/flat_$n.pbtxt" "$out/steady_$n" 1)" >>"$out/cli.txt"
done

python3 scripts/bench_report.py "$out" "$mode" "$base_rev" "$step_bench" \
  "${MG_BENCH_STEP_1000:-BM_Switching/n:1000/threads:1}" \
  "${MG_BENCH_STEP_1000_T2:-BM_Switching/n:1000/threads:2}" \
  "${MG_BENCH_STEP_ONE:-BM_OneInverter1us}" "$cli_n" "$big_n"
