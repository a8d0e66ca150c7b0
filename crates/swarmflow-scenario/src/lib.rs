//! Scenario files for swarmflow (SCENARIO.md): TOML parsed into a tree that
//! remembers lines, `--set` overrides applied to it, then walked into a
//! validated [`Scenario`] (parse, then build). Built-in scenarios (the
//! paper's figures) are embedded and found by name (`paper/fig10`).
#![warn(missing_docs)]

pub mod builtin;
mod error;
mod resolved;
mod scenario;
pub mod source;
pub mod synthetic;
pub mod tree;

pub use error::ScenarioError;
pub use scenario::{
    AgentsSpec, FlowSpec, MAX_AGENTS, MAX_MAGNITUDE, MAX_STEPS, ObstacleSpec, Origins, Scenario, SenseFile, SimSpec, Starts, UniformSpec,
    short,
};
pub use tree::Origin;

use rayon::prelude::*;
use std::sync::Arc;
use swarmflow::Complex64;
use swarmflow::ExactCulprit;
use swarmflow::FlowError;
use swarmflow::flow::{Field, FieldSpec, FreeStream, Obstacle, Uniform};
use swarmflow::geometry::Region;
use swarmflow::sim::{CounterRng, Goal, SimConfig};
use swarmflow::swarm::Repellent;

/// A scenario built and ready to simulate: the field (shared), the
/// obstacles and repellents, the starts and the run's numbers.
pub struct Prepared {
    /// The flow field.
    pub field: Arc<Field>,
    /// The obstacles.
    pub obstacles: Vec<Obstacle>,
    /// One repellent slot per obstacle.
    pub repellents: Vec<Option<Repellent>>,
    /// The agents' starts.
    pub starts: Vec<Complex64>,
    /// The run's numbers (the default stuck speed from the speed scale).
    pub config: SimConfig,
    swarm: Option<swarmflow::swarm::SwarmLaws>,
    goal: Option<Goal>,
    /// The robots (`None`: the paper's points), the speed scale set.
    pub robot: Option<swarmflow::sim::RobotSpec>,
    /// What they sense (`None`: everything, exactly and at once).
    pub sense: Option<swarmflow::sim::SenseSpec>,
}

impl Prepared {
    /// The world the simulation runs in (the field shared with it).
    pub fn world(&self) -> swarmflow::sim::World<Field> {
        swarmflow::sim::World {
            flow: Arc::clone(&self.field),
            obstacles: self.obstacles.clone(),
            repellents: self.repellents.clone(),
            sinks: self.field.free_stream().sinks.clone(),
            swarm: self.swarm,
            goal: self.goal,
        }
    }

    /// A simulation of the scenario, ready to step or run.
    pub fn simulation(&self) -> Result<swarmflow::sim::Simulation<Field>, swarmflow::SimError> {
        self.simulation_in(self.world())
    }

    /// A simulation of the scenario in `world` (the scenario's own,
    /// changed: the viewer's controls), ready to step or run: every part a
    /// scenario chooses is chosen here, for every front end alike.
    pub fn simulation_in(&self, world: swarmflow::sim::World<Field>) -> Result<swarmflow::sim::Simulation<Field>, swarmflow::SimError> {
        let mut sim = swarmflow::sim::Simulation::new(world, self.config, &self.starts)?;
        if let Some(s) = self.sense {
            sim = sim.with_sensing(s)?;
        }
        match &self.robot {
            Some(r) if r.model != swarmflow::sim::Model::Point => sim.with_dynamics(r.dynamics()),
            _ => Ok(sim),
        }
    }
}

/// The most draws spent placing one random start outside the obstacles.
pub const MAX_START_DRAWS: u64 = 100_000;

/// Reads a scenario: a file path, or the name of a built-in scenario
/// (`paper/fig07`) when no such file exists. `overrides` are `KEY=VALUE`
/// strings applied before validation.
pub fn load(path: &str, overrides: &[String]) -> Result<Scenario, ScenarioError> {
    parse(&read_source(path)?, path, overrides)
}

