"""Ctrl-C: KeyboardInterrupt at a step boundary, with the partial result reachable."""
import _thread
import threading

import numpy
import pytest

import microgrid


def interrupt_after(seconds):
    timer = threading.Timer(seconds, _thread.interrupt_main)
    timer.start()
    return timer


def test_run_interrupted_keeps_the_partial_result(tmp_path):
    case = microgrid.load(overrides={"solver.t_end_s": 60})  # about 10 s of stepping
    timer = interrupt_after(0.5)
    with pytest.raises(KeyboardInterrupt) as e:
        microgrid.run(case, out=tmp_path / "out")
    timer.join()
    r = e.value.result
    assert r.status == "interrupted" and r.exit_code == 130
    t = r.summary["t_reached_s"]
    assert 0 < t < 60
    words = r.error.split()
    assert words[:6] == ["interrupted", "by", "SIGINT", "at", "t", "="] and words[7] == "s"
    assert float(words[6]) == pytest.approx(t, rel=1e-8)
    step = round(t / 1e-6)
    assert len(r.t) == step // 10 + 1  # every row up to where it stopped (every 10 steps)
    assert r.t[-1] == pytest.approx(step // 10 * 1e-5, abs=1e-12)
    assert numpy.all(numpy.isfinite(r["inv1_uo_a_V"]))
    # The outputs so far were written: summary.json says interrupted.
    import json
    with open(tmp_path / "out" / "summary.json") as f:
        assert json.load(f)["status"] == "interrupted"


def test_step_api_interrupted_can_go_on():
    sim = microgrid.Simulation(microgrid.load(overrides={"solver.t_end_s": 60}))
    timer = interrupt_after(0.3)
    with pytest.raises(KeyboardInterrupt):
        sim.run_until(60)
    timer.join()
    stopped = sim.t
    assert 0 < stopped < 60 and sim.running
    sim.run_until(stopped + 0.01)  # goes on from the step boundary
    assert sim.t == pytest.approx(stopped + 0.01, abs=1e-9)
    timer = interrupt_after(0.2)
    with pytest.raises(KeyboardInterrupt):
        sim.run_until(60)
    timer.join()
    r = sim.finish()
    assert r.status == "interrupted" and r.exit_code == 130


def test_sweep_interrupted_returns_the_table_so_far(tmp_path):
    sweep = {
        "name": "long",
        "base_case": "cases/default.pbtxt",
        "set": ["solver.t_end_s=30"],
        "axes": [{"path": "loads[load1].p_W", "values": ["1000", "2000", "3000", "4000"]}],
    }
    from conftest import source
    timer = interrupt_after(0.5)
    with pytest.raises(KeyboardInterrupt) as e:
        microgrid.sweep(sweep, jobs=1, out=tmp_path / "sw", base_folder=source())
    timer.join()
    rows = e.value.result
    assert [r["case"] for r in rows] == [0, 1, 2, 3]
    assert rows[0]["status"] == "interrupted"
    assert [r["status"] for r in rows[1:]] == ["not_run"] * 3
