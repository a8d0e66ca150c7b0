//! One step, phase by phase (MODEL.md sections 5-7, 9-11). From the state
//! at `t_n`:
//!
//! 1. **arrivals** at the reference points (a captured agent freezes), and
//!    the switching state;
//! 2. **the state's pass**: the [`VelocityPass`](super::VelocityPass)
//!    computes every command together with the state's events (clearance,
//!    body and agent collisions, the closest pair, the random partner
//!    draws), recorded; the control input is added and the robot model's
//!    [`Dynamics`](super::Dynamics) turns the commands into rates;
//! 3. **the integrator's later stages** ([`Scheme`](super::Scheme)): the
//!    same at each stage's state, the partners and switching fixed;
//! 4. **the chokepoint**: every rate is checked for NaN or infinity;
//! 5. observers see the state, stuck agents and the swarm radius are
//!    recorded (`measure`), and **the move** takes the agents to `t_{n+1}`,
//!    solid bodies putting back those that entered them.
//!
//! [`Simulation::run`] is a loop over this step. Its cancellation is a
//! token that phases 2, 3 and 5 look at ([`Cancel`]), and the state kept
//! before each step, restored when a state's own pass is given up: what
//! a user sees of Ctrl-C is decided in [`Simulation::run`] alone.
//!
//! Every quantity of an agent depends only on the state and on the
//! counter-based random stream keyed by `(seed, agent, step)`, and
//! reductions are exact (minima, counts) or in a fixed order, so results
//! are bit-identical for any number of threads.

use super::cancel::{Cancel, GivenUp, Scope, Token};
use super::config::{Contact, OnArrival};
use super::dynamics::{Dynamics, RateContext};
use super::measure::{add_extra, first_non_finite, full_clearance, onto_surface};
use super::metrics::{Metrics, Recorder};
use super::observer::{Frame, Observer, Outcome, StateSummary, StepEvents, StopReason};
use super::pass::Seen;
use super::pass::{ChunkEvents, Partners, PassInput, PassOutput};
use super::scene::{Placing, Slot};
use super::sense::DelayRing;
use super::simulation::{Kept, Sensing, Simulation};
use super::state::{CHUNK, SwarmState, wrap_angle};
use crate::error::SimError;
use crate::flow::FlowField;
use crate::swarm::switching;
use num_complex::Complex64;
use rayon::prelude::*;

/// Why a step did not go on.
pub(super) enum Halt {
    /// A phase gave up ([`Cancel`]).
    GivenUp,
    /// The step failed: the state is not usable any more.
    Failed(SimError),
}

impl From<SimError> for Halt {
    fn from(e: SimError) -> Self {
        Halt::Failed(e)
    }
}

impl From<GivenUp> for Halt {
    fn from(_: GivenUp) -> Self {
        Halt::GivenUp
    }
}

impl From<Placing> for Halt {
    fn from(p: Placing) -> Self {
        match p {
            Placing::GivenUp(_) => Halt::GivenUp,
            Placing::Failed(e) => Halt::Failed(e),
        }
    }
}

/// What the arrivals of a state changed, to be undone if its pass is
/// given up.
struct Arrivals {
    arrived: Vec<usize>,
    /// `(agent, frozen before, arrival before)` of each agent changed.
    undo: Vec<(u32, bool, Option<u64>)>,
    any_retired: bool,
    last_step: u64,
}

/// A state evaluated up to its later stages.
pub(super) struct Evaluated {
    pub events: StepEvents,
    t: f64,
    swarm_on: bool,
    any_frozen: bool,
}

/// The reference points of `state` (where the commands are computed):
/// the body centres, or the model's points written into `rx, ry`.
fn reference<'a>(dynamics: &dyn Dynamics, state: &'a SwarmState, rx: &'a mut Vec<f64>, ry: &'a mut Vec<f64>) -> (&'a [f64], &'a [f64]) {
    if dynamics.reference(state, rx, ry) {
        (rx, ry)
    } else {
        (&state.x, &state.y)
    }
}

/// Never cancelled.
fn never() -> bool {
    false
}

impl<F: FlowField + ?Sized> Simulation<F> {
    /// One step from the current state `t_n` to `t_{n+1}`: the state's
    /// events are recorded (and returned), its velocities computed, and
    /// the agents moved. Fails at the run's end ([`SimError::Finished`])
    /// and on a non-finite velocity, after which the simulation takes no
    /// more steps.
    pub fn step(&mut self) -> Result<StepEvents, SimError> {
        self.step_measured(false).map(|(events, _)| events)
    }

    /// One step, as [`Simulation::step`], with the measures of the state it
    /// started from (a row of the time series; a viewer's charts).
    pub fn step_summarized(&mut self) -> Result<(StepEvents, StateSummary), SimError> {
        let (events, summary) = self.step_measured(true)?;
        Ok((events, summary.unwrap_or_default()))
    }

