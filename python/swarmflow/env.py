"""Learning environments over a swarmflow scenario: a PettingZoo
``ParallelEnv`` with one agent per robot (:func:`parallel_env`), and a
vector environment of many worlds at once (:func:`vector_env`).

Each robot observes what it senses itself (float32, flat), built in Rust
through the neighbour grid (``Simulation.observe``):

- the flow's velocity at it (2);
- the unit direction to its goal (2): the nearest sink, else the uniform
  flow's direction;
- the offsets of the ``k_neighbors`` nearest neighbours it follows (in
  sensor range, in view, in sight, as the scenario's swarm laws say, and
  as it senses them: ``[sense]``'s delay, dropout and noise), then a 0/1
  mask of which slots are filled (``3 k_neighbors``);
- the offsets of the centres of the ``k_obstacles`` nearest obstacles (the
  nearest circle first) and their flow radii, then a mask
  (``4 k_obstacles``);
- for robots with a heading (``[robot] model`` other than ``"point"``),
  ``cos`` and ``sin`` of its own heading (2).

The neighbours are those the laws would have it follow; switching, which
turns the swarm term off near obstacles, is not applied to the observation.

Its action (``action="velocity"``, the default) is an extra velocity
``(ux, uy)``, scaled back onto the disk of radius ``max_speed`` when
longer, added to its eq. 12 command for the step; with
``action="unicycle"`` (unicycles and differential drives) it is the
robot's own forward speed and turn rate ``(s, omega)``, clipped to its
limits, which replace the tracking of the command. Its reward for a step
is its progress towards the goal (the decrease of its distance to the
nearest sink, or its advance along the uniform flow's direction) minus
``collision_penalty`` if the step ends with it touching a body. A robot is
terminated when a step ends with it arrived (inside a sink's capture
radius, or past the goal line); every other robot is truncated when the
scenario's duration is over.

>>> from swarmflow.env import parallel_env
>>> env = parallel_env("paper/fig10")
>>> obs, infos = env.reset(seed=1)
"""

from __future__ import annotations

import functools
import math
import os
from typing import Any, Optional, Sequence, Union

import numpy as np

try:
    from gymnasium import spaces
    from pettingzoo import ParallelEnv
except ImportError as e:  # pragma: no cover - exercised without the extra
    raise ImportError(
        "swarmflow.env needs PettingZoo and Gymnasium: pip install './python[env]'"
    ) from e

from ._core import Batch, Scenario, Simulation

__all__ = ["SwarmflowParallelEnv", "SwarmflowVectorEnv", "parallel_env", "vector_env", "GymnasiumVectorEnv"]

ACTIONS = ("velocity", "unicycle")


def _whole(name: str, value: Any, least: int) -> int:
    """A whole number argument (int or NumPy integer, not bool), at least
    ``least``: a ValueError that names it otherwise (1.5 is not truncated)."""
    if isinstance(value, np.integer):
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int) or value < least:
        raise ValueError(f"{name}: {value!r}: expected an integer >= {least}")
    return value


def _penalty(value: Any) -> float:
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"collision_penalty: {value!r}: expected a finite number")
    return float(value)


def _seed(seed: Any) -> Optional[int]:
    if seed is None:
        return None
    return _whole("seed", seed, 0)


def _scenario(scenario: Union[Scenario, str, "os.PathLike[str]"], set: Union[None, str, Sequence[str]]) -> Scenario:
    # One override or a list of them (a string is not split into letters).
    sets = [set] if isinstance(set, str) else list(set or [])
    if isinstance(scenario, (str, os.PathLike)):
        return Scenario.load(os.fspath(scenario), set=sets)
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario: expected a Scenario or a path, got {type(scenario).__name__}")
    if sets:
        return scenario.with_set(sets)
    return scenario


