#!/usr/bin/env python3
"""The tables of scripts/bench.sh from its run folder (see the top of bench.sh).

Reads OUT/bench_{base,new}_<round>.json (Google Benchmark JSON) and OUT/cli.txt (one line per
`microgrid run`: "droop SIDE THREADS WALL_PER_STEP_S PEAK_RSS_KB ELAPSED_S",
"flat N 1 WALL_PER_STEP_S PEAK_RSS_KB ELAPSED_S SNAPSHOT_BYTES" (also "nowin") or
"steady N 1 WALL_PER_STEP_S PEAK_RSS_KB ELAPSED_S"). Exits non-zero only when a result is
missing (a benchmark or run that did not run), never on timing.
"""
import glob
import json
import os
import statistics
import sys

UNIT_S = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}


def per_step(b, key):
    """A benchmark's `key` time [s] per step: per iteration, divided by its steps_per_iteration
    counter where it has one (a benchmark stepping a batch of steps per iteration)."""
    return b[key] * UNIT_S[b["time_unit"]] / b.get("steps_per_iteration", 1.0)


def load_bench(out, side):
    """name -> {round: real time per step [s]}, name -> {round: CPU time of the calling thread
    per step [s]}, the counters of the last round, and the context."""
    times, cpu, counters, context = {}, {}, {}, {}
    paths = glob.glob(os.path.join(out, f"bench_{side}_*.json"))
    for path in sorted(paths, key=lambda p: int(p.rsplit("_", 1)[1].split(".")[0])):
        r = int(path.rsplit("_", 1)[1].split(".")[0])
        data = json.load(open(path))
        context = data.get("context", context)
        for b in data["benchmarks"]:
            if b.get("run_type") == "aggregate" or b.get("error_occurred"):
                continue
            name = b.get("run_name", b["name"]).replace("/real_time", "")
            times.setdefault(name, {})[r] = per_step(b, "real_time")
            cpu.setdefault(name, {})[r] = per_step(b, "cpu_time")
            counters[name] = b
    return times, cpu, counters, context


def fmt_time(s):
    if s is None:
        return "-"
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("us", 1e-6)):
        if s >= scale:
            return f"{s / scale:.3g} {unit}"
    return f"{s / 1e-9:.3g} ns"


def ratio(a, b):
    return a / b if a and b else None


def fmt_ratio(x):
    return "-" if x is None else f"{x:.2f}x"


def stats(xs):
    return (min(xs), statistics.median(xs)) if xs else (None, None)


def paired(base, new):
    """The median over rounds of base / new of the same round (each pair ran back to back)."""
    rs = [base[r] / new[r] for r in base if r in new and new[r] > 0]
    return statistics.median(rs) if rs else None


def bench_table(base, new, base_cpu, new_cpu, has_base):
    names = list(new) + [n for n in base if n not in new]
    header = f"{'benchmark':<42}{'base min':>10}{'base med':>10}{'new min':>10}{'new med':>10}" \
             f"{'min':>8}{'med':>8}{'paired':>8}{'cpu min':>9}{'runs':>6}"
    print(header)
    print("-" * len(header))
    for name in names:
        b, n = base.get(name, {}), new.get(name, {})
        bmin, bmed = stats(list(b.values()))
        nmin, nmed = stats(list(n.values()))
        cpu = ratio(stats(list(base_cpu.get(name, {}).values()))[0],
                    stats(list(new_cpu.get(name, {}).values()))[0])
        runs = f"{len(b)}+{len(n)}" if has_base else str(len(n))
        print(f"{name:<42}{fmt_time(bmin):>10}{fmt_time(bmed):>10}{fmt_time(nmin):>10}"
              f"{fmt_time(nmed):>10}{fmt_ratio(ratio(bmin, nmin)):>8}"
              f"{fmt_ratio(ratio(bmed, nmed)):>8}{fmt_ratio(paired(b, n)):>8}"
              f"{fmt_ratio(cpu):>9}{runs:>6}")


