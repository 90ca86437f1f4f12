"""`hevsim.HevVectorEnv`: N vehicles stepped in one call equal N single environments, with Gymnasium's
next-step autoreset; bad actions raise."""

import numpy as np
import pytest

import hevsim

FEATURES = ("vehicle_speed", "torque_demand", "soc", "acceleration", "engine_on", "gear")


@pytest.mark.parametrize("action_space", ["paper", "continuous"])
def test_vector_env_equals_single_envs(action_space):
    n = 4
    socs = [0.55, 0.6, 0.62, 0.7]
    venv = hevsim.HevVectorEnv(n, "hwfet", action_space=action_space, observation=FEATURES, params={"mass": 1550})
    envs = [hevsim.HevEnv("hwfet", action_space=action_space, observation=FEATURES, params={"mass": 1550})
            for _ in range(n)]
    obs, _ = venv.reset(seed=0, options={"soc_init": socs})
    single = np.array([e.reset(options={"soc_init": s})[0] for e, s in zip(envs, socs)])
    assert np.array_equal(obs, single)
    rng = np.random.default_rng(3)
    steps = venv.spec_info["steps"]
    for k in range(steps + 3):
        if action_space == "paper":
            actions = rng.integers(0, 20, size=n)
        else:
            actions = rng.uniform(-100, 250, size=(n, 1))
        obs, rewards, term, trunc, infos = venv.step(actions)
        assert obs.shape == (n, len(FEATURES)) and rewards.shape == (n,) and not trunc.any()
        for i, e in enumerate(envs):
            if k < steps:
                o, r, t, _, info = e.step(actions[i])
                assert np.array_equal(obs[i], o) and rewards[i] == r and term[i] == t, (i, k)
                if t:
                    assert infos["_fuel_g"][i] and infos["fuel_g"][i] == info["fuel_g"]
                    assert infos["trace_followed"][i] == info["trace_followed"]
            elif k == steps:
                # next-step autoreset: the action is ignored, the first observation of a new episode
                o, _ = e.reset(options={"soc_init": socs[i]})
                assert np.array_equal(obs[i], o) and rewards[i] == 0.0 and not term[i]
            else:
                o, r, t, _, _ = e.step(actions[i])
                assert np.array_equal(obs[i], o) and rewards[i] == r
        if k < steps - 1:
            assert not infos


def test_vector_spaces_and_seeded_resets():
    venv = hevsim.HevVectorEnv(3, "udds", soc_init_spread=0.03)
    assert venv.single_action_space.n == 20 and venv.action_space.shape == (3,)
    assert venv.observation_space.shape == (3, 3)
    a, _ = venv.reset(seed=7)
    b, _ = venv.reset(seed=7)
    c, _ = venv.reset(seed=8)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert len(set(a[:, 2])) == 3 and np.all(np.abs(a[:, 2] - 0.6) <= 0.03)


@pytest.mark.parametrize(
    "actions, words",
    [
        (np.array([0, 25, 1]), ["vehicle 1", "action 25"]),
        (np.array([0.0, 1.0, np.nan]), ["vehicle 2", "action NaN"]),
        (np.array([0, 1]), ["expected 3", "shape (2,)"]),
        (np.array(["a", "b", "c"]), ["expected 3"]),
    ],
)
def test_bad_vector_actions_raise(actions, words):
    venv = hevsim.HevVectorEnv(3, "hwfet")
    venv.reset()
    with pytest.raises(ValueError) as e:
        venv.step(actions)
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_bad_vector_arguments():
    for n in (0, -2, 1.5, True):
        with pytest.raises(ValueError, match="num_envs"):
            hevsim.HevVectorEnv(n, "hwfet")
    with pytest.raises(ValueError, match="soc_init_spread: value -0.1"):
        hevsim.HevVectorEnv(2, "hwfet", soc_init_spread=-0.1)
    with pytest.raises(ValueError, match="masss"):
        hevsim.HevVectorEnv(2, "hwfet", params={"masss": 1})
    with pytest.raises(ValueError, match="soc_init: value 2"):
        hevsim.HevVectorEnv(2, "hwfet").reset(options={"soc_init": [0.6, 2.0]})


def test_autoresets_draw_a_new_initial_soc_with_a_spread():
    venv = hevsim.HevVectorEnv(2, "hwfet", soc_init_spread=0.05)
    first, _ = venv.reset(seed=1)
    steps = venv.spec_info["steps"]
    for _ in range(steps + 1):
        obs, *_ = venv.step(np.zeros(2, dtype=np.int64))
    assert not np.array_equal(obs[:, 2], first[:, 2]) and np.all(np.abs(obs[:, 2] - 0.6) <= 0.05)
    again = hevsim.HevVectorEnv(2, "hwfet", soc_init_spread=0.05)
    again.reset(seed=1)
    for _ in range(steps + 1):
        obs2, *_ = again.step(np.zeros(2, dtype=np.int64))
    assert np.array_equal(obs, obs2)
