//! The scenario schema (SCENARIO.md): a TOML tree walked into plain,
//! validated data. Every check names the file, line and key.

use crate::error::ScenarioError;
use crate::tree::{Node, Origin, Value};
use swarmflow::Complex64;
use swarmflow::error::FlowError;
use swarmflow::flow::{Escape, Method, Motion, Obstacle, Sink};
use swarmflow::geometry::Region;
use swarmflow::sim::robot::RobotSpec;
use swarmflow::sim::{Contact, Integrator, OnArrival};
use swarmflow::swarm::{Connectivity, Interaction, Repellent, SwarmLaws, View};

mod robot;
mod sense;

pub use sense::SenseFile;

/// The most agents a scenario may ask for: beyond this the state alone
/// would not fit in this kind of machine's memory, and the run is refused
/// before anything is allocated.
pub const MAX_AGENTS: i64 = 50_000_000;
/// The most steps a run may take.
pub const MAX_STEPS: f64 = 1e9;
/// The largest magnitude of any number in a scenario: the model squares
/// and multiplies lengths, speeds and strengths, and the results must fit
/// in `f64` (about 1.8e308).
pub const MAX_MAGNITUDE: f64 = 1e100;
/// How far from the origin a moving body may go during a run.
pub const MAX_REACH: f64 = 1e99;
/// The smallest obstacle radius, relative to the distance of its centre
/// from the origin: below it, `f64` positions near the cylinder cannot
/// tell its points apart.
pub const MIN_RELATIVE_RADIUS: f64 = 1e-12;

/// The `[flow]` table.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowSpec {
    /// `uniform = { speed, angle }`, angle in degrees.
    pub uniform: Option<UniformSpec>,
    /// The goals.
    pub sinks: Vec<Sink>,
    /// The multi-obstacle method.
    pub method: Method,
    /// `influence` (kept for the resolved file even when not thresholded).
    pub influence: f64,
    /// `influence = "auto"`: each obstacle's `R_k` from the geometry
    /// (MODEL.md section 10), set on the obstacles ([`Obstacle::threshold`]).
    pub influence_auto: bool,
    /// The escape vortex.
    pub escape: Option<Escape>,
}

/// A uniform flow as the file gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UniformSpec {
    /// Speed `U > 0`.
    pub speed: f64,
    /// Angle in degrees.
    pub angle_degrees: f64,
}

/// One `[[obstacles]]` entry.
#[derive(Debug, Clone, PartialEq)]
pub struct ObstacleSpec {
    /// The obstacle.
    pub obstacle: Obstacle,
    /// Its repellent profile.
    pub repel: Option<Repellent>,
}

/// How agents start.
#[derive(Debug, Clone, PartialEq)]
pub enum Starts {
    /// Given positions.
    Positions(Vec<Complex64>),
    /// Uniform in a box, from the seed.
    Random {
        /// How many.
        count: usize,
        /// Lower-left corner.
        min: Complex64,
        /// Upper-right corner.
        max: Complex64,
    },
}

/// The `[agents]` table.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentsSpec {
    /// Starts.
    pub starts: Starts,
    /// Radius for agent-agent collisions.
    pub radius: f64,
}

/// The `[sim]` table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimSpec {
    /// Time step.
    pub dt: f64,
    /// Duration.
    pub duration: f64,
    /// Integrator.
    pub integrator: Integrator,
    /// Seed.
    pub seed: u64,
    /// Frame interval in steps.
    pub record_every: u64,
    /// Stuck speed, absolute (`None`: `1e-3` of the speed scale).
    pub stuck_speed: Option<f64>,
    /// Stuck window in seconds.
    pub stuck_window: f64,
    /// Whether bodies are solid.
    pub contact: Contact,
    /// Whether arrived agents stay in the swarm.
    pub on_arrival: OnArrival,
}

/// A validated scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Where it came from (file path or built-in name), for messages.
    pub source: String,
    /// `name`.
    pub name: String,
    /// `description`.
    pub description: Option<String>,
    /// `[flow]`.
    pub flow: FlowSpec,
    /// `[[obstacles]]`.
    pub obstacles: Vec<ObstacleSpec>,
    /// `[swarm]` (absent: pure streamlines).
    pub swarm: Option<SwarmLaws>,
    /// `[agents]`.
    pub agents: Option<AgentsSpec>,
    /// `[goal] x`.
    pub goal: Option<f64>,
    /// `[plot] region`.
    pub plot_region: Option<Region>,
    /// `[plot] title`: the figure's caption (else the name and the first
    /// sentence of the description).
    pub plot_title: Option<String>,
    /// `[plot] color`: how agents are coloured, `"agent"`, `"group"`,
    /// `"time"` or `"speed"` (else by agent up to 10 agents, as a group
    /// above).
    pub plot_color: Option<String>,
    /// The `--set` overrides applied, as given (the figures' subtitle).
    pub overrides: Vec<String>,
    /// `[sim]`.
    pub sim: Option<SimSpec>,
    /// `[robot]` (absent: the paper's point agents).
    pub robot: Option<RobotSpec>,
    /// `[sense]` (absent: every agent sees the others exactly and at once).
    pub sense: Option<SenseFile>,
    /// Origins of things checked after parsing (for later errors).
    pub origins: Origins,
}

