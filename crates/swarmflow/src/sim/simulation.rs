//! The simulation: the world, the swarm's state and what the run has seen,
//! with the public API to step it, read it and set it between steps. The
//! step itself, phase by phase, is `step`; the measures of a state are
//! `measure`.

use super::config::{OnArrival, SimConfig};
use super::dynamics::{Dynamics, Point, TrackingStage};
use super::metrics::Recorder;
use super::observer::{Outcome, StepEvents};
use super::pass::{LanePass, NO_PARTNER, PassWork, VelocityPass};
use super::rng::CounterRng;
use super::scene::Scene;
use super::state::SwarmState;
use super::world::World;
use crate::error::SimError;
use crate::flow::{Field, FlowField};
use num_complex::Complex64;

/// A simulation: the world, the swarm's state and what the run has seen.
///
/// Step it ([`Simulation::step`]), read and set its state between steps
/// ([`Simulation::positions`], [`Simulation::set_positions`],
/// [`Simulation::set_extra_velocity`]), or run it to the end with
/// observers ([`Simulation::run`]). Both give the same bits: `run` is a
/// loop over the same step.
///
/// Its parts: the robots' [`Dynamics`] (points unless
/// [`Simulation::with_dynamics`] says otherwise), the integrator
/// ([`SimConfig::integrator`]), and the [`VelocityPass`] that computes the
/// commands ([`LanePass`] unless [`Simulation::with_pass`]).
pub struct Simulation<F: FlowField + ?Sized = Field> {
    pub(super) world: World<F>,
    pub(super) config: SimConfig,
    pub(super) rng: CounterRng,
    pub(super) dynamics: Box<dyn Dynamics>,
    pub(super) pass: Box<dyn VelocityPass<F>>,
    /// The current state's step index `n`.
    pub(super) step: u64,
    /// The current state.
    pub(super) state: SwarmState,
    /// The rate of the last evaluation: after a step, the one it moved
    /// with (RK4's average); its positions' channels are the recorded
    /// (body) velocity.
    pub(super) rate: SwarmState,
    pub(super) frozen: Vec<bool>,
    pub(super) partner: Vec<u32>,
    /// The pass's working space (the neighbour grid).
    pub(super) work: PassWork,
    /// The integrator's working space.
    pub(super) stages: StageWork,
    pub(super) scene: Scene,
    /// The world without its swarm's laws, for the events of a state at
    /// the body centres when the robots' commands are computed elsewhere
    /// (a look-ahead point).
    pub(super) events_world: Option<World<F>>,
    /// The control input: an extra velocity per agent.
    pub(super) extra: Option<(Vec<f64>, Vec<f64>)>,
    pub(super) recorder: Recorder,
    /// Set once the run has ended (its last state evaluated and recorded);
    /// its positions are the state's until the agents are moved
    /// ([`Simulation::finish`] gives them whole).
    pub(super) ended: Option<Outcome>,
    /// Set when a step failed: the state is not usable any more.
    pub(super) failed: Option<SimError>,
    /// The agents that the last move put back on a body's surface.
    pub(super) contacts: Vec<u32>,
    /// Agents that arrived and left the swarm (`on_arrival = "retire"`;
    /// empty otherwise).
    pub(super) retired: Vec<bool>,
    /// Whether any agent has retired.
    pub(super) any_retired: bool,
    /// Whether the state before each step is kept (a run that can give a
    /// pass up), and that state once there is one.
    pub(super) keeping: bool,
    pub(super) kept: Option<Kept>,
    /// How the robots tracked their commands in the current step.
    pub(super) tracking: Option<TrackingStage>,
    /// The headings of the current state where the model has no heading
    /// channel (the double integrator's `arg q`), for frames.
    pub(super) heading_buf: Vec<f64>,
    /// What the robots sense (MODEL.md section 12), where not everything
    /// exactly and at once.
    pub(super) sensing: Option<Sensing>,
    /// A controller's own `(s, omega)` per wheeled robot, in force until
    /// changed.
    pub(super) drive: Option<(Vec<f64>, Vec<f64>)>,
}

/// The run's sensing: its numbers, its draws, and the delayed positions.
pub(super) struct Sensing {
    pub spec: super::sense::SenseSpec,
    pub rng: super::sense::SenseRng,
    /// The last `k` states' reference points (made at the first step).
    pub ring: Option<super::sense::DelayRing>,
}

