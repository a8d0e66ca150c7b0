#!/usr/bin/env python3
"""Independent check of the exact method: a least-squares solve of the same Laurent
representation (MODEL.md section 3) compared with `swarmflow probe`. Needs numpy.
Run from the repository root after `cargo build --release`."""
import numpy as np, cmath, math, json, subprocess
U, al = 2.0, math.radians(-15)
sinks = [(8-1j, 3.0)]
obs = [(0j, 1.0, 1.2), (2.6+1.1j, 0.9, 0.0), (1.0-2.4j, 0.8, -0.5)]
P, M = 40, 160
def fp(z): return U*np.exp(-1j*al) - sum(C/(z-s) for s,C in sinks)
def known_dw(z):
    D = fp(z)
    for b,a,C in obs:
        zeta = a*a/np.conj(z-b) + b
        D = D - a*a/(z-b)**2*np.conj(fp(zeta)) + 1j*C/(z-b)
    return D
# unknowns: real and imag parts of c_kn; condition: radial velocity Re(e^{i th} w') = 0
rows, rhs = [], []
for k,(bk,ak,_) in enumerate(obs):
    th = 2*np.pi*np.arange(M)/M
    n_ = np.exp(1j*th); z = bk + ak*n_
    rhs.append(-np.real(n_*known_dw(z)))
    blocks = []
    for j,(bj,aj,_) in enumerate(obs):
        r = z-bj; q = aj/r
        for n in range(1,P+1):
            d = -n*q**n/r   # derivative of q^n
            blocks.append(np.real(n_*d)); blocks.append(np.real(n_*1j*d))
    rows.append(np.array(blocks).T)
A = np.vstack(rows); b = np.concatenate(rhs)
x, *_ = np.linalg.lstsq(A, b, rcond=None)
c = (x[0::2] + 1j*x[1::2]).reshape(len(obs), P)
def dw(z):
    D = known_dw(z)
    for j,(bj,aj,_) in enumerate(obs):
        r = z-bj; q = aj/r
        D += sum(c[j,n-1]*(-n*q**n/r) for n in range(1,P+1))
    return D
pts = [(-2.5,0.7),(1.3,0.3),(2.0,-1.0),(5.0,3.0),(0.0,1.05),(3.6,1.2),(1.0,-3.3)]
args = []
for xx,yy in pts: args += ["--at", f"{xx},{yy}"]
out = json.loads(subprocess.check_output(["target/release/swarmflow","probe","bench/crosscheck/exact.toml","--json"]+args))
worst = 0
for p,(xx,yy) in zip(out["points"], pts):
    D = dw(complex(xx,yy)); u, v = D.real, -D.imag
    worst = max(worst, abs(p["u"]-u)/2, abs(p["v"]-v)/2)
print("worst difference / U:", worst, " LS residual:", np.abs(A@x-b).max())
