"""PPO or DQN from stable-baselines3 on `hevsim.HevEnv`, evaluated beside the project's baselines.

    pip install stable-baselines3 torch        # not part of the project's requirements (torch is large)
    python examples/gym_sb3.py --algo ppo --timesteps 200000
    python examples/gym_sb3.py --algo dqn --timesteps 200000 --cycle hwfet

PPO and DQN both take the discrete paper action space (20 EM torques); `--continuous` gives PPO the Box torque
instead. The observation is the controller's inputs plus the last step's acceleration, engine state and gear,
scaled to about unit range by a small wrapper (the env's bounds are physical: m/s, N.m, SOC). Training runs several
copies of the env in stable-baselines3's own vector env (`make_vec_env`; it does not take Gymnasium vector envs),
each episode one drive cycle from an initial SOC drawn within 0.6 +- 0.03. At the end the
trained policy (deterministic) is rated on the charge-balanced economy with ECMS and adaptive ECMS beside it.
Not run by the test suite: it needs torch.
"""

import argparse

import gymnasium as gym
import numpy as np

import hevsim

FEATURES = ("vehicle_speed", "torque_demand", "soc", "acceleration", "engine_on", "gear")
SCALE = np.array([30.0, 400.0, 1.0, 2.0, 1.0, 4.0])


class Scaled(gym.ObservationWrapper):
    """Observation divided by a typical magnitude of each feature."""

    def __init__(self, env):
        super().__init__(env)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(len(FEATURES),), dtype=np.float64)

    def observation(self, obs):
        return obs / SCALE


def main():
    from stable_baselines3 import DQN, PPO
    from stable_baselines3.common.env_util import make_vec_env

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--algo", choices=["ppo", "dqn"], default="ppo")
    ap.add_argument("--cycle", default="udds")
    ap.add_argument("--timesteps", type=int, default=200_000)
    ap.add_argument("--continuous", action="store_true", help="PPO on the continuous torque")
    ap.add_argument("--envs", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    space = "continuous" if args.continuous else "paper"
    if args.continuous and args.algo == "dqn":
        ap.error("DQN needs a discrete action space")

    def make():
        return Scaled(hevsim.HevEnv(args.cycle, action_space=space, observation=FEATURES, soc_init_spread=0.03))

    venv = make_vec_env(make, n_envs=args.envs, seed=args.seed)
    algo = PPO if args.algo == "ppo" else DQN
    model = algo("MlpPolicy", venv, seed=args.seed, verbose=1)
    model.learn(total_timesteps=args.timesteps)

    env = hevsim.HevEnv(args.cycle, action_space=space, observation=FEATURES)

    def policy(obs):
        action, _ = model.predict(obs / SCALE, deterministic=True)
        return action

    print("\ncharge-balanced economy on", args.cycle)
    for name, p in [(args.algo.upper(), policy), ("ECMS", "ecms"), ("adaptive ECMS", "aecms")]:
        cb = hevsim.charge_balanced(env, p)
        mpg = "none" if cb["mpg"] is None else f"{cb['mpg']:.2f} mpg"
        print(f"  {name:<14} {mpg:>10}  ({cb['method']}; trace followed: {cb['trace_followed']})")


if __name__ == "__main__":
    main()
