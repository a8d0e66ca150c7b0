#!/usr/bin/env python3
"""Independent check of `swarmflow probe` for the thresholded method, from MODEL.md section 3 alone.
Run from the repository root after `cargo build --release`."""
import cmath, math, json, subprocess
U, al = 1.5, math.radians(20)
sinks = [(9+1j, 2.0)]
obs = [(0j, 1.0, 0.8), (3+2.5j, 0.7, 0.0)]
infl = 2.0
def f(z): return U*cmath.exp(-1j*al)*z - sum(C*cmath.log(z-s) for s,C in sinks)
def fp(z): return U*cmath.exp(-1j*al) - sum(C/(z-s) for s,C in sinks)
def w_and_dw(z):
    W = f(z); D = fp(z)
    for b,a,C in obs:
        r = abs(z-b); R = infl*a
        s = 1.0 if r <= R else (0.0 if r >= 2*R else 1-(3*((r-R)/R)**2-2*((r-R)/R)**3))
        zeta = a*a/(z-b).conjugate() + b
        img = f(zeta).conjugate(); h=1e-6
        # derivative of image numerically via complex step of the analytic formula
        dimg = -a*a/(z-b)**2 * fp(zeta).conjugate()
        vort = 1j*C*cmath.log((z-b)/a); dvort = 1j*C/(z-b)
        W += s*(img+vort); D += s*(dimg+dvort)
    return W, D
pts = [(-2.5,0.7),(1.2,1.3),(2.0,-1.5),(5.0,3.0),(0.3,-1.4),(3.9,2.6)]
args = ["swarmflow","probe","bench/crosscheck/thresholded.toml","--json"]
for x,y in pts: args += ["--at", f"{x},{y}"]
out = json.loads(subprocess.check_output(["target/release/swarmflow"]+args[1:]))
worst = 0
for p,(x,y) in zip(out["points"], pts):
    W, D = w_and_dw(complex(x,y))
    u, v = D.real, -D.imag
    for got, ref in [(p["u"],u),(p["v"],v),(p["psi"],W.imag),(p["phi"],W.real)]:
        worst = max(worst, abs(got-ref)/max(1,abs(ref)))
print("worst relative difference", worst)
