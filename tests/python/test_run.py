"""microgrid.run and Result against the command line: the same summary and waveforms."""
import csv
import json
import math
import threading
import time

import numpy
import pytest

import microgrid
from conftest import cli, source, without_wall_time


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, values = rows[0], numpy.array([[float(x) for x in r] for r in rows[1:]])
    return header, values


def test_default_case_equals_the_command_line(tmp_path):
    code, _, _ = cli("run", "--out", str(tmp_path / "cli"), "--quiet")
    assert code == 0
    with open(tmp_path / "cli" / "summary.json") as f:
        expected = json.load(f)
    result = microgrid.run()
    assert result.ok and result.status == "ok" and result.exit_code == 0
    assert without_wall_time(result.summary) == without_wall_time(expected)
    header, values = read_csv(tmp_path / "cli" / "waveforms.csv")
    assert header == ["t_s"] + result.columns
    assert values.shape == (40001, 14)
    assert numpy.array_equal(result.t, values[:, 0])  # bit for bit: the CSV is exact
    for k, column in enumerate(result.columns):
        assert numpy.array_equal(result[column], values[:, k + 1]), column
    assert result.out_dir == ""  # nothing written without out=


def test_outputs_written_with_out_equal_the_command_line(tmp_path):
    result = microgrid.run(microgrid.load(source("cases", "network_demo.pbtxt")),
                           out=tmp_path / "py")
    assert result.ok
    code, _, _ = cli("run", source("cases", "network_demo.pbtxt"), "--out",
                     str(tmp_path / "cli"), "--quiet")
    assert code == 0
    for name in ("waveforms.csv", "case.pbtxt"):
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes()
    with open(tmp_path / "py" / "summary.json") as f:
        written = json.load(f)
    assert without_wall_time(written) == without_wall_time(result.summary)


def test_arrays_are_views_without_copy_and_read_only():
    result = microgrid.run(overrides={"solver.t_end_s": 0.01})
    a = result["inv1_uo_a_V"]
    b = result["inv1_uo_a_V"]
    assert not a.flags.owndata and not a.flags.writeable
    assert a.__array_interface__["data"][0] == b.__array_interface__["data"][0]
    with pytest.raises(ValueError):
        a[0] = 1.0
    with pytest.raises(KeyError):
        result["inv1_uo_x_V"]
    del result  # the arrays keep the run's memory alive
    assert math.isfinite(float(a.sum()))


def test_probes_and_record_every_replace_the_cases():
    r = microgrid.run(probes=["bus:bus1:v", "inv:inv1:vdc"], record_every=100,
                      overrides={"solver.t_end_s": 0.02})
    assert r.columns == ["bus1_v_a_V", "bus1_v_b_V", "bus1_v_c_V", "inv1_vdc_V"]
    assert len(r.t) == 201 and r.t[1] == pytest.approx(1e-4, rel=1e-12)
    full = microgrid.run(probes=["bus:bus1:v"], overrides={"solver.t_end_s": 0.02})
    assert numpy.array_equal(full["bus1_v_a_V"][::10], r["bus1_v_a_V"])  # the case: every 10


def test_threads_give_the_same_bits():
    case = microgrid.load(source("cases", "microgrid", "three_droop_400v.pbtxt"),
                          overrides={"solver.t_end_s": 0.02})
    one = microgrid.run(case, threads=1)
    two = microgrid.run(case, threads=2)
    assert one.columns == two.columns and one.columns
    for c in one.columns:
        assert numpy.array_equal(one[c], two[c]), c
    assert two.summary["threads"] == 2


def test_to_pandas_has_the_waveforms_columns():
    pandas = pytest.importorskip("pandas")
    r = microgrid.run(overrides={"solver.t_end_s": 0.01})
    df = r.to_pandas()
    assert isinstance(df, pandas.DataFrame)
    assert list(df.columns) == ["t_s"] + r.columns
    assert numpy.array_equal(df["inv1_if_b_A"].to_numpy(), r["inv1_if_b_A"])


def test_the_gil_is_released_while_stepping():
    case = microgrid.load(overrides={"solver.t_end_s": 2.0})
    done = []
    worker = threading.Thread(target=lambda: done.append(microgrid.run(case)))
    worker.start()
    counted = 0
    while worker.is_alive():
        counted += 1  # runs only while the run has let go of the GIL
    worker.join()
    assert done[0].ok
    assert counted > 10000


def test_a_failed_run_is_a_result_not_an_exception():
    # A divergence guard at 1.01 times the rated peak current: the inrush at t = 0 trips it.
    r = microgrid.run(overrides={"solver.t_end_s": 0.05, "solver.voltage_limit_pu": 1.01})
    assert not r.ok
    assert r.status == "diverged" and r.exit_code == 1
    assert r.summary["divergence"]["where"] == "inverter 'inv1'"
    assert abs(r.summary["divergence"]["value"]) > 1.01 * 22.998
    assert r.error == r.summary["error"]
    assert len(r.t) == round(r.summary["t_reached_s"] / 1e-5) + 1  # the rows up to it are kept
