//! Evenly spaced streamlines, traced by integrating the velocity (after
//! Jobard and Lefer, "Creating evenly-spaced streamlines of arbitrary
//! density", 1997). Tracing, not contouring, so the branch cuts of `psi`
//! (sinks, vortices) never show.

use std::sync::atomic::{AtomicBool, Ordering};
use swarmflow::Complex64;
use swarmflow::flow::Field;
use swarmflow::geometry::Region;

/// One traced streamline, in flow order.
#[derive(Debug, Clone)]
pub struct Streamline {
    /// The points.
    pub points: Vec<Complex64>,
}

struct Occupancy {
    cell: f64,
    nx: usize,
    ny: usize,
    min: Complex64,
    owner: Vec<u32>,
}

impl Occupancy {
    fn index(&self, z: Complex64) -> Option<(usize, usize)> {
        let i = ((z.re - self.min.re) / self.cell).floor();
        let j = ((z.im - self.min.im) / self.cell).floor();
        (i >= 0.0 && j >= 0.0 && (i as usize) < self.nx && (j as usize) < self.ny).then_some((i as usize, j as usize))
    }
    fn taken_by_other(&self, z: Complex64, me: u32) -> bool {
        self.taken_within(z, me, 1)
    }
    /// Whether a cell within `reach` cells of `z`'s is another line's.
    fn taken_within(&self, z: Complex64, me: u32, reach: i64) -> bool {
        let Some((i, j)) = self.index(z) else { return false };
        for di in -reach..=reach {
            for dj in -reach..=reach {
                let (a, b) = (i as i64 + di, j as i64 + dj);
                if a < 0 || b < 0 || a as usize >= self.nx || b as usize >= self.ny {
                    continue;
                }
                let o = self.owner[b as usize * self.nx + a as usize];
                if o != 0 && o != me {
                    return true;
                }
            }
        }
        false
    }
    fn mark(&mut self, z: Complex64, me: u32) {
        if let Some((i, j)) = self.index(z) {
            let slot = &mut self.owner[j * self.nx + i];
            if *slot == 0 {
                *slot = me;
            }
        }
    }
}

/// Traces evenly spaced streamlines of `field` at time `t` over `region`,
/// about `density` lines across the region's larger side.
pub fn trace_streamlines(field: &Field, t: f64, region: Region, density: usize) -> Vec<Streamline> {
    trace_streamlines_until(field, t, region, density, &AtomicBool::new(false)).unwrap_or_default()
}

