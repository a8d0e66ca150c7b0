"""Stepping from Python against the command-line tool's own stepping.

Both run the benchmarks' constant-density scenario (`swarmflow bench`'s:
0.7 agents per unit area among tiled obstacles, sensor range 3) in runs of
10 steps, repeated up to about `--work` agent-steps, timed from the first
state to the last:

- `cli`: `swarmflow bench --json` (its agent-steps per second);
- `python loop`: after the first `Simulation.step()`, the other nine one
  call each from Python, the positions read into a NumPy array after every
  step (`positions_into`);
- `python one call`: after the first step, `Simulation.step(9)`.

Rounds alternate between the three; each keeps its fastest. Prints agent-
steps per second and each way's time per step against the CLI's. Usage:

    python bench/python_step.py --cli target/release/swarmflow --agents 100000
"""

import argparse
import json
import subprocess
import time

import numpy as np

import swarmflow


def python_rate(scenario, agents, work, threads, loop):
    runs = max(1, work // (agents * 10))
    seconds = 0.0
    for _ in range(runs):
        sim = swarmflow.Simulation(scenario, threads=threads)
        buf = np.empty((len(sim), 2))
        sim.step()
        t0 = time.perf_counter()
        if loop:
            for _ in range(9):
                sim.step()
                sim.positions_into(buf)
        else:
            sim.step(9)
        seconds += time.perf_counter() - t0
    return agents * 9 * runs / seconds


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cli", default="target/release/swarmflow")
    ap.add_argument("--agents", type=int, default=100_000)
    ap.add_argument("--work", type=int, default=4_000_000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--connectivity", default="line-of-sight")
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()
    s = swarmflow.Scenario.from_toml(swarmflow.constant_density(a.agents, a.connectivity, "thresholded", 10, 1))
    best = {"cli": 0.0, "python loop": 0.0, "python one call": 0.0}
    for _ in range(a.rounds):
        out = subprocess.run(
            [a.cli, "bench", "--agents", str(a.agents), "--connectivity", a.connectivity,
             "--threads", str(a.threads), "--work", str(a.work), "--json"],
            check=True, capture_output=True, text=True,
        ).stdout
        rate = json.loads(out)["results"][0]["agent_steps_per_second"]
        best["cli"] = max(best["cli"], rate)
        best["python loop"] = max(best["python loop"], python_rate(s, a.agents, a.work, a.threads, True))
        best["python one call"] = max(best["python one call"], python_rate(s, a.agents, a.work, a.threads, False))
    print(f"{a.agents} agents, {a.connectivity}, {a.threads} threads, fastest of {a.rounds} rounds")
    for k, r in best.items():
        print(f"  {k:16s} {r / 1e6:6.2f} M agent-steps/s   time per step {best['cli'] / r:.3f}x the CLI's")


if __name__ == "__main__":
    main()
