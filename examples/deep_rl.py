"""Deep RL (stable-baselines3 PPO and DQN) on `hevsim.HevEnv`, measured against adaptive ECMS, the supervisor and
the DP bound, with and without a warm start from adaptive ECMS.

    pip install -r tests/python/requirements-rl.txt      # stable-baselines3 and torch (large: see the file)
    python examples/deep_rl.py --out out/deep_rl          # the measured run (docs/deep-rl.md: 24 min on 2 cores)
    python examples/deep_rl.py --quick --out out/rl_quick # every step of the pipeline in about 1.5 minutes

What it does:

- **Environment.** One UDDS episode per training episode (the paper's training cycle), initial SOC drawn within
  0.6 +- 0.03, the `learning` action space (Discrete(36): EM torque -100, -90, ..., 250 N.m), the observation
  `vehicle_speed, torque_demand, soc, acceleration, engine_on, gear` centred and scaled to about [-1, 1] and clipped
  to [-5, 5] (`Scaled`). WLTC and HWFET are never trained on.
- **Reward** (`CorrectedFuelReward`, charge-sustaining): minus the step's fuel in grams, minus the SOC it drained
  priced at the 0.30-corrected economy's own price (grams of fuel per unit SOC, measured on the plant: battery
  chemical energy per unit SOC / (0.30 x the fuel's heating value)), minus `band` x (SOC - 0.6)^2 grams. Summed over
  an episode the first two terms are the 0.30-corrected fuel, so the return ranks runs as the corrected economy
  does, and the quadratic term keeps the SOC near its target (the env's own `paper` reward prices the battery at a
  fixed S = 3 in kg with a +1 offset per step, which is badly scaled for a network).
- **Agents.** PPO and DQN (torch with 1 thread), each from a cold start and from a warm start, `--seeds` seeds each.
  Warm start: `--demo-socs` runs of adaptive ECMS on UDDS, replayed through the env to record observations and
  rewards, its commands rounded to the nearest of the 36 actions (up, where the step ran electric: `action_of`); PPO clones them (cross-entropy on the policy,
  mean-squared error of the value against the demonstrations' discounted returns); DQN starts with them in its
  replay buffer and is pre-trained on them (TD plus a large-margin loss on the demonstrated action, as in DQfD),
  then explores from epsilon 0.1 instead of 1.
- **Evaluation.** Every agent's deterministic policy, charge-balanced (`hevsim.charge_balanced`: runs from SOC
  0.57 / 0.6 / 0.63, J1711 regression or repeats until charge-sustaining) on UDDS, WLTC and HWFET, with whether
  every run followed the trace (EPA band), beside ECMS, adaptive ECMS, the supervisor (learning off) and the DP
  bound of each cycle (its corrected economy is the 100 %). During training the UDDS figure is measured every
  `--eval-every` steps; the steps to reach each of `--levels` x the DP bound are the first such point (0: the warm start
  alone reaches it) and the warm start's reduction is 1 - warm steps / cold steps.

Writes OUT/results.json (everything) and OUT/results.md (the table).
"""

import argparse
import json
import multiprocessing
import os
import pathlib
import platform
import time
from concurrent.futures import ProcessPoolExecutor, as_completed

import gymnasium as gym
import numpy as np

import hevsim

FEATURES = ("vehicle_speed", "torque_demand", "soc", "acceleration", "engine_on", "gear")
CENTRE = np.array([18.0, 100.0, 0.6, 0.0, 0.5, 2.5])
HALF_RANGE = np.array([18.0, 100.0, 0.1, 1.5, 0.5, 1.5])
ACTIONS = "learning"
SOC_TARGET = 0.6
EVAL_CYCLES = ("udds", "wltc", "hwfet")
TRAIN_CYCLE = "udds"
EQUIVALENCE_EFFICIENCY = 0.30


def scale(obs):
    return np.clip((np.asarray(obs, dtype=np.float64) - CENTRE) / HALF_RANGE, -5.0, 5.0).astype(np.float32)


