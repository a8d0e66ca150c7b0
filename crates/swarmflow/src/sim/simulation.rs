//! The step loop (MODEL.md sections 5-7, 9): the world, the state, the
//! integrators and the events, driven step by step with observers watching.
//!
//! Each step, from the state at `t_n`:
//! 1. arrivals (a captured agent freezes), the switching state;
//! 2. the neighbour grid is rebuilt and one pass over the agents (in
//!    parallel, each agent on its own) computes every velocity together
//!    with the events of the state: clearance, body and agent collisions,
//!    the closest pair, the random partner draws;
//! 3. RK4 repeats the velocity pass at its three further stages with the
//!    partners and switching fixed;
//! 4. every velocity is checked for NaN or infinity (the one chokepoint),
//!    the observer sees the state, and the agents move.
//!
//! Every quantity of an agent depends only on the state and on the
//! counter-based random stream keyed by `(seed, agent, step)`, and
//! reductions are exact (minima, counts) or in a fixed order, so results
//! are bit-identical for any number of threads.

use super::config::{Goal, Integrator, SimConfig};
use super::grid::NeighborGrid;
use super::metrics::Metrics;
use super::pass::{ChunkEvents, NO_PARTNER, Pass, Scratch};
use super::rng::CounterRng;
use crate::error::SimError;
use crate::flow::{FlowField, Obstacle, Sink};
use crate::geometry::DiskIndex;
use crate::swarm::{Connectivity, Repellent, SwarmLaws, switching};
use num_complex::Complex64;
use rayon::prelude::*;
use std::collections::BTreeSet;
use std::ops::ControlFlow;

/// Agents per parallel task; fixed, so that chunked sums do not depend on
/// the number of threads.
///
/// The velocity passes run one chunk per task (`with_max_len(1)`). Rayon's
/// own splitting leaves each thread a few long pieces, and the first thread
/// to finish then waits for the other's last one: 2.5-5% of the pass idle at
/// 10^5 agents on 2 threads, against 0.6-1% with one chunk per task, whose
/// overhead (a few hundred microseconds of work per task) is negligible.
const CHUNK: usize = 512;

/// Everything that acts on the agents.
pub struct World<'a, F: FlowField + ?Sized> {
    /// The flow.
    pub flow: &'a F,
    /// The obstacles (for line of sight, repellents, switching, collisions).
    pub obstacles: &'a [Obstacle],
    /// One repellent slot per obstacle.
    pub repellents: &'a [Option<Repellent>],
    /// The sinks (for capture).
    pub sinks: &'a [Sink],
    /// The swarm's laws; `None`: pure streamlines.
    pub swarm: Option<SwarmLaws>,
    /// A goal line.
    pub goal: Option<Goal>,
}

impl<F: FlowField + ?Sized> Clone for World<'_, F> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<F: FlowField + ?Sized> Copy for World<'_, F> {}

/// A state as observers see it.
pub struct Frame<'s> {
    /// Step index `n`.
    pub step: u64,
    /// `t_n = n dt`.
    pub time: f64,
    /// Whether this is the last state of the run.
    pub last: bool,
    /// Positions.
    pub x: &'s [f64],
    /// Positions.
    pub y: &'s [f64],
    /// The velocity of the step taken from this state (on the last state,
    /// the velocity at it).
    pub vx: &'s [f64],
    /// See `vx`.
    pub vy: &'s [f64],
}

/// Watches a run from outside: recorders, progress bars, interrupts.
pub trait Observer {
    /// Called at every state; `Break` stops the run after this state.
    fn observe(&mut self, frame: &Frame) -> ControlFlow<()>;

    /// Asked once per step, before the state is observed: `true` makes
    /// this state the run's last (observed with `last` set and the
    /// velocity at the state, not that of a step; the run then stops as
    /// interrupted). For interrupts that must record the state they stop at.
    fn stop_requested(&mut self) -> bool {
        false
    }
}

/// An observer that watches nothing.
pub struct NoObserver;

impl Observer for NoObserver {
    fn observe(&mut self, _: &Frame) -> ControlFlow<()> {
        ControlFlow::Continue(())
    }
}

impl<F: FnMut(&Frame) -> ControlFlow<()>> Observer for F {
    fn observe(&mut self, frame: &Frame) -> ControlFlow<()> {
        self(frame)
    }
}

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum StopReason {
    /// All steps were taken.
    Completed,
    /// An observer stopped it.
    Interrupted,
}