class _Rules:
    """What both environments share: the goal, the progress measure, the
    action's limits and its conversion."""

    def __init__(self, scenario: Scenario, max_speed: Optional[float], action: str) -> None:
        if action not in ACTIONS:
            raise ValueError(f"action: {action!r}: expected one of {ACTIONS}")
        self.scenario = scenario
        self.sinks = scenario.sinks()
        u = scenario.uniform
        angle = math.radians(u[1]) if u else 0.0
        self.flow_dir = np.array([math.cos(angle), math.sin(angle)])
        if max_speed is None:
            max_speed = u[0] if u else 1.0
        if isinstance(max_speed, np.generic):
            max_speed = max_speed.item()
        # The action's bounds are float32: a speed past its range would be inf.
        f32 = float(np.finfo(np.float32).max)
        if isinstance(max_speed, bool) or not (isinstance(max_speed, (int, float)) and 0 < max_speed <= f32):
            raise ValueError(f"max_speed: {max_speed!r}: expected a finite number > 0 (at most {f32:.3e}, float32's largest)")
        self.max_speed = float(max_speed)
        self.action = action

    def limits(self, sim: Simulation) -> tuple[float, float]:
        """The unicycle action's bounds: the robot's limits where it has
        them, else ``max_speed`` and pi rad/s."""
        lim = sim.robot_limits
        if lim is None:
            raise ValueError(
                "action='unicycle' needs robots with a heading ([robot] model = \"unicycle\" or \"diff-drive\")"
            )
        s, w = lim
        return (s if math.isfinite(s) else self.max_speed, w if math.isfinite(w) else math.pi)

    def progress(self, pos: np.ndarray) -> np.ndarray:
        """The progress measure at positions ``(..., 2)``: minus the distance
        to the nearest sink, or the advance along the flow's direction."""
        if len(self.sinks):
            d = self.sinks[:, :2] - pos[..., None, :]
            return -np.hypot(d[..., 0], d[..., 1]).min(axis=-1)
        return pos @ self.flow_dir

    def clip(self, u: np.ndarray, limits: Optional[tuple[float, float]]) -> np.ndarray:
        """Actions ``(..., 2)`` within their bounds (finite ones only)."""
        if not np.isfinite(u).all():
            raise ValueError("actions must be finite")
        if self.action == "unicycle":
            s, w = limits
            return np.stack([np.clip(u[..., 0], -s, s), np.clip(u[..., 1], -w, w)], axis=-1)
        # Scaled back onto the disk (overflow-free: by the larger component).
        big = np.maximum(np.abs(u[..., 0]), np.abs(u[..., 1]))
        # A length past f64's range is capped like any other, not zeroed.
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            scaled = np.where(big[..., None] > 0, u / np.where(big > 0, big, 1.0)[..., None], 0.0)
            norm = np.hypot(scaled[..., 0], scaled[..., 1])
            speed = big * norm
            factor = np.where(speed > self.max_speed, self.max_speed / np.where(speed > 0, speed, 1.0), 1.0)
            unit = scaled / np.where(norm > 0, norm, 1.0)[..., None]
        return np.where(np.isfinite(speed)[..., None], u * factor[..., None], unit * self.max_speed)