/// The integrator's working space: a stage's state, its reference points,
/// its rate and the running sum of the rates.
#[derive(Default)]
pub(super) struct StageWork {
    pub state: SwarmState,
    pub rate: SwarmState,
    pub sum: SwarmState,
    /// Reference points (where they are not the body centres).
    pub rx: Vec<f64>,
    pub ry: Vec<f64>,
}

/// The state before the current one (kept while a run can give a pass
/// up, [`super::Cancel::give_up`]): what the move changed, and its events.
/// The move writes into these buffers and swaps them in, as cheap as
/// moving in place.
#[derive(Default)]
pub(super) struct Kept {
    pub state: SwarmState,
    pub path: Vec<f64>,
    pub contacts: Vec<u32>,
    pub events: StepEvents,
}

impl<F: FlowField + ?Sized> Simulation<F> {
    /// A simulation of point robots in `world` from `starts`.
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
        let scene = Scene::of(&world, &config, 0.0);
        let mut state = SwarmState::zeros(0, Default::default());
        state.x = starts.iter().map(|z| z.re).collect();
        state.y = starts.iter().map(|z| z.im).collect();
        Ok(Simulation {
            world,
            rng: CounterRng::new(config.seed),
            config,
            dynamics: Box::new(Point),
            pass: Box::new(LanePass),
            step: 0,
            rate: SwarmState::zeros(n, Default::default()),
            state,
            frozen: vec![false; n],
            partner: vec![NO_PARTNER; n],
            work: PassWork::default(),
            stages: StageWork::default(),
            scene,
            events_world: None,
            extra: None,
            recorder: Recorder::new(n),
            ended: None,
            failed: None,
            contacts: Vec::new(),
            retired: if config.on_arrival == OnArrival::Retire {
                vec![false; n]
            } else {
                Vec::new()
            },
            any_retired: false,
            keeping: false,
            kept: None,
            tracking: None,
            heading_buf: Vec::new(),
            sensing: None,
            drive: None,
        })
    }

    /// The same simulation with the commands computed by `pass` (the
    /// scalar twin, or a backend of one's own).
    pub fn with_pass(mut self, pass: Box<dyn VelocityPass<F>>) -> Self {
        self.pass = pass;
        self
    }

    /// The same simulation with robots of `dynamics` (MODEL.md section
    /// 11): their state gains the model's channels, set at the start as
    /// the model says (from the commands at `t = 0` where it asks for
    /// them). Only before the first step.
    pub fn with_dynamics(mut self, dynamics: Box<dyn Dynamics>) -> Result<Self, SimError> {
        if self.step != 0 || self.ended.is_some() {
            return Err(SimError::InvalidConfig("the robot model is chosen before the first step".into()));
        }
        let n = self.len();
        let channels = dynamics.channels();
        let mut state = SwarmState::zeros(n, channels);
        state.x = std::mem::take(&mut self.state.x);
        state.y = std::mem::take(&mut self.state.y);
        self.state = state;
        self.rate = SwarmState::zeros(n, channels);
        self.tracking = (!dynamics.is_point()).then(TrackingStage::default);
        self.dynamics = dynamics;
        self.events_world = self.events_apart().then(|| self.world.clone().with_swarm(None));
        self.recorder.tracking = self.tracking.is_some().then(Default::default);
        self.start_channels()?;
        self.refresh_headings();
        Ok(self)
    }

    /// The same simulation with robots that sense as `spec` says (MODEL.md
    /// section 12: delay, dropout, noise); all zero changes nothing. Only
    /// before the first step, and before [`Simulation::with_dynamics`]
    /// (whose start headings come from the commands as sensed).
    pub fn with_sensing(mut self, spec: super::sense::SenseSpec) -> Result<Self, SimError> {
        if self.step != 0 || self.ended.is_some() {
            return Err(SimError::InvalidConfig("the sensing is chosen before the first step".into()));
        }
        for (what, v) in [
            ("dropout", spec.dropout),
            ("position noise", spec.position_noise),
            ("actuation noise", spec.actuation_noise),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(SimError::InvalidConfig(format!(
                    "sensing: the {what} must be >= 0 and finite, got {v}"
                )));
            }
        }
        if spec.dropout > 1.0 {
            return Err(SimError::InvalidConfig(format!(
                "sensing: the dropout must be at most 1, got {}",
                spec.dropout
            )));
        }
        if !spec.is_active() {
            self.sensing = None;
            return Ok(self);
        }
        self.scene = Scene::of(&self.world, &self.config, spec.reach());
        self.sensing = Some(Sensing {
            spec,
            rng: super::sense::SenseRng::new(self.config.seed),
            ring: None,
        });
        self.events_world = self.events_apart().then(|| self.world.clone().with_swarm(None));
        Ok(self)
    }

    /// Whether a state's events are computed apart from its commands (at
    /// the body centres, in the present): the commands are computed at a
    /// look-ahead point, or from the others as they were.
    pub(super) fn events_apart(&self) -> bool {
        self.dynamics.moves_reference() || self.sensing.as_ref().is_some_and(|s| s.spec.delay_steps > 0)
    }

    /// The sensing in force (`None`: exact and instant).
    pub fn sensing(&self) -> Option<super::sense::SenseSpec> {
        self.sensing.as_ref().map(|s| s.spec)
    }

    /// The world.
    pub fn world(&self) -> &World<F> {
        &self.world
    }

    /// The run's numbers.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The robot model.
    pub fn dynamics(&self) -> &dyn Dynamics {
        &*self.dynamics
    }

    /// The number of agents.
    pub fn len(&self) -> usize {
        self.state.len()
    }

    /// Whether there are no agents.
    pub fn is_empty(&self) -> bool {
        self.state.is_empty()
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

    /// The positions `(x, y)` of the current state (the body centres), in
    /// agent order.
    pub fn positions(&self) -> (&[f64], &[f64]) {
        (&self.state.x, &self.state.y)
    }

    /// The whole current state, the robot model's channels included.
    pub fn state(&self) -> &SwarmState {
        &self.state
    }

    /// Each agent's heading in `(-pi, pi]`, where the robot model has one
    /// (the unicycle's and the differential drive's `theta`, the double
    /// integrator's `arg q`).
    pub fn headings(&self) -> Option<Vec<f64>> {
        let mut out = Vec::new();
        self.dynamics.headings(&self.state, &mut out).then_some(out)
    }

    /// The velocities `(vx, vy)` of the last evaluation (the body
    /// velocity): after [`Simulation::step`], the velocity that step moved
    /// with (eq. 12 plus the extra velocity for points; RK4's average);
    /// zero before the first step; after the run's end, the velocity at
    /// its last state.
    pub fn velocities(&self) -> (&[f64], &[f64]) {
        (&self.rate.x, &self.rate.y)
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
        self.recorder.collided_first.collided().collect()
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
        self.keep_final_positions();
        self.state.x.copy_from_slice(x);
        self.state.y.copy_from_slice(y);
        // The last move's contacts were of the old positions.
        self.contacts.clear();
        Ok(())
    }

    /// Sets each agent's heading (radians, finite; wrapped into
    /// `(-pi, pi]`) before the next step, for models with a heading.
    pub fn set_headings(&mut self, heading: &[f64]) -> Result<(), SimError> {
        if !self.dynamics.channels().heading {
            return Err(SimError::InvalidConfig(format!(
                "headings: the robot model `{}` has none",
                self.dynamics.name()
            )));
        }
        self.check_lengths("headings", heading.len(), heading.len())?;
        check_finite_input("heading", heading, heading)?;
        for (h, &v) in self.state.heading.iter_mut().zip(heading) {
            *h = super::state::wrap_angle(v);
        }
        Ok(())
    }

    /// Sets each agent's velocity `q` (finite) before the next step, for
    /// the double integrator.
    pub fn set_body_velocities(&mut self, qx: &[f64], qy: &[f64]) -> Result<(), SimError> {
        if !self.dynamics.channels().velocity {
            return Err(SimError::InvalidConfig(format!(
                "velocities: the robot model `{}` has no velocity in its state",
                self.dynamics.name()
            )));
        }
        self.check_lengths("velocities", qx.len(), qy.len())?;
        check_finite_input("velocity", qx, qy)?;
        self.state.qx.copy_from_slice(qx);
        self.state.qy.copy_from_slice(qy);
        Ok(())
    }

    /// Freezes an agent (velocity 0 from then on, as a captured one) or
    /// frees it.
    pub fn set_frozen(&mut self, agent: usize, frozen: bool) -> Result<(), SimError> {
        let n = self.len();
        let slot = self
            .frozen
            .get_mut(agent)
            .ok_or_else(|| SimError::InvalidConfig(format!("agent {agent}: there are {n} agents")))?;
        *slot = frozen;
        if frozen {
            self.dynamics.freeze(&mut self.state, agent);
        }
        Ok(())
    }

    /// The control input: an extra velocity `(ux, uy)` for each agent,
    /// added to eq. 12 at every evaluation until it is changed (`None`
    /// removes it). It is part of the command, so RK4 adds it at each
    /// stage; frozen agents ignore it. Values must be finite.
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

    /// A controller's own drive for wheeled robots: each robot's forward
    /// speed `s` and turn rate `omega` (finite), taken as they are within
    /// the robot's limits (and a differential drive's wheels) instead of
    /// tracking its command, at every evaluation until changed (`None`:
    /// tracking again). Frozen robots stay still.
    pub fn set_drive(&mut self, drive: Option<(&[f64], &[f64])>) -> Result<(), SimError> {
        match drive {
            None => self.drive = None,
            Some((s, w)) => {
                if !self.dynamics.channels().heading {
                    return Err(SimError::InvalidConfig(format!(
                        "drive: the robot model `{}` has no speed and turn rate to set (a unicycle or a diff-drive has)",
                        self.dynamics.name()
                    )));
                }
                self.check_lengths("drive", s.len(), w.len())?;
                check_finite_input("drive", s, w)?;
                self.drive = Some((s.to_vec(), w.to_vec()));
            }
        }
        Ok(())
    }

    /// The extra velocity in force, if any.
    pub fn extra_velocity(&self) -> Option<(&[f64], &[f64])> {
        self.extra.as_ref().map(|(a, b)| (&a[..], &b[..]))
    }

    /// Adds an agent at `z` to the current state (a robot that joins the
    /// swarm between steps); returns its index, the last. It starts with
    /// velocity 0 (and heading 0) and nothing recorded; the run's metrics
    /// count it from here. An extra velocity in force gets a 0 for it.
    pub fn add_agent(&mut self, z: Complex64) -> Result<usize, SimError> {
        self.check_open()?;
        if !(z.re.is_finite() && z.im.is_finite()) {
            return Err(SimError::InvalidConfig("an added agent must start at a finite position".into()));
        }
        let n = self.len();
        if n + 1 >= NO_PARTNER as usize {
            return Err(SimError::InvalidConfig(format!("{} agents: at most {} fit", n + 1, NO_PARTNER - 1)));
        }
        let channels = self.dynamics.channels();
        self.state.push(z.re, z.im, channels);
        self.rate.push(0.0, 0.0, channels);
        self.frozen.push(false);
        self.partner.push(NO_PARTNER);
        if let Some((ux, uy)) = &mut self.extra {
            ux.push(0.0);
            uy.push(0.0);
        }
        if let Some((s, w)) = &mut self.drive {
            s.push(0.0);
            w.push(0.0);
        }
        if self.config.on_arrival == OnArrival::Retire {
            self.retired.push(false);
        }
        if let Some(ring) = self.sensing.as_mut().and_then(|s| s.ring.as_mut()) {
            ring.push(z.re, z.im);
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
        let reach = self.sensing.as_ref().map_or(0.0, |s| s.spec.reach());
        self.scene = Scene::of(&world, &self.config, reach);
        self.world = world;
        if self.events_world.is_some() {
            self.events_world = Some(self.world.clone().with_swarm(None));
        }
        self.contacts.clear();
        Ok(())
    }

    pub(super) fn check_lengths(&self, what: &str, a: usize, b: usize) -> Result<(), SimError> {
        let n = self.len();
        if a != n || b != n {
            return Err(SimError::InvalidConfig(format!("{what}: {a} and {b} values for {n} agents")));
        }
        Ok(())
    }

    /// Whether another step can be taken.
    pub(super) fn check_open(&self) -> Result<(), SimError> {
        if let Some(e) = &self.failed {
            return Err(e.clone());
        }
        if self.ended.is_some() || self.step >= self.config.steps {
            return Err(SimError::Finished { step: self.step });
        }
        Ok(())
    }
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
