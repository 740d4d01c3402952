"""Input errors are microgrid.InputError carrying the command line's messages."""
import pytest

import microgrid
from conftest import cli, source


def test_a_syntax_error_names_file_line_and_column(tmp_path):
    path = tmp_path / "bad.pbtxt"
    path.write_text('solver { dt_s: 1e-6 }\nbuses { name: "b1" v_ll_rms_V: oops }\n')
    with pytest.raises(microgrid.InputError) as e:
        microgrid.load(path)
    code, _, stderr = cli("validate", str(path))
    assert code == 2
    assert str(e.value) == stderr.strip()  # the same message as the command line
    assert e.value.problems == [stderr.strip()]
    assert isinstance(e.value, ValueError)


def test_validate_returns_every_problem_with_its_place(tmp_path):
    path = tmp_path / "two.pbtxt"
    text = microgrid._core.default_case_text
    text = text.replace("p_W: 4800 q_var: 2400 connection", "p_W: -1 q_var: 2400 connection")
    text = text.replace("lambda_per_s: 4480", "lambda_per_s: 0")
    path.write_text(text)
    case = microgrid.load(str(path))
    problems = case.validate()
    code, _, stderr = cli("validate", str(path))
    assert code == 2
    lines = stderr.strip().splitlines()
    assert [p.text for p in problems] == lines[:-1]  # the last line is the count
    assert len(problems) == 2
    load, lam = problems
    assert load.message == "load 'load1': field p_W must be >= 0 (got -1)"
    assert lam.message == "inverter 'inv1': smc.lambda_per_s = 0 is invalid: must be > 0"
    assert lam.file == str(path) and load.file == str(path)
    # line and column point at the field.
    lines_of_file = text.splitlines()
    assert lines_of_file[load.line - 1][load.column - 1:].startswith("p_W: -1")
    assert lines_of_file[lam.line - 1][lam.column - 1:].startswith("lambda_per_s: 0")
    with pytest.raises(microgrid.InputError) as e:
        microgrid.run(case)
    assert e.value.problems == [p.text for p in problems]


def test_set_checks_the_path_at_once():
    case = microgrid.load()
    case.set("solver.t_end_s", 0.01).set("inverters[inv1].smc.lambda_per_s", 5000)
    assert case.overrides == ["solver.t_end_s=0.01", "inverters[inv1].smc.lambda_per_s=5000"]
    with pytest.raises(microgrid.InputError) as e:
        case.set("solver.dt", 1e-6)
    assert e.value.problems[0].startswith("--set 'solver.dt=1e-06': ")
    assert len(case.overrides) == 2  # the bad one is not kept
    problems = microgrid.load(overrides={"solver.t_end_s": -1}).validate()
    assert [p.override for p in problems] == ["solver.t_end_s=-1"]


def test_bad_probes_events_and_times_name_what_is_wrong():
    with pytest.raises(microgrid.InputError) as e:
        microgrid.run(probes=["bus:nosuch:v"])
    assert e.value.problems == [
        "--set 'probes[0]=bus:nosuch:v': probes[0]: 'bus:nosuch:v': no bus 'nosuch' (buses: bus1)"]
    sim = microgrid.Simulation(microgrid.load(overrides={"solver.t_end_s": 0.01}))
    with pytest.raises(microgrid.InputError) as e:
        sim.set_reference("inv7", v_rms_V=10)
    assert e.value.problems == [
        "apply: event: reference: field inverter: no inverter 'inv7' (inverters: inv1)"]
    with pytest.raises(microgrid.InputError):
        sim.apply({"reference": {"inverter": "inv1", "v_rms": 10}})  # no such field
    with pytest.raises(microgrid.InputError):
        sim.apply("reference { inverter: 'inv1' v_rms_V: }")  # syntax
    with pytest.raises(microgrid.InputError):
        sim.get("inv:inv1:nosuch")
    with pytest.raises(microgrid.InputError) as e:
        sim.run_until(1.0)
    assert str(e.value) == "run_until(1): the case ends at solver.t_end_s = 0.01 s"
    sim.run_until(0.005)
    with pytest.raises(microgrid.InputError):
        sim.run_until(0.001)  # no stepping back
    assert sim.finish().status == "interrupted"


def test_an_output_folder_is_refused_as_by_the_command_line(tmp_path):
    keep = tmp_path / "mine"
    keep.mkdir()
    (keep / "notes.txt").write_text("not microgrid's")
    with pytest.raises(microgrid.InputError):
        microgrid.run(overrides={"solver.t_end_s": 0.01}, out=keep, force=True)
    assert (keep / "notes.txt").read_text() == "not microgrid's"
    assert sorted(p.name for p in keep.iterdir()) == ["notes.txt"]


def test_missing_file_and_wrong_types():
    with pytest.raises(microgrid.InputError) as e:
        microgrid.load(source("cases", "no_such.pbtxt"))
    assert e.value.problems == ["cannot read case file '%s': no such file" %
                                source("cases", "no_such.pbtxt")]
    with pytest.raises(TypeError):
        microgrid.load(42)