class Scaled(gym.ObservationWrapper):
    """The observation centred and divided by a typical half-range of each feature, clipped to [-5, 5]."""

    def __init__(self, env):
        super().__init__(env)
        self.observation_space = gym.spaces.Box(-5.0, 5.0, shape=(len(FEATURES),), dtype=np.float32)

    def observation(self, obs):
        return scale(obs)


class CorrectedFuelReward(gym.Wrapper):
    """Reward in grams: -(fuel + price x SOC drained) - band x (SOC - target)^2 (see the module documentation)."""

    def __init__(self, env, price_g_per_soc, band_g=20.0, soc_target=SOC_TARGET):
        super().__init__(env)
        self.price = float(price_g_per_soc)
        self.band = float(band_g)
        self.target = float(soc_target)
        self._i = env.unwrapped.feature_names.index("soc")
        self._dt = env.unwrapped.spec_info["step_s"]
        self._soc = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._soc = float(obs[self._i])
        return obs, info

    def step(self, action):
        obs, _, terminated, truncated, info = self.env.step(action)
        soc = float(obs[self._i])
        fuel = info["fuel_rate"] * self._dt
        reward = -(fuel + self.price * (self._soc - soc)) - self.band * (soc - self.target) ** 2
        self._soc = soc
        return obs, reward, terminated, truncated, info


def raw_env(cycle, action_space=ACTIONS, spread=0.0):
    return hevsim.HevEnv(cycle, action_space=action_space, observation=FEATURES, soc_init_spread=spread)


def soc_price(cb):
    """Grams of fuel per unit SOC of the 0.30-corrected economy, from the runs of a charge-balanced result."""
    for run in cb["runs"]:
        e = run["economy"]
        dsoc = run["soc_initial"] - run["soc_final"]
        if abs(dsoc) > 0.01:
            joule_per_soc = e["battery_energy_j"] / dsoc
            return joule_per_soc / (EQUIVALENCE_EFFICIENCY * e["fuel_lhv_j_per_kg"]) * 1000.0
    raise RuntimeError("no run of the calibration moved the SOC by more than 0.01")


def balanced(cycle, policy):
    """The charge-balanced figure of `policy` (callable on the raw observation, or a Baseline factory)."""
    env = raw_env(cycle)
    p = policy(env) if getattr(policy, "is_factory", False) else policy
    t = time.perf_counter()
    try:
        cb = hevsim.charge_balanced(env, p)
    except ValueError as e:
        return {"mpg": None, "error": str(e), "trace_followed": False, "eval_s": time.perf_counter() - t}
    nominal = [r for r in cb["runs"] if abs(r["soc_initial"] - SOC_TARGET) < 1e-9]
    return {
        "mpg": cb["mpg"],
        "method": cb["method"],
        "trace_followed": bool(cb["trace_followed"]),
        "nominal_nec_fraction": nominal[0]["economy"]["nec_fraction"] if nominal else None,
        "nominal_soc_final": nominal[0]["soc_final"] if nominal else None,
        "runs": len(cb["runs"]) + len(cb.get("repeats") or []),
        "eval_s": time.perf_counter() - t,
    }


def baseline_factory(name):
    def make(env):
        if name == "supervisor":
            return hevsim.Baseline(env, "supervisor", warm_start="ecms", learning="off")
        return hevsim.Baseline(env, name)

    make.is_factory = True
    return make


def action_of(torques, cmd, electric):
    """The action for an EM command: the nearest torque, but when the step ran electric on a positive command the
    next torque up (below it the engine would start for the difference, above it the plant cuts the EM to the
    demand)."""
    if electric and cmd > 0.0:
        return int(min(np.searchsorted(torques, cmd - 1e-9), len(torques) - 1))
    return int(np.argmin(np.abs(torques - cmd)))