/// What a run produced.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// Why it ended.
    pub stop: StopReason,
    /// Its metrics.
    pub metrics: Metrics,
    /// Final positions.
    pub x: Vec<f64>,
    /// Final positions.
    pub y: Vec<f64>,
}

/// A simulation, ready to run.
pub struct Simulation<'a, F: FlowField + ?Sized> {
    world: World<'a, F>,
    config: SimConfig,
    rng: CounterRng,
    x: Vec<f64>,
    y: Vec<f64>,
    vx: Vec<f64>,
    vy: Vec<f64>,
    frozen: Vec<bool>,
    partner: Vec<u32>,
    /// Velocities and partners in the grid's cell order, before the scatter.
    svx: Vec<f64>,
    svy: Vec<f64>,
    spartner: Vec<u32>,
    grid: NeighborGrid,
    obstacle_index: DiskIndex,
    /// `min_k (index radius_k - body_k)`: below it the culled clearance is exact.
    clearance_exact_below: f64,
    rk: Option<Rk4Buffers>,
}

struct Rk4Buffers {
    sx: Vec<f64>,
    sy: Vec<f64>,
    ax: Vec<f64>,
    ay: Vec<f64>,
    kx: Vec<f64>,
    ky: Vec<f64>,
}

impl<'a, F: FlowField + ?Sized> Simulation<'a, F> {
    /// A simulation of `world` from `starts`.
    pub fn new(world: World<'a, F>, config: SimConfig, starts: &[Complex64]) -> Result<Self, SimError> {
        if !(config.dt > 0.0 && config.dt.is_finite()) {
            return Err(SimError::InvalidConfig(format!("dt must be > 0 and finite, got {}", config.dt)));
        }
        if world.repellents.len() != world.obstacles.len() {
            return Err(SimError::InvalidConfig("one repellent slot per obstacle is needed".into()));
        }
        if config.record_every == 0 {
            return Err(SimError::InvalidConfig("record_every must be at least 1".into()));
        }
        for (i, z) in starts.iter().enumerate() {
            if !(z.re.is_finite() && z.im.is_finite()) {
                return Err(SimError::InvalidConfig(format!("agent {i} starts at a non-finite position")));
            }
        }
        let n = starts.len();
        let range = world.swarm.map_or(f64::INFINITY, |s| s.sensor_range);
        let los = world.swarm.is_some_and(|s| !matches!(s.connectivity, Connectivity::All));
        let switch = world.swarm.and_then(|s| s.switching).unwrap_or(0.0);
        let radii: Vec<(Complex64, f64)> = world
            .obstacles
            .iter()
            .zip(world.repellents)
            .map(|(o, r)| {
                let mut reach = o.radius * 1.5;
                if let Some(r) = r {
                    reach = reach.max(r.reach * o.radius);
                }
                if los {
                    reach = reach.max(o.radius + range);
                }
                reach = reach.max(o.radius + switch);
                (o.center, reach)
            })
            .collect();
        let obstacle_index = DiskIndex::new(&radii);
        let clearance_exact_below = world
            .obstacles
            .iter()
            .zip(&radii)
            .map(|(o, (_, r))| r - o.body)
            .fold(f64::INFINITY, f64::min);
        let rk = matches!(config.integrator, Integrator::Rk4).then(|| Rk4Buffers {
            sx: vec![0.0; n],
            sy: vec![0.0; n],
            ax: vec![0.0; n],
            ay: vec![0.0; n],
            kx: vec![0.0; n],
            ky: vec![0.0; n],
        });
        Ok(Simulation {
            world,
            rng: CounterRng::new(config.seed),
            config,
            x: starts.iter().map(|z| z.re).collect(),
            y: starts.iter().map(|z| z.im).collect(),
            vx: vec![0.0; n],
            vy: vec![0.0; n],
            frozen: vec![false; n],
            partner: vec![NO_PARTNER; n],
            svx: vec![0.0; n],
            svy: vec![0.0; n],
            spartner: vec![NO_PARTNER; n],
            grid: NeighborGrid::default(),
            obstacle_index,
            clearance_exact_below,
            rk,
        })
    }

