//! The exact flow past several circles (MODEL.md section 3, `exact`).
//!
//! The superposed potential `f + sum_k (I_k[f] + V_k)` makes circle `k` a
//! streamline of `f + I_k[f] + V_k`, but the other obstacles' terms still
//! cross it. We add to each obstacle a Laurent series
//!
//! `W_k(z) = sum_{n=1..P_k} c_kn (a_k / (z - b_k))^n`
//!
//! and choose the coefficients by iterated reflections (block Gauss-Seidel):
//! on circle `k`, write the radial velocity of everything that is not
//! obstacle `k`'s own as a Fourier series `Re(sum_m e_m e^{i m theta})`
//! (only `m >= 1` appears, because those terms are analytic inside disk `k`);
//! the own series adds `Re(-sum_n n c_kn e^{-i n theta})`, so `c_kn =
//! conj(e_n) / n` cancels it exactly. Sweeping over the obstacles converges
//! geometrically for separated disks. `P_k` comes from the distance of disk
//! `k`'s centre to the nearest other disk (where the series' singularities
//! lie), and is doubled until the largest normal velocity on any boundary,
//! measured on points between the collocation points, is below `TARGET`,
//! `1e-11 S` (`S` the speed scale of MODEL.md section 9). MODEL.md
//! promises `1e-10 S` ([`TOLERANCE`], exported as `EXACT_TOLERANCE`): the
//! solve aims ten times below it, so that evaluation's round-off cannot
//! carry a solved flow past the promise. A solve that cannot get there
//! (round-off's floor, `MAX_TERMS`) is an error, never a looser flow.
//! From `FAST_MIN` (128) still bodies, the sweeps give way to GMRES on
//! the same equations through the multipole tree, to a relative residual
//! of `1e-14`; the boundary test above is the same.
//!
//! Everything here is linear in the free stream and the circulations, so the
//! escape vortex's time-varying part is a second set of coefficients for
//! unit amplitude, scaled by `sin(omega t)` at evaluation.

use super::fmm::Tree;
use super::fmm::polynomial;
use super::{Field, FreeStream, Obstacle, Sink};
use crate::error::{ExactCulprit, FlowError};
use num_complex::Complex64;
use rayon::prelude::*;
use std::f64::consts::TAU;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};

/// The tolerance on boundary normal velocity, relative to the speed scale.
pub const TOLERANCE: f64 = 1e-10;
const TARGET: f64 = 1e-11;
const MAX_TERMS: usize = 1024;
const MAX_SWEEPS: usize = 4000;
/// Sweeps without the coefficients' change halving after which the solve
/// has reached its round-off floor.
const STALL_SWEEPS: usize = 40;
/// Points times terms of one circle's update past which it runs in
/// parallel (below, the threads would cost more than they save).
const PARALLEL_WORK: usize = 1 << 16;
/// The velocity, relative to the speed scale, that the terms of a series
/// left out on another circle may add during the solve: far below the
/// coefficients' own convergence test (`1e-16` of `S a`).
const TRUNCATION: f64 = 1e-17;

/// What the exact solve did: how it may be trusted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExactReport {
    /// The largest number of Laurent terms of any obstacle.
    pub max_terms: usize,
    /// The total number of terms over all obstacles (the cost per evaluation).
    pub total_terms: usize,
    /// Iterations of the last refinement: Gauss-Seidel sweeps below
    /// [`super::FAST_MIN`] obstacles, GMRES's products with the system from
    /// there on.
    pub sweeps: usize,
    /// The largest boundary normal velocity found, relative to the speed scale.
    pub residual: f64,
}

#[derive(Debug, Clone)]
pub(super) struct Corrections {
    /// Offsets into `c0` / `cesc` per obstacle (len = obstacles + 1).
    offsets: Vec<usize>,
    /// Coefficients for the free stream and the constant circulations.
    c0: Vec<Complex64>,
    /// Coefficients for the escape vortex at unit `sin(omega t)` (empty without escape).
    cesc: Vec<Complex64>,
    /// `n c0_n` and `n cesc_n`, the coefficients of `w'`'s series, so that
    /// an evaluation of `w'` is a plain polynomial.
    dc0: Vec<Complex64>,
    dcesc: Vec<Complex64>,
    /// Per obstacle, `max_n n |c0_n| + max_n n |cesc_n|`: with `|q| = a/|z - b|`
    /// the terms past `m` of `sum n c_n q^n` are at most
    /// `bound |q|^(m+1) / (1 - |q|)`, which lets far obstacles stop early.
    bound: Vec<f64>,
    /// The absolute error allowed to each obstacle's far-field truncation
    /// of `w'`: `1e-15` of the speed scale.
    tail: f64,
    pub(super) report: ExactReport,
}

impl Corrections {
    /// The corrections of coefficients `c0` and `cesc` (obstacle `k`'s at
    /// `offsets[k]..offsets[k + 1]`), with what evaluations derive from
    /// them: the series of `w'` and each obstacle's tail bound.
    fn new(offsets: Vec<usize>, c0: Vec<Complex64>, cesc: Vec<Complex64>, tail: f64, report: ExactReport) -> Corrections {
        let bound = offsets
            .windows(2)
            .map(|w| series_bound(&c0[w[0]..w[1]]) + if cesc.is_empty() { 0.0 } else { series_bound(&cesc[w[0]..w[1]]) })
            .collect();
        let weighted = |c: &[Complex64]| -> Vec<Complex64> {
            offsets
                .windows(2)
                .flat_map(|w| c[w[0]..w[1]].iter().enumerate().map(|(i, v)| (i + 1) as f64 * v))
                .collect()
        };
        let dc0 = weighted(&c0);
        let dcesc = if cesc.is_empty() { Vec::new() } else { weighted(&cesc) };
        Corrections {
            offsets,
            c0,
            cesc,
            dc0,
            dcesc,
            bound,
            tail,
            report,
        }
    }

    /// Obstacle `k`'s steady series and, where the escape factor `s` is
    /// not zero, its escape series with `s`.
    #[inline]
    fn series(&self, k: usize, s: f64) -> (&[Complex64], Option<(&[Complex64], f64)>) {
        self.pick(&self.c0, &self.cesc, k, s)
    }

    /// [`Corrections::series`] of `w'`: the coefficients times `n`.
    #[inline]
    fn dw_series(&self, k: usize, s: f64) -> (&[Complex64], Option<(&[Complex64], f64)>) {
        self.pick(&self.dc0, &self.dcesc, k, s)
    }