class SwarmflowParallelEnv(ParallelEnv):
    """One robot per PettingZoo agent; see the module's documentation."""

    metadata = {"name": "swarmflow_v0", "render_modes": []}

    def __init__(
        self,
        scenario: Union[Scenario, str],
        *,
        set: Optional[Sequence[str]] = None,
        k_neighbors: int = 4,
        k_obstacles: int = 2,
        max_speed: Optional[float] = None,
        collision_penalty: float = 10.0,
        steps_per_action: int = 1,
        threads: Optional[int] = None,
        action: str = "velocity",
    ) -> None:
        scenario = _scenario(scenario, set)
        k_neighbors, k_obstacles = _whole("k_neighbors", k_neighbors, 0), _whole("k_obstacles", k_obstacles, 0)
        steps_per_action = _whole("steps_per_action", steps_per_action, 1)
        collision_penalty = _penalty(collision_penalty)
        self._base = scenario
        self._scenario = scenario
        self._rules = _Rules(scenario, max_speed, action)
        self.max_speed = self._rules.max_speed
        self.action = action
        self.k_neighbors = int(k_neighbors)
        self.k_obstacles = int(k_obstacles)
        self.collision_penalty = float(collision_penalty)
        self.steps_per_action = int(steps_per_action)
        self.threads = threads
        probe = Simulation(scenario, threads=threads)
        self._n = len(probe)
        self._heading = probe.headings is not None
        self._limits = self._rules.limits(probe) if action == "unicycle" else None
        self.possible_agents = [f"robot_{i}" for i in range(self._n)]
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self.agents: list[str] = []
        self._obs_dim = 4 + 3 * self.k_neighbors + 4 * self.k_obstacles + (2 if self._heading else 0)
        self._sim: Optional[Simulation] = None

    # Spaces: the same object for an agent every time (PettingZoo's rule).
    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent: str) -> spaces.Box:
        return spaces.Box(-np.inf, np.inf, shape=(self._obs_dim,), dtype=np.float32)

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent: str) -> spaces.Box:
        if self.action == "unicycle":
            s, w = self._limits
            return spaces.Box(np.array([-s, -w], dtype=np.float32), np.array([s, w], dtype=np.float32), dtype=np.float32)
        m = np.float32(self.max_speed)
        return spaces.Box(-m, m, shape=(2,), dtype=np.float32)

    @property
    def simulation(self) -> Simulation:
        """The simulation behind the environment (after ``reset``)."""
        if self._sim is None:
            raise RuntimeError("call reset() first")
        return self._sim

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        seed = _seed(seed)
        if seed is not None:
            self._scenario = self._base.with_set([f"sim.seed={seed}"])
        self._sim = Simulation(self._scenario, threads=self.threads)
        self.agents = self.possible_agents[:]
        obs = self._observations()
        return {a: obs[self._index[a]] for a in self.agents}, {a: {} for a in self.agents}

    def _observations(self) -> np.ndarray:
        return self.simulation.observe(self.k_neighbors, self.k_obstacles)

    def step(self, actions: dict[str, Any]):
        sim = self.simulation
        live = list(self.agents)
        act = np.zeros((self._n, 2))
        for a, value in actions.items():
            if a not in self._index:
                raise ValueError(f"{a!r}: not an agent of this environment (robot_0 to robot_{self._n - 1})")
            if a not in live:
                continue
            u = np.asarray(value, dtype=np.float64).reshape(2)
            if not np.isfinite(u).all():
                raise ValueError(f"{a}: the action {u} is not finite")
            act[self._index[a]] = u
        act = self._rules.clip(act, self._limits)
        before = self._rules.progress(sim.positions)
        if not sim.finished:
            if self.action == "unicycle":
                sim.step(self.steps_per_action, drive=act)
            else:
                sim.step(self.steps_per_action, extra_velocity=act)
        pos = sim.positions
        inside = sim.touching()
        reward = (self._rules.progress(pos) - before) - self.collision_penalty * inside
        arrived = sim.arrived_now()
        finished = sim.finished
        obs = self._observations()
        observations, rewards, terminations, truncations, infos = {}, {}, {}, {}, {}
        for a in live:
            i = self._index[a]
            observations[a] = obs[i]
            rewards[a] = float(reward[i])
            terminations[a] = bool(arrived[i])
            truncations[a] = bool(finished and not arrived[i])
            infos[a] = {"inside": bool(inside[i])}
        self.agents = [a for a in live if not (terminations[a] or truncations[a])]
        return observations, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        """The whole swarm's positions and velocities, ``(N, 4)`` float32."""
        sim = self.simulation
        return np.concatenate([sim.positions, sim.velocities], axis=1).astype(np.float32)

    def close(self) -> None:
        self._sim = None


def parallel_env(scenario: Union[Scenario, str], **kwargs: Any) -> SwarmflowParallelEnv:
    """A :class:`SwarmflowParallelEnv` of ``scenario`` (a :class:`Scenario`,
    a file path or a built-in name such as ``"paper/fig10"``)."""
    return SwarmflowParallelEnv(scenario, **kwargs)


