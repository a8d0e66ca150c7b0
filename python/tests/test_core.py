"""The package against the command-line tool (the same numbers, to the
bit where the tool prints round-trip decimals) and against closed forms."""

import json
import warnings
import threading

import numpy as np
import pytest

import swarmflow

# One agent in a uniform flow of speed 1, nothing else: x(t) = x0 + t.
PLAIN = """
name = "plain"
[flow]
uniform = { speed = 1.0, angle = 0.0 }
[agents]
positions = [[0.0, 0.0], [0.0, 3.0]]
[sim]
dt = 0.125
duration = 2.0
"""


def read_csv(path):
    rows = np.loadtxt(path, delimiter=",", skiprows=1)
    n = int(rows[:, 1].max()) + 1
    frames = rows.reshape(-1, n, 6)
    return frames[:, 0, 0], frames[:, :, 2:4], frames[:, :, 4:6]


def without_wall(m):
    return {k: v for k, v in m.items() if k != "wall_seconds"}


def test_builtins_and_scenario_attributes():
    names = [n for n, _ in swarmflow.builtins()]
    assert "paper/fig10" in names and "paper/fig07" in names
    s = swarmflow.Scenario.load("paper/fig07")
    assert s.name == "fig07" and s.source == "paper/fig07"
    assert s.starts().shape == (5, 2)
    # MODEL.md section 8: two obstacles of radius 1 at (0, +-2), U = 2.
    np.testing.assert_array_equal(s.obstacles()[:, :3], [[0.0, 2.0, 1.0], [0.0, -2.0, 1.0]])
    assert s.uniform == (2.0, 0.0)
    # The resolved TOML reads back as the same scenario.
    again = swarmflow.Scenario.from_toml(s.to_toml())
    assert again.to_toml() == s.to_toml()


def test_probe_matches_the_cli(cli):
    pts = np.array([[0.0, 10.0], [-20.0, 0.3], [3.0, -7.5], [12.0, 9.0]])
    for scenario, t in [("paper/fig10", 0.0), ("paper/fig03b", 1.3), ("paper/fig02", 0.0)]:
        args = ["probe", scenario, "--json", "--time", str(t)]
        for x, y in pts:
            args += ["--at", f"{float(x)!r},{float(y)!r}"]
        code, out, err = cli(*args)
        assert code == 0, err
        want = json.loads(out)["points"]
        f = swarmflow.Scenario.load(scenario).field()
        v = f.velocity(pts, time=t)
        psi = f.psi(pts, time=t)
        phi = f.phi(pts, time=t)
        for k, w in enumerate(want):
            scale = 1.0 + abs(w["u"]) + abs(w["v"])
            assert abs(v[k, 0] - w["u"]) <= 1e-12 * scale
            assert abs(v[k, 1] - w["v"]) <= 1e-12 * scale
            assert abs(psi[k] - w["psi"]) <= 1e-12 * (1.0 + abs(w["psi"]))
            assert abs(phi[k] - w["phi"]) <= 1e-12 * (1.0 + abs(w["phi"]))
            assert f.inside(pts[k : k + 1], time=t)[0] == (-1 if w["obstacle"] is None else w["obstacle"])


def test_a_point_inside_a_body_is_said():
    f = swarmflow.Scenario.load("paper/fig01a").field()
    pts = np.array([[0.5, 0.5], [-3.0, 0.0], [2.0, 0.0]])
    np.testing.assert_array_equal(f.inside(pts), [0, -1, -1])
    with pytest.warns(RuntimeWarning, match="1 of 3 points lie inside"):
        f.velocity(pts)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        f.velocity(pts[1:])


def test_stagnation_matches_the_cli_and_eq_9(cli):
    code, out, err = cli("stagnation", "paper/fig04a", "--json")
    assert code == 0, err
    want = json.loads(out)["points"]
    xy, on = swarmflow.Scenario.load("paper/fig04a").field().stagnation()
    assert len(xy) == len(want)
    for k, w in enumerate(want):
        assert abs(xy[k, 0] - w["x"]) <= 1e-12 and abs(xy[k, 1] - w["y"]) <= 1e-12
        assert bool(on[k]) == w["on_boundary"]
    # Fig. 1: one cylinder a = 2 in a uniform flow, no circulation: eq. 9
    # gives z = +-a on the body.
    xy, on = swarmflow.Scenario.load("paper/fig01a").field().stagnation()
    got = sorted(map(tuple, np.round(xy, 12)))
    assert got == [(-2.0, 0.0), (2.0, 0.0)]
    assert on.all()


