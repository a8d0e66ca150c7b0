//! The step loop (MODEL.md sections 5-7, 9): the state, the integrators
//! and the events, driven step by step ([`Simulation::step`]) or to the
//! end with observers watching ([`Simulation::run`], a short loop over the
//! same three phases).
//!
//! Each step, from the state at `t_n`:
//! 1. arrivals (a captured agent freezes), the switching state;
//! 2. the neighbour grid is rebuilt and one pass over the agents (in
//!    parallel, each agent on its own) computes every velocity together
//!    with the events of the state: clearance, body and agent collisions,
//!    the closest pair, the random partner draws;
//! 3. RK4 repeats the velocity pass at its three further stages with the
//!    partners and switching fixed; the control input (an extra velocity
//!    per agent, [`Simulation::set_extra_velocity`]) is added at every stage;
//! 4. every velocity is checked for NaN or infinity (the one chokepoint),
//!    the observer sees the state, stuck agents and the swarm radius are
//!    recorded, and the agents move.
//!
//! Every quantity of an agent depends only on the state and on the
//! counter-based random stream keyed by `(seed, agent, step)`, and
//! reductions are exact (minima, counts) or in a fixed order, so results
//! are bit-identical for any number of threads.

use super::config::{Contact, Integrator, OnArrival, SimConfig};
use super::grid::NeighborGrid;
use super::metrics::{Metrics, Recorder};
use super::pass::{ChunkEvents, NO_PARTNER, Pass, Scratch};
use super::rng::CounterRng;
use super::world::World;
use crate::error::SimError;
use crate::flow::{Field, FlowField, Obstacle};
use crate::geometry::DiskIndex;
use crate::swarm::{Connectivity, switching};
use num_complex::Complex64;
use rayon::prelude::*;
use std::borrow::Cow;
use std::ops::ControlFlow;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Agents per parallel task; fixed, so that chunked sums do not depend on
/// the number of threads.
///
/// The velocity passes run one chunk per task (`with_max_len(1)`). Rayon's
/// own splitting leaves each thread a few long pieces, and the first thread
/// to finish then waits for the other's last one: 2.5-5% of the pass idle at
/// 10^5 agents on 2 threads, against 0.6-1% with one chunk per task, whose
/// overhead (a few hundred microseconds of work per task) is negligible.
const CHUNK: usize = 512;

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
    /// The state's measures, where an observer asked for them
    /// ([`Observer::wants_summary`]).
    pub summary: Option<&'s StateSummary>,
    /// This state was observed before, as not the last: the pass of the
    /// state after it was given up ([`PassFlags::abandon`]), and the run
    /// ends here after all. Its velocity is that of the step taken from
    /// it (as when it was first observed); a recorder that wrote it then
    /// need not write it again.
    pub repeated: bool,
}

/// The measures of one state (a row of `timeseries.csv`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[non_exhaustive]
pub struct StateSummary {
    /// Step index `n`.
    pub step: u64,
    /// `t_n`.
    pub time: f64,
    /// Largest distance of an agent from the agents' mean (0 for none).
    pub swarm_radius: f64,
    /// Connected components of the sensor-range graph.
    pub components: usize,
    /// Smallest clearance at this state (`None` without obstacles or agents).
    pub min_clearance: Option<f64>,
    /// Smallest distance between two agents at this state (`None` for
    /// fewer than two).
    pub min_agent_distance: Option<f64>,
    /// Agents that have arrived so far.
    pub arrived: usize,
    /// Agents stuck at this state (by the rule of the run's end: slow for
    /// the whole stuck window up to here, and not arrived).
    pub stuck: usize,
    /// Agents that have touched a body so far.
    pub collisions: usize,
    /// Pairs of agents that have come closer than twice their radius so far.
    pub agent_agent: usize,
    /// Mean speed of the agents (the velocity recorded with the state).
    pub mean_speed: f64,
    /// Agents in the swarm at this state (all but the retired): where
    /// none is, the swarm radius and the mean speed have no value.
    pub in_swarm: usize,
}

/// Watches a run from outside: recorders, progress bars, interrupts.
pub trait Observer {
    /// Called at every state; `Break` stops the run after this state.
    fn observe(&mut self, frame: &Frame) -> ControlFlow<()>;

    /// Asked before each state is evaluated, and again once its
    /// velocities are computed (before the rest of its step: RK4's stages
    /// and the move, so that a long step stops at the state whose pass was
    /// under way): `true` makes this state the run's last (observed with
    /// `last` set and the velocity at the state, not that of a step; the
    /// run then stops as interrupted). For interrupts that must record the
    /// state they stop at.
    fn stop_requested(&mut self) -> bool {
        false
    }

    /// Whether the frame of state `step` should carry its
    /// [`StateSummary`] (which costs a pass over the agents and the
    /// components of the sensing graph): no by default.
    fn wants_summary(&mut self, step: u64, last: bool) -> bool {
        let _ = (step, last);
        false
    }

    /// The flags that the run's velocity passes read while they run
    /// ([`PassFlags`]), asked once when the run starts: none by default.
    fn pass_flags(&mut self) -> PassFlags {
        PassFlags::default()
    }
}

/// Flags that the velocity passes of a run read while they run, on every
/// thread, so that an interrupt need not wait for one pass over a huge
/// swarm to end ([`Observer::pass_flags`]). Each is read before every
/// chunk of agents (some hundred microseconds of work), so a pass gives up
/// within that once one is set.
#[derive(Debug, Clone, Default)]
pub struct PassFlags {
    /// Once set, RK4's later stages of the state under way are given up:
    /// the run ends at that state, whose velocities are in, as when
    /// [`Observer::stop_requested`] asks for it once they are.
    pub stop: Option<Arc<AtomicBool>>,
    /// Once set, any pass under way is given up, the state's own pass
    /// too: then nothing of that state is recorded (its arrivals are
    /// undone), and the run ends at the state before it, observed again
    /// as the last ([`Frame::repeated`]) with the velocity of the step
    /// that was taken from it. A run's first state has none before it:
    /// its own pass is not given up. The exact solve of moving bodies at
    /// a new time is given up too ([`FlowField::frozen_at_until`]): at a
    /// state's time as its pass, at a stage's as the stages, and at the
    /// next state's for the move's contacts, where the run ends at the
    /// state it would have moved from (observed again, as above).
    pub abandon: Option<Arc<AtomicBool>>,
}

/// The flags as a pass reads them.
#[derive(Clone, Copy, Default)]
struct Cut<'a> {
    stop: Option<&'a AtomicBool>,
    abandon: Option<&'a AtomicBool>,
}