/// The text of a scenario: the file at `path` (at most
/// [`source::MAX_FILE_BYTES`], UTF-8), or the built-in scenario of that
/// name when no such file exists.
pub fn read_source(path: &str) -> Result<String, ScenarioError> {
    let fail = |message: String| ScenarioError {
        file: path.to_string(),
        origin: Origin::Default,
        key: None,
        message,
    };
    match source::read_limited(std::path::Path::new(path), source::MAX_FILE_BYTES) {
        Ok(bytes) => String::from_utf8(bytes).map_err(|e| {
            fail(format!(
                "not a text file: invalid UTF-8 at byte {}; a scenario is a TOML text file",
                e.utf8_error().valid_up_to()
            ))
        }),
        Err(e @ source::ReadFailure::TooLarge { .. }) => Err(fail(e.to_string())),
        Err(source::ReadFailure::Io(e)) => match builtin::get(path) {
            Some(text) => Ok(text.to_string()),
            None if std::path::Path::new(path).is_dir() => Err(fail("is a directory, not a scenario file".into())),
            None => Err(fail(format!(
                "cannot read: {e} (and it is not a built-in scenario; `swarmflow list` shows those)"
            ))),
        },
    }
}

/// Parses scenario text; `file` names it in errors.
pub fn parse(text: &str, file: &str, overrides: &[String]) -> Result<Scenario, ScenarioError> {
    let mut doc = tree::parse_document(text).map_err(|e| ScenarioError {
        file: file.to_string(),
        origin: e.line.map_or(Origin::Default, Origin::Line),
        key: None,
        message: format!("not valid TOML: {}", e.message),
    })?;
    for o in overrides {
        tree::apply_override(&mut doc, o).map_err(|message| ScenarioError {
            file: file.to_string(),
            origin: Origin::Default,
            key: None,
            message,
        })?;
    }
    let mut s = scenario::from_tree(&doc, file)?;
    s.overrides = overrides.to_vec();
    Ok(s)
}

impl Scenario {
    fn error(&self, origin: Option<&Origin>, key: &str, message: String) -> ScenarioError {
        ScenarioError {
            file: self.source.clone(),
            origin: origin.cloned().unwrap_or(Origin::Default),
            key: (!key.is_empty()).then(|| key.to_string()),
            message,
        }
    }

    /// The uniform flow in code units (radians).
    pub fn uniform(&self) -> Option<Uniform> {
        self.flow.uniform.map(|u| Uniform {
            speed: u.speed,
            angle: u.angle_degrees.to_radians(),
        })
    }

    /// The obstacles.
    pub fn obstacle_list(&self) -> Vec<Obstacle> {
        self.obstacles.iter().map(|o| o.obstacle.clone()).collect()
    }

    /// The repellents, one slot per obstacle.
    pub fn repellents(&self) -> Vec<Option<Repellent>> {
        self.obstacles.iter().map(|o| o.repel).collect()
    }

    /// The spec of the flow field.
    pub fn field_spec(&self) -> FieldSpec {
        FieldSpec {
            free: FreeStream {
                uniform: self.uniform(),
                sinks: self.flow.sinks.clone(),
            },
            obstacles: self.obstacle_list(),
            method: self.flow.method,
            escape: self.flow.escape,
        }
    }

    /// Builds the flow field (the exact method's solve happens here).
    /// Numbers so large that the flow overflows `f64` are refused.
    pub fn field(&self) -> Result<Field, ScenarioError> {
        self.field_with(None)
    }