    #[inline]
    fn pick<'a>(
        &self,
        steady: &'a [Complex64],
        escape: &'a [Complex64],
        k: usize,
        s: f64,
    ) -> (&'a [Complex64], Option<(&'a [Complex64], f64)>) {
        let r = self.offsets[k]..self.offsets[k + 1];
        let esc = (!escape.is_empty() && s != 0.0).then(|| (&escape[r.clone()], s));
        (&steady[r], esc)
    }

    /// `sum_k W_k'(z)`, each series cut where the far-field bound says the
    /// rest is below the tolerance.
    #[inline]
    pub(super) fn dw(&self, obstacles: &[Obstacle], z: Complex64, s: f64) -> Complex64 {
        let mut d = Complex64::new(0.0, 0.0);
        for (k, o) in obstacles.iter().enumerate() {
            d += self.dw_one(k, o, z, s);
        }
        d
    }

    /// The terms of obstacle `k`'s series that matter at `r = z - b_k`.
    #[inline]
    fn cut(&self, k: usize, o: &Obstacle, r: Complex64, len: usize) -> usize {
        let rn = r.norm_sqr().sqrt();
        let qa = o.radius / rn;
        let mut m = len;
        if qa < 1.0 && self.bound[k] > 0.0 {
            // Smallest m with bound * qa^(m+1) / (1 - qa) <= tail * |r|.
            let target = self.tail * rn * (1.0 - qa) / self.bound[k];
            let mut p = qa;
            let mut n = 0;
            while n < m && p > target {
                p *= qa;
                n += 1;
            }
            m = n;
        }
        m
    }

    /// `W_k'(z)` of obstacle `k`, cut as in [`Corrections::dw`].
    #[inline]
    pub(super) fn dw_one(&self, k: usize, o: &Obstacle, z: Complex64, s: f64) -> Complex64 {
        self.dw_from(k, o, z - o.center, s)
    }

    /// [`Corrections::dw_one`] at `z = b_k + r`, from the offset `r`.
    #[inline]
    pub(super) fn dw_from(&self, k: usize, o: &Obstacle, r: Complex64, s: f64) -> Complex64 {
        let (c, esc) = self.dw_series(k, s);
        let q = o.radius / r;
        let m = self.cut(k, o, r, c.len());
        let mut h = horner_weighted(&c[..m], q);
        if let Some((e, s)) = esc {
            h += s * horner_weighted(&e[..m], q);
        }
        -h / r
    }

    /// `W_k'(z)` of obstacle `k` with its first `m` terms, from
    /// `q = a_k / (z - b_k)` and `inv = 1 / (z - b_k)`, computed by the
    /// caller.
    #[inline]
    pub(super) fn dw_scaled(&self, k: usize, q: Complex64, inv: Complex64, s: f64, m: usize) -> Complex64 {
        let (c, esc) = self.dw_series(k, s);
        let mut h = horner_weighted(&c[..m], q);
        if let Some((e, s)) = esc {
            h += s * horner_weighted(&e[..m], q);
        }
        -h * inv
    }

    /// The terms of obstacle `k`'s series that keep `W_k'` within the
    /// tolerance everywhere at least `r_min` from its centre: the first `m`
    /// with `q^(m+1) sum_{n>m} n (|c0_n| + |cesc_n|) <= tail r_min`,
    /// `q = a_k / r_min` (all of them where `r_min <= a_k`). Tighter than
    /// [`Corrections::dw`]'s cut, which bounds every coefficient by the
    /// largest: the coefficients themselves decay.
    pub(super) fn terms_beyond(&self, k: usize, o: &Obstacle, r_min: f64) -> usize {
        let r = self.offsets[k]..self.offsets[k + 1];
        let len = r.len();
        if !(r_min > o.radius) {
            return len;
        }
        let q = o.radius / r_min;
        let weight = |i: usize| {
            let n = (i + 1) as f64;
            n * (self.c0[r.start + i].norm() + self.cesc.get(r.start + i).map_or(0.0, |v| v.norm()))
        };
        // Suffix sums from the last term down; the first m that passes.
        let mut suffix = vec![0.0; len + 1];
        for i in (0..len).rev() {
            suffix[i] = suffix[i + 1] + weight(i);
        }
        let mut p = q;
        for (m, &rest) in suffix.iter().enumerate() {
            if p * rest <= self.tail * r_min {
                return m;
            }
            p *= q;
        }
        len
    }

    /// The escape part of `W_k'(z)` at unit `sin(omega t)` (0 without
    /// escape), at `z = b_k + r`.
    #[inline]
    pub(super) fn dw_escape_from(&self, k: usize, o: &Obstacle, r: Complex64) -> Complex64 {
        if self.cesc.is_empty() {
            return Complex64::new(0.0, 0.0);
        }
        let e = &self.dcesc[self.offsets[k]..self.offsets[k + 1]];
        let m = self.cut(k, o, r, e.len());
        -horner_weighted(&e[..m], o.radius / r) / r
    }

    /// `sum_k W_k''(z)`.
    pub(super) fn d2w(&self, obstacles: &[Obstacle], z: Complex64, s: f64) -> Complex64 {
        let mut d = Complex64::new(0.0, 0.0);
        for (k, o) in obstacles.iter().enumerate() {
            d += self.d2w_one(k, o, z, s);
        }
        d
    }

    /// `W_k''(z)` of obstacle `k`.
    pub(super) fn d2w_one(&self, k: usize, o: &Obstacle, z: Complex64, s: f64) -> Complex64 {
        self.d2w_terms(k, o, z, s, usize::MAX)
    }

    /// `W_k''(z)` of obstacle `k` with its first `m` terms at most.
    pub(super) fn d2w_terms(&self, k: usize, o: &Obstacle, z: Complex64, s: f64, m: usize) -> Complex64 {
        let (c, esc) = self.series(k, s);
        let m = m.min(c.len());
        let (c, esc) = (&c[..m], esc.map(|(e, s)| (&e[..m], s)));
        let r = z - o.center;
        let q = o.radius / r;
        let weighted = |c: &[Complex64]| {
            let mut acc = Complex64::new(0.0, 0.0);
            for (i, cn) in c.iter().enumerate().rev() {
                let n = (i + 1) as f64;
                acc = (acc + n * (n + 1.0) * cn) * q;
            }
            acc
        };
        let mut h = weighted(c);
        if let Some((e, s)) = esc {
            h += s * weighted(e);
        }
        h / (r * r)
    }

    /// `sum_k W_k(z)`.
    pub(super) fn w(&self, obstacles: &[Obstacle], z: Complex64, s: f64) -> Complex64 {
        let mut w = Complex64::new(0.0, 0.0);
        for (k, o) in obstacles.iter().enumerate() {
            let (c, esc) = self.series(k, s);
            let q = o.radius / (z - o.center);
            let plain = |c: &[Complex64]| {
                let mut acc = Complex64::new(0.0, 0.0);
                for cn in c.iter().rev() {
                    acc = (acc + cn) * q;
                }
                acc
            };
            w += plain(c);
            if let Some((e, s)) = esc {
                w += s * plain(e);
            }
        }
        w
    }
}

/// `max_n n |c_n|` of a series: with it, the terms of `sum n c_n q^n` past
/// `m` are at most `bound |q|^(m+1) / (1 - |q|)`.
fn series_bound(c: &[Complex64]) -> f64 {
    c.iter().enumerate().map(|(i, v)| (i + 1) as f64 * v.norm()).fold(0.0, f64::max)
}

/// `sum_n d_n q^n` (`n` from 1) by Horner's rule in `q^2` (the odd and
/// the even powers in two chains): the same bits as [`horner_dw`] of the
/// series whose `n c_n` are the `d_n`.
#[inline]
fn horner_weighted(d: &[Complex64], q: Complex64) -> Complex64 {
    polynomial(d.len(), |i| d[i], q) * q
}

/// `sum_n n c_n q^n` (`n` from 1), as [`horner_weighted`].
#[inline]
fn horner_dw(c: &[Complex64], q: Complex64) -> Complex64 {
    polynomial(c.len(), |i| (i + 1) as f64 * c[i], q) * q
}

/// The known part of obstacle `j`'s terms: its image of the free stream
/// and its translating-cylinder term (if `free` is given: the base
/// problem) and its vortex of strength `circ[j]`.
#[inline]
fn known_dw(free: Option<&FreeStream>, o: &Obstacle, circ: f64, z: Complex64) -> Complex64 {
    known_dw_from(free, o, circ, z - o.center)
}

/// [`known_dw`] at `z = b + r`, from the offset `r` (the tree samples
/// each obstacle's terms about its centre: exact there at any distance
/// from the origin).
#[inline]
fn known_dw_from(free: Option<&FreeStream>, o: &Obstacle, circ: f64, r: Complex64) -> Complex64 {
    let mut d = Complex64::new(0.0, circ) / r;
    if let Some(f) = free {
        let a2 = o.radius * o.radius;
        d += super::circle_theorem::image_dw_from(f, r, o.center, a2);
        if o.velocity != Complex64::new(0.0, 0.0) {
            d += super::translating_dw(o, a2, r);
        }
    }
    d
}

struct Problem<'a> {
    obstacles: &'a [Obstacle],
    free: Option<&'a FreeStream>,
    circ: Vec<f64>,
    /// Scale of the coefficients: speed scale times radius.
    scale: f64,
    /// Where the solve says how far it has got, if anyone looks.
    progress: Option<&'a SolveProgress>,
}

/// How far an exact solve has got, for a front end that shows it while
/// the solve runs on another thread: the bodies, the terms of the
/// current round, the sweeps (or the solver's products) so far and the
/// last sweep's change. Updated as the solve goes; reading it costs the
/// solve nothing.
#[derive(Debug, Default)]
pub struct SolveProgress {
    bodies: AtomicUsize,
    terms: AtomicUsize,
    rounds: AtomicUsize,
    iterations: AtomicUsize,
    change: AtomicU64,
    tree: AtomicBool,
}

/// What [`SolveProgress::snapshot`] reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveSnapshot {
    /// The bodies solved for.
    pub bodies: usize,
    /// The Laurent terms of the current round, over every body.
    pub terms: usize,
    /// The round (the terms double from one to the next).
    pub round: usize,
    /// Gauss-Seidel sweeps, or GMRES products through the multipole tree,
    /// of this round so far.
    pub iterations: usize,
    /// Whether the solve goes through the tree (GMRES).
    pub tree: bool,
    /// The last sweep's largest change of a coefficient, relative to the
    /// speed scale (the sweeps stop below 1e-16); NaN for GMRES.
    pub change: f64,
}

impl SolveProgress {
    /// Nothing solved yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Where the solve is; `None` before it has started (or where the
    /// field needs none).
    pub fn snapshot(&self) -> Option<SolveSnapshot> {
        let round = self.rounds.load(Ordering::Relaxed);
        (round > 0).then(|| SolveSnapshot {
            bodies: self.bodies.load(Ordering::Relaxed),
            terms: self.terms.load(Ordering::Relaxed),
            round,
            iterations: self.iterations.load(Ordering::Relaxed),
            tree: self.tree.load(Ordering::Relaxed),
            change: f64::from_bits(self.change.load(Ordering::Relaxed)),
        })
    }

    fn round(&self, bodies: usize, terms: usize, tree: bool) {
        self.bodies.store(bodies, Ordering::Relaxed);
        self.terms.store(terms, Ordering::Relaxed);
        self.tree.store(tree, Ordering::Relaxed);
        self.iterations.store(0, Ordering::Relaxed);
        self.change.store(f64::NAN.to_bits(), Ordering::Relaxed);
        self.rounds.fetch_add(1, Ordering::Relaxed);
    }

    fn iteration(&self, change: f64) {
        self.iterations.fetch_add(1, Ordering::Relaxed);
        self.change.store(change.to_bits(), Ordering::Relaxed);
    }
}

