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
use super::metrics::{DisjointSets, Metrics};
use super::rng::CounterRng;
use crate::error::SimError;
use crate::flow::{FlowField, Obstacle, Sink};
use crate::geometry::DiskIndex;
use crate::swarm::{Connectivity, Repellent, SwarmLaws, View, line_of_sight, neighbors, random_partner, switching};
use num_complex::Complex64;
use rayon::prelude::*;
use std::collections::BTreeSet;
use std::ops::ControlFlow;

/// Agents per parallel task; fixed, so that chunked sums do not depend on
/// the number of threads.
const CHUNK: usize = 2048;
const NO_PARTNER: u32 = u32::MAX;

/// Everything that acts on the agents.
#[derive(Clone, Copy)]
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

/// Per-chunk results of a velocity pass with events.
#[derive(Default)]
struct ChunkEvents {
    min_pair: f64,
    min_clearance: f64,
    inside: Vec<u32>,
    pairs: Vec<(u32, u32)>,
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

struct Pass<'p, F: FlowField + ?Sized> {
    world: &'p World<'p, F>,
    t: f64,
    x: &'p [f64],
    y: &'p [f64],
    frozen: &'p [bool],
    grid: &'p NeighborGrid,
    index: &'p DiskIndex,
    swarm_on: bool,
    agent_radius: f64,
}

impl<'p, F: FlowField + ?Sized> Pass<'p, F> {
    /// The velocity of agent `i`; `draw` chooses a random partner (stage 1),
    /// otherwise `partner` is used as fixed.
    #[inline]
    fn velocity(&self, i: usize, draw: Option<f64>, partner: &mut u32, buf: &mut Vec<(u32, f64)>) -> Complex64 {
        if self.frozen[i] {
            return Complex64::new(0.0, 0.0);
        }
        let z = Complex64::new(self.x[i], self.y[i]);
        let v_flow = self.world.flow.velocity(z, self.t);
        let mut v = v_flow;
        let near = self.index.near(z);
        for &k in near {
            let k = k as usize;
            if let Some(r) = &self.world.repellents[k] {
                let o = &self.world.obstacles[k];
                v += r.push(z, o.center, o.radius);
            }
        }
        let Some(laws) = &self.world.swarm else { return v };
        if !self.swarm_on {
            return v;
        }
        let range2 = laws.sensor_range * laws.sensor_range;
        let heading = match laws.view {
            View::Front => neighbors::heading(v_flow),
            View::All => None,
        };
        let los = !matches!(laws.connectivity, Connectivity::All);
        let obstacles = self.world.obstacles;
        let visible = |zj: Complex64| -> bool {
            if !neighbors::in_front(z, zj, heading) {
                return false;
            }
            !los || !line_of_sight::blocked(near.iter().map(|&k| &obstacles[k as usize]), z, zj)
        };
        match laws.connectivity {
            Connectivity::All | Connectivity::LineOfSight => {
                let mut s = Complex64::new(0.0, 0.0);
                self.grid.for_each_candidate(z.re, z.im, |j, xj, yj| {
                    if j as usize == i {
                        return;
                    }
                    let zj = Complex64::new(xj, yj);
                    if (zj - z).norm_sqr() <= range2 && visible(zj) {
                        s += laws.interaction.gazi_passino(z - zj);
                    }
                });
                v + s
            }
            Connectivity::Random => {
                if let Some(u) = draw {
                    buf.clear();
                    self.grid.for_each_candidate(z.re, z.im, |j, xj, yj| {
                        if j as usize == i {
                            return;
                        }
                        let zj = Complex64::new(xj, yj);
                        let d2 = (zj - z).norm_sqr();
                        if d2 <= range2 && visible(zj) {
                            buf.push((j, d2.sqrt()));
                        }
                    });
                    buf.sort_unstable_by_key(|&(j, _)| j);
                    let pick = random_partner::choose_with(buf, |c| c.1, u);
                    *partner = pick.map_or(NO_PARTNER, |m| buf[m].0);
                }
                if *partner == NO_PARTNER {
                    v
                } else {
                    let m = *partner as usize;
                    v + laws.interaction.gazi_passino(z - Complex64::new(self.x[m], self.y[m]))
                }
            }
        }
    }

