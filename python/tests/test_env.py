"""The PettingZoo environment: PettingZoo's own API test, and the action
as an extra velocity, the reward and the ends of an episode."""

import numpy as np
import pytest

pytest.importorskip("pettingzoo")

from pettingzoo.test import parallel_api_test  # noqa: E402

import swarmflow  # noqa: E402
from swarmflow.env import parallel_env  # noqa: E402

SINK = """
name = "to-the-sink"
[flow]
sinks = [ { at = [6.0, 0.0], strength = 4.0, capture = 0.5 } ]
[[obstacles]]
center = [3.0, 2.5]
radius = 0.7
[swarm]
sensor_range = 3.0
[agents]
positions = [[0.0, 0.0], [0.0, 1.0], [0.5, -0.5]]
[sim]
dt = 0.01
duration = 6.0
"""


def test_parallel_api_test_passes():
    env = parallel_env("paper/fig10", set=["sim.duration=0.2"])
    parallel_api_test(env, num_cycles=200)
    env = parallel_env(swarmflow.Scenario.from_toml(SINK), k_neighbors=2, k_obstacles=1)
    parallel_api_test(env, num_cycles=700)


def test_observation_layout_and_seeded_resets():
    env = parallel_env("paper/fig11", k_neighbors=3, k_obstacles=2)
    obs, infos = env.reset(seed=5)
    assert set(obs) == set(env.possible_agents) and len(obs) == 15
    o = obs["robot_0"]
    assert o.shape == (4 + 3 * 3 + 4 * 2,) and o.dtype == np.float32
    sim = env.simulation
    # The flow at the robot, then the unit direction to the goal.
    np.testing.assert_allclose(o[:2], sim.sensing(3, 2)["flow"][0], rtol=1e-6)
    assert abs(np.hypot(o[2], o[3]) - 1.0) < 1e-6
    first = sim.positions.copy()
    env.reset(seed=5)
    np.testing.assert_array_equal(env.simulation.positions, first)
    env.reset(seed=6)
    assert not np.array_equal(env.simulation.positions, first)


def test_actions_drive_robots_and_rewards_count_progress():
    s = swarmflow.Scenario.from_toml(SINK)
    env = parallel_env(s, max_speed=2.0)
    env.reset()
    idle = swarmflow.Simulation(s)
    idle.step()
    obs, rew, term, trunc, info = env.step({"robot_0": np.array([0.0, 5.0]), "robot_1": np.zeros(2)})
    pos = env.simulation.positions
    # Robot 0 moved up by the clipped extra velocity (2.0 * dt) beyond the
    # idle run; robot 1 got none; robot 2 (no action) none.
    assert abs(pos[0, 1] - idle.positions[0, 1] - 2.0 * 0.01) < 1e-12
    np.testing.assert_array_equal(pos[1:], idle.positions[1:])
    # Everyone moves towards the sink: positive progress, no collision.
    assert all(r > 0 for r in rew.values()), rew
    # Run the episode out: every robot ends (arrives or is truncated).
    steps = 1
    while env.agents:
        actions = {a: np.zeros(2, dtype=np.float32) for a in env.agents}
        _, _, term, trunc, _ = env.step(actions)
        steps += 1
    assert steps <= env.simulation.steps + 1
    assert env.simulation.arrived.sum() >= 1


def test_a_collision_costs_the_penalty():
    toml = SINK.replace("center = [3.0, 2.5]", "center = [0.0, 1.25]").replace("radius = 0.7", "radius = 0.2")
    env = parallel_env(swarmflow.Scenario.from_toml(toml), collision_penalty=10.0, max_speed=50.0)
    env.reset()
    # Robot 1 at (0, 1) pushed up into the body at (0, 1.25).
    _, rew, _, _, info = env.step({"robot_1": np.array([0.0, 25.0])})
    assert info["robot_1"]["inside"] and rew["robot_1"] < -9.0
    assert not info["robot_0"]["inside"]


def test_arrival_ends_the_step_that_reaches_the_sink_and_actions_are_checked():
    env = parallel_env(swarmflow.Scenario.from_toml(SINK), max_speed=1.0)
    env.reset()
    sink = np.array([6.0, 0.0])
    while env.agents:
        live = list(env.agents)
        _, _, term, trunc, _ = env.step({a: np.zeros(2) for a in live})
        pos = env.simulation.positions
        for a in live:
            i = int(a.split("_")[1])
            inside = np.hypot(*(pos[i] - sink)) <= 0.5
            # Terminated by the very step that brings it into the capture radius.
            assert term[a] == inside, (a, env.simulation.step_index)
    env.reset()
    obs, _, _, _, _ = env.step({"robot_0": np.array([30.0, 40.0])})
    idle = swarmflow.Simulation(swarmflow.Scenario.from_toml(SINK))
    idle.step()
    # (30, 40) scaled onto the unit disk: (0.6, 0.8), times dt.
    np.testing.assert_allclose(env.simulation.positions[0] - idle.positions[0], [0.006, 0.008], atol=1e-12)
    with pytest.raises(ValueError, match="not finite"):
        env.step({"robot_1": np.array([np.nan, 0.0])})
    with pytest.raises(ValueError, match="not an agent"):
        env.step({"robot_99": np.zeros(2)})