    /// The grid's search radius: the sensor range (or the collision
    /// distance if larger); without a swarm, one chosen from the density.
    fn grid_cell(&self) -> f64 {
        match self.world.swarm {
            Some(s) => s.sensor_range.max(2.0 * self.config.agent_radius),
            None if self.config.agent_radius > 0.0 => 2.0 * self.config.agent_radius,
            None => f64::NAN,
        }
    }

    /// Runs to the end (or until an observer stops it).
    pub fn run(mut self, observer: &mut dyn Observer) -> Result<Outcome, SimError> {
        let n = self.x.len();
        let cfg = self.config;
        let s_total = cfg.steps;
        let mut collided_first: Vec<Option<(u64, f64, f64)>> = vec![None; n];
        let mut pair_set: BTreeSet<(u32, u32)> = BTreeSet::new();
        let mut min_clearance = f64::INFINITY;
        let mut min_pair = f64::INFINITY;
        let mut arrival: Vec<Option<u64>> = vec![None; n];
        let mut slow_since: Vec<Option<u64>> = vec![None; n];
        let mut path = vec![0.0f64; n];
        let mut max_radius: f64 = 0.0;
        let mut final_radius = 0.0;
        let mut last_step = 0;
        let mut stop = StopReason::Completed;
        let cell = self.grid_cell();
        for step in 0..=s_total {
            let t = step as f64 * cfg.dt;
            last_step = step;
            // 1. Arrivals.
            let arriving = self.world.goal.is_some() || self.world.sinks.iter().any(|s| s.capture > 0.0);
            if arriving {
                // Agent by agent, in parallel.
                let (world, xs, ys) = (&self.world, &self.x, &self.y);
                self.frozen
                    .par_chunks_mut(CHUNK)
                    .zip(arrival.par_chunks_mut(CHUNK))
                    .enumerate()
                    .for_each(|(c, (frozen, arrival))| {
                        for k in 0..frozen.len() {
                            if arrival[k].is_some() && (frozen[k] || world.goal.is_none()) {
                                continue;
                            }
                            let i = c * CHUNK + k;
                            let z = Complex64::new(xs[i], ys[i]);
                            if world.sinks.iter().any(|s| s.captures(z)) {
                                frozen[k] = true;
                                arrival[k].get_or_insert(step);
                            } else if world.goal.is_some_and(|g| g.reached(z)) {
                                arrival[k].get_or_insert(step);
                            }
                        }
                    });
            }
            // Agents freeze only here: one look for the whole step.
            let any_frozen = self.frozen.contains(&true);
            let swarm_on = match self.world.swarm.and_then(|s| s.switching) {
                Some(d) => !switching::any_near(&self.x, &self.y, self.world.obstacles, d),
                None => true,
            };
            // 2. Grid and the velocity pass with events.
            self.grid.build(&self.x, &self.y, cell);
            let events = {
                let pass = Pass {
                    world: &self.world,
                    t,
                    x: &self.x,
                    y: &self.y,
                    frozen: &self.frozen,
                    any_frozen,
                    grid: &self.grid,
                    index: &self.obstacle_index,
                    swarm_on,
                    agent_radius: cfg.agent_radius,
                };
                let rng = &self.rng;
                let random = self.world.swarm.is_some_and(|s| s.connectivity == Connectivity::Random);
                let order = self.grid.order();
                // Agents in cell order: neighbours and obstacles stay in cache.
                let chunks: Vec<ChunkEvents> = self
                    .svx
                    .par_chunks_mut(CHUNK)
                    .zip(self.svy.par_chunks_mut(CHUNK))
                    .zip(self.spartner.par_chunks_mut(CHUNK))
                    .enumerate()
                    .with_max_len(1)
                    .map(|(c, ((vx, vy), partner))| {
                        let mut ev = ChunkEvents::new();
                        Scratch::with(|scratch| {
                            for k in 0..vx.len() {
                                let slot = c * CHUNK + k;
                                let draw = random.then(|| rng.partner_draw(order[slot] as usize, step));
                                partner[k] = NO_PARTNER;
                                let v = pass.agent(slot, draw, &mut partner[k], scratch, Some(&mut ev));
                                vx[k] = v.re;
                                vy[k] = v.im;
                            }
                        });
                        ev
                    })
                    .collect();
                let (svx, svy, spartner) = (&self.svx, &self.svy, &self.spartner);
                gather(self.grid.slots(), &mut self.vx, svx);
                gather(self.grid.slots(), &mut self.vy, svy);
                if random {
                    gather(self.grid.slots(), &mut self.partner, spartner);
                }
                chunks
            };
            let mut state_clear = f64::INFINITY;
            let mut state_pair = f64::INFINITY;
            for ev in &events {
                state_clear = state_clear.min(ev.min_clearance);
                state_pair = state_pair.min(ev.min_pair);
                for &i in &ev.inside {
                    let i = i as usize;
                    if collided_first[i].is_none() {
                        collided_first[i] = Some((step, self.x[i], self.y[i]));
                    }
                }
                pair_set.extend(ev.pairs.iter().copied());
            }
            drop(events);
            if !self.world.obstacles.is_empty() && !(state_clear <= self.clearance_exact_below) {
                state_clear = self.full_clearance();
            }
            if n > 1 && !(state_pair <= self.grid.search_radius()) {
                state_pair = self.full_min_pair();
            }
            min_clearance = min_clearance.min(state_clear);
            min_pair = min_pair.min(state_pair);
            // 3. RK4 stages.
            let stop_now = step < s_total && observer.stop_requested();
            if step < s_total && !stop_now && self.rk.is_some() {
                self.rk4_stages(t, swarm_on, any_frozen, cell, step)?;
            }
            // 4. The chokepoint.
            self.check_finite(step, t)?;
            let last = step == s_total || stop_now;
            let flow = observer.observe(&Frame {
                step,
                time: t,
                last,
                x: &self.x,
                y: &self.y,
                vx: &self.vx,
                vy: &self.vy,
            });
            // Stuck tracking and swarm radius. Squares where they cannot
            // underflow or overflow; `hypot` past that.
            let s = cfg.stuck_speed;
            let squares = (1e-150..=1e150).contains(&s);
            slow_since
                .par_chunks_mut(CHUNK)
                .zip(self.vx.par_chunks(CHUNK))
                .zip(self.vy.par_chunks(CHUNK))
                .for_each(|((slow, vx), vy)| {
                    for k in 0..slow.len() {
                        let slow_now = if squares {
                            vx[k] * vx[k] + vy[k] * vy[k] < s * s
                        } else {
                            vx[k].hypot(vy[k]) < s
                        };
                        if slow_now {
                            slow[k].get_or_insert(step);
                        } else {
                            slow[k] = None;
                        }
                    }
                });
            let radius = self.swarm_radius();
            max_radius = max_radius.max(radius);
            final_radius = radius;
            if stop_now || (flow.is_break() && !last) {
                stop = StopReason::Interrupted;
                break;
            }
            if last {
                break;
            }
            let dt = cfg.dt;
            self.x
                .par_chunks_mut(CHUNK)
                .zip(self.y.par_chunks_mut(CHUNK))
                .zip(path.par_chunks_mut(CHUNK))
                .zip(self.vx.par_chunks(CHUNK).zip(self.vy.par_chunks(CHUNK)))
                .for_each(|(((x, y), path), (vx, vy))| {
                    for k in 0..x.len() {
                        let (dx, dy) = (dt * vx[k], dt * vy[k]);
                        x[k] += dx;
                        y[k] += dy;
                        path[k] += (dx * dx + dy * dy).sqrt();
                    }
                });
        }
        let final_components = self.components();
        let agents_collided: Vec<usize> = (0..n).filter(|&i| collided_first[i].is_some()).collect();
        let first_collisions = agents_collided
            .iter()
            .map(|&i| {
                let (s, x, y) = collided_first[i].unwrap();
                (i, s, x, y)
            })
            .collect();
        let arrived_times: Vec<f64> = arrival.iter().flatten().map(|&s| s as f64 * cfg.dt).collect();
        let w = cfg.stuck_window;
        let stuck_agents = (0..n)
            .filter(|&i| arrival[i].is_none() && last_step >= w && slow_since[i].is_some_and(|s| s <= last_step - w))
            .collect();
        let metrics = Metrics {
            agents: n,
            steps: last_step,
            time: last_step as f64 * cfg.dt,
            complete: stop == StopReason::Completed,
            agents_collided,
            agent_agent_collisions: pair_set.len(),
            min_clearance: (!self.world.obstacles.is_empty() && n > 0).then_some(min_clearance),
            min_agent_distance: (n > 1).then_some(min_pair),
            arrived: arrived_times.len(),
            arrival_time_mean: (!arrived_times.is_empty()).then(|| arrived_times.iter().sum::<f64>() / arrived_times.len() as f64),
            stuck_agents,
            max_swarm_radius: max_radius,
            final_swarm_radius: final_radius,
            final_components,
            path_length_mean: if n == 0 { 0.0 } else { path.iter().sum::<f64>() / n as f64 },
            first_collisions,
            arrival_steps: arrival,
        };
        Ok(Outcome {
            stop,
            metrics,
            x: self.x,
            y: self.y,
        })
    }