impl Cut<'_> {
    fn abandoned(&self) -> bool {
        self.abandon.is_some_and(|f| f.load(Ordering::Relaxed))
    }

    fn stopped(&self) -> bool {
        self.abandoned() || self.stop.is_some_and(|f| f.load(Ordering::Relaxed))
    }
}

/// How a state's evaluation ended.
enum Evaluated {
    /// Whole: its velocities, and its step's RK4 stages where asked.
    Whole(StepEvents),
    /// Its velocities are in, its RK4 stages were given up ([`Cut`]).
    StagesGivenUp(StepEvents),
    /// Its own pass was given up: nothing of it was recorded.
    Abandoned,
}

/// The state before the current one, kept while a run can give a pass up
/// ([`PassFlags::abandon`]): what the move changed, and its events.
struct Previous {
    x: Vec<f64>,
    y: Vec<f64>,
    path: Vec<f64>,
    contacts: Vec<u32>,
    events: StepEvents,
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

/// Two observers watching one run, the first first: the run stops when
/// either asks.
pub struct Both<A, B>(pub A, pub B);

impl<A: Observer, B: Observer> Observer for Both<A, B> {
    fn observe(&mut self, frame: &Frame) -> ControlFlow<()> {
        let a = self.0.observe(frame);
        let b = self.1.observe(frame);
        if a.is_break() || b.is_break() {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    }

    fn stop_requested(&mut self) -> bool {
        // Both are asked (an interrupt flag may be read for its side).
        let a = self.0.stop_requested();
        let b = self.1.stop_requested();
        a || b
    }

    fn wants_summary(&mut self, step: u64, last: bool) -> bool {
        let a = self.0.wants_summary(step, last);
        let b = self.1.wants_summary(step, last);
        a || b
    }

    /// Each flag from the first observer that has one.
    fn pass_flags(&mut self) -> PassFlags {
        let (a, b) = (self.0.pass_flags(), self.1.pass_flags());
        PassFlags {
            stop: a.stop.or(b.stop),
            abandon: a.abandon.or(b.abandon),
        }
    }
}

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum StopReason {
    /// All steps were taken.
    Completed,
    /// It was stopped before its end (an observer, or
    /// [`Simulation::finish`] before the last step).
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

/// The events of one state, as [`Simulation::step`] returns them.
#[derive(Debug, Clone, Default, PartialEq)]
#[non_exhaustive]
pub struct StepEvents {
    /// The state's step index `n` (the step went from `t_n` to `t_{n+1}`).
    pub step: u64,
    /// `t_n`.
    pub time: f64,
    /// Agents inside a body at this state, in increasing order; with
    /// solid bodies ([`Contact::Stop`]), those that the move into this
    /// state put back on a body's surface.
    pub inside: Vec<usize>,
    /// Those of `inside` that touched a body for the first time.
    pub first_collisions: Vec<usize>,
    /// Agents that arrived at this state (sink capture or goal line).
    pub arrived: Vec<usize>,
    /// The smallest clearance at this state (`None` without obstacles or agents).
    pub min_clearance: Option<f64>,
    /// The smallest distance between two agents at this state (`None` for
    /// fewer than two).
    pub min_agent_distance: Option<f64>,
    /// Whether the swarm term was on (switching turns it off near obstacles).
    pub swarm_on: bool,
}

/// A simulation: the world, the swarm's state and what the run has seen.
///
/// Step it ([`Simulation::step`]), read and set its state between steps
/// ([`Simulation::positions`], [`Simulation::set_positions`],
/// [`Simulation::set_extra_velocity`]), or run it to the end with
/// observers ([`Simulation::run`]). Both give the same bits: `run` is a
/// loop over the same phases.
pub struct Simulation<F: FlowField + ?Sized = Field> {
    world: World<F>,
    config: SimConfig,
    rng: CounterRng,
    /// The current state's step index `n`.
    step: u64,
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
    /// The control input: an extra velocity per agent.
    extra: Option<(Vec<f64>, Vec<f64>)>,
    recorder: Recorder,
    /// The grid's search radius.
    cell: f64,
    /// Set once the run has ended (its last state evaluated and recorded).
    ended: Option<Outcome>,
    /// Set when a step failed: the state is not usable any more.
    failed: Option<SimError>,
    /// Whether any obstacle moves: then each time evaluated has its own
    /// placed obstacles, index and frozen flow.
    moving: bool,
    /// The index radius of each obstacle (about its centre at any time).
    reach: Vec<f64>,
    /// The last few times' placed obstacles (a state and RK4's stages).
    placed: Vec<Placed>,
    /// The agents that the last move put back on a body's surface.
    contacts: Vec<u32>,
    /// Agents that arrived and left the swarm (`on_arrival = "retire"`;
    /// empty otherwise).
    retired: Vec<bool>,
    /// Whether any agent has retired.
    any_retired: bool,
}

/// The obstacles where they are at one time, their index, and the flow
/// frozen at that time.
struct Placed {
    t: u64,
    obstacles: Vec<Obstacle>,
    index: DiskIndex,
    flow: Option<Arc<dyn FlowField>>,
}

/// How many times' placed obstacles are kept: a state, RK4's two stage
/// times and the next state.
const PLACED_KEPT: usize = 4;

/// The obstacles, their index and the frozen flow at a time: the placed
/// ones, or the world's own where none moves.
fn scene<'a, F: FlowField + ?Sized>(
    world: &'a World<F>,
    index: &'a DiskIndex,
    placed: &'a [Placed],
    slot: Option<usize>,
) -> (&'a [Obstacle], &'a DiskIndex, Option<&'a dyn FlowField>) {
    match slot {
        None => (&world.obstacles, index, None),
        Some(i) => {
            let p = &placed[i];
            (&p.obstacles, &p.index, p.flow.as_deref())
        }
    }
}

/// What a simulation derives from its world: the obstacles' index (each
/// disk as far as anything acting on an agent reaches), and the grid's
/// search radius.
struct Layout {
    index: DiskIndex,
    /// `min_k (index radius_k - body_k)`.
    clearance_exact_below: f64,
    reach: Vec<f64>,
    moving: bool,
    cell: f64,
}

impl Layout {
    fn of<F: FlowField + ?Sized>(world: &World<F>, config: &SimConfig) -> Layout {
        let range = world.swarm.map_or(f64::INFINITY, |s| s.sensor_range);
        let los = world.swarm.is_some_and(|s| !matches!(s.connectivity, Connectivity::All));
        let switch = world.swarm.and_then(|s| s.switching).unwrap_or(0.0);
        let radii: Vec<(Complex64, f64)> = world
            .obstacles
            .iter()
            .zip(&world.repellents)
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
        let clearance_exact_below = world
            .obstacles
            .iter()
            .zip(&radii)
            .map(|(o, (_, r))| r - o.body)
            .fold(f64::INFINITY, f64::min);
        // The grid's search radius: the sensor range (or the collision
        // distance if larger); without a swarm, one chosen from the density.
        let cell = match world.swarm {
            Some(s) => s.sensor_range.max(2.0 * config.agent_radius),
            None if config.agent_radius > 0.0 => 2.0 * config.agent_radius,
            None => f64::NAN,
        };
        Layout {
            index: DiskIndex::new(&radii),
            clearance_exact_below,
            reach: radii.iter().map(|r| r.1).collect(),
            moving: world.obstacles.iter().any(|o| o.moves()),
            cell,
        }
    }
}

struct Rk4Buffers {
    sx: Vec<f64>,
    sy: Vec<f64>,
    ax: Vec<f64>,
    ay: Vec<f64>,
    kx: Vec<f64>,
    ky: Vec<f64>,
}

/// What a side evaluation ([`Simulation::metrics`]) puts back.
struct Saved {
    recorder: Recorder,
    vx: Vec<f64>,
    vy: Vec<f64>,
    frozen: Vec<bool>,
}

impl<F: FlowField + ?Sized> Simulation<F> {
    /// A simulation of `world` from `starts`.
    pub fn new(world: World<F>, config: SimConfig, starts: &[Complex64]) -> Result<Self, SimError> {
        if !(config.dt > 0.0 && config.dt.is_finite()) {
            return Err(SimError::InvalidConfig(format!("dt must be > 0 and finite, got {}", config.dt)));
        }
        world.validate()?;
        if config.record_every == 0 {
            return Err(SimError::InvalidConfig("record_every must be at least 1".into()));
        }
        for (i, z) in starts.iter().enumerate() {
            if !(z.re.is_finite() && z.im.is_finite()) {
                return Err(SimError::InvalidConfig(format!("agent {i} starts at a non-finite position")));
            }
        }
        if starts.len() >= NO_PARTNER as usize {
            return Err(SimError::InvalidConfig(format!(
                "{} agents: at most {} fit",
                starts.len(),
                NO_PARTNER - 1
            )));
        }
        let n = starts.len();
        let Layout {
            index: obstacle_index,
            clearance_exact_below,
            reach,
            moving,
            cell,
        } = Layout::of(&world, &config);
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
            step: 0,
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
            extra: None,
            recorder: Recorder::new(n),
            cell,
            ended: None,
            failed: None,
            moving,
            reach,
            placed: Vec::new(),
            contacts: Vec::new(),
            retired: if config.on_arrival == OnArrival::Retire {
                vec![false; n]
            } else {
                Vec::new()
            },
            any_retired: false,
        })
    }

