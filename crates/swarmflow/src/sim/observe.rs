//! What each robot observes, for learning (the PettingZoo and vector
//! environments): the flow where it is, the direction to its goal, the
//! `k` nearest neighbours it follows (in sensor range, in view, in sight,
//! as the swarm's laws say, and as it senses them: delayed, some missing,
//! displaced by noise, MODEL.md section 12) and the `m` nearest
//! obstacles, with masks, and its own heading for robots that have one.
//! Built through the neighbour grid and the obstacles' index, not by all
//! pairs.
//!
//! Layout of one robot's observation (`f32`): `flow (2)`, `goal (2)`,
//! `neighbours (2k)` (offsets to where they are sensed, nearest first),
//! `neighbour mask (k)`, `obstacles (3m)` (offset of each centre and its
//! flow radius, the nearest circle first), `obstacle mask (m)`, then
//! `cos theta, sin theta (2)` where the model has a heading.

use super::simulation::Simulation;
use super::state::CHUNK;
use crate::error::SimError;
use crate::flow::{FlowField, Obstacle};
use crate::swarm::{Connectivity, View, line_of_sight, neighbors};
use num_complex::Complex64;
use rayon::prelude::*;

/// A value an observation is written in: `f32` (for learning) or `f64`.
pub trait ObservationValue: Copy + Send + Sync {
    /// `v` as this type.
    fn of(v: f64) -> Self;
}

impl ObservationValue for f32 {
    #[inline]
    fn of(v: f64) -> Self {
        v as f32
    }
}

impl ObservationValue for f64 {
    #[inline]
    fn of(v: f64) -> Self {
        v
    }
}

/// The shape of the observations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ObservationShape {
    /// Neighbour slots.
    pub neighbors: usize,
    /// Obstacle slots.
    pub obstacles: usize,
    /// Whether the robot's own heading is appended.
    pub heading: bool,
}

impl ObservationShape {
    /// Values per robot.
    pub fn len(&self) -> usize {
        4 + 3 * self.neighbors + 4 * self.obstacles + if self.heading { 2 } else { 0 }
    }

    /// Whether a robot observes nothing (never: the flow and the goal).
    pub fn is_empty(&self) -> bool {
        false
    }
}

impl<F: FlowField + ?Sized> Simulation<F> {
    /// The shape of the observations with `k` neighbour and `m` obstacle
    /// slots for this simulation's robots.
    pub fn observation_shape(&self, k: usize, m: usize) -> ObservationShape {
        ObservationShape {
            neighbors: k,
            obstacles: m,
            heading: self.dynamics.channels().heading || self.dynamics.channels().velocity,
        }
    }