class Demo:
    """Adaptive ECMS's transitions on the training cycle, as the agents see them."""

    def __init__(self, price, socs, band_g):
        cont = hevsim.HevEnv(TRAIN_CYCLE, action_space="continuous", observation=FEATURES)
        torques = raw_env(TRAIN_CYCLE).torques
        lo, hi = cont.action_space.low[0], cont.action_space.high[0]
        env = Scaled(CorrectedFuelReward(cont, price, band_g))
        base = hevsim.Baseline(cont, "aecms")
        obs, act, rew, nxt, done, episode = [], [], [], [], [], []
        for k, soc in enumerate(socs):
            run = base.run(soc)
            o, _ = env.reset(options={"soc_init": soc})
            for cmd in run["commands"]:
                o2, r, term, _, info = env.step(np.array([min(max(cmd, lo), hi)]))
                obs.append(o)
                act.append(action_of(torques, cmd, electric=info["fuel_rate"] == 0.0))
                rew.append(r)
                nxt.append(o2)
                done.append(term)
                episode.append(k)
                o = o2
            if abs(info["fuel_g"] - run["fuel_g"]) > 1e-6 * run["fuel_g"]:
                raise RuntimeError(f"replaying adaptive ECMS from SOC {soc} gave {info['fuel_g']} g, not {run['fuel_g']}")
        self.obs, self.next_obs = np.array(obs, np.float32), np.array(nxt, np.float32)
        self.actions, self.rewards = np.array(act), np.array(rew, np.float32)
        self.dones, self.episode = np.array(done, np.float32), np.array(episode)
        self.steps = len(act)

    def returns(self, gamma):
        g = np.zeros_like(self.rewards)
        acc = 0.0
        for i in range(self.steps - 1, -1, -1):
            if self.dones[i]:
                acc = 0.0
            acc = self.rewards[i] + gamma * acc
            g[i] = acc
        return g