/// Solves for the coefficients at given term counts; returns them and the sweeps.
/// `truncation`: the velocity, relative to the speed scale, that the terms
/// of a series left out on another circle may add (0: none left out).
fn gauss_seidel(p: &Problem, terms: &[usize], truncation: f64) -> Result<(Vec<usize>, Vec<Complex64>, usize), FlowError> {
    let n_obs = p.obstacles.len();
    let mut offsets = Vec::with_capacity(n_obs + 1);
    offsets.push(0);
    for &t in terms {
        offsets.push(offsets.last().unwrap() + t);
    }
    let mut c = vec![Complex64::new(0.0, 0.0); *offsets.last().unwrap()];
    // Collocation: M_k = 2 P_k + 8 equally spaced points on circle k.
    struct Circle {
        m: usize,
        points: Vec<Complex64>,
        /// a_k e^{i theta_m}
        radial: Vec<Complex64>,
        /// e^{-2 pi i j / M}
        roots: Vec<Complex64>,
        known: Vec<Complex64>,
    }
    let circles: Vec<Circle> = p
        .obstacles
        .par_iter()
        .enumerate()
        .map(|(k, o)| {
            let m = 2 * terms[k] + 8;
            let radial: Vec<Complex64> = (0..m).map(|j| Complex64::from_polar(o.radius, TAU * j as f64 / m as f64)).collect();
            let points: Vec<Complex64> = radial.iter().map(|r| o.center + r).collect();
            let roots = (0..m).map(|j| Complex64::from_polar(1.0, -TAU * j as f64 / m as f64)).collect();
            let known = points
                .iter()
                .zip(&radial)
                .map(|(&z, &rad)| {
                    let mut d = Complex64::new(0.0, 0.0);
                    for (j, oj) in p.obstacles.iter().enumerate() {
                        if j != k {
                            d += known_dw(p.free, oj, p.circ[j], z);
                        }
                    }
                    d * rad
                })
                .collect();
            Circle {
                m,
                points,
                radial,
                roots,
                known,
            }
        })
        .collect();
    let mut h = Vec::new();
    let mut new = Vec::new();
    // Per obstacle, `max_n n |c_n|` of its current coefficients, and the
    // terms of each series used on the circle being updated.
    let mut bound = vec![0.0; n_obs];
    let mut used = Vec::with_capacity(n_obs);
    // The velocity that a series' dropped terms may add, at most.
    let tail = truncation * p.scale;
    let mut anchor = f64::INFINITY;
    let mut stalled = 0;
    for sweep in 1..=MAX_SWEEPS {
        let mut change: f64 = 0.0;
        for k in 0..n_obs {
            let (circle, ok) = (&circles[k], &p.obstacles[k]);
            // How many of each other series' terms matter on this circle:
            // with `q <= q_max` there, the terms past `m` add at most
            // `bound q_max^(m+1) / (1 - q_max) / r_min` to the velocity.
            used.clear();
            used.extend(p.obstacles.iter().enumerate().map(|(j, oj)| {
                let len = offsets[j + 1] - offsets[j];
                if j == k || bound[j] == 0.0 {
                    return 0;
                }
                let r_min = (oj.center - ok.center).norm() - ok.radius;
                let q_max = oj.radius / r_min;
                if !(q_max < 1.0) {
                    return len;
                }
                let target = tail * r_min * (1.0 - q_max) / bound[j];
                let (mut pow, mut m) = (q_max, 0);
                while m < len && pow > target {
                    pow *= q_max;
                    m += 1;
                }
                m
            }));
            // The radial velocity of everything else at each point: each
            // point on its own, so the same bits on any number of threads.
            let at = |(idx, &z): (usize, &Complex64)| {
                let mut d = Complex64::new(0.0, 0.0);
                for (j, oj) in p.obstacles.iter().enumerate() {
                    if used[j] > 0 {
                        let r = z - oj.center;
                        let q = oj.radius / r;
                        d -= horner_dw(&c[offsets[j]..offsets[j] + used[j]], q) / r;
                    }
                }
                circle.known[idx] + d * circle.radial[idx]
            };
            let parallel = circle.m * used.iter().sum::<usize>() > PARALLEL_WORK;
            if parallel {
                circle.points.par_iter().enumerate().map(at).collect_into_vec(&mut h);
            } else {
                h.clear();
                h.extend(circle.points.iter().enumerate().map(at));
            }
            let inv_m = 1.0 / circle.m as f64;
            let scale = p.scale * ok.radius;
            // Its Fourier coefficients, one term at a time.
            let coefficient = |n: usize| {
                let mut e = Complex64::new(0.0, 0.0);
                for (idx, hv) in h.iter().enumerate() {
                    e += hv * circle.roots[(n * idx) % circle.m];
                }
                (e * inv_m).conj() / n as f64
            };
            if parallel {
                (1..terms[k] + 1).into_par_iter().map(coefficient).collect_into_vec(&mut new);
            } else {
                new.clear();
                new.extend((1..=terms[k]).map(coefficient));
            }
            let own = &mut c[offsets[k]..offsets[k + 1]];
            for (slot, &v) in own.iter_mut().zip(&new) {
                change = change.max((v - *slot).norm() / scale);
                *slot = v;
            }
            bound[k] = series_bound(own);
        }
        if let Some(progress) = p.progress {
            progress.iteration(change);
        }
        if !change.is_finite() {
            return Err(FlowError::ExactDiverged {
                sweeps: sweep,
                solver: SWEEPS,
            });
        }
        if change < 1e-16 {
            return Ok((offsets, c, sweep));
        }
        // Round-off floor: the change stops shrinking. Close disks converge
        // slowly (by a factor near 1 per sweep) but steadily, so a stall is
        // many sweeps without the change halving, not one slow sweep.
        if change < 0.5 * anchor {
            anchor = change;
            stalled = 0;
        } else {
            stalled += 1;
            if stalled > STALL_SWEEPS && change < 1e-12 {
                return Ok((offsets, c, sweep));
            }
        }
    }
    Err(FlowError::ExactDiverged {
        sweeps: MAX_SWEEPS,
        solver: SWEEPS,
    })
}

/// What Gauss-Seidel's count in [`FlowError::ExactDiverged`] counts.
const SWEEPS: &str = "Gauss-Seidel sweeps";

/// The coefficients at given term counts: Gauss-Seidel sweeps over the
/// obstacles for small fields, GMRES through the tree for large ones.
fn coefficients(
    p: &Problem,
    terms: &[usize],
    tree: Option<&Arc<Tree>>,
    stop: Option<&AtomicBool>,
) -> Result<(Vec<usize>, Vec<Complex64>, usize), FlowError> {
    match tree {
        Some(tree) => reflections_by_tree(p, terms, tree, stop),
        None => gauss_seidel(p, terms, TRUNCATION),
    }
}

/// Matrix-vector products of GMRES at most before the solve gives up.
const MAX_PRODUCTS: usize = 600;
/// Krylov vectors kept before a restart.
const RESTART: usize = 30;
/// GMRES's target: the residual of the fixed-point equation against its
/// right-hand side (the tree's sums hold to about 1e-15).
const GMRES_TOLERANCE: f64 = 1e-14;

/// One circle's collocation: `2 P + 8` equally spaced points.
struct Collocation {
    points: Vec<Complex64>,
    /// `a_k e^{i theta_m}`.
    radial: Vec<Complex64>,
    /// `e^{-2 pi i j / M}`.
    roots: Vec<Complex64>,
}

impl Collocation {
    fn new(o: &Obstacle, terms: usize) -> Collocation {
        let m = 2 * terms + 8;
        let radial: Vec<Complex64> = (0..m).map(|j| Complex64::from_polar(o.radius, TAU * j as f64 / m as f64)).collect();
        Collocation {
            points: radial.iter().map(|r| o.center + r).collect(),
            roots: (0..m).map(|j| Complex64::from_polar(1.0, -TAU * j as f64 / m as f64)).collect(),
            radial,
        }
    }

    /// The coefficients that cancel the radial velocity `h` (already
    /// times `a_k e^{i theta}`) on the circle: `c_n = conj(e_n) / n`.
    fn cancel(&self, h: &[Complex64], terms: usize, out: &mut Vec<Complex64>) {
        let m = self.points.len();
        let inv_m = 1.0 / m as f64;
        out.extend((1..=terms).map(|n| {
            let mut e = Complex64::new(0.0, 0.0);
            for (idx, hv) in h.iter().enumerate() {
                e += hv * self.roots[(n * idx) % m];
            }
            (e * inv_m).conj() / n as f64
        }));
    }
}