    /// The obstacles placed at time `t` (`None` where none moves: the
    /// world's own), built once per time and kept for a few.
    ///
    /// `stop` gives an exact solve of moving bodies up
    /// ([`FlowError::Interrupted`] in [`SimError::Flow`], see
    /// [`given_up`]).
    fn place(&mut self, t: f64, stop: Option<&AtomicBool>) -> Result<Option<usize>, SimError> {
        if !self.moving {
            return Ok(None);
        }
        if let Some(i) = self.placed.iter().position(|p| p.t == t.to_bits()) {
            return Ok(Some(i));
        }
        let obstacles: Vec<Obstacle> = self.world.obstacles.iter().map(|o| o.at(t)).collect();
        let disks: Vec<(Complex64, f64)> = obstacles.iter().zip(&self.reach).map(|(o, &r)| (o.center, r)).collect();
        // Bodies at rest (a path's ends) leave the geometry as it was: the
        // frozen flow of the last time serves again (the escape vortex
        // turns with the time each evaluation is given).
        let same = self.placed.last().filter(|p| {
            p.obstacles
                .iter()
                .zip(&obstacles)
                .all(|(a, b)| a.center == b.center && a.velocity == b.velocity)
        });
        let flow = match same {
            Some(p) => p.flow.clone(),
            None => self
                .world
                .flow
                .frozen_at_until(t, stop)
                .map_err(|source| SimError::Flow { time: t, source })?,
        };
        if self.placed.len() >= PLACED_KEPT {
            self.placed.remove(0);
        }
        self.placed.push(Placed {
            t: t.to_bits(),
            obstacles,
            index: DiskIndex::new(&disks),
            flow,
        });
        Ok(Some(self.placed.len() - 1))
    }

    /// The world.
    pub fn world(&self) -> &World<F> {
        &self.world
    }

    /// The run's numbers.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The number of agents.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether there are no agents.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// The current state's step index `n`.
    pub fn step_index(&self) -> u64 {
        self.step
    }

    /// The current state's time `t_n = n dt`.
    pub fn time(&self) -> f64 {
        self.step as f64 * self.config.dt
    }

    /// Whether the run is over: every step taken, ended by
    /// [`Simulation::run`] or [`Simulation::finish`], or failed (a
    /// non-finite velocity). A finished simulation takes no more steps.
    pub fn is_finished(&self) -> bool {
        self.ended.is_some() || self.failed.is_some() || self.step >= self.config.steps
    }

    /// The error that ended the run, if a step failed.
    pub fn failure(&self) -> Option<&SimError> {
        self.failed.as_ref()
    }

    /// The positions `(x, y)` of the current state, in agent order.
    pub fn positions(&self) -> (&[f64], &[f64]) {
        (&self.x, &self.y)
    }

    /// The velocities `(vx, vy)` of the last evaluation: after
    /// [`Simulation::step`], the velocity that step moved with (eq. 12 plus
    /// the extra velocity; RK4's average); zero before the first step;
    /// after the run's end, the velocity at its last state.
    pub fn velocities(&self) -> (&[f64], &[f64]) {
        (&self.vx, &self.vy)
    }

    /// Which agents are frozen (captured by a sink: velocity 0 from then on).
    pub fn frozen(&self) -> &[bool] {
        &self.frozen
    }

    /// The step at which each agent arrived (sink capture or goal line),
    /// `None` for those that have not.
    pub fn arrival_steps(&self) -> &[Option<u64>] {
        &self.recorder.arrival
    }

    /// Whether each agent has been inside a body at some state so far.
    pub fn collided(&self) -> Vec<bool> {
        self.recorder.collided_first.iter().map(Option::is_some).collect()
    }

    /// The random stream of the run (keyed by seed, agent and step).
    pub fn rng(&self) -> &CounterRng {
        &self.rng
    }

    /// Moves the agents to `(x, y)` (agent order, finite) before the next
    /// step. The path lengths count only the steps' own moves.
    pub fn set_positions(&mut self, x: &[f64], y: &[f64]) -> Result<(), SimError> {
        self.check_lengths("positions", x.len(), y.len())?;
        check_finite_input("position", x, y)?;
        self.x.copy_from_slice(x);
        self.y.copy_from_slice(y);
        // The last move's contacts were of the old positions.
        self.contacts.clear();
        Ok(())
    }