def load_step(out, name):
    """round -> real time per step [s] of benchmark `name` in OUT/step_<round>.json."""
    steps = {}
    for path in glob.glob(os.path.join(out, "step_*.json")):
        r = int(path.rsplit("_", 1)[1].split(".")[0])
        for b in json.load(open(path))["benchmarks"]:
            if b.get("run_name", b["name"]).replace("/real_time", "") == name:
                steps[r] = per_step(b, "real_time")
    return steps


def read_cli(out):
    """The droop runs by (side, threads), the flat-start runs by kind ("flat": the generated
    case, "nowin": the same without its metric window) and inverter count, and the steady-start
    runs by inverter count."""
    droop, flat, steady = {}, {"flat": {}, "nowin": {}}, {}
    for line in open(os.path.join(out, "cli.txt")):
        f = line.split()
        if f[0] == "droop":
            droop.setdefault((f[1], int(f[2])), []).append((float(f[3]), int(f[4])))
        elif f[0] == "steady":
            steady[int(f[1])] = (float(f[3]), int(f[4]), float(f[5]))
        else:
            flat[f[0]][int(f[1])] = (float(f[3]), int(f[4]), int(f[6]))
    return droop, flat, steady


def verdict(value, goal, at_least=True):
    if value is None:
        return "not measured"
    return "met" if (value >= goal if at_least else value <= goal) else "NOT met"