    /// One step; with `measure`, the measures of the state it starts from.
    fn step_measured(&mut self, measure: bool) -> Result<(StepEvents, Option<StateSummary>), SimError> {
        self.check_open()?;
        let events = self.evaluate_whole(true)?;
        self.settle();
        let summary = measure.then(|| self.summary(&events, false));
        self.advance(Token::default()).map_err(|h| self.fail(h))?;
        Ok((events, summary))
    }

    /// Runs from the current state to the end, or until an observer stops
    /// it, then evaluates the last state (observed with `last` set) and
    /// returns the outcome; the simulation is then finished.
    ///
    /// With [`Observer::cancel`]'s flags, each state's pass, the later
    /// stages and the bodies' placing for a move can be given up: the run
    /// then ends at the last whole state ([`Cancel`] says which).
    pub fn run(&mut self, observer: &mut dyn Observer) -> Result<Outcome, SimError> {
        if let Some(e) = &self.failed {
            return Err(e.clone());
        }
        if self.ended.is_some() {
            return Err(SimError::Finished { step: self.step });
        }
        let cancel: Cancel = observer.cancel();
        let token = Token::of(&cancel);
        self.keeping = token.can_give_up();
        let stop = loop {
            match self.observed_step(observer, token) {
                Ok(None) => {}
                Ok(Some(stop)) => break stop,
                // The state's own pass was given up: back to the state
                // before (whole, observed already), the run's last after all.
                Err(Halt::GivenUp) => {
                    self.back_to_kept();
                    let events = self.kept.take().map(|k| k.events).unwrap_or_default();
                    self.observe_again(observer, &events);
                    break StopReason::Interrupted;
                }
                Err(h) => {
                    self.keeping = false;
                    self.kept = None;
                    return Err(self.fail(h));
                }
            }
        };
        self.keeping = false;
        self.kept = None;
        Ok(self.end(stop))
    }

    /// One state of a run: evaluated, observed, and stepped from unless it
    /// is the last; `Some` when the run ends at it.
    fn observed_step(&mut self, observer: &mut dyn Observer, token: Token) -> Result<Option<StopReason>, Halt> {
        let last = self.step >= self.config.steps;
        let mut stop_now = !last && observer.stop_requested();
        let go_on = !last && !stop_now;
        // A state's own pass can be given up once there is one before it.
        let own = if self.kept.is_some() { Scope::State } else { Scope::None };
        let evaluated = self.evaluate(own, token)?;
        // Asked again once the state's velocities are in: a long step
        // stops here, without its later stages and its move.
        if go_on {
            stop_now = observer.stop_requested();
        }
        if go_on && !stop_now {
            match self.later_stages(&evaluated, token) {
                Ok(()) => {}
                Err(Halt::GivenUp) => stop_now = true,
                Err(h) => return Err(h),
            }
        }
        self.chokepoint(evaluated.events.step, evaluated.t)?;
        self.settle();
        let is_last = last || stop_now;
        let summary = observer
            .wants_summary(self.step, is_last)
            .then(|| self.summary(&evaluated.events, is_last));
        let flow = observer.observe(&self.frame(is_last, summary.as_ref()));
        if stop_now || (flow.is_break() && !last) {
            return Ok(Some(StopReason::Interrupted));
        }
        if last {
            return Ok(Some(StopReason::Completed));
        }
        if self.keeping {
            self.kept.get_or_insert_with(Kept::default).events = evaluated.events;
        }
        if !self.advance(token)? {
            // Placing the bodies for the move was given up: the state just
            // observed is the last after all.
            let events = self.kept.take().map(|k| k.events).unwrap_or_default();
            self.observe_again(observer, &events);
            return Ok(Some(StopReason::Interrupted));
        }
        Ok(None)
    }

    /// Back to the state kept before the current one.
    fn back_to_kept(&mut self) {
        if let Some(k) = &mut self.kept {
            std::mem::swap(&mut self.state, &mut k.state);
            std::mem::swap(&mut self.recorder.path, &mut k.path);
            std::mem::swap(&mut self.contacts, &mut k.contacts);
            self.step -= 1;
            self.recorder.last_step = self.step;
        }
    }

    /// The current state, observed already, observed again as the last
    /// ([`Frame::repeated`]); `events` are its own.
    fn observe_again(&mut self, observer: &mut dyn Observer, events: &StepEvents) {
        let summary = observer.wants_summary(self.step, true).then(|| self.summary(events, true));
        let mut frame = self.frame(true, summary.as_ref());
        frame.repeated = true;
        let _ = observer.observe(&frame);
    }

    /// Ends the run at the current state: evaluates it as the last
    /// (events, the velocity at it), and returns the outcome (complete
    /// when every step was taken). Called again, the same outcome.
    pub fn finish(&mut self) -> Result<Outcome, SimError> {
        if let Some(o) = self.ended_outcome() {
            return Ok(o);
        }
        if let Some(e) = &self.failed {
            return Err(e.clone());
        }
        self.evaluate_whole(false)?;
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
        let saved = (self.recorder.clone(), self.rate.clone(), self.frozen.clone());
        let result = self.evaluate_whole(false).map(|_| {
            self.settle();
            let complete = self.step >= self.config.steps;
            let components = self.components();
            self.recorder_metrics(complete, components)
        });
        (self.recorder, self.rate, self.frozen) = saved;
        result
    }