    fn rk4_stages(&mut self, t: f64, swarm_on: bool, any_frozen: bool, cell: f64, step: u64) -> Result<(), SimError> {
        let dt = self.config.dt;
        let mut rk = self.rk.take().expect("rk4 buffers");
        // Accumulate k1 (already in vx, vy).
        rk.ax.copy_from_slice(&self.vx);
        rk.ay.copy_from_slice(&self.vy);
        rk.kx.copy_from_slice(&self.vx);
        rk.ky.copy_from_slice(&self.vy);
        for (stage, (c, w)) in [(0.5, 2.0), (0.5, 2.0), (1.0, 1.0)].into_iter().enumerate() {
            // The stage's positions, in parallel (element by element: the
            // same numbers on any number of threads).
            rk.sx
                .par_chunks_mut(CHUNK)
                .zip(rk.sy.par_chunks_mut(CHUNK))
                .zip(self.x.par_chunks(CHUNK).zip(self.y.par_chunks(CHUNK)))
                .zip(rk.kx.par_chunks(CHUNK).zip(rk.ky.par_chunks(CHUNK)))
                .for_each(|(((sx, sy), (x, y)), (kx, ky))| {
                    for i in 0..sx.len() {
                        sx[i] = x[i] + c * dt * kx[i];
                        sy[i] = y[i] + c * dt * ky[i];
                    }
                });
            self.grid.build(&rk.sx, &rk.sy, cell);
            let pass = Pass {
                world: &self.world,
                t: t + c * dt,
                x: &rk.sx,
                y: &rk.sy,
                frozen: &self.frozen,
                any_frozen,
                grid: &self.grid,
                index: &self.obstacle_index,
                swarm_on,
                agent_radius: 0.0,
            };
            let partners = &self.partner;
            let order = self.grid.order();
            self.svx
                .par_chunks_mut(CHUNK)
                .zip(self.svy.par_chunks_mut(CHUNK))
                .enumerate()
                .with_max_len(1)
                .for_each(|(ci, (kx, ky))| {
                    Scratch::with(|scratch| {
                        for k in 0..kx.len() {
                            let slot = ci * CHUNK + k;
                            let mut p = partners[order[slot] as usize];
                            let v = pass.agent(slot, None, &mut p, scratch, None);
                            kx[k] = v.re;
                            ky[k] = v.im;
                        }
                    });
                });
            gather(self.grid.slots(), &mut rk.kx, &self.svx);
            gather(self.grid.slots(), &mut rk.ky, &self.svy);
            if let Some(i) = first_non_finite(&[&rk.kx, &rk.ky]) {
                self.rk = Some(rk);
                return Err(self.non_finite(i, step, t, stage + 2));
            }
            rk.ax
                .par_chunks_mut(CHUNK)
                .zip(rk.ay.par_chunks_mut(CHUNK))
                .zip(rk.kx.par_chunks(CHUNK).zip(rk.ky.par_chunks(CHUNK)))
                .for_each(|((ax, ay), (kx, ky))| {
                    for i in 0..ax.len() {
                        ax[i] += w * kx[i];
                        ay[i] += w * ky[i];
                    }
                });
        }
        self.vx
            .par_chunks_mut(CHUNK)
            .zip(self.vy.par_chunks_mut(CHUNK))
            .zip(rk.ax.par_chunks(CHUNK).zip(rk.ay.par_chunks(CHUNK)))
            .for_each(|((vx, vy), (ax, ay))| {
                for i in 0..vx.len() {
                    vx[i] = ax[i] / 6.0;
                    vy[i] = ay[i] / 6.0;
                }
            });
        self.rk = Some(rk);
        Ok(())
    }