class SwarmflowVectorEnv:
    """``num_envs`` worlds of one scenario stepped together in Rust
    (:class:`swarmflow.Batch`), every array laid out ``(num_envs,
    num_agents, ...)`` (as VMAS and TorchRL lay theirs out).

    The rules are :class:`SwarmflowParallelEnv`'s, world by world: the same
    observations, actions, rewards, terminations and truncations. A robot
    that has terminated or been truncated keeps its flag, gets reward 0,
    and its action is ignored; a world whose every robot is done is reset
    at once (automatic reset): the observation returned for it is its new
    episode's first, the last one of the episode that ended is in
    ``infos["final_observation"][w]`` (``infos["_final_observation"][w]``
    says which worlds; ``infos["episode_ended"]`` the same).

    Seeding is Gymnasium's vector rule: ``reset(seed=s)`` gives world ``w``
    the seed ``s + w`` (without a seed, world ``w`` keeps its seed, first
    ``w``); a world reset automatically takes its seed plus ``num_envs``.
    """

    metadata = {"autoreset_mode": "same-step"}

    def __init__(
        self,
        scenario: Union[Scenario, str],
        num_envs: int,
        *,
        set: Optional[Sequence[str]] = None,
        k_neighbors: int = 4,
        k_obstacles: int = 2,
        max_speed: Optional[float] = None,
        collision_penalty: float = 10.0,
        steps_per_action: int = 1,
        threads: Optional[int] = None,
        action: str = "velocity",
    ) -> None:
        scenario = _scenario(scenario, set)
        num_envs = _whole("num_envs", num_envs, 1)
        k_neighbors, k_obstacles = _whole("k_neighbors", k_neighbors, 0), _whole("k_obstacles", k_obstacles, 0)
        steps_per_action = _whole("steps_per_action", steps_per_action, 1)
        collision_penalty = _penalty(collision_penalty)
        self._rules = _Rules(scenario, max_speed, action)
        self.scenario = scenario
        self.num_envs = num_envs
        self.k_neighbors, self.k_obstacles = int(k_neighbors), int(k_obstacles)
        self.collision_penalty = float(collision_penalty)
        self.steps_per_action = int(steps_per_action)
        self.action = action
        self.max_speed = self._rules.max_speed
        self._batch = Batch(scenario, worlds=num_envs, seeds=list(range(num_envs)), threads=threads)
        probe = Simulation(scenario, threads=threads)
        self._limits = self._rules.limits(probe) if action == "unicycle" else None
        self.num_agents = self._batch.agents
        self.observation_size = self._batch.observation_size(self.k_neighbors, self.k_obstacles)
        self.single_observation_space = spaces.Box(
            -np.inf, np.inf, shape=(self.num_agents, self.observation_size), dtype=np.float32
        )
        if action == "unicycle":
            s, w = self._limits
            low = np.tile(np.array([-s, -w], dtype=np.float32), (self.num_agents, 1))
            self.single_action_space = spaces.Box(low, -low, dtype=np.float32)
        else:
            m = np.float32(self.max_speed)
            self.single_action_space = spaces.Box(-m, m, shape=(self.num_agents, 2), dtype=np.float32)
        self.observation_space = spaces.Box(
            -np.inf, np.inf, shape=(num_envs, self.num_agents, self.observation_size), dtype=np.float32
        )
        self.action_space = spaces.Box(
            np.broadcast_to(self.single_action_space.low, (num_envs, self.num_agents, 2)),
            np.broadcast_to(self.single_action_space.high, (num_envs, self.num_agents, 2)),
            dtype=np.float32,
        )
        self._obs = np.zeros((num_envs, self.num_agents, self.observation_size), dtype=np.float32)
        self._done = np.zeros((num_envs, self.num_agents), dtype=bool)
        self._terminated = np.zeros((num_envs, self.num_agents), dtype=bool)
        self._truncated = np.zeros((num_envs, self.num_agents), dtype=bool)
        self._pos = np.zeros((num_envs, self.num_agents, 2))
        self._started = False

    @property
    def batch(self) -> Batch:
        """The worlds behind the environment."""
        return self._batch

    def _observe(self) -> np.ndarray:
        self._batch.observe_into(self._obs, self.k_neighbors, self.k_obstacles)
        return self._obs.copy()

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        seed = _seed(seed)
        seeds = [seed + w for w in range(self.num_envs)] if seed is not None else None
        self._batch.reset(None, seeds)
        self._started = True
        self._done[:] = False
        self._terminated[:] = False
        self._truncated[:] = False
        return self._observe(), {}

    def step(self, actions):
        if not self._started:
            raise RuntimeError("call reset() first")
        b = self._batch
        act = np.asarray(actions, dtype=np.float64)
        if act.shape != (self.num_envs, self.num_agents, 2):
            raise ValueError(f"actions: expected shape ({self.num_envs}, {self.num_agents}, 2), got {act.shape}")
        act = self._rules.clip(act, self._limits)
        act[self._done] = 0.0
        b.positions_into(self._pos)
        before = self._rules.progress(self._pos)
        if self.action == "unicycle":
            b.step(self.steps_per_action, drive=act)
        else:
            b.step(self.steps_per_action, extra_velocity=act)
        b.positions_into(self._pos)
        inside = b.touching()
        reward = (self._rules.progress(self._pos) - before) - self.collision_penalty * inside
        reward[self._done] = 0.0
        arrived = b.arrived_now()
        finished = b.finished
        self._terminated |= arrived & ~self._done
        self._truncated |= finished[:, None] & ~arrived & ~self._done
        self._done = self._terminated | self._truncated
        terminations, truncations = self._terminated.copy(), self._truncated.copy()
        obs = self._observe()
        ended = self._done.all(axis=1)
        infos: dict[str, Any] = {"inside": inside, "episode_ended": ended}
        if ended.any():
            infos["final_observation"] = np.where(ended[:, None, None], obs, 0.0).astype(np.float32)
            infos["_final_observation"] = ended
            worlds = np.flatnonzero(ended)
            seeds = [b.seeds[w] + self.num_envs for w in worlds]
            b.reset(worlds, seeds)
            self._done[ended] = False
            self._terminated[ended] = False
            self._truncated[ended] = False
            fresh = self._observe()
            obs[ended] = fresh[ended]
        return obs, reward.astype(np.float32), terminations, truncations, infos

    def close(self) -> None:
        pass


