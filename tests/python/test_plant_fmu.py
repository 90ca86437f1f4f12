"""HevPlant.fmu in fmpy and fmu-manipulation-toolbox: validity, a whole UDDS run equal to the Rust-side run, and bad
input answered with an error and a message, never a crash."""

import math
import subprocess

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from conftest import ROOT, Instance, assert_fmutool_clean, InstantiateError, copy_fmu_without, read_cycle, run_cargo_example

OUTPUTS = ["vehicle_speed", "torque_demand", "soc", "fuel_rate", "battery_power", "engine_torque", "engine_speed",
           "em_torque", "em_speed", "gear", "fuel_mass", "distance"]


def test_validate_fmu_reports_no_problems(plant_fmu):
    assert validate_fmu(str(plant_fmu)) == []


def test_fmutool_check_is_clean(plant_fmu):
    assert_fmutool_clean(plant_fmu)


def rust_trajectory(mode, em):
    """The same plant called directly in Rust (no FMI): powertrain/examples/plant_trajectory.rs."""
    lines = run_cargo_example("hevsim-powertrain", "plant_trajectory", "udds", em, mode).strip().splitlines()
    header = lines[0].split(",")
    ref = np.array([[float(x) for x in l.split(",")] for l in lines[1:]])
    return {name: ref[:, header.index(name)] for name in header}


def assert_same_trajectory(res, ref):
    assert len(res) == len(ref["time"])
    for name in OUTPUTS:
        np.testing.assert_allclose(res[name], ref[name], rtol=1e-9, atol=1e-9, err_msg=name)


def test_simulate_fmu_udds_matches_the_rust_plant(plant_fmu):
    """simulate_fmu with the reference a master without input derivatives should feed: the value at the end of
    each step. (fmpy 0.3.32's set_input_derivatives=True cannot be used: it fails for FMUs with other than nine
    continuous inputs, and it would give the slope of the segment before t.)"""
    t, v = read_cycle("udds")
    sig = np.zeros(len(t), dtype=[("time", np.float64), ("speed_ref", np.float64), ("em_torque_cmd", np.float64)])
    sig["time"], sig["em_torque_cmd"] = t, 20.0
    sig["speed_ref"][:-1], sig["speed_ref"][-1] = v[1:], v[-1]
    res = simulate_fmu(str(plant_fmu), stop_time=t[-1], step_size=1.0, output_interval=1.0, input=sig, output=OUTPUTS)
    assert res["time"][-1] == pytest.approx(t[-1])
    assert_same_trajectory(res, rust_trajectory("end", 20.0))
    # It drove the cycle: close tracking, fuel used, SOC inside the window.
    assert np.mean(np.abs(res["vehicle_speed"] - v) < 2 * 0.44704) > 0.99
    assert res["fuel_mass"][-1] > 100
    assert 0.3 <= res["soc"].min() and res["soc"].max() <= 0.9


def test_input_derivatives_loop_matches_the_rust_plant(plant_fmu, tmp_path):
    """A plain FMU2Slave loop that gives the reference at t with its slope over the step (canInterpolateInputs)."""
    t, v = read_cycle("udds")
    fmu = Instance(plant_fmu, tmp_path)
    fmu.init()
    rows = [[0.0] + [fmu.get(n) for n in OUTPUTS]]
    for k in range(len(t) - 1):
        fmu.set("speed_ref", v[k])
        fmu.slave.setRealInputDerivatives([fmu.vr["speed_ref"]], [1], [(v[k + 1] - v[k]) / (t[k + 1] - t[k])])
        fmu.set("em_torque_cmd", 20.0)
        fmu.slave.doStep(t[k], t[k + 1] - t[k])
        rows.append([t[k + 1]] + [fmu.get(n) for n in OUTPUTS])
    fmu.close()
    res = np.array([tuple(r) for r in rows], dtype=[("time", np.float64)] + [(n, np.float64) for n in OUTPUTS])
    ref = rust_trajectory("slope", 20.0)
    assert_same_trajectory(res, ref)
    assert np.mean(np.abs(res["vehicle_speed"] - v) < 2 * 0.44704) > 0.99


def test_nan_input_is_an_error_not_a_crash(plant_fmu, tmp_path):
    fmu = Instance(plant_fmu, tmp_path)
    fmu.init()
    with pytest.raises(FMICallException):
        fmu.set("em_torque_cmd", math.nan)
    assert "em_torque_cmd" in fmu.log.text() and "not finite" in fmu.log.text()
    with pytest.raises(FMICallException):
        fmu.set("speed_ref", math.inf)
    fmu.slave.doStep(0.0, 1.0)  # still usable
    fmu.close()