    /// Every robot's observation at the current state into `out` (robot
    /// after robot, [`ObservationShape::len`] values each), in parallel.
    /// `towards`: the goal's direction where the world has no sink (the
    /// uniform flow's).
    pub fn observe_into<T: ObservationValue>(&mut self, k: usize, m: usize, towards: Complex64, out: &mut [T]) -> Result<(), SimError> {
        let shape = self.observation_shape(k, m);
        let n = self.len();
        let width = shape.len();
        if out.len() != n * width {
            return Err(SimError::InvalidConfig(format!(
                "observations: {} values for {n} robots of {width}",
                out.len()
            )));
        }
        let t = self.time();
        let step = self.step;
        let slot = self.scene.place(&self.world, t, None).map_err(|p| match p {
            super::scene::Placing::Failed(e) => e,
            super::scene::Placing::GivenUp(_) => SimError::Finished { step },
        })?;
        // Where each robot's command is computed, and where it senses
        // the others.
        let moved = self.dynamics.reference(&self.state, &mut self.stages.rx, &mut self.stages.ry);
        let (rx, ry): (&[f64], &[f64]) = if moved {
            (&self.stages.rx, &self.stages.ry)
        } else {
            (&self.state.x, &self.state.y)
        };
        let (sx, sy) = match self.sensing.as_ref().and_then(|s| s.ring.as_ref()) {
            Some(ring) => ring.seen(step),
            None => (rx, ry),
        };
        let laws = self.world.swarm;
        let noise = self.sensing.as_ref().map_or(0.0, |s| s.spec.position_noise);
        let threshold = self.sensing.as_ref().map_or(0, |s| super::sense::dropout_threshold(s.spec.dropout));
        let range = laws.map_or(0.0, |l| l.sensor_range);
        // A small world's robots look at every other one directly (a grid
        // of one cell or a few would only cost its building).
        let direct = n <= 64;
        if laws.is_some() && !direct {
            self.work.grid.build(sx, sy, range + super::sense::NOISE_REACH * noise);
            if self.any_retired {
                self.work.grid.hide(&self.retired);
            }
        }
        let mut headings = Vec::new();
        let has_heading = shape.heading && self.dynamics.headings(&self.state, &mut headings);
        let at = self.scene.at(&self.world, slot);
        let grid = &self.work.grid;
        let world = &self.world;
        let sensing = self.sensing.as_ref();
        let (frozen, retired, any_retired) = (&self.frozen, &self.retired, self.any_retired);
        let state = &self.state;
        let flow_at = |z: Complex64| match at.flow {
            Some(f) => f.velocity(z, t),
            None => world.flow.velocity(z, t),
        };
        let goal_of = |z: Complex64| -> Complex64 {
            match world
                .sinks
                .iter()
                .map(|s| (s.at - z, super::robot::norm(s.at - z)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
            {
                Some((d, r)) if r > 0.0 => d / r,
                Some(_) => Complex64::new(0.0, 0.0),
                None => towards,
            }
        };
        out.par_chunks_mut(CHUNK * width).enumerate().for_each(|(c, rows)| {
            let mut found: Vec<Candidate> = Vec::new();
            let mut top: Vec<Candidate> = Vec::new();
            let mut nearest: Vec<Candidate> = Vec::new();
            let mut closest: Vec<Candidate> = Vec::new();
            let mut hiders: Vec<(&Obstacle, f64)> = Vec::new();
            let mut dists: Vec<f64> = Vec::new();
            for (r, row) in rows.chunks_mut(width).enumerate() {
                let i = c * CHUNK + r;
                let body = Complex64::new(state.x[i], state.y[i]);
                let p = Complex64::new(rx[i], ry[i]);
                let gone = any_retired && retired[i];
                let still = gone || frozen[i];
                let v = if still { Complex64::new(0.0, 0.0) } else { flow_at(body) };
                let goal = goal_of(body);
                row[0] = T::of(v.re);
                row[1] = T::of(v.im);
                row[2] = T::of(goal.re);
                row[3] = T::of(goal.im);
                let mut o = 4;
                // Each obstacle's distance from where the robot senses (its
                // body too, where that is the same point), for the hiders
                // and the nearest obstacles.
                let hiding = laws.is_some_and(|l| l.connectivity != Connectivity::All) && !gone && k > 0;
                dists.clear();
                if hiding || (m > 0 && !moved) {
                    dists.extend(at.obstacles.iter().map(|ob| super::robot::norm(ob.center - p)));
                }
                // The neighbours it follows, as it senses them.
                found.clear();
                top.clear();
                if let (Some(l), false, true) = (laws, gone, k > 0) {
                    let heading = match l.view {
                        View::Front if still => None,
                        View::Front => neighbors::heading(if moved { flow_at(p) } else { v }),
                        View::All => None,
                    };
                    let observer = sensing
                        .filter(|s| s.spec.dropout > 0.0 || noise > 0.0)
                        .map(|s| s.rng.observer(i, step));
                    hiders.clear();
                    if l.connectivity != Connectivity::All {
                        hiders.extend(
                            at.obstacles
                                .iter()
                                .zip(&dists)
                                .filter(|&(ob, &dist)| dist < ob.radius + range)
                                .map(|(ob, &dist)| (ob, dist)),
                        );
                    }
                    // Each candidate as this robot senses it, and whether
                    // it is one it follows (in range, in front); written
                    // whether or not, so that no branch depends on it.
                    let (hx, hy, any_way) = heading.map_or((0.0, 0.0, true), |h| (h.re, h.im, false));
                    let sense = |j: u32, qx: f64, qy: f64| -> (bool, Candidate) {
                        let mut q = Complex64::new(qx, qy);
                        let mut here = true;
                        if let Some(o) = &observer {
                            here = !(threshold > 0 && o.missing(j, threshold));
                            if noise > 0.0 {
                                q += noise * o.noise(j);
                            }
                        }
                        let d = q - p;
                        let d2 = d.re * d.re + d.im * d.im;
                        let keep =
                            (j as usize != i) & qx.is_finite() & here & !(d2 > range * range) & (any_way | (d.re * hx + d.im * hy > 0.0));
                        (keep, (d2, j, d))
                    };
                    let mut m = 0;
                    if direct {
                        found.resize(n, (0.0, 0, Complex64::new(0.0, 0.0)));
                        for j in 0..n {
                            let (keep, c) = sense(j as u32, sx[j], sy[j]);
                            found[m] = c;
                            m += usize::from(keep & !(any_retired && retired[j]));
                        }
                    } else {
                        let rows = grid.rows(p.re, p.im);
                        found.resize(rows.iter().map(|r| r.len()).sum(), (0.0, 0, Complex64::new(0.0, 0.0)));
                        for s in rows.into_iter().flatten() {
                            let (j, qx, qy) = grid.slot(s);
                            let (keep, c) = sense(j, qx, qy);
                            found[m] = c;
                            m += usize::from(keep);
                        }
                    }
                    found.truncate(m);
                    let kept = nearest_in_sight(&mut found, &mut top, k, &hiders, p);
                    top.truncate(kept);
                }
                for s in 0..k {
                    let (dx, dy, on) = top.get(s).map_or((0.0, 0.0, 0.0), |f| (f.2.re, f.2.im, 1.0));
                    row[o + 2 * s] = T::of(dx);
                    row[o + 2 * s + 1] = T::of(dy);
                    row[o + 2 * k + s] = T::of(on);
                }
                o += 3 * k;
                // The nearest obstacles, by clearance to their circles.
                nearest.clear();
                if m > 0 {
                    nearest.extend(at.obstacles.iter().enumerate().map(|(j, ob)| {
                        let dist = if moved { super::robot::norm(ob.center - body) } else { dists[j] };
                        (dist - ob.radius, j as u32, Complex64::new(0.0, 0.0))
                    }));
                }
                smallest(&nearest, m, &mut closest);
                for s in 0..m {
                    let (d, a, on) = closest.get(s).map_or((Complex64::new(0.0, 0.0), 0.0, 0.0), |&(_, j, _)| {
                        let ob = &at.obstacles[j as usize];
                        (ob.center - body, ob.radius, 1.0)
                    });
                    row[o + 3 * s] = T::of(d.re);
                    row[o + 3 * s + 1] = T::of(d.im);
                    row[o + 3 * s + 2] = T::of(a);
                    row[o + 3 * m + s] = T::of(on);
                }
                o += 4 * m;
                if shape.heading {
                    let h = if has_heading { headings[i] } else { 0.0 };
                    row[o] = T::of(h.cos());
                    row[o + 1] = T::of(h.sin());
                }
            }
        });
        Ok(())
    }
}

/// A neighbour found: its squared distance as sensed, its index and its
/// offset; or an obstacle: its clearance and index.
type Candidate = (f64, u32, Complex64);

/// The order of candidates: nearer first, and of those as near the lower
/// index.
#[inline(always)]
fn order(a: &Candidate, b: &Candidate) -> std::cmp::Ordering {
    a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))
}

