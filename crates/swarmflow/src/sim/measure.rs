//! The measures of a state (MODEL.md sections 7 and 9): stuck tracking and
//! the swarm radius as each state is settled, its summary (a row of the
//! time series), the metrics at the end, and the direct computations the
//! pass's culled ones fall back on (clearance, the closest pair), with the
//! small element-wise helpers of the step.

use super::metrics::Metrics;
use super::observer::{Outcome, StateSummary, StateTracking, StepEvents, StopReason};
use super::simulation::Simulation;
use super::state::CHUNK;
use crate::error::SimError;
use crate::flow::{FlowField, Obstacle};
use num_complex::Complex64;
use rayon::prelude::*;
use std::borrow::Cow;

impl<F: FlowField + ?Sized> Simulation<F> {
    /// After the state is evaluated: stuck tracking, the swarm radius and
    /// the robots' heading error. Near a moving body (within its
    /// repellent's reach, 1.5 radii without one) an agent's speed is taken
    /// relative to the body's.
    pub(super) fn settle(&mut self) {
        let step = self.step;
        // Squares where they cannot underflow or overflow; `hypot` past that.
        let s = self.config.stuck_speed;
        let squares = (1e-150..=1e150).contains(&s);
        let t = step as f64 * self.config.dt;
        // The moving bodies at this state: centre, reach, velocity.
        let riders: Vec<(Complex64, f64, Complex64)> = if self.scene.moving {
            self.world
                .obstacles
                .iter()
                .zip(&self.world.repellents)
                .filter(|(o, _)| o.moves())
                .map(|(o, r)| (o.center_at(t), r.map_or(1.5, |r| r.reach) * o.radius, o.velocity_at(t)))
                .collect()
        } else {
            Vec::new()
        };
        let (xs, ys) = (&self.state.x, &self.state.y);
        self.recorder
            .slow_since
            .par_chunks_mut(CHUNK)
            .zip(self.rate.x.par_chunks(CHUNK))
            .zip(self.rate.y.par_chunks(CHUNK))
            .enumerate()
            .for_each(|(c, ((slow, vx), vy))| {
                for k in 0..slow.len() {
                    let (mut ux, mut uy) = (vx[k], vy[k]);
                    if !riders.is_empty() {
                        let z = Complex64::new(xs[c * CHUNK + k], ys[c * CHUNK + k]);
                        // The nearest moving body in reach.
                        let near = riders
                            .iter()
                            .map(|&(b, reach, v)| ((z - b).norm(), reach, v))
                            .filter(|&(d, reach, _)| d <= reach)
                            .min_by(|a, b| a.0.total_cmp(&b.0));
                        if let Some((_, _, v)) = near {
                            ux -= v.re;
                            uy -= v.im;
                        }
                    }
                    let slow_now = if squares { ux * ux + uy * uy < s * s } else { ux.hypot(uy) < s };
                    if slow_now {
                        slow[k].get_or_insert(step);
                    } else {
                        slow[k] = None;
                    }
                }
            });
        let radius = self.swarm_radius();
        self.recorder.max_radius = self.recorder.max_radius.max(radius);
        self.recorder.final_radius = radius;
        // A state with no agent left in the swarm (all retired) has no
        // radius to average.
        if !(self.any_retired && self.retired.iter().all(|&r| r)) {
            self.recorder.radius_sum += radius;
            self.recorder.radius_states += 1;
        }
        if let Some(tr) = &self.tracking {
            self.recorder.note_state_tracking(tr, self.dynamics.channels().heading);
        }
        self.refresh_headings();
    }

    /// The headings a frame shows, where the model keeps them elsewhere
    /// than in a heading channel (the double integrator's `arg q`).
    pub(super) fn refresh_headings(&mut self) {
        if !self.dynamics.channels().heading {
            let mut out = std::mem::take(&mut self.heading_buf);
            if !self.dynamics.headings(&self.state, &mut out) {
                out.clear();
            }
            self.heading_buf = out;
        }
    }

    /// The headings of the current state for a frame.
    pub(super) fn frame_headings(&self) -> Option<&[f64]> {
        if self.dynamics.channels().heading {
            Some(&self.state.heading)
        } else if self.dynamics.is_point() || self.heading_buf.len() != self.len() {
            None
        } else {
            Some(&self.heading_buf)
        }
    }