    fn check_finite(&self, step: u64, t: f64) -> Result<(), SimError> {
        match first_non_finite(&[&self.vx, &self.vy, &self.x, &self.y]) {
            Some(i) => Err(self.non_finite(i, step, t, 0)),
            None => Ok(()),
        }
    }

    fn non_finite(&self, i: usize, step: u64, t: f64, stage: usize) -> SimError {
        let z = Complex64::new(self.x[i], self.y[i]);
        let at_singularity = self.world.sinks.iter().any(|s| (z - s.at).norm() < 1e-6 * (1.0 + s.at.norm()))
            || self.world.obstacles.iter().any(|o| (z - o.center).norm() < 1e-6 * o.radius);
        let cause = if !(z.re.is_finite() && z.im.is_finite() && at_singularity) {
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
            x: self.x[i],
            y: self.y[i],
            stage,
            cause: cause.into(),
        }
    }

    fn full_clearance(&self) -> f64 {
        (0..self.x.len())
            .into_par_iter()
            .map(|i| {
                let z = Complex64::new(self.x[i], self.y[i]);
                self.world.obstacles.iter().map(|o| o.clearance(z)).fold(f64::INFINITY, f64::min)
            })
            .reduce(|| f64::INFINITY, f64::min)
    }

    fn full_min_pair(&self) -> f64 {
        let n = self.x.len();
        (0..n)
            .into_par_iter()
            .map(|i| {
                let mut m = f64::INFINITY;
                for j in (i + 1)..n {
                    let d = ((self.x[i] - self.x[j]).powi(2) + (self.y[i] - self.y[j]).powi(2)).sqrt();
                    m = m.min(d);
                }
                m
            })
            .reduce(|| f64::INFINITY, f64::min)
    }