    /// Events of agent `i` at this state.
    #[inline]
    fn events(&self, i: usize, ev: &mut ChunkEvents) {
        let z = Complex64::new(self.x[i], self.y[i]);
        for &k in self.index.near(z) {
            let o = &self.world.obstacles[k as usize];
            let c = o.clearance(z);
            if c < ev.min_clearance {
                ev.min_clearance = c;
            }
        }
        for o in self.index.near(z).iter().map(|&k| &self.world.obstacles[k as usize]) {
            if (z - o.center).norm() < o.body {
                ev.inside.push(i as u32);
                break;
            }
        }
        let two_r = 2.0 * self.agent_radius;
        self.grid.for_each_candidate(z.re, z.im, |j, xj, yj| {
            if j as usize == i {
                return;
            }
            let d = (Complex64::new(xj, yj) - z).norm();
            if d < ev.min_pair {
                ev.min_pair = d;
            }
            if (j as usize) > i && d < two_r {
                ev.pairs.push((i as u32, j));
            }
        });
    }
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
            grid: NeighborGrid::default(),
            obstacle_index,
            clearance_exact_below,
            rk,
        })
    }

    fn grid_cell(&self) -> f64 {
        let range = self.world.swarm.map_or(f64::INFINITY, |s| s.sensor_range);
        range.max(2.0 * self.config.agent_radius)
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
            for i in 0..n {
                if arrival[i].is_some() && (self.frozen[i] || self.world.goal.is_none()) {
                    continue;
                }
                let z = Complex64::new(self.x[i], self.y[i]);
                if self.world.sinks.iter().any(|s| s.capture > 0.0 && (z - s.at).norm() <= s.capture) {
                    self.frozen[i] = true;
                    arrival[i].get_or_insert(step);
                } else if self.world.goal.is_some_and(|g| g.reached(z)) {
                    arrival[i].get_or_insert(step);
                }
            }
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
                    grid: &self.grid,
                    index: &self.obstacle_index,
                    swarm_on,
                    agent_radius: cfg.agent_radius,
                };
                let rng = &self.rng;
                let random = self.world.swarm.is_some_and(|s| s.connectivity == Connectivity::Random);
                let chunks: Vec<ChunkEvents> = self
                    .vx
                    .par_chunks_mut(CHUNK)
                    .zip(self.vy.par_chunks_mut(CHUNK))
                    .zip(self.partner.par_chunks_mut(CHUNK))
                    .enumerate()
                    .map(|(c, ((vx, vy), partner))| {
                        let mut ev = ChunkEvents {
                            min_pair: f64::INFINITY,
                            min_clearance: f64::INFINITY,
                            ..Default::default()
                        };
                        let mut buf = Vec::new();
                        for k in 0..vx.len() {
                            let i = c * CHUNK + k;
                            let draw = random.then(|| rng.partner_draw(i, step));
                            let v = pass.velocity(i, draw, &mut partner[k], &mut buf);
                            vx[k] = v.re;
                            vy[k] = v.im;
                            pass.events(i, &mut ev);
                        }
                        ev
                    })
                    .collect();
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
            if n > 1 && !(state_pair <= self.grid.cell()) {
                state_pair = self.full_min_pair();
            }
            min_clearance = min_clearance.min(state_clear);
            min_pair = min_pair.min(state_pair);
            // 3. RK4 stages.
            if step < s_total && self.rk.is_some() {
                self.rk4_stages(t, swarm_on, cell, step)?;
            }
            // 4. The chokepoint.
            self.check_finite(step, t)?;
            let last = step == s_total;
            let flow = observer.observe(&Frame {
                step,
                time: t,
                last,
                x: &self.x,
                y: &self.y,
                vx: &self.vx,
                vy: &self.vy,
            });
            // Stuck tracking and swarm radius.
            for i in 0..n {
                let speed = (self.vx[i] * self.vx[i] + self.vy[i] * self.vy[i]).sqrt();
                if speed < cfg.stuck_speed {
                    slow_since[i].get_or_insert(step);
                } else {
                    slow_since[i] = None;
                }
            }
            let radius = self.swarm_radius();
            max_radius = max_radius.max(radius);
            final_radius = radius;
            if flow.is_break() && !last {
                stop = StopReason::Interrupted;
                break;
            }
            if last {
                break;
            }
            for i in 0..n {
                let (dx, dy) = (cfg.dt * self.vx[i], cfg.dt * self.vy[i]);
                self.x[i] += dx;
                self.y[i] += dy;
                path[i] += (dx * dx + dy * dy).sqrt();
            }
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

    fn rk4_stages(&mut self, t: f64, swarm_on: bool, cell: f64, step: u64) -> Result<(), SimError> {
        let dt = self.config.dt;
        let n = self.x.len();
        let mut rk = self.rk.take().expect("rk4 buffers");
        // Accumulate k1 (already in vx, vy).
        rk.ax.copy_from_slice(&self.vx);
        rk.ay.copy_from_slice(&self.vy);
        rk.kx.copy_from_slice(&self.vx);
        rk.ky.copy_from_slice(&self.vy);
        for (stage, (c, w)) in [(0.5, 2.0), (0.5, 2.0), (1.0, 1.0)].into_iter().enumerate() {
            for i in 0..n {
                rk.sx[i] = self.x[i] + c * dt * rk.kx[i];
                rk.sy[i] = self.y[i] + c * dt * rk.ky[i];
            }
            self.grid.build(&rk.sx, &rk.sy, cell);
            let pass = Pass {
                world: &self.world,
                t: t + c * dt,
                x: &rk.sx,
                y: &rk.sy,
                frozen: &self.frozen,
                grid: &self.grid,
                index: &self.obstacle_index,
                swarm_on,
                agent_radius: 0.0,
            };
            let partners = &self.partner;
            rk.kx
                .par_chunks_mut(CHUNK)
                .zip(rk.ky.par_chunks_mut(CHUNK))
                .enumerate()
                .for_each(|(ci, (kx, ky))| {
                    let mut buf = Vec::new();
                    for k in 0..kx.len() {
                        let i = ci * CHUNK + k;
                        let mut p = partners[i];
                        let v = pass.velocity(i, None, &mut p, &mut buf);
                        kx[k] = v.re;
                        ky[k] = v.im;
                    }
                });
            if let Some(i) = (0..n).find(|&i| !(rk.kx[i].is_finite() && rk.ky[i].is_finite())) {
                self.rk = Some(rk);
                return Err(self.non_finite(i, step, t, stage + 2));
            }
            for i in 0..n {
                rk.ax[i] += w * rk.kx[i];
                rk.ay[i] += w * rk.ky[i];
            }
        }
        for i in 0..n {
            self.vx[i] = rk.ax[i] / 6.0;
            self.vy[i] = rk.ay[i] / 6.0;
        }
        self.rk = Some(rk);
        Ok(())
    }

    fn check_finite(&self, step: u64, t: f64) -> Result<(), SimError> {
        match (0..self.x.len())
            .find(|&i| !(self.vx[i].is_finite() && self.vy[i].is_finite() && self.x[i].is_finite() && self.y[i].is_finite()))
        {
            Some(i) => Err(self.non_finite(i, step, t, 1)),
            None => Ok(()),
        }
    }

    fn non_finite(&self, i: usize, step: u64, t: f64, stage: usize) -> SimError {
        let z = Complex64::new(self.x[i], self.y[i]);
        let at_singularity = self.world.sinks.iter().any(|s| (z - s.at).norm() < 1e-6 * (1.0 + s.at.norm()))
            || self.world.obstacles.iter().any(|o| (z - o.center).norm() < 1e-6 * o.radius);
        let cause = if !(z.re.is_finite() && z.im.is_finite() && at_singularity) {
            "the state blew up: dt is probably too large for the stiffest term (repellent strength / width, attraction, or the flow near a sink); try a smaller sim.dt"
        } else {
            "the agent is at a singularity of the flow (a sink or an obstacle centre, where the velocity is infinite); move its start"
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
        let mut sets = DisjointSets::new(n);
        let r2 = range * range;
        for i in 0..n {
            let (xi, yi) = (self.x[i], self.y[i]);
            let grid = &self.grid;
            let mut links: Vec<u32> = Vec::new();
            grid.for_each_candidate(xi, yi, |j, xj, yj| {
                if (j as usize) > i && (xj - xi).powi(2) + (yj - yi).powi(2) <= r2 {
                    links.push(j);
                }
            });
            for j in links {
                sets.union(i as u32, j);
            }
        }
        sets.count()
    }
}
