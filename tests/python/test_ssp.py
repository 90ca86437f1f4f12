"""HevSystem.ssp (`hevsim export-ssp`) run by fmpy's SSP master, against our master in the same step order.

fmpy 0.3.32's `fmpy.ssp.simulation.simulate_ssp` is not our master:

- Step order: Jacobi. At each communication point every component steps with the connector values of the previous
  transfer, then all connections are applied. The plant applies the command the controller decided one step
  earlier; the controller still sees the plant at t. Our master's default (Gauss-Seidel, controller first) applies
  the command over the same step, so we compare with `hevsim simulate --order jacobi`, which is also the order of
  `hevsim bench`'s `fmpy_delayed` loop (bench/peers.py), checked here too.
- Input handling: a system input is set at t on the system's connector but reaches the plant only through the
  transfer after the step, i.e. over the next step. To give the plant v(t + h) held over [t, t + h] (what our
  master feeds in Jacobi order; the plant's input derivatives are not used) the input function returns v(t + 2h).
  Over the first step the plant sees the connector's initial 0.0, which is v(h) on a cycle that starts at rest.
- Initial values: every connector starts at 0.0, so the controller's first observation is all zeros (SOC 0), not
  the plant's initial outputs. On a cycle that starts at rest this changes no command: the only difference is the
  learning update of that first transition, to a state (SOC 0) the run never visits again.
- Parameters: the parameter bindings of the .ssd are read but not applied; the parameter set must be passed
  (`parameter_set=read_ssv(...)`). Only Real, Integer and Boolean values can be set, so String parameters stay at
  their start values: the controller runs as its start values ask (strategy qlearning, warm start cold,
  learning train, seed 1), an exploration run on the cold table. Our master runs the same with
  `--learning train`.
- No final step: the components are terminated without the controller's inputs being set from the final plant
  outputs (this only affects the last transition's learning, not the fuel or SOC).
- The default experiment is not read: start, stop and step are passed.

With those accounted for the orders are the same, and fuel, distance and final SOC must be bit-equal.
"""

import json
import os
import pathlib
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import read_ssd, read_ssv

from conftest import FMU_DIR, ROOT, read_cycle

TARGET = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
HEVSIM = pathlib.Path(os.environ.get("HEVSIM_BIN", TARGET / "release" / "hevsim"))
SSD_NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
STEP = 1.0
# A parameter of each type the plant has, away from the defaults, so that the parameter set is seen to apply.
SETS = ["--set", "plant.mass=1600", "--set", "plant.cells_series=240"]


def hevsim(*args):
    if not HEVSIM.is_file():
        pytest.fail(f"{HEVSIM} is missing: build it with `cargo build --release -p hevsim`")
    env = dict(os.environ, HEVSIM_FMU_DIR=str(FMU_DIR))
    r = subprocess.run([str(HEVSIM), *map(str, args)], env=env, capture_output=True, text=True)
    assert r.returncode == 0, f"hevsim {' '.join(map(str, args))} failed:\n{r.stderr}\n{r.stdout}"
    return r


@pytest.fixture(scope="module")
def ssp(tmp_path_factory):
    out = tmp_path_factory.mktemp("ssp") / "HevSystem.ssp"
    hevsim("export-ssp", out, *SETS)
    return out


def summary(tmp_path, name, *args):
    out = tmp_path / name
    hevsim("simulate", "--out", out, *args)
    return json.loads((out / "summary.json").read_text())


def default_experiment(ssp):
    with zipfile.ZipFile(ssp) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    e = root.find("ssd:DefaultExperiment", SSD_NS)
    return float(e.get("startTime")), float(e.get("stopTime"))


def test_archive_holds_the_system(ssp):
    with zipfile.ZipFile(ssp) as z:
        names = set(z.namelist())
    assert {"SystemStructure.ssd", "resources/HevSystem.ssv", "resources/HevPlant.fmu",
            "resources/HevController.fmu"} <= names
    ssd = read_ssd(str(ssp))  # validates against the SSP 1.0 schema
    components = {c.name: c.source for c in ssd.system.elements}
    assert components == {"plant": "resources/HevPlant.fmu", "controller": "resources/HevController.fmu"}
    ps = read_ssv(str(ssp), resource="resources/HevSystem.ssv")  # validates too
    assert {(p.name, p.type, p.value) for p in ps.parameters} == {
        ("plant.mass", "Real", "1600"), ("plant.cells_series", "Integer", "240")}
    t = read_cycle("udds")[0]
    assert default_experiment(ssp) == (t[0], t[-1])


def test_our_reader_reads_it_back(ssp, tmp_path):
    """The archive as a system file runs the system it was written from: same FMUs, connections, parameters."""
    direct = summary(tmp_path, "direct", *SETS)
    back = summary(tmp_path, "back", "--system", ssp)
    for k in ["fuel_g", "soc_final", "distance_m", "steps"]:
        assert back[k] == direct[k], k
    assert back["plant"].endswith("HevPlant.fmu")
    # The parameter set applied: the default vehicle burns another amount.
    assert summary(tmp_path, "default")["fuel_g"] != direct["fuel_g"]


def test_fmpy_ssp_master_matches_ours_in_its_order(ssp, tmp_path):
    t, v = read_cycle("udds")
    start, stop = default_experiment(ssp)
    params = read_ssv(str(ssp), resource="resources/HevSystem.ssv")
    result = simulate_ssp(str(ssp), start_time=start, stop_time=stop, step_size=STEP, parameter_set=params,
                          input={"speed_ref": lambda time: float(np.interp(time + 2 * STEP, t, v))})
    assert len(result) == len(t) - 1
    last = result[-1]
    fmpy = {"fuel_g": float(last["plant.fuel_mass"]), "soc_final": float(last["plant.soc"]),
            "distance_m": float(last["plant.distance"])}

    ours = summary(tmp_path, "jacobi", "--system", ssp, "--order", "jacobi", "--learning", "train")
    assert ours["order"] == "jacobi" and ours["reference_feeding"] == "end_of_step"
    assert ours["run_kind"] == "exploration"
    for k, x in fmpy.items():
        assert ours[k] == x, f"{k}: fmpy's SSP master {x!r}, ours in its order {ours[k]!r}"

    # The comparison can fail: in our default order the same system burns another amount of fuel.
    gauss_seidel = summary(tmp_path, "gs", "--system", ssp, "--learning", "train")
    assert gauss_seidel["order"] == "gauss-seidel"
    assert abs(gauss_seidel["fuel_g"] - fmpy["fuel_g"]) > 0.1


def test_jacobi_order_is_the_bench_fmpy_delayed_loop(tmp_path):
    """`--order jacobi` is the order of bench/peers.py's fmpy_delayed loop (libcosim's): same bits."""
    sys.path.insert(0, str(ROOT / "bench"))
    import peers

    t, v = read_cycle("udds")
    for strategy in ["ecms", "qlearning"]:
        delayed = peers.run_fmpy(str(FMU_DIR / "HevPlant.fmu"), str(FMU_DIR / "HevController.fmu"), list(t),
                                 list(v), strategy, 1, True)
        ours = summary(tmp_path, strategy, "--order", "jacobi", "--strategy", strategy)
        for k in ["fuel_g", "soc_final", "distance_m"]:
            assert ours[k] == delayed[k], f"{strategy} {k}: fmpy_delayed {delayed[k]!r}, ours {ours[k]!r}"