/// The reflection method's fixed point `c = F(c)` (what each Gauss-Seidel
/// sweep iterates) as the linear system `(I - T) c = F(0)`, `T` the
/// reflection of every other circle's corrections, solved by restarted
/// GMRES over the reals (`T` is only real-linear: it conjugates). Every
/// product with `T` is one pass of the tree: the corrections' expansions,
/// then at each collocation point its leaf's local expansion plus the near
/// circles' series. The self-block is inverted exactly by the reflection
/// itself, so the system is already block-preconditioned.
fn reflections_by_tree(
    p: &Problem,
    terms: &[usize],
    tree: &Tree,
    stop: Option<&AtomicBool>,
) -> Result<(Vec<usize>, Vec<Complex64>, usize), FlowError> {
    let obstacles = p.obstacles;
    let mut offsets = Vec::with_capacity(obstacles.len() + 1);
    offsets.push(0);
    for &t in terms {
        offsets.push(offsets.last().unwrap() + t);
    }
    let circles: Vec<Collocation> = obstacles.par_iter().zip(terms).map(|(o, &t)| Collocation::new(o, t)).collect();
    // The known terms of every other obstacle at each collocation point.
    let known_expansions = tree.expand(|j, r| known_dw_from(p.free, &obstacles[j], p.circ[j], r));
    let known: Vec<Vec<Complex64>> = circles
        .par_iter()
        .enumerate()
        .map(|(k, circle)| {
            circle
                .points
                .iter()
                .zip(&circle.radial)
                .map(|(&z, &rad)| {
                    let leaf = collocation_leaf(tree, z);
                    let (mut d, _) = tree.local(&known_expansions, leaf, z, false);
                    for j in tree.near(leaf).filter(|&j| j != k) {
                        d += known_dw(p.free, &obstacles[j], p.circ[j], z);
                    }
                    d * rad
                })
                .collect()
        })
        .collect();
    // F(c), with or without the known terms.
    let reflect = |c: &[Complex64], with_known: bool| -> Vec<Complex64> {
        let series = |j: usize| &c[offsets[j]..offsets[j + 1]];
        let corrections = tree.expand(|j, r| -horner_dw(series(j), obstacles[j].radius / r) / r);
        let parts: Vec<Vec<Complex64>> = circles
            .par_iter()
            .enumerate()
            .map(|(k, circle)| {
                let h: Vec<Complex64> = circle
                    .points
                    .iter()
                    .zip(&circle.radial)
                    .enumerate()
                    .map(|(i, (&z, &rad))| {
                        let leaf = collocation_leaf(tree, z);
                        let (mut d, _) = tree.local(&corrections, leaf, z, false);
                        for j in tree.near(leaf).filter(|&j| j != k) {
                            let r = z - obstacles[j].center;
                            d -= horner_dw(series(j), obstacles[j].radius / r) / r;
                        }
                        let own = d * rad;
                        if with_known { known[k][i] + own } else { own }
                    })
                    .collect();
                let mut out = Vec::with_capacity(terms[k]);
                circle.cancel(&h, terms[k], &mut out);
                out
            })
            .collect();
        parts.concat()
    };
    // GMRES solves for `c / (S a_k)`, coefficients of order one: its
    // norms then neither underflow nor overflow at any speed scale `S` and
    // radius that Gauss-Seidel (which weighs changes the same way) handles.
    let unit: Vec<f64> = obstacles
        .iter()
        .zip(terms)
        .flat_map(|(o, &t)| std::iter::repeat_n(p.scale * o.radius, t))
        .collect();
    let to_c = |y: &[Complex64]| -> Vec<Complex64> { y.iter().zip(&unit).map(|(v, u)| v * u).collect() };
    let zero = vec![Complex64::new(0.0, 0.0); unit.len()];
    let rhs: Vec<Complex64> = reflect(&zero, true).iter().zip(&unit).map(|(v, u)| v / u).collect();
    let solution = gmres(
        |y| {
            if let Some(progress) = p.progress {
                progress.iteration(f64::NAN);
            }
            let t = reflect(&to_c(y), false);
            y.iter().zip(&t).zip(&unit).map(|((a, b), u)| a - b / u).collect()
        },
        &rhs,
        stop,
    )
    .map_err(|end| match end {
        Unsolved::Failed(products) => FlowError::ExactDiverged {
            sweeps: products,
            solver: "GMRES products",
        },
        Unsolved::Stopped => FlowError::Interrupted,
    })?;
    // Short of GMRES's own target but near round-off (a stall there, or
    // out of products): the best iterate goes on to the boundary test,
    // which is the judge.
    Ok((offsets, to_c(&solution.x), solution.products))
}

/// The leaf whose box holds a collocation point: every circle lies in the
/// tree's square, and a circle's own obstacle is always among the near
/// obstacles of a leaf whose box meets it (never in its local expansion).
fn collocation_leaf(tree: &Tree, z: Complex64) -> u32 {
    tree.leaf_at(z).expect("the tree's square holds every circle")
}

/// The inner product of `C^n` as `R^{2n}`.
fn dot(a: &[Complex64], b: &[Complex64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x.re * y.re + x.im * y.im).sum()
}

/// Why [`gmres`] found no solution.
enum Unsolved {
    /// It failed after these products.
    Failed(usize),
    /// Its `stop` was set.
    Stopped,
}

/// What [`gmres`] found.
struct Solution {
    /// The iterate of the smallest residual seen.
    x: Vec<Complex64>,
    /// Products with the system taken.
    products: usize,
}

/// GMRES's best iterate is handed on when it stopped short of
/// [`GMRES_TOLERANCE`] with a residual below this (relative to the
/// right-hand side): near round-off, where the boundary test decides.
/// Above it the solve has failed, and doubling the terms would not help.
const GMRES_HANDED_ON: f64 = 1e-10;

/// Restarted GMRES for the real-linear `a(x) = b`, from `x = b`. It stops
/// at [`GMRES_TOLERANCE`], after [`MAX_PRODUCTS`], or when a whole restart
/// cuts the residual by less than a tenth (round-off's floor), and returns
/// the best iterate if its residual is below [`GMRES_HANDED_ON`]; else, or
/// when it met a number that is not finite, the products it took. Every
/// sum runs in one order: the same bits on any number of threads. Once
/// `stop` is set it gives up before its next product.
fn gmres(a: impl Fn(&[Complex64]) -> Vec<Complex64>, b: &[Complex64], stop: Option<&AtomicBool>) -> Result<Solution, Unsolved> {
    let stopped = || stop.is_some_and(|s| s.load(Ordering::Relaxed));
    let b_norm = dot(b, b).sqrt();
    if !b_norm.is_finite() {
        return Err(Unsolved::Failed(0));
    }
    if b_norm == 0.0 {
        return Ok(Solution {
            x: b.to_vec(),
            products: 0,
        });
    }
    let goal = GMRES_TOLERANCE * b_norm;
    let mut x = b.to_vec();
    let mut products = 0;
    let mut best: Option<(f64, Vec<Complex64>)> = None;
    loop {
        if stopped() {
            return Err(Unsolved::Stopped);
        }
        let ax = a(&x);
        products += 1;
        let r: Vec<Complex64> = b.iter().zip(&ax).map(|(p, q)| p - q).collect();
        let beta = dot(&r, &r).sqrt();
        if !beta.is_finite() {
            return Err(Unsolved::Failed(products));
        }
        if beta <= goal {
            return Ok(Solution { x, products });
        }
        let previous = best.as_ref().map_or(f64::INFINITY, |(b, _)| *b);
        let stalled = beta > 0.9 * previous;
        if beta < previous {
            best = Some((beta, x.clone()));
        }
        if stalled || products >= MAX_PRODUCTS {
            return match best {
                Some((beta, x)) if beta <= GMRES_HANDED_ON * b_norm => Ok(Solution { x, products }),
                _ => Err(Unsolved::Failed(products)),
            };
        }
        let mut basis = vec![r.iter().map(|v| v / beta).collect::<Vec<_>>()];
        // Hessenberg columns, Givens rotations and the rotated right-hand side.
        let mut h: Vec<Vec<f64>> = Vec::new();
        let mut rotations: Vec<(f64, f64)> = Vec::new();
        let mut g = vec![beta];
        for j in 0..RESTART {
            if stopped() {
                return Err(Unsolved::Stopped);
            }
            let mut w = a(&basis[j]);
            products += 1;
            let mut column = Vec::with_capacity(j + 2);
            for v in &basis {
                let hij = dot(&w, v);
                for (wi, vi) in w.iter_mut().zip(v) {
                    *wi -= hij * vi;
                }
                column.push(hij);
            }
            let next = dot(&w, &w).sqrt();
            column.push(next);
            for (i, &(cs, sn)) in rotations.iter().enumerate() {
                let (p, q) = (column[i], column[i + 1]);
                column[i] = cs * p + sn * q;
                column[i + 1] = -sn * p + cs * q;
            }
            let (p, q) = (column[j], column[j + 1]);
            let norm = p.hypot(q);
            if !(norm.is_finite()) {
                return Err(Unsolved::Failed(products));
            }
            let (cs, sn) = if norm == 0.0 { (1.0, 0.0) } else { (p / norm, q / norm) };
            column[j] = norm;
            column[j + 1] = 0.0;
            rotations.push((cs, sn));
            g.push(-sn * g[j]);
            g[j] *= cs;
            h.push(column);
            let done = g[j + 1].abs() <= goal || products >= MAX_PRODUCTS || next == 0.0;
            if !done {
                basis.push(w.iter().map(|v| v / next).collect());
            }
            if done || j + 1 == RESTART {
                // Back substitution: y from the triangle, x += V y. The
                // next pass's residual says whether x is there.
                let n = h.len();
                let mut y = vec![0.0; n];
                for i in (0..n).rev() {
                    let mut s = g[i];
                    for (k, yk) in y.iter().enumerate().take(n).skip(i + 1) {
                        s -= h[k][i] * yk;
                    }
                    y[i] = if h[i][i] == 0.0 { 0.0 } else { s / h[i][i] };
                }
                for (v, yi) in basis.iter().zip(&y) {
                    for (xi, vi) in x.iter_mut().zip(v) {
                        *xi += yi * vi;
                    }
                }
                break;
            }
        }
    }
}

/// The largest normal velocity on any circle, between the collocation
/// points, relative to `speed`.
fn residual(field: &Field, terms: &[usize], speed: f64) -> f64 {
    let times = residual_times(field);
    // A maximum: the same in any order, so circle by circle in parallel.
    field
        .obstacles()
        .par_iter()
        .enumerate()
        .map(|(k, o)| {
            let mut worst: f64 = 0.0;
            let m = 4 * (2 * terms[k] + 8) + 3;
            for j in 0..m {
                let theta = TAU * (j as f64 + 0.5) / m as f64;
                let n = Complex64::from_polar(1.0, theta);
                let z = o.center + o.radius * n;
                // The body's own normal velocity, which the flow matches.
                let own = (o.velocity.conj() * n).re;
                for &t in &times {
                    let radial = (n * field.dw(z, t)).re - own;
                    worst = worst.max(radial.abs() / speed);
                }
            }
            worst
        })
        .reduce(|| 0.0, f64::max)
}

/// The times at which the residual is measured. The normal velocity is
/// `r0 + s r1` pointwise with `s = sin(omega t)`, so its values at `s = 0`
/// and `s = 1` bound it at every time (by `3 max`); each of the two
/// coefficient sets is also converged on its own.
fn residual_times(field: &Field) -> Vec<f64> {
    match field.spec.escape {
        Some(e) if e.omega != 0.0 => vec![0.0, std::f64::consts::FRAC_PI_2 / e.omega],
        _ => vec![0.0],
    }
}

