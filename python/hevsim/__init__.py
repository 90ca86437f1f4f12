"""The hevsim hybrid electric vehicle as a Gymnasium environment.

The plant is the project's Rust forward model (the code inside HevPlant.fmu), stepped without FMI: one
``step`` is one 1 s supervisory decision, the EM torque command held over the step, the driver following the
drive cycle. ``HevEnv`` is a ``gymnasium.Env``; ``HevVectorEnv`` a ``gymnasium.vector.VectorEnv`` that steps N
vehicles in one call inside Rust without the GIL. ``Baseline``, ``dp_bound`` and ``charge_balanced`` put the
project's controllers and the DP bound in one table with any RL algorithm.

Observation features (``observation=``, in this order of choice; default the paper controller's inputs). Every
bound is finite and derived from the vehicle's parameters and maps (``hevsim._core`` computes them; docs/python.md
says how), so RL libraries can scale by them:

===============  =====  ===============================  ================================================
name             unit   bounds                           meaning
===============  =====  ===============================  ================================================
vehicle_speed    m/s    [0, top speed]                   speed at the communication point
torque_demand    N.m    [0, torque_ref]                  driver's demand the coming step starts with
soc              1      [soc_min, soc_max]               battery state of charge
acceleration     m/s2   [full braking, full traction]    mean over the last step (0 at reset)
engine_on        1      {0, 1}                           the engine burnt fuel during the last step
gear             1      [1, 4]                           gear the coming step starts in
===============  =====  ===============================  ================================================

Action spaces (``action_space=``): ``"paper"`` (Discrete(20): the paper's EM torques, -100..250 N.m evenly),
``"learning"`` (Discrete(36): the learning configuration's, -100, -90, ..., 250 N.m) or ``"continuous"``
(Box of one EM torque in N.m, ``torque_range`` default (-100, 250)). Rewards (``reward=``): ``"paper"`` (eqs.
26-28: 1 - equivalent fuel in kg per step) or ``"learning"`` (the learning configuration's offset and distance
credit). ``normalize=True`` maps the observations to [-1, 1] by their bounds and, for the continuous space, the
action [-1, 1] onto the torque range (``torque_of`` / ``action_of`` convert). ``render_mode="rgb_array"`` draws
speed, SOC and torques (``hevsim.render``).

Registered ids (``gymnasium.make`` and ``gymnasium.make_vec``, the latter backed by ``HevVectorEnv``):
``hevsim/Hev-v0`` (any cycle, no time limit) and ``hevsim/Hev-<cycle>-<actions>-<reward>-v0`` for cycle udds,
hwfet, wltc, actions paper, learning, continuous and reward paper, learning, each with ``max_episode_steps`` the
cycle's steps; the continuous ids are normalised (``normalize=True``).
"""

from __future__ import annotations

import json
from typing import Any, Callable, Optional, Sequence, Union

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _core, render as _render

__all__ = [
    "HevEnv",
    "HevVectorEnv",
    "Baseline",
    "BASELINES",
    "dp_bound",
    "charge_balanced",
    "run_policy",
    "parameter_names",
    "REGISTERED_IDS",
]

DEFAULT_OBSERVATION = ("vehicle_speed", "torque_demand", "soc")
#: The project's controllers by name (``Baseline(env, name)``).
BASELINES = ("ecms", "aecms", "pecms", "qlearning")


def parameter_names() -> list:
    """Every plant parameter ``params=`` accepts: the names of the HevPlant FMU's parameters."""
    return list(_core.parameter_names())