    /// Freezes an agent (velocity 0 from then on, as a captured one) or
    /// frees it.
    pub fn set_frozen(&mut self, agent: usize, frozen: bool) -> Result<(), SimError> {
        let n = self.x.len();
        let slot = self
            .frozen
            .get_mut(agent)
            .ok_or_else(|| SimError::InvalidConfig(format!("agent {agent}: there are {n} agents")))?;
        *slot = frozen;
        Ok(())
    }

    /// The control input: an extra velocity `(ux, uy)` for each agent,
    /// added to eq. 12 at every evaluation until it is changed (`None`
    /// removes it). It is part of the right-hand side, so RK4 adds it at
    /// each stage; frozen agents ignore it. Values must be finite.
    pub fn set_extra_velocity(&mut self, extra: Option<(&[f64], &[f64])>) -> Result<(), SimError> {
        match extra {
            None => self.extra = None,
            Some((ux, uy)) => {
                self.check_lengths("extra velocities", ux.len(), uy.len())?;
                check_finite_input("extra velocity", ux, uy)?;
                match &mut self.extra {
                    Some((a, b)) => {
                        a.copy_from_slice(ux);
                        b.copy_from_slice(uy);
                    }
                    None => self.extra = Some((ux.to_vec(), uy.to_vec())),
                }
            }
        }
        Ok(())
    }

    /// Adds an agent at `z` to the current state (a robot that joins the
    /// swarm between steps); returns its index, the last. It starts with
    /// velocity 0 and nothing recorded; the run's metrics count it from
    /// here. An extra velocity in force gets a 0 for it.
    pub fn add_agent(&mut self, z: Complex64) -> Result<usize, SimError> {
        self.check_open()?;
        if !(z.re.is_finite() && z.im.is_finite()) {
            return Err(SimError::InvalidConfig("an added agent must start at a finite position".into()));
        }
        let n = self.x.len();
        if n + 1 >= NO_PARTNER as usize {
            return Err(SimError::InvalidConfig(format!("{} agents: at most {} fit", n + 1, NO_PARTNER - 1)));
        }
        self.x.push(z.re);
        self.y.push(z.im);
        for v in [&mut self.vx, &mut self.vy, &mut self.svx, &mut self.svy] {
            v.push(0.0);
        }
        self.frozen.push(false);
        self.partner.push(NO_PARTNER);
        self.spartner.push(NO_PARTNER);
        if let Some(rk) = &mut self.rk {
            for v in [&mut rk.sx, &mut rk.sy, &mut rk.ax, &mut rk.ay, &mut rk.kx, &mut rk.ky] {
                v.push(0.0);
            }
        }
        if let Some((ux, uy)) = &mut self.extra {
            ux.push(0.0);
            uy.push(0.0);
        }
        if self.config.on_arrival == OnArrival::Retire {
            self.retired.push(false);
        }
        self.recorder.add_agent();
        Ok(n)
    }

    /// Replaces the world between steps (an obstacle dragged elsewhere, a
    /// law changed): the next step moves the agents in the new one. The
    /// world's obstacles are indexed again and the moving bodies' cache
    /// emptied; what the run has recorded stays. Agents that the new
    /// bodies cover count as inside at the next state (with solid bodies,
    /// the move out of it puts them on the surface).
    pub fn set_world(&mut self, world: World<F>) -> Result<(), SimError> {
        if let Some(e) = &self.failed {
            return Err(e.clone());
        }
        world.validate()?;
        let layout = Layout::of(&world, &self.config);
        self.world = world;
        self.obstacle_index = layout.index;
        self.clearance_exact_below = layout.clearance_exact_below;
        self.reach = layout.reach;
        self.moving = layout.moving;
        self.cell = layout.cell;
        self.placed.clear();
        self.contacts.clear();
        Ok(())
    }

    /// One step, as [`Simulation::step`], with the measures of the state it
    /// started from (a row of the time series; a viewer's charts).
    pub fn step_summarized(&mut self) -> Result<(StepEvents, StateSummary), SimError> {
        let (events, summary) = self.step_measured(true)?;
        Ok((events, summary.unwrap_or_default()))
    }

    /// The extra velocity in force, if any.
    pub fn extra_velocity(&self) -> Option<(&[f64], &[f64])> {
        self.extra.as_ref().map(|(a, b)| (&a[..], &b[..]))
    }

    fn check_lengths(&self, what: &str, a: usize, b: usize) -> Result<(), SimError> {
        let n = self.x.len();
        if a != n || b != n {
            return Err(SimError::InvalidConfig(format!("{what}: {a} and {b} values for {n} agents")));
        }
        Ok(())
    }

    /// Whether another step can be taken.
    fn check_open(&self) -> Result<(), SimError> {
        if let Some(e) = &self.failed {
            return Err(e.clone());
        }
        if self.ended.is_some() || self.step >= self.config.steps {
            return Err(SimError::Finished { step: self.step });
        }
        Ok(())
    }

    /// One step from the current state `t_n` to `t_{n+1}`: the state's
    /// events are recorded (and returned), its velocities computed, and
    /// the agents moved. Fails at the run's end ([`SimError::Finished`])
    /// and on a non-finite velocity, after which the simulation takes no
    /// more steps.
    pub fn step(&mut self) -> Result<StepEvents, SimError> {
        self.step_measured(false).map(|(events, _)| events)
    }

    /// One step; with `measure`, the measures of the state it starts from.
    fn step_measured(&mut self, measure: bool) -> Result<(StepEvents, Option<StateSummary>), SimError> {
        self.check_open()?;
        let events = self.evaluate(true).inspect_err(|e| self.failed = Some(e.clone()))?;
        self.settle();
        let summary = measure.then(|| self.summary(&events));
        self.advance(None, None).inspect_err(|e| self.failed = Some(e.clone()))?;
        Ok((events, summary))
    }