/// Where the parts of a scenario were written, for errors found later.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Origins {
    /// The `method` key (or the `[flow]` table).
    pub method: Option<Origin>,
    /// The `influence` key, where given.
    pub influence: Option<Origin>,
    /// Each obstacle's table.
    pub obstacles: Vec<Origin>,
    /// Each obstacle's `motion` key, where it has one.
    pub motions: Vec<Option<Origin>>,
    /// The `[agents]` table.
    pub agents: Option<Origin>,
    /// Each agent's start in `positions`, or the `random` key once.
    pub starts: Vec<Origin>,
    /// The `[sim]` table.
    pub sim: Option<Origin>,
    /// The `[robot]` table's `look_ahead` key (or the table).
    pub robot: Option<Origin>,
}

pub(crate) struct Walker<'a> {
    pub file: &'a str,
}

/// A table being read: its entries, its dotted path, and its origin.
struct Table<'n> {
    entries: &'n [(String, Node)],
    path: String,
    origin: &'n Origin,
}

impl<'a> Walker<'a> {
    fn err(&self, origin: &Origin, key: &str, message: impl Into<String>) -> ScenarioError {
        ScenarioError {
            file: self.file.to_string(),
            origin: origin.clone(),
            key: (!key.is_empty()).then(|| key.to_string()),
            message: message.into(),
        }
    }

    fn table<'n>(&self, node: &'n Node, path: &str) -> Result<Table<'n>, ScenarioError> {
        match &node.value {
            Value::Table(entries) => Ok(Table {
                entries,
                path: path.to_string(),
                origin: &node.origin,
            }),
            v => Err(self.err(&node.origin, path, format!("expected a table, got {}", v.type_name()))),
        }
    }

    fn check_keys(&self, t: &Table, allowed: &[&str]) -> Result<(), ScenarioError> {
        for (k, n) in t.entries {
            if !allowed.contains(&k.as_str()) {
                let key = join(&t.path, k);
                return Err(self.err(&n.origin, &key, format!("unknown key `{k}`; allowed here: {}", allowed.join(", "))));
            }
        }
        Ok(())
    }

    fn number(&self, n: &Node, key: &str) -> Result<f64, ScenarioError> {
        match &n.value {
            Value::Int(i) if (*i as f64).abs() <= MAX_MAGNITUDE => Ok(*i as f64),
            Value::Float(f) if f.abs() <= MAX_MAGNITUDE => Ok(*f),
            Value::Float(f) if !f.is_finite() => Err(self.err(&n.origin, key, format!("must be a finite number, got {f}"))),
            Value::Int(_) | Value::Float(_) => Err(self.err(
                &n.origin,
                key,
                format!("too large: at most {MAX_MAGNITUDE:e} in magnitude (the model's products must fit in f64); scale the scenario"),
            )),
            v => Err(self.err(&n.origin, key, format!("expected a number, got {}", v.type_name()))),
        }
    }

    fn integer(&self, n: &Node, key: &str) -> Result<i64, ScenarioError> {
        match &n.value {
            Value::Int(i) => Ok(*i),
            Value::Float(f) if f.is_infinite() => Err(self.err(&n.origin, key, "integer out of range")),
            v => Err(self.err(&n.origin, key, format!("expected an integer, got {}", v.type_name()))),
        }
    }

    fn string<'n>(&self, n: &'n Node, key: &str) -> Result<&'n str, ScenarioError> {
        match &n.value {
            Value::Str(s) => Ok(s),
            v => Err(self.err(&n.origin, key, format!("expected a string, got {}", v.type_name()))),
        }
    }

    fn point(&self, n: &Node, key: &str) -> Result<Complex64, ScenarioError> {
        match &n.value {
            Value::Array(items) if items.len() == 2 => Ok(Complex64::new(
                self.number(&items[0], &format!("{key}[0]"))?,
                self.number(&items[1], &format!("{key}[1]"))?,
            )),
            Value::Array(items) => Err(self.err(
                &n.origin,
                key,
                format!("expected a point [x, y], got an array of {} elements", items.len()),
            )),
            v => Err(self.err(&n.origin, key, format!("expected a point [x, y], got {}", v.type_name()))),
        }
    }

    fn choice<'n>(&self, n: &'n Node, key: &str, allowed: &[&str]) -> Result<&'n str, ScenarioError> {
        let s = self.string(n, key)?;
        if allowed.contains(&s) {
            Ok(s)
        } else {
            let list: Vec<String> = allowed.iter().map(|a| format!("\"{a}\"")).collect();
            Err(self.err(&n.origin, key, format!("`{s}` is not one of {}", list.join(", "))))
        }
    }

    fn positive(&self, n: &Node, key: &str) -> Result<f64, ScenarioError> {
        let v = self.number(n, key)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(&n.origin, key, format!("must be > 0, got {}", short(v))))
        }
    }

    fn non_negative(&self, n: &Node, key: &str) -> Result<f64, ScenarioError> {
        let v = self.number(n, key)?;
        if v >= 0.0 {
            Ok(v)
        } else {
            Err(self.err(&n.origin, key, format!("must be >= 0, got {}", short(v))))
        }
    }
}

impl<'n> Table<'n> {
    fn get(&self, key: &str) -> Option<&'n Node> {
        self.entries.iter().find(|(k, _)| k == key).map(|(_, n)| n)
    }
    fn key(&self, key: &str) -> String {
        join(&self.path, key)
    }
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

