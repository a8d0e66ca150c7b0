//! Stagnation points: the zeros of `w'(z)` in the flow domain (paper
//! section 4, eq. 8).
//!
//! One obstacle in a uniform flow has the closed form of the paper's eq. 9,
//! generalised to any flow angle: with `zeta = z - b`,
//! `U e^{-i alpha} zeta^2 + i C zeta - U e^{i alpha} a^2 = 0`
//! ([`single_cylinder`]). Everything else goes through [`find`]: Newton's
//! method from seeds on a grid over the region, on rings around every
//! obstacle, and at every local minimum of `|w'|` along every boundary
//! (so that no zero on a boundary is missed), then deduplicated.

use super::{Field, Method};
use crate::geometry::Region;
use num_complex::Complex64;
use std::f64::consts::TAU;

/// A stagnation point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StagnationPoint {
    /// Where.
    pub z: Complex64,
    /// The obstacle whose flow cylinder it lies on, if any.
    pub on_boundary: Option<usize>,
}

/// Relative tolerance for "on the boundary" (`| |z - b| - a | <= tol * a`).
pub const BOUNDARY_TOLERANCE: f64 = 1e-8;

/// The roots of paper eq. 9 (any flow angle) for one cylinder of radius `a`
/// centred at `b` in a uniform flow of speed `u` at angle `alpha` with
/// circulation `c`, that lie in the flow domain `|z - b| >= a`. A double
/// root (`c = 2 a u`) is returned once.
pub fn single_cylinder(u: f64, alpha: f64, b: Complex64, a: f64, c: f64) -> Vec<StagnationPoint> {
    let p = Complex64::from_polar(u, -alpha);
    let q = Complex64::new(0.0, c);
    let r = -Complex64::from_polar(u, alpha) * a * a;
    let disc = (q * q - 4.0 * p * r).sqrt();
    let roots = [(-q + disc) / (2.0 * p), (-q - disc) / (2.0 * p)];
    let mut out: Vec<StagnationPoint> = Vec::new();
    for zeta in roots {
        let m = zeta.norm();
        if m < a * (1.0 - BOUNDARY_TOLERANCE) {
            continue;
        }
        let on = (m - a).abs() <= BOUNDARY_TOLERANCE * a;
        let z = b + zeta;
        if out.iter().any(|s| (s.z - z).norm() <= 1e-12 * (a + z.norm())) {
            continue;
        }
        out.push(StagnationPoint {
            z,
            on_boundary: on.then_some(0),
        });
    }
    out
}

/// Every stagnation point of `field` at time `t` in the flow domain and in
/// `region`, sorted by `x` then `y`.
///
/// Where obstacles move (MODEL.md section 10), the field frozen at `t`
/// is searched, and on each moving body's circle the points where the
/// flow moves with the body (`conj(w') = V_k`, where an agent rides along)
/// are added, `on_boundary` set. None where the field cannot be built at
/// `t` (obstacles that overlap then).
pub fn find(field: &Field, t: f64, region: Region) -> Vec<StagnationPoint> {
    if field.is_moving() {
        return match field.frozen_at(t) {
            Ok(f) => find(&f, t, region),
            Err(_) => Vec::new(),
        };
    }
    let obstacles = field.obstacles();
    let free = field.free_stream();
    // Closed form where it applies.
    if obstacles.len() == 1
        && free.sinks.is_empty()
        && !matches!(field.method(), Method::Thresholded { .. })
        && obstacles[0].velocity == Complex64::new(0.0, 0.0)
        && let Some(u) = free.uniform
    {
        let o = &obstacles[0];
        let mut pts = single_cylinder(u.speed, u.angle, o.center, o.radius, field.circulation(0, t));
        pts.retain(|p| region.contains(p.z));
        sort(&mut pts);
        return pts;
    }
    find_numerical(field, t, region)
}