/// Whether `a` comes before `b` in [`order`].
#[inline(always)]
fn before(a: &Candidate, b: &Candidate) -> bool {
    order(a, b) == std::cmp::Ordering::Less
}

/// The `few` first of `all` in the order of [`before`] into `top`, in that
/// order: one insertion into a short sorted list per candidate that beats
/// its last (the few are a handful, the candidates a few tens: no sort of
/// them all).
#[inline]
fn smallest(all: &[Candidate], few: usize, top: &mut Vec<Candidate>) {
    top.clear();
    if few == 0 {
        return;
    }
    for c in all {
        // The slot freed: a new last one, or the last one's, dropped.
        if top.len() < few {
            top.push(*c);
        } else if !before(c, &top[few - 1]) {
            continue;
        }
        let mut at = top.len() - 1;
        while at > 0 && before(c, &top[at - 1]) {
            top[at] = top[at - 1];
            at -= 1;
        }
        top[at] = *c;
    }
}

/// The `k` nearest of `found` (in the order of [`before`]) that no
/// obstacle of `hiders` hides from `p`, into `top[..kept]`; returns
/// `kept`. The nearest `2k + 2` are tested first, nearest first; all of
/// them, sorted, only where those do not hold `k` in sight.
#[inline]
fn nearest_in_sight(found: &mut [Candidate], top: &mut Vec<Candidate>, k: usize, hiders: &[(&Obstacle, f64)], p: Complex64) -> usize {
    if hiders.is_empty() {
        smallest(found, k, top);
        return top.len();
    }
    let few = 2 * k + 2;
    smallest(found, few, top);
    // Each hider tested exactly unless it surely hides nothing this near
    // (most of them: the swarm's neighbours are nearer than its bodies).
    let in_sight = |c: &Candidate| {
        let len = c.0.sqrt();
        !hiders
            .iter()
            .any(|&(o, dist)| !line_of_sight::surely_clear(o, p, dist, len) && line_of_sight::blocks(o, p, p + c.2))
    };
    let mut kept = 0;
    for n in 0..top.len() {
        if kept == k {
            return kept;
        }
        if in_sight(&top[n]) {
            top[kept] = top[n];
            kept += 1;
        }
    }
    if kept < k && found.len() > few {
        // Not enough in sight among the few: the rest, in order.
        found.sort_unstable_by(order);
        top.truncate(kept);
        for c in &found[few..] {
            if kept == k {
                break;
            }
            if in_sight(c) {
                top.push(*c);
                kept += 1;
            }
        }
    }
    kept
}