const TOP_KEYS: &[&str] = &[
    "name",
    "description",
    "flow",
    "obstacles",
    "swarm",
    "agents",
    "goal",
    "plot",
    "sim",
    "robot",
    "sense",
];

/// Walks a document tree into a validated scenario.
pub fn from_tree(doc: &Node, file: &str) -> Result<Scenario, ScenarioError> {
    let w = Walker { file };
    let top = w.table(doc, "")?;
    if top.entries.is_empty() {
        return Err(w.err(
            &Origin::Line(1),
            "",
            "the scenario is empty: it needs at least `name = \"...\"` and a [flow] table",
        ));
    }
    w.check_keys(&top, TOP_KEYS)?;
    let name = match top.get("name") {
        Some(n) => {
            let s = w.string(n, "name")?;
            if s.trim().is_empty() {
                return Err(w.err(&n.origin, "name", "must not be empty"));
            }
            s.to_string()
        }
        None => return Err(w.err(&Origin::Line(1), "name", "missing: every scenario needs `name = \"...\"`")),
    };
    let description = top
        .get("description")
        .map(|n| w.string(n, "description").map(str::to_string))
        .transpose()?;
    let mut origins = Origins::default();
    let flow_node = top.get("flow").ok_or_else(|| {
        w.err(
            &Origin::Line(1),
            "flow",
            "missing: every scenario needs a [flow] table with a uniform flow or sinks",
        )
    })?;
    let flow = read_flow(&w, flow_node, &mut origins)?;
    let obstacles = match top.get("obstacles") {
        None => Vec::new(),
        Some(n) => read_obstacles(&w, n, &flow, &mut origins)?,
    };
    let swarm = top.get("swarm").map(|n| read_swarm(&w, n)).transpose()?;
    let agents = top
        .get("agents")
        .map(|n| read_agents(&w, n, &obstacles, &mut origins))
        .transpose()?;
    let goal = match top.get("goal") {
        None => None,
        Some(n) => {
            let t = w.table(n, "goal")?;
            w.check_keys(&t, &["x"])?;
            let x = t
                .get("x")
                .ok_or_else(|| w.err(t.origin, "goal.x", "missing: the goal line needs `x`"))?;
            Some(w.number(x, "goal.x")?)
        }
    };
    let (mut plot_region, mut plot_title, mut plot_color) = (None, None, None);
    if let Some(n) = top.get("plot") {
        let t = w.table(n, "plot")?;
        w.check_keys(&t, &["region", "title", "color"])?;
        if let Some(r) = t.get("region") {
            w.check_keys(&w.table(r, "plot.region")?, &["min", "max"])?;
            plot_region = Some(read_box(&w, r, "plot.region")?);
        }
        if let Some(v) = t.get("title") {
            plot_title = Some(w.string(v, "plot.title")?.to_string());
        }
        if let Some(v) = t.get("color") {
            plot_color = Some(w.choice(v, "plot.color", &["agent", "group", "time", "speed"])?.to_string());
        }
    }
    let sim = match top.get("sim") {
        None => None,
        Some(n) => {
            origins.sim = Some(n.origin.clone());
            Some(read_sim(&w, n)?)
        }
    };
    if agents.is_some() && sim.is_none() {
        let o = origins.agents.clone().unwrap_or(Origin::Line(1));
        return Err(w.err(
            &o,
            "sim",
            "missing: a scenario with [agents] needs a [sim] table with `dt` and `duration`",
        ));
    }
    let count = agents.as_ref().map(|a| match &a.starts {
        Starts::Positions(p) => p.len(),
        Starts::Random { count, .. } => *count,
    });
    let robot = top.get("robot").map(|n| robot::read_robot(&w, n, count)).transpose()?;
    if let Some(n) = top.get("robot") {
        let look_ahead = match &n.value {
            Value::Table(entries) => entries.iter().find(|(k, _)| k == "look_ahead").map(|(_, v)| v.origin.clone()),
            _ => None,
        };
        origins.robot = Some(look_ahead.unwrap_or_else(|| n.origin.clone()));
    }
    let sense = top.get("sense").map(|n| sense::read_sense(&w, n, sim.as_ref())).transpose()?;
    if let (Some(sense), Some(sim), Some(count), Some(n)) = (&sense, &sim, count, top.get("sense")) {
        sense::check_ring(&w, n, &sense.spec, sim, count)?;
    }
    check_motions(&w, &obstacles, &flow, sim.as_ref(), &origins)?;
    let mut obstacles = obstacles;
    auto_thresholds(&w, &mut obstacles, &flow, sim.as_ref(), &origins)?;
    Ok(Scenario {
        source: file.to_string(),
        name,
        description,
        flow,
        obstacles,
        swarm,
        agents,
        goal,
        plot_region,
        plot_title,
        plot_color,
        overrides: Vec::new(),
        sim,
        robot,
        sense,
        origins,
    })
}

fn read_box(w: &Walker, n: &Node, key: &str) -> Result<Region, ScenarioError> {
    let t = w.table(n, key)?;
    let min = t.get("min").ok_or_else(|| w.err(t.origin, &t.key("min"), "missing"))?;
    let max = t.get("max").ok_or_else(|| w.err(t.origin, &t.key("max"), "missing"))?;
    let (lo, hi) = (w.point(min, &t.key("min"))?, w.point(max, &t.key("max"))?);
    if !(lo.re < hi.re && lo.im < hi.im) {
        return Err(w.err(
            &max.origin,
            key,
            format!(
                "`min` must be below and left of `max`: got min = [{}, {}], max = [{}, {}]",
                lo.re, lo.im, hi.re, hi.im
            ),
        ));
    }
    Ok(Region::new(lo, hi))
}

