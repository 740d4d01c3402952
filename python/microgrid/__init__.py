"""microgrid: EMT simulation of many grid-forming inverters, driven from Python.

The same engine, case files and messages as the `microgrid` command (README.md,
cases/README.md); docs/python.md walks through an example.

    import microgrid
    case = microgrid.load("cases/default.pbtxt", overrides={"solver.t_end_s": 0.3})
    result = microgrid.run(case)
    result.t, result["inv1_uo_a_V"], result.summary["status"]

    sim = microgrid.Simulation(case)          # the step API
    sim.run_until(0.2)
    sim.set_reference("inv1", v_rms_V=55)
    sim.run_until(sim.t_end)
    result = sim.finish()

Invalid input raises InputError (a ValueError) carrying the command line's messages. The
stepping runs with the GIL released; Ctrl-C raises KeyboardInterrupt at a step boundary, the
partial result in its .result (run, sweep) or from Simulation.finish().
"""

import csv
import json
import math
import os

from . import _core

__all__ = [
    "Case",
    "InputError",
    "Problem",
    "Result",
    "Simulation",
    "load",
    "run",
    "sweep",
]

InputError = _core.InputError


class Problem:
    """One validation problem: where it is and what is wrong.

    file, line and column (1-based) locate it in the case file (line and column are None when
    the problem is about the whole file or an element without a position); override is the
    "PATH=VALUE" assignment that set the field, if an override did. text is the command line's
    whole message ("case.pbtxt:14:3: line 'l3': field r1_ohm_per_km must be >= 0 (got -0.2)").
    """

    __slots__ = ("file", "line", "column", "override", "message", "text")

    def __init__(self, text, display):
        self.text = text
        self.file = None
        self.line = None
        self.column = None
        self.override = None
        self.message = text
        if text.startswith("--set '"):
            end = text.find("': ", 7)
            if end > 0:
                self.override = text[7:end]
                self.message = text[end + 3:]
            return
        if display and text.startswith(display + ":"):
            self.file = display
            rest = text[len(display) + 1:]
            parts = rest.split(":", 2)
            if len(parts) == 3 and parts[0].isdigit() and parts[1].isdigit():
                self.line, self.column = int(parts[0]), int(parts[1])
                rest = parts[2]
            self.message = rest.strip()

    def __str__(self):
        return self.text

    def __repr__(self):
        where = self.file or (self.override and "--set " + self.override) or "?"
        if self.line is not None:
            where += ":%d:%d" % (self.line, self.column)
        return "Problem(%s: %s)" % (where, self.message)