    /// A failure, kept: the simulation takes no more steps.
    fn fail(&mut self, h: Halt) -> SimError {
        let e = match h {
            Halt::Failed(e) => e,
            // Not without a cancellation token.
            Halt::GivenUp => SimError::Finished { step: self.step },
        };
        self.failed = Some(e.clone());
        e
    }

    /// The current state evaluated to the chokepoint, with its later
    /// stages where `stages`, nothing cancelled.
    fn evaluate_whole(&mut self, stages: bool) -> Result<StepEvents, SimError> {
        let run = |sim: &mut Self| -> Result<StepEvents, Halt> {
            let evaluated = sim.evaluate(Scope::None, Token::default())?;
            if stages {
                sim.later_stages(&evaluated, Token::default())?;
            }
            sim.chokepoint(evaluated.events.step, evaluated.t)?;
            Ok(evaluated.events)
        };
        run(self).map_err(|h| self.fail(h))
    }

    /// The current state as observers see it.
    pub(super) fn frame<'s>(&'s self, last: bool, summary: Option<&'s StateSummary>) -> Frame<'s> {
        Frame {
            step: self.step,
            time: self.time(),
            last,
            x: &self.state.x,
            y: &self.state.y,
            vx: &self.rate.x,
            vy: &self.rate.y,
            heading: self.frame_headings(),
            summary,
            repeated: false,
        }
    }

    /// Phases 1 and 2 at the current state: arrivals, switching, the
    /// state's pass with its events (recorded), the control input and the
    /// rates. `own`: what gives the state's pass up (then nothing of it is
    /// recorded: its arrivals are undone).
    fn evaluate(&mut self, own: Scope, token: Token) -> Result<Evaluated, Halt> {
        let step = self.step;
        let t = step as f64 * self.config.dt;
        let last_step = std::mem::replace(&mut self.recorder.last_step, step);
        self.start_ring();
        let arrivals = self.arrivals(last_step);
        // Agents freeze only here: one look for the whole step.
        let any_frozen = self.frozen.contains(&true);
        match self.state_pass(t, any_frozen, own, token) {
            Ok((chunks, searched, swarm_on, slot)) => {
                let events = self.record(chunks, searched, slot, &arrivals.arrived, t, swarm_on);
                self.state_rates(slot, t, any_frozen);
                Ok(Evaluated {
                    events,
                    t,
                    swarm_on,
                    any_frozen,
                })
            }
            Err(h) => {
                self.undo_arrivals(arrivals);
                Err(h)
            }
        }
    }

    /// Phase 1: agents that reached a sink's capture radius or the goal
    /// line (at their reference points) arrive; a captured one freezes,
    /// and with `on_arrival = "retire"` an arrived one leaves the swarm.
    fn arrivals(&mut self, last_step: u64) -> Arrivals {
        let step = self.step;
        let any_retired = self.any_retired;
        let world = &self.world;
        let arriving = world.goal.is_some() || world.sinks.iter().any(|s| s.capture > 0.0);
        let retire = self.config.on_arrival == OnArrival::Retire;
        let mut arrivals = Arrivals {
            arrived: Vec::new(),
            undo: Vec::new(),
            any_retired,
            last_step,
        };
        if !arriving {
            return arrivals;
        }
        let (xs, ys) = reference(&*self.dynamics, &self.state, &mut self.stages.rx, &mut self.stages.ry);
        // Agent by agent, in parallel.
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
        arrivals.undo = changed.concat();
        arrivals.arrived = (0..self.len()).filter(|&i| self.recorder.arrival[i] == Some(step)).collect();
        for &(i, was_frozen, _) in &arrivals.undo {
            if !was_frozen && self.frozen[i as usize] {
                self.dynamics.freeze(&mut self.state, i as usize);
            }
        }
        if retire {
            for &i in &arrivals.arrived {
                self.retired[i] = true;
                self.any_retired = true;
            }
        }
        arrivals
    }

    /// What [`Simulation::arrivals`] changed, undone (the state's pass was
    /// given up).
    fn undo_arrivals(&mut self, a: Arrivals) {
        for (i, frozen, arrival) in a.undo {
            self.frozen[i as usize] = frozen;
            self.recorder.arrival[i as usize] = arrival;
        }
        if self.config.on_arrival == OnArrival::Retire {
            for &i in &a.arrived {
                self.retired[i] = false;
            }
        }
        self.any_retired = a.any_retired;
        self.recorder.last_step = a.last_step;
    }