fn read_flow(w: &Walker, n: &Node, origins: &mut Origins) -> Result<FlowSpec, ScenarioError> {
    let t = w.table(n, "flow")?;
    w.check_keys(&t, &["uniform", "sinks", "method", "influence", "escape"])?;
    let uniform = match t.get("uniform") {
        None => None,
        Some(u) => {
            let ut = w.table(u, "flow.uniform")?;
            w.check_keys(&ut, &["speed", "angle"])?;
            let speed = ut.get("speed").ok_or_else(|| w.err(ut.origin, "flow.uniform.speed", "missing"))?;
            let speed = w.positive(speed, "flow.uniform.speed")?;
            let angle = ut
                .get("angle")
                .map(|a| w.number(a, "flow.uniform.angle"))
                .transpose()?
                .unwrap_or(0.0);
            Some(UniformSpec {
                speed,
                angle_degrees: angle,
            })
        }
    };
    let mut sinks = Vec::new();
    if let Some(s) = t.get("sinks") {
        let Value::Array(items) = &s.value else {
            return Err(w.err(
                &s.origin,
                "flow.sinks",
                format!("expected an array of sinks, got {}", s.value.type_name()),
            ));
        };
        for (i, item) in items.iter().enumerate() {
            let key = format!("flow.sinks[{i}]");
            let st = w.table(item, &key)?;
            w.check_keys(&st, &["at", "strength", "capture"])?;
            let at = st
                .get("at")
                .ok_or_else(|| w.err(st.origin, &st.key("at"), "missing: the sink's position [x, y]"))?;
            let strength = st.get("strength").ok_or_else(|| w.err(st.origin, &st.key("strength"), "missing"))?;
            sinks.push(Sink {
                at: w.point(at, &st.key("at"))?,
                strength: w.positive(strength, &st.key("strength"))?,
                capture: st
                    .get("capture")
                    .map(|c| w.non_negative(c, &st.key("capture")))
                    .transpose()?
                    .unwrap_or(0.0),
            });
        }
    }
    if uniform.is_none() && sinks.is_empty() {
        return Err(w.err(
            &n.origin,
            "flow",
            "needs a uniform flow (`uniform = { speed = ... }`) or at least one sink",
        ));
    }
    let (influence, influence_auto) = match t.get("influence") {
        None => (3.0, false),
        Some(i) if matches!(&i.value, Value::Str(s) if s == "auto") => (3.0, true),
        Some(i) if matches!(i.value, Value::Int(_) | Value::Float(_)) => (w.positive(i, "flow.influence")?, false),
        Some(i) => {
            return Err(w.err(
                &i.origin,
                "flow.influence",
                format!("expected a number > 0 or \"auto\", got {}", i.value.type_name()),
            ));
        }
    };
    origins.influence = t.get("influence").map(|i| i.origin.clone());
    let method = match t.get("method") {
        None => {
            origins.method = Some(n.origin.clone());
            Method::Exact
        }
        Some(m) => {
            origins.method = Some(m.origin.clone());
            match w.choice(m, "flow.method", &["exact", "thresholded", "superposed"])? {
                "exact" => Method::Exact,
                "thresholded" => Method::Thresholded { influence },
                _ => Method::Superposed,
            }
        }
    };
    let escape = match t.get("escape") {
        None => None,
        Some(e) => {
            let et = w.table(e, "flow.escape")?;
            w.check_keys(&et, &["gain", "omega"])?;
            Some(Escape {
                gain: et.get("gain").map(|g| w.number(g, "flow.escape.gain")).transpose()?.unwrap_or(1.5),
                omega: et
                    .get("omega")
                    .map(|g| w.positive(g, "flow.escape.omega"))
                    .transpose()?
                    .unwrap_or(1.0),
            })
        }
    };
    Ok(FlowSpec {
        uniform,
        sinks,
        method,
        influence,
        influence_auto,
        escape,
    })
}

/// `influence = "auto"` (MODEL.md section 10): for each obstacle the
/// largest `R_k` whose band `2 R_k` reaches no other circle over the run
/// (`2 R_k <= d_kj - a_j`, `d_kj` the centres' closest approach), never
/// less than `a_k`: refused, with the pair, where even that band reaches
/// another circle. A lone obstacle's `R_k` is infinite (its image
/// everywhere: the superposed flow).
fn auto_thresholds(
    w: &Walker,
    obstacles: &mut [ObstacleSpec],
    flow: &FlowSpec,
    sim: Option<&SimSpec>,
    origins: &Origins,
) -> Result<(), ScenarioError> {
    if !(flow.influence_auto && matches!(flow.method, Method::Thresholded { .. })) {
        return Ok(());
    }
    let end = sim.map_or(0.0, |s| swarmflow::sim::step_count(s.duration, s.dt) * s.dt);
    let list: Vec<Obstacle> = obstacles.iter().map(|o| o.obstacle.clone()).collect();
    let origin = origins.influence.clone().unwrap_or(Origin::Default);
    for (k, o) in list.iter().enumerate() {
        let mut r = f64::INFINITY;
        let mut by = None;
        for (j, p) in list.iter().enumerate().filter(|(j, _)| *j != k) {
            let d = if o.moves() || p.moves() {
                swarmflow::flow::motion::closest_approach(o, p, 0.0, end).1
            } else {
                swarmflow::geometry::abs(o.center - p.center)
            };
            let room = 0.5 * (d - p.radius);
            if room < r {
                r = room;
                by = Some((j, d));
            }
        }
        if let Some((j, d)) = by
            && !(r >= o.radius)
        {
            return Err(w.err(
                &origin,
                "flow.influence",
                format!(
                    "\"auto\": the band of obstacles[{k}] (twice its radius, {}) reaches obstacles[{j}] ({d:.4} from its centre{}, radius {}): no threshold keeps each obstacle's correction off the other circles; use method = \"exact\", or a number",
                    short(2.0 * o.radius),
                    if o.moves() || list[j].moves() { " at their closest" } else { "" },
                    short(list[j].radius)
                ),
            ));
        }
        obstacles[k].obstacle.threshold = Some(r);
    }
    Ok(())
}