    /// [`Scenario::field`], saying how far the exact solve has got in
    /// `progress` as it goes (`check` and `run` show it during long
    /// solves).
    pub fn field_with(&self, progress: Option<&swarmflow::flow::SolveProgress>) -> Result<Field, ScenarioError> {
        let field = self.build_field(progress)?;
        self.check_moving_field(&field)?;
        let r = self.region();
        // A region narrower than f64 resolves where it lies cannot be drawn
        // or searched (streamline steps would not move).
        let far = r.min.norm().max(r.max.norm());
        if !(r.width() >= 1e-12 * far && r.height() >= 1e-12 * far) {
            return Err(self.error(
                None,
                "plot.region",
                format!(
                    "{} by {} at {far:e} from the origin: narrower than 1e-12 of that distance, which f64 positions cannot resolve; move the scenario nearer the origin{}",
                    r.width(),
                    r.height(),
                    if self.plot_region.is_some() { "" } else { " (this is the default region around its elements: or set [plot] region)" }
                ),
            ));
        }
        let probes = [
            r.min,
            r.max,
            Complex64::new(r.min.re, r.max.im),
            Complex64::new(r.max.re, r.min.im),
            0.5 * (r.min + r.max),
        ];
        // Only where the flow is regular: a corner may sit on a sink or in
        // a flow cylinder (at its centre), where no number is finite.
        let at_sink = |z: Complex64| {
            field
                .free_stream()
                .sinks
                .iter()
                .any(|s| (z - s.at).norm() <= 1e-12 * (1.0 + s.at.norm()))
        };
        if let Some(z) = probes.iter().find(|&&z| {
            let v = field.velocity(z, 0.0);
            field.in_domain(z) && !at_sink(z) && !(v.re.is_finite() && v.im.is_finite())
        }) {
            return Err(self.error(
                self.origins.method.as_ref(),
                "flow",
                format!(
                    "the numbers are too large: the velocity overflows at ({:e}, {:e}) of the plot region; scale the scenario down",
                    z.re, z.im
                ),
            ));
        }
        Ok(field)
    }

    /// A moving exact field is solved at the times a run is most likely to
    /// fail at (its start and end, each pair's closest approach, and 64
    /// times between), so that `check` refuses what a run would fail on
    /// halfway. Other methods have nothing to solve.
    fn check_moving_field(&self, field: &Field) -> Result<(), ScenarioError> {
        if !field.is_moving() || !matches!(field.method(), swarmflow::flow::Method::Exact) || field.obstacles().len() < 2 {
            return Ok(());
        }
        let end = self.sim.map_or(0.0, |s| swarmflow::sim::step_count(s.duration, s.dt) * s.dt);
        let obstacles = field.obstacles();
        let mut times: Vec<f64> = (0..=64).map(|i| end * i as f64 / 64.0).collect();
        for k in 0..obstacles.len() {
            for j in 0..k {
                if obstacles[j].moves() || obstacles[k].moves() {
                    times.push(swarmflow::flow::motion::closest_approach(&obstacles[j], &obstacles[k], 0.0, end).0);
                }
            }
        }
        times.sort_by(f64::total_cmp);
        times.dedup();
        for t in times {
            if let Err(e) = field.frozen_at(t) {
                let (origin, key) = self.flow_error_key(&e);
                return Err(self.error(origin, &key, format!("at t = {t} of the run: {e}")));
            }
        }
        Ok(())
    }

    /// Where a flow error points: the input that causes it.
    fn flow_error_key(&self, e: &FlowError) -> (Option<&Origin>, String) {
        match e {
            FlowError::Overlap { second, .. } => (self.origins.obstacles.get(*second), format!("obstacles[{second}]")),
            FlowError::SinkInsideObstacle { obstacle, .. } => (self.origins.obstacles.get(*obstacle), format!("obstacles[{obstacle}]")),
            FlowError::ExactRoundOff { culprit, .. } => match culprit {
                ExactCulprit::Circulation(k) => (self.origins.obstacles.get(*k), format!("obstacles[{k}].circulation")),
                ExactCulprit::Motion(k) => (self.origins.obstacles.get(*k), format!("obstacles[{k}].motion")),
                ExactCulprit::Position(k) => (
                    self.origins.obstacles.get(*k),
                    format!(
                        "obstacles[{k}].{}",
                        if self.obstacles.get(*k).is_some_and(|o| o.obstacle.moves()) {
                            "motion"
                        } else {
                            "center"
                        }
                    ),
                ),
                ExactCulprit::Size(k) => (self.origins.obstacles.get(*k), format!("obstacles[{k}].radius")),
                ExactCulprit::Sink(i) => (self.origins.method.as_ref(), format!("flow.sinks[{i}].strength")),
                ExactCulprit::SpeedScale => (
                    self.origins.method.as_ref(),
                    if self.flow.uniform.is_some() {
                        "flow.uniform.speed"
                    } else {
                        "flow.sinks"
                    }
                    .to_string(),
                ),
            },
            _ => (self.origins.method.as_ref(), "flow.method".to_string()),
        }
    }

