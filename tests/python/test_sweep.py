"""microgrid.sweep: the table of sweep.csv, from a file or a dict."""
import pytest

import microgrid
from conftest import cli, source


def sweep_dict():
    return {
        "name": "py_sweep",
        "base_case": "cases/default.pbtxt",
        "set": ["solver.t_end_s=0.2"],
        "axes": [{"path": "loads[load1].p_W", "values": ["2400", "4800"]}],
        "metrics": ["inverters[inv1].windows[full_400V].phases[a].e_rms_V", "health.verdict"],
    }


def test_a_sweep_dict_gives_the_table_of_its_cases(tmp_path):
    rows = microgrid.sweep(sweep_dict(), jobs=2, out=tmp_path / "sw", base_folder=source())
    assert [r["case"] for r in rows] == [0, 1]
    assert [r["loads[load1].p_W"] for r in rows] == [2400.0, 4800.0]
    assert [r["status"] for r in rows] == ["ok", "ok"]
    metric = "inverters[inv1].windows[full_400V].phases[a].e_rms_V"
    for r in rows:
        one = microgrid.run(overrides={"solver.t_end_s": 0.2, "loads[load1].p_W": r[
            "loads[load1].p_W"]})
        e = one.summary["inverters"][0]["windows"][0]["phases"][0]["e_rms_V"]
        assert r[metric] == e  # the same run, bit for bit
        assert r["health.verdict"] == one.summary["health"]["verdict"]


def test_a_sweep_file_equals_the_command_line(tmp_path):
    path = source("cases", "network_demo_sweep.pbtxt")
    rows = microgrid.sweep(path, out=tmp_path / "py")
    code, _, _ = cli("sweep", path, "--out", str(tmp_path / "cli"), "--quiet")
    assert code == 0
    assert (tmp_path / "py" / "sweep.csv").read_bytes().splitlines()[0] == \
        (tmp_path / "cli" / "sweep.csv").read_bytes().splitlines()[0]
    pandas = pytest.importorskip("pandas")
    frame = microgrid.sweep(path, out=tmp_path / "py", force=True, as_pandas=True)
    assert isinstance(frame, pandas.DataFrame) and len(frame) == len(rows) == 6
    # round_trip: pandas' default parser can be 1 ulp off the shortest text sweep.csv holds.
    expected = pandas.read_csv(tmp_path / "cli" / "sweep.csv", float_precision="round_trip")
    for column in expected.columns:
        if column not in ("dir", "wall_s"):
            assert list(frame[column]) == list(expected[column]), column


def test_sweep_errors_are_input_errors(tmp_path):
    bad = sweep_dict()
    bad["metrics"] = ["inverters[inv1].windows[nosuch].thd"]
    with pytest.raises(microgrid.InputError):
        microgrid.sweep(bad, out=tmp_path / "x", base_folder=source())
    with pytest.raises(microgrid.InputError):
        microgrid.sweep({"base_case": "cases/default.pbtxt", "axez": []}, out=tmp_path / "y")
    nameless = sweep_dict()
    del nameless["name"]
    with pytest.raises(microgrid.InputError):
        microgrid.sweep(nameless, base_folder=source())
    assert not (tmp_path / "x").exists()