class _Scaling:
    """The affine maps between the physical and the normalised observations and continuous actions.

    Observation x -> (x - centre) / half-width, clipped to [-1, 1] (only rounding can leave it). Action a in
    [-1, 1] -> torque: the range's ends exactly at -1 and +1, else centre + half-width * a, clipped to the range.
    """

    def __init__(self, s: dict, normalize: bool):
        self.normalize = bool(normalize)
        self.low = np.array(s["low"], dtype=np.float64)
        self.high = np.array(s["high"], dtype=np.float64)
        self.obs_centre = (self.low + self.high) / 2.0
        self.obs_inv_half = 2.0 / (self.high - self.low)
        self.continuous = s["action_space"] == "continuous"
        if self.continuous:
            self.t_low, self.t_high = (float(x) for x in s["torque_range"])
            self.t_centre = (self.t_low + self.t_high) / 2.0
            self.t_half = (self.t_high - self.t_low) / 2.0
            self.torques = None
        else:
            self.torques = np.array(s["torques"], dtype=np.float64)

    def spaces(self):
        if self.normalize:
            m = len(self.low)
            obs = spaces.Box(low=-np.ones(m), high=np.ones(m), dtype=np.float64)
        else:
            obs = spaces.Box(low=self.low.copy(), high=self.high.copy(), dtype=np.float64)
        if self.continuous:
            if self.normalize:
                act = spaces.Box(low=-1.0, high=1.0, shape=(1,), dtype=np.float64)
            else:
                act = spaces.Box(low=self.t_low, high=self.t_high, shape=(1,), dtype=np.float64)
        else:
            act = spaces.Discrete(len(self.torques))
        return obs, act

    def observation(self, obs: np.ndarray) -> np.ndarray:
        if not self.normalize:
            return obs
        return np.clip((obs - self.obs_centre) * self.obs_inv_half, -1.0, 1.0)

    def physical_observation(self, obs) -> np.ndarray:
        """The physical values of an observation of this env (the inverse of the normalisation)."""
        obs = np.asarray(obs, dtype=np.float64)
        if not self.normalize:
            return obs.copy()
        return self.obs_centre + obs / self.obs_inv_half

    def torques_of(self, a: np.ndarray) -> np.ndarray:
        """EM torques [N.m] of normalised continuous actions (checked to lie in [-1, 1])."""
        if not np.all((a >= -1.0) & (a <= 1.0)):
            bad = a[~((a >= -1.0) & (a <= 1.0))]
            raise ValueError(f"action {float(bad[0])}: a normalised action must be in [-1, 1]")
        t = np.clip(self.t_centre + self.t_half * a, self.t_low, self.t_high)
        t = np.where(a == -1.0, self.t_low, t)
        return np.where(a == 1.0, self.t_high, t)

    def torque_of(self, action) -> float:
        if self.continuous:
            a = _scalar_action(action)
            if self.normalize:
                return float(self.torques_of(np.array([a]))[0])
            return a
        a = _scalar_action(action)
        if a != int(a) or not 0 <= a < len(self.torques):
            raise ValueError(f"action {action!r} is not an action index 0..{len(self.torques) - 1}")
        return float(self.torques[int(a)])

    def action_of(self, torque: float):
        t = _number("torque", torque)
        if self.continuous:
            if not self.t_low <= t <= self.t_high:
                raise ValueError(f"torque {t} N.m is outside the torque range [{self.t_low}, {self.t_high}]")
            if not self.normalize:
                return np.array([t])
            if t == self.t_low:
                return np.array([-1.0])
            if t == self.t_high:
                return np.array([1.0])
            return np.array([float(np.clip((t - self.t_centre) / self.t_half, -1.0, 1.0))])
        hits = np.flatnonzero(self.torques == t)
        if len(hits) == 0:
            raise ValueError(f"torque {t} N.m is none of this action space's torques {list(self.torques)}")
        return int(hits[0])


def _number(name: str, value) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: value {value!r} is not a number") from None


def _torque_range(value):
    if value is None:
        return None
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise ValueError(f"torque_range: value {value!r} is not a pair (low, high)") from None
    return _number("torque_range", lo), _number("torque_range", hi)


def _params(value) -> dict:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ValueError(f"params: value {value!r} is not a dict of parameter names to values")
    return dict(value)


def _spread(value) -> float:
    try:
        spread = float(value)
    except (TypeError, ValueError):
        spread = float("nan")
    if not (np.isfinite(spread) and 0.0 <= spread):
        raise ValueError(f"soc_init_spread: value {value!r} must be a finite number >= 0")
    return spread


def _scalar_action(action: Any) -> float:
    """The one number of an action; a shape or type that is not one action is a ValueError naming it. (The range
    is checked in Rust.)"""
    t = type(action)
    # The usual types first, without numpy's conversions: they cost more than the plant's step.
    if t is int or t is float or t is np.int64 or t is np.float64 or t is np.int32:
        return float(action)
    if t is np.ndarray and action.shape == (1,) and action.dtype.kind in "fiu":
        return float(action[0])
    a = np.asarray(action)
    if a.size != 1:
        raise ValueError(f"action {action!r}: expected one value, got shape {a.shape}")
    if a.dtype == np.bool_ or not (np.issubdtype(a.dtype, np.number)):
        raise ValueError(f"action {action!r}: not a number")
    return float(a.reshape(()))