    fn build_field(&self, progress: Option<&swarmflow::flow::SolveProgress>) -> Result<Field, ScenarioError> {
        Field::build_with(self.field_spec(), progress).map_err(|e| {
            let (origin, key) = self.flow_error_key(&e);
            self.error(origin, &key, e.to_string())
        })
    }

    /// The agents' starting positions: as given, or drawn uniformly in the
    /// box from the seed, a draw inside a flow cylinder drawn again.
    pub fn starts(&self) -> Result<Vec<Complex64>, ScenarioError> {
        let Some(agents) = &self.agents else {
            return Err(self.error(None, "agents", "missing: this command needs an [agents] table".into()));
        };
        match &agents.starts {
            Starts::Positions(p) => Ok(p.clone()),
            Starts::Random { count, min, max } => {
                let rng = CounterRng::new(self.sim.map_or(0, |s| s.seed));
                let obstacles = self.obstacle_list();
                let index = swarmflow::geometry::DiskIndex::new(&obstacles.iter().map(|o| (o.center, o.radius)).collect::<Vec<_>>());
                let mut out = Vec::with_capacity(*count);
                for i in 0..*count {
                    let mut placed = None;
                    for attempt in 0..MAX_START_DRAWS {
                        let (u, v) = rng.start_draw(i, attempt);
                        let z = Complex64::new(min.re + u * (max.re - min.re), min.im + v * (max.im - min.im));
                        let inside = index.near(z).iter().any(|&k| {
                            let o = &obstacles[k as usize];
                            (z - o.center).norm_sqr() <= o.radius * o.radius
                        });
                        if !inside {
                            placed = Some(z);
                            break;
                        }
                    }
                    match placed {
                        Some(z) => out.push(z),
                        None => {
                            return Err(self.error(
                                self.origins.agents.as_ref(),
                                "agents.random",
                                format!("could not place agent {i} outside the obstacles in {MAX_START_DRAWS} draws: the box is (nearly) covered by obstacles"),
                            ));
                        }
                    }
                }
                Ok(out)
            }
        }
    }

    /// [`Scenario::starts`], refusing a start where the flow's velocity at
    /// `t = 0` is not finite (a sink or an obstacle centre): such a run
    /// could not take its first step.
    pub fn starts_in(&self, field: &Field) -> Result<Vec<Complex64>, ScenarioError> {
        let starts = self.starts()?;
        // A start inside a body (where it is at t = 0): solid bodies could
        // only push it out at once, and a collision at the start measures
        // nothing of the method.
        if let Some(Starts::Positions(p)) = self.agents.as_ref().map(|a| &a.starts) {
            for (i, &z) in p.iter().enumerate() {
                if let Some((k, o)) = self
                    .obstacles
                    .iter()
                    .enumerate()
                    .find(|(_, o)| (z - o.obstacle.center).norm() < o.obstacle.body)
                {
                    let origin = self.origins.starts.get(i).or(self.origins.agents.as_ref());
                    return Err(self.error(
                        origin,
                        &format!("agents.positions[{i}]"),
                        format!(
                            "agent {i} starts at ({}, {}), inside obstacles[{k}]'s body ({} from its centre, body radius {}); start it outside",
                            z.re,
                            z.im,
                            (z - o.obstacle.center).norm(),
                            o.obstacle.body
                        ),
                    ));
                }
            }
        }
        // A start inside a capture radius is captured at t = 0 and frozen:
        // its velocity is never used.
        let singular = |z: Complex64| {
            let v = field.velocity(z, 0.0);
            let finite = v.re.is_finite() && v.im.is_finite();
            !finite && !self.flow.sinks.iter().any(|s| s.captures(z))
        };
        // Each start on its own (the exact method's velocity is not cheap).
        let bad = starts.par_iter().position_first(|&z| singular(z));
        if let Some(i) = bad {
            let z = starts[i];
            let key = match self.agents.as_ref().map(|a| &a.starts) {
                Some(Starts::Positions(_)) => format!("agents.positions[{i}]"),
                _ => "agents.random".to_string(),
            };
            let origin = self
                .origins
                .starts
                .get(i)
                .or(self.origins.starts.first())
                .or(self.origins.agents.as_ref());
            return Err(self.error(
                origin,
                &key,
                format!(
                    "agent {i} starts at ({}, {}), where the flow's velocity is infinite (a sink or an obstacle centre); move it",
                    z.re, z.im
                ),
            ));
        }
        // A robot that tracks a point ahead of it has its command computed
        // there (MODEL.md section 11): where the start's heading is given,
        // that point is known now and must not be singular either.
        if let Some(robot) = &self.robot
            && let swarmflow::sim::Tracking::LookAhead(l) = robot.tracking
        {
            let heading = |i: usize| match &robot.heading {
                swarmflow::sim::StartHeading::All(a) => Some(*a),
                swarmflow::sim::StartHeading::Each(list) => list.get(i).copied(),
                swarmflow::sim::StartHeading::Command => None,
            };
            let ahead = |i: usize| heading(i).map(|h| starts[i] + Complex64::from_polar(l, h));
            let bad = (0..starts.len())
                .into_par_iter()
                .position_first(|i| ahead(i).is_some_and(|p| singular(p) && !singular(starts[i])));
            if let Some(i) = bad {
                let (z, p) = (starts[i], ahead(i).unwrap_or_default());
                let origin = self.origins.robot.as_ref().or(self.origins.agents.as_ref());
                return Err(self.error(
                    origin,
                    "robot.look_ahead",
                    format!(
                        "agent {i} at ({}, {}) tracks the point {} ahead of it, ({}, {}), where the flow's velocity is infinite (a sink or an obstacle centre); move the agent, or change robot.heading or robot.look_ahead",
                        z.re, z.im, l, p.re, p.im
                    ),
                ));
            }
        }
        Ok(starts)
    }