fn read_obstacles(w: &Walker, n: &Node, flow: &FlowSpec, origins: &mut Origins) -> Result<Vec<ObstacleSpec>, ScenarioError> {
    let Value::Array(items) = &n.value else {
        return Err(w.err(
            &n.origin,
            "obstacles",
            format!("expected an array of tables ([[obstacles]]), got {}", n.value.type_name()),
        ));
    };
    let mut out: Vec<ObstacleSpec> = Vec::new();
    for (k, item) in items.iter().enumerate() {
        let key = format!("obstacles[{k}]");
        let t = w.table(item, &key)?;
        w.check_keys(&t, &["center", "radius", "body", "circulation", "repel", "motion"])?;
        let motion = t.get("motion").map(|m| read_motion(w, m, &t.key("motion"))).transpose()?;
        let center = match (t.get("center"), &motion) {
            (Some(c), _) => {
                let center = w.point(c, &t.key("center"))?;
                if let Some(m @ Motion::Path(_)) = &motion {
                    let at0 = m.position(center, 0.0);
                    if (at0 - center).norm() > 1e-9 * (1.0 + at0.norm()) {
                        return Err(w.err(
                            &c.origin,
                            &t.key("center"),
                            format!(
                                "[{}, {}] is not where motion.path puts the body at t = 0 ([{}, {}]); leave `center` out, or make them agree",
                                center.re, center.im, at0.re, at0.im
                            ),
                        ));
                    }
                }
                center
            }
            (None, Some(m @ Motion::Path(_))) => m.position(Complex64::new(0.0, 0.0), 0.0),
            (None, _) => return Err(w.err(t.origin, &t.key("center"), "missing: the obstacle's centre [x, y]")),
        };
        let radius = t
            .get("radius")
            .ok_or_else(|| w.err(t.origin, &t.key("radius"), "missing: the flow cylinder's radius"))?;
        let radius_node = radius;
        let radius = w.positive(radius, &t.key("radius"))?;
        if radius < MIN_RELATIVE_RADIUS * center.norm() {
            return Err(w.err(
                &radius_node.origin,
                &t.key("radius"),
                format!(
                    "{} is below 1e-12 of its centre's distance from the origin ({}): f64 positions there are about {} apart, too coarse for this circle; make it larger or move the scenario nearer the origin",
                    short(radius),
                    short(center.norm()),
                    short(center.norm() * f64::EPSILON)
                ),
            ));
        }
        let body = match t.get("body") {
            None => radius,
            Some(b) => {
                let v = w.positive(b, &t.key("body"))?;
                if v > radius {
                    return Err(w.err(
                        &b.origin,
                        &t.key("body"),
                        format!("the body ({v}) must not be larger than the flow cylinder (radius = {radius})"),
                    ));
                }
                v
            }
        };
        let circulation = t
            .get("circulation")
            .map(|c| w.number(c, &t.key("circulation")))
            .transpose()?
            .unwrap_or(0.0);
        let repel = match t.get("repel") {
            None => None,
            Some(r) => {
                let rk = t.key("repel");
                let rt = w.table(r, &rk)?;
                w.check_keys(&rt, &["strength", "width", "reach"])?;
                let strength = rt
                    .get("strength")
                    .ok_or_else(|| w.err(rt.origin, &rt.key("strength"), "missing: A"))?;
                let width = rt.get("width").ok_or_else(|| w.err(rt.origin, &rt.key("width"), "missing: l"))?;
                let repel = Repellent {
                    strength: w.non_negative(strength, &rt.key("strength"))?,
                    width: w.positive(width, &rt.key("width"))?,
                    reach: rt.get("reach").map(|m| w.positive(m, &rt.key("reach"))).transpose()?.unwrap_or(1.5),
                };
                // The push is (A / l) (x - b) exp(-|x - b|^2 / l): where A / l
                // overflows it is no number anywhere, whatever dt is.
                if !(repel.strength / repel.width).is_finite() {
                    return Err(w.err(
                        &width.origin,
                        &rt.key("width"),
                        format!(
                            "{} is too small for strength {}: A / l overflows f64, so the push is not a number anywhere; a width of at least {} is needed",
                            short(repel.width),
                            short(repel.strength),
                            short(repel.strength / f64::MAX * 2.0)
                        ),
                    ));
                }
                Some(repel)
            }
        };
        let mut obstacle = Obstacle::new(center, radius).with_circulation(circulation);
        obstacle.body = body;
        obstacle.motion = motion;
        for (i, s) in flow.sinks.iter().enumerate() {
            let d = (s.at - center).norm();
            if d <= radius {
                return Err(w.err(
                    t.origin,
                    &key,
                    format!("flow.sinks[{i}] at [{}, {}] lies inside this obstacle (radius {radius}); every sink must be outside every obstacle", s.at.re, s.at.im),
                ));
            }
        }
        origins.obstacles.push(t.origin.clone());
        origins.motions.push(t.get("motion").map(|m| m.origin.clone()));
        out.push(ObstacleSpec { obstacle, repel });
    }
    let disks: Vec<(Complex64, f64)> = out.iter().map(|o| (o.obstacle.center, o.obstacle.radius)).collect();
    if let Some((j, k)) = swarmflow::geometry::first_overlap(&disks) {
        let (a, b) = (&out[j].obstacle, &out[k].obstacle);
        let d = swarmflow::geometry::abs(a.center - b.center);
        return Err(w.err(
            &origins.obstacles[k],
            &format!("obstacles[{k}]"),
            format!(
                "overlaps obstacles[{j}]: centres {d} apart, radii {} + {}; obstacles must not overlap or touch",
                a.radius, b.radius
            ),
        ));
    }
    Ok(out)
}

