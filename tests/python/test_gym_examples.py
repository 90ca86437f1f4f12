"""The examples on the Gymnasium environment: the numpy Q-learning one runs (briefly); the stable-baselines3 one,
which needs torch and is not run here, at least compiles."""

import os
import py_compile
import subprocess
import sys

from conftest import ROOT


def test_numpy_q_learning_example_runs():
    r = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "gym_q_learning.py"), "--episodes", "3", "--cycle", "hwfet"],
        capture_output=True, text=True, timeout=300, env={**os.environ, "PYTHONPATH": ""},
    )
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0].split()[:2] == ["episode", "return"]
    assert [ln.split()[0] for ln in lines[1:4]] == ["1", "2", "3"]
    table = [ln for ln in lines if "mpg" in ln and "(" in ln]
    assert len(table) == 3 and any("ECMS" in ln for ln in table), r.stdout


def test_stable_baselines3_example_compiles():
    py_compile.compile(str(ROOT / "examples" / "gym_sb3.py"), doraise=True)
