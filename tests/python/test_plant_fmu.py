"""HevPlant.fmu in fmpy and fmu-manipulation-toolbox: validity, a whole UDDS run equal to the Rust-side run, and bad
input answered with an error and a message, never a crash."""

import math
import subprocess

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from conftest import ROOT, Instance, InstantiateError, copy_fmu_without, read_cycle, run_cargo_example

OUTPUTS = ["vehicle_speed", "torque_demand", "soc", "fuel_rate", "battery_power", "engine_torque", "engine_speed",
           "em_torque", "em_speed", "gear", "fuel_mass", "distance"]


def test_validate_fmu_reports_no_problems(plant_fmu):
    assert validate_fmu(str(plant_fmu)) == []


def test_fmutool_check_is_clean(plant_fmu):
    r = subprocess.run([str(ROOT / ".venv" / "bin" / "fmutool"), "-input", str(plant_fmu), "-check"],
                       capture_output=True, text=True)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    bad = [l for l in out.splitlines() if "ERROR" in l.upper() or "WARNING" in l.upper()]
    assert not bad, out


def udds_input():
    t, v = read_cycle("udds")
    sig = np.zeros(len(t), dtype=[("time", np.float64), ("speed_ref", np.float64)])
    sig["time"], sig["speed_ref"] = t, v
    return sig, t[-1]


def test_simulate_fmu_udds_matches_the_rust_plant(plant_fmu):
    sig, stop = udds_input()
    res = simulate_fmu(str(plant_fmu), stop_time=stop, step_size=1.0, output_interval=1.0, input=sig,
                       start_values={"em_torque_cmd": 20.0}, set_input_derivatives=True, output=OUTPUTS)
    assert len(res) == len(sig)
    assert res["time"][-1] == pytest.approx(stop)
    # The same plant called directly in Rust (no FMI), same inputs: powertrain/examples/plant_trajectory.rs.
    text = run_cargo_example("hevsim-powertrain", "plant_trajectory", "udds", 20.0)
    lines = text.strip().splitlines()
    header = lines[0].split(",")
    ref = np.array([[float(x) for x in l.split(",")] for l in lines[1:]])
    assert ref.shape[0] == len(res)
    for name in OUTPUTS:
        col = ref[:, header.index(name)]
        np.testing.assert_allclose(res[name], col, rtol=1e-9, atol=1e-9, err_msg=name)
    # And it drove the cycle: close tracking, fuel used, SOC inside the window.
    err = np.abs(res["vehicle_speed"] - sig["speed_ref"])
    assert np.mean(err < 2 * 0.44704) > 0.99
    assert res["fuel_mass"][-1] > 100
    assert 0.3 <= res["soc"].min() and res["soc"].max() <= 0.9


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