@pytest.mark.parametrize(
    "scenario,overrides",
    [
        ("paper/fig11", ["sim.duration=0.4"]),
        ("paper/fig09", ['sim.integrator="rk4"']),
        ("paper/fig10", ["sim.duration=0.3", "agents.radius=0.2"]),
    ],
)
def test_a_run_gives_the_cli_bits(cli, tmp_path, scenario, overrides):
    args = ["run", scenario, "--out", str(tmp_path), "--quiet"]
    for o in overrides:
        args += ["--set", o]
    code, out, err = cli(*args)
    assert code == 0, err
    t, pos, vel = read_csv(tmp_path / "trajectory.csv")
    cli_metrics = json.loads((tmp_path / "metrics.json").read_text())
    s = swarmflow.Scenario.load(scenario, set=overrides)
    metrics, traj = swarmflow.run(s)
    np.testing.assert_array_equal(traj["t"], t)
    np.testing.assert_array_equal(traj["positions"], pos)
    np.testing.assert_array_equal(traj["velocities"], vel)
    assert without_wall(metrics) == without_wall(cli_metrics)
    # Stepped by hand, on one thread: the same end and the same metrics.
    sim = swarmflow.Simulation(s, threads=1)
    while not sim.finished:
        sim.step(97)
    np.testing.assert_array_equal(sim.positions, pos[-1])
    assert without_wall(sim.metrics()) == without_wall(cli_metrics)


def test_metrics_mid_run_and_state():
    s = swarmflow.Scenario.from_toml(PLAIN)
    sim = swarmflow.Simulation(s)
    assert (len(sim), sim.steps, sim.dt, sim.step_index, sim.time) == (2, 16, 0.125, 0, 0.0)
    np.testing.assert_array_equal(sim.velocities, np.zeros((2, 2)))
    ev = sim.step(4)
    assert ev["step"] == 3 and ev["inside"] == [] and ev["swarm_on"]
    assert sim.time == 0.5
    np.testing.assert_array_equal(sim.positions, [[0.5, 0.0], [0.5, 3.0]])
    np.testing.assert_array_equal(sim.velocities, [[1.0, 0.0], [1.0, 0.0]])
    m = sim.metrics()
    assert m["complete"] is False and m["steps"] == 4 and m["path_length_mean"] == 0.5
    # Reading the metrics changed nothing.
    sim.step(12)
    assert sim.finished and sim.step(5) is None
    m = sim.metrics()
    assert m["complete"] is True and m["steps"] == 16 and m["path_length_mean"] == 2.0
    out = np.empty((2, 2))
    sim.positions_into(out)
    np.testing.assert_array_equal(out, [[2.0, 0.0], [2.0, 3.0]])


def test_extra_velocity_controls_agents():
    s = swarmflow.Scenario.from_toml(PLAIN)
    sim = swarmflow.Simulation(s)
    sim.step(8, extra_velocity=np.array([[0.0, 2.0], [-1.0, 0.0]]))
    # dx/dt = flow + u: (1, 2) and (0, 0), exactly (dt = 1/8).
    np.testing.assert_array_equal(sim.positions, [[1.0, 2.0], [0.0, 3.0]])
    # Only for the steps it was given to.
    sim.step(8)
    np.testing.assert_array_equal(sim.positions, [[2.0, 2.0], [1.0, 3.0]])
    with pytest.raises(ValueError, match="extra_velocity"):
        swarmflow.Simulation(s).step(1, extra_velocity=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="extra_velocity: row 0 is .* must be finite"):
        swarmflow.Simulation(s).step(1, extra_velocity=np.array([[np.nan, 0.0], [0.0, 0.0]]))


def test_positions_can_be_set():
    s = swarmflow.Scenario.from_toml(PLAIN)
    sim = swarmflow.Simulation(s)
    sim.positions = np.array([[5.0, 1.0], [6.0, 2.0]])
    sim.step()
    np.testing.assert_array_equal(sim.positions, [[5.125, 1.0], [6.125, 2.0]])
    with pytest.raises(ValueError):
        sim.positions = np.zeros((1, 2))
    with pytest.raises(ValueError, match="not finite"):
        sim.positions = np.array([[np.inf, 0.0], [0.0, 0.0]])