    /// Builds everything a run needs (`field`: an already built field, or
    /// `None` to build it).
    pub fn prepare(&self, field: Option<Arc<Field>>) -> Result<Prepared, ScenarioError> {
        let field = match field {
            Some(f) => f,
            None => Arc::new(self.field()?),
        };
        let starts = self.starts_in(&field)?;
        let scale = swarmflow::flow::speed_scale_at(&field, &starts);
        let config = self.sim_config(scale)?;
        let robot = self.robot.clone().map(|r| swarmflow::sim::RobotSpec { speed_scale: scale, ..r });
        Ok(Prepared {
            robot,
            sense: self.sense.map(|s| s.spec),
            obstacles: self.obstacle_list(),
            repellents: self.repellents(),
            starts,
            config,
            swarm: self.swarm,
            goal: self.goal(),
            field,
        })
    }

    /// A figure's caption: `[plot] title`, else the scenario's name and
    /// the first sentence of its description (about 72 characters at
    /// most: a title that fits over a drawing).
    pub fn caption(&self) -> String {
        if let Some(t) = &self.plot_title {
            return t.clone();
        }
        let line = self.description.as_deref().unwrap_or("").lines().next().unwrap_or("").trim();
        let first = first_sentence(line);
        if first.is_empty() {
            self.name.clone()
        } else {
            format!("{}: {first}", self.name)
        }
    }

    /// Whether its robots have a body (a model other than `"point"`):
    /// their runs record headings and how they tracked their commands.
    pub fn has_robot_body(&self) -> bool {
        self.robot.as_ref().is_some_and(|r| r.model != swarmflow::sim::Model::Point)
    }

    /// How many agents it places (`None`: it has no `[agents]`).
    pub fn agent_count(&self) -> Option<usize> {
        match self.agents.as_ref().map(|a| &a.starts) {
            Some(Starts::Positions(p)) => Some(p.len()),
            Some(Starts::Random { count, .. }) => Some(*count),
            None => None,
        }
    }

    /// The goal line in code form.
    pub fn goal(&self) -> Option<Goal> {
        self.goal.map(|x| Goal {
            x,
            direction: self.uniform().map_or(Complex64::new(1.0, 0.0), |u| u.direction()),
        })
    }

