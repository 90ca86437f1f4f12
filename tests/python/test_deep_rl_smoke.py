"""The deep-RL pipeline end to end on a short training (examples/deep_rl.py --quick): PPO and DQN from a cold and a
warm start train on the env's charge-sustaining reward, and each trained agent gets a charge-balanced figure and a
trace-validity verdict on every evaluation cycle, beside the baselines and the DP bound. Collected only with
`cargo xtask test --rl` (conftest.py), which installs stable-baselines3 and torch."""

import json
import math
import os
import subprocess
import sys

from conftest import ROOT

CYCLES = ("udds", "wltc", "hwfet")


def test_deep_rl_pipeline_end_to_end(tmp_path):
    out = tmp_path / "rl"
    r = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "deep_rl.py"), "--quick", "--out", str(out)],
        capture_output=True, text=True, timeout=1200, env={**os.environ, "PYTHONPATH": ""},
    )
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-4000:]
    res = json.loads((out / "results.json").read_text())
    assert res["versions"]["torch"] and res["versions"]["stable_baselines3"]

    # The reward's SOC price is measured on the plant: about 1.5 kg of fuel per unit SOC for this battery.
    assert 500.0 < res["soc_price_g_per_soc"] < 5000.0
    for c in CYCLES:
        assert res["dp"][c]["corrected_mpg"] > 0

    agents = res["agents"]
    assert sorted((a["algo"], a["start"]) for a in agents) == [
        ("dqn", "cold"), ("dqn", "warm"), ("ppo", "cold"), ("ppo", "warm")]
    for a in agents:
        assert a["train_env_steps"] >= 2048
        assert math.isfinite(a["train_reward_mean"]) and a["train_reward_mean"] < 0  # minus grams of fuel
        assert a["demo_steps"] == (0 if a["start"] == "cold" else 1369)
        if a["start"] == "warm":
            assert 0.0 <= a["demo_action_agreement"] <= 1.0
        assert a["curve"][0]["steps"] == 0 and a["curve"][-1]["steps"] >= 2048
        for c in CYCLES:
            e = a["eval"][c]
            assert isinstance(e["trace_followed"], bool), e
            assert e["mpg"] is None or e["mpg"] > 0, e
            if e["mpg"] is not None:
                assert e["method"] in ("j1711_regression", "repeat_until_sustaining"), e
    # At least the UDDS figure of every agent exists (a policy that is never charge-sustaining would have none).
    assert all(a["eval"]["udds"]["mpg"] is not None for a in agents)

    for name in ("adaptive ECMS", "supervisor (learning off)"):
        b = res["baselines"][name]
        assert all(b[c]["mpg"] > 0 and b[c]["trace_followed"] for c in CYCLES), b

    md = (out / "results.md").read_text()
    assert "| PPO | cold | 0 |" in md and "| DQN | warm | 0 |" in md and "% DP" in md