/// [`trace_streamlines`], given up (`None`) once `stop` is set: it is
/// looked at before each line (for a caller that must end within about a
/// second of Ctrl-C). Otherwise the same lines, bit for bit.
pub fn trace_streamlines_until(field: &Field, t: f64, region: Region, density: usize, stop: &AtomicBool) -> Option<Vec<Streamline>> {
    let side = region.width().max(region.height());
    let sep = side / density.max(4) as f64;
    let cell = sep / 3.0;
    let nx = (region.width() / cell).ceil() as usize + 1;
    let ny = (region.height() / cell).ceil() as usize + 1;
    let mut occ = Occupancy {
        cell,
        nx,
        ny,
        min: region.min,
        owner: vec![0; nx * ny],
    };
    let h = sep * 0.12;
    let mut lines = Vec::new();
    let mut seeds: Vec<Complex64> = Vec::new();
    // Upstream edge first, so the main lines are regular.
    if let Some(u) = field.free_stream().uniform {
        let d = u.direction();
        let n = Complex64::new(-d.im, d.re);
        let center = region.min + (region.max - region.min) * 0.5;
        let reach = region.diagonal() * 0.5;
        let count = (2.0 * reach / sep) as i64;
        for k in -count..=count {
            let z = center - d * reach + n * (k as f64 * sep);
            // Walk the seed into the region along the flow.
            let mut z2 = z;
            let mut tries = 0;
            while !region.contains(z2) && tries < 400 {
                z2 += d * (sep * 0.5);
                tries += 1;
            }
            if region.contains(z2) {
                seeds.push(z2);
            }
        }
    }
    // Around every obstacle and sink, then a grid.
    for o in field.obstacles() {
        for j in 0..24 {
            seeds.push(o.center + Complex64::from_polar(o.radius * 1.02, std::f64::consts::TAU * j as f64 / 24.0));
        }
    }
    for s in &field.free_stream().sinks {
        for j in 0..16 {
            seeds.push(s.at + Complex64::from_polar(sep * 1.5, std::f64::consts::TAU * j as f64 / 16.0));
        }
    }
    let g = (side / sep) as usize;
    for i in 0..=g {
        for j in 0..=g {
            seeds.push(Complex64::new(
                region.min.re + region.width() * (i as f64 + 0.5) / (g + 1) as f64,
                region.min.im + region.height() * (j as f64 + 0.5) / (g + 1) as f64,
            ));
        }
    }
    // Jobard and Lefer's seeding: each new line offers seeds one
    // separation away on both sides along its length, tried first (in the
    // order found) so that the lines fill the region side by side; the
    // fixed seeds above start a new front where none reaches. A seed must
    // be clear of other lines by about a separation (two cells each way);
    // a line stops when it comes within about half of one (one cell).
    let mut id = 1u32;
    let mut offered: std::collections::VecDeque<Complex64> = std::collections::VecDeque::new();
    let mut fixed = seeds.into_iter();
    while let Some(seed) = offered.pop_front().or_else(|| fixed.next()) {
        if stop.load(Ordering::Relaxed) {
            return None;
        }
        if !region.contains(seed) || !field.in_domain(seed) || occ.taken_within(seed, u32::MAX, 2) {
            continue;
        }
        // The two halves see the same occupancy (a line is marked only
        // once whole), so they are traced at once, on two cores: the same
        // lines as one after the other.
        let (back, fwd) = rayon::join(
            || trace(field, t, region, seed, -h, &occ, id),
            || trace(field, t, region, seed, h, &occ, id),
        );
        let mut points: Vec<Complex64> = back.into_iter().rev().collect();
        points.push(seed);
        points.extend(fwd);
        // Stubs (shorter than about three separations) are left out.
        if points.len() < 25 {
            continue;
        }
        for &p in &points {
            occ.mark(p, id);
        }
        let every = ((sep / h).round() as usize).max(1);
        for w in points.windows(2).step_by(every) {
            let d = w[1] - w[0];
            let len = d.norm();
            if len > 0.0 {
                let n = Complex64::new(-d.im, d.re) / len * sep;
                offered.push_back(w[0] + n);
                offered.push_back(w[0] - n);
            }
        }
        lines.push(Streamline { points });
        id += 1;
    }
    Some(lines)
}

fn direction(field: &Field, z: Complex64, t: f64) -> Option<Complex64> {
    let v = field.velocity(z, t);
    let s = v.norm();
    (s.is_finite() && s > 1e-9).then(|| v / s)
}

fn trace(field: &Field, t: f64, region: Region, start: Complex64, h: f64, occ: &Occupancy, me: u32) -> Vec<Complex64> {
    let mut out = Vec::new();
    let mut z = start;
    let margin = region.diagonal() * 0.02;
    let grown = Region::new(
        region.min - Complex64::new(margin, margin),
        region.max + Complex64::new(margin, margin),
    );
    for _ in 0..20_000 {
        let Some(k1) = direction(field, z, t) else { break };
        let Some(k2) = direction(field, z + k1 * (h * 0.5), t) else { break };
        let Some(k3) = direction(field, z + k2 * (h * 0.5), t) else { break };
        let Some(k4) = direction(field, z + k3 * h, t) else { break };
        let next = z + (k1 + 2.0 * k2 + 2.0 * k3 + k4) * (h / 6.0);
        // A step below the resolution of f64 there: the line cannot go on.
        if next == z || !grown.contains(next) || !field.in_domain(next) {
            break;
        }
        if field.free_stream().sinks.iter().any(|s| (next - s.at).norm() < h.abs() * 2.0) {
            out.push(next);
            break;
        }
        // Stop at a stagnation point (the direction flips) or on another line.
        if (k1 * (k4.conj())).re < 0.0 {
            break;
        }
        if occ.taken_by_other(next, me) && out.len() > 2 {
            break;
        }
        // Closed loops (vortices): stop when back at the start.
        if out.len() > 20 && (next - start).norm() < h.abs() * 0.9 {
            out.push(start);
            break;
        }
        out.push(next);
        z = next;
    }
    out
}