def clone_into_ppo(model, demo, epochs, seed):
    """Behaviour cloning of the demonstrations into PPO's policy, and its value onto their returns."""
    import torch

    torch.manual_seed(seed)
    policy = model.policy
    opt = torch.optim.Adam(policy.parameters(), lr=1e-3)
    obs = torch.as_tensor(demo.obs)
    act = torch.as_tensor(demo.actions)
    ret = torch.as_tensor(demo.returns(model.gamma))
    rng = np.random.default_rng(seed)
    for _ in range(epochs):
        for idx in np.array_split(rng.permutation(demo.steps), max(1, demo.steps // 256)):
            values, log_prob, _ = policy.evaluate_actions(obs[idx], act[idx])
            loss = -log_prob.mean() + 0.5 * ((values.flatten() - ret[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
    with torch.no_grad():
        greedy = policy.get_distribution(obs).distribution.probs.argmax(1)
    return float((greedy == act).float().mean())


def demo_into_dqn(model, demo, gradient_steps, seed, margin=0.5):
    """The demonstrations into DQN's replay buffer, and DQfD-style pre-training on them alone."""
    import torch
    import torch.nn.functional as F

    for i in range(demo.steps):
        model.replay_buffer.add(demo.obs[i:i + 1], demo.next_obs[i:i + 1], demo.actions[i:i + 1].reshape(1, 1),
                                demo.rewards[i:i + 1], demo.dones[i:i + 1], [{}])
    torch.manual_seed(seed)
    q_net, target = model.q_net, model.q_net_target
    opt = model.policy.optimizer
    obs, nxt = torch.as_tensor(demo.obs), torch.as_tensor(demo.next_obs)
    act = torch.as_tensor(demo.actions).long()
    rew, done = torch.as_tensor(demo.rewards), torch.as_tensor(demo.dones)
    n_act = model.action_space.n
    rng = np.random.default_rng(seed)
    for step in range(gradient_steps):
        if step % model.target_update_interval == 0:
            target.load_state_dict(q_net.state_dict())
        idx = torch.as_tensor(rng.integers(0, demo.steps, size=model.batch_size))
        q = q_net(obs[idx])
        q_a = q.gather(1, act[idx, None]).squeeze(1)
        with torch.no_grad():
            y = rew[idx] + (1.0 - done[idx]) * model.gamma * target(nxt[idx]).max(1).values
        large_margin = (q + margin * (1.0 - F.one_hot(act[idx], n_act))).max(1).values - q_a
        loss = F.smooth_l1_loss(q_a, y) + large_margin.mean()
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(q_net.parameters(), model.max_grad_norm)
        opt.step()
    target.load_state_dict(q_net.state_dict())
    with torch.no_grad():
        greedy = q_net(obs).argmax(1)
    return float((greedy == act).float().mean())


def greedy_policy(model):
    def act(obs):
        a, _ = model.predict(scale(obs), deterministic=True)
        return int(a)

    return act


def make_callback(model_eval, every, dp_udds, log):
    from stable_baselines3.common.callbacks import BaseCallback

    class Progress(BaseCallback):
        """UDDS charge-balanced figure every `every` steps (its time kept apart from training's) and the mean
        step reward of the training rollouts."""

        def __init__(self):
            super().__init__()
            self.next_eval = every
            self.eval_s = 0.0
            self.reward_sum = 0.0
            self.reward_n = 0
            self.curve = []

        def point(self, steps):
            r = model_eval(self.model)
            self.eval_s += r["eval_s"]
            pct = None if r["mpg"] is None else 100.0 * r["mpg"] / dp_udds
            self.curve.append({"steps": steps, "udds_mpg": r["mpg"], "pct_dp": pct,
                               "trace_followed": r["trace_followed"]})
            log(f"    {steps:>8} steps: UDDS {r['mpg'] if r['mpg'] is None else round(r['mpg'], 2)} mpg "
                f"({'-' if pct is None else f'{pct:.1f} %'}), trace followed {r['trace_followed']}")

        def _on_step(self):
            rewards = self.locals.get("rewards")
            if rewards is not None:
                self.reward_sum += float(np.sum(rewards))
                self.reward_n += int(np.size(rewards))
            if self.num_timesteps >= self.next_eval:
                self.point(self.num_timesteps)
                self.next_eval += every
            return True

        def steps_to_level(self, level):
            for p in self.curve:
                if p["pct_dp"] is not None and p["trace_followed"] and p["pct_dp"] >= 100.0 * level:
                    return p["steps"]
            return None

    return Progress()


def train_agent(algo, start, seed, args, price, demo, dp_udds):
    import torch

    torch.set_num_threads(1)

    def log(msg):
        print(f"[{algo} {start} {seed}] {msg}", flush=True)
    from stable_baselines3 import DQN, PPO
    from stable_baselines3.common.env_util import make_vec_env

    torch.manual_seed(seed)

    def make():
        return Scaled(CorrectedFuelReward(raw_env(TRAIN_CYCLE, spread=0.03), price, args.band))

    t0 = time.perf_counter()
    net = dict(net_arch=[128, 128])
    if algo == "ppo":
        venv = make_vec_env(make, n_envs=args.ppo_envs, seed=seed)
        model = PPO("MlpPolicy", venv, n_steps=args.ppo_rollout, batch_size=256, n_epochs=10, gamma=args.gamma,
                    gae_lambda=0.95, learning_rate=3e-4, ent_coef=0.0, policy_kwargs=net, seed=seed, device="cpu")
        steps = args.ppo_steps
    else:
        venv = make_vec_env(make, n_envs=1, seed=seed)
        warm = start == "warm"
        model = DQN("MlpPolicy", venv, buffer_size=200_000, learning_starts=0 if warm else 1000, batch_size=64,
                    train_freq=4, gradient_steps=1, target_update_interval=2000, gamma=args.gamma,
                    learning_rate=5e-4, exploration_fraction=0.2, exploration_initial_eps=0.1 if warm else 1.0,
                    exploration_final_eps=0.02, policy_kwargs=net, seed=seed, device="cpu")
        steps = args.dqn_steps
    warm_info = {"demo_steps": 0, "warm_s": 0.0, "demo_action_agreement": None}
    if start == "warm":
        tw = time.perf_counter()
        if algo == "ppo":
            agree = clone_into_ppo(model, demo, args.bc_epochs, seed)
        else:
            agree = demo_into_dqn(model, demo, args.dqn_pretrain_steps, seed)
        warm_info = {"demo_steps": demo.steps, "warm_s": time.perf_counter() - tw, "demo_action_agreement": agree}

    progress = make_callback(lambda m: balanced(TRAIN_CYCLE, greedy_policy(m)), args.eval_every, dp_udds, log)
    progress.model = model
    progress.point(0)
    model.learn(total_timesteps=steps, callback=progress)
    total_s = time.perf_counter() - t0
    evals = {c: balanced(c, greedy_policy(model)) for c in EVAL_CYCLES}
    return {
        "algo": algo, "start": start, "seed": seed,
        "train_env_steps": int(model.num_timesteps),
        "train_s": total_s - progress.eval_s,
        "progress_eval_s": progress.eval_s,
        "train_reward_mean": progress.reward_sum / max(1, progress.reward_n),
        "steps_to_level": {str(lv): progress.steps_to_level(lv) for lv in args.levels},
        "curve": progress.curve,
        "eval": evals,
        **warm_info,
    }


def pct(mpg, bound):
    return None if mpg is None else 100.0 * mpg / bound


def fmt_cell(e, bound):
    if e["mpg"] is None:
        return "none"
    s = f"{e['mpg']:.2f} ({pct(e['mpg'], bound):.1f} %)"
    return s if e["trace_followed"] else s + " NOT followed"


def mean_sd(xs):
    xs = [x for x in xs if x is not None]
    if not xs:
        return None, None
    return float(np.mean(xs)), float(np.std(xs, ddof=1)) if len(xs) > 1 else 0.0


def markdown(res):
    dp = {c: res["dp"][c]["corrected_mpg"] for c in EVAL_CYCLES}
    lines = [
        "| controller | start | seed | train env steps | warm-start demo steps | train wall s | "
        "steps to level | UDDS mpg (% DP) | WLTC | HWFET |",
        "|---|---|---|---|---|---|---|---|---|---|",
        "| DP bound (quasi-static, charge-sustaining; corrected) | - | - | - | - | - | - | "
        + " | ".join(f"{dp[c]:.2f} (100 %)" for c in EVAL_CYCLES) + " |",
    ]
    for name, b in res["baselines"].items():
        lines.append(f"| {name} | - | - | - | - | - | - | "
                     + " | ".join(fmt_cell(b[c], dp[c]) for c in EVAL_CYCLES) + " |")
    for a in res["agents"]:
        stl = " / ".join("-" if v is None else str(v) for v in a["steps_to_level"].values())
        lines.append(
            f"| {a['algo'].upper()} | {a['start']} | {a['seed']} | {a['train_env_steps']} | {a['demo_steps']} | "
            f"{a['train_s']:.0f} | {stl} | " + " | ".join(fmt_cell(a["eval"][c], dp[c]) for c in EVAL_CYCLES) + " |")
    lines += ["", "| controller | start | seeds | UDDS % DP (mean ± sd) | WLTC | HWFET | all runs followed the trace | "
              "steps to levels (mean; not reached counted as budget) | train wall s (mean) |",
              "|---|---|---|---|---|---|---|---|---|"]
    for key, s in res["summary"].items():
        cells = []
        for c in EVAL_CYCLES:
            m, sd = s["pct_dp"][c]
            cells.append("none" if m is None else f"{m:.1f} ± {sd:.1f}")
        lines.append(f"| {s['algo'].upper()} | {s['start']} | {s['seeds']} | " + " | ".join(cells)
                     + f" | {s['trace_followed']} | {' / '.join(s['steps_to_level'].values())} | {s['train_s']:.0f} |")
    levels = " / ".join(f"{100 * lv:.0f} %" for lv in res["settings"]["levels"])
    lines.insert(0, f"Steps to level: environment steps until the UDDS figure (charge-balanced, trace followed) first "
                    f"reaches {levels} of the DP bound, measured every {res['settings']['eval_every']} steps "
                    "(-: not within the training).\n")
    lines += ["", "Warm start: steps to reach a level (warm: + the demonstration's steps), reduction = 1 - warm / cold:"]
    for key, r in res["warm_start_reduction"].items():
        lines.append(f"- {r['algo'].upper()}, {100 * r['level']:.0f} % of the DP bound: {r['text']}")
    return "\n".join(lines) + "\n"


def summarise(res, args):
    dp = {c: res["dp"][c]["corrected_mpg"] for c in EVAL_CYCLES}
    summary = {}
    for algo in args.algos:
        for start in ("cold", "warm"):
            ag = [a for a in res["agents"] if a["algo"] == algo and a["start"] == start]
            if not ag:
                continue
            budget = ag[0]["train_env_steps"]

            def stl_text(stl):
                reached = [s for s in stl if s is not None]
                return (f"{np.mean([budget if s is None else s for s in stl]):.0f}"
                        + ("" if len(reached) == len(stl) else f" ({len(stl) - len(reached)} of {len(stl)} not "
                           f"within {budget})"))

            summary[f"{algo}-{start}"] = {
                "algo": algo, "start": start, "seeds": len(ag),
                "pct_dp": {c: mean_sd([pct(a["eval"][c]["mpg"], dp[c]) for a in ag]) for c in EVAL_CYCLES},
                "trace_followed": all(a["eval"][c]["trace_followed"] for a in ag for c in EVAL_CYCLES),
                "steps_to_level": {str(lv): stl_text([a["steps_to_level"][str(lv)] for a in ag])
                                   for lv in args.levels},
                "steps_to_level_list": {str(lv): [a["steps_to_level"][str(lv)] for a in ag] for lv in args.levels},
                "train_s": float(np.mean([a["train_s"] for a in ag])),
            }
    res["summary"] = summary
    red = {}
    for algo, lv in [(a, lv) for a in args.algos for lv in args.levels]:
        cold, warm = summary.get(f"{algo}-cold"), summary.get(f"{algo}-warm")
        if not cold or not warm:
            continue
        c = cold["steps_to_level_list"][str(lv)]
        w = warm["steps_to_level_list"][str(lv)]
        demo = next(a["demo_steps"] for a in res["agents"] if a["algo"] == algo and a["start"] == "warm")
        budget = next(a["train_env_steps"] for a in res["agents"] if a["algo"] == algo and a["start"] == "cold")
        if any(s is None for s in w):
            text = f"warm start did not reach the level in every seed ({w}); cold {c}"
            value = None
        elif all(s is None for s in c):
            text = (f"cold start did not reach it within {budget} steps in any seed; warm start in {w} steps "
                    f"(+ {demo} demonstration steps): reduction > {1 - (np.mean(w) + demo) / budget:.0%}")
            value = None
        else:
            cm = np.mean([budget if s is None else s for s in c])
            value = 1.0 - (np.mean(w) + demo) / cm
            text = (f"cold {c} steps (not reached counted as {budget}), warm {w} steps + {demo} demonstration "
                    f"steps: reduction {value:.0%}" + (" (a lower bound)" if any(s is None for s in c) else ""))
        red[f"{algo} {100 * lv:.0f} %"] = {"algo": algo, "level": lv, "text": text, "reduction": value, "cold": c, "warm": w, "demo_steps": demo}
    res["warm_start_reduction"] = red


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="out/deep_rl")
    ap.add_argument("--algos", default="ppo,dqn")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--ppo-steps", type=int, default=100_000)
    ap.add_argument("--dqn-steps", type=int, default=50_000)
    ap.add_argument("--ppo-envs", type=int, default=4)
    ap.add_argument("--ppo-rollout", type=int, default=1024, help="steps per env per PPO rollout")
    ap.add_argument("--gamma", type=float, default=0.95)
    ap.add_argument("--band", type=float, default=20.0, help="SOC band penalty, grams per unit SOC squared")
    ap.add_argument("--eval-every", type=int, default=10_000)
    ap.add_argument("--levels", default="0.85,0.95", help="fractions of the DP bound on UDDS for steps-to-level")
    ap.add_argument("--jobs", type=int, default=2, help="agents trained at once (processes, 1 torch thread each)")
    ap.add_argument("--demo-socs", default="0.55,0.57,0.6,0.63,0.65")
    ap.add_argument("--bc-epochs", type=int, default=150)
    ap.add_argument("--dqn-pretrain-steps", type=int, default=5000)
    ap.add_argument("--dp-soc-points", type=int, default=2001)
    ap.add_argument("--quick", action="store_true", help="a short run of every step (the smoke test)")
    args = ap.parse_args()
    if args.quick:
        args.seeds, args.ppo_steps, args.dqn_steps, args.eval_every = 1, 2048, 2048, 1024
        args.ppo_rollout, args.bc_epochs, args.dqn_pretrain_steps, args.dp_soc_points = 256, 2, 200, 201
        args.demo_socs = "0.6"
    args.algos = [a.strip() for a in args.algos.split(",") if a.strip()]
    args.levels = [float(x) for x in args.levels.split(",")]
    for a in args.algos:
        if a not in ("ppo", "dqn"):
            ap.error(f"--algos: {a!r} is not ppo or dqn")

    import torch
    import stable_baselines3

    torch.set_num_threads(1)
    torch.set_num_interop_threads(1)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()

    def log(msg):
        print(f"[{time.perf_counter() - t_start:7.1f} s] {msg}", flush=True)

    res = {"settings": {k: v for k, v in vars(args).items() if k != "out"}, "versions": {
        "torch": torch.__version__, "stable_baselines3": stable_baselines3.__version__, "python": platform.python_version()},
        "features": FEATURES, "actions": ACTIONS, "train_cycle": TRAIN_CYCLE}
    res["dp"] = {}
    for c in EVAL_CYCLES:
        t = time.perf_counter()
        d = hevsim.dp_bound(raw_env(c), soc_points=args.dp_soc_points, threads=1)
        res["dp"][c] = {"corrected_mpg": d["economy"]["corrected_mpg"], "fuel_g": d["fuel_g"],
                        "soc_final": d["soc_final"], "wall_s": time.perf_counter() - t}
        log(f"DP bound {c}: {d['economy']['corrected_mpg']:.2f} mpg (corrected)")
    res["baselines"] = {}
    for name, strategy in [("ECMS (S = 3)", "ecms"), ("adaptive ECMS", "aecms"), ("supervisor (learning off)",
                                                                                   "supervisor")]:
        res["baselines"][name] = {c: balanced(c, baseline_factory(strategy)) for c in EVAL_CYCLES}
        log(f"{name}: " + ", ".join(f"{c} {res['baselines'][name][c]['mpg']}" for c in EVAL_CYCLES))
    calib = hevsim.charge_balanced(raw_env(TRAIN_CYCLE), "aecms")
    price = soc_price(calib)
    res["soc_price_g_per_soc"] = price
    log(f"SOC price {price:.1f} g per unit SOC")
    td = time.perf_counter()
    demo = Demo(price, [float(s) for s in args.demo_socs.split(",")], args.band)
    res["demo"] = {"steps": demo.steps, "wall_s": time.perf_counter() - td, "socs": args.demo_socs}
    dp_udds = res["dp"][TRAIN_CYCLE]["corrected_mpg"]
    res["agents"] = []
    jobs = [(algo, start, seed) for algo in args.algos for start in ("cold", "warm") for seed in range(args.seeds)]
    order = {j: i for i, j in enumerate(jobs)}
    with ProcessPoolExecutor(max_workers=max(1, args.jobs), mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = [pool.submit(train_agent, *j, args, price, demo, dp_udds) for j in jobs]
        for f in as_completed(futures):
            a = f.result()
            res["agents"].append(a)
            res["agents"].sort(key=lambda x: order[(x["algo"], x["start"], x["seed"])])
            log(f"{a['algo']} {a['start']} seed {a['seed']} done: {a['train_env_steps']} steps in {a['train_s']:.0f} s; "
                + ", ".join(f"{c} {a['eval'][c]['mpg'] if a['eval'][c]['mpg'] is None else round(a['eval'][c]['mpg'], 2)}"
                            f"{'' if a['eval'][c]['trace_followed'] else ' NOT followed'}" for c in EVAL_CYCLES))
            summarise(res, args)
            res["wall_s"] = time.perf_counter() - t_start
            write(out, res)
    summarise(res, args)
    res["wall_s"] = time.perf_counter() - t_start
    write(out, res)
    print(markdown(res))
    log(f"wrote {out / 'results.json'} and {out / 'results.md'}")


def write(out, res):
    """results.json and results.md, each written to a temporary file and renamed."""
    for name, text in (("results.json", json.dumps(res, indent=1, default=float)), ("results.md", markdown(res))):
        tmp = out / (name + ".tmp")
        tmp.write_text(text)
        os.replace(tmp, out / name)


if __name__ == "__main__":
    main()