    /// Runs from the current state to the end, or until an observer stops
    /// it, then evaluates the last state (observed with `last` set) and
    /// returns the outcome; the simulation is then finished.
    pub fn run(&mut self, observer: &mut dyn Observer) -> Result<Outcome, SimError> {
        if let Some(e) = &self.failed {
            return Err(e.clone());
        }
        if self.ended.is_some() {
            return Err(SimError::Finished { step: self.step });
        }
        let total = self.config.steps;
        let flags = observer.pass_flags();
        let mut previous: Option<Previous> = None;
        let stop = loop {
            let last = self.step >= total;
            let mut stop_now = !last && observer.stop_requested();
            let go_on = !last && !stop_now;
            let cut = Cut {
                stop: flags.stop.as_deref(),
                abandon: flags.abandon.as_deref(),
            };
            // Asked again once the state's velocities are in: a long step
            // stops here, without its RK4 stages and its move.
            let evaluated = self
                .evaluate_then(
                    || {
                        if go_on {
                            stop_now = observer.stop_requested();
                        }
                        go_on && !stop_now
                    },
                    cut,
                    previous.is_some(),
                )
                .inspect_err(|e| self.failed = Some(e.clone()))?;
            let events = match evaluated {
                Evaluated::Whole(events) => events,
                Evaluated::StagesGivenUp(events) => {
                    stop_now = true;
                    events
                }
                Evaluated::Abandoned => {
                    // Back to the state before (whole, observed already),
                    // which is the run's last after all.
                    // (A pass is given up only with a state before it.)
                    debug_assert!(previous.is_some());
                    let events = match previous.take() {
                        Some(p) => {
                            self.x = p.x;
                            self.y = p.y;
                            self.recorder.path = p.path;
                            self.contacts = p.contacts;
                            self.step -= 1;
                            self.recorder.last_step = self.step;
                            p.events
                        }
                        None => StepEvents::default(),
                    };
                    self.observe_again(observer, &events);
                    break StopReason::Interrupted;
                }
            };
            self.settle();
            let summary = observer.wants_summary(self.step, last || stop_now).then(|| self.summary(&events));
            let flow = observer.observe(&self.frame(last || stop_now, summary.as_ref()));
            if stop_now || (flow.is_break() && !last) {
                break StopReason::Interrupted;
            }
            if last {
                break StopReason::Completed;
            }
            if flags.abandon.is_some() {
                // The move keeps what it changes: the state is kept whole.
                previous
                    .get_or_insert_with(|| Previous {
                        x: Vec::new(),
                        y: Vec::new(),
                        path: Vec::new(),
                        contacts: Vec::new(),
                        events: StepEvents::default(),
                    })
                    .events = events;
            }
            let moved = self
                .advance(previous.as_mut(), flags.abandon.as_deref())
                .inspect_err(|e| self.failed = Some(e.clone()))?;
            if !moved {
                // Placing the bodies for the move was given up: the state
                // just observed is the last after all.
                let events = previous.take().map(|p| p.events).unwrap_or_default();
                self.observe_again(observer, &events);
                break StopReason::Interrupted;
            }
        };
        Ok(self.end(stop))
    }

    /// The current state, observed already, observed again as the last
    /// ([`Frame::repeated`]); `events` are its own.
    fn observe_again(&mut self, observer: &mut dyn Observer, events: &StepEvents) {
        let summary = observer.wants_summary(self.step, true).then(|| self.summary(events));
        let mut frame = self.frame(true, summary.as_ref());
        frame.repeated = true;
        let _ = observer.observe(&frame);
    }

    /// Ends the run at the current state: evaluates it as the last
    /// (events, the velocity at it), and returns the outcome (complete
    /// when every step was taken). Called again, the same outcome.
    pub fn finish(&mut self) -> Result<Outcome, SimError> {
        if let Some(o) = &self.ended {
            return Ok(o.clone());
        }
        if let Some(e) = &self.failed {
            return Err(e.clone());
        }
        self.evaluate(false).inspect_err(|e| self.failed = Some(e.clone()))?;
        self.settle();
        let stop = if self.step >= self.config.steps {
            StopReason::Completed
        } else {
            StopReason::Interrupted
        };
        Ok(self.end(stop))
    }

    /// The metrics of the run so far, the current state taken as its last
    /// (as an interrupted run's: `complete` once every step was taken). The
    /// simulation is left as it was: stepping goes on from the same state.
    pub fn metrics(&mut self) -> Result<Metrics, SimError> {
        if let Some(o) = &self.ended {
            return Ok(o.metrics.clone());
        }
        if let Some(e) = &self.failed {
            return Err(e.clone());
        }
        let saved = Saved {
            recorder: self.recorder.clone(),
            vx: self.vx.clone(),
            vy: self.vy.clone(),
            frozen: self.frozen.clone(),
        };
        let result = self.evaluate(false).map(|_| {
            self.settle();
            let complete = self.step >= self.config.steps;
            let components = self.components();
            self.recorder_metrics(complete, components)
        });
        self.recorder = saved.recorder;
        self.vx = saved.vx;
        self.vy = saved.vy;
        self.frozen = saved.frozen;
        result
    }

    /// The current state as observers see it.
    fn frame<'s>(&'s self, last: bool, summary: Option<&'s StateSummary>) -> Frame<'s> {
        Frame {
            step: self.step,
            time: self.time(),
            last,
            x: &self.x,
            y: &self.y,
            vx: &self.vx,
            vy: &self.vy,
            summary,
            repeated: false,
        }
    }

    /// The measures of the current state, evaluated and settled, whose
    /// events are `events`.
    fn summary(&mut self, events: &StepEvents) -> StateSummary {
        let step = self.step;
        let w = self.config.stuck_window;
        let rec = &self.recorder;
        let stuck = (0..self.x.len()).filter(|&i| rec.stuck(i, step, w)).count();
        let gone = |i: usize| self.any_retired && self.retired[i];
        // Fixed chunks summed in order: independent of the thread count.
        let sums: Vec<(f64, usize)> = self
            .vx
            .par_chunks(CHUNK)
            .zip(self.vy.par_chunks(CHUNK))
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
        StateSummary {
            step,
            time: self.time(),
            swarm_radius: self.recorder.final_radius,
            components: self.components(),
            min_clearance: finite(events.min_clearance),
            min_agent_distance: finite(events.min_agent_distance),
            arrived: self.recorder.arrival.iter().filter(|a| a.is_some()).count(),
            stuck,
            collisions: self.recorder.collided_first.iter().filter(|c| c.is_some()).count(),
            agent_agent: self.recorder.pair_count,
            mean_speed: if counted == 0 { 0.0 } else { speed / counted as f64 },
            in_swarm: counted,
        }
    }

    fn recorder_metrics(&self, complete: bool, components: usize) -> Metrics {
        let cfg = &self.config;
        self.recorder
            .metrics(cfg.dt, cfg.stuck_window, !self.world.obstacles.is_empty(), complete, components)
    }

    /// The end of the run: its metrics, kept.
    fn end(&mut self, stop: StopReason) -> Outcome {
        let components = self.components();
        let outcome = Outcome {
            stop,
            metrics: self.recorder_metrics(stop == StopReason::Completed, components),
            x: self.x.clone(),
            y: self.y.clone(),
        };
        self.ended = Some(outcome.clone());
        outcome
    }

