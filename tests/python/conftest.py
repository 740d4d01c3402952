"""Shared set-up of the Python module's tests (run by ctest: python/CMakeLists.txt)."""
import os
import subprocess

import pytest

SOURCE_DIR = os.environ.get("MG_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
BUILD_DIR = os.environ.get("MG_BUILD_DIR", os.path.join(SOURCE_DIR, "build"))
CLI = os.path.join(BUILD_DIR, "bin", "microgrid")


def source(*parts):
    return os.path.join(SOURCE_DIR, *parts)


def cli(*args, cwd=None):
    """Runs the microgrid command; returns (exit code, stdout, stderr)."""
    p = subprocess.run([CLI, *args], cwd=cwd, capture_output=True, text=True)
    return p.returncode, p.stdout, p.stderr


def without_wall_time(summary):
    s = dict(summary)
    s.pop("wall_s", None)
    s.pop("realtime_factor", None)
    return s


def paper_case_without_reference_events(t_end="0.32"):
    """The paper's scenario (cases/default.pbtxt) with its reference events removed, as text."""
    import microgrid
    text = microgrid._core.default_case_text
    lines = [l for l in text.splitlines() if not (l.startswith("events") and "reference {" in l)]
    assert len(lines) == len(text.splitlines()) - 2
    return microgrid.load("\n".join(lines) + "\n", overrides={"solver.t_end_s": t_end})


@pytest.fixture
def out(tmp_path):
    return tmp_path / "out"