/// Moving obstacles stay apart, and off every sink, over the whole run
/// (`t` from 0 to the last state; 0 alone without a `[sim]`).
fn check_motions(
    w: &Walker,
    obstacles: &[ObstacleSpec],
    flow: &FlowSpec,
    sim: Option<&SimSpec>,
    origins: &Origins,
) -> Result<(), ScenarioError> {
    if !obstacles.iter().any(|o| o.obstacle.moves()) {
        return Ok(());
    }
    let end = sim.map_or(0.0, |s| swarmflow::sim::step_count(s.duration, s.dt) * s.dt);
    let list: Vec<Obstacle> = obstacles.iter().map(|o| o.obstacle.clone()).collect();
    let at = |k: usize| {
        origins
            .motions
            .get(k)
            .cloned()
            .flatten()
            .or_else(|| origins.obstacles.get(k).cloned())
            .unwrap_or(Origin::Line(1))
    };
    // Of a pair, the one to name: the moving one (the second, unless only
    // the first moves), then the other.
    let moving_first = |first: usize, second: usize| if list[second].moves() { (second, first) } else { (first, second) };
    // Bodies stay where the model's numbers fit (the default plot region
    // around them too, so that the resolved file reads back).
    for (k, o) in list.iter().enumerate() {
        let Some(m) = &o.motion else { continue };
        let mut times = vec![0.0, end];
        if let Motion::Path(p) = m {
            times.extend(p.iter().map(|q| q.t).filter(|&t| t > 0.0 && t < end));
        }
        if let Some(&t) = times.iter().find(|&&t| !(o.center_at(t).norm() <= MAX_REACH)) {
            let b = o.center_at(t);
            return Err(w.err(
                &at(k),
                &format!("obstacles[{k}].motion"),
                format!(
                    "takes the body to ({}, {}) by t = {}, beyond {MAX_REACH:e} of the origin (the scenario's numbers are held to 1e100, and the plot region around the bodies must fit too)",
                    short(b.re),
                    short(b.im),
                    short(t)
                ),
            ));
        }
    }
    let exact = match flow.method {
        Method::Exact => swarmflow::flow::motion::check_exact_motions(&list, &flow.sinks, 0.0, end),
        _ => Ok(()),
    };
    let apart = swarmflow::flow::motion::check_motions(&list, &flow.sinks, 0.0, end);
    if apart.is_ok()
        && let Err((time, FlowError::ExactTooClose { first, second, gap, .. })) = exact
    {
        let (k, j) = moving_first(first, second);
        return Err(w.err(
            &at(k),
            &format!("obstacles[{k}].motion"),
            format!(
                "comes within {} of obstacles[{j}] at t = {}: too close for the exact flow's series to resolve (more than 1024 Laurent terms); keep the bodies further apart, or use flow.method = \"thresholded\"",
                short(gap),
                short(time)
            ),
        ));
    }
    match apart {
        Ok(()) => Ok(()),
        Err(FlowError::OverlapInMotion {
            first,
            second,
            time,
            distance,
            radii,
        }) => {
            // Name the moving one (the second, unless only the first moves).
            let (k, j) = moving_first(first, second);
            Err(w.err(
                &at(k),
                &format!("obstacles[{k}].motion"),
                format!(
                    "overlaps obstacles[{j}] during the run: at t = {} (the closest approach) their centres are {} apart, the radii sum {}; moving obstacles must never overlap or touch while the run lasts (t from 0 to {})",
                    short(time),
                    short(distance),
                    short(radii),
                    short(end)
                ),
            ))
        }
        Err(FlowError::SinkInMotion {
            sink,
            obstacle,
            time,
            distance,
            radius,
        }) => Err(w.err(
            &at(obstacle),
            &format!("obstacles[{obstacle}].motion"),
            format!(
                "covers flow.sinks[{sink}] during the run: at t = {} (the closest approach) the sink is {} from the centre, radius {}; every sink must stay outside every obstacle while the run lasts",
                short(time),
                short(distance),
                short(radius)
            ),
        )),
        Err(e) => Err(w.err(&Origin::Line(1), "obstacles", e.to_string())),
    }
}