    /// Phases 1-4 at the current state, up to the chokepoint: arrivals,
    /// switching, the velocity pass with the state's events (recorded),
    /// the control input, RK4's stages when `take_step`, the NaN check.
    fn evaluate(&mut self, take_step: bool) -> Result<StepEvents, SimError> {
        match self.evaluate_then(|| take_step, Cut::default(), false)? {
            Evaluated::Whole(events) | Evaluated::StagesGivenUp(events) => Ok(events),
            // Not without flags (`Cut::default()`): no pass is given up.
            Evaluated::Abandoned => Err(SimError::Finished { step: self.step }),
        }
    }

    /// [`Simulation::evaluate`], with whether to take the step (RK4's
    /// stages) asked once the state's velocities are in; `cut` gives RK4's
    /// stages up, and the state's own pass too where `own_pass` allows.
    fn evaluate_then(&mut self, take_step: impl FnOnce() -> bool, cut: Cut, own_pass: bool) -> Result<Evaluated, SimError> {
        let n = self.x.len();
        let cfg = self.config;
        let step = self.step;
        let t = step as f64 * cfg.dt;
        let last_step = std::mem::replace(&mut self.recorder.last_step, step);
        let any_retired = self.any_retired;
        // 1. Arrivals.
        let arriving = self.world.goal.is_some() || self.world.sinks.iter().any(|s| s.capture > 0.0);
        let retire = cfg.on_arrival == OnArrival::Retire;
        let mut arrived = Vec::new();
        // What the arrivals changed (agent, frozen, arrival before), to be
        // undone if this state's pass is given up.
        let mut undo: Vec<(u32, bool, Option<u64>)> = Vec::new();
        if arriving {
            // Agent by agent, in parallel.
            let (world, xs, ys) = (&self.world, &self.x, &self.y);
            let changed: Vec<Vec<(u32, bool, Option<u64>)>> = self
                .frozen
                .par_chunks_mut(CHUNK)
                .zip(self.recorder.arrival.par_chunks_mut(CHUNK))
                .enumerate()
                .map(|(c, (frozen, arrival))| {
                    let mut changed = Vec::new();
                    for k in 0..frozen.len() {
                        if arrival[k].is_some() && (frozen[k] || world.goal.is_none()) {
                            continue;
                        }
                        let i = c * CHUNK + k;
                        let z = Complex64::new(xs[i], ys[i]);
                        let before = (frozen[k], arrival[k]);
                        if world.sinks.iter().any(|s| s.captures(z)) {
                            frozen[k] = true;
                            arrival[k].get_or_insert(step);
                        } else if world.goal.is_some_and(|g| g.reached(z)) {
                            arrival[k].get_or_insert(step);
                            // A retired agent stops where it arrived.
                            frozen[k] |= retire;
                        }
                        if (frozen[k], arrival[k]) != before {
                            changed.push((i as u32, before.0, before.1));
                        }
                    }
                    changed
                })
                .collect();
            if own_pass {
                undo = changed.concat();
            }
            arrived = (0..n).filter(|&i| self.recorder.arrival[i] == Some(step)).collect();
            if retire {
                for &i in &arrived {
                    self.retired[i] = true;
                    self.any_retired = true;
                }
            }
        }
        // Agents freeze only here: one look for the whole step.
        let any_frozen = self.frozen.contains(&true);
        let abandon = if own_pass { cut.abandon } else { None };
        // Given up: the state's arrivals undone, nothing else of it
        // recorded (its velocities are not scattered).
        let undo_state = |sim: &mut Self, undo: Vec<(u32, bool, Option<u64>)>, arrived: &[usize]| {
            for (i, frozen, arrival) in undo {
                sim.frozen[i as usize] = frozen;
                sim.recorder.arrival[i as usize] = arrival;
            }
            if retire {
                for &i in arrived {
                    sim.retired[i] = false;
                }
            }
            sim.any_retired = any_retired;
            sim.recorder.last_step = last_step;
            Ok(Evaluated::Abandoned)
        };
        let slot = match self.place(t, abandon) {
            Ok(slot) => slot,
            Err(e) if given_up(&e) => return undo_state(self, undo, &arrived),
            Err(e) => return Err(e),
        };
        let retired = self.any_retired.then_some(&self.retired[..]);
        let (obstacles, index, frozen_flow) = scene(&self.world, &self.obstacle_index, &self.placed, slot);
        let swarm_on = match self.world.swarm.and_then(|s| s.switching) {
            Some(d) => match retired {
                None => !switching::any_near(&self.x, &self.y, obstacles, d),
                Some(r) => {
                    let (x, y) = active(&self.x, &self.y, r);
                    !switching::any_near(&x, &y, obstacles, d)
                }
            },
            None => true,
        };
        // 2. Grid and the velocity pass with events.
        self.grid.build(&self.x, &self.y, self.cell);
        if let Some(r) = retired {
            self.grid.hide(r);
        }
        let events = {
            let pass = Pass {
                world: &self.world,
                obstacles,
                frozen_flow,
                t,
                x: &self.x,
                y: &self.y,
                frozen: &self.frozen,
                any_frozen,
                grid: &self.grid,
                index,
                swarm_on,
                agent_radius: cfg.agent_radius,
                retired,
            };
            let rng = &self.rng;
            let random = self.world.swarm.is_some_and(|s| s.connectivity == Connectivity::Random);
            let order = self.grid.order();
            // Agents in cell order: neighbours and obstacles stay in cache.
            let chunks: Vec<Option<ChunkEvents>> = self
                .svx
                .par_chunks_mut(CHUNK)
                .zip(self.svy.par_chunks_mut(CHUNK))
                .zip(self.spartner.par_chunks_mut(CHUNK))
                .enumerate()
                .with_max_len(1)
                .map(|(c, ((vx, vy), partner))| {
                    if abandon.is_some_and(|f| f.load(Ordering::Relaxed)) {
                        return None;
                    }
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
                    Some(ev)
                })
                .collect();
            let Some(chunks) = chunks.into_iter().collect::<Option<Vec<ChunkEvents>>>() else {
                return undo_state(self, undo, &arrived);
            };
            let (svx, svy, spartner) = (&self.svx, &self.svy, &self.spartner);
            gather(self.grid.slots(), &mut self.vx, svx);
            gather(self.grid.slots(), &mut self.vy, svy);
            if random {
                gather(self.grid.slots(), &mut self.partner, spartner);
            }
            chunks
        };
        let mut events = events;
        let rec = &mut self.recorder;
        rec.add_pairs(&mut events.iter_mut().map(|e| &mut e.pairs).collect::<Vec<_>>());
        let mut state_clear = f64::INFINITY;
        let mut state_pair = f64::INFINITY;
        let mut inside = Vec::new();
        let mut first_collisions = Vec::new();
        for ev in &events {
            state_clear = state_clear.min(ev.min_clearance);
            state_pair = state_pair.min(ev.min_pair);
            for &i in &ev.inside {
                let i = i as usize;
                inside.push(i);
                if rec.collided_first[i].is_none() {
                    rec.collided_first[i] = Some((step, self.x[i], self.y[i]));
                    first_collisions.push(i);
                }
            }
        }
        drop(events);
        // Agents the move put back on a surface (solid bodies): they
        // touched a body on the way to this state.
        for &i in &self.contacts {
            let i = i as usize;
            if !inside.contains(&i) {
                inside.push(i);
            }
            if rec.collided_first[i].is_none() {
                rec.collided_first[i] = Some((step, self.x[i], self.y[i]));
                first_collisions.push(i);
            }
        }
        inside.sort_unstable();
        first_collisions.sort_unstable();
        if !obstacles.is_empty() && !(state_clear <= self.clearance_exact_below) {
            state_clear = full_clearance(&self.x, &self.y, obstacles, retired);
        }
        if !self.contacts.is_empty() {
            // On the surface: clearance 0 (the nudge past round-off aside).
            state_clear = state_clear.min(0.0);
        }
        if n > 1 && !(state_pair <= self.grid.search_radius()) {
            state_pair = self.full_min_pair();
        }
        let rec = &mut self.recorder;
        rec.min_clearance = rec.min_clearance.min(state_clear);
        rec.min_pair = rec.min_pair.min(state_pair);
        // The control input, part of the velocity at the state.
        if let Some((ux, uy)) = &self.extra {
            add_extra(&mut self.vx, &mut self.vy, ux, uy, &self.frozen);
        }
        // 3. RK4 stages. Asked first, for Euler too: a `false` from the
        // run's own question ends it at this state.
        let mut stages_given_up = false;
        if take_step() && self.rk.is_some() {
            stages_given_up = !self.rk4_stages(t, swarm_on, any_frozen, self.cell, step, cut)?;
        }
        // 4. The chokepoint.
        self.check_finite(step, t)?;
        let events = StepEvents {
            step,
            time: t,
            inside,
            first_collisions,
            arrived,
            min_clearance: (!self.world.obstacles.is_empty() && n > 0).then_some(state_clear),
            min_agent_distance: (n > 1).then_some(state_pair),
            swarm_on,
        };
        Ok(if stages_given_up {
            Evaluated::StagesGivenUp(events)
        } else {
            Evaluated::Whole(events)
        })
    }