    /// Phase 2: the bodies placed, the switching state, and the state's
    /// pass (the commands into `rate`, the events at the body centres).
    /// Returns the pass's events, the radius its grid searched, whether
    /// the swarm term is on, and where the bodies are.
    fn state_pass(&mut self, t: f64, any_frozen: bool, own: Scope, token: Token) -> Result<(Vec<ChunkEvents>, f64, bool, Slot), Halt> {
        let n = self.len();
        let slot = self.scene.place(&self.world, t, token.flag(own))?;
        let Simulation {
            world,
            scene,
            state,
            stages,
            dynamics,
            pass,
            work,
            frozen,
            partner,
            rng,
            config,
            retired,
            any_retired,
            events_world,
            step,
            sensing,
            ..
        } = &mut *self;
        let at = scene.at(world, slot);
        let retired = any_retired.then_some(&retired[..]);
        let (px, py) = reference(&**dynamics, state, &mut stages.rx, &mut stages.ry);
        let seen = seen_at(sensing.as_ref(), *step, (px, py));
        let on_body = events_world.is_none();
        let swarm_on = match world.swarm.and_then(|s| s.switching) {
            Some(d) => match retired {
                None => !switching::any_near(px, py, at.obstacles, d),
                Some(r) => {
                    let (x, y) = super::measure::active(px, py, r);
                    !switching::any_near(&x, &y, at.obstacles, d)
                }
            },
            None => true,
        };
        let cancelled = || token.cancelled(own);
        let input = PassInput {
            world,
            obstacles: at.obstacles,
            index: at.index,
            frozen_flow: at.flow,
            t,
            x: px,
            y: py,
            frozen,
            any_frozen,
            retired,
            swarm_on,
            agent_radius: config.agent_radius,
            search_radius: scene.cell,
            partners: Partners::Draw,
            rng,
            step: *step,
            cancelled: &cancelled,
            seen,
            events_only: false,
        };
        stages.rate.fit(state);
        stages.sum.fit(state);
        let mut chunks = Vec::new();
        // Into spare columns, swapped in once whole: a pass given up
        // leaves the velocity of the state before as it was.
        let out = PassOutput {
            vx: &mut stages.rate.x,
            vy: &mut stages.rate.y,
            partner: Some(partner),
        };
        // Commands at the body centres from where the others were (a
        // delay): the pass takes the pairs where they are now.
        let pairs_now = events_world.is_some() && !dynamics.moves_reference();
        if !pass.run(&input, work, out, (on_body || pairs_now).then_some(&mut chunks)) {
            return Err(Halt::GivenUp);
        }
        // Unless it saw every pair that could be the closest or close.
        let pairs_seen = pairs_now && {
            let closest = chunks.iter().map(|c| c.min_pair).fold(f64::INFINITY, f64::min);
            closest < work.searched && 2.0 * config.agent_radius <= work.searched
        };
        if let Some(events_world) = events_world.as_ref().filter(|_| !pairs_seen) {
            // The commands were computed at the reference points or from
            // where the others were: the events are the body centres' (no
            // swarm, no draw).
            chunks.clear();
            let input = PassInput {
                world: events_world,
                x: &state.x,
                y: &state.y,
                seen: None,
                events_only: true,
                // A grid as fine as the density allows (at least the
                // collision distance): the pairs alone are looked for.
                search_radius: f64::NAN,
                ..input
            };
            let out = PassOutput {
                vx: &mut stages.sum.x,
                vy: &mut stages.sum.y,
                partner: None,
            };
            if !pass.run(&input, work, out, Some(&mut chunks)) {
                return Err(Halt::GivenUp);
            }
        }
        debug_assert_eq!(stages.rate.x.len(), n);
        std::mem::swap(&mut self.rate.x, &mut self.stages.rate.x);
        std::mem::swap(&mut self.rate.y, &mut self.stages.rate.y);
        // The last pass's: the one whose pairs these are.
        Ok((chunks, self.work.searched, swarm_on, slot))
    }