def test_errors_carry_the_cli_messages(cli, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(PLAIN.replace("dt = 0.125", "dt = -0.125"))
    code, _, err = cli("check", str(bad))
    assert code == 2
    with pytest.raises(swarmflow.ScenarioError) as e:
        swarmflow.Scenario.load(str(bad))
    assert err.strip() == f"error: {e.value}"
    assert ":9:" in str(e.value) or "line 9" in str(e.value) or "sim.dt" in str(e.value)
    code, _, err = cli("check", "paper/fig10", "--set", "swarm.connectivity=sideways")
    with pytest.raises(swarmflow.ScenarioError) as e:
        swarmflow.Scenario.load("paper/fig10", set=["swarm.connectivity=sideways"])
    assert code == 2 and err.strip() == f"error: {e.value}"
    with pytest.raises(swarmflow.ScenarioError, match="cannot read"):
        swarmflow.Scenario.load(str(tmp_path / "missing.toml"))
    with pytest.raises(swarmflow.ScenarioError, match="agents"):
        swarmflow.Simulation(swarmflow.Scenario.load("paper/fig01a"))
    with pytest.raises(ValueError, match="points"):
        swarmflow.Scenario.load("paper/fig01a").field().velocity(np.zeros((3, 3)))


def test_threads_do_not_change_the_bits():
    s = swarmflow.Scenario.load("paper/fig11", set=["agents.random.count=400", "sim.duration=0.05"])
    a, ta = swarmflow.run(s, threads=1)
    b, tb = swarmflow.run(s, threads=2)
    np.testing.assert_array_equal(ta["positions"], tb["positions"])
    assert without_wall(a) == without_wall(b)
    with pytest.raises(ValueError, match="threads"):
        swarmflow.Simulation(s, threads=0)


def test_the_gil_is_released_while_stepping():
    s = swarmflow.Scenario.load("paper/fig11", set=["agents.random.count=3000", "sim.duration=1.0"])
    sim = swarmflow.Simulation(s, threads=1)
    done = threading.Event()

    def work():
        sim.step(60)
        done.set()

    th = threading.Thread(target=work)
    th.start()
    spins = 0
    while not done.is_set():
        spins += 1
    th.join()
    # With the GIL held for the whole call this thread could not run.
    assert spins > 1000, spins


def test_a_simulation_read_while_it_steps_says_so():
    # One state, one writer: reading from another thread while step() runs
    # is refused at once (documented in docs/python.md), never a torn read.
    s = swarmflow.Scenario.load("paper/fig11", set=["agents.random.count=3000", "sim.duration=1.0"])
    sim = swarmflow.Simulation(s, threads=1)
    started = threading.Event()
    done = threading.Event()

    def work():
        started.set()
        sim.step(200)
        done.set()

    th = threading.Thread(target=work)
    th.start()
    started.wait()
    refused = 0
    while not done.is_set():
        try:
            sim.positions
        except RuntimeError as e:
            assert "borrowed" in str(e), e
            refused += 1
    th.join()
    assert refused > 0
    # Between steps every read works.
    assert sim.positions.shape == (3000, 2)


def test_the_papers_claims_match_the_cli(cli, tmp_path):
    code, _, err = cli("paper", "--no-png", "--out", str(tmp_path))
    assert code == 0, err
    want = json.loads((tmp_path / "summary.json").read_text())["figures"]
    got = swarmflow.paper()

    def strip(v):
        if isinstance(v, dict):
            return {k: strip(x) for k, x in v.items() if k not in ("wall_seconds", "files")}
        if isinstance(v, list):
            return [strip(x) for x in v]
        return v

    assert strip(got) == strip(want)
    # Every claim holds (Fig. 2 with thresholding kept off the other circles).
    assert all(r["holds"] for r in got), [r["claim"] for r in got if not r["holds"]]


def test_inputs_numpy_can_read_are_taken_and_others_refused():
    f = swarmflow.Scenario.load("paper/fig10").field()
    want = f.velocity(np.array([[0.0, 10.0], [3.0, -7.0]]))
    np.testing.assert_array_equal(f.velocity(np.array([[0, 10], [3, -7]])), want)
    np.testing.assert_array_equal(f.velocity([[0, 10], [3, -7]]), want)
    np.testing.assert_array_equal(f.velocity(np.array([[0, 10], [3, -7]], dtype=np.float32)), want)
    np.testing.assert_array_equal(f.velocity(np.asfortranarray([[0.0, 10.0], [3.0, -7.0]])), want)
    assert f.velocity(np.zeros((0, 2))).shape == (0, 2)
    for bad in [np.zeros(2), np.zeros((3, 3)), [["a", "b"]]]:
        with pytest.raises(ValueError, match="points"):
            f.velocity(bad)
    with pytest.raises(ValueError, match="time"):
        f.psi(np.zeros((1, 2)) + 30.0, time=float("nan"))
    s = swarmflow.Scenario.load("paper/fig10", set="sim.seed=4")
    assert s.overrides == ["sim.seed=4"]
    sim = swarmflow.Simulation(s)
    with pytest.raises(ValueError, match="at most"):
        sim.sensing(10**12)
    big = swarmflow.Simulation(swarmflow.Scenario.load("paper/fig11", set=["agents.random.count=20000"]))
    with pytest.raises(ValueError, match="slots"):
        big.sensing(4000, 4000)


def test_scenarios_and_errors_pickle():
    import pickle

    for s in [swarmflow.Scenario.load("paper/fig07", set=["sim.seed=2"]), swarmflow.Scenario.from_toml(PLAIN, name="mine")]:
        t = pickle.loads(pickle.dumps(s))
        assert (t.name, t.source, t.overrides, t.to_toml()) == (s.name, s.source, s.overrides, s.to_toml())
    e = pickle.loads(pickle.dumps(swarmflow.ScenarioError("bad")))
    assert isinstance(e, swarmflow.ScenarioError) and str(e) == "bad"
    assert swarmflow.ScenarioError.__module__ == "swarmflow"


def test_a_failed_simulation_stays_failed():
    s = swarmflow.Scenario.load("paper/fig07")
    sim = swarmflow.Simulation(s)
    # An agent put on an obstacle's centre, where the flow is singular.
    p = sim.positions
    p[0] = [0.0, 2.0]
    sim.positions = p
    with pytest.raises(swarmflow.SimulationError, match="agent 0"):
        sim.step()
    assert sim.finished
    with pytest.raises(swarmflow.SimulationError, match="agent 0"):
        sim.step()


def test_moving_obstacles_move_between_steps():
    """A moving body is where its motion says at each state, and what
    robots sense of it moves with it; the flow on its surface matches its
    velocity in the normal direction."""
    s = swarmflow.Scenario.load("paper/moving", set=["sim.duration=1.0"])
    sim = swarmflow.Simulation(s)
    o0 = sim.obstacles()
    assert o0.shape == (2, 6)
    np.testing.assert_allclose(o0[0, :2], [0.0, -7.0])
    np.testing.assert_allclose(o0[0, 4:], [0.0, 1.6])
    sim.step(250)
    t = sim.time
    o1 = sim.obstacles()
    np.testing.assert_allclose(o1[0, :2], [0.0, -7.0 + 1.6 * t], atol=1e-12)
    np.testing.assert_allclose(o1[1, :2], [4.5, 8.0 - 2.0 * t], atol=1e-12)
    sense = sim.sensing(k=2, m=2)
    pos = sim.positions
    nearest = sense["obstacles"][:, 0, :2] + pos
    # The nearest obstacle's centre is one of the two where they are now.
    assert np.min(np.hypot(*(nearest[:, None, :] - o1[None, :, :2]).transpose(2, 0, 1)), axis=1).max() < 1e-9
    field = s.field()
    n = np.array([np.cos(0.3), np.sin(0.3)])
    on = o1[0, :2] + o1[0, 2] * n
    v = field.velocity(on[None, :], time=t)[0]
    assert abs(v @ n - o1[0, 4:] @ n) < 1e-9
    p = (o1[0, :2] + [0.0, 1.0])[None, :]
    assert not field.in_domain(p, time=t)[0]
    assert field.in_domain(p)[0]
