"""A PettingZoo environment over a swarmflow scenario: one agent per robot.

Each robot observes what it senses itself (float32, flat):

- the flow's velocity at it (2);
- the unit direction to its goal (2): the nearest sink, else the uniform
  flow's direction;
- the offsets of the ``k_neighbors`` nearest neighbours it follows (in
  sensor range, in view, in sight, as the scenario's swarm laws say), then
  a 0/1 mask of which slots are filled (``3 k_neighbors``);
- the offsets of the centres of the ``k_obstacles`` nearest obstacles (the
  nearest circle first) and their flow radii, then a mask
  (``4 k_obstacles``).

The neighbours are those the laws would have it follow; switching, which
turns the swarm term off near obstacles, is not applied to the observation.

Its action is an extra velocity ``(ux, uy)``, scaled back onto the disk of
radius ``max_speed`` when longer, added to its eq. 12 velocity for the step
(``Simulation.step``'s ``extra_velocity``). Its reward for a step is its
progress towards the goal (the decrease of its distance to the nearest
sink, or its advance along the uniform flow's direction) minus
``collision_penalty`` if the step ends with it inside a body. A robot is
terminated when a step ends with it arrived (inside a sink's capture radius,
or past the goal line); every other robot is truncated when the scenario's
duration is over.

>>> from swarmflow.env import parallel_env
>>> env = parallel_env("paper/fig10")
>>> obs, infos = env.reset(seed=1)
"""

from __future__ import annotations

import functools
from typing import Any, Optional, Sequence, Union

import numpy as np

try:
    from gymnasium import spaces
    from pettingzoo import ParallelEnv
except ImportError as e:  # pragma: no cover - exercised without the extra
    raise ImportError(
        "swarmflow.env needs PettingZoo and Gymnasium: pip install './python[env]'"
    ) from e

from ._core import Scenario, Simulation

__all__ = ["SwarmflowParallelEnv", "parallel_env"]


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
    ) -> None:
        if isinstance(scenario, str):
            scenario = Scenario.load(scenario, set=list(set or []))
        elif set:
            scenario = scenario.with_set(list(set))
        if k_neighbors < 0 or k_obstacles < 0:
            raise ValueError("k_neighbors and k_obstacles must be >= 0")
        if steps_per_action < 1:
            raise ValueError("steps_per_action must be >= 1")
        self._base = scenario
        self._scenario = scenario
        self.k_neighbors = int(k_neighbors)
        self.k_obstacles = int(k_obstacles)
        self.collision_penalty = float(collision_penalty)
        self.steps_per_action = int(steps_per_action)
        self.threads = threads
        starts = scenario.starts()
        self._n = len(starts)
        uniform = scenario.uniform
        if max_speed is None:
            max_speed = uniform[0] if uniform else 1.0
        self.max_speed = float(max_speed)
        self.possible_agents = [f"robot_{i}" for i in range(self._n)]
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self.agents: list[str] = []
        self._obs_dim = 4 + 3 * self.k_neighbors + 4 * self.k_obstacles
        self._sim: Optional[Simulation] = None

    # Spaces: the same object for an agent every time (PettingZoo's rule).
    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent: str) -> spaces.Box:
        return spaces.Box(-np.inf, np.inf, shape=(self._obs_dim,), dtype=np.float32)

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent: str) -> spaces.Box:
        m = np.float32(self.max_speed)
        return spaces.Box(-m, m, shape=(2,), dtype=np.float32)

    @property
    def simulation(self) -> Simulation:
        """The simulation behind the environment (after ``reset``)."""
        if self._sim is None:
            raise RuntimeError("call reset() first")
        return self._sim

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        if seed is not None:
            self._scenario = self._base.with_set([f"sim.seed={int(seed)}"])
        self._sim = Simulation(self._scenario, threads=self.threads)
        self._obstacles = self._scenario.obstacles()
        self._sinks = self._scenario.sinks()
        u = self._scenario.uniform
        angle = np.radians(u[1]) if u else 0.0
        self._flow_dir = np.array([np.cos(angle), np.sin(angle)])
        self.agents = self.possible_agents[:]
        obs = self._observations()
        return {a: obs[self._index[a]] for a in self.agents}, {a: {} for a in self.agents}

    def _goal_direction(self, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unit directions to the goal and the progress measure per agent."""
        if len(self._sinks):
            d = self._sinks[None, :, :2] - pos[:, None, :]
            dist = np.hypot(d[..., 0], d[..., 1])
            k = np.argmin(dist, axis=1)
            rows = np.arange(len(pos))
            to = d[rows, k]
            near = dist[rows, k]
            with np.errstate(invalid="ignore", divide="ignore"):
                unit = np.where(near[:, None] > 0, to / near[:, None], 0.0)
            return unit, -near
        unit = np.broadcast_to(self._flow_dir, pos.shape)
        return unit, pos @ self._flow_dir

    def _observations(self) -> np.ndarray:
        sim = self.simulation
        s = sim.sensing(self.k_neighbors, self.k_obstacles)
        pos = sim.positions
        unit, _ = self._goal_direction(pos)
        n = len(pos)
        parts = [
            s["flow"],
            unit,
            s["neighbors"].reshape(n, -1),
            s["neighbor_mask"].astype(np.float64),
            s["obstacles"].reshape(n, -1),
            s["obstacle_mask"].astype(np.float64),
        ]
        return np.concatenate(parts, axis=1).astype(np.float32)

    def _inside(self, pos: np.ndarray) -> np.ndarray:
        """In a body or on its surface (where solid bodies put a robot that
        ran into one), the bodies where they are now."""
        if len(self._obstacles) == 0:
            return np.zeros(len(pos), dtype=bool)
        obstacles = self.simulation.obstacles()
        d = pos[:, None, :] - obstacles[None, :, :2]
        touch = obstacles[None, :, 3] * (1.0 + 1e-9)
        return (np.hypot(d[..., 0], d[..., 1]) <= touch).any(axis=1)

    def _arrived(self, pos: np.ndarray) -> np.ndarray:
        """Arrival at the positions (MODEL.md section 7): inside a capture
        radius, or past the goal line; or arrived before."""
        done = np.array(self.simulation.arrived, dtype=bool)
        sinks = self._sinks[self._sinks[:, 3] > 0] if len(self._sinks) else self._sinks
        if len(sinks):
            d = pos[:, None, :] - sinks[None, :, :2]
            done |= ((d**2).sum(axis=2) <= sinks[None, :, 3] ** 2).any(axis=1)
        goal = self._scenario.goal_x
        if goal is not None:
            done |= pos @ self._flow_dir >= goal
        return done

    def step(self, actions: dict[str, Any]):
        sim = self.simulation
        live = list(self.agents)
        extra = np.zeros((self._n, 2))
        for a, act in actions.items():
            if a not in self._index:
                raise ValueError(f"{a!r}: not an agent of this environment (robot_0 to robot_{self._n - 1})")
            if a not in live:
                continue
            u = np.asarray(act, dtype=np.float64).reshape(2)
            if not np.isfinite(u).all():
                raise ValueError(f"{a}: the action {u} is not finite")
            speed = float(np.hypot(u[0], u[1]))
            if speed > self.max_speed:
                u = u * (self.max_speed / speed)
            extra[self._index[a]] = u
        _, before = self._goal_direction(sim.positions)
        if not sim.finished:
            sim.step(self.steps_per_action, extra_velocity=extra)
        pos = sim.positions
        _, after = self._goal_direction(pos)
        inside = self._inside(pos)
        reward = (after - before) - self.collision_penalty * inside
        arrived = self._arrived(pos)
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