    /// The state's events recorded: collisions (the pass's, and the
    /// agents the last move put back on a surface), clearance, the closest
    /// pair, close pairs.
    fn record(&mut self, mut chunks: Vec<ChunkEvents>, searched: f64, slot: Slot, arrived: &[usize], t: f64, swarm_on: bool) -> StepEvents {
        let n = self.len();
        let step = self.step;
        let obstacles = self.scene.at(&self.world, slot).obstacles;
        let (x, y) = (&self.state.x, &self.state.y);
        let rec: &mut Recorder = &mut self.recorder;
        rec.add_pairs(&mut chunks.iter_mut().map(|e| &mut e.pairs).collect::<Vec<_>>());
        let mut state_clear = f64::INFINITY;
        let mut state_pair = f64::INFINITY;
        let mut inside = Vec::new();
        let mut first_collisions = Vec::new();
        for ev in &chunks {
            state_clear = state_clear.min(ev.min_clearance);
            state_pair = state_pair.min(ev.min_pair);
            for &i in &ev.inside {
                let i = i as usize;
                inside.push(i);
                if rec.collided_first.first(i, (step, x[i], y[i])) {
                    first_collisions.push(i);
                }
            }
        }
        // Agents the move put back on a surface (solid bodies): they
        // touched a body on the way to this state. A retired agent is put
        // back too (bodies are solid) but has left the run: its
        // collisions from then on are not counted, as with `"pass"`.
        let mut touched = false;
        for &i in &self.contacts {
            let i = i as usize;
            if self.any_retired && self.retired[i] {
                continue;
            }
            touched = true;
            if !inside.contains(&i) {
                inside.push(i);
            }
            if rec.collided_first.first(i, (step, x[i], y[i])) {
                first_collisions.push(i);
            }
        }
        inside.sort_unstable();
        first_collisions.sort_unstable();
        let retired = self.any_retired.then_some(&self.retired[..]);
        if !obstacles.is_empty() && !(state_clear <= self.scene.clearance_exact_below) {
            state_clear = full_clearance(x, y, obstacles, retired);
        }
        if touched {
            // On the surface: clearance 0 (the nudge past round-off aside).
            state_clear = state_clear.min(0.0);
        }
        // (An infinite closest pair of finite positions is an overflowed
        // square: the full pass measures it without.)
        if n > 1 && !(state_pair <= searched && state_pair.is_finite()) {
            state_pair = super::measure::full_min_pair(x, y, retired);
        }
        let rec = &mut self.recorder;
        rec.min_clearance = rec.min_clearance.min(state_clear);
        rec.min_pair = rec.min_pair.min(state_pair);
        StepEvents {
            step,
            time: t,
            inside,
            first_collisions,
            arrived: arrived.to_vec(),
            min_clearance: (!self.world.obstacles.is_empty() && n > 0).then_some(state_clear),
            min_agent_distance: (n > 1).then_some(state_pair),
            swarm_on,
        }
    }

    /// The state's commands completed (the control input) and turned into
    /// rates by the robot model, how it tracked them noted.
    fn state_rates(&mut self, slot: Slot, t: f64, any_frozen: bool) {
        if let Some((ux, uy)) = &self.extra {
            add_extra(&mut self.rate.x, &mut self.rate.y, ux, uy, &self.frozen);
        }
        add_actuation(&mut self.rate.x, &mut self.rate.y, &self.frozen, self.sensing.as_ref(), self.step);
        if self.dynamics.is_point() {
            return;
        }
        let n = self.len();
        if let Some(tr) = &mut self.tracking {
            tr.reset(n);
        }
        let Simulation {
            world,
            scene,
            state,
            rate,
            dynamics,
            frozen,
            tracking,
            drive,
            ..
        } = &mut *self;
        let at = scene.at(world, slot);
        let flow = |z: Complex64| flow_at(&*world.flow, at.flow, z, t);
        let ctx = RateContext {
            flow: &flow,
            frozen,
            any_frozen,
            drive: drive.as_ref().map(|(s, w)| (&s[..], &w[..])),
        };
        dynamics.rates(&ctx, state, rate, tracking.as_mut());
    }

    /// Phase 3: the integrator's later stages on the whole state, then the
    /// step's rate (their weighted average) in `rate`.
    pub(super) fn later_stages(&mut self, ev: &Evaluated, token: Token) -> Result<(), Halt> {
        let scheme = self.config.integrator.scheme();
        let later = scheme.later_stages();
        if later.is_empty() {
            return Ok(());
        }
        let dt = self.config.dt;
        let step = self.step;
        {
            let w = &mut self.stages;
            for b in [&mut w.state, &mut w.rate, &mut w.sum] {
                b.fit(&self.state);
            }
            w.sum.copy_from(&self.rate);
            w.rate.copy_from(&self.rate);
        }
        for (s, stage) in later.iter().enumerate() {
            let w = &mut self.stages;
            w.state.set_stage(&self.state, stage.c * dt, &w.rate);
            token.check(Scope::Stages)?;
            let ts = ev.t + stage.c * dt;
            let slot = self.scene.place(&self.world, ts, token.flag(Scope::Stages))?;
            if !self.stage_pass(slot, ts, ev, token) {
                return Err(Halt::GivenUp);
            }
            let w = &mut self.stages;
            let mut columns = vec![&w.rate.x[..], &w.rate.y[..]];
            columns.extend(
                [&w.rate.heading[..], &w.rate.qx[..], &w.rate.qy[..]]
                    .into_iter()
                    .filter(|c| !c.is_empty()),
            );
            if let Some(i) = first_non_finite(&columns) {
                return Err(Halt::Failed(self.non_finite(i, step, ev.t, s + 2)));
            }
            let w = &mut self.stages;
            w.sum.add_scaled(stage.weight, &w.rate);
        }
        self.rate.set_quotient(&self.stages.sum, scheme.weight_sum());
        Ok(())
    }

