"""The digest list of what Python computes (bench/digests/run.sh's twin).

Usage: python bench/digests/python.py OUT_LIST
Each line names a computation and the first 16 hex digits of the SHA-256
of its results' bytes (arrays as float64, metrics as JSON without
wall_seconds). A redesign leaves the list equal.
"""
import hashlib
import json
import sys

import numpy as np
import swarmflow


def h(*parts):
    d = hashlib.sha256()
    for p in parts:
        if isinstance(p, np.ndarray):
            d.update(np.ascontiguousarray(p).tobytes())
        elif isinstance(p, (dict, list)):
            d.update(json.dumps(strip(p), sort_keys=True).encode())
        else:
            d.update(repr(p).encode())
    return d.hexdigest()[:16]


def strip(m):
    if isinstance(m, dict):
        return {k: strip(v) for k, v in m.items() if k != "wall_seconds"}
    if isinstance(m, list):
        return [strip(v) for v in m]
    return m


out = []
runs = [
    ("paper/fig10", []),
    ("paper/fig11", []),
    ("paper/moving", ["sim.integrator=\"rk4\""]),
    ("paper/fig09", ["sim.contact=\"pass\""]),
    ("paper/fig10", ["sim.on_arrival=\"retire\"", "swarm.connectivity=\"random\""]),
]
for name, over in runs:
    m, t = swarmflow.run(swarmflow.Scenario.load(name, set=over), threads=2)
    out.append(f"run {name} {over} {h(m, t['t'], t['positions'], t['velocities'])}")

# Stepping with a controller, and what a robot senses.
s = swarmflow.Scenario.load("paper/fig10")
sim = swarmflow.Simulation(s)
k = 0
while not sim.finished:
    u = np.zeros((len(sim), 2))
    u[k % len(sim)] = [0.0, 2.0]
    sim.step(7, extra_velocity=u)
    k += 1
out.append(f"stepped fig10 {h(sim.positions, sim.velocities, sim.metrics())}")
sim = swarmflow.Simulation(swarmflow.Scenario.load("paper/fig11"))
sim.step(300)
sense = sim.sensing(k=4, m=2)
out.append(f"sensing fig11 {h(*[sense[k] for k in sorted(sense)])}")
f = swarmflow.Scenario.load("paper/fig10").field()
pts = np.array([[0.0, 10.0], [-20.0, 3.0], [7.5, 0.1], [12.0, -1.0]])
out.append(f"field fig10 {h(f.velocity(pts), f.psi(pts), f.phi(pts), *f.stagnation())}")
try:
    from swarmflow.env import parallel_env

    env = parallel_env("paper/fig10")
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    total = []
    for _ in range(40):
        acts = {a: rng.uniform(-3, 3, 2).astype(np.float32) for a in env.agents}
        obs, rew, term, trunc, _ = env.step(acts)
        total.append(sorted(rew.items()))
        if not env.agents:
            break
    out.append(f"env fig10 {h(json.dumps(total), *[obs[a] for a in sorted(obs)])}")
except ImportError:
    out.append("env (no pettingzoo)")
rows = swarmflow.paper(threads=2)
out.append(f"paper {h(rows)}")
# The same figure by figure (a new row adds a line, the others stay).
for row in rows:
    out.append(f"paper[{row['figure']}] {h(row)}")

# Observations for learning: every slot count, robots, sensing, the grid
# path past 64 robots, and a batch of worlds (taken on b009ed2).
observed = [
    ("paper/fig10", ["agents.random.count=16", 'flow.method="thresholded"']),
    ("paper/fig10", ["agents.random.count=200", 'flow.method="thresholded"']),
    ("paper/fig10", ["agents.random.count=100", 'flow.method="thresholded"', "sense.dropout=0.3",
                     "sense.position_noise=0.2", "sense.delay=0.002"]),
    ("paper/fig10", ["agents.random.count=30", 'flow.method="thresholded"', 'robot.model="unicycle"']),
    ("paper/fig10all", []),
    ("paper/fig11", []),
    ("paper/fig07", []),
    ("paper/fig08", []),
    ("paper/moving", []),
    ("paper/fig09", []),
    ("paper/fig03a", []),
]
for name, over in observed:
    s = swarmflow.Scenario.load(name, set=over)
    sim = swarmflow.Simulation(s)
    seen = []
    for _ in range(6):
        seen += [sim.observe(k, m) for k, m in [(4, 2), (0, 0), (1, 7), (12, 1), (40, 3)]]
        sim.step(37)
    b = swarmflow.Batch(s, worlds=3)
    b.step(25)
    out.append(f"observe {name} {over} {h(*seen, b.observe(5, 3))}")
open(sys.argv[1], "w").write("\n".join(out) + "\n")
print(len(out))
