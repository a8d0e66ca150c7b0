#!/usr/bin/env python3
"""A vectorised NumPy + SciPy implementation of swarmflow's model, for the
speed comparison in docs/performance.md (issue: scale).

The same constant-density field as `swarmflow bench`: 0.7 agents per unit
area, obstacles of radius 1 with repellents (A = 5, l = 1, reach 1.5) one per
50 units of area, uniform flow U = 1, thresholded method (influence 3),
sensor range 3, front view, line-of-sight (or all) connectivity,
Gazi-Passino k1 = 1, k2 = 20, k3 = 0.2, Euler with dt = 0.01. Neighbours and
obstacles come from scipy's cKDTree; everything else is array arithmetic.

    python3 bench/numpy_reference.py --agents 20000 --steps 10 --connectivity line-of-sight
prints agent-steps per second.
"""
import argparse
import time

import numpy as np
from scipy.spatial import cKDTree


def field(n, seed=1):
    rng = np.random.default_rng(seed)
    side = np.sqrt(n / 0.7)
    spacing = np.sqrt(50.0)
    cells = max(int(side // spacing), 1)
    ii, jj = np.meshgrid(np.arange(cells), np.arange(cells), indexing="ij")
    jitter = (rng.random((cells * cells, 2)) - 0.5) * (spacing - 3.0)
    centers = np.stack([(ii.ravel() + 0.5) * spacing, (jj.ravel() + 0.5) * spacing], 1) + jitter
    pts = rng.random((int(n * 1.3) + 100, 2)) * side
    d, _ = cKDTree(centers).query(pts)
    pts = pts[d > 1.0][:n]
    return pts, centers


def step(x, centers, otree, conn, dt=0.01, U=1.0, a=1.0, R=3.0, k1=1.0, k2=20.0, k3=0.2, A=5.0, l=1.0, reach=1.5):
    n = len(x)
    z = x[:, 0] + 1j * x[:, 1]
    b = centers[:, 0] + 1j * centers[:, 1]
    atree = cKDTree(x)
    # Thresholded flow: obstacles within 2 R_k = 6 a.
    sm = atree.sparse_distance_matrix(otree, 6.0 * a, output_type="ndarray")
    i, k, r = sm["i"], sm["j"], sm["v"]
    big = 3.0 * a
    t = np.clip((r - big) / big, 0.0, 1.0)
    s = 1.0 - (3 * t * t - 2 * t ** 3)
    rel = z[i] - b[k]
    dw = np.full(n, U, dtype=complex)
    np.add.at(dw, i, s * (-U * a * a / (rel * rel)))
    vflow = np.conj(dw)
    v = vflow.copy()
    # Repellents within reach * a.
    near = r <= reach * a
    push = (A / l) * rel[near] * np.exp(-np.abs(rel[near]) ** 2 / l)
    np.add.at(v, i[near], push)
    # Neighbours in range, both directions.
    p = atree.query_pairs(R, output_type="ndarray")
    pi = np.concatenate([p[:, 0], p[:, 1]])
    pj = np.concatenate([p[:, 1], p[:, 0]])
    heading = vflow / np.maximum(np.abs(vflow), 1e-300)
    dz = z[pj] - z[pi]
    keep = (dz * np.conj(heading[pi])).real > 0
    if conn == "line-of-sight":
        # Obstacles near each pair's midpoint can block it.
        mid = 0.5 * (x[pi] + x[pj])
        mtree = cKDTree(mid)
        sm2 = mtree.sparse_distance_matrix(otree, R / 2 + a, output_type="ndarray")
        q, ko = sm2["i"], sm2["j"]
        p0, d = z[pi[q]], dz[q]
        c = b[ko]
        tt = np.clip(((c - p0) * np.conj(d)).real / np.maximum(np.abs(d) ** 2, 1e-300), 0, 1)
        blocked = np.abs(p0 + d * tt - c) < a
        bad = np.zeros(len(pi), bool)
        bad[q[blocked]] = True
        keep &= ~bad
    pi, pj = pi[keep], pj[keep]
    y = z[pi] - z[pj]
    g = -y * (k1 - k2 * np.exp(-np.abs(y) ** 2 / k3))
    v += np.bincount(pi, weights=g.real, minlength=n) + 1j * np.bincount(pi, weights=g.imag, minlength=n)
    return x + dt * np.stack([v.real, v.imag], 1)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--agents", type=int, default=20000)
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--connectivity", default="line-of-sight", choices=["all", "line-of-sight"])
    args = ap.parse_args()
    x, centers = field(args.agents)
    otree = cKDTree(centers)
    step(x, centers, otree, args.connectivity)  # warm up
    t0 = time.perf_counter()
    for _ in range(args.steps):
        x = step(x, centers, otree, args.connectivity)
    dt = time.perf_counter() - t0
    print(f"numpy+scipy {args.connectivity}: {len(x)} agents, {args.steps} steps, {len(x) * args.steps / dt:.0f} agent-steps/s")


if __name__ == "__main__":
    main()
