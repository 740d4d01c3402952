"""docs/python.md's example runs, and its figures are the ones the page quotes."""
import json
import os
import subprocess
import sys

from conftest import BUILD_DIR, source


def test_the_example_reproduces_its_figures(tmp_path):
    env = dict(os.environ, PYTHONPATH=os.path.join(BUILD_DIR, "python"))
    p = subprocess.run([sys.executable, source("docs", "python_example.py"), str(tmp_path)],
                       env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    with open(tmp_path / "figures.json") as f:
        got = json.load(f)
    with open(source("docs", "python_example_figures.json")) as f:
        expected = json.load(f)
    assert got == expected  # bit for bit: the run is deterministic
    png = (tmp_path / "python_example.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20000
    # The loop closed from Python reached its target within 0.1 V.
    assert abs(got["loop.rms_last_V"] - 110.0) < 0.1