    /// After the state is observed: stuck tracking and the swarm radius.
    /// Near a moving body (within its repellent's reach, 1.5 radii without
    /// one) an agent's speed is taken relative to the body's.
    fn settle(&mut self) {
        let step = self.step;
        // Squares where they cannot underflow or overflow; `hypot` past that.
        let s = self.config.stuck_speed;
        let squares = (1e-150..=1e150).contains(&s);
        let t = step as f64 * self.config.dt;
        // The moving bodies at this state: centre, reach, velocity.
        let riders: Vec<(Complex64, f64, Complex64)> = if self.moving {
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
        let (xs, ys) = (&self.x, &self.y);
        self.recorder
            .slow_since
            .par_chunks_mut(CHUNK)
            .zip(self.vx.par_chunks(CHUNK))
            .zip(self.vy.par_chunks(CHUNK))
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
    }

    /// The move: `x += dt v`, and the path lengths; then, with solid
    /// bodies, the agents inside a body where it is at `t_{n+1}` are put
    /// back on its surface.
    ///
    /// With `keep`, the state moved from is left there (its positions,
    /// path lengths and contacts): the move writes the new numbers into
    /// `keep`'s buffers and swaps them in, as cheap as moving in place.
    /// False when `stop` gave up placing the bodies at `t_{n+1}` (an exact
    /// solve of moving bodies): then nothing moved.
    fn advance(&mut self, keep: Option<&mut Previous>, stop: Option<&AtomicBool>) -> Result<bool, SimError> {
        let dt = self.config.dt;
        // The bodies where they are at `t_{n+1}`, for the contacts.
        let contact = if self.config.contact == Contact::Stop && !self.world.obstacles.is_empty() {
            match self.place((self.step + 1) as f64 * dt, stop) {
                Ok(slot) => Some(slot),
                Err(e) if given_up(&e) => return Ok(false),
                Err(e) => return Err(e),
            }
        } else {
            None
        };
        let moved = |x: f64, y: f64, path: f64, vx: f64, vy: f64| {
            let (dx, dy) = (dt * vx, dt * vy);
            // The square root of the squares where they neither overflow
            // nor lose digits below the normal range; `hypot` (slower)
            // past that.
            let d2 = dx * dx + dy * dy;
            let d = if d2 < 1e300 && !(d2 < 1e-290 && d2 > 0.0) {
                d2.sqrt()
            } else {
                dx.hypot(dy)
            };
            (x + dx, y + dy, path + d)
        };
        let (vx, vy) = (&self.vx, &self.vy);
        match keep {
            None => self
                .x
                .par_chunks_mut(CHUNK)
                .zip(self.y.par_chunks_mut(CHUNK))
                .zip(self.recorder.path.par_chunks_mut(CHUNK))
                .zip(vx.par_chunks(CHUNK).zip(vy.par_chunks(CHUNK)))
                .for_each(|(((x, y), path), (vx, vy))| {
                    for k in 0..x.len() {
                        (x[k], y[k], path[k]) = moved(x[k], y[k], path[k], vx[k], vy[k]);
                    }
                }),
            Some(p) => {
                let n = self.x.len();
                for buffer in [&mut p.x, &mut p.y, &mut p.path] {
                    buffer.resize(n, 0.0);
                }
                let (x, y, path) = (&self.x, &self.y, &self.recorder.path);
                p.x.par_chunks_mut(CHUNK)
                    .zip(p.y.par_chunks_mut(CHUNK))
                    .zip(p.path.par_chunks_mut(CHUNK))
                    .enumerate()
                    .for_each(|(c, ((nx, ny), npath))| {
                        for k in 0..nx.len() {
                            let i = c * CHUNK + k;
                            (nx[k], ny[k], npath[k]) = moved(x[i], y[i], path[i], vx[i], vy[i]);
                        }
                    });
                std::mem::swap(&mut self.x, &mut p.x);
                std::mem::swap(&mut self.y, &mut p.y);
                std::mem::swap(&mut self.recorder.path, &mut p.path);
                std::mem::swap(&mut self.contacts, &mut p.contacts);
            }
        }
        self.step += 1;
        self.contacts.clear();
        if let Some(slot) = contact {
            let (obstacles, index, _) = scene(&self.world, &self.obstacle_index, &self.placed, slot);
            let hits: Vec<Vec<u32>> = self
                .x
                .par_chunks_mut(CHUNK)
                .zip(self.y.par_chunks_mut(CHUNK))
                .enumerate()
                .map(|(c, (x, y))| {
                    let mut hit = Vec::new();
                    for k in 0..x.len() {
                        let z = Complex64::new(x[k], y[k]);
                        for &j in index.near(z) {
                            let o = &obstacles[j as usize];
                            // The pass's own test for "inside".
                            let (px, py) = (o.center.re - x[k], o.center.im - y[k]);
                            if px * px + py * py < o.body * o.body {
                                let p = onto_surface(z, o.center, o.body);
                                x[k] = p.re;
                                y[k] = p.im;
                                hit.push((c * CHUNK + k) as u32);
                                break;
                            }
                        }
                    }
                    hit
                })
                .collect();
            self.contacts = hits.concat();
        }
        Ok(true)
    }

    /// RK4's three further stages, `vx, vy` then the step's velocity;
    /// false when `cut` gave them up (`vx, vy` still the state's own).
    fn rk4_stages(&mut self, t: f64, swarm_on: bool, any_frozen: bool, cell: f64, step: u64, cut: Cut) -> Result<bool, SimError> {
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
            let ts = t + c * dt;
            if cut.stopped() {
                self.rk = Some(rk);
                return Ok(false);
            }
            let slot = match self.place(ts, cut.stop.or(cut.abandon)) {
                Ok(slot) => slot,
                Err(e) if given_up(&e) => {
                    self.rk = Some(rk);
                    return Ok(false);
                }
                Err(e) => {
                    self.rk = Some(rk);
                    return Err(e);
                }
            };
            let retired = self.any_retired.then_some(&self.retired[..]);
            if let Some(r) = retired {
                self.grid.hide(r);
            }
            let (obstacles, index, frozen_flow) = scene(&self.world, &self.obstacle_index, &self.placed, slot);
            let pass = Pass {
                world: &self.world,
                obstacles,
                frozen_flow,
                t: ts,
                x: &rk.sx,
                y: &rk.sy,
                frozen: &self.frozen,
                any_frozen,
                grid: &self.grid,
                index,
                swarm_on,
                agent_radius: 0.0,
                retired,
            };
            let partners = &self.partner;
            let order = self.grid.order();
            let given_up = AtomicBool::new(false);
            self.svx
                .par_chunks_mut(CHUNK)
                .zip(self.svy.par_chunks_mut(CHUNK))
                .enumerate()
                .with_max_len(1)
                .for_each(|(ci, (kx, ky))| {
                    if cut.stopped() {
                        given_up.store(true, Ordering::Relaxed);
                        return;
                    }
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
            if given_up.into_inner() {
                self.rk = Some(rk);
                return Ok(false);
            }
            gather(self.grid.slots(), &mut rk.kx, &self.svx);
            gather(self.grid.slots(), &mut rk.ky, &self.svy);
            if let Some((ux, uy)) = &self.extra {
                add_extra(&mut rk.kx, &mut rk.ky, ux, uy, &self.frozen);
            }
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
        Ok(true)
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
            || self.world.obstacles.iter().any(|o| (z - o.center_at(t)).norm() < 1e-6 * o.radius);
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

    /// The positions of the agents in the swarm (all but the retired).
    fn in_swarm(&self) -> (Cow<'_, [f64]>, Cow<'_, [f64]>) {
        in_swarm(&self.x, &self.y, self.any_retired.then_some(&self.retired[..]))
    }

    fn full_min_pair(&self) -> f64 {
        let (x, y) = self.in_swarm();
        let n = x.len();
        (0..n)
            .into_par_iter()
            .map(|i| {
                let mut m = f64::INFINITY;
                for j in (i + 1)..n {
                    let d = ((x[i] - x[j]).powi(2) + (y[i] - y[j]).powi(2)).sqrt();
                    m = m.min(d);
                }
                m
            })
            .reduce(|| f64::INFINITY, f64::min)
    }

    fn swarm_radius(&self) -> f64 {
        let (x, y) = self.in_swarm();
        swarm_radius(&x, &y)
    }

    fn components(&mut self) -> usize {
        let range = self.world.swarm.map_or(f64::INFINITY, |s| s.sensor_range);
        let (x, y) = in_swarm(&self.x, &self.y, self.any_retired.then_some(&self.retired[..]));
        if x.is_empty() {
            return 0;
        }
        if !range.is_finite() {
            return 1;
        }
        self.grid.build(&x, &y, range);
        self.grid.components(range)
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
fn active(x: &[f64], y: &[f64], retired: &[bool]) -> (Vec<f64>, Vec<f64>) {
    let keep = |i: &usize| !retired[*i];
    (
        (0..x.len()).filter(keep).map(|i| x[i]).collect(),
        (0..y.len()).filter(keep).map(|i| y[i]).collect(),
    )
}

/// The largest distance of an agent from the agents' mean (0 for none).
fn swarm_radius(x: &[f64], y: &[f64]) -> f64 {
    {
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
        let (mx, my) = (sx / n as f64, sy / n as f64);
        x.par_iter()
            .zip(y.par_iter())
            .map(|(&x, &y)| ((x - mx).powi(2) + (y - my).powi(2)).sqrt())
            .reduce(|| 0.0, f64::max)
    }
}

/// The smallest clearance of any agent to any of `obstacles`.
fn full_clearance(x: &[f64], y: &[f64], obstacles: &[Obstacle], retired: Option<&[bool]>) -> f64 {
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
fn onto_surface(z: Complex64, b: Complex64, body: f64) -> Complex64 {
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
/// Whether a failure is a solve given up on purpose ([`PassFlags::abandon`]).
fn given_up(e: &SimError) -> bool {
    matches!(
        e,
        SimError::Flow {
            source: crate::error::FlowError::Interrupted,
            ..
        }
    )
}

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

/// `v += u` for every agent that is not frozen, in parallel.
fn add_extra(vx: &mut [f64], vy: &mut [f64], ux: &[f64], uy: &[f64], frozen: &[bool]) {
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

/// Refuses a non-finite value of a user's input, naming the agent.
fn check_finite_input(what: &str, x: &[f64], y: &[f64]) -> Result<(), SimError> {
    match x.iter().zip(y).position(|(a, b)| !(a.is_finite() && b.is_finite())) {
        Some(i) => Err(SimError::InvalidConfig(format!(
            "agent {i}: {what} ({}, {}) is not finite",
            x[i], y[i]
        ))),
        None => Ok(()),
    }
}