/// How fast the series of each disk decays, from the geometry: `rho_k`
/// such that its coefficients shrink like `rho_k^n`. `rho_k a_k` is the
/// distance from its centre of the farthest singularity that its series
/// must cancel: for each other disk `j`, the limit point of the pair's
/// image sequence (the point inside disk `k` whose inverses in both
/// circles coincide), and the reflection into disk `k` of each sink's
/// image in disk `j` (close to the boundary when the sink sits in a narrow
/// gap). Further images of three or more disks are left to the doubling
/// in [`solve`]. Also the pair `(k, j)` that sets the largest `rho`.
///
/// Each disk's neighbours are visited nearest first, through a grid of
/// the centres, until no farther disk can raise its `rho`: the ratio of a
/// disk `k` to one `d` away of radius `b` is at most `a_k / (d - b)`
/// (the limit point in disk `k` is the inverse of one inside the other).
/// Disks much larger than the grid's cells are paired with every disk
/// directly. The result is that of every pair, the pair too (the first in
/// the order `(k, j)` with the largest ratio): O(n) for fields of similar
/// disks instead of O(n^2).
fn decay(obstacles: &[Obstacle], sinks: &[Sink]) -> (Vec<f64>, (usize, usize)) {
    let ratio = |k: usize, j: usize| {
        let (o, p) = (&obstacles[k], &obstacles[j]);
        let mut r = limit_ratio(o.radius, p.radius, (o.center - p.center).norm());
        for s in sinks {
            let image = p.center + p.radius * p.radius / (s.at - p.center).conj();
            r = r.max(o.radius / (image - o.center).norm());
        }
        r
    };
    let grid = CentreGrid::new(obstacles);
    // Per disk: its `rho` and the first `j` that gives it.
    let best: Vec<(f64, usize)> = (0..obstacles.len())
        .into_par_iter()
        .map(|k| {
            let best = std::cell::Cell::new((0.0, usize::MAX));
            let mut consider = |j: usize| {
                let (r0, j0) = best.get();
                if j != k {
                    let r = ratio(k, j);
                    if r > r0 || (r == r0 && j < j0) {
                        best.set((r, j));
                    }
                }
            };
            match &grid {
                None => (0..obstacles.len()).for_each(&mut consider),
                Some(g) => {
                    g.large.iter().for_each(|&j| consider(j));
                    let o = &obstacles[k];
                    let (ci, cj) = g.cell_of(o.center);
                    for m in 0.. {
                        if !g.ring(ci, cj, m, &mut consider) {
                            break;
                        }
                        // Centres beyond ring `m` are at least `m h` away.
                        let gap = m as f64 * g.h - g.small_max;
                        if gap > 0.0 && o.radius / gap * (1.0 + 1e-12) < best.get().0 {
                            break;
                        }
                    }
                }
            }
            best.get()
        })
        .collect();
    let rho: Vec<f64> = best.iter().map(|b| b.0).collect();
    // The first disk with the largest `rho` (none above 0: the pair (0, 0)).
    let mut worst = (0.0, (0, 0));
    for (k, &(r, j)) in best.iter().enumerate() {
        if r > worst.0 {
            worst = (r, (k.min(j), k.max(j)));
        }
    }
    (rho, worst.1)
}

/// The centres of the disks in square cells of side `h` (about one per
/// cell), and the disks too large for them (radius above `2 h`).
struct CentreGrid {
    min: Complex64,
    h: f64,
    nx: usize,
    ny: usize,
    /// The disks of each cell (`start[c]..start[c + 1]` of `items`).
    start: Vec<usize>,
    items: Vec<usize>,
    /// The largest radius of the disks in cells.
    small_max: f64,
    large: Vec<usize>,
}

impl CentreGrid {
    /// `None` for fields too small or too degenerate for cells (a pair
    /// of disks each with every other then costs no more).
    fn new(obstacles: &[Obstacle]) -> Option<CentreGrid> {
        let n = obstacles.len();
        if n < 64 {
            return None;
        }
        let (mut min, mut max) = (obstacles[0].center, obstacles[0].center);
        for o in obstacles {
            min = Complex64::new(min.re.min(o.center.re), min.im.min(o.center.im));
            max = Complex64::new(max.re.max(o.center.re), max.im.max(o.center.im));
        }
        let (w, hgt) = (max.re - min.re, max.im - min.im);
        let h = (w * hgt / n as f64).sqrt().max(w.max(hgt) / n as f64);
        if !(h > 0.0 && h.is_finite()) {
            return None;
        }
        let nx = (w / h) as usize + 1;
        let ny = (hgt / h) as usize + 1;
        let mut grid = CentreGrid {
            min,
            h,
            nx,
            ny,
            start: vec![0; nx * ny + 1],
            items: Vec::new(),
            small_max: 0.0,
            large: Vec::new(),
        };
        let mut cell = vec![usize::MAX; n];
        for (k, o) in obstacles.iter().enumerate() {
            if o.radius > 2.0 * h {
                grid.large.push(k);
            } else {
                let (i, j) = grid.cell_of(o.center);
                cell[k] = j * nx + i;
                grid.start[cell[k] + 1] += 1;
                grid.small_max = grid.small_max.max(o.radius);
            }
        }
        for c in 0..nx * ny {
            grid.start[c + 1] += grid.start[c];
        }
        let mut fill = grid.start.clone();
        grid.items = vec![0; grid.start[nx * ny]];
        for (k, &c) in cell.iter().enumerate().filter(|(_, c)| **c != usize::MAX) {
            grid.items[fill[c]] = k;
            fill[c] += 1;
        }
        Some(grid)
    }

    fn cell_of(&self, z: Complex64) -> (usize, usize) {
        let i = ((z.re - self.min.re) / self.h).floor().max(0.0) as usize;
        let j = ((z.im - self.min.im) / self.h).floor().max(0.0) as usize;
        (i.min(self.nx - 1), j.min(self.ny - 1))
    }

    /// Visits the disks of the cells `m` cells (Chebyshev) from `(i, j)`;
    /// false once that ring lies wholly outside the grid.
    fn ring(&self, i: usize, j: usize, m: usize, visit: &mut impl FnMut(usize)) -> bool {
        let (i, j, m) = (i as i64, j as i64, m as i64);
        let (nx, ny) = (self.nx as i64, self.ny as i64);
        if i - m < 0 && j - m < 0 && i + m >= nx && j + m >= ny {
            return false;
        }
        let mut cell = |a: i64, b: i64| {
            if a >= 0 && b >= 0 && a < nx && b < ny {
                let c = (b * nx + a) as usize;
                self.items[self.start[c]..self.start[c + 1]].iter().for_each(|&k| visit(k));
            }
        };
        if m == 0 {
            cell(i, j);
            return true;
        }
        for a in i - m..=i + m {
            cell(a, j - m);
            cell(a, j + m);
        }
        for b in j - m + 1..j + m {
            cell(i - m, b);
            cell(i + m, b);
        }
        true
    }
}

/// Terms for a series decaying like `rho^n` to shrink by `e^-digits`
/// (`usize::MAX` when it does not decay).
fn terms_for(rho: f64, digits: f64) -> usize {
    let n = (-digits / rho.ln()).ceil();
    if n.is_finite() && n >= 0.0 {
        (n as usize).max(4)
    } else {
        usize::MAX
    }
}

/// For disks of radii `a` and `b` whose centres are `d` apart, the distance
/// from the first centre of the limit point inside the first disk, over
/// `a`: the smaller root of `d x^2 - (d^2 + a^2 - b^2) x + d a^2 = 0`, in
/// a form that keeps its digits when the gap `d - a - b` is small. 1 when
/// the disks touch or overlap.
fn limit_ratio(a: f64, b: f64, d: f64) -> f64 {
    let gap = d - a - b;
    if !(gap > 0.0) {
        return 1.0;
    }
    // (d^2 + a^2 - b^2)^2 - 4 d^2 a^2, factored.
    let disc = gap * (gap + 2.0 * a) * (gap + 2.0 * b) * (d + a + b);
    2.0 * d * a / (d * d + a * a - b * b + disc.sqrt())
}

/// After a failed solve: the term whose size against the speed scale puts
/// the target below f64's round-off (its speed near the bodies over the
/// speed scale above 1e4, so that 1e-16 of it is near 1e-11 of the scale),
/// or a speed scale so small that the squares of speeds underflow. `None`:
/// the geometry is the cause.
fn round_off_cause(field: &Field, obstacles: &[Obstacle], speed: f64) -> Option<FlowError> {
    round_off_cause_past(field, obstacles, speed, 1e4, false)
}