/// The numerical search of [`find`], without the closed-form shortcut.
pub fn find_numerical(field: &Field, t: f64, region: Region) -> Vec<StagnationPoint> {
    let obstacles = field.obstacles();
    let free = field.free_stream();
    let scale = field
        .speed_scale()
        .or_else(|| Some(free.dw(region.min + (region.max - region.min) * 0.5).norm()))
        .filter(|s| *s > 0.0 && s.is_finite())
        .unwrap_or(1.0);
    let length = region.diagonal().max(f64::MIN_POSITIVE);
    let mut seeds = Vec::new();
    let n = 40;
    for i in 0..=n {
        for j in 0..=n {
            let z = Complex64::new(
                region.min.re + region.width() * i as f64 / n as f64,
                region.min.im + region.height() * j as f64 / n as f64,
            );
            if field.in_domain(z) {
                seeds.push(z);
            }
        }
    }
    for o in obstacles {
        for &f in &[1.0 + 1e-6, 1.05, 1.3, 2.0] {
            for j in 0..48 {
                seeds.push(o.center + Complex64::from_polar(o.radius * f, TAU * j as f64 / 48.0));
            }
        }
        // Local minima of |w'| along the boundary.
        let m = 1440;
        let at = |j: usize| {
            let z = o.center + Complex64::from_polar(o.radius, TAU * j as f64 / m as f64);
            (z, field.dw(z, t).norm())
        };
        let vals: Vec<(Complex64, f64)> = (0..m).map(at).collect();
        for j in 0..m {
            let (z, v) = vals[j];
            let prev = vals[(j + m - 1) % m].1;
            let next = vals[(j + 1) % m].1;
            if v <= prev && v <= next {
                seeds.push(z);
            }
        }
    }
    for s in &free.sinks {
        for j in 0..16 {
            seeds.push(s.at + Complex64::from_polar(length * 0.01, TAU * j as f64 / 16.0));
        }
    }
    let max_step = length / 8.0;
    let mut found: Vec<StagnationPoint> = Vec::new();
    for seed in seeds {
        let Some(z) = newton(field, seed, t, max_step) else { continue };
        if !region.contains(z) || !is_zero(field, z, t, scale, length) {
            continue;
        }
        let mut on_boundary = None;
        let mut inside = false;
        for (k, o) in obstacles.iter().enumerate() {
            let d = (z - o.center).norm();
            if d < o.radius * (1.0 - BOUNDARY_TOLERANCE) {
                inside = true;
            } else if (d - o.radius).abs() <= BOUNDARY_TOLERANCE * o.radius {
                on_boundary = Some(k);
            }
        }
        if inside {
            continue;
        }
        // One point found twice: closer than 1e-6 of the smallest length
        // around it (the region, the distance to the nearest centre), so
        // that the points on a small body, of two close ones, or the two
        // of a nearly double point stay apart, while Newton's spread
        // around a double root (about sqrt(eps) of that length) is one
        // point. Of two copies, the one on a boundary is kept.
        let feature = local_length(field, z, length);
        if let Some(p) = found.iter_mut().find(|p| (p.z - z).norm() <= 1e-6 * feature) {
            if p.on_boundary.is_none() && on_boundary.is_some() {
                *p = StagnationPoint { z, on_boundary };
            }
            continue;
        }
        found.push(StagnationPoint { z, on_boundary });
    }
    for (k, o) in obstacles.iter().enumerate() {
        if o.velocity == Complex64::new(0.0, 0.0) {
            continue;
        }
        for z in riding_points(field, k, t) {
            if !region.contains(z)
                || obstacles
                    .iter()
                    .any(|p| (z - p.center).norm() < p.radius * (1.0 - BOUNDARY_TOLERANCE))
            {
                continue;
            }
            let feature = local_length(field, z, length);
            if found.iter().any(|p| p.on_boundary == Some(k) && (p.z - z).norm() <= 1e-6 * feature) {
                continue;
            }
            found.push(StagnationPoint { z, on_boundary: Some(k) });
        }
    }
    sort(&mut found);
    found
}