    /// One later stage's commands and rates, into `stages.rate`; false
    /// when given up.
    fn stage_pass(&mut self, slot: Slot, ts: f64, ev: &Evaluated, token: Token) -> bool {
        let Simulation {
            world,
            scene,
            stages,
            dynamics,
            pass,
            work,
            frozen,
            partner,
            rng,
            retired,
            any_retired,
            extra,
            tracking,
            sensing,
            drive,
            ..
        } = &mut *self;
        let at = scene.at(world, slot);
        let retired = any_retired.then_some(&retired[..]);
        let cancelled = || token.cancelled(Scope::Stages);
        let (px, py) = reference(&**dynamics, &stages.state, &mut stages.rx, &mut stages.ry);
        let seen = seen_at(sensing.as_ref(), ev.events.step, (px, py));
        let input = PassInput {
            world,
            obstacles: at.obstacles,
            index: at.index,
            frozen_flow: at.flow,
            t: ts,
            x: px,
            y: py,
            frozen,
            any_frozen: ev.any_frozen,
            retired,
            swarm_on: ev.swarm_on,
            agent_radius: 0.0,
            search_radius: scene.cell,
            partners: Partners::Fixed(partner),
            rng,
            step: ev.events.step,
            cancelled: &cancelled,
            seen,
            events_only: false,
        };
        let out = PassOutput {
            vx: &mut stages.rate.x,
            vy: &mut stages.rate.y,
            partner: None,
        };
        if !pass.run(&input, work, out, None) {
            return false;
        }
        if let Some((ux, uy)) = extra {
            add_extra(&mut stages.rate.x, &mut stages.rate.y, ux, uy, frozen);
        }
        add_actuation(&mut stages.rate.x, &mut stages.rate.y, frozen, sensing.as_ref(), ev.events.step);
        if !dynamics.is_point() {
            if let Some(tr) = tracking.as_mut() {
                tr.first = false;
            }
            let flow = |z: Complex64| flow_at(&*world.flow, at.flow, z, ts);
            let ctx = RateContext {
                flow: &flow,
                frozen,
                any_frozen: ev.any_frozen,
                drive: drive.as_ref().map(|(s, w)| (&s[..], &w[..])),
            };
            dynamics.rates(&ctx, &stages.state, &mut stages.rate, tracking.as_mut());
        }
        true
    }

    /// Phase 4, the one chokepoint: the first agent whose rate or position
    /// is not finite fails the step.
    pub(super) fn chokepoint(&self, step: u64, t: f64) -> Result<(), SimError> {
        let (r, s) = (&self.rate, &self.state);
        let mut columns = vec![&r.x[..], &r.y[..], &s.x[..], &s.y[..]];
        columns.extend([&r.heading[..], &r.qx[..], &r.qy[..]].into_iter().filter(|c| !c.is_empty()));
        match first_non_finite(&columns) {
            Some(i) => Err(self.non_finite(i, step, t, 0)),
            None => Ok(()),
        }
    }

    /// Phase 5, the move: `x += dt v` (and the model's channels), the path
    /// lengths; then, with solid bodies, the agents inside a body where it
    /// is at `t_{n+1}` are put back on its surface. While the run keeps
    /// the state before, the move writes into its buffers and swaps them
    /// in. False when placing the bodies at `t_{n+1}` was given up (an
    /// exact solve of moving bodies): then nothing moved.
    pub(super) fn advance(&mut self, token: Token) -> Result<bool, Halt> {
        let dt = self.config.dt;
        // The bodies where they are at `t_{n+1}`, for the contacts.
        let contact = if self.config.contact == Contact::Stop && !self.world.obstacles.is_empty() {
            match self.scene.place(&self.world, (self.step + 1) as f64 * dt, token.flag(Scope::State)) {
                Ok(slot) => Some(slot),
                Err(Placing::GivenUp(_)) => return Ok(false),
                Err(Placing::Failed(e)) => return Err(Halt::Failed(e)),
            }
        } else {
            None
        };
        // The delayed positions keep this state's reference points.
        if let Some(ring) = self.sensing.as_mut().and_then(|s| s.ring.as_mut()) {
            let (x, y) = reference(&*self.dynamics, &self.state, &mut self.stages.rx, &mut self.stages.ry);
            ring.keep(self.step, x, y);
        }
        if self.keeping {
            let k = self.kept.get_or_insert_with(Kept::default);
            k.state.fit(&self.state);
            k.path.resize(self.state.len(), 0.0);
            move_state(&self.state, &self.recorder.path, &self.rate, dt, &mut k.state, &mut k.path);
            std::mem::swap(&mut self.state, &mut k.state);
            std::mem::swap(&mut self.recorder.path, &mut k.path);
            std::mem::swap(&mut self.contacts, &mut k.contacts);
        } else {
            move_in_place(&mut self.state, &mut self.recorder.path, &self.rate, dt);
        }
        self.step += 1;
        self.contacts.clear();
        if let Some(slot) = contact {
            self.contacts = self.put_back(slot);
        }
        if let Some(tr) = &self.tracking {
            self.recorder.note_step_tracking(tr, self.dynamics.channels().heading);
        }
        Ok(true)
    }