impl<F: FlowField + ?Sized> Simulation<F> {
    /// Which robots touch a body now: inside one or on its surface (where
    /// solid bodies put a robot that ran into one), the bodies where they
    /// are at the current state. A learning environment's penalty.
    pub fn touching(&self) -> Vec<bool> {
        let t = self.time();
        let bodies: Vec<(Complex64, f64)> = self
            .world
            .obstacles
            .iter()
            .map(|o| (o.center_at(t), o.body * (1.0 + 1e-9)))
            .collect();
        (0..self.len())
            .map(|i| {
                let z = Complex64::new(self.state.x[i], self.state.y[i]);
                bodies.iter().any(|&(b, r)| (z - b).norm() <= r)
            })
            .collect()
    }

    /// Which robots have arrived, counting the current state: arrived at
    /// an earlier one, or now inside a sink's capture radius or past the
    /// goal line (arrivals are recorded as a state is evaluated: this says
    /// it of the state just reached). A learning environment's termination.
    pub fn arrived_now(&self) -> Vec<bool> {
        (0..self.len())
            .map(|i| {
                let z = Complex64::new(self.state.x[i], self.state.y[i]);
                self.recorder.arrival[i].is_some()
                    || self
                        .world
                        .sinks
                        .iter()
                        .any(|s| s.capture > 0.0 && (z - s.at).norm_sqr() <= s.capture * s.capture)
                    || self.world.goal.is_some_and(|g| g.reached(z))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::uniforms;

    /// The selections against sorting everything: the few first, and the
    /// `k` nearest in sight (ties in distance broken by index), over many
    /// random sets with repeated distances and obstacles that hide some.
    #[test]
    fn selections_agree_with_sorting_everything() {
        let mut u = uniforms(3);
        let sort = |v: &mut Vec<Candidate>| v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for trial in 0..2_000 {
            let n = (u() * 40.0) as usize;
            let found: Vec<Candidate> = (0..n)
                .map(|j| {
                    // Offsets on a coarse lattice: equal distances happen.
                    let d = Complex64::new((u() * 10.0).floor() - 5.0, (u() * 10.0).floor() - 5.0);
                    (d.norm_sqr(), (j * 7 % 41) as u32, d)
                })
                .collect();
            let mut all = found.clone();
            sort(&mut all);
            let few = trial % 12;
            let mut top = Vec::new();
            smallest(&found, few, &mut top);
            assert_eq!(top, all[..few.min(n)].to_vec(), "trial {trial}: the {few} first");
            let hiders: Vec<Obstacle> = (0..(trial % 4))
                .map(|_| Obstacle::new(Complex64::new(u() * 8.0 - 4.0, u() * 8.0 - 4.0), 0.3 + u()))
                .collect();
            let p = Complex64::new(0.0, 0.0);
            let refs: Vec<(&Obstacle, f64)> = hiders.iter().map(|o| (o, (o.center - p).norm())).collect();
            let k = trial % 7;
            let want: Vec<Candidate> = all
                .iter()
                .filter(|c| !line_of_sight::blocked(hiders.iter(), p, p + c.2))
                .take(k)
                .copied()
                .collect();
            let mut found = found.clone();
            let kept = nearest_in_sight(&mut found, &mut top, k, &refs, p);
            assert_eq!(top[..kept].to_vec(), want, "trial {trial}: the {k} nearest in sight");
        }
    }
}