class HevEnv(gym.Env):
    """One vehicle along a drive cycle (see the module documentation for spaces and rewards).

    ``cycle``: a built-in name (udds, hwfet, wltc, wltc_class3b) or a ``time_s,speed_mps`` CSV path. ``params``: plant
    parameters by their FMU names, e.g. ``{"mass": 1500, "arbitration": "follow"}``. ``soc_init_spread``: reset
    draws the initial SOC uniformly within ``soc_init +- spread`` from the env's seeded generator (0: always
    ``soc_init``); ``reset(options={"soc_init": x})`` sets it for one episode. The episode ends (``terminated``) at
    the end of the cycle; ``info`` then carries the episode's fuel, battery energy, trace validity and the
    0.30-corrected economy. A single episode cannot be charge-balanced: use ``charge_balanced``. ``normalize``:
    observations (and a continuous action) in [-1, 1]; ``render_mode``: None or ``"rgb_array"``. ``track_energy``:
    the episode's info also has the tractive energy at the wheels, ``tractive_positive_j`` and
    ``tractive_negative_j`` (the kinetic energy gained plus the road load's work, summed by sign over the 1 s
    steps; the plant then integrates its energy ledger, which costs part of every step).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        cycle: str = "udds",
        params: Optional[dict] = None,
        action_space: str = "paper",
        torque_range: Optional[Sequence[float]] = None,
        reward: str = "paper",
        observation: Sequence[str] = DEFAULT_OBSERVATION,
        soc_init_spread: float = 0.0,
        normalize: bool = False,
        render_mode: Optional[str] = None,
        track_energy: bool = False,
    ):
        if isinstance(observation, str):
            observation = [observation]
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: value {render_mode!r} is not None or 'rgb_array'")
        self._core = _core.Env(
            str(cycle), _params(params), action_space, _torque_range(torque_range), reward, list(observation)
        )
        self.track_energy = bool(track_energy)
        if self.track_energy:
            self._core.set_track_energy(True)
        info = self._core.spaces()
        self.spec_info = info
        self._scaling = _Scaling(info, normalize)
        self.normalize = self._scaling.normalize
        self.observation_space, self.action_space = self._scaling.spaces()
        self._continuous = info["action_space"] == "continuous"
        self.torques = None if self._continuous else np.array(info["torques"])
        self.feature_names = tuple(info["features"])
        self.units = tuple(info["units"])
        self.physical_low = self._scaling.low.copy()
        self.physical_high = self._scaling.high.copy()
        self.soc_init = info["soc_init"]
        self.soc_init_spread = _spread(soc_init_spread)
        self.render_mode = render_mode
        # neither normalisation nor rendering: the step does nothing but call the plant
        self._plain = not self.normalize and render_mode is None
        self._history = None
        self._episode_soc_init = self.soc_init

    def torque_of(self, action) -> float:
        """The EM torque command [N.m] that ``action`` (of this env's action space) applies."""
        return self._scaling.torque_of(action)

    def action_of(self, torque: float):
        """The action of this env's action space that applies the EM torque ``torque`` [N.m] (a discrete space:
        the index of exactly that torque; a normalised continuous one: the inverse of ``torque_of``)."""
        return self._scaling.action_of(torque)

    def physical_observation(self, obs) -> np.ndarray:
        """The observation in physical units (``units``), whether or not this env normalises."""
        return self._scaling.physical_observation(obs)

    def _record(self):
        if self.render_mode is None:
            return
        speed, soc, engine, em = self._core.sample()
        h = self._history
        h["speed"].append(speed)
        h["soc"].append(soc)
        h["engine_torque"].append(engine)
        h["em_torque"].append(em)

    def render(self):
        """The picture of the episode so far (``render_mode="rgb_array"``): a HEIGHT x WIDTH x 3 uint8 array."""
        if self.render_mode is None:
            return None
        if self._history is None:
            raise ValueError("render: call reset first")
        lim = self.spec_info
        soc_window = (float(lim["soc_window"][0]), float(lim["soc_window"][1]))
        return _render.draw(
            self._history, self._reference, soc_window, self._episode_soc_init, float(lim["torque_ref"])
        )

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        soc = None
        if options and "soc_init" in options:
            soc = _number("soc_init", options["soc_init"])
        elif self.soc_init_spread > 0.0:
            soc = float(self.soc_init + self.np_random.uniform(-self.soc_init_spread, self.soc_init_spread))
        obs = self._scaling.observation(np.array(self._core.reset(soc), dtype=np.float64))
        self._episode_soc_init = self.soc_init if soc is None else soc
        if self.render_mode is not None:
            self._reference = np.array(self._core.reference())
            self._history = {"speed": [], "soc": [], "engine_torque": [], "em_torque": []}
            self._record()
        return obs, {"soc_init": self._episode_soc_init}

    def step(self, action):
        if self._plain:
            obs, reward, terminated, fuel_rate, battery_power, cmd = self._core.step(_scalar_action(action))
        else:
            if self.normalize and self._continuous:
                a = self._scaling.torque_of(action)
            else:
                a = _scalar_action(action)
            obs, reward, terminated, fuel_rate, battery_power, cmd = self._core.step(a)
            if self.normalize:
                obs = self._scaling.observation(obs)
            if self.render_mode is not None:
                self._record()
        info = {"fuel_rate": fuel_rate, "battery_power": battery_power, "em_torque_cmd": cmd}
        if terminated:
            info["episode"] = self._core.episode_info()
            info.update(info["episode"])
        return obs, reward, terminated, False, info

    def episode_info(self) -> dict:
        """The figures of the episode so far (fuel, battery energy, trace validity, corrected economy)."""
        return self._core.episode_info()


class HevVectorEnv(VectorEnv):
    """``num_envs`` vehicles of one setup (``HevEnv``'s arguments), stepped in one call inside Rust.

    Autoreset: Gymnasium's default ``NEXT_STEP`` mode (the step after a vehicle's last one resets it, ignoring its
    action, with reward 0). With ``soc_init_spread`` an autoreset draws a new initial SOC from the env's generator;
    without, it starts from that vehicle's initial SOC at the last ``reset``. At the
    step that ends a vehicle's episode, ``info`` has the episode's figures (``info["fuel_g"][i]`` with the mask
    ``info["_fuel_g"]``). ``max_episode_steps`` (what ``gymnasium.make_vec`` passes from the id): a vehicle's
    episode is truncated after that many steps if the cycle has not ended it (None: the cycle's end only).
    ``normalize`` as in ``HevEnv``.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int,
        cycle: str = "udds",
        params: Optional[dict] = None,
        action_space: str = "paper",
        torque_range: Optional[Sequence[float]] = None,
        reward: str = "paper",
        observation: Sequence[str] = DEFAULT_OBSERVATION,
        soc_init_spread: float = 0.0,
        normalize: bool = False,
        max_episode_steps: Optional[int] = None,
    ):
        if isinstance(observation, str):
            observation = [observation]
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool)
            or not isinstance(max_episode_steps, (int, np.integer))
            or max_episode_steps < 1
        ):
            raise ValueError(f"max_episode_steps: value {max_episode_steps!r} must be None or an integer >= 1")
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs: value {num_envs!r} must be an integer >= 1")
        self._core = _core.Batch(
            int(num_envs), str(cycle), _params(params), action_space, _torque_range(torque_range), reward,
            list(observation),
        )
        info = self._core.spaces()
        self.spec_info = info
        self.num_envs = int(num_envs)
        self._scaling = _Scaling(info, normalize)
        self.normalize = self._scaling.normalize
        self._continuous = info["action_space"] == "continuous"
        self.single_observation_space, self.single_action_space = self._scaling.spaces()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.feature_names = tuple(info["features"])
        self.soc_init = info["soc_init"]
        self.soc_init_spread = _spread(soc_init_spread)
        self._truncated = np.zeros(self.num_envs, dtype=np.bool_)
        steps = int(info["steps"])
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        # a limit the cycle's end reaches first changes nothing, and costs nothing per step
        self._limit = self.max_episode_steps if self.max_episode_steps is not None and self.max_episode_steps < steps else None
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._pending = np.zeros(self.num_envs, dtype=np.bool_)

    def torque_of(self, action) -> float:
        """The EM torque command [N.m] that one vehicle's ``action`` applies (see ``HevEnv.torque_of``)."""
        return self._scaling.torque_of(action)

    def action_of(self, torque: float):
        """One vehicle's action that applies ``torque`` [N.m] (see ``HevEnv.action_of``)."""
        return self._scaling.action_of(torque)

    def physical_observation(self, obs) -> np.ndarray:
        """Observations in physical units, whether or not this env normalises."""
        return self._scaling.physical_observation(obs)

    def reset(self, *, seed=None, options: Optional[dict] = None):
        super().reset(seed=seed)
        n = self.num_envs
        if options and "soc_init" in options:
            s = np.broadcast_to(np.asarray(options["soc_init"], dtype=np.float64), (n,))
            socs = [float(x) for x in s]
        elif self.soc_init_spread > 0.0:
            d = self.np_random.uniform(-self.soc_init_spread, self.soc_init_spread, size=n)
            socs = [float(self.soc_init + x) for x in d]
        else:
            socs = [None] * n
        self._elapsed[:] = 0
        self._pending[:] = False
        return self._scaling.observation(self._core.reset(socs)), {}

    def step(self, actions):
        n = self.num_envs
        a = actions if type(actions) is np.ndarray else np.asarray(actions)
        if a.size != n or a.dtype.kind not in "fiu":
            raise ValueError(f"actions: expected {n} numbers, got {a.dtype} of shape {a.shape}")
        if a.dtype != np.float64 or a.ndim != 1 or not a.flags.c_contiguous:
            a = np.ascontiguousarray(a, dtype=np.float64).reshape(n)
        if self.normalize:
            if self._continuous:
                a = self._scaling.torques_of(a)
            obs, rewards, terminated = self._core.step(a)
            obs = self._scaling.observation(obs)
        else:
            obs, rewards, terminated = self._core.step(a)
        truncated = self._truncated.copy() if self._limit is None else self._truncate(terminated)
        infos: dict = {}
        if terminated.any():
            for i in np.flatnonzero(terminated):
                infos = self._add_info(infos, self._core.episode_info(int(i)), int(i))
                if self.soc_init_spread > 0.0:
                    # the vehicle's autoreset at the next step draws its own initial SOC
                    d = self.np_random.uniform(-self.soc_init_spread, self.soc_init_spread)
                    self._core.set_reset_soc(int(i), float(self.soc_init + d))
        if self._limit is not None and truncated.any():
            for i in np.flatnonzero(truncated):
                infos = self._add_info(infos, self._core.episode_info(int(i)), int(i))
                if self.soc_init_spread > 0.0:
                    d = self.np_random.uniform(-self.soc_init_spread, self.soc_init_spread)
                    self._core.set_reset_soc(int(i), float(self.soc_init + d))
        return obs, rewards, terminated, truncated, infos

    def _truncate(self, terminated: np.ndarray) -> np.ndarray:
        """The time limit: counts each vehicle's steps (a step that autoreset it starts the count again) and ends
        the episodes that reach the limit without the cycle ending them."""
        reset = self._pending
        self._elapsed = np.where(reset, 0, self._elapsed + 1)
        truncated = (self._elapsed >= self._limit) & ~terminated & ~reset
        for i in np.flatnonzero(truncated):
            self._core.end_episode(int(i))
        self._pending = terminated | truncated
        return truncated


#: The cycles, action spaces and rewards of the registered ids ``hevsim/Hev-<cycle>-<actions>-<reward>-v0``.
REGISTERED_CYCLES = ("udds", "hwfet", "wltc")
REGISTERED_ACTIONS = ("paper", "learning", "continuous")
REGISTERED_REWARDS = ("paper", "learning")


def _register() -> tuple:
    ids = ["hevsim/Hev-v0"]
    gym.register(id=ids[0], entry_point="hevsim:HevEnv", vector_entry_point="hevsim:HevVectorEnv")
    for cycle in REGISTERED_CYCLES:
        steps = _core.cycle_steps(cycle)
        for actions in REGISTERED_ACTIONS:
            for reward in REGISTERED_REWARDS:
                ids.append(f"hevsim/Hev-{cycle}-{actions}-{reward}-v0")
                gym.register(
                    id=ids[-1],
                    entry_point="hevsim:HevEnv",
                    vector_entry_point="hevsim:HevVectorEnv",
                    max_episode_steps=steps,
                    kwargs={
                        "cycle": cycle,
                        "action_space": actions,
                        "reward": reward,
                        # Gymnasium recommends Box actions in [-1, 1]; the torque range is the id's documentation
                        "normalize": actions == "continuous",
                    },
                )
    return tuple(ids)


#: Every id this package registers with Gymnasium.
REGISTERED_IDS = _register()


def _unwrapped(env) -> HevEnv:
    e = getattr(env, "unwrapped", env)
    if not isinstance(e, HevEnv):
        raise ValueError(f"env: {env!r} is not a hevsim.HevEnv")
    return e


class Baseline:
    """One of the project's controllers on an environment's vehicle: ``ecms``, ``aecms`` (adaptive ECMS),
    ``pecms`` (the predictive baseline) or ``qlearning`` (the paper's controller: ``warm_start`` cold / ecms /
    heuristic, ``learning`` train / off, ``config`` paper / learning, ``seed``, ``qtable_path``). The controller
    keeps its state between runs, so a ``qlearning`` baseline learns one iteration's run per ``run``.
    """

    def __init__(self, env, strategy: str, **settings):
        self.env = _unwrapped(env)
        self.strategy = strategy
        self._core = _core.Baseline(self.env._core, strategy, **settings)

    def run(self, soc_init: Optional[float] = None) -> dict:
        """One episode from ``soc_init`` (None: the env's): the episode's info, with ``run_kind`` and the
        ``commands`` [N.m] of every step. The env is left at the end of that episode."""
        info, kind, commands = self._core.run(self.env._core, soc_init)
        info["run_kind"] = kind
        info["commands"] = np.array(commands)
        return info


def dp_bound(env, soc_points: int = 2001, soc_init: Optional[float] = None, threads: int = 0) -> dict:
    """The DP bound of the env's cycle and vehicle (charge-sustaining, quasi-static; ``hevsim optimal``'s): its
    summary (``fuel_g``, ``economy``, ``soc_final``, ...) and ``em_torque_schedule`` [N.m per step]."""
    e = _unwrapped(env)
    summary, schedule = _core.dp_bound(e._core, int(soc_points), soc_init, int(threads))
    out = json.loads(summary)
    out["em_torque_schedule"] = np.array(schedule)
    return out


Policy = Union[str, Baseline, Callable[[np.ndarray], Any]]


def run_policy(env, policy: Policy, soc_init: Optional[float] = None) -> dict:
    """One whole episode of ``policy`` (a callable obs -> action, a ``Baseline`` or a baseline's name) from
    ``soc_init``; returns the episode's info."""
    e = _unwrapped(env)
    if isinstance(policy, str):
        policy = Baseline(e, policy, learning="off") if policy == "qlearning" else Baseline(e, policy)
    if isinstance(policy, Baseline):
        return policy.run(soc_init)
    if not callable(policy):
        raise ValueError(f"policy: {policy!r} is neither callable nor a baseline name ({', '.join(BASELINES)})")
    obs, _ = e.reset(options=None if soc_init is None else {"soc_init": soc_init})
    while True:
        obs, _, terminated, truncated, info = e.step(policy(obs))
        if terminated or truncated:
            return info["episode"]


def charge_balanced(env, policy: Policy, soc_inits: Optional[Sequence[float]] = None) -> dict:
    """The charge-balanced economy of ``policy`` on the env's cycle (``optimal::charge_balance``): runs from the
    initial SOCs 0.57 / 0.6 / 0.63 (or ``soc_inits``), SAE J1711's fuel-versus-NEC regression at NEC = 0 when it is
    well conditioned, else back-to-back repeats from the nominal SOC until one is charge-sustaining. One episode
    alone cannot be charge-balanced; this drives the episodes it needs. The policy must not change between runs
    (a learning ``Baseline`` would): the name ``"qlearning"`` is the controller with learning off on an empty
    table; for a trained table pass ``Baseline(env, "qlearning", learning="off", qtable_path=...)``. Returns ``method``, ``fuel_g``, ``mpg``, ``raw_mpg``, ``corrected_mpg``,
    ``runs``, ``repeats``, ``regression``, ``trace_followed``, ...
    """
    e = _unwrapped(env)
    if isinstance(policy, str):
        policy = Baseline(e, policy, learning="off") if policy == "qlearning" else Baseline(e, policy)
    socs = None if soc_inits is None else [float(s) for s in soc_inits]
    return json.loads(_core.charge_balanced(e._core, lambda soc: run_policy(e, policy, soc), socs))