    /// Solid bodies: the agents inside one where it is at `slot` are put
    /// on its surface, along the radius; they are returned.
    fn put_back(&mut self, slot: Slot) -> Vec<u32> {
        let at = self.scene.at(&self.world, slot);
        // The bodies' own index: the first body (in the obstacles' order)
        // that holds an agent, as the pass's index would give it.
        let (obstacles, index) = (at.obstacles, at.bodies);
        let hits: Vec<Vec<u32>> = self
            .state
            .x
            .par_chunks_mut(CHUNK)
            .zip(self.state.y.par_chunks_mut(CHUNK))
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
        hits.concat()
    }

    /// The robot model's channels at the start: from the commands at
    /// `t = 0` (computed at the body centres) where the model asks for
    /// them.
    pub(super) fn start_channels(&mut self) -> Result<(), SimError> {
        if !self.dynamics.wants_start_commands() {
            self.dynamics.start(&mut self.state, None);
            return Ok(());
        }
        let slot = self.scene.place(&self.world, 0.0, None).map_err(|p| match Halt::from(p) {
            Halt::Failed(e) => e,
            Halt::GivenUp => SimError::Finished { step: 0 },
        })?;
        let n = self.len();
        let Simulation {
            world,
            scene,
            state,
            stages,
            pass,
            work,
            frozen,
            rng,
            config,
            sensing,
            ..
        } = &mut *self;
        let at = scene.at(world, slot);
        let swarm_on = match world.swarm.and_then(|s| s.switching) {
            Some(d) => !switching::any_near(&state.x, &state.y, at.obstacles, d),
            None => true,
        };
        // At t = 0 everyone is sensed at the start, with step 0's draws.
        let seen = seen_at(sensing.as_ref(), 0, (&state.x, &state.y));
        let input = PassInput {
            world,
            obstacles: at.obstacles,
            index: at.index,
            frozen_flow: at.flow,
            t: 0.0,
            x: &state.x,
            y: &state.y,
            frozen,
            any_frozen: false,
            retired: None,
            swarm_on,
            agent_radius: config.agent_radius,
            search_radius: scene.cell,
            partners: Partners::Draw,
            rng,
            step: 0,
            cancelled: &never,
            seen,
            events_only: false,
        };
        stages.rate.fit(state);
        let mut partner = vec![super::pass::NO_PARTNER; n];
        let out = PassOutput {
            vx: &mut stages.rate.x,
            vy: &mut stages.rate.y,
            partner: Some(&mut partner),
        };
        pass.run(&input, work, out, None);
        add_actuation(&mut stages.rate.x, &mut stages.rate.y, frozen, sensing.as_ref(), 0);
        let commands = (std::mem::take(&mut stages.rate.x), std::mem::take(&mut stages.rate.y));
        self.dynamics.start(&mut self.state, Some((&commands.0, &commands.1)));
        let start = (0..n).find(|&i| !(commands.0[i].is_finite() && commands.1[i].is_finite()));
        (self.stages.rate.x, self.stages.rate.y) = commands;
        match start {
            Some(i) => Err(self.non_finite(i, 0, 0.0, 0)),
            None => Ok(()),
        }
    }
}

impl<F: FlowField + ?Sized> Simulation<F> {
    /// The delayed positions, made at the first step from the start's
    /// reference points.
    fn start_ring(&mut self) {
        let Some(sensing) = self.sensing.as_mut() else { return };
        if sensing.ring.is_some() || sensing.spec.delay_steps == 0 {
            return;
        }
        let (x, y) = reference(&*self.dynamics, &self.state, &mut self.stages.rx, &mut self.stages.ry);
        sensing.ring = Some(DelayRing::new(sensing.spec.delay_steps, x, y));
    }
}

/// How the others are seen at step `n` (MODEL.md section 12): where they
/// were `k` states before (the ring) or are now (`now`), with the
/// dropout and noise; `None` when exactly as they are.
fn seen_at<'a>(sensing: Option<&'a Sensing>, n: u64, now: (&'a [f64], &'a [f64])) -> Option<Seen<'a>> {
    let s = sensing.filter(|s| s.spec.alters_others())?;
    let (x, y) = s.ring.as_ref().map_or(now, |r| r.seen(n));
    Some(Seen {
        x,
        y,
        dropout: s.spec.dropout,
        dropout_threshold: super::sense::dropout_threshold(s.spec.dropout),
        noise: s.spec.position_noise,
        rng: &s.rng,
        delayed: s.ring.is_some(),
        version: s.ring.as_ref().map_or(0, |r| r.version()),
    })
}