/// [`round_off_cause`] for a term past `ratio_limit` times the speed
/// scale; `terms_only`: the terms alone (the check before a solve, for what
/// is sure to fail: 1e-16 of a term 1e8 times the scale is 1e3 times the
/// target).
fn round_off_cause_past(field: &Field, obstacles: &[Obstacle], speed: f64, ratio_limit: f64, terms_only: bool) -> Option<FlowError> {
    let culprit = |cause: String, advice: &str, culprit| FlowError::ExactRoundOff {
        cause,
        advice: advice.into(),
        culprit,
        speed_scale: speed,
    };
    let comfortable = speed > 1e-150 && speed < 1e150;
    if !terms_only && !comfortable {
        return Some(culprit(
            format!("the speed scale {speed:e} is so far from 1 that products of speeds leave f64's range"),
            "scale the scenario's speeds (uniform flow, sink strengths) towards 1",
            ExactCulprit::SpeedScale,
        ));
    }
    // Positions: f64 resolves `eps |b|` there; the boundary condition is
    // held to about that fraction of the radius.
    if let Some((k, o)) = obstacles
        .iter()
        .enumerate()
        .filter(|_| !terms_only)
        .max_by(|a, b| (a.1.center.norm() / a.1.radius).total_cmp(&(b.1.center.norm() / b.1.radius)))
    {
        let resolution = f64::EPSILON * o.center.norm() / o.radius;
        if resolution > 1e-12 {
            return Some(culprit(
                format!(
                    "obstacle {k} is {:.3e} radii from the origin, where f64 positions are {resolution:.1e} of its radius apart",
                    o.center.norm() / o.radius
                ),
                "keep the scene within about 1e4 radii of the origin (shift its coordinates), or use method = \"thresholded\"",
                ExactCulprit::Position(k),
            ));
        }
    }
    let mut worst = (0.0, None);
    for (k, o) in obstacles.iter().enumerate() {
        let esc = field.escape_amplitude.get(k).copied().unwrap_or(0.0);
        let c = (o.circulation.abs() + esc.abs()) / o.radius / speed;
        if c > worst.0 {
            worst = (c, Some(ExactCulprit::Circulation(k)));
        }
        let v = o.velocity.norm() / speed;
        if v > worst.0 {
            worst = (v, Some(ExactCulprit::Motion(k)));
        }
        for (i, s) in field.free_stream().sinks.iter().enumerate() {
            let d = ((s.at - o.center).norm() - o.radius).max(f64::MIN_POSITIVE);
            let v = s.strength.abs() / d / speed;
            if v > worst.0 {
                worst = (v, Some(ExactCulprit::Sink(i)));
            }
        }
    }
    // Lengths: the images and series divide by powers of distances
    // (`|r|^4` for the free stream's image) and multiply speeds by squares
    // of radii, which leave f64's range for lengths far from 1. Said only
    // once a solve failed, and only if no term is the cause, so that
    // nothing that solves is refused and a small body is not blamed for
    // another's circulation.
    let size = || {
        if terms_only {
            return None;
        }
        let scaled = |o: &Obstacle| {
            let (a, image) = (o.radius, speed * o.radius * o.radius);
            a > 1e-70 && a < 1e70 && image > 1e-200 && image < 1e200
        };
        let near = |o: &Obstacle| o.center.norm() + o.radius < 1e70;
        let (k, o) = obstacles.iter().enumerate().find(|(_, o)| !(scaled(o) && near(o)))?;
        Some(if scaled(o) {
            culprit(
                format!(
                    "obstacle {k} lies {:e} from the origin, so far that powers of its distances leave f64's range",
                    o.center.norm()
                ),
                "scale the scenario's lengths towards 1, or use method = \"thresholded\"",
                ExactCulprit::Position(k),
            )
        } else {
            culprit(
                format!(
                    "obstacle {k}'s radius {:e} is so far from 1, at the speed scale {speed:e}, that products of its lengths and speeds leave f64's range",
                    o.radius
                ),
                "scale the scenario's lengths (and speeds) towards 1, or use method = \"thresholded\"",
                ExactCulprit::Size(k),
            )
        })
    };
    let (ratio, Some(who)) = worst else { return size() };
    if !(ratio > ratio_limit) {
        return size();
    }
    let (cause, advice) = match who {
        ExactCulprit::Circulation(k) => (
            format!("obstacle {k}'s circulation gives speeds {ratio:.1e} times the speed scale at its circle"),
            "lower the circulation (or the escape gain)",
        ),
        ExactCulprit::Motion(k) => (
            format!("obstacle {k} moves {ratio:.1e} times faster than the speed scale"),
            "slow it down",
        ),
        ExactCulprit::Sink(i) => (
            format!("sink {i} pulls {ratio:.1e} times faster than the speed scale at the nearest circle"),
            "lower its strength or move it away from the obstacles",
        ),
        ExactCulprit::SpeedScale | ExactCulprit::Position(_) | ExactCulprit::Size(_) => (
            format!("a speed {ratio:.1e} times the speed scale"),
            "scale the speeds towards each other",
        ),
    };
    Some(culprit(cause, &format!("{advice}, or use method = \"thresholded\""), who))
}

/// Whether the exact method can resolve this geometry at all, from the
/// geometry alone (no solve): the check the solve starts with. Moving
/// obstacles use it at each pair's closest approach, before a run.
pub fn feasible(obstacles: &[Obstacle], sinks: &[Sink]) -> Result<(), FlowError> {
    if obstacles.len() < 2 {
        return Ok(());
    }
    let (rho, (first, second)) = decay(obstacles, sinks);
    let needed = rho.iter().map(|&r| terms_for(r, -TARGET.ln())).max().unwrap_or(0);
    if needed > MAX_TERMS {
        let (a, b) = (&obstacles[first], &obstacles[second]);
        return Err(FlowError::ExactTooClose {
            needed: if needed == usize::MAX { f64::INFINITY } else { needed as f64 },
            terms: MAX_TERMS,
            first,
            second,
            gap: (a.center - b.center).norm() - a.radius - b.radius,
        });
    }
    Ok(())
}