def test_parameter_after_initialization_is_an_error(plant_fmu, tmp_path):
    fmu = Instance(plant_fmu, tmp_path)
    fmu.init()
    with pytest.raises(FMICallException):
        fmu.set("mass", 2000.0)
    assert "mass" in fmu.log.text() and "cannot be set" in fmu.log.text()
    fmu.close()


def test_wrong_guid_is_refused_with_a_message(plant_fmu, tmp_path):
    with pytest.raises(InstantiateError, match="does not match"):
        Instance(plant_fmu, tmp_path, guid="{00000000-0000-0000-0000-000000000000}")


@pytest.mark.parametrize("entry", ["resources/engine_fuel_map_grid.csv", "resources/em_efficiency_map.csv"])
def test_missing_resource_names_the_file(plant_fmu, tmp_path, entry):
    broken = copy_fmu_without(plant_fmu, tmp_path, drop=entry)
    with pytest.raises(InstantiateError, match=entry.split("/")[1]):
        Instance(broken, tmp_path, name="broken")


def test_corrupt_resource_names_the_file(plant_fmu, tmp_path):
    broken = copy_fmu_without(plant_fmu, tmp_path, replace=("resources/battery_cell.csv", b"soc,ocv_v\n0.1,abc\n"))
    with pytest.raises(InstantiateError, match="battery_cell.csv"):
        Instance(broken, tmp_path, name="corrupt")


def drive(fmu, speeds, em):
    out = []
    for k, v in enumerate(speeds):
        fmu.set("speed_ref", v)
        fmu.set("em_torque_cmd", em)
        fmu.slave.doStep(float(k), 1.0)
        out.append([fmu.get(n) for n in ("vehicle_speed", "soc", "fuel_mass")])
    return out


def test_two_instances_do_not_influence_each_other(plant_fmu, tmp_path):
    _, v = read_cycle("udds")
    speeds = v[1:200]
    alone_a = Instance(plant_fmu, tmp_path, name="a")
    alone_a.init()
    ref_a = drive(alone_a, speeds, 50.0)
    alone_a.close()
    a = Instance(plant_fmu, tmp_path, name="a2", unzip=tmp_path / "unzip-a")
    b = Instance(plant_fmu, tmp_path, name="b2", unzip=tmp_path / "unzip-a")
    a.init()
    b.init({"soc_init": 0.4, "mass": 1800.0})
    res_a, res_b = [], []
    for k, s in enumerate(speeds):
        for fmu, em, res in ((a, 50.0, res_a), (b, -30.0, res_b)):
            fmu.set("speed_ref", s)
            fmu.set("em_torque_cmd", em)
            fmu.slave.doStep(float(k), 1.0)
            res.append([fmu.get(n) for n in ("vehicle_speed", "soc", "fuel_mass")])
    assert res_a == ref_a
    assert res_b != res_a
    a.close()
    b.close()


def test_fmu_state_round_trips(plant_fmu, tmp_path):
    _, v = read_cycle("udds")
    fmu = Instance(plant_fmu, tmp_path)
    fmu.init()
    drive(fmu, v[:100], 30.0)
    state = fmu.slave.getFMUstate()
    later = drive_from(fmu, v[100:150], 30.0, 100)
    fmu.slave.setFMUstate(state)
    again = drive_from(fmu, v[100:150], 30.0, 100)
    assert again == later
    blob = fmu.slave.serializeFMUstate(state)
    other = Instance(plant_fmu, tmp_path, name="other", unzip=fmu.dir)
    other.init()
    st2 = other.slave.deSerializeFMUstate(blob)
    other.slave.setFMUstate(st2)
    assert drive_from(other, v[100:150], 30.0, 100) == later
    fmu.slave.freeFMUstate(state)
    other.slave.freeFMUstate(st2)
    fmu.close()
    other.close()


def drive_from(fmu, speeds, em, t0):
    out = []
    for k, v in enumerate(speeds):
        fmu.set("speed_ref", v)
        fmu.set("em_torque_cmd", em)
        fmu.slave.doStep(float(t0 + k), 1.0)
        out.append([fmu.get(n) for n in ("vehicle_speed", "soc", "fuel_mass", "gear")])
    return out