/// The points of moving body `k`'s circle where the flow moves with the
/// body: the zeros in `theta` of the tangential relative velocity
/// `Re((w' - conj(V)) i e^{i theta})` (the normal one is zero on the
/// circle by the boundary condition), bracketed on 1440 samples and
/// refined by bisection to round-off.
fn riding_points(field: &Field, k: usize, t: f64) -> Vec<Complex64> {
    let o = &field.obstacles()[k];
    let v = o.velocity.conj();
    let point = |theta: f64| o.center + Complex64::from_polar(o.radius, theta);
    let h = |theta: f64| ((field.dw(point(theta), t) - v) * Complex64::from_polar(1.0, theta) * Complex64::new(0.0, 1.0)).re;
    let m = 1440;
    let vals: Vec<f64> = (0..=m).map(|j| h(TAU * j as f64 / m as f64)).collect();
    let mut out = Vec::new();
    for j in 0..m {
        let (mut lo, mut hi) = (TAU * j as f64 / m as f64, TAU * (j + 1) as f64 / m as f64);
        let (mut flo, fhi) = (vals[j], vals[j + 1]);
        if flo == 0.0 {
            out.push(point(lo));
            continue;
        }
        if !(flo * fhi < 0.0) {
            continue;
        }
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            let fm = h(mid);
            if fm == 0.0 {
                lo = mid;
                hi = mid;
                break;
            }
            if (fm < 0.0) == (flo < 0.0) {
                lo = mid;
                flo = fm;
            } else {
                hi = mid;
            }
        }
        out.push(point(0.5 * (lo + hi)));
    }
    out
}

/// Whether `w'` vanishes at `z`: below `1e-9` of the flow's speed scale,
/// and below `1e-6` of the speed scale around `z` itself (the free stream's
/// speed there, plus `|w''|` times the local length). The second test
/// refuses the points far from everything where every speed is tiny (a
/// sink's `C / |z|` at `|z| = 1e30`) but none is zero.
fn is_zero(field: &Field, z: Complex64, t: f64, scale: f64, cap: f64) -> bool {
    let g = field.dw(z, t).norm();
    let curvature = field.d2w(z, t).map_or(0.0, |h| h.norm());
    let local = field.free_stream().dw(z).norm() + curvature * local_length(field, z, cap);
    g <= 1e-9 * scale && g <= 1e-6 * local
}

fn sort(pts: &mut [StagnationPoint]) {
    pts.sort_by(|a, b| a.z.re.total_cmp(&b.z.re).then(a.z.im.total_cmp(&b.z.im)));
}

fn newton(field: &Field, mut z: Complex64, t: f64, max_step: f64) -> Option<Complex64> {
    for _ in 0..100 {
        let g = field.dw(z, t);
        if !(g.re.is_finite() && g.im.is_finite()) {
            return None;
        }
        if g.norm() == 0.0 {
            return Some(z);
        }
        let mut dz = match field.d2w(z, t) {
            Some(h) => g / h,
            None => fd_step(field, z, t, g)?,
        };
        if !(dz.re.is_finite() && dz.im.is_finite()) {
            return None;
        }
        let len = dz.norm();
        if len > max_step {
            dz *= max_step / len;
        }
        z -= dz;
        if len <= 4.0 * f64::EPSILON * (1.0 + z.norm()) {
            return Some(z);
        }
    }
    // Double roots converge linearly; accept if the residual is tiny.
    Some(z)
}

/// The smallest length of the flow around `z`: its distance to the
/// nearest obstacle centre or sink, and at most `cap`.
fn local_length(field: &Field, z: Complex64, cap: f64) -> f64 {
    field
        .obstacles()
        .iter()
        .map(|o| (z - o.center).norm())
        .chain(field.free_stream().sinks.iter().map(|s| (z - s.at).norm()))
        .fold(cap, f64::min)
}

/// A Newton step for the non-analytic (thresholded) velocity, with a
/// central-difference Jacobian of `(Re w', Im w')`.
fn fd_step(field: &Field, z: Complex64, t: f64, g: Complex64) -> Option<Complex64> {
    // A step small against the flow's features there, so that a small
    // body's Jacobian is resolved too.
    let h = 1e-6 * local_length(field, z, 1.0 + z.norm());
    if !(h > 0.0) {
        return None;
    }
    let gx = (field.dw(z + h, t) - field.dw(z - h, t)) / (2.0 * h);
    let gy = (field.dw(z + Complex64::new(0.0, h), t) - field.dw(z - Complex64::new(0.0, h), t)) / (2.0 * h);
    let det = gx.re * gy.im - gy.re * gx.im;
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let dx = (g.re * gy.im - gy.re * g.im) / det;
    let dy = (gx.re * g.im - g.re * gx.im) / det;
    Some(Complex64::new(dx, dy))
}
