"""The environment as RL libraries use it: every registered id passes Gymnasium's checker without a single warning
(render check included), finite physical observation bounds, normalised observations and actions that map exactly
onto the physical command, `gymnasium.make_vec` backed by the native vector env (with its time limit), and the
`rgb_array` picture."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hevsim
from hevsim import render

ALL_FEATURES = ("vehicle_speed", "torque_demand", "soc", "acceleration", "engine_on", "gear")


def test_the_registered_ids():
    ids = set(hevsim.REGISTERED_IDS)
    assert "hevsim/Hev-v0" in ids and len(ids) == 1 + 3 * 3 * 2
    steps = {"udds": 1369, "hwfet": 765, "wltc": 1800}
    for cycle, n in steps.items():
        for actions in ("paper", "learning", "continuous"):
            for reward in ("paper", "learning"):
                spec = gym.spec(f"hevsim/Hev-{cycle}-{actions}-{reward}-v0")
                assert spec.max_episode_steps == n
                assert spec.kwargs["cycle"] == cycle and spec.kwargs["reward"] == reward
                assert spec.vector_entry_point == "hevsim:HevVectorEnv"
    env = gym.make("hevsim/Hev-hwfet-learning-paper-v0")
    assert env.action_space == gym.spaces.Discrete(36)
    env.reset(seed=0)
    for k in range(765):
        _, _, term, trunc, info = env.step(10)
    # the cycle's end terminates the episode; the time limit agrees with it
    assert term and info["steps"] == 765


@pytest.mark.parametrize("env_id", hevsim.REGISTERED_IDS)
def test_check_env_reports_no_warning(env_id):
    env = gym.make(env_id, render_mode="rgb_array").unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env)
    full = gym.make(env_id, observation=ALL_FEATURES).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(full, skip_render_check=True)


@pytest.mark.parametrize("cycle", ["udds", "hwfet", "wltc"])
def test_observations_stay_within_the_bounds(cycle):
    env = hevsim.HevEnv(cycle, action_space="continuous", torque_range=(-400, 400), observation=ALL_FEATURES)
    low, high = env.observation_space.low, env.observation_space.high
    assert np.all(np.isfinite(low)) and np.all(np.isfinite(high))
    obs, _ = env.reset(seed=1)
    rng = np.random.default_rng(0)
    seen = [obs]
    while True:
        obs, _, term, _, _ = env.step(rng.uniform(-400, 400, size=1))
        seen.append(obs)
        if term:
            break
    seen = np.array(seen)
    assert np.all(seen >= low) and np.all(seen <= high)
    # the speed bound is the vehicle's, above any of the cycles
    assert seen[:, 0].max() < high[0] and high[0] > 36.5


def test_normalised_observations_and_actions_round_trip_exactly():
    raw = hevsim.HevEnv("hwfet", action_space="continuous", observation=ALL_FEATURES)
    norm = hevsim.HevEnv("hwfet", action_space="continuous", observation=ALL_FEATURES, normalize=True)
    assert norm.action_space == gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float64)
    assert np.all(norm.observation_space.low == -1.0) and np.all(norm.observation_space.high == 1.0)
    # the ends and the middle of the action range are exactly the torque range's
    assert norm.torque_of(np.array([-1.0])) == -100.0 and norm.torque_of(np.array([1.0])) == 250.0
    assert norm.torque_of(0.0) == 75.0
    assert norm.action_of(-100.0)[0] == -1.0 and norm.action_of(250.0)[0] == 1.0
    rng = np.random.default_rng(4)
    for a in np.concatenate([rng.uniform(-1, 1, 200), np.linspace(-1, 1, 41)]):
        t = norm.torque_of(a)
        assert -100.0 <= t <= 250.0
        # torque -> action -> torque is the identity to the last bit, action -> torque -> action to one ulp
        assert norm.torque_of(norm.action_of(t)) == t
        assert abs(norm.action_of(t)[0] - a) <= np.spacing(1.0)
    r_obs, _ = raw.reset(seed=0)
    n_obs, _ = norm.reset(seed=0)
    assert np.allclose(norm.physical_observation(n_obs), r_obs, rtol=1e-15, atol=1e-13)
    for k in range(765):
        a = np.array([rng.uniform(-1, 1)])
        n_obs, n_r, n_term, _, n_info = norm.step(a)
        # the command the plant applied is exactly the mapped one, and the raw env given it runs identically
        assert n_info["em_torque_cmd"] == norm.torque_of(a)
        r_obs, r_r, r_term, _, _ = raw.step(np.array([n_info["em_torque_cmd"]]))
        assert n_r == r_r and n_term == r_term
        assert np.all(n_obs >= -1.0) and np.all(n_obs <= 1.0)
        assert np.allclose(norm.physical_observation(n_obs), r_obs, rtol=1e-14, atol=1e-12)
        if n_term:
            break
    assert n_term and n_info["fuel_g"] == raw.episode_info()["fuel_g"]
    with pytest.raises(ValueError, match=r"action 1.5.*\[-1, 1\]"):
        norm.reset()
        norm.step(np.array([1.5]))
    # a discrete space's actions are indices; normalize scales only the observations
    d = hevsim.HevEnv("udds", normalize=True)
    assert d.action_space == gym.spaces.Discrete(20)
    assert d.torque_of(19) == 250.0 and d.action_of(250.0) == 19
    with pytest.raises(ValueError, match="none of this action space's torques"):
        d.action_of(3.0)


def test_make_vec_is_the_native_vector_env():
    venv = gym.make_vec("hevsim/Hev-udds-continuous-learning-v0", num_envs=4)
    assert isinstance(venv, hevsim.HevVectorEnv)
    assert venv.normalize and venv.single_action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float64)
    assert venv.max_episode_steps == 1369
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (4, 3) and np.all(np.abs(obs) <= 1.0)
    single = gym.make("hevsim/Hev-udds-continuous-learning-v0").unwrapped
    s_obs, _ = single.reset(seed=0)
    assert np.array_equal(obs[0], s_obs)
    a = np.full((4, 1), 0.25)
    obs, rewards, term, trunc, _ = venv.step(a)
    s_obs, s_r, *_ = single.step(a[0])
    assert np.array_equal(obs[0], s_obs) and rewards[0] == s_r
    # any id, any kwargs: Hev-v0 vectorises too
    v2 = gym.make_vec("hevsim/Hev-v0", num_envs=2, cycle="hwfet", action_space="learning")
    assert isinstance(v2, hevsim.HevVectorEnv) and v2.single_action_space.n == 36


def test_the_vector_time_limit_truncates_and_autoresets():
    venv = hevsim.HevVectorEnv(2, "hwfet", max_episode_steps=10)
    venv.reset(seed=0)
    for k in range(10):
        obs, r, term, trunc, infos = venv.step(np.array([9, 9]))
    assert not term.any() and trunc.all() and infos["_fuel_g"].all() and infos["steps"][0] == 10
    obs, r, term, trunc, _ = venv.step(np.array([9, 9]))  # the autoreset step
    assert not trunc.any() and np.all(r == 0.0) and np.all(obs[:, 0] == 0.0) and np.all(obs[:, 2] == 0.6)
    for k in range(9):
        _, _, _, trunc, _ = venv.step(np.array([9, 9]))
        assert not trunc.any()
    _, _, _, trunc, _ = venv.step(np.array([9, 9]))
    assert trunc.all()
    # a limit the cycle reaches first changes nothing
    long = hevsim.HevVectorEnv(1, "hwfet", max_episode_steps=5000)
    long.reset()
    for k in range(765):
        _, _, term, trunc, _ = long.step(np.array([9]))
    assert term[0] and not trunc[0]
    with pytest.raises(ValueError, match="max_episode_steps: value 0"):
        hevsim.HevVectorEnv(1, "hwfet", max_episode_steps=0)


def test_rgb_array_render_draws_the_episode():
    env = gym.make("hevsim/Hev-udds-paper-paper-v0", render_mode="rgb_array")
    assert env.metadata["render_modes"] == ["rgb_array"]
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (render.HEIGHT, render.WIDTH, 3) and first.dtype == np.uint8
    for _ in range(300):
        env.step(15)
    mid = env.render()
    for _ in range(600):
        env.step(0)
    late = env.render()
    assert mid.shape == first.shape and not np.array_equal(first, mid) and not np.array_equal(mid, late)
    # the vehicle's speed (blue) and the SOC (green) are drawn further right as the episode goes on
    def rightmost(img, colour):
        cols = np.flatnonzero(np.all(img == colour, axis=2).any(axis=0))
        return cols.max() if len(cols) else -1

    assert rightmost(first, render.GREEN) < rightmost(mid, render.GREEN) < rightmost(late, render.GREEN)
    assert rightmost(mid, render.RED) > 0
    env.reset(seed=0)
    assert np.array_equal(env.render(), first)
    assert hevsim.HevEnv("udds").render() is None
    with pytest.raises(ValueError, match="render_mode: value 'human'"):
        hevsim.HevEnv("udds", render_mode="human")