def main():
    out, mode, base_rev, step_bench, step1000, step1000_t2, step_one = sys.argv[1:8]
    cli_n, big_n = int(sys.argv[8]), int(sys.argv[9])
    has_base = mode == "full"
    base, base_cpu, _, _ = load_bench(out, "base")
    new, new_cpu, counters, ctx = load_bench(out, "new")
    if not new:
        sys.exit("bench.sh: inverter_bench produced no results")
    rounds = max(len(v) for v in new.values())
    print(f"# {ctx.get('num_cpus', '?')} CPUs at {ctx.get('mhz_per_cpu', '?')} MHz, load "
          f"{[round(x, 2) for x in ctx.get('load_avg', [])]}; {rounds} round(s)"
          + (f", baseline {base_rev} interleaved (base, new, base, new ...)" if has_base else "")
          + "; times are wall time per step")
    print("# ratios are base / new (above 1 is faster now) of the minima, of the medians, the"
          " median of the rounds' own ratios (paired), and of the minimum CPU time of the calling"
          " thread (less sensitive to a busy host for one-thread benchmarks; meaningless for two)")
    bench_table(base, new, base_cpu, new_cpu, has_base)

    droop, flat, steady = read_cli(out)
    print()
    print(f"microgrid run, generated {cli_n}-inverter droop feeder (switching, dt = 2 us), "
          "wall per step from summary.json (wall_s / steps):")
    for side in ("base", "new"):
        for t in (1, 2):
            xs = [w for w, _ in droop.get((side, t), [])]
            if xs:
                lo, med = stats(xs)
                print(f"  {side:<5}{t} thread(s): min {fmt_time(lo)}, median {fmt_time(med)} "
                      f"({len(xs)} runs)")
    print(f"generated feeders from a flat start, this tree, one thread:")
    for kind, what in (("flat", ""), ("nowin", " (window removed)")):
        for n, (w, rss, snap) in sorted(flat[kind].items()):
            print(f"  {n:>6} inverters{what}: {fmt_time(w)} per step, {w / n * 1e9:.1f} ns per "
                  f"inverter-step, peak RSS {rss / 1024:.0f} MiB ({rss * 1024 / n:.0f} B per "
                  f"inverter), snapshot {snap / n:.0f} B per inverter")
    print("the same feeders from their steady state (the default start: the load flow, then the "
          "same steps), this tree, one thread:")
    for n, (w, rss, elapsed) in sorted(steady.items()):
        print(f"  {n:>6} inverters: {elapsed:.2f} s elapsed in all (loading, load flow, steps, "
              f"outputs), {fmt_time(w)} per step, peak RSS {rss / 1024:.0f} MiB")

    def side_stat(times, name, k):
        return stats(list(times.get(name, {}).values()))[k]

    steps = [t for k, t in sorted(load_step(out, step_bench).items())]
    print(f"bench step {step_bench} right before each one-thread run: "
          + ", ".join(fmt_time(t) for t in steps))
    print()
    if mode == "smoke":
        print("# smoke: tiny cases and 0.01 s per benchmark; the verdicts below mean nothing")
    print(f"{'target':<72}{'by minima':>12}{'by medians':>12}  verdict (minima)")
    rows = []
    t1 = [side_stat(new, step1000, k) for k in (0, 1)]
    t2 = [side_stat(new, step1000_t2, k) for k in (0, 1)]
    one = [side_stat(new, step_one, k) for k in (0, 1)]
    b1000 = [side_stat(base, "BM_Switching/n:1000/threads:1", k) for k in (0, 1)]
    bone = [side_stat(base, "BM_OneInverter1us", k) for k in (0, 1)]
    r = [ratio(b1000[k], t1[k]) for k in (0, 1)]
    rows.append((f"1000 switching, dt 2 us, 1 thread vs {base_rev} >= 1.6x", r, 1.6, True))
    r = [ratio(t1[k], t2[k]) for k in (0, 1)]
    fj = [fmt_time(side_stat(new, "BM_ForkJoin/2", k)) for k in (0, 1)]
    rows.append((f"two threads over one >= 1.8x (fork-join {fj[0]} / {fj[1]})", r, 1.8, True))
    rows.append(("two threads over one never below 1.0x", r, 1.0, True))
    r = [ratio(bone[k], one[k]) for k in (0, 1)]
    rows.append((f"one inverter, dt 1 us vs {base_rev} >= 3x", r, 3.0, True))
    # The run's wall per step over the bench step measured right before it (step_<round>.json).
    runs = [w for w, _ in droop.get(("new", 1), [])]
    pairs = [w / t for w, t in zip(runs, steps)]
    r = [ratio(min(runs), min(steps)) if runs and steps else None,
         statistics.median(pairs) if pairs else None]
    rows.append((f"microgrid run {cli_n} droop / bench step <= 1.15x (paired)", r, 1.15, False))
    for kind, what in (("flat", ""), ("nowin", ", window removed")):
        by_n = flat[kind]
        if cli_n in by_n and big_n in by_n:
            c = by_n[big_n][0] / big_n / (by_n[cli_n][0] / cli_n)
            rows.append((f"{big_n} vs {cli_n} per inverter-step (one run each{what}) <= 1.2x",
                         [c, c], 1.2, False))
    flat = flat["flat"]
    if cli_n in flat and big_n in flat:
        bpi = (counters.get(step1000, {}).get("bytes_per_inverter")
               or counters.get("BM_Switching/n:1000/threads:1", {}).get("bytes_per_inverter"))
        rows.append(("bank state per inverter (bytesPerInverter) <= 4096 B", [bpi, bpi], 4096,
                     False))
        marginal = (flat[big_n][2] - flat[cli_n][2]) / (big_n - cli_n)
        rows.append(("snapshot bytes per inverter (marginal) <= 4096 B", [marginal, marginal],
                     4096, False))
    for label, (by_min, by_med), goal, at_least in rows:
        show = (lambda x: "-" if x is None else (f"{x:.0f} B" if goal > 100 else f"{x:.2f}x"))
        print(f"{label:<72}{show(by_min):>12}{show(by_med):>12}  {verdict(by_min, goal, at_least)}")
    if has_base and not base:
        sys.exit("bench.sh: the baseline's inverter_bench produced no results")


if __name__ == "__main__":
    main()