/// Solves for the exact corrections; with `tree` (fields of
/// [`super::FAST_MIN`] obstacles or more) through it, and returns the
/// field's expansions with them.
///
/// Once `stop` is set, it gives up ([`FlowError::Interrupted`]) before
/// GMRES's next product or its next doubling of the terms.
pub(super) fn solve(
    field: &Field,
    tree: Option<&Arc<Tree>>,
    stop: Option<&AtomicBool>,
    progress: Option<&SolveProgress>,
) -> Result<(Corrections, Option<Arc<super::Fast>>), FlowError> {
    let obstacles = field.obstacles();
    let speed = field.speed_scale().filter(|s| *s > 0.0).unwrap_or_else(|| {
        obstacles
            .iter()
            .map(|o| o.circulation.abs() / o.radius)
            .fold(0.0, f64::max)
            .max(field.escape_amplitude.iter().map(|k| k.abs()).fold(0.0, f64::max))
            .max(f64::MIN_POSITIVE)
    });
    // A body faster than the free stream: its boundary condition is held
    // to its own speed (round-off in its term, `1e-16 |V| a^2 / r^2` at
    // coordinates far from the origin, would otherwise sit above a target
    // relative to a slower free stream).
    let speed = speed.max(obstacles.iter().map(|o| o.velocity.norm()).fold(0.0, f64::max));
    // A term so large against the speed scale that no solve can reach the
    // target: said at once, not after the longest solve there is.
    if let Some(e) = round_off_cause_past(field, obstacles, speed, 1e8, true) {
        return Err(e);
    }
    let (rho, (first, second)) = decay(obstacles, &field.free_stream().sinks);
    let gap = (obstacles.len() > 1).then(|| {
        let (a, b) = (&obstacles[first], &obstacles[second]);
        (a.center - b.center).norm() - a.radius - b.radius
    });
    // Refused only if even the target (not the coefficients' own 1e-16)
    // would need more terms than allowed; the solve starts from the terms
    // for 1e-16, up to that limit.
    let needed = rho.iter().map(|&r| terms_for(r, -TARGET.ln())).max().unwrap_or(0);
    if needed > MAX_TERMS {
        return Err(FlowError::ExactTooClose {
            needed: if needed == usize::MAX { f64::INFINITY } else { needed as f64 },
            terms: MAX_TERMS,
            first,
            second,
            gap: gap.unwrap_or(f64::INFINITY),
        });
    }
    let mut terms: Vec<usize> = rho.iter().map(|&r| terms_for(r, 37.0).min(MAX_TERMS)).collect();
    let mut previous = f64::INFINITY;
    loop {
        if stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
            return Err(FlowError::Interrupted);
        }
        if let Some(progress) = progress {
            progress.round(obstacles.len(), terms.iter().sum(), tree.is_some());
        }
        let base = Problem {
            obstacles,
            free: Some(field.free_stream()),
            circ: obstacles.iter().map(|o| o.circulation).collect(),
            scale: speed,
            progress,
        };
        let (offsets, c0, sweeps) = coefficients(&base, &terms, tree, stop).map_err(|e| match e {
            FlowError::Interrupted => e,
            e => round_off_cause(field, obstacles, speed).unwrap_or(e),
        })?;
        let cesc = if field.escape_amplitude.is_empty() {
            Vec::new()
        } else {
            let esc = Problem {
                obstacles,
                free: None,
                circ: field.escape_amplitude.clone(),
                scale: speed,
                progress,
            };
            coefficients(&esc, &terms, tree, stop)?.1
        };
        let max_terms = *terms.iter().max().unwrap_or(&0);
        let mut corr = Corrections::new(
            offsets,
            c0,
            cesc,
            1e-15 * speed,
            ExactReport {
                max_terms,
                total_terms: terms.iter().sum(),
                sweeps,
                residual: 0.0,
            },
        );
        let mut probe = field.clone();
        probe.exact = Some(corr.clone());
        if let Some(tree) = tree {
            probe.attach_fast(Arc::clone(tree));
        }
        let res = residual(&probe, &terms, speed);
        corr.report.residual = res;
        if res < TARGET {
            return Ok((corr, probe.fast));
        }
        // Doubling the terms squares what truncation leaves: a residual
        // that did not halve is round-off's, which more terms cannot cut.
        if max_terms >= MAX_TERMS || res > 0.5 * previous {
            if let Some(e) = round_off_cause(field, obstacles, speed) {
                return Err(e);
            }
            return Err(FlowError::ExactNotConverged {
                residual: res,
                terms: max_terms,
                first,
                second,
                gap: gap.unwrap_or(f64::INFINITY),
            });
        }
        previous = res;
        for t in &mut terms {
            *t = (*t * 2).min(MAX_TERMS);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flow::{FieldSpec, Method, Uniform};

    /// The limit point of two disks is its own image through both circles:
    /// its inverse in the first circle is the point whose inverse in the
    /// second is it, `(d - x)(d - a^2 / x) = b^2`. Gaps from half a radius
    /// down to 1e-9, equal and unequal radii.
    #[test]
    fn the_limit_point_is_inverse_in_both_circles() {
        for (a, b) in [(1.0f64, 1.0f64), (1.0, 0.25), (0.25, 1.0), (3.0, 1e-3)] {
            for gap in [0.5, 0.03, 1e-4, 1e-9] {
                let d = a + b + gap * a.min(b);
                let x = a * limit_ratio(a, b, d);
                assert!(x > 0.0 && x < a, "a {a}, b {b}, gap {gap}: x {x}");
                let lhs = (d - x) * (d - a * a / x);
                assert!(
                    (lhs - b * b).abs() <= 1e-9 * b * b,
                    "a {a}, b {b}, gap {gap}: {lhs} against {}",
                    b * b
                );
            }
        }
        assert_eq!(limit_ratio(1.0, 1.0, 2.0), 1.0);
        assert_eq!(limit_ratio(1.0, 1.0, 1.5), 1.0);
    }

    /// A sink in a narrow gap: its image in one disk, reflected into the
    /// other, sets that disk's decay (closer to its boundary than the
    /// pair's limit point). And the pair named is the one that sets the
    /// largest decay, not the one with the smallest gap in absolute terms.
    /// GMRES gives up before its next product once its flag is set, at
    /// the first product or in the middle of a restart; unset, it solves.
    #[test]
    fn gmres_gives_up_once_told() {
        use std::cell::Cell;
        let n = 40;
        let b: Vec<Complex64> = (0..n).map(|k| Complex64::new(1.0 + k as f64, -0.5 * k as f64)).collect();
        // A well-conditioned real-linear map: x - 0.3 conj(shifted x).
        let a = |x: &[Complex64]| -> Vec<Complex64> { (0..n).map(|k| x[k] - 0.3 * x[(k + 1) % n].conj()).collect() };
        let flag = AtomicBool::new(false);
        let solved = gmres(a, &b, Some(&flag)).ok().expect("solves");
        assert!(solved.products > 3);
        for after in [0, 1, 3] {
            let flag = AtomicBool::new(after == 0);
            let products = Cell::new(0);
            let counted = |x: &[Complex64]| {
                products.set(products.get() + 1);
                if products.get() == after {
                    flag.store(true, Ordering::Relaxed);
                }
                a(x)
            };
            assert!(matches!(gmres(counted, &b, Some(&flag)), Err(Unsolved::Stopped)), "after {after}");
            assert_eq!(products.get(), after, "no product after the flag");
        }
        // A set flag gives a solve up before it starts.
        let field = Field::build(FieldSpec {
            free: FreeStream {
                uniform: Some(Uniform { speed: 1.0, angle: 0.0 }),
                sinks: vec![],
            },
            obstacles: (0..140)
                .map(|k| {
                    Obstacle::new(Complex64::new((k % 14) as f64 * 3.0, (k / 14) as f64 * 3.0), 0.5)
                        .with_motion(crate::flow::Motion::Velocity(Complex64::new(0.1, 0.0)))
                })
                .collect(),
            method: Method::Exact,
            escape: None,
        })
        .unwrap();
        assert_eq!(
            field.frozen_at_until(0.5, Some(&AtomicBool::new(true))).err(),
            Some(FlowError::Interrupted)
        );
        assert!(field.frozen_at_until(0.5, Some(&AtomicBool::new(false))).is_ok());
    }

    /// The grid's nearest-first search gives every disk the `rho`, and
    /// the field the pair, that all pairs give: tiled and clustered
    /// fields, disks of very different sizes (some far larger than the
    /// cells), sinks in the gaps, a line of disks, equal ratios.
    #[test]
    fn decay_through_the_grid_is_that_of_every_pair() {
        let every_pair = |obstacles: &[Obstacle], sinks: &[Sink]| {
            let mut worst = (0.0, (0, 0));
            let rho: Vec<f64> = (0..obstacles.len())
                .map(|k| {
                    let (o, mut rho) = (&obstacles[k], 0.0f64);
                    for (j, p) in obstacles.iter().enumerate().filter(|&(j, _)| j != k) {
                        let mut r = limit_ratio(o.radius, p.radius, (o.center - p.center).norm());
                        for s in sinks {
                            let image = p.center + p.radius * p.radius / (s.at - p.center).conj();
                            r = r.max(o.radius / (image - o.center).norm());
                        }
                        if r > worst.0 {
                            worst = (r, (k.min(j), k.max(j)));
                        }
                        rho = rho.max(r);
                    }
                    rho
                })
                .collect();
            (rho, worst.1)
        };
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut next = move || rng.random_range(0.0..1.0);
        let mut fields: Vec<(Vec<Obstacle>, Vec<Sink>)> = Vec::new();
        // Tiled, one disk per cell, some gaps narrow.
        let tiled: Vec<Obstacle> = (0..400)
            .map(|k| {
                let (x, y) = ((k % 20) as f64 * 5.0 + next() * 2.0, (k / 20) as f64 * 5.0 + next() * 2.0);
                Obstacle::new(Complex64::new(x, y), 0.5 + next())
            })
            .collect();
        fields.push((tiled.clone(), vec![]));
        let sinks = vec![Sink {
            at: Complex64::new(51.3, 48.7),
            strength: 1.0,
            capture: 0.0,
        }];
        fields.push((tiled, sinks));
        // Clusters of tiny disks beside a few huge ones.
        let mut mixed: Vec<Obstacle> = (0..300)
            .map(|k| {
                let c = Complex64::new((k % 3) as f64 * 400.0, (k % 5) as f64 * 300.0);
                Obstacle::new(c + Complex64::new(next() * 60.0, next() * 60.0), 0.05 + 0.2 * next())
            })
            .collect();
        mixed.retain(|o| (o.center.re - 800.0).abs() > 150.0 || (o.center.im - 600.0).abs() > 150.0);
        mixed.push(Obstacle::new(Complex64::new(800.0, 600.0), 140.0));
        mixed.push(Obstacle::new(Complex64::new(1500.0, -300.0), 90.0));
        fields.push((mixed, vec![]));
        // A line of equal, equally spaced disks: every ratio ties.
        let line: Vec<Obstacle> = (0..100).map(|k| Obstacle::new(Complex64::new(3.0 * k as f64, 0.0), 1.0)).collect();
        fields.push((line, vec![]));
        // A tiny disk whose largest ratio comes from a disk of nearly the
        // largest radius kept in cells, two cells away, past a nearer
        // tiny one: the search must allow for that radius.
        let centre = Complex64::new(55.0, 55.0);
        let mut reach: Vec<Obstacle> = (0..144)
            .map(|k| Obstacle::new(Complex64::new((k % 12) as f64 * 10.0, (k / 12) as f64 * 10.0), 0.5))
            .filter(|o| (o.center - centre).norm() > 30.0)
            .collect();
        let base = reach.len();
        reach.extend([centre, centre, centre].map(|c| Obstacle::new(c, 0.01)));
        let h = CentreGrid::new(&reach).unwrap().h;
        reach[base + 1].center = centre + 0.9 * h;
        reach[base + 2] = Obstacle::new(centre - 2.05 * h, 1.99 * h);
        assert_eq!(CentreGrid::new(&reach).map(|g| (g.h, g.large.len())), Some((h, 0)));
        let (rho, _) = every_pair(&reach, &[]);
        assert!(rho[base] > 2.0 * limit_ratio(0.01, 0.01, 0.9 * h), "the far disk sets rho");
        fields.push((reach, vec![]));
        for (obstacles, sinks) in &fields {
            assert!(CentreGrid::new(obstacles).is_some(), "{} disks: the grid is used", obstacles.len());
            assert_eq!(decay(obstacles, sinks), every_pair(obstacles, sinks), "{} disks", obstacles.len());
        }
    }

    #[test]
    fn decay_counts_sink_images_and_names_the_tightest_pair() {
        let pair = [
            Obstacle::new(Complex64::new(0.0, 0.0), 1.0),
            Obstacle::new(Complex64::new(2.1, 0.0), 1.0),
        ];
        let sink = Sink {
            at: Complex64::new(1.05, 0.0),
            strength: 1.0,
            capture: 0.0,
        };
        let (plain, _) = decay(&pair, &[]);
        let (with_sink, _) = decay(&pair, &[sink]);
        let limit = limit_ratio(1.0, 1.0, 2.1);
        assert!((plain[0] - limit).abs() < 1e-15 && (plain[1] - limit).abs() < 1e-15);
        // The sink's image in disk 1 is at 2.1 - 1 / 1.05; seen from disk 0's centre.
        let image = 2.1 - 1.0 / 1.05;
        assert!((with_sink[0] - 1.0 / image).abs() < 1e-14, "{with_sink:?}");
        assert!(with_sink[0] > limit && with_sink[1] > limit);
        let four = [
            Obstacle::new(Complex64::new(0.0, 0.0), 100.0),
            Obstacle::new(Complex64::new(200.1, 0.0), 100.0),
            Obstacle::new(Complex64::new(0.0, 300.0), 0.001),
            Obstacle::new(Complex64::new(0.0, 300.012), 0.001),
        ];
        assert_eq!(decay(&four, &[]).1, (0, 1));
    }

    /// The series left out on far circles change no coefficient by more
    /// than round-off: a 6 x 6 grid of touching-close disks (gaps of half
    /// a radius) and a line of spread ones, against the solve that uses
    /// every term everywhere.
    #[test]
    fn leaving_out_far_terms_changes_nothing_that_matters() {
        for (n, rows, spacing) in [(6, 6, 2.5), (12, 2, 6.0)] {
            let obstacles: Vec<Obstacle> = (0..n * rows)
                .map(|k| Obstacle::new(Complex64::new(spacing * (k % n) as f64, spacing * (k / n) as f64), 1.0))
                .collect();
            let free = FreeStream {
                uniform: Some(Uniform { speed: 2.0, angle: 0.3 }),
                sinks: vec![],
            };
            let p = Problem {
                obstacles: &obstacles,
                free: Some(&free),
                circ: (0..obstacles.len()).map(|k| 0.1 * k as f64).collect(),
                scale: 2.0,
                progress: None,
            };
            let terms: Vec<usize> = decay(&obstacles, &[]).0.iter().map(|&r| terms_for(r, 37.0)).collect();
            let (_, cut, _) = gauss_seidel(&p, &terms, TRUNCATION).unwrap();
            let (_, full, _) = gauss_seidel(&p, &terms, 0.0).unwrap();
            let worst = cut.iter().zip(&full).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
            assert!(
                worst <= 1e-14 * p.scale,
                "{n} x {rows}, spacing {spacing}: coefficients moved by {worst:e}"
            );
            // And the field is still exact.
            let field = Field::build(FieldSpec {
                free: free.clone(),
                obstacles: obstacles.clone(),
                method: Method::Exact,
                escape: None,
            })
            .unwrap();
            assert!(field.exact_report().unwrap().residual < TARGET);
        }
    }

    /// A jittered 12 x 12 lattice of unequal circles (past FAST_MIN):
    /// the tree's fields are used.
    fn lattice() -> Vec<Obstacle> {
        (0..144)
            .map(|k| {
                let (i, j) = ((k % 12) as f64, (k / 12) as f64);
                let jitter = Complex64::new((1.7 * i + 2.3 * j).sin(), (2.9 * i - 1.1 * j).cos());
                let mut o = Obstacle::new(
                    Complex64::new(7.0 * i, 7.0 * j) + 1.2 * jitter,
                    0.6 + 0.5 * ((i * j).sin() + 1.0) * 0.5,
                );
                o.circulation = 0.3 * (k as f64).cos();
                o
            })
            .collect()
    }

    fn lattice_field(escape: Option<crate::flow::Escape>) -> Field {
        Field::build(FieldSpec {
            free: FreeStream {
                uniform: Some(Uniform { speed: 1.5, angle: 0.4 }),
                sinks: vec![Sink {
                    at: Complex64::new(80.0, 40.5),
                    strength: 2.0,
                    capture: 0.0,
                }],
            },
            obstacles: lattice(),
            method: Method::Exact,
            escape,
        })
        .unwrap()
    }

    /// GMRES through the tree finds the coefficients that Gauss-Seidel
    /// with every term of every series does.
    #[test]
    fn the_tree_solve_finds_the_gauss_seidel_coefficients() {
        let obstacles = lattice();
        assert!(obstacles.len() >= crate::flow::FAST_MIN);
        let free = FreeStream {
            uniform: Some(Uniform { speed: 1.5, angle: 0.4 }),
            sinks: vec![],
        };
        let p = Problem {
            obstacles: &obstacles,
            free: Some(&free),
            circ: obstacles.iter().map(|o| o.circulation).collect(),
            scale: 1.5,
            progress: None,
        };
        let terms: Vec<usize> = decay(&obstacles, &[]).0.iter().map(|&r| terms_for(r, 37.0)).collect();
        let tree = Tree::new(&obstacles, false);
        let (offsets, fast, products) = reflections_by_tree(&p, &terms, &tree, None).unwrap();
        let (_, slow, _) = gauss_seidel(&p, &terms, 0.0).unwrap();
        assert!(products > 1 && products < MAX_PRODUCTS);
        for k in 0..obstacles.len() {
            for n in offsets[k]..offsets[k + 1] {
                let d = (fast[n] - slow[n]).norm();
                assert!(
                    d <= 1e-13 * p.scale,
                    "obstacle {k}, term {}: {} against {}",
                    n - offsets[k],
                    fast[n],
                    slow[n]
                );
            }
        }
    }

    /// The same field shrunk by 1e-20 at a speed of 1e-140 (coefficients
    /// near 1e-160, whose squares underflow): GMRES solves for `c / (S a)`,
    /// so it finds the same scaled coefficients.
    #[test]
    fn the_tree_solve_does_not_depend_on_the_units() {
        let solve = |length: f64, speed: f64| {
            let obstacles: Vec<Obstacle> = lattice()
                .into_iter()
                .map(|mut o| {
                    o.center *= length;
                    o.radius *= length;
                    o.circulation *= speed * length;
                    o
                })
                .collect();
            let free = FreeStream {
                uniform: Some(Uniform { speed, angle: 0.4 }),
                sinks: vec![],
            };
            let p = Problem {
                obstacles: &obstacles,
                free: Some(&free),
                circ: obstacles.iter().map(|o| o.circulation).collect(),
                scale: speed,
                progress: None,
            };
            let terms: Vec<usize> = decay(&obstacles, &[]).0.iter().map(|&r| terms_for(r, 37.0)).collect();
            let (offsets, c, _) = reflections_by_tree(&p, &terms, &Tree::new(&obstacles, false), None).unwrap();
            (offsets, c.iter().map(|v| v / (speed * length)).collect::<Vec<_>>())
        };
        let (offsets, unit) = solve(1.0, 1.0);
        let (same, small) = solve(1e-20, 1e-140);
        assert_eq!(offsets, same);
        let worst = unit.iter().zip(&small).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
        assert!(worst < 1e-12, "scaled coefficients differ by {worst:e}");
    }

    /// A failed solve names its cause, quickly: 144 circles of radius
    /// about 1e-80 at speed 1 (the squares of their lengths leave f64)
    /// give up as soon as doubling the terms does not halve the residual,
    /// blaming the size; a tiny body beside a field whose circulation is
    /// the cause is not blamed for it.
    #[test]
    fn a_failed_solve_names_its_cause() {
        let build = |obstacles: Vec<Obstacle>| {
            Field::build(FieldSpec {
                free: FreeStream {
                    uniform: Some(Uniform { speed: 1.0, angle: 0.0 }),
                    sinks: vec![],
                },
                obstacles,
                method: Method::Exact,
                escape: None,
            })
        };
        let tiny: Vec<Obstacle> = lattice()
            .into_iter()
            .map(|o| Obstacle::new(o.center * 1e-80, o.radius * 1e-80))
            .collect();
        match build(tiny) {
            Err(FlowError::ExactRoundOff {
                culprit: ExactCulprit::Size(_),
                ..
            }) => {}
            other => panic!("{other:?}"),
        }
        let mut spun: Vec<Obstacle> = lattice().into_iter().take(63).collect();
        for o in &mut spun {
            o.circulation = 0.0;
        }
        spun[6].circulation = 3e5;
        spun.push(Obstacle::new(Complex64::new(0.0, 0.0), 1e-75));
        match build(spun) {
            Err(FlowError::ExactRoundOff {
                culprit: ExactCulprit::Circulation(6),
                ..
            }) => {}
            other => panic!("{other:?}"),
        }
    }

    /// The field of 144 circles through the tree: every circle a
    /// streamline (sampled between the collocation points, with the
    /// escape vortex turning), the direct sum's velocity and curvature,
    /// the free stream far away, and the same bits on any thread count.
    #[test]
    fn a_field_through_the_tree_is_exact_and_is_the_direct_sum() {
        let escape = Some(crate::flow::Escape { gain: 1.5, omega: 1.0 });
        let field = lattice_field(escape);
        assert!(field.fast.is_some());
        assert!(field.exact_report().unwrap().residual < TARGET);
        let mut slow = field.clone();
        slow.fast = None;
        for t in [0.0, 0.7, 2.0] {
            let mut worst: f64 = 0.0;
            for o in field.obstacles() {
                for j in 0..97 {
                    let n = Complex64::from_polar(1.0, TAU * (j as f64 + 0.37) / 97.0);
                    worst = worst.max((n * field.dw(o.center + o.radius * n, t)).re.abs());
                }
            }
            assert!(worst < 1e-9 * 1.5, "t = {t}: normal velocity {worst:e}");
            let mut far: f64 = 0.0;
            let mut curve: f64 = 0.0;
            for k in 0..400 {
                let z = Complex64::new(-20.0 + 0.31 * k as f64, -15.0 + 0.23 * (k as f64 * 1.7).rem_euclid(500.0));
                if !field.in_domain(z) {
                    continue;
                }
                far = far.max((field.dw(z, t) - slow.dw(z, t)).norm());
                curve = curve.max((field.d2w(z, t).unwrap() - slow.d2w(z, t).unwrap()).norm());
            }
            assert!(far < 1e-12 * 1.5, "t = {t}: velocity differs by {far:e}");
            assert!(curve < 1e-11 * 1.5, "t = {t}: w'' differs by {curve:e}");
        }
        // Far away, the free stream (the sink's and the obstacles' terms fall off).
        let z = Complex64::new(3e7, -4e7);
        let free = field.free_stream().dw(z);
        assert!((field.dw(z, 0.0) - free).norm() < 1e-6, "{} against {free}", field.dw(z, 0.0));
        // One thread and three: the same bits.
        let build = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| lattice_field(escape))
        };
        let (a, b) = (build(1), build(3));
        for k in 0..200 {
            let z = Complex64::new(0.37 * k as f64, 0.41 * k as f64 - 3.0);
            let (x, y) = (a.dw(z, 0.3), b.dw(z, 0.3));
            assert!(
                x.re.to_bits() == y.re.to_bits() && x.im.to_bits() == y.im.to_bits(),
                "at {z}: {x} and {y}"
            );
        }
    }
}
