"""The wheel of `cargo xtask wheel` is what a user without Rust installs: an abi3 wheel (one for every CPython from
3.9 on) that pip installs into a fresh virtual environment, with its dependencies (gymnasium, numpy) from the
package index as binaries only and no cargo or rustc on the PATH, and that runs a whole episode there giving the
same fuel, to the last bit, as the package built in place.

`cargo xtask test` builds the wheel and passes its path in HEVSIM_WHEEL; run alone, the test builds it."""

import json
import os
import pathlib
import subprocess
import sys
import zipfile

import gymnasium as gym
import pytest

from conftest import ROOT

import hevsim

EPISODE = """
import json, sys
import gymnasium as gym
import hevsim
env = gym.make("hevsim/Hev-udds-paper-paper-v0")
env.reset(seed=0)
k = 0
while True:
    _, _, term, trunc, info = env.step(k % 20)
    k += 1
    if term or trunc:
        break
print(json.dumps({"file": hevsim.__file__, "fuel_g": info["fuel_g"], "steps": k,
                  "trace_followed": info["trace_followed"], "python": sys.version}))
"""


@pytest.fixture(scope="module")
def wheel():
    given = os.environ.get("HEVSIM_WHEEL")
    if given:
        return pathlib.Path(given).resolve()
    out = subprocess.run(["cargo", "xtask", "wheel"], cwd=ROOT, check=True, capture_output=True, text=True)
    return pathlib.Path(out.stdout.strip().splitlines()[-1]).resolve()


def test_the_wheel_is_abi3_with_the_extension_and_no_sources(wheel):
    assert wheel.is_file() and "-cp39-abi3-" in wheel.name, wheel.name
    with zipfile.ZipFile(wheel) as z:
        names = z.namelist()
        meta = z.read(next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
    assert "hevsim/__init__.py" in names and "hevsim/render.py" in names
    assert any(n.startswith("hevsim/_core") and n.endswith(".so") for n in names), names
    assert not any(n.endswith(".rs") for n in names)
    assert "Requires-Dist: gymnasium" in meta and "Requires-Dist: numpy" in meta


def test_the_wheel_installs_without_rust_and_runs_an_episode(wheel, tmp_path):
    venv = tmp_path / "fresh"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = venv / "bin" / "python"
    env = {
        "PATH": f"{venv / 'bin'}:/usr/bin:/bin",
        "HOME": os.environ.get("HOME", str(tmp_path)),
        "PIP_DISABLE_PIP_VERSION_CHECK": "1",
    }
    for tool in ("cargo", "rustc"):
        assert subprocess.run(["sh", "-c", f"command -v {tool}"], env=env, capture_output=True).returncode != 0
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--only-binary", ":all:", str(wheel)],
                   env=env, check=True, cwd=tmp_path)
    r = subprocess.run([str(py), "-c", EPISODE], env=env, check=True, capture_output=True, text=True, cwd=tmp_path)
    got = json.loads(r.stdout.strip().splitlines()[-1])
    assert pathlib.Path(got["file"]).is_relative_to(venv), got["file"]
    assert got["steps"] == 1369 and got["trace_followed"] is True
    # the same episode with the package built in place
    here = gym.make("hevsim/Hev-udds-paper-paper-v0")
    here.reset(seed=0)
    k = 0
    while True:
        _, _, term, trunc, info = here.step(k % 20)
        k += 1
        if term or trunc:
            break
    assert got["fuel_g"] == info["fuel_g"]
    assert hevsim.__file__ != got["file"]