/// `motion = { velocity = [vx, vy] }` or `motion = { path = [[t, x, y], ...] }`.
fn read_motion(w: &Walker, n: &Node, key: &str) -> Result<Motion, ScenarioError> {
    let t = w.table(n, key)?;
    w.check_keys(&t, &["velocity", "path"])?;
    let motion = match (t.get("velocity"), t.get("path")) {
        (Some(v), None) => Motion::Velocity(w.point(v, &t.key("velocity"))?),
        (None, Some(p)) => {
            let pk = t.key("path");
            let Value::Array(items) = &p.value else {
                return Err(w.err(
                    &p.origin,
                    &pk,
                    format!("expected an array of points [t, x, y], got {}", p.value.type_name()),
                ));
            };
            if items.len() < 2 {
                return Err(w.err(
                    &p.origin,
                    &pk,
                    format!("a path needs at least two points [t, x, y], got {}", items.len()),
                ));
            }
            let mut points = Vec::with_capacity(items.len());
            for (i, item) in items.iter().enumerate() {
                let ik = format!("{pk}[{i}]");
                let Value::Array(v) = &item.value else {
                    return Err(w.err(
                        &item.origin,
                        &ik,
                        format!("expected a point [t, x, y], got {}", item.value.type_name()),
                    ));
                };
                if v.len() != 3 {
                    return Err(w.err(
                        &item.origin,
                        &ik,
                        format!("expected a point [t, x, y], got an array of {} elements", v.len()),
                    ));
                }
                let time = w.number(&v[0], &format!("{ik}[0]"))?;
                let x = w.number(&v[1], &format!("{ik}[1]"))?;
                let y = w.number(&v[2], &format!("{ik}[2]"))?;
                if let Some(&(prev, _, _)) = points.last()
                    && !(time > prev)
                {
                    return Err(w.err(
                        &v[0].origin,
                        &format!("{ik}[0]"),
                        format!("times must be strictly increasing: t = {time} follows t = {prev}"),
                    ));
                }
                points.push((time, x, y));
            }
            Motion::path(&points)
        }
        (Some(_), Some(p)) => {
            return Err(w.err(&p.origin, key, "give either `velocity` or `path`, not both"));
        }
        (None, None) => return Err(w.err(t.origin, key, "expected `velocity = [vx, vy]` or `path = [[t, x, y], ...]`")),
    };
    motion.check().map_err(|m| w.err(t.origin, key, m))?;
    Ok(motion)
}

fn read_swarm(w: &Walker, n: &Node) -> Result<SwarmLaws, ScenarioError> {
    let t = w.table(n, "swarm")?;
    w.check_keys(
        &t,
        &[
            "attraction",
            "repulsion",
            "spread",
            "sensor_range",
            "view",
            "connectivity",
            "switching",
        ],
    )?;
    let d = Interaction::default();
    let interaction = Interaction {
        attraction: t
            .get("attraction")
            .map(|v| w.positive(v, "swarm.attraction"))
            .transpose()?
            .unwrap_or(d.attraction),
        repulsion: t
            .get("repulsion")
            .map(|v| w.non_negative(v, "swarm.repulsion"))
            .transpose()?
            .unwrap_or(d.repulsion),
        spread: t
            .get("spread")
            .map(|v| w.positive(v, "swarm.spread"))
            .transpose()?
            .unwrap_or(d.spread),
    };
    let sensor_range = t
        .get("sensor_range")
        .map(|v| w.positive(v, "swarm.sensor_range"))
        .transpose()?
        .unwrap_or(f64::INFINITY);
    let view = match t.get("view") {
        None => View::Front,
        Some(v) => match w.choice(v, "swarm.view", &["front", "all"])? {
            "front" => View::Front,
            _ => View::All,
        },
    };
    let connectivity = match t.get("connectivity") {
        None => Connectivity::All,
        Some(v) => match w.choice(v, "swarm.connectivity", &["all", "line-of-sight", "random"])? {
            "all" => Connectivity::All,
            "line-of-sight" => Connectivity::LineOfSight,
            _ => Connectivity::Random,
        },
    };
    let switching = match t.get("switching") {
        None => None,
        Some(s) => {
            let st = w.table(s, "swarm.switching")?;
            w.check_keys(&st, &["distance"])?;
            let d = st
                .get("distance")
                .ok_or_else(|| w.err(st.origin, "swarm.switching.distance", "missing"))?;
            Some(w.positive(d, "swarm.switching.distance")?)
        }
    };
    Ok(SwarmLaws {
        interaction,
        sensor_range,
        view,
        connectivity,
        switching,
    })
}