    /// The measures of the current state, evaluated and settled, whose
    /// events are `events`; `last`: no step is taken from it.
    pub(super) fn summary(&mut self, events: &StepEvents, last: bool) -> StateSummary {
        let step = self.step;
        let w = self.config.stuck_window;
        let rec = &self.recorder;
        let stuck = (0..self.len()).filter(|&i| rec.stuck(i, step, w)).count();
        let gone = |i: usize| self.any_retired && self.retired[i];
        // Fixed chunks summed in order: independent of the thread count.
        let sums: Vec<(f64, usize)> = self
            .rate
            .x
            .par_chunks(CHUNK)
            .zip(self.rate.y.par_chunks(CHUNK))
            .enumerate()
            .map(|(c, (vx, vy))| {
                let mut sum = 0.0;
                let mut count = 0;
                for k in (0..vx.len()).filter(|&k| !gone(c * CHUNK + k)) {
                    sum += vx[k].hypot(vy[k]);
                    count += 1;
                }
                (sum, count)
            })
            .collect();
        let (speed, counted) = sums.iter().fold((0.0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
        let finite = |v: Option<f64>| v.filter(|v| v.is_finite());
        let tracking = self.tracking.as_ref().map(|tr| {
            let turns = self.dynamics.channels().heading;
            let n = self.len();
            let (error, saturated, turn) = super::metrics::stage_sums(tr);
            StateTracking {
                heading_error: (turns && n > 0).then(|| error / n as f64),
                saturated: (!last && n > 0).then(|| saturated as f64 / n as f64),
                turn_rate: (turns && !last).then_some(turn),
            }
        });
        StateSummary {
            step,
            time: self.time(),
            swarm_radius: self.recorder.final_radius,
            components: self.components(),
            min_clearance: finite(events.min_clearance),
            min_agent_distance: finite(events.min_agent_distance),
            arrived: self.recorder.arrival.iter().filter(|a| a.is_some()).count(),
            stuck,
            collisions: self.recorder.collided_first.count(),
            agent_agent: self.recorder.pair_count,
            mean_speed: if counted == 0 { 0.0 } else { speed / counted as f64 },
            in_swarm: counted,
            tracking,
        }
    }

    pub(super) fn recorder_metrics(&self, complete: bool, components: usize) -> Metrics {
        let cfg = &self.config;
        let turns = self.dynamics.channels().heading;
        self.recorder.metrics(
            cfg.dt,
            cfg.stuck_window,
            !self.world.obstacles.is_empty(),
            complete,
            components,
            turns,
        )
    }

    /// The end of the run: its metrics, kept.
    pub(super) fn end(&mut self, stop: StopReason) -> Outcome {
        let components = self.components();
        let outcome = Outcome {
            stop,
            metrics: self.recorder_metrics(stop == StopReason::Completed, components),
            x: self.state.x.clone(),
            y: self.state.y.clone(),
        };
        // Kept without the final positions: they are the state's until
        // `set_positions` moves the agents, which keeps them first (one
        // copy less of every position at a run's end).
        self.ended = Some(Outcome {
            stop,
            metrics: outcome.metrics.clone(),
            x: Vec::new(),
            y: Vec::new(),
        });
        outcome
    }

    /// The outcome of a run that has ended, its final positions whole.
    pub(super) fn ended_outcome(&self) -> Option<Outcome> {
        let mut o = self.ended.clone()?;
        if o.x.len() != self.state.x.len() {
            (o.x, o.y) = (self.state.x.clone(), self.state.y.clone());
        }
        Some(o)
    }

    /// Keeps the final positions in the ended outcome before the agents
    /// are moved.
    pub(super) fn keep_final_positions(&mut self) {
        let n = self.state.x.len();
        if let Some(o) = self.ended.as_mut().filter(|o| o.x.len() != n) {
            (o.x, o.y) = (self.state.x.clone(), self.state.y.clone());
        }
    }

    /// The error of agent `i` whose rate (or position) is not finite.
    pub(super) fn non_finite(&self, i: usize, step: u64, t: f64, stage: usize) -> SimError {
        let z = Complex64::new(self.state.x[i], self.state.y[i]);
        let singular = |z: Complex64| {
            z.re.is_finite()
                && z.im.is_finite()
                && (self.world.sinks.iter().any(|s| (z - s.at).norm() < 1e-6 * (1.0 + s.at.norm()))
                    || self.world.obstacles.iter().any(|o| (z - o.center_at(t)).norm() < 1e-6 * o.radius))
        };
        // A robot that tracks a point ahead of it is commanded there.
        let (mut rx, mut ry) = (Vec::new(), Vec::new());
        let ahead = (self.dynamics.moves_reference() && self.dynamics.reference(&self.state, &mut rx, &mut ry))
            .then(|| Complex64::new(rx[i], ry[i]))
            .filter(|&p| singular(p) && !singular(z));
        let cause = if ahead.is_some() {
            if step == 0 {
                "the point the robot tracks ahead of it starts at a singularity of the flow (a sink or an obstacle centre, where the velocity is infinite); move its start, or change robot.heading or robot.look_ahead"
            } else {
                "the point the robot tracks ahead of it reached a singularity of the flow (a sink or an obstacle centre, where the velocity is infinite); change robot.look_ahead, or give the sink a capture radius"
            }
        } else if !singular(z) {
            "the state blew up: dt is probably too large for the stiffest term (repellent strength / width, attraction, or the flow near a sink); try a smaller sim.dt"
        } else if step == 0 {
            "the agent starts at a singularity of the flow (a sink or an obstacle centre, where the velocity is infinite); move its start"
        } else {
            "the agent reached a singularity of the flow (a sink or an obstacle centre, where the velocity is infinite); give the sink a capture radius, or take a smaller sim.dt"
        };
        SimError::NonFinite {
            agent: i,
            step,
            time: t,
            x: self.state.x[i],
            y: self.state.y[i],
            stage,
            cause: cause.into(),
        }
    }

    /// The positions of the agents in the swarm (all but the retired).
    fn in_swarm(&self) -> (Cow<'_, [f64]>, Cow<'_, [f64]>) {
        in_swarm(&self.state.x, &self.state.y, self.any_retired.then_some(&self.retired[..]))
    }

    fn swarm_radius(&self) -> f64 {
        let (x, y) = self.in_swarm();
        swarm_radius(&x, &y)
    }

    /// The connected components of the sensor-range graph at the current
    /// state (the swarm's agents, at their body centres).
    pub(super) fn components(&mut self) -> usize {
        let range = self.world.swarm.map_or(f64::INFINITY, |s| s.sensor_range);
        let (x, y) = in_swarm(&self.state.x, &self.state.y, self.any_retired.then_some(&self.retired[..]));
        if x.is_empty() {
            return 0;
        }
        if !range.is_finite() {
            return 1;
        }
        self.work.grid.build(&x, &y, range);
        self.work.grid.components(range)
    }
}

/// The positions of the agents in the swarm: all, or (with `retired`)
/// those that have not retired.
fn in_swarm<'a>(x: &'a [f64], y: &'a [f64], retired: Option<&[bool]>) -> (Cow<'a, [f64]>, Cow<'a, [f64]>) {
    match retired {
        Some(r) => {
            let (x, y) = active(x, y, r);
            (Cow::Owned(x), Cow::Owned(y))
        }
        None => (Cow::Borrowed(x), Cow::Borrowed(y)),
    }
}

/// The positions of the agents that have not retired.
pub(super) fn active(x: &[f64], y: &[f64], retired: &[bool]) -> (Vec<f64>, Vec<f64>) {
    let keep = |i: &usize| !retired[*i];
    (
        (0..x.len()).filter(keep).map(|i| x[i]).collect(),
        (0..y.len()).filter(keep).map(|i| y[i]).collect(),
    )
}

/// The largest distance of an agent from the agents' mean (0 for none).
fn swarm_radius(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len();
    if n == 0 {
        return 0.0;
    }
    // Fixed chunks summed in order: independent of the thread count.
    let sums: Vec<(f64, f64)> = x
        .par_chunks(CHUNK)
        .zip(y.par_chunks(CHUNK))
        .map(|(x, y)| (x.iter().sum::<f64>(), y.iter().sum::<f64>()))
        .collect();
    let (sx, sy) = sums.iter().fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
    let (mut mx, mut my) = (sx / n as f64, sy / n as f64);
    if !(mx.is_finite() && my.is_finite()) {
        // The sum overflowed (positions near f64's end): the mean of the
        // positions over n instead, in the same fixed order.
        let scaled: Vec<(f64, f64)> = x
            .par_chunks(CHUNK)
            .zip(y.par_chunks(CHUNK))
            .map(|(x, y)| {
                (
                    x.iter().map(|v| v / n as f64).sum::<f64>(),
                    y.iter().map(|v| v / n as f64).sum::<f64>(),
                )
            })
            .collect();
        (mx, my) = scaled.iter().fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
    }
    // A chunk at a time (one task for a small swarm: a batch's worlds are
    // parallel already); the maximum is the same in any order.
    x.par_chunks(CHUNK)
        .zip(y.par_chunks(CHUNK))
        .map(|(x, y)| {
            x.iter()
                .zip(y)
                .map(|(&x, &y)| crate::geometry::length(x - mx, y - my))
                .fold(0.0, f64::max)
        })
        .reduce(|| 0.0, f64::max)
}

/// The smallest distance between two agents of the swarm, by every pair.
pub(super) fn full_min_pair(x: &[f64], y: &[f64], retired: Option<&[bool]>) -> f64 {
    let (x, y) = in_swarm(x, y, retired);
    let n = x.len();
    (0..n)
        .into_par_iter()
        .map(|i| {
            let mut m = f64::INFINITY;
            for j in (i + 1)..n {
                let d = crate::geometry::length(x[i] - x[j], y[i] - y[j]);
                m = m.min(d);
            }
            m
        })
        .reduce(|| f64::INFINITY, f64::min)
}

/// The smallest clearance of any agent to any of `obstacles`.
pub(super) fn full_clearance(x: &[f64], y: &[f64], obstacles: &[Obstacle], retired: Option<&[bool]>) -> f64 {
    (0..x.len())
        .into_par_iter()
        .filter(|&i| !retired.is_some_and(|r| r[i]))
        .map(|i| {
            let z = Complex64::new(x[i], y[i]);
            obstacles.iter().map(|o| o.clearance(z)).fold(f64::INFINITY, f64::min)
        })
        .reduce(|| f64::INFINITY, f64::min)
}

/// Puts `z` back on the surface of a body of radius `body` centred at
/// `b` that it is inside, along the radius (`+x` from the centre itself),
/// nudged past round-off so that it is not inside by the same test.
pub(super) fn onto_surface(z: Complex64, b: Complex64, body: f64) -> Complex64 {
    let d = z - b;
    let r = d.norm();
    let dir = if r > 0.0 { d / r } else { Complex64::new(1.0, 0.0) };
    let mut p = b + dir * body;
    let mut grow = 1.0;
    for _ in 0..16 {
        let (px, py) = (b.re - p.re, b.im - p.im);
        if !(px * px + py * py < body * body) {
            break;
        }
        grow += 2.0 * f64::EPSILON;
        p = b + dir * (body * grow);
    }
    p
}

/// The lowest index at which any of `columns` (of equal length) is NaN or
/// infinite. Whole chunks are checked at once (no branch per agent: the
/// common case is that every value is finite), the first bad chunk is
/// searched for in parallel and the first bad index in it: always the
/// lowest, on any number of threads.
pub(super) fn first_non_finite(columns: &[&[f64]]) -> Option<usize> {
    let n = columns.first().map_or(0, |c| c.len());
    let chunk_bad = |c: usize| {
        let r = c * CHUNK..((c + 1) * CHUNK).min(n);
        !columns.iter().all(|v| v[r.clone()].iter().fold(true, |a, v| a & v.is_finite()))
    };
    let c = (0..n.div_ceil(CHUNK)).into_par_iter().find_first(|&c| chunk_bad(c))?;
    (c * CHUNK..n).find(|&i| columns.iter().any(|v| !v[i].is_finite()))
}

/// `v += u` for every agent that is not frozen, in parallel.
pub(super) fn add_extra(vx: &mut [f64], vy: &mut [f64], ux: &[f64], uy: &[f64], frozen: &[bool]) {
    vx.par_chunks_mut(CHUNK)
        .zip(vy.par_chunks_mut(CHUNK))
        .zip(ux.par_chunks(CHUNK).zip(uy.par_chunks(CHUNK)))
        .zip(frozen.par_chunks(CHUNK))
        .for_each(|(((vx, vy), (ux, uy)), frozen)| {
            for k in 0..vx.len() {
                if !frozen[k] {
                    vx[k] += ux[k];
                    vy[k] += uy[k];
                }
            }
        });
}