def vector_env(scenario: Union[Scenario, str], num_envs: int, **kwargs: Any) -> SwarmflowVectorEnv:
    """A :class:`SwarmflowVectorEnv`: ``num_envs`` worlds of ``scenario``."""
    return SwarmflowVectorEnv(scenario, num_envs, **kwargs)


class GymnasiumVectorEnv:
    """The vector environment in the shape of Gymnasium's ``VectorEnv``
    (one observation and one action per world): each world's robots are
    flattened into one row, ``(num_agents * observation_size)`` values, and
    its action into ``(num_agents * 2)``; its reward is the sum of its
    robots', and it terminates when every robot is done. This is the
    single-agent view Gymnasium's API allows; per-robot rewards and
    terminations are in ``infos["agent_rewards"]``, ``["agent_terminations"]``
    and ``["agent_truncations"]``.
    """

    metadata = {"autoreset_mode": "same-step"}

    def __init__(self, scenario: Union[Scenario, str], num_envs: int, **kwargs: Any) -> None:
        self.env = SwarmflowVectorEnv(scenario, num_envs, **kwargs)
        self.num_envs = num_envs
        a, w = self.env.num_agents, self.env.observation_size
        self.single_observation_space = spaces.Box(-np.inf, np.inf, shape=(a * w,), dtype=np.float32)
        low = self.env.single_action_space.low.reshape(-1)
        self.single_action_space = spaces.Box(low, -low, dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(num_envs, a * w), dtype=np.float32)
        self.action_space = spaces.Box(np.tile(low, (num_envs, 1)), np.tile(-low, (num_envs, 1)), dtype=np.float32)

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        obs, info = self.env.reset(seed=seed, options=options)
        return obs.reshape(self.num_envs, -1), info

    def step(self, actions):
        a = np.asarray(actions).reshape(self.num_envs, self.env.num_agents, 2)
        obs, rew, term, trunc, info = self.env.step(a)
        ended = info["episode_ended"]
        info = dict(info, agent_rewards=rew, agent_terminations=term, agent_truncations=trunc)
        if "final_observation" in info:
            info["final_observation"] = info["final_observation"].reshape(self.num_envs, -1)
        return obs.reshape(self.num_envs, -1), rew.sum(axis=1), ended & term.all(axis=1), ended & ~term.all(axis=1), info

    def close(self) -> None:
        self.env.close()
