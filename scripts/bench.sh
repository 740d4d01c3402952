#!/usr/bin/env bash
# Builds the inverter benchmark (Release) and prints a table of wall seconds per simulated
# second, real-time factor, throughput, solve share and the 1 -> 2 thread speed-up.
#   scripts/bench.sh            full run: 3 repetitions, medians (MG_BENCH_REPS, MG_BENCH_MIN_TIME)
#   scripts/bench.sh --smoke    CI: tiny cases, very short runs; fails only if a benchmark cannot
#                               run (build error, crash, missing output), never on timing
# Extra arguments go to the benchmark binary (e.g. --benchmark_filter=Switching).
set -euo pipefail
cd "$(dirname "$0")/.."
smoke=0
if [[ "${1:-}" == "--smoke" ]]; then
  smoke=1
  shift
fi
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc)" --target inverter_bench microgrid >/dev/null
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
if [[ $smoke == 1 ]]; then
  args=(--benchmark_filter='BM_OneInverter1us|BM_(Switching|Averaged)/n:(1|10)/|BM_ForkJoin'
        --benchmark_min_time=0.01)
else
  args=(--benchmark_min_time="${MG_BENCH_MIN_TIME:-0.5}"
        --benchmark_repetitions="${MG_BENCH_REPS:-3}" --benchmark_report_aggregates_only=true)
fi
build/bin/inverter_bench "${args[@]}" "$@" --benchmark_format=json \
  --benchmark_out="$out/inverter.json" --benchmark_out_format=json >/dev/null
python3 - "$out/inverter.json" "$smoke" <<'PY'
import json, sys
data = json.load(open(sys.argv[1]))
smoke = sys.argv[2] == "1"
runs = {}
for b in data["benchmarks"]:
    if b.get("run_type") == "aggregate" and b.get("aggregate_name") != "median":
        continue
    name = b.get("run_name", b["name"]).replace("/real_time", "")
    runs[name] = b
if not runs:
    sys.exit("bench.sh: the benchmark produced no results")
ctx = data.get("context", {})
print(f"# {ctx.get('num_cpus', '?')} CPUs at {ctx.get('mhz_per_cpu', '?')} MHz, "
      f"load {ctx.get('load_avg', '?')}, {'smoke' if smoke else 'medians'}")
hdr = f"{'case':<34}{'us/step':>10}{'wall s/sim s':>14}{'x real time':>13}{'ns/ph-step':>12}" \
      f"{'Mph-steps/s':>13}{'solve':>7}{'nodes':>7}"
print(hdr)
print("-" * len(hdr))
for name, b in runs.items():
    if "x_real_time" not in b:
        continue
    us = b["real_time"] * {"ns": 1e-3, "us": 1.0, "ms": 1e3}[b["time_unit"]]
    print(f"{name:<34}{us:>10.3f}{b['wall_per_sim_s']:>14.4f}{b['x_real_time']:>13.2f}"
          f"{b['ns_per_phase_step']:>12.2f}{b['phase_steps_per_s'] / 1e6:>13.1f}"
          f"{100 * b['solve_share']:>6.0f}%{int(b['nodes']):>7}")
print()
print(f"{'speed-up 1 -> 2 threads':<34}{'t1 us':>10}{'t2 us':>10}{'speed-up':>10}")
for name, b in runs.items():
    if "/threads:1" not in name:
        continue
    two = runs.get(name.replace("/threads:1", "/threads:2"))
    if two:
        print(f"{name.replace('/threads:1', ''):<34}{b['real_time']:>10.2f}{two['real_time']:>10.2f}"
              f"{b['real_time'] / two['real_time']:>9.2f}x")
fj = [b for n, b in runs.items() if n.startswith("BM_ForkJoin")]
for b in fj:
    print(f"fork-join, {int(b['threads'])} thread(s): {b['real_time']:.0f} {b['time_unit']}")
one = next((b for b in runs.values() if "bytes_per_inverter" in b), None)
if one:
    print(f"memory per inverter: {one['bytes_per_inverter']:.0f} B "
          f"({one['hot_bytes_per_inverter']:.0f} B touched per step)")
PY

# The whole program on generated feeders (`microgrid generate radial`: SSMC inner loops, droop
# outer loops, service cables, a load per bus, metric windows): wall seconds per simulated second
# from summary.json, 1 and 2 threads.
if [[ $smoke == 1 ]]; then
  cli_cases=("10 SWITCHING 2e-6 0.002" "10 AVERAGED 2e-5 0.01")
else
  cli_cases=("1000 SWITCHING 2e-6 ${MG_BENCH_CLI_T_SW:-0.02}" "1000 AVERAGED 2e-5 ${MG_BENCH_CLI_T_AV:-0.2}"
             "100 SWITCHING 2e-6 0.05")
fi
echo
printf '%-44s%14s%14s%10s\n' "microgrid run (generated radial feeder)" "1 thread" "2 threads" "speed-up"
for spec in "${cli_cases[@]}"; do
  read -r n fid dt tend <<<"$spec"
  build/bin/microgrid generate radial --inverters "$n" --fidelity "$fid" --dt "$dt" --t-end "$tend" \
    >"$out/r.pbtxt"
  walls=()
  for t in 1 2; do
    build/bin/microgrid run "$out/r.pbtxt" --out "$out/run$t" --force --threads "$t" --quiet >/dev/null
    walls+=("$(python3 -c "import json,sys; s=json.load(open(sys.argv[1])); print(s['wall_s'] / s['t_reached_s'])" "$out/run$t/summary.json")")
  done
  python3 - "$n" "$fid" "$dt" "${walls[@]}" <<'PY'
import sys
n, fid, dt, w1, w2 = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4]), float(sys.argv[5])
print(f"{n + ' ' + fid.lower() + ', dt = ' + dt + ' s (wall s / sim s)':<44}{w1:>14.3f}{w2:>14.3f}{w1 / w2:>9.2f}x")
PY
done
