"""The Gymnasium environment `hevsim.HevEnv`: the checker for every action space, seeded resets, the episode's
info, and bad arguments raising a Python exception that names the argument and its value."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hevsim

ALL_FEATURES = ("vehicle_speed", "torque_demand", "soc", "acceleration", "engine_on", "gear")


@pytest.mark.parametrize("action_space", ["paper", "learning", "continuous"])
@pytest.mark.parametrize("reward", ["paper", "learning"])
def test_check_env_passes(action_space, reward):
    # a physical Box action draws Gymnasium's advice to normalise, which normalize=True follows
    env = hevsim.HevEnv(
        "hwfet", action_space=action_space, reward=reward, observation=ALL_FEATURES,
        normalize=action_space == "continuous",
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=True)


def test_spaces_are_the_documented_ones():
    env = hevsim.HevEnv("udds")
    assert env.action_space == gym.spaces.Discrete(20)
    assert env.torques[0] == -100.0 and env.torques[-1] == 250.0 and len(env.torques) == 20
    assert env.feature_names == ("vehicle_speed", "torque_demand", "soc")
    assert env.units == ("m/s", "N.m", "1")
    # finite, physical bounds: the vehicle's top speed, full accelerator, the SOC window (docs/python.md)
    top = env.spec_info["top_speed"]
    assert list(env.observation_space.low) == [0.0, 0.0, 0.3]
    assert list(env.observation_space.high) == [top, 400.0, 0.9]
    assert 36.5 < top < 100 and top == math.ceil(top)
    learning = hevsim.HevEnv("udds", action_space="learning")
    assert learning.action_space == gym.spaces.Discrete(36) and learning.torques[10] == 0.0
    box = hevsim.HevEnv("udds", action_space="continuous", torque_range=(-50, 100))
    assert box.action_space.shape == (1,) and box.action_space.low[0] == -50 and box.action_space.high[0] == 100
    full = hevsim.HevEnv("udds", observation=ALL_FEATURES, params={"torque_ref": 300, "soc_max": 0.8})
    lo, hi = full.spec_info["acceleration_range"]
    assert list(full.observation_space.high)[1:] == [300.0, 0.8, hi, 1.0, 4.0]
    assert list(full.observation_space.low)[3:] == [lo, 0.0, 1.0] and -15 < lo < -5 and 5 < hi < 10


def test_gym_make_with_parameters():
    env = gym.make("hevsim/Hev-v0", cycle="hwfet", params={"mass": 1500, "arbitration": "follow"})
    obs, _ = env.reset(seed=0)
    assert obs.shape == (3,) and obs[2] == 0.6
    obs, r, term, trunc, info = env.step(9)
    assert not term and not trunc and 0.0 < r <= 1.01 and info["em_torque_cmd"] == pytest.approx(65.78947368421052)


def drive(env, actions):
    rows = []
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        rows.append(np.concatenate([obs, [r]]))
        if term:
            break
    return np.array(rows), info


def test_an_episode_ends_at_the_cycle_end_with_the_episode_figures():
    env = hevsim.HevEnv("hwfet", observation=ALL_FEATURES)
    env.reset(seed=0)
    rng = np.random.default_rng(5)
    rows, info = drive(env, rng.integers(0, 20, size=10_000))
    assert len(rows) == 765  # HWFET: 765 s at 1 s per step
    ep = info["episode"]
    for k in ("fuel_g", "battery_energy_j", "battery_terminal_energy_j", "trace_followed", "corrected_mpg", "mpg",
              "nec_fraction", "soc_initial", "soc_final", "distance_m", "episode_return"):
        assert k in info and k in ep, k
    assert ep["steps"] == 765 and ep["soc_initial"] == 0.6 and ep["trace_followed"] is True
    assert ep["fuel_g"] > 0 and 16_000 < ep["distance_m"] < 17_000
    assert ep["episode_return"] == pytest.approx(rows[:, -1].sum(), rel=1e-12)
    assert ep["soc_final"] == rows[-1, 2]
    # the battery energy has the sign of the SOC change
    assert np.sign(ep["battery_energy_j"]) == np.sign(ep["soc_initial"] - ep["soc_final"])
    # acceleration, engine_on and gear are consistent with the speeds
    assert np.allclose(rows[1:, 3], np.diff(rows[:, 0]))
    assert set(np.unique(rows[:, 4])) <= {0.0, 1.0} and set(np.unique(rows[:, 5])) <= {1.0, 2.0, 3.0, 4.0}
    with pytest.raises(ValueError, match="call reset"):
        env.step(0)


def test_rewards_follow_the_configuration():
    def m_bat(p):
        # eq. 26 with S = 3, eta = 0.95 and the plant's fuel heating value
        return (3 / 0.95 if p > 0 else 3 * 0.95) * p / 42.6e6

    paper = hevsim.HevEnv("hwfet")
    learning = hevsim.HevEnv("hwfet", reward="learning")
    paper.reset()
    learning.reset()
    for a in [9, 3, 15, 19, 0, 12, 12, 12]:
        _, rp, _, _, ip = paper.step(a)
        obs, rl, _, _, il = learning.step(a)
        assert ip["fuel_rate"] == il["fuel_rate"] and ip["battery_power"] == il["battery_power"]
        m = ip["fuel_rate"] * 1e-3 + m_bat(ip["battery_power"])
        # the paper's eq. 28: offset 1; the learning configuration: offset 0.020 kg and 3e-5 kg per metre
        assert rp == pytest.approx(1.0 - m, rel=1e-12, abs=1e-15)
        assert rl == pytest.approx(0.020 - m + 3e-5 * obs[0], rel=1e-12, abs=1e-15)


def test_seeded_resets_are_deterministic():
    def episode(seed):
        env = hevsim.HevEnv("hwfet", soc_init_spread=0.05, observation=ALL_FEATURES)
        obs0, info = env.reset(seed=seed)
        acts = np.random.default_rng(seed).integers(0, 20, size=765)
        rows, _ = drive(env, acts)
        return obs0, info["soc_init"], rows

    a, b, c = episode(11), episode(11), episode(12)
    assert np.array_equal(a[0], b[0]) and a[1] == b[1] and np.array_equal(a[2], b[2])
    assert a[1] != c[1] and abs(a[1] - 0.6) <= 0.05 and abs(c[1] - 0.6) <= 0.05
    # reset options override the draw; a second reset without a seed continues the generator
    env = hevsim.HevEnv("hwfet", soc_init_spread=0.05)
    obs, info = env.reset(seed=1, options={"soc_init": 0.7})
    assert obs[2] == 0.7 and info["soc_init"] == 0.7
    _, i1 = env.reset()
    _, i2 = env.reset()
    assert i1["soc_init"] != i2["soc_init"]
    # with no spread, every reset starts at the parameter's SOC
    plain = hevsim.HevEnv("hwfet", params={"soc_init": 0.5})
    assert plain.reset(seed=3)[0][2] == 0.5 and plain.reset(seed=4)[0][2] == 0.5


def test_any_cycle_from_a_csv(tmp_path):
    p = tmp_path / "ramp.csv"
    p.write_text("time_s,speed_mps\n0,0\n10,10\n20,10\n30,0\n")
    env = hevsim.HevEnv(str(p), action_space="continuous")
    env.reset()
    rows, info = drive(env, [np.array([20.0])] * 100)
    assert len(rows) == 30 and info["trace_followed"] is True and rows[15, 0] == pytest.approx(10.0, abs=0.5)
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,speed_mps\n0,0\n1,x\n")
    with pytest.raises(ValueError, match="bad.csv"):
        hevsim.HevEnv(str(bad))


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(cycle="nocycle"), ["nocycle", "udds"]),
        (dict(params={"masss": 1500}), ["masss", "1500"]),
        (dict(params={"mass": 0}), ["mass", "0", "outside"]),
        (dict(params={"mass": float("nan")}), ["mass", "NaN"]),
        (dict(params={"arbitration": "always"}), ["arbitration", "always"]),
        (dict(params={"arbitration": 1}), ["arbitration", "1"]),
        (dict(params={"cells_series": 2.5}), ["cells_series", "2.5"]),
        (dict(params={"mass": "heavy"}), ["mass", "heavy"]),
        (dict(params={"mass": True}), ["mass", "True"]),
        (dict(params={"soc_min": 0.8, "soc_max": 0.5}), ["soc"]),
        (dict(action_space="box"), ["action_space", "box"]),
        (dict(reward="fast"), ["reward", "fast"]),
        (dict(observation=("vehicle_speed", "rpm")), ["rpm"]),
        (dict(action_space="continuous", torque_range=(10, -10)), ["torque_range", "10", "-10"]),
        (dict(action_space="paper", torque_range=(0, 10)), ["torque_range"]),
        (dict(soc_init_spread=-1), ["soc_init_spread", "-1"]),
        (dict(soc_init_spread="wide"), ["soc_init_spread", "wide"]),
        (dict(action_space="continuous", torque_range=(1,)), ["torque_range", "(1,)"]),
        (dict(action_space="continuous", torque_range=("a", 2)), ["torque_range", "a"]),
        (dict(params=[("mass", 1)]), ["params", "mass"]),
    ],
)
def test_bad_construction_arguments_name_the_argument_and_value(kwargs, words):
    with pytest.raises(ValueError) as e:
        hevsim.HevEnv(**kwargs)
    for w in words:
        assert w in str(e.value), (w, str(e.value))


@pytest.mark.parametrize(
    "action_space, action, words",
    [
        ("paper", 20, ["action 20", "0..19"]),
        ("paper", -1, ["action -1"]),
        ("paper", 2.5, ["action 2.5"]),
        ("paper", float("nan"), ["action NaN"]),
        ("paper", "3", ["action '3'"]),
        ("paper", [1, 2], ["shape (2,)"]),
        ("learning", 36, ["action 36", "0..35"]),
        ("continuous", np.array([251.0]), ["action 251", "[-100, 250]"]),
        ("continuous", np.array([np.nan]), ["action NaN"]),
        ("continuous", np.array([-np.inf]), ["action -inf"]),
    ],
)
def test_bad_actions_raise_and_leave_the_env_usable(action_space, action, words):
    env = hevsim.HevEnv("hwfet", action_space=action_space)
    env.reset()
    env.step(env.action_space.sample())
    with pytest.raises(ValueError) as e:
        env.step(action)
    for w in words:
        assert w in str(e.value), (w, str(e.value))
    obs, *_ = env.step(env.action_space.sample())
    assert np.all(np.isfinite(obs))


def test_bad_reset_soc_is_named():
    env = hevsim.HevEnv("hwfet")
    with pytest.raises(ValueError, match="soc_init: value 1.5"):
        env.reset(options={"soc_init": 1.5})
    with pytest.raises(ValueError, match="soc_init: value 'full'"):
        env.reset(options={"soc_init": "full"})
    assert env.reset()[0][2] == 0.6


def test_parameter_names_are_the_plant_fmus():
    names = hevsim.parameter_names()
    for n in ("mass", "arbitration", "split", "em_no_load_loss", "cells_series", "gear_ratio_4", "substep"):
        assert n in names
    assert "speed_ref" not in names and "vehicle_speed" not in names


def test_an_env_can_move_between_threads():
    import threading

    env = hevsim.HevEnv("hwfet")
    env.reset()
    out = []
    t = threading.Thread(target=lambda: out.append(env.step(9)))
    t.start()
    t.join()
    assert len(out) == 1 and out[0][1] > 0
    assert env.step(9)[1] > 0  # and back