    fn swarm_radius(&self) -> f64 {
        let n = self.x.len();
        if n == 0 {
            return 0.0;
        }
        // Fixed chunks summed in order: independent of the thread count.
        let sums: Vec<(f64, f64)> = self
            .x
            .par_chunks(CHUNK)
            .zip(self.y.par_chunks(CHUNK))
            .map(|(x, y)| (x.iter().sum::<f64>(), y.iter().sum::<f64>()))
            .collect();
        let (sx, sy) = sums.iter().fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
        let (mx, my) = (sx / n as f64, sy / n as f64);
        self.x
            .par_iter()
            .zip(self.y.par_iter())
            .map(|(&x, &y)| ((x - mx).powi(2) + (y - my).powi(2)).sqrt())
            .reduce(|| 0.0, f64::max)
    }

    fn components(&mut self) -> usize {
        let n = self.x.len();
        if n == 0 {
            return 0;
        }
        let range = self.world.swarm.map_or(f64::INFINITY, |s| s.sensor_range);
        if !range.is_finite() {
            return 1;
        }
        self.grid.build(&self.x, &self.y, range);
        self.grid.components(range)
    }
}

/// The lowest index at which any of `columns` (of equal length) is NaN or
/// infinite. Whole chunks are checked at once (no branch per agent: the
/// common case is that every value is finite), the first bad chunk is
/// searched for in parallel and the first bad index in it: always the
/// lowest, on any number of threads.
fn first_non_finite(columns: &[&[f64]]) -> Option<usize> {
    let n = columns.first().map_or(0, |c| c.len());
    let chunk_bad = |c: usize| {
        let r = c * CHUNK..((c + 1) * CHUNK).min(n);
        !columns.iter().all(|v| v[r.clone()].iter().fold(true, |a, v| a & v.is_finite()))
    };
    let c = (0..n.div_ceil(CHUNK)).into_par_iter().find_first(|&c| chunk_bad(c))?;
    (c * CHUNK..n).find(|&i| columns.iter().any(|v| !v[i].is_finite()))
}

/// `out[i] = from[slot[i]]` for every agent `i`, in parallel: results in
/// cell order back to agent order.
fn gather<T: Copy + Send + Sync>(slot: &[u32], out: &mut [T], from: &[T]) {
    out.par_chunks_mut(CHUNK).zip(slot.par_chunks(CHUNK)).for_each(|(out, slot)| {
        for (o, &k) in out.iter_mut().zip(slot) {
            *o = from[k as usize];
        }
    });
}
