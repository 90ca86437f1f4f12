"""Shared fixtures of the FMU test harness: where the FMUs are, how to unzip and instantiate them with a logger that
keeps the messages, and the shipped drive cycles."""

import csv
import os
import pathlib
import shutil
import subprocess
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi1 import calloc, free

ROOT = pathlib.Path(os.environ.get("HEVSIM_ROOT", pathlib.Path(__file__).resolve().parents[2]))
FMU_DIR = pathlib.Path(os.environ.get("HEVSIM_FMU_DIR", ROOT / "target" / "fmu"))

# The deep-RL smoke test needs tests/python/requirements-rl.txt (torch), which `cargo xtask test --rl` installs and
# then sets HEVSIM_RL=1: without it the file is not collected at all (rather than collected and skipped).
collect_ignore = [] if os.environ.get("HEVSIM_RL") == "1" else ["test_deep_rl_smoke.py"]


def fmu_path(name):
    p = FMU_DIR / f"{name}.fmu"
    if not p.exists():
        pytest.fail(f"{p} is missing: build it with `cargo xtask fmus`")
    return p


@pytest.fixture(scope="session")
def plant_fmu():
    return fmu_path("HevPlant")


@pytest.fixture(scope="session")
def controller_fmu():
    return fmu_path("HevController")


def read_cycle(name):
    with open(ROOT / "data" / "cycles" / f"{name}.csv") as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r["time_s"]) for r in rows])
    v = np.array([float(r["speed_mps"]) for r in rows])
    return t, v


class Logged:
    """Log messages of one instance: (status, category, message)."""

    def __init__(self):
        self.messages = []

    def text(self):
        return "\n".join(m[2] for m in self.messages)


def callbacks(logged):
    def log(env, instance, status, category, message):
        logged.messages.append((status, category.decode(), message.decode()))

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(log)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    cb._keep = log  # keep the Python function alive as long as the struct
    return cb


class InstantiateError(Exception):
    """fmi2Instantiate returned NULL; the message is what the FMU logged."""


class Instance:
    """An FMU2Slave with its own unzip folder, variable names and log."""

    def __init__(self, fmu, tmp_path, name="inst", guid=None, unzip=None):
        self.md = read_model_description(str(fmu))
        self.dir = unzip or tmp_path / f"unzip-{name}"
        if unzip is None:
            with zipfile.ZipFile(fmu) as z:
                z.extractall(self.dir)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.type = {v.name: v.type for v in self.md.modelVariables}
        self.log = Logged()
        self._cb = callbacks(self.log)
        self.slave = FMU2Slave(
            guid=guid or self.md.guid,
            unzipDirectory=str(self.dir),
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        try:
            self.slave.instantiate(callbacks=self._cb, loggingOn=False)
        except Exception as e:
            raise InstantiateError(self.log.text()) from e

    def init(self, start_values=None, stop=None):
        s = self.slave
        s.setupExperiment(startTime=0.0, stopTime=stop)
        s.enterInitializationMode()
        for k, v in (start_values or {}).items():
            self.set(k, v)
        s.exitInitializationMode()

    def set(self, name, value):
        t, r = self.type[name], [self.vr[name]]
        if t == "Real":
            self.slave.setReal(r, [float(value)])
        elif t == "Integer":
            self.slave.setInteger(r, [int(value)])
        elif t == "Boolean":
            self.slave.setBoolean(r, [bool(value)])
        else:
            self.slave.setString(r, [str(value)])

    def get(self, name):
        t, r = self.type[name], [self.vr[name]]
        if t == "Real":
            return self.slave.getReal(r)[0]
        if t == "Integer":
            return self.slave.getInteger(r)[0]
        if t == "Boolean":
            return self.slave.getBoolean(r)[0]
        return self.slave.getString(r)[0].decode()

    def close(self):
        try:
            self.slave.terminate()
        except Exception:
            pass
        self.slave.freeInstance()


def run_cargo_example(package, example, *args):
    """Runs a Rust example of the workspace (release build) and returns its stdout."""
    cmd = ["cargo", "run", "--quiet", "--release", "-p", package, "--example", example, "--", *map(str, args)]
    return subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True).stdout


def copy_fmu_without(fmu, tmp_path, drop=None, replace=None):
    """A copy of `fmu` with the entry `drop` removed, or with `replace` = (name, bytes) substituted."""
    out = tmp_path / f"modified-{fmu.name}"
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(out, "w") as zout:
        for item in zin.infolist():
            if item.filename == drop:
                continue
            data = zin.read(item.filename)
            if replace and item.filename == replace[0]:
                data = replace[1]
            zout.writestr(item, data)
    return out


def assert_fmutool_clean(fmu):
    """`fmutool -input FMU -check`: both its conformity and its semantic checks pass, nothing logged above INFO."""
    exe = pathlib.Path(os.sys.executable).parent / "fmutool"
    r = subprocess.run([str(exe), "-input", str(fmu), "-check"], capture_output=True, text=True)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    levels = [line.split("|", 1)[0].strip() for line in out.splitlines() if "|" in line]
    assert all(lv == "INFO" for lv in levels), out
    assert "seems to be compliant with FMI-2.0" in out, out
    assert "No semantic error" in out, out
