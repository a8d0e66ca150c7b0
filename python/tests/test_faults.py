"""Regression tests for issue 30's faults (a hostile or hurried user):
each test fails on the code before its fix."""

import os
import pathlib
import pickle
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import swarmflow

FAILING_SWEEP = """scenario = "paper/fig09"
seeds = [0, 1]
[vary]
"sim.duration" = [0.05]
"obstacles[0].center" = [[0.0, 2.0], [0.0, 1e-9]]
"""


# 1. A study keeps finished work.
def test_a_sweep_with_failures_keeps_the_finished_runs_and_says_which_failed(tmp_path):
    pytest.importorskip("pandas")
    p = tmp_path / "s.toml"
    p.write_text(FAILING_SWEEP)
    out = tmp_path / "o"
    with pytest.raises(swarmflow.SweepError) as e:
        swarmflow.sweep(p, out=out)
    assert set(e.value.failures) == {"c1-s0", "c1-s1"}
    assert "Laurent terms" in e.value.failures["c1-s0"]
    assert isinstance(e.value, swarmflow.SimulationError)
    assert list(e.value.frame["run"]) == ["c0-s0", "c0-s1"]
    for run in ("c0-s0", "c0-s1"):
        assert (out / "runs" / run / "metrics.json").is_file()
    for run in ("c1-s0", "c1-s1"):
        assert "Laurent terms" in (out / "runs" / run / "error.txt").read_text()
        assert not (out / "runs" / run / "metrics.json").exists()
    assert (out / "runs.csv").read_text().count("\n") == 3
    # Without a folder: the same failures, nothing written.
    with pytest.raises(swarmflow.SweepError, match="2 of the runs failed"):
        swarmflow.sweep(p)


def test_a_sweep_on_dask_writes_each_run_as_it_finishes_and_keeps_them_on_failure(tmp_path):
    pytest.importorskip("pandas")
    pytest.importorskip("dask.distributed")
    p = tmp_path / "s.toml"
    p.write_text(FAILING_SWEEP)
    out = tmp_path / "o"
    with pytest.raises(swarmflow.SweepError) as e:
        swarmflow.sweep(p, out=out, client="local")
    assert set(e.value.failures) == {"c1-s0", "c1-s1"}
    assert (out / "runs" / "c0-s1" / "metrics.json").is_file()
    assert (out / "runs" / "c1-s0" / "error.txt").is_file()


# 2. Ctrl-C from Python.
@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT")
@pytest.mark.parametrize("call", [
    "swarmflow.run(swarmflow.Scenario.load('paper/fig10', set=['sim.duration=600', 'agents.random.count=2000']))",
    "swarmflow.paper()",
])
def test_ctrl_c_stops_a_long_call_with_keyboard_interrupt(call):
    # The child takes Ctrl-C as an interactive Python does, even where
    # this test runs with SIGINT ignored (a background job inherits that,
    # and Python then installs no handler of its own).
    code = textwrap.dedent(f"""
        import signal, sys, time
        signal.signal(signal.SIGINT, signal.default_int_handler)
        import swarmflow
        print("ready", flush=True)
        try:
            {call}
        except KeyboardInterrupt:
            print("interrupted", flush=True)
            sys.exit(0)
        print("finished", flush=True)
    """)
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    time.sleep(1.5)
    sent = time.monotonic()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    took = time.monotonic() - sent
    assert "interrupted" in out, (out, err)
    assert "PanicException" not in err and "panicked" not in err, err
    assert took < 10, f"took {took:.1f} s to stop"


def test_an_interrupt_pending_when_the_core_first_makes_an_array_is_no_panic():
    # The Ctrl-C comes while the core is busy without looking at signals
    # (placing millions of random starts); the array it then hands back
    # was NumPy's first from the core, whose lookup of NumPy's C API failed
    # on the pending interrupt and panicked. The signal is sent 20 ms after
    # the call begins; a machine fast enough to finish before it gets a
    # larger swarm (the run says "late" when the signal was sent after the call
    # had returned).
    code = textwrap.dedent("""
        import os, signal, sys, threading, time
        signal.signal(signal.SIGINT, signal.default_int_handler)
        import swarmflow
        s = swarmflow.Scenario.load("paper/fig10", set=[f"agents.random.count={sys.argv[1]}"])
        sent = []
        def fire():
            sent.append(time.monotonic())
            os.kill(os.getpid(), signal.SIGINT)
        threading.Timer(0.02, fire).start()
        try:
            s.starts()
            done = time.monotonic()
        except KeyboardInterrupt:
            print("interrupted")
            sys.exit(0)
        try:
            time.sleep(30)
        except KeyboardInterrupt:
            print("interrupted" if sent[0] < done else "late")
    """)
    outcomes = []
    for count in (3_000_000, 12_000_000):
        r = subprocess.run([sys.executable, "-c", code, str(count)], capture_output=True, text=True, timeout=300)
        assert "PanicException" not in r.stderr and "panicked" not in r.stderr, r.stderr
        assert r.returncode == 0, (r.stdout, r.stderr)
        outcomes.append(r.stdout.strip())
        if outcomes[-1] == "interrupted":
            return
        assert outcomes[-1] == "late", (r.stdout, r.stderr)
    pytest.fail(f"the interrupt never came while the core was busy: {outcomes}")