/// Each command not frozen gets its actuation noise `sigma_a (n_1 + i
/// n_2)`, keyed by agent and step (the same at every stage of a step).
fn add_actuation(vx: &mut [f64], vy: &mut [f64], frozen: &[bool], sensing: Option<&Sensing>, n: u64) {
    let Some(s) = sensing.filter(|s| s.spec.actuation_noise > 0.0) else {
        return;
    };
    let sigma = s.spec.actuation_noise;
    vx.par_chunks_mut(CHUNK)
        .zip(vy.par_chunks_mut(CHUNK))
        .zip(frozen.par_chunks(CHUNK))
        .enumerate()
        .for_each(|(c, ((vx, vy), frozen))| {
            for k in 0..vx.len() {
                if !frozen[k] {
                    let z = s.rng.actuation(c * CHUNK + k, n);
                    vx[k] += sigma * z.re;
                    vy[k] += sigma * z.im;
                }
            }
        });
}

/// The flow at `z` and `t` as a robot model sees it: `w'` and `w''`.
fn flow_at<F: FlowField + ?Sized>(world: &F, frozen: Option<&dyn FlowField>, z: Complex64, t: f64) -> (Complex64, Option<Complex64>) {
    match frozen {
        Some(f) => (f.velocity(z, t).conj(), f.d2w(z, t)),
        None => (world.velocity(z, t).conj(), world.d2w(z, t)),
    }
}

/// `from` moved by `dt rate` into `to` (positions, path lengths, channels).
fn move_state(from: &SwarmState, path: &[f64], rate: &SwarmState, dt: f64, to: &mut SwarmState, to_path: &mut [f64]) {
    to.x.par_chunks_mut(CHUNK)
        .zip(to.y.par_chunks_mut(CHUNK))
        .zip(to_path.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(c, ((nx, ny), npath))| {
            for k in 0..nx.len() {
                let i = c * CHUNK + k;
                (nx[k], ny[k], npath[k]) = moved(from.x[i], from.y[i], path[i], rate.x[i], rate.y[i], dt);
            }
        });
    move_channels(from, rate, dt, to);
}

/// The state moved by `dt rate` in place.
fn move_in_place(state: &mut SwarmState, path: &mut [f64], rate: &SwarmState, dt: f64) {
    state
        .x
        .par_chunks_mut(CHUNK)
        .zip(state.y.par_chunks_mut(CHUNK))
        .zip(path.par_chunks_mut(CHUNK))
        .zip(rate.x.par_chunks(CHUNK).zip(rate.y.par_chunks(CHUNK)))
        .for_each(|(((x, y), path), (vx, vy))| {
            for k in 0..x.len() {
                (x[k], y[k], path[k]) = moved(x[k], y[k], path[k], vx[k], vy[k], dt);
            }
        });
    state
        .heading
        .par_chunks_mut(CHUNK)
        .zip(rate.heading.par_chunks(CHUNK))
        .for_each(|(h, w)| {
            for k in 0..h.len() {
                h[k] = wrap_angle(h[k] + dt * w[k]);
            }
        });
    for (q, a) in [(&mut state.qx, &rate.qx), (&mut state.qy, &rate.qy)] {
        q.par_chunks_mut(CHUNK).zip(a.par_chunks(CHUNK)).for_each(|(q, a)| {
            for k in 0..q.len() {
                q[k] += dt * a[k];
            }
        });
    }
}

/// The model's channels of `from` moved by `dt rate` into `to`: the
/// heading kept in `(-pi, pi]`.
fn move_channels(from: &SwarmState, rate: &SwarmState, dt: f64, to: &mut SwarmState) {
    to.heading
        .par_chunks_mut(CHUNK)
        .zip(from.heading.par_chunks(CHUNK).zip(rate.heading.par_chunks(CHUNK)))
        .for_each(|(h, (h0, w))| {
            for k in 0..h.len() {
                h[k] = wrap_angle(h0[k] + dt * w[k]);
            }
        });
    for (to, (from, rate)) in [(&mut to.qx, (&from.qx, &rate.qx)), (&mut to.qy, (&from.qy, &rate.qy))] {
        to.par_chunks_mut(CHUNK)
            .zip(from.par_chunks(CHUNK).zip(rate.par_chunks(CHUNK)))
            .for_each(|(q, (q0, a))| {
                for k in 0..q.len() {
                    q[k] = q0[k] + dt * a[k];
                }
            });
    }
}

/// One agent moved by `dt v`: its position and path length.
#[inline]
fn moved(x: f64, y: f64, path: f64, vx: f64, vy: f64, dt: f64) -> (f64, f64, f64) {
    let (dx, dy) = (dt * vx, dt * vy);
    // The square root of the squares where they neither overflow nor
    // lose digits below the normal range; `hypot` (slower) past that.
    let d2 = dx * dx + dy * dy;
    let d = if d2 < 1e300 && !(d2 < 1e-290 && d2 > 0.0) {
        d2.sqrt()
    } else {
        dx.hypot(dy)
    };
    (x + dx, y + dy, path + d)
}