    /// The run's numbers; `speed_scale` sets the default stuck speed.
    pub fn sim_config(&self, speed_scale: f64) -> Result<SimConfig, ScenarioError> {
        let Some(s) = self.sim else {
            return Err(self.error(
                None,
                "sim",
                "missing: this command needs a [sim] table with `dt` and `duration`".into(),
            ));
        };
        Ok(SimConfig {
            dt: s.dt,
            steps: swarmflow::sim::step_count(s.duration, s.dt) as u64,
            integrator: s.integrator,
            seed: s.seed,
            record_every: s.record_every,
            stuck_speed: s.stuck_speed.unwrap_or(1e-3 * speed_scale),
            stuck_window: swarmflow::sim::step_count(s.stuck_window, s.dt) as u64,
            agent_radius: self.agents.as_ref().map_or(0.0, |a| a.radius),
            contact: s.contact,
            on_arrival: s.on_arrival,
        })
    }

    /// The plot region: `[plot] region`, or a box around every obstacle,
    /// sink, goal line and agent start with a margin of a quarter of the
    /// larger side (at least twice the largest radius, and at least 1).
    pub fn region(&self) -> Region {
        if let Some(r) = self.plot_region {
            return r;
        }
        let mut lo = Complex64::new(f64::INFINITY, f64::INFINITY);
        let mut hi = Complex64::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
        let mut add = |z: Complex64, r: f64| {
            lo.re = lo.re.min(z.re - r);
            lo.im = lo.im.min(z.im - r);
            hi.re = hi.re.max(z.re + r);
            hi.im = hi.im.max(z.im + r);
        };
        let mut max_radius: f64 = 0.0;
        let end = self.sim.map_or(0.0, |s| swarmflow::sim::step_count(s.duration, s.dt) * s.dt);
        for o in &self.obstacles {
            let ob = &o.obstacle;
            add(ob.center, ob.radius);
            max_radius = max_radius.max(ob.radius);
            // Where a moving body goes during the run.
            match &ob.motion {
                None => {}
                Some(swarmflow::flow::Motion::Velocity(_)) => add(ob.center_at(end), ob.radius),
                Some(swarmflow::flow::Motion::Path(p)) => {
                    for q in p.iter().filter(|q| q.t > 0.0 && q.t < end) {
                        add(q.at, ob.radius);
                    }
                    add(ob.center_at(end), ob.radius);
                }
            }
        }
        for s in &self.flow.sinks {
            add(s.at, 0.0);
        }
        if let Some(a) = &self.agents {
            match &a.starts {
                Starts::Positions(p) => p.iter().for_each(|&z| add(z, 0.0)),
                Starts::Random { min, max, .. } => {
                    add(*min, 0.0);
                    add(*max, 0.0);
                }
            }
        }
        if let Some(g) = self.goal() {
            add(g.direction * g.x, 0.0);
        }
        if !lo.re.is_finite() {
            lo = Complex64::new(0.0, 0.0);
            hi = lo;
        }
        let extent = (hi.re - lo.re).max(hi.im - lo.im);
        let pad = (0.25 * extent).max(2.0 * max_radius).max(1.0);
        Region::new(lo - Complex64::new(pad, pad), hi + Complex64::new(pad, pad))
    }

    /// The resolved scenario as TOML: every default filled in, so a run can
    /// be repeated from it alone. `stuck_speed` is the absolute value used.
    /// Fails (with the reason) only where TOML cannot hold a value.
    pub fn to_resolved_toml(&self, stuck_speed: Option<f64>) -> Result<String, String> {
        resolved::write(self, stuck_speed)
    }
}

/// The first sentence of `text`: up to the first ". " after a word of
/// more than three letters ("Fig. 10" and "e.g. " do not end one), at
/// most about 72 characters (cut at a word, with an ellipsis: a title
/// that fits over the drawing).
fn first_sentence(text: &str) -> String {
    let mut end = text.len();
    for (i, _) in text.match_indices(". ") {
        let word = text[..i].rsplit(|c: char| !c.is_alphanumeric()).next().unwrap_or("");
        if word.chars().count() > 3 {
            end = i;
            break;
        }
    }
    let sentence = text[..end].trim_end_matches('.');
    if sentence.chars().count() <= 72 {
        return sentence.to_string();
    }
    let cut: String = sentence.chars().take(72).collect();
    let cut = cut.rsplit_once(' ').map_or(cut.as_str(), |(a, _)| a);
    format!("{cut}\u{2026}")
}