# 4. Unbounded reads.
@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="/dev/zero")
def test_a_path_that_never_ends_is_refused():
    with pytest.raises(swarmflow.ScenarioError, match="longer than 64 MiB"):
        swarmflow.Scenario.load("/dev/zero")
    with pytest.raises(swarmflow.ScenarioError, match="longer than 64 MiB"):
        swarmflow.Sweep("/dev/zero")


# 7. A pickled scenario is the scenario, not the file again.
def test_a_pickled_scenario_does_not_read_its_file_again(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(swarmflow.Scenario.load("paper/fig09").to_toml())
    s = swarmflow.Scenario.load(str(p), set=["sim.seed=4"])
    blob = pickle.dumps(s)
    p.write_text(p.read_text().replace('name = "fig09', 'name = "edited'))
    cwd = os.getcwd()
    try:
        os.chdir("/")
        t = pickle.loads(blob)
    finally:
        os.chdir(cwd)
    assert t.name == s.name and t.to_toml() == s.to_toml() and t.overrides == ["sim.seed=4"]
    p.unlink()
    assert pickle.loads(blob).to_toml() == s.to_toml()


# 9. Numbers at the edges.
def test_radii_and_distances_of_far_apart_agents_do_not_overflow():
    s = swarmflow.Scenario.from_toml(
        'name = "far"\n[flow]\nuniform = { speed = 1.0 }\n[agents]\npositions = [[0.0, 0.0], [1.0, 0.0]]\n'
        "[sim]\ndt = 0.1\nduration = 1.0\n"
    )
    for scale in (1e160, 1e296):
        sim = swarmflow.Simulation(s)
        sim.positions = np.array([[-scale, 0.0], [scale, 0.0]])
        m = sim.metrics()
        assert m["final_swarm_radius"] == pytest.approx(scale, rel=1e-12), m
        assert m["max_swarm_radius"] == pytest.approx(scale, rel=1e-12), m
        assert m["min_agent_distance"] == pytest.approx(2 * scale, rel=1e-12), m


# 6. Python answers where the CLI refuses.
def test_the_field_refuses_what_probe_refuses(cli):
    s = swarmflow.Scenario.load("paper/moving")
    f = s.field()
    with pytest.raises(ValueError, match="time 1e\\+?300"):
        f.velocity([[0.0, 0.0]], time=1e300)
    code, _, err = cli("probe", "paper/moving", "--at", "0,0", "--time", "1e300")
    assert code == 2, err
    with pytest.raises(ValueError, match="points: row 0"):
        f.velocity([[1e101, 0.0]])
    code, _, _ = cli("probe", "paper/moving", "--at", "1e101,0")
    assert code == 2
    for bad in ([np.nan, 0.0], [np.inf, 1.0]):
        with pytest.raises(ValueError, match="points: row 0"):
            f.in_domain([bad])
    with pytest.raises(ValueError):
        f.stagnation(time=1e300)


# 10. Python API manners.
def test_paths_are_taken_as_pathlib_paths(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(swarmflow.Scenario.load("paper/fig07").to_toml())
    assert swarmflow.Scenario.load(pathlib.Path(p)).name == swarmflow.Scenario.load(str(p)).name


def test_bad_arguments_are_value_errors_that_name_them(tmp_path):
    s = swarmflow.Scenario.load("paper/fig07")
    sim = swarmflow.Simulation(s)
    with pytest.raises(ValueError, match="n: -1"):
        sim.step(-1)
    with pytest.raises(ValueError, match="threads: -1"):
        swarmflow.Simulation(s, threads=-1)
    with pytest.raises(ValueError, match="threads: -1"):
        swarmflow.run(s, threads=-1)
    bad = np.zeros((len(sim), 2))
    bad[1, 0] = np.nan
    with pytest.raises(ValueError, match="extra_velocity: row 1"):
        sim.step(1, extra_velocity=bad)
    assert not sim.finished and sim.step_index == 0, "a refused input takes no step"
    with pytest.raises(ValueError, match="k: -2"):
        sim.observe(k=-2)
    pytest.importorskip("pandas")
    sweep = tmp_path / "s.toml"
    sweep.write_text('scenario = "paper/fig09"\nseeds = 1\n')
    with pytest.raises(ValueError, match="client: 'locl'"):
        swarmflow.sweep(sweep, client="locl")
    a_file = tmp_path / "a-file"
    a_file.write_text("")
    with pytest.raises(ValueError, match="out: .*a-file: exists and is not a folder"):
        swarmflow.sweep(sweep, out=a_file)
    with pytest.raises(ValueError, match="threads: 0"):
        swarmflow.sweep(sweep, threads=0)


def test_the_readmes_env_line_works_after_import_swarmflow():
    pytest.importorskip("pettingzoo")
    code = "import swarmflow\nenv = swarmflow.env.parallel_env('paper/fig10')\nprint(len(env.possible_agents))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "15"


def test_an_action_whose_length_overflows_is_capped_not_zeroed():
    from swarmflow.env import parallel_env

    env = parallel_env("paper/fig08", max_speed=2.0)
    env.reset(seed=0)
    u = env._rules.clip(np.array([[1e308, 1e308], [3.0, 4.0], [0.3, 0.4]]), None)
    np.testing.assert_allclose(u[0], [2.0 / np.sqrt(2.0), 2.0 / np.sqrt(2.0)], rtol=1e-15)
    np.testing.assert_allclose(u[1], [1.2, 1.6], rtol=1e-15)
    np.testing.assert_array_equal(u[2], [0.3, 0.4])


# 11. A new user's try of every input (issue 27's review).
def test_huge_or_odd_arguments_are_value_errors_not_crashes():
    with pytest.raises(ValueError, match="agents: 1000000000000"):
        swarmflow.constant_density(10**12)
    with pytest.raises(ValueError, match="seed: -1"):
        swarmflow.constant_density(5, seed=-1)
    assert len(swarmflow.Simulation(swarmflow.Scenario.from_toml(swarmflow.constant_density(5)))) == 5
    # A key path of thousands of parts: an error, not a stack overflow.
    with pytest.raises(swarmflow.ScenarioError, match="parts"):
        swarmflow.Scenario.load("paper/fig10", set=[".".join(["a"] * 80000) + "=1"])


def test_batch_observation_slots_are_checked_and_out_arrays_must_be_c_ordered():
    b = swarmflow.Batch("paper/fig08", 2)
    with pytest.raises(ValueError, match="slots"):
        b.observation_size(4, 2**62)
    with pytest.raises(ValueError, match="slots"):
        b.observe_into(np.zeros((2, len(b.positions[0]), 16), np.float32), k=4, m=2**62)
    out = np.asfortranarray(np.zeros((2, b.agents, 2)))
    with pytest.raises(ValueError, match="C-contiguous"):
        b.positions_into(out)
    o = np.asfortranarray(np.zeros((2, b.agents, b.observation_size()), np.float32))
    with pytest.raises(ValueError, match="C-contiguous"):
        b.observe_into(o)
    good = np.zeros((2, b.agents, 2))
    b.positions_into(good)
    np.testing.assert_array_equal(good, b.positions)
    assert len(swarmflow.Batch(pathlib.Path("paper/fig08"), 1)) == 1


def test_inputs_beyond_the_models_range_are_refused():
    sim = swarmflow.Simulation(swarmflow.Scenario.load("paper/fig07"))
    with pytest.raises(ValueError, match="extra_velocity: row 0"):
        sim.step(1, extra_velocity=np.full((len(sim), 2), 1.7e308))
    assert sim.step_index == 0
    b = swarmflow.Batch("paper/fig08", 1)
    with pytest.raises(ValueError, match="magnitude"):
        b.step(1, extra_velocity=np.full((1, b.agents, 2), 1e300))


def test_environments_take_one_override_as_a_string_and_numpy_scalars():
    pytest.importorskip("pettingzoo")
    from swarmflow.env import parallel_env

    env = parallel_env("paper/fig10", set="sim.seed=3", max_speed=np.float32(2.0))
    assert env._rules.max_speed == 2.0
    with pytest.raises(ValueError, match="max_speed"):
        parallel_env("paper/fig10", max_speed=1e308)


def test_environment_arguments_are_whole_numbers_and_finite():
    pytest.importorskip("pettingzoo")
    from swarmflow.env import parallel_env, vector_env

    for kwargs, name in [
        ({"k_neighbors": 1.5}, "k_neighbors"),
        ({"k_obstacles": "2"}, "k_obstacles"),
        ({"steps_per_action": 1.5}, "steps_per_action"),
        ({"collision_penalty": float("nan")}, "collision_penalty"),
    ]:
        with pytest.raises(ValueError, match=name):
            parallel_env("paper/fig08", **kwargs)
        with pytest.raises(ValueError, match=name):
            vector_env("paper/fig08", 2, **kwargs)
    env = parallel_env("paper/fig08", k_neighbors=np.int64(2))
    assert env.k_neighbors == 2
    with pytest.raises(ValueError, match="seed: 1.7"):
        env.reset(seed=1.7)
    v = vector_env("paper/fig08", np.int64(2))
    with pytest.raises(RuntimeError, match="reset"):
        v.step(np.zeros((2, v.num_agents, 2)))
    with pytest.raises(ValueError, match="seed"):
        v.reset(seed="3")
    obs, _ = v.reset(seed=np.int64(3))
    assert obs.shape == (2, v.num_agents, v.observation_size)
    v.step(np.zeros((2, v.num_agents, 2)))
