"""An action sequence replayed in `hevsim.HevEnv` gives the same run as the same EM commands through HevPlant.fmu
driven the way our master drives it (reference at the step start with its slope as input derivative, command
held over the step): fuel and SOC within 1e-9 relative at every step."""

import numpy as np
import pytest

import hevsim
from conftest import Instance, read_cycle


def fmu_run(plant_fmu, tmp_path, cycle, commands, params):
    t, v = read_cycle(cycle)
    fmu = Instance(plant_fmu, tmp_path)
    fmu.init(params)
    fuel, soc = [], []
    for k, cmd in enumerate(commands):
        fmu.set("speed_ref", v[k])
        fmu.slave.setRealInputDerivatives([fmu.vr["speed_ref"]], [1], [(v[k + 1] - v[k]) / (t[k + 1] - t[k])])
        fmu.set("em_torque_cmd", cmd)
        fmu.slave.doStep(t[k], t[k + 1] - t[k])
        fuel.append(fmu.get("fuel_mass"))
        soc.append(fmu.get("soc"))
    fmu.close()
    return np.array(fuel), np.array(soc)


@pytest.mark.parametrize(
    "cycle, params",
    [
        ("udds", {}),
        ("hwfet", {"arbitration": "follow", "mass": 1500.0, "soc_init": 0.55}),
        ("udds", {"split": "paper", "em_no_load_loss": "none", "cells_series": 200}),
    ],
)
def test_env_and_fmu_give_the_same_fuel_and_soc(plant_fmu, tmp_path, cycle, params):
    env = hevsim.HevEnv(cycle, params=params, observation=("soc",))
    env.reset(seed=0)
    actions = np.random.default_rng(42).integers(0, 20, size=env.spec_info["steps"])
    soc, fuel = [], []
    for a in actions:
        obs, _, term, _, info = env.step(a)
        soc.append(obs[0])
        fuel.append(env.episode_info()["fuel_g"])
    assert term
    commands = env.torques[actions]
    fmu_fuel, fmu_soc = fmu_run(plant_fmu, tmp_path, cycle, commands, params)
    np.testing.assert_allclose(fuel, fmu_fuel, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(soc, fmu_soc, rtol=1e-9)
    assert info["fuel_g"] == pytest.approx(fmu_fuel[-1], rel=1e-9)
    assert info["soc_final"] == pytest.approx(fmu_soc[-1], rel=1e-9)
    assert fmu_fuel[-1] > 10.0


def test_a_baselines_commands_through_the_fmu(plant_fmu, tmp_path):
    """ECMS on the env, its commands replayed through the FMU: the same run."""
    env = hevsim.HevEnv("hwfet", action_space="continuous")
    run = hevsim.Baseline(env, "ecms").run()
    fuel, soc = fmu_run(plant_fmu, tmp_path, "hwfet", run["commands"], {})
    assert run["fuel_g"] == pytest.approx(fuel[-1], rel=1e-9)
    assert run["soc_final"] == pytest.approx(soc[-1], rel=1e-9)


@pytest.mark.parametrize("name, value", [("mass", 0.0), ("road_grade", 0.6), ("arbitration", "always")])
def test_parameter_errors_are_the_fmus(plant_fmu, tmp_path, name, value):
    """The env refuses a parameter value the FMU refuses, with the message the FMU logs."""
    with pytest.raises(ValueError) as e:
        hevsim.HevEnv("hwfet", params={name: value})
    fmu = Instance(plant_fmu, tmp_path)
    fmu.slave.setupExperiment(startTime=0.0)
    fmu.slave.enterInitializationMode()
    with pytest.raises(Exception):
        fmu.set(name, value)
    log = fmu.log.text()
    fmu.close()
    assert str(e.value) in log, (str(e.value), log)
