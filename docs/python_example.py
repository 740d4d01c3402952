"""docs/python.md's worked example: the paper's case, a sweep, and a loop closed from Python.

    PYTHONPATH=build/python python3 docs/python_example.py OUT_DIR

writes OUT_DIR/python_example.png (docs/img/python_example.png is this figure) and
OUT_DIR/figures.json, the numbers docs/python.md quotes; tests/python/test_docs_example.py runs
it and checks them against docs/python_example_figures.json.
"""
import json
import math
import os
import sys

import numpy

import microgrid

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
out_dir = sys.argv[1] if len(sys.argv) > 1 else "out/python_example"
os.makedirs(out_dir, exist_ok=True)
figures = {}

# 1. The paper's case (cases/default.pbtxt): reference 100% -> 50% with v_dc 400 -> 250 V at
#    0.2 s, back to 100% at 0.3 s.
case = microgrid.load(os.path.join(ROOT, "cases", "default.pbtxt"))
result = microgrid.run(case)
print(result)
for w in result.summary["inverters"][0]["windows"]:
    a = w["phases"][0]
    print("%-10s e_rms %.3f V  THD %.3f %%  f_sw %.0f Hz" % (w["name"], a["e_rms_V"],
                                                           a["thd_pct"], a["fsw_Hz"]))
    figures["paper." + w["name"] + ".e_rms_V"] = a["e_rms_V"]
figures["paper.health"] = result.summary["health"]["verdict"]

# 2. A sweep: the sliding surface's lambda, three values, its line-frequency error.
rows = microgrid.sweep({
    "name": "lambda_sweep",
    "base_case": "cases/default.pbtxt",
    "set": ["solver.t_end_s=0.2"],
    "axes": [{"path": "inverters[inv1].smc.lambda_per_s", "values": ["2000", "3000", "4480"]}],
    "metrics": ["inverters[inv1].windows[full_400V].phases[a].e_rms_V",
                "inverters[inv1].windows[full_400V].phases[a].fsw_Hz"],
}, jobs=2, out=os.path.join(out_dir, "lambda_sweep"), force=True, base_folder=ROOT)
for r in rows:
    lam = r["inverters[inv1].smc.lambda_per_s"]
    e = r["inverters[inv1].windows[full_400V].phases[a].e_rms_V"]
    f = r["inverters[inv1].windows[full_400V].phases[a].fsw_Hz"]
    print("lambda %5.0f 1/s: e_rms %.3f V, f_sw %.0f Hz" % (lam, e, f))
    figures["sweep.lambda_%d.e_rms_V" % lam] = e

# 3. A loop closed from Python: an outer rms loop around the SSMC. The case's reference is set
#    10 % low (99 V) and has no reference events; every 0.2 ms Python samples u_o,a, and at the
#    end of each 20 ms cycle an integral controller moves the reference so that the cycle's rms
#    reaches 110 V. The dc link still drops to 250 V at 0.2 s (the case's own event).
text = open(os.path.join(ROOT, "cases", "default.pbtxt")).read()
text = "\n".join(l for l in text.splitlines() if not (l.startswith("events") and "reference {" in l))
loop_case = microgrid.load(text, overrides={"inverters[inv1].reference.v_rms_V": 99})
sim = microgrid.Simulation(loop_case)
target_V, gain = 110.0, 0.5  # integral gain per cycle: half the error each cycle
reference = 99.0
samples, cycle_t, cycle_rms, cycle_ref = [], [], [], []
k = 0
while sim.running:
    k += 1
    sim.run_until(k * 2e-4)
    samples.append(sim.get("inv:inv1:uo:a"))
    if len(samples) == 100:  # one 50 Hz cycle
        rms = math.sqrt(sum(v * v for v in samples) / len(samples))
        samples = []
        reference += gain * (target_V - rms)
        if sim.running:  # after the last step nothing can act
            sim.set_reference("inv1", v_rms_V=reference)
        cycle_t.append(sim.t)
        cycle_rms.append(rms)
        cycle_ref.append(reference)
loop = sim.finish()
print("closed loop: rms %.3f V after 5 cycles, %.3f V at the end; reference %.3f V" %
      (cycle_rms[4], cycle_rms[-1], cycle_ref[-1]))
figures["loop.rms_cycle5_V"] = cycle_rms[4]
figures["loop.rms_last_V"] = cycle_rms[-1]
figures["loop.reference_last_V"] = cycle_ref[-1]
figures["loop.max_error_from_cycle9_V"] = max(abs(r - target_V) for r in cycle_rms[8:])
figures["loop.applied_events"] = len(loop.summary["applied_events"])

with open(os.path.join(out_dir, "figures.json"), "w") as f:
    json.dump(figures, f, indent=1, sort_keys=True)

# The figure: the paper's step at 0.2 s, and the loop's rms against its target.
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6.5))
t = result.t
span = (t >= 0.19) & (t <= 0.23)
for p in "abc":
    top.plot(t[span] * 1e3, result["inv1_uo_%s_V" % p][span], lw=0.8, label="u_o," + p)
top.set_xlabel("t [ms]")
top.set_ylabel("u_o [V]")
top.set_title("The paper's case: reference to 50 % and v_dc 400 -> 250 V at 0.2 s")
top.legend(loc="upper right", fontsize=8)
bottom.plot(numpy.array(cycle_t) * 1e3, cycle_rms, "o-", ms=3, label="u_o,a rms per cycle")
bottom.plot(numpy.array(cycle_t) * 1e3, cycle_ref, "s--", ms=3, label="reference set from Python")
bottom.axhline(target_V, color="gray", lw=0.8, label="target 110 V")
bottom.set_xlabel("t [ms]")
bottom.set_ylabel("[V]")
bottom.set_title("A loop closed from Python: integral rms control around the SSMC")
bottom.legend(loc="lower right", fontsize=8)
fig.tight_layout()
fig.savefig(os.path.join(out_dir, "python_example.png"), dpi=100)
print("wrote", os.path.join(out_dir, "python_example.png"))
