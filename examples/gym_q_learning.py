"""Tabular Q-learning in plain numpy on `hevsim.HevEnv`, compared with the project's ECMS and Q-learning baselines.

    python examples/gym_q_learning.py [--cycle udds] [--episodes 100] [--seed 0]

The learner discretises the observation as the paper's controller does (nearest of 0/16/32/48/64 mph and of
0/100/200/300/400 N.m), acts epsilon-greedily on the paper's 20 EM torques and updates
Q(s, a) += alpha (r + gamma max Q(s', .) - Q(s, a)) with the paper's reward (eqs. 26-28). It is the textbook
algorithm, not the paper's Table 2 procedure (which `hevsim.Baseline(env, "qlearning")` runs); both are put in one
table with ECMS, on the charge-balanced economy (several runs of each fixed policy, `hevsim.charge_balanced`),
since the fuel of a single episode depends on how much battery it used.
"""

import argparse

import numpy as np

import hevsim

MPH = 0.44704
SPEED_BINS = np.array([0.0, 16.0, 32.0, 48.0, 64.0]) * MPH
TORQUE_BINS = np.array([0.0, 100.0, 200.0, 300.0, 400.0])


def nearest(bins, x):
    """Index of the nearest bin; exactly between two goes to the upper one (the paper controller's rule)."""
    i = int(np.searchsorted(bins, x))
    if i == 0:
        return 0
    if i == len(bins):
        return len(bins) - 1
    return i if x - bins[i - 1] >= bins[i] - x else i - 1


def state(obs):
    return nearest(SPEED_BINS, obs[0]) * len(TORQUE_BINS) + nearest(TORQUE_BINS, obs[1])


def train(env, episodes, alpha, gamma, epsilon, seed):
    rng = np.random.default_rng(seed)
    q = np.zeros((len(SPEED_BINS) * len(TORQUE_BINS), env.action_space.n))
    history = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        s = state(obs)
        while True:
            a = int(rng.integers(q.shape[1])) if rng.random() < epsilon else int(np.argmax(q[s]))
            obs, r, terminated, truncated, info = env.step(a)
            s2 = state(obs)
            target = r if terminated else r + gamma * q[s2].max()
            q[s, a] += alpha * (target - q[s, a])
            s = s2
            if terminated or truncated:
                history.append(info["episode"])
                break
    return q, history


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cycle", default="udds")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--alpha", type=float, default=0.1)
    ap.add_argument("--gamma", type=float, default=0.95)
    ap.add_argument("--epsilon", type=float, default=0.1)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    env = hevsim.HevEnv(args.cycle)
    q, history = train(env, args.episodes, args.alpha, args.gamma, args.epsilon, args.seed)
    every = max(1, args.episodes // 10)
    print(f"{'episode':>8} {'return':>10} {'fuel g':>8} {'SOC end':>8} {'corrected mpg':>14} {'trace':>6}")
    for i, h in enumerate(history):
        if i % every == 0 or i == len(history) - 1:
            print(f"{i + 1:>8} {h['episode_return']:>10.3f} {h['fuel_g']:>8.1f} {h['soc_final']:>8.3f} "
                  f"{h['corrected_mpg']:>14.2f} {str(h['trace_followed']):>6}")

    def greedy(obs):
        return int(np.argmax(q[state(obs)]))

    print("\ncharge-balanced economy on", args.cycle)
    for name, policy in [("numpy Q-learning (greedy)", greedy), ("ECMS", "ecms"), ("adaptive ECMS", "aecms")]:
        cb = hevsim.charge_balanced(env, policy)
        mpg = "none" if cb["mpg"] is None else f"{cb['mpg']:.2f} mpg"
        print(f"  {name:<26} {mpg:>10}  ({cb['method']}; raw {cb['raw_mpg']:.2f}, 0.30-corrected "
              f"{cb['corrected_mpg']:.2f})")


if __name__ == "__main__":
    main()