def _value_text(value):
    """A Python value as a --set VALUE."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):  # numpy's float64 too
        if not math.isfinite(value):
            raise InputError("override value %r is not finite" % value)
        return repr(float(value))
    return str(value)


def _override_list(overrides):
    """{path: value} or ["PATH=VALUE", ...] as a list of --set assignments, in order."""
    if overrides is None:
        return []
    if isinstance(overrides, dict):
        return ["%s=%s" % (path, _value_text(v)) for path, v in overrides.items()]
    if isinstance(overrides, str):
        return [overrides]
    return [str(o) for o in overrides]


class Case:
    """A case: its text, where it came from, and the overrides applied to it (in order).

    Made by load(). The text was parsed when loaded (a syntax error raised InputError then);
    validation runs when asked (validate()) and before any run.
    """

    def __init__(self, text, display, path, default_name, overrides):
        self.text = text
        self.display = display  # the file as messages name it
        self.path = path  # "" for text or the default case
        self._default_name = default_name
        self.overrides = list(overrides)

    def set(self, path, value):
        """Sets one field, as --set PATH=VALUE does (the same paths; InputError if it fails).
        Returns the case, so calls chain."""
        assignment = "%s=%s" % (path, _value_text(value))
        _core.check_overrides(self.text, self.display, self.overrides + [assignment])
        self.overrides.append(assignment)
        return self

    def copy(self):
        return Case(self.text, self.display, self.path, self._default_name, self.overrides)

    def validate(self):
        """Every problem of the case (a list of Problem; empty if it is valid)."""
        texts = _core.case_problems(self.text, self.display, self._default_name, self.overrides)
        return [Problem(t, self.display) for t in texts]

    def warnings(self):
        """The design warnings of `microgrid validate` (switching ripple, LC resonance, the
        step against t_di), as text. InputError if the case is not valid."""
        return list(
            _core.case_warnings(self.text, self.display, self._default_name, self.overrides))

    def as_run(self):
        """The case as it would run: text format with every default filled in and the
        overrides applied (what a run's case.pbtxt holds)."""
        return _core.case_as_run(self.text, self.display, self._default_name, self.overrides)

    def __repr__(self):
        return "Case(%s%s)" % (self.display, ", %d overrides" % len(self.overrides)
                               if self.overrides else "")


def load(path_or_text=None, overrides=None):
    """A Case from a .pbtxt file, from case text, or (None) the embedded default case.

    A str with a new line or a '{' in it is case text, any other str (or an os.PathLike) a file
    path. overrides: {path: value} or ["PATH=VALUE", ...], the --set paths. InputError for a
    file that cannot be read, a syntax error or a bad override."""
    if path_or_text is None:
        text, display, path, name = _core.default_case_text, "<default case>", "", "default"
    elif isinstance(path_or_text, os.PathLike) or (
            isinstance(path_or_text, str) and "\n" not in path_or_text and
            "{" not in path_or_text):
        path = os.fspath(path_or_text)
        text = _core.read_input_file(path)
        display = path
        name = os.path.splitext(os.path.basename(path))[0]
    elif isinstance(path_or_text, str):
        text, display, path, name = path_or_text, "<text>", "<text>", "case"
    else:
        raise TypeError("load() takes a path, case text or None, not %s" %
                        type(path_or_text).__name__)
    ov = _override_list(overrides)
    _core.check_overrides(text, display, ov)
    return Case(text, display, path, name, ov)


class Result:
    """A finished run: status, summary (summary.json as a dict), the recorded channels.

    result.t and result[column] are read-only numpy arrays over the run's memory (no copy);
    columns are waveforms.csv's ("inv1_uo_a_V"). to_pandas() gives them as one DataFrame."""

    def __init__(self, core):
        self._core = core
        self.summary = json.loads(core.summary_text)

    @property
    def status(self):
        """"ok", "failed", "diverged" or "interrupted" (summary.json's status)."""
        return self.summary["status"]

    @property
    def ok(self):
        return self._core.exit_code == 0

    @property
    def exit_code(self):
        """The command line's exit code: 0, 1 (failed), 128 + the signal (interrupted)."""
        return self._core.exit_code

    @property
    def error(self):
        return self._core.error

    @property
    def out_dir(self):
        """Where the outputs were written ("" if the run wrote none)."""
        return self._core.out_dir

    @property
    def columns(self):
        return list(self._core.columns)

    @property
    def t(self):
        """[s] the recorded times (every solver.record_every steps)."""
        return self._core.t

    def __getitem__(self, column):
        if column == "t_s":
            return self._core.t
        try:
            return self._core.column(column)
        except InputError as e:  # its message lists the close names
            raise KeyError(str(e)) from None

    def __contains__(self, column):
        return column == "t_s" or column in self._core.columns

    def to_pandas(self):
        """The recorded channels as a pandas DataFrame with a t_s column first (python3-pandas)."""
        import pandas
        data = {"t_s": self._core.t}
        for c in self._core.columns:
            data[c] = self._core.column(c)
        return pandas.DataFrame(data)

    def __repr__(self):
        return "Result(%s, %s, %d rows, %d columns)" % (
            self.summary.get("case"), self.status, len(self.t), len(self.columns))


def _run_overrides(case, threads, record_every):
    ov = list(case.overrides)
    if threads is not None:
        ov.append("solver.threads=%d" % threads)
    if record_every is not None:
        ov.append("solver.record_every=%d" % record_every)
    return ov


def _event_args(event):
    """An event as (text, is_json) for the core: a dict of one action, or text format."""
    if isinstance(event, dict):
        return json.dumps(event), True
    if isinstance(event, str):
        return event, False
    raise TypeError("an event is a dict or text format, not %s" % type(event).__name__)


class Simulation:
    """A case built and started, advanced by run_until, acted on between steps.

    Between calls the simulation is at a step boundary: get() reads any probe now, and
    set_reference() and apply() act now, as an event of the case at this step would (so a
    loop closed from Python every N steps reproduces the same case with events, bit for bit).
    finish() writes the outputs (if out= was given) and returns the Result.

    threads, probes (replacing the case's), record_every: as run(). out: an output folder as
    `microgrid run --out` (the same rule; None writes nothing). quiet: no progress on stderr.
    """

    def __init__(self, case, threads=None, probes=None, record_every=None, out=None,
                 force=False, quiet=True, plot=False, from_snapshot=None):
        if not isinstance(case, Case):
            case = load(case)
        self.case = case
        self._core = _core.Simulation(
            case.text, case.display, case.path, case._default_name,
            _run_overrides(case, threads, record_every),
            None if probes is None else [str(p) for p in probes],
            "" if out is None else os.fspath(out), bool(force), bool(quiet), bool(plot),
            "" if from_snapshot is None else os.fspath(from_snapshot))
        self._result = None

    @property
    def t(self):
        """[s] the simulation's time now (step * dt)."""
        return self._core.t

    @property
    def dt(self):
        return self._core.dt

    @property
    def t_end(self):
        return self._core.t_end

    @property
    def step(self):
        return self._core.step

    @property
    def running(self):
        """True while the run can go on (not at its end, failed or diverged)."""
        return self._core.stepping

    @property
    def columns(self):
        """The recorded columns (waveforms.csv's)."""
        return list(self._core.columns)

    def run_until(self, t_s):
        """Steps to the step nearest t_s (at most t_end; InputError past it or before now).
        Returns running. The GIL is released while stepping; Ctrl-C raises KeyboardInterrupt
        with the simulation at a step boundary (run_until again goes on; finish() reports the
        run as interrupted)."""
        return self._core.run_until(float(t_s))

    def get(self, probe):
        """A probe's value now: "inv:inv1:uo:a" a float, "inv:inv1:uo" an array of a, b, c
        (case.proto Case.probes syntax). InputError naming the probe if it does not resolve."""
        values = self._core.get(probe)
        if len(values) == 1:
            return values[0][1]
        import numpy
        return numpy.array([v for _, v in values])

    def apply(self, event):
        """An event acting now: a dict of one action ({"load_off": "ld1"}, {"reference":
        {"inverter": "inv1", "v_rms_V": 55}}) or its text format (case.proto, message Event).
        InputError naming the event and the field if it is not valid (nothing acts)."""
        text, is_json = _event_args(event)
        self._core.apply(text, is_json)

    def set_reference(self, inverter, v_rms_V=None, f_Hz=None, phase_deg=None):
        """The inverter's voltage reference now: phase rms [V], frequency [Hz], phase of a
        [deg] (absolute, a jump); the ones left None stay."""
        ref = {"inverter": inverter}
        for key, v in (("v_rms_V", v_rms_V), ("f_Hz", f_Hz), ("phase_deg", phase_deg)):
            if v is not None:
                ref[key] = float(v)
        self.apply({"reference": ref})

    def finish(self):
        """Ends the run where it is (the rest is not simulated) and returns its Result; later
        calls return the same Result."""
        if self._result is None:
            self._result = Result(self._core.finish())
        return self._result


def run(case=None, threads=None, probes=None, record_every=None, out=None, force=False,
        quiet=True, plot=False, from_snapshot=None, overrides=None):
    """Runs a case (a Case, a path, case text, or None for the default case) to its end.

    threads: solver.threads (bit-identical results for any count). probes: the probes to
    record instead of the case's ("bus:b2:v", "inv:inv1:uo:a", ...). record_every:
    solver.record_every. out: an output folder (None writes nothing). overrides: more --set
    assignments after the case's own. Returns a Result (a run that failed too: see status);
    InputError for invalid input. Ctrl-C: KeyboardInterrupt whose .result is the partial Result.
    """
    if not isinstance(case, Case):
        case = load(case)
    if overrides:
        case = case.copy()
        case.overrides += _override_list(overrides)
    sim = Simulation(case, threads=threads, probes=probes, record_every=record_every, out=out,
                     force=force, quiet=quiet, plot=plot, from_snapshot=from_snapshot)
    try:
        sim.run_until(sim.t_end)
    except KeyboardInterrupt as e:
        e.result = sim.finish()
        raise
    return sim.finish()


def _cell(text):
    """A sweep.csv cell as a number, a bool, None (empty) or the text."""
    if text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    try:
        return float(text)
    except ValueError:
        return text


def _read_table(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    out = []
    for r in rows:
        row = {}
        for k, v in r.items():
            row[k] = int(v) if k == "case" else (v if k in ("dir", "status") else _cell(v))
        out.append(row)
    return out


def sweep(sweep_file_or_dict, jobs=None, out=None, force=False, quiet=True, plot=False,
          as_pandas=False, base_folder="."):
    """Runs a sweep (a sweep .pbtxt file, or a dict of sweep.proto's fields) and returns its
    table, sweep.csv: a list of dicts (one per case: case, dir, the axes' values, status and the
    metrics; numbers as floats), or a pandas DataFrame with as_pandas.

    jobs: cases at once (None: as many as the cores take). out: the output folder (default
    out/<sweep name>, as the command line). A dict's base_case and snapshot are relative to
    base_folder. Ctrl-C: KeyboardInterrupt whose .result is the table so far (cases not
    started "not_run")."""
    if isinstance(sweep_file_or_dict, dict):
        path, js = None, json.dumps(sweep_file_or_dict)
    else:
        path, js = os.fspath(sweep_file_or_dict), None
    try:
        r = _core.run_sweep(path, js, os.fspath(base_folder),
                            None if out is None else os.fspath(out),
                            0 if jobs is None else int(jobs), bool(force), bool(quiet),
                            bool(plot))
    except KeyboardInterrupt as e:
        table = os.path.join(getattr(e, "out_dir", ""), "sweep.csv")
        e.result = _read_table(table) if os.path.exists(table) else []
        raise
    rows = _read_table(os.path.join(r.out_dir, "sweep.csv"))
    if as_pandas:
        import pandas
        return pandas.DataFrame(rows)
    return rows
