"""The project's controllers and the DP bound on the environment's vehicle, and the charge-balanced economy of a
policy."""

import numpy as np
import pytest

import hevsim


@pytest.mark.parametrize("strategy", ["ecms", "aecms", "pecms"])
def test_baselines_drive_the_env_and_their_commands_replay(strategy):
    env = hevsim.HevEnv("hwfet", action_space="continuous", torque_range=(-400, 400))
    run = hevsim.Baseline(env, strategy).run()
    assert run["run_kind"] == strategy and run["trace_followed"] is True and run["steps"] == 765
    assert len(run["commands"]) == 765 and run["fuel_g"] > 0
    env.reset()
    for c in run["commands"]:
        _, _, term, _, info = env.step(np.array([c]))
    assert term and info["fuel_g"] == run["fuel_g"] and info["soc_final"] == run["soc_final"]


def test_q_learning_learns_run_by_run_and_evaluates():
    env = hevsim.HevEnv("hwfet")
    q = hevsim.Baseline(env, "qlearning", warm_start="heuristic", seed=3)
    kinds = [q.run()["run_kind"] for _ in range(4)]
    assert kinds[0] == "exploration" and "greedy" in kinds
    off = hevsim.Baseline(env, "qlearning", learning="off")
    a, b = off.run(), off.run()
    assert a["run_kind"] == "evaluation" and a["fuel_g"] == b["fuel_g"]
    # its commands are the paper's actions
    assert set(np.round(a["commands"], 9)) <= set(np.round(env.torques, 9))


def test_bad_baseline_settings_are_named():
    env = hevsim.HevEnv("hwfet")
    for kwargs, word in [
        (dict(strategy="mpc"), "mpc"),
        (dict(strategy="qlearning", warm_start="hot"), "hot"),
        (dict(strategy="qlearning", learning="maybe"), "maybe"),
        (dict(strategy="qlearning", config="fast"), "fast"),
    ]:
        with pytest.raises(ValueError, match=word):
            hevsim.Baseline(env, **kwargs)
    with pytest.raises(ValueError, match="not a hevsim.HevEnv"):
        hevsim.Baseline(object(), "ecms")


def test_dp_bound_of_the_env_cycle():
    env = hevsim.HevEnv("hwfet", params={"arbitration": "follow"})
    dp = hevsim.dp_bound(env, soc_points=301, threads=1)
    assert dp["cycle"] == "hwfet" and len(dp["em_torque_schedule"]) == 765
    assert dp["fuel_g"] > 0 and abs(dp["soc_final"] - 0.6) <= 0.0051
    ecms = hevsim.Baseline(env, "ecms").run()
    # the bound's corrected fuel is below what ECMS burns on the same vehicle (forward plant)
    assert dp["economy"]["corrected_fuel_g"] < ecms["corrected_fuel_g"]
    with pytest.raises(ValueError, match="soc_points"):
        hevsim.dp_bound(env, soc_points=1)


def test_charge_balanced_economy_of_a_baseline_and_of_a_callable():
    env = hevsim.HevEnv("hwfet")
    cb = hevsim.charge_balanced(env, "aecms")
    assert cb["method"] in ("j1711_regression", "repeat_until_sustaining")
    assert cb["fuel_g"] > 0 and cb["mpg"] > 0 and cb["trace_followed"] is True
    assert [r["soc_initial"] for r in cb["runs"]] == [0.57, 0.6, 0.63]
    # a callable policy: a constant torque, whose NEC hardly depends on the initial SOC
    calls = []

    def policy(obs):
        calls.append(obs[2])
        return 9

    const = hevsim.charge_balanced(env, policy, soc_inits=[0.58, 0.6, 0.62])
    assert const["method"] in ("j1711_regression", "repeat_until_sustaining", "none")
    assert [r["soc_initial"] for r in const["runs"]] == [0.58, 0.6, 0.62]
    assert len(calls) == 765 * (3 + max(len(const["repeats"]) - 1, 0))
    with pytest.raises(ValueError, match="initial SOC 1.2"):
        hevsim.charge_balanced(env, policy, soc_inits=[0.6, 1.2])
    with pytest.raises(ValueError, match="policy"):
        hevsim.charge_balanced(env, 42)

    def broken(obs):
        raise RuntimeError("policy failed")

    with pytest.raises(RuntimeError, match="policy failed"):
        hevsim.charge_balanced(env, broken)
