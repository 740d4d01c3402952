"""microgrid.Simulation: a loop closed from Python reproduces the case's events bit for bit."""
import numpy
import pytest

import microgrid
from conftest import paper_case_without_reference_events, without_wall_time


def test_reference_changed_from_python_is_the_event_driven_case():
    events = microgrid.run(overrides={"solver.t_end_s": 0.32})
    sim = microgrid.Simulation(paper_case_without_reference_events())
    # A loop closed every 1 ms: read the output, act at 0.2 s and 0.3 s as the case's events do.
    peak = 0.0
    t_ms = 0
    while sim.running:
        t_ms += 1
        sim.run_until(t_ms * 1e-3)
        peak = max(peak, float(numpy.max(numpy.abs(sim.get("inv:inv1:uo")))))
        if t_ms == 200:
            sim.set_reference("inv1", v_rms_V=55)
        if t_ms == 300:
            sim.apply("reference { inverter: 'inv1' v_rms_V: 110 }")
    result = sim.finish()
    assert result.ok
    assert sim.t == pytest.approx(0.32, abs=1e-12)
    for c in events.columns:
        assert numpy.array_equal(result[c], events[c]), c
    applied = result.summary.pop("applied_events")
    assert [a["t_s"] for a in applied] == [0.2, 0.3]
    assert applied[0]["event"] == 'reference { inverter: "inv1" v_rms_V: 55 }'
    assert without_wall_time(result.summary) == without_wall_time(events.summary)
    assert peak == pytest.approx(numpy.max(numpy.abs(events["inv1_uo_a_V"])), rel=0.05)


def test_get_reads_the_state_between_steps():
    sim = microgrid.Simulation(microgrid.load(overrides={"solver.t_end_s": 0.05}))
    sim.run_until(0.0123)
    assert sim.step == 12300
    now = sim.get("inv:inv1:uo")
    assert now.shape == (3,)
    assert sim.get("inv:inv1:uo:b") == now[1]
    assert sim.get("inv:inv1:vdc") == 400.0
    result = sim.finish()
    # The recorder's row at this step (every 10 steps) holds the same values.
    row = 1230
    assert result.t[row] == pytest.approx(0.0123, abs=1e-15)
    assert [result["inv1_uo_%s_V" % p][row] for p in "abc"] == list(now)


def test_events_as_dicts_and_dc_steps():
    case = microgrid.load(overrides={"solver.t_end_s": 0.25})
    events = microgrid.run(case)
    text = microgrid._core.default_case_text
    lines = [l for l in text.splitlines() if not l.startswith("events")]
    sim = microgrid.Simulation(microgrid.load("\n".join(lines), overrides={"solver.t_end_s": 0.25}))
    sim.run_until(0.2)
    sim.apply({"reference": {"inverter": "inv1", "v_rms_V": 55}})
    sim.apply({"dc_step": {"inverter": "inv1", "v_dc_V": 250}})
    assert sim.get("inv:inv1:vdc") == 250.0  # an ideal dc link is set at once
    sim.run_until(0.25)
    result = sim.finish()
    for c in events.columns:
        assert numpy.array_equal(result[c], events[c]), c


def test_finished_early_is_interrupted_and_finish_is_idempotent():
    sim = microgrid.Simulation(microgrid.load())
    sim.run_until(0.15)
    r = sim.finish()
    assert r.status == "interrupted" and r.exit_code == 1
    assert r.error == "finished at t = 0.15 s, before solver.t_end_s = 0.4 s"
    assert [w["name"] for w in r.summary["inverters"][0]["windows"]] == []  # none complete
    assert sim.finish() is r
    with pytest.raises(microgrid.InputError):
        sim.set_reference("inv1", v_rms_V=50)
    assert not sim.running
