"""The parts of examples/deep_rl.py that need no torch, in the default run: the charge-sustaining reward sums over an
episode to the SOC-priced fuel, the SOC price is the 0.30-corrected economy's, the scaled observation is bounded,
the demonstrations replay adaptive ECMS exactly, and their actions round an electric command up."""

import importlib.util
import math

import numpy as np
import pytest

import hevsim
from conftest import ROOT


@pytest.fixture(scope="module")
def deep_rl():
    spec = importlib.util.spec_from_file_location("deep_rl", ROOT / "examples" / "deep_rl.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def price(deep_rl):
    return deep_rl.soc_price(hevsim.charge_balanced(deep_rl.raw_env("udds"), "aecms"))


def test_soc_price_is_the_corrected_economys(deep_rl, price):
    # Another cycle's run: its 0.30 correction over its SOC change is the same price.
    cb = hevsim.charge_balanced(deep_rl.raw_env("hwfet"), "aecms")
    run = max(cb["runs"], key=lambda r: abs(r["soc_initial"] - r["soc_final"]))
    e = run["economy"]
    assert e["fuel_correction_g"] / (run["soc_initial"] - run["soc_final"]) == pytest.approx(price, rel=1e-3)


def test_episode_return_is_the_soc_priced_fuel(deep_rl, price):
    env = deep_rl.CorrectedFuelReward(deep_rl.raw_env("hwfet"), price, band_g=0.0)
    obs, _ = env.reset(options={"soc_init": 0.62})
    total, socs = 0.0, []
    rng = np.random.default_rng(0)
    while True:
        obs, r, term, _, info = env.step(int(rng.integers(0, env.action_space.n)))
        total += r
        socs.append(obs[2])
        if term:
            break
    assert math.isfinite(total)
    assert total == pytest.approx(-(info["fuel_g"] + price * (0.62 - info["soc_final"])), rel=1e-9)
    banded = deep_rl.CorrectedFuelReward(deep_rl.raw_env("hwfet"), price, band_g=20.0)
    banded.reset(options={"soc_init": 0.62})
    rng = np.random.default_rng(0)
    total_b = 0.0
    while True:
        _, r, term, _, _ = banded.step(int(rng.integers(0, env.action_space.n)))
        total_b += r
        if term:
            break
    assert total_b == pytest.approx(total - 20.0 * sum((s - 0.6) ** 2 for s in socs), rel=1e-9)


def test_scaled_observation_is_bounded(deep_rl):
    env = deep_rl.Scaled(deep_rl.raw_env("wltc"))
    obs, _ = env.reset(seed=0)
    seen = [obs]
    for _ in range(600):
        obs, *_ = env.step(15)
        seen.append(obs)
    seen = np.array(seen)
    assert env.observation_space.contains(seen[-1])
    assert np.all(np.abs(seen) <= 5.0) and np.abs(seen).max() > 0.5


def test_action_of_rounds_an_electric_command_up(deep_rl):
    t = np.arange(-100.0, 251.0, 10.0)
    assert t[deep_rl.action_of(t, 41.0, electric=True)] == 50.0
    assert t[deep_rl.action_of(t, 41.0, electric=False)] == 40.0
    assert t[deep_rl.action_of(t, 40.0, electric=True)] == 40.0
    assert t[deep_rl.action_of(t, -37.0, electric=True)] == -40.0
    assert t[deep_rl.action_of(t, 300.0, electric=True)] == 250.0


def test_demonstrations_replay_adaptive_ecms(deep_rl, price):
    demo = deep_rl.Demo(price, [0.6], 20.0)  # raises if the replay's fuel differs from the baseline's run
    assert demo.steps == 1369 and demo.dones[-1] == 1.0 and demo.dones[:-1].sum() == 0
    assert np.all(np.abs(demo.obs) <= 5.0)
    assert np.all((demo.actions >= 0) & (demo.actions < 36))
    g = demo.returns(0.0)
    assert np.allclose(g, demo.rewards)
    assert demo.returns(1.0)[0] == pytest.approx(demo.rewards.sum(), rel=1e-4)