fn read_agents(w: &Walker, n: &Node, _obstacles: &[ObstacleSpec], origins: &mut Origins) -> Result<AgentsSpec, ScenarioError> {
    let t = w.table(n, "agents")?;
    origins.agents = Some(n.origin.clone());
    w.check_keys(&t, &["positions", "random", "radius"])?;
    let starts = match (t.get("positions"), t.get("random")) {
        (Some(_), Some(r)) => return Err(w.err(&r.origin, "agents", "give exactly one of `positions` and `random`, not both")),
        (None, None) => {
            return Err(w.err(
                &n.origin,
                "agents",
                "needs `positions = [[x, y], ...]` or `random = { count, min, max }`",
            ));
        }
        (Some(p), None) => {
            let Value::Array(items) = &p.value else {
                return Err(w.err(
                    &p.origin,
                    "agents.positions",
                    format!("expected an array of points [[x, y], ...], got {}", p.value.type_name()),
                ));
            };
            if items.is_empty() {
                return Err(w.err(&p.origin, "agents.positions", "must list at least one agent"));
            }
            if items.len() as i64 > MAX_AGENTS {
                return Err(w.err(&p.origin, "agents.positions", format!("too many agents (at most {MAX_AGENTS})")));
            }
            let pts = items
                .iter()
                .enumerate()
                .map(|(i, it)| w.point(it, &format!("agents.positions[{i}]")))
                .collect::<Result<Vec<_>, _>>()?;
            origins.starts = items.iter().map(|it| it.origin.clone()).collect();
            Starts::Positions(pts)
        }
        (None, Some(r)) => {
            let rt = w.table(r, "agents.random")?;
            w.check_keys(&rt, &["count", "min", "max"])?;
            let c = rt.get("count").ok_or_else(|| w.err(rt.origin, "agents.random.count", "missing"))?;
            let count = w.integer(c, "agents.random.count")?;
            if count < 1 {
                return Err(w.err(&c.origin, "agents.random.count", format!("must be at least 1, got {count}")));
            }
            if count > MAX_AGENTS {
                return Err(w.err(
                    &c.origin,
                    "agents.random.count",
                    format!("{count} agents would not fit in memory (at most {MAX_AGENTS}, about 100 bytes each)"),
                ));
            }
            let bx = read_box(w, r, "agents.random")?;
            origins.starts = vec![r.origin.clone()];
            Starts::Random {
                count: count as usize,
                min: bx.min,
                max: bx.max,
            }
        }
    };
    let radius = t
        .get("radius")
        .map(|v| w.non_negative(v, "agents.radius"))
        .transpose()?
        .unwrap_or(0.0);
    Ok(AgentsSpec { starts, radius })
}

fn read_sim(w: &Walker, n: &Node) -> Result<SimSpec, ScenarioError> {
    let t = w.table(n, "sim")?;
    w.check_keys(
        &t,
        &[
            "dt",
            "duration",
            "integrator",
            "seed",
            "record_every",
            "stuck_speed",
            "stuck_window",
            "contact",
            "on_arrival",
        ],
    )?;
    let dt = t.get("dt").ok_or_else(|| w.err(t.origin, "sim.dt", "missing: the time step"))?;
    let dt_v = w.positive(dt, "sim.dt")?;
    let du = t
        .get("duration")
        .ok_or_else(|| w.err(t.origin, "sim.duration", "missing: how long to simulate, in seconds"))?;
    let duration = w.positive(du, "sim.duration")?;
    let steps = swarmflow::sim::step_count(duration, dt_v);
    if !(steps <= MAX_STEPS) {
        return Err(w.err(
            &dt.origin,
            "sim.dt",
            format!("duration / dt gives {steps:e} steps, more than the {MAX_STEPS:e} allowed"),
        ));
    }
    if steps < 1.0 {
        return Err(w.err(
            &du.origin,
            "sim.duration",
            format!(
                "gives no step: duration / dt = {:e}, and a run takes ceil(duration / dt - 1e-9) steps",
                duration / dt_v
            ),
        ));
    }
    let integrator = match t.get("integrator") {
        None => Integrator::Euler,
        Some(v) => match w.choice(v, "sim.integrator", &["euler", "rk4"])? {
            "euler" => Integrator::Euler,
            _ => Integrator::Rk4,
        },
    };
    let seed = match t.get("seed") {
        None => 0,
        Some(s) => {
            let v = w.integer(s, "sim.seed")?;
            if v < 0 {
                return Err(w.err(&s.origin, "sim.seed", format!("must be >= 0, got {v}")));
            }
            v as u64
        }
    };
    let record_every = match t.get("record_every") {
        None => 1,
        Some(s) => {
            let v = w.integer(s, "sim.record_every")?;
            if v < 1 {
                return Err(w.err(&s.origin, "sim.record_every", format!("must be at least 1, got {v}")));
            }
            v as u64
        }
    };
    let stuck_speed = t.get("stuck_speed").map(|v| w.non_negative(v, "sim.stuck_speed")).transpose()?;
    let stuck_window = t
        .get("stuck_window")
        .map(|v| w.positive(v, "sim.stuck_window"))
        .transpose()?
        .unwrap_or(1.0);
    let contact = match t.get("contact") {
        None => Contact::Stop,
        Some(v) => match w.choice(v, "sim.contact", &["stop", "pass"])? {
            "stop" => Contact::Stop,
            _ => Contact::Pass,
        },
    };
    let on_arrival = match t.get("on_arrival") {
        None => OnArrival::Stay,
        Some(v) => match w.choice(v, "sim.on_arrival", &["stay", "retire"])? {
            "stay" => OnArrival::Stay,
            _ => OnArrival::Retire,
        },
    };
    Ok(SimSpec {
        contact,
        on_arrival,
        dt: dt_v,
        duration,
        integrator,
        seed,
        record_every,
        stuck_speed,
        stuck_window,
    })
}

/// A number as written, or in scientific notation where that would take
/// many digits (as the messages print numbers).
pub fn short(v: f64) -> String {
    if v != 0.0 && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}
