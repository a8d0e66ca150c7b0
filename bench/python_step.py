"""Stepping from Python against the command-line tool's own stepping.

Runs the benchmarks' constant-density scenario (`swarmflow bench`'s) with
`--agents` agents for `--steps` steps, three ways, alternating for
`--rounds` rounds and keeping each way's fastest:

- `cli`: `swarmflow run` (its `wall_seconds`: the steps and the last
  state, with only the first and last frames recorded, in Arrow);
- `python loop`: `Simulation.step()` once per step from Python, reading the
  positions into a NumPy array after every step (`positions_into`), then
  `metrics()` for the last state;
- `python one call`: `Simulation.step(steps)`, then `metrics()`.

Prints agent-steps per second and the ratios to the CLI. Usage:

    python bench/python_step.py --cli target/release/swarmflow --agents 100000
"""

import argparse
import json
import pathlib
import subprocess
import tempfile
import time

import numpy as np

import swarmflow


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cli", default="target/release/swarmflow")
    ap.add_argument("--agents", type=int, default=100_000)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--connectivity", default="line-of-sight")
    ap.add_argument("--threads", type=int, default=None)
    a = ap.parse_args()
    text = swarmflow.constant_density(a.agents, a.connectivity, "thresholded", a.steps, 1)
    tmp = pathlib.Path(tempfile.mkdtemp())
    path = tmp / "bench.toml"
    path.write_text(text)
    s = swarmflow.Scenario.from_toml(text)
    work = a.agents * a.steps
    best = {"cli": float("inf"), "python loop": float("inf"), "python one call": float("inf")}
    for _ in range(a.rounds):
        args = [a.cli, "run", str(path), "--out", str(tmp / "out"), "--quiet", "--format", "arrow"]
        if a.threads:
            args += ["--threads", str(a.threads)]
        subprocess.run(args, check=True)
        m = json.loads((tmp / "out" / "metrics.json").read_text())
        best["cli"] = min(best["cli"], m["wall_seconds"])

        sim = swarmflow.Simulation(s, threads=a.threads)
        buf = np.empty((len(sim), 2))
        t0 = time.perf_counter()
        for _ in range(a.steps):
            sim.step()
            sim.positions_into(buf)
        sim.metrics()
        best["python loop"] = min(best["python loop"], time.perf_counter() - t0)

        sim = swarmflow.Simulation(s, threads=a.threads)
        t0 = time.perf_counter()
        sim.step(a.steps)
        sim.metrics()
        best["python one call"] = min(best["python one call"], time.perf_counter() - t0)
    print(f"{a.agents} agents, {a.steps} steps, {a.connectivity}, fastest of {a.rounds} rounds")
    for k, sec in best.items():
        print(f"  {k:16s} {work / sec / 1e6:6.2f} M agent-steps/s   {sec / best['cli']:.3f}x the CLI's time")


if __name__ == "__main__":
    main()
