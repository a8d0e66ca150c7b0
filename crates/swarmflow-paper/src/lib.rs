//! The paper's claims as checks (Ye, Wang and Tanaka, "Coordinated motion
//! control of swarms with dynamic connectivity in potential flows"): for
//! each reproduced figure (1-4, 7-11), the built-in scenarios it runs, the
//! claim the paper makes of it, the metrics that decide it, and whether it
//! holds.
//!
//! [`reproduce`] walks the figures with a [`Runner`], which computes the
//! stagnation points of a flow and runs a scenario. [`Headless`] only
//! computes; the command-line tool's `paper` command writes every run's
//! files and figures as it goes; tests and Python call [`reproduce`] with
//! [`Headless`], so the claims are checked without the binary.

pub mod comparisons;
pub mod robots;
pub mod robustness;
pub mod scaling;

use serde_json::{Value, json};
use swarmflow::Complex64;
use swarmflow::flow::stagnation;
use swarmflow::sim::Metrics;
pub(crate) use swarmflow_io::finite_or_null;
use swarmflow_io::metrics_json;
use swarmflow_scenario::{Scenario, ScenarioError};

/// How a row's claim fares over seeds (`paper --seeds N`).
#[derive(Debug, Clone, PartialEq)]
pub struct OverSeeds {
    /// How many seeds.
    pub seeds: usize,
    /// On how many the claim held.
    pub held: usize,
    /// The 95% Wilson interval of the fraction that holds.
    pub interval: (f64, f64),
}

impl OverSeeds {
    /// The fraction of seeds on which the claim held.
    pub fn fraction(&self) -> f64 {
        self.held as f64 / self.seeds.max(1) as f64
    }

    /// The verdict over the seeds: `"every seed"`, `"some seeds"` or
    /// `"no seed"`.
    pub fn verdict(&self) -> &'static str {
        match self.held {
            0 => "no seed",
            k if k == self.seeds => "every seed",
            _ => "some seeds",
        }
    }

    /// The verdict in words, with the count and the interval: "on every
    /// seed (20 of 20, 95% [0.84, 1.00])", "on 7 of 20 seeds (95% [0.18,
    /// 0.57])", "on no seed (0 of 20, ...)".
    pub fn words(&self) -> String {
        let (lo, hi) = self.interval;
        match self.verdict() {
            "every seed" => format!("on every seed ({} of {}, 95% [{lo:.2}, {hi:.2}])", self.held, self.seeds),
            "no seed" => format!("on no seed (0 of {}, 95% [{lo:.2}, {hi:.2}])", self.seeds),
            _ => format!("on {} of {} seeds (95% [{lo:.2}, {hi:.2}])", self.held, self.seeds),
        }
    }
}

/// The headline of a table: how many claims hold. Without seeds the
/// verdicts are the built-in starts' (one run each), and it says how to
/// judge them over seeds; with them, the rows that start at random are
/// counted by their verdict over the seeds, and the comparisons (of
/// [`comparisons::comparisons`]) by theirs, each that holds on some seeds
/// only named with its count.
pub fn headline(rows: &[Figure], comparisons: &[Value]) -> String {
    let judged: Vec<&OverSeeds> = rows.iter().filter_map(|r| r.over_seeds.as_ref()).collect();
    if judged.is_empty() {
        let held = rows.iter().filter(|r| r.holds).count();
        return format!(
            "{held} of {} claims hold for the built-in starts (one run each; `swarmflow paper --seeds 20` judges the rows that start at random over 20 seeds)",
            rows.len()
        );
    }
    let seeds = judged[0].seeds;
    let fixed: Vec<&Figure> = rows.iter().filter(|r| r.over_seeds.is_none()).collect();
    let count = |v: &str| judged.iter().filter(|o| o.verdict() == v).count();
    let mut line = format!(
        "over {seeds} seeds, {} of {} claims that start at random hold on every seed, {} on some, {} on none; {} of {} with fixed starts or judged over their own seeds hold",
        count("every seed"),
        judged.len(),
        count("some seeds"),
        count("no seed"),
        fixed.iter().filter(|r| r.holds).count(),
        fixed.len()
    );
    let verdicts: Vec<&Value> = comparisons.iter().filter(|c| c.get("verdict").is_some()).collect();
    if !verdicts.is_empty() {
        let of = |v: &str| verdicts.iter().filter(|c| c["verdict"] == v).count();
        let some: Vec<String> = verdicts
            .iter()
            .filter(|c| c["verdict"] == "some seeds")
            .map(|c| format!("{}: {} of {}", c["name"].as_str().unwrap_or(""), c["held"], c["seeds"]))
            .collect();
        line.push_str(&format!(
            "; of {} comparisons on the same seeds, {} hold on every seed, {} on some{}, {} on none",
            verdicts.len(),
            of("every seed"),
            of("some seeds"),
            if some.is_empty() {
                String::new()
            } else {
                format!(" ({})", some.join("; "))
            },
            of("no seed")
        ));
    }
    line
}

/// One row of the table: a figure and its claim.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// The paper's figure number (`"7"`).
    pub figure: &'static str,
    /// The main built-in scenario.
    pub scenario: &'static str,
    /// Every built-in scenario the row runs.
    pub scenarios: Vec<&'static str>,
    /// The claim, with the numbers that decide it.
    pub claim: String,
    /// Whether it holds.
    pub holds: bool,
    /// The metrics (as in `metrics.json` for the rows that run a swarm).
    pub metrics: Value,
    /// The files the runner wrote for it (none for [`Headless`]).
    pub files: Vec<String>,
    /// Over seeds, for a row whose scenarios start at random
    /// ([`over_seeds`]).
    pub over_seeds: Option<OverSeeds>,
}

/// What a run gives the table.
#[derive(Debug, Clone)]
pub struct PaperRun {
    /// Its metrics.
    pub metrics: Metrics,
    /// Its metrics as `metrics.json` has them.
    pub json: Value,
    /// The swarm radius averaged over every state.
    pub mean_swarm_radius: f64,
    /// The files the runner wrote.
    pub files: Vec<String>,
}

/// Computes what the table needs: the stagnation points of a built-in
/// flow, and a built-in scenario's run.
pub trait Runner {
    /// The runner's error.
    type Error;
    /// The stagnation points of scenario `name` at `t = 0` in its plot
    /// region (`stem`: the figure's file name), and the files written.
    fn flow(&mut self, name: &str, stem: &str) -> Result<(Vec<Complex64>, Vec<String>), Self::Error>;
    /// A run of scenario `name` with `overrides` (`stem`: its name in files).
    fn run(&mut self, name: &str, stem: &str, overrides: &[String]) -> Result<PaperRun, Self::Error>;

    /// A chart of a row (`stem`: its name in files), and the files
    /// written: none by default.
    fn chart(&mut self, stem: &str, svg: &str) -> Result<Vec<String>, Self::Error> {
        let _ = (stem, svg);
        Ok(Vec::new())
    }
}

/// A runner that computes and writes nothing, on the current rayon pool.
#[derive(Debug, Default, Clone, Copy)]
pub struct Headless;

/// A failure of [`Headless`]: a scenario error, or a run that failed.
#[derive(Debug, Clone)]
pub enum PaperError {
    /// A built-in scenario could not be read or built.
    Scenario(ScenarioError),
    /// A run failed.
    Run(String),
}

impl std::fmt::Display for PaperError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PaperError::Scenario(e) => write!(f, "{e}"),
            PaperError::Run(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for PaperError {}

impl From<ScenarioError> for PaperError {
    fn from(e: ScenarioError) -> Self {
        PaperError::Scenario(e)
    }
}

impl Runner for Headless {
    type Error = PaperError;

    fn flow(&mut self, name: &str, _stem: &str) -> Result<(Vec<Complex64>, Vec<String>), PaperError> {
        let s = swarmflow_scenario::load(name, &[])?;
        let field = s.field()?;
        Ok((stagnation::find(&field, 0.0, s.region()).iter().map(|p| p.z).collect(), Vec::new()))
    }

    fn run(&mut self, name: &str, _stem: &str, overrides: &[String]) -> Result<PaperRun, PaperError> {
        let s = swarmflow_scenario::load(name, overrides)?;
        let started = std::time::Instant::now();
        let metrics = simulate(&s)?;
        Ok(paper_run(&s, metrics, started.elapsed().as_secs_f64(), Vec::new()))
    }
}

/// The stop flags of the reproductions under way ([`stop_when`]).
static STOP_FLAGS: std::sync::Mutex<Vec<std::sync::Arc<std::sync::atomic::AtomicBool>>> = std::sync::Mutex::new(Vec::new());

/// While the guard lives, every run of [`Headless`] (and of the rows'
/// own seeds) stops at its next state once `flag` is set, and fails with
/// "interrupted": a front end's Ctrl-C (Python's `paper()`) ends the
/// reproduction within a state's time. Several may be registered; any
/// one set stops every reproduction of the process.
pub fn stop_when(flag: std::sync::Arc<std::sync::atomic::AtomicBool>) -> StopGuard {
    STOP_FLAGS
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push(std::sync::Arc::clone(&flag));
    StopGuard(flag)
}

/// Unregisters its flag when dropped ([`stop_when`]).
pub struct StopGuard(std::sync::Arc<std::sync::atomic::AtomicBool>);

impl Drop for StopGuard {
    fn drop(&mut self) {
        STOP_FLAGS
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .retain(|f| !std::sync::Arc::ptr_eq(f, &self.0));
    }
}

fn stop_asked() -> bool {
    STOP_FLAGS
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .iter()
        .any(|f| f.load(std::sync::atomic::Ordering::Relaxed))
}

/// Watches a run for [`stop_when`]'s flags.
struct Stoppable;

impl swarmflow::sim::Observer for Stoppable {
    fn observe(&mut self, _: &swarmflow::sim::Frame) -> std::ops::ControlFlow<()> {
        std::ops::ControlFlow::Continue(())
    }

    fn stop_requested(&mut self) -> bool {
        stop_asked()
    }
}

/// Runs `s` to its end, through the run pipeline.
pub(crate) fn simulate(s: &Scenario) -> Result<Metrics, PaperError> {
    if stop_asked() {
        return Err(PaperError::Run("interrupted".into()));
    }
    let field = std::sync::Arc::new(s.field()?);
    let r = swarmflow_run::simulate(s, &field, None, &mut Stoppable).map_err(|e| match e {
        swarmflow_run::Error::Input(m) | swarmflow_run::Error::Run(m) => PaperError::Run(m),
    })?;
    if !r.metrics.complete {
        return Err(PaperError::Run("interrupted".into()));
    }
    Ok(r.metrics)
}

/// A [`PaperRun`] from a finished run: its metrics as `metrics.json`
/// has them (`mean_swarm_radius` included).
pub fn paper_run(s: &Scenario, metrics: Metrics, wall_seconds: f64, files: Vec<String>) -> PaperRun {
    let json = metrics_json(&s.name, &metrics, s.sim.map_or(1.0, |x| x.dt), wall_seconds);
    PaperRun {
        mean_swarm_radius: metrics.mean_swarm_radius,
        metrics,
        json,
        files,
    }
}

fn max_error(found: &[Complex64], expected: &[Complex64]) -> f64 {
    if found.len() != expected.len() {
        return f64::INFINITY;
    }
    expected
        .iter()
        .map(|e| found.iter().map(|f| (f - e).norm()).fold(f64::INFINITY, f64::min))
        .fold(0.0, f64::max)
}

fn points(p: &[Complex64]) -> Value {
    Value::Array(p.iter().map(|z| json!([z.re, z.im])).collect())
}

/// Every figure of the paper with its claim, computed by `runner`.
pub fn reproduce<R: Runner>(runner: &mut R) -> Result<Vec<Figure>, R::Error> {
    let mut rows: Vec<Figure> = Vec::new();
    fig01(runner, &mut rows)?;
    fig02(runner, &mut rows)?;
    fig03(runner, &mut rows)?;
    fig04(runner, &mut rows)?;
    figs07_09(runner, &mut rows)?;
    figs10_11(runner, &mut rows)?;
    moving(runner, &mut rows)?;
    Ok(rows)
}

/// Fig. 1: the stagnation points A and C of a cylinder in a uniform and in a sink flow.
fn fig01<R: Runner>(runner: &mut R, rows: &mut Vec<Figure>) -> Result<(), R::Error> {
    // Fig. 1: stagnation points A and C.
    let (pa, fa) = runner.flow("paper/fig01a", "fig01a")?;
    let (pb, fb) = runner.flow("paper/fig01b", "fig01b")?;
    let ea = max_error(&pa, &[Complex64::new(-2.0, 0.0), Complex64::new(2.0, 0.0)]);
    let eb = max_error(&pb, &[Complex64::new(-2.0, 0.0), Complex64::new(2.0, 0.0)]);
    rows.push(Figure {
        figure: "1",
        scenario: "paper/fig01a",
        scenarios: vec!["paper/fig01a", "paper/fig01b"],
        claim: "A cylinder of radius 2 in a uniform flow and in a sink flow: no streamline enters it, and the stagnation points are A = (-2, 0) and C = (2, 0) in both".into(),
        holds: ea < 1e-9 && eb < 1e-9,
        metrics: json!({"uniform": {"stagnation_points": points(&pa), "max_error": finite_or_null(ea)}, "sink": {"stagnation_points": points(&pb), "max_error": finite_or_null(eb)}}),
        files: [fa, fb].concat(),
        over_seeds: None,
    });
    Ok(())
}

/// Fig. 2: robots released upstream reach the goal around three obstacles (thresholded as the paper means it, the fixed influence and the exact method beside it).
fn fig02<R: Runner>(runner: &mut R, rows: &mut Vec<Figure>) -> Result<(), R::Error> {
    // Fig. 2: streamlines from upstream reach the goal around three obstacles.
    let seeds: Vec<String> = (0..25).map(|k| format!("[-8.9, {}]", -5.5 + 11.0 * k as f64 / 24.0)).collect();
    let over = vec![
        format!("agents.positions=[{}]", seeds.join(", ")),
        "sim.dt=0.005".into(),
        "sim.duration=40.0".into(),
        "sim.record_every=4".into(),
    ];
    // Thresholding as the paper means it: no obstacle's correction reaches
    // another circle (`influence = "auto"`, MODEL.md section 10); the
    // built-in's fixed influence 3, and the exact method, for comparison.
    let mut over_auto = over.clone();
    over_auto.push("flow.influence=\"auto\"".into());
    let PaperRun {
        metrics: r2,
        json: mut m2,
        files: f2,
        ..
    } = runner.run("paper/fig02", "fig02", &over_auto)?;
    let PaperRun {
        metrics: r2f,
        json: m2f,
        files: f2f,
        ..
    } = runner.run("paper/fig02", "fig02fixed", &over)?;
    let mut over_exact = over.clone();
    over_exact.push("flow.method=exact".into());
    let PaperRun {
        metrics: r2x,
        json: m2x,
        files: f2x,
        ..
    } = runner.run("paper/fig02", "fig02exact", &over_exact)?;
    m2["comparison_fixed_influence"] = m2f;
    m2["comparison_exact_method"] = m2x;
    // (The built-in loads and builds by every method: a failure is null.)
    m2["max_inward_normal_velocity"] = fig2_methods()
        .iter()
        .map(|(name, over)| {
            let field = swarmflow_scenario::load("paper/fig02", over).ok().and_then(|s| s.field().ok());
            (
                name.to_string(),
                field.map_or(Value::Null, |f| finite_or_null(max_inward_velocity(&f))),
            )
        })
        .collect::<serde_json::Map<_, _>>()
        .into();
    let m = &r2;
    rows.push(Figure {
        figure: "2",
        scenario: "paper/fig02",
        scenarios: vec!["paper/fig02"],
        claim: format!(
            "Addition and thresholding: 25 robots released along the upstream edge follow the flow around three obstacles to the sink without touching any (thresholded, each correction kept off the other circles: {} touch; with the fixed influence 3, whose bands overlap: {}; the exact method: {})",
            m.agents_collided.len(),
            r2f.agents_collided.len(),
            r2x.agents_collided.len()
        ),
        holds: m.agents_collided.is_empty() && m.arrived == m.agents,
        metrics: m2,
        files: [f2, f2f, f2x].concat(),
        over_seeds: None,
    });
    Ok(())
}

/// Fig. 3: a robot stuck on a stagnation point, freed by the escape vortex.
fn fig03<R: Runner>(runner: &mut R, rows: &mut Vec<Figure>) -> Result<(), R::Error> {
    // Fig. 3: stuck on a stagnation point, freed by the escape vortex.
    let PaperRun {
        metrics: ra,
        json: ma,
        files: fa,
        ..
    } = runner.run("paper/fig03a", "fig03a", &[])?;
    let PaperRun {
        metrics: rb,
        json: mb,
        files: fb,
        ..
    } = runner.run("paper/fig03b", "fig03b", &[])?;
    rows.push(Figure {
        figure: "3",
        scenario: "paper/fig03a",
        scenarios: vec!["paper/fig03a", "paper/fig03b"],
        claim: "Without escape a robot is stuck at a stagnation point; with the time-varying escape vortex every robot passes".into(),
        holds: !ra.stuck_agents.is_empty() && rb.stuck_agents.is_empty() && rb.arrived == rb.agents && rb.agents_collided.is_empty(),
        metrics: json!({"without_escape": ma, "with_escape": mb}),
        files: [fa, fb].concat(),
        over_seeds: None,
    });
    Ok(())
}

/// Fig. 4: the three cases of eq. 9.
fn fig04<R: Runner>(runner: &mut R, rows: &mut Vec<Figure>) -> Result<(), R::Error> {
    // Fig. 4: the three cases of eq. 9.
    let (u, a) = (1.0f64, 1.0f64);
    let mut m4 = serde_json::Map::new();
    let mut f4 = Vec::new();
    let mut ok4 = true;
    for (panel, c) in [("a", 1.0f64), ("b", 2.0), ("c", 3.0)] {
        let (p, f) = runner.flow(&format!("paper/fig04{panel}"), &format!("fig04{panel}"))?;
        let expected: Vec<Complex64> = if c < 2.0 * a * u {
            let b = (c / (2.0 * a * u)).asin();
            vec![
                Complex64::new(-a * b.cos(), -a * b.sin()),
                Complex64::new(a * b.cos(), -a * b.sin()),
            ]
        } else if c == 2.0 * a * u {
            vec![Complex64::new(0.0, -a)]
        } else {
            vec![Complex64::new(0.0, -(c + (c * c - 4.0 * u * u * a * a).sqrt()) / (2.0 * u))]
        };
        let e = max_error(&p, &expected);
        ok4 &= e < 1e-9;
        m4.insert(
            format!("C={c}"),
            json!({"stagnation_points": points(&p), "expected": points(&expected), "max_error": finite_or_null(e)}),
        );
        f4.extend(f);
    }
    rows.push(Figure {
        figure: "4",
        scenario: "paper/fig04a",
        scenarios: vec!["paper/fig04a", "paper/fig04b", "paper/fig04c"],
        claim: "Eq. 9: with circulation C the stagnation points move below the centre on the body (C < 2aU), meet at -ia (C = 2aU), and leave the body to -i(C + sqrt(C^2 - 4U^2a^2))/(2U) (C > 2aU)".into(),
        holds: ok4,
        metrics: Value::Object(m4),
        files: f4,
        over_seeds: None,
    });
    Ok(())
}

/// Figs. 7-9: simple superposition, switching, repellents.
fn figs07_09<R: Runner>(runner: &mut R, rows: &mut Vec<Figure>) -> Result<(), R::Error> {
    // Figs. 7-9.
    let PaperRun {
        metrics: r7,
        json: m7,
        files: f7,
        ..
    } = runner.run("paper/fig07", "fig07", &[])?;
    rows.push(Figure {
        figure: "7",
        scenario: "paper/fig07",
        scenarios: vec!["paper/fig07"],
        claim: "Simple superposition of flow and swarm lets at least one robot hit an obstacle".into(),
        holds: !r7.agents_collided.is_empty(),
        metrics: m7,
        files: f7,
        over_seeds: None,
    });
    let PaperRun {
        metrics: r8,
        json: m8,
        files: f8,
        mean_swarm_radius: spread8,
    } = runner.run("paper/fig08", "fig08", &[])?;
    rows.push(Figure {
        figure: "8",
        scenario: "paper/fig08",
        scenarios: vec!["paper/fig08"],
        claim: format!(
            "Switching: no collision, but the swarm spreads (largest swarm radius {:.2}, mean {:.2})",
            r8.max_swarm_radius, spread8
        ),
        holds: r8.agents_collided.is_empty(),
        metrics: m8,
        files: f8,
        over_seeds: None,
    });
    let PaperRun {
        metrics: r9,
        json: m9,
        files: f9,
        mean_swarm_radius: spread9,
    } = runner.run("paper/fig09", "fig09", &[])?;
    rows.push(Figure {
        figure: "9",
        scenario: "paper/fig09",
        scenarios: vec!["paper/fig09"],
        claim: format!("Repellents: no collision, and the swarm stays tighter than with switching (mean swarm radius {spread9:.2} vs {spread8:.2} in Fig. 8)"),
        holds: r9.agents_collided.is_empty() && spread9 < spread8,
        metrics: m9,
        files: f9,
        over_seeds: None,
    });
    Ok(())
}

/// Figs. 10-11 and the all-connected comparison on the same starts.
fn figs10_11<R: Runner>(runner: &mut R, rows: &mut Vec<Figure>) -> Result<(), R::Error> {
    // Figs. 10-11 and the all-connected comparison on the same starts.
    let PaperRun {
        metrics: rall,
        files: fall,
        ..
    } = runner.run("paper/fig10all", "fig10all", &[])?;
    for (fig, name, stem, what) in [
        ("10", "paper/fig10", "fig10", "line-of-sight"),
        ("11", "paper/fig11", "fig11", "random"),
    ] {
        let PaperRun {
            metrics: r,
            json: mut m,
            files: mut f,
            ..
        } = runner.run(name, stem, &[])?;
        let c_all = rall.min_clearance.unwrap_or(f64::NAN);
        let c = r.min_clearance.unwrap_or(f64::NAN);
        m["comparison_all_connected"] = json!({
            "scenario": "paper/fig10all",
            "agent_obstacle": rall.agents_collided.len(),
            "min_clearance": finite_or_null(c_all),
            "min_clearance_difference": finite_or_null(c - c_all),
        });
        f.extend(fall.clone());
        rows.push(Figure {
            figure: fig,
            scenario: name,
            scenarios: vec![name, "paper/fig10all"],
            claim: format!(
                "{} connectivity: no collision on 15 random starts; the same starts all-connected give {} collision{} (closest approach {:.3} vs {:.3})",
                if what == "random" { "Random" } else { "Line-of-sight" },
                rall.agents_collided.len(),
                if rall.agents_collided.len() == 1 { "" } else { "s" },
                c,
                c_all
            ),
            holds: r.agents_collided.is_empty(),
            metrics: m,
            files: f,
            over_seeds: None,
        });
    }
    Ok(())
}

/// Ours: moving obstacles (the paper's problem statement allows them).
fn moving<R: Runner>(runner: &mut R, rows: &mut Vec<Figure>) -> Result<(), R::Error> {
    // Ours: moving obstacles (the paper's problem statement allows them).
    let PaperRun {
        metrics: rm,
        json: mut mm,
        files: mut fm,
        ..
    } = runner.run("paper/moving", "moving", &[])?;
    let plain = [
        "flow.method=\"superposed\"".to_string(),
        "obstacles[0].repel.strength=0".into(),
        "obstacles[1].repel.strength=0".into(),
    ];
    let PaperRun {
        metrics: rp, files: fp, ..
    } = runner.run("paper/moving", "movingplain", &plain)?;
    mm["comparison_superposed_without_repellents"] = json!({
        "agent_obstacle": rp.agents_collided.len(),
        "min_clearance": rp.min_clearance.map_or(Value::Null, finite_or_null),
    });
    fm.extend(fp);
    rows.push(Figure {
        figure: "moving",
        scenario: "paper/moving",
        scenarios: vec!["paper/moving"],
        claim: format!(
            "Ours, beyond the paper: crossing the paths of two moving obstacles in the exact flow of moving cylinders with repellents, no robot touches a body and all reach the goal ({} of {}); the superposed flow without repellents on the same starts: {} robot{} touch{}",
            rm.arrived,
            rm.agents,
            rp.agents_collided.len(),
            if rp.agents_collided.len() == 1 { "" } else { "s" },
            if rp.agents_collided.len() == 1 { "es" } else { "" },
        ),
        holds: rm.agents_collided.is_empty() && rm.arrived == rm.agents,
        metrics: mm,
        files: fm,
        over_seeds: None,
    });
    Ok(())
}

/// Seeds of the rows of ours that are statistics from the start (robots,
/// robustness) when `paper --seeds` is not given.
pub const ROW_SEEDS: usize = 10;

/// The rows of ours beyond the paper's figures, on `seeds` seeds each:
/// robots with bodies ([`robots::robots`]) and what robots sense
/// ([`robustness::robustness`]).
pub fn beyond<R: Runner>(runner: &mut R, seeds: usize) -> Result<Vec<Figure>, R::Error>
where
    R::Error: From<PaperError>,
{
    Ok(vec![robots::robots(runner, seeds)?, robustness::robustness(runner, seeds)?])
}

/// Fig. 2's flow by each method: a name and its overrides (the
/// thresholded one as the paper means it, with the built-in's fixed
/// influence, exact, superposed).
fn fig2_methods() -> [(&'static str, Vec<String>); 4] {
    [
        ("thresholded_auto", vec!["flow.influence=\"auto\"".into()]),
        ("thresholded_fixed", vec![]),
        ("exact", vec!["flow.method=exact".into()]),
        ("superposed", vec!["flow.method=superposed".into()]),
    ]
}

/// The largest inward normal velocity on any circle, relative to the
/// speed scale: `max_k max_theta (-u . n)` at 720 points per circle (0
/// for a flow tangent to every circle, to round-off).
pub fn max_inward_velocity(field: &swarmflow::flow::Field) -> f64 {
    let scale = field.speed_scale().unwrap_or(1.0);
    let mut worst: f64 = 0.0;
    for o in field.obstacles() {
        for j in 0..720 {
            let n = Complex64::from_polar(1.0, std::f64::consts::TAU * j as f64 / 720.0);
            let z = o.center + n * o.radius * (1.0 + 1e-12);
            let u = field.velocity(z, 0.0);
            worst = worst.max(-(u.re * n.re + u.im * n.im));
        }
    }
    if scale > 0.0 { worst / scale } else { worst }
}

/// Fig. 2 as a fair measure, not a lottery of one release (`paper
/// --seeds`): `robots` released evenly along the upstream edge (x = -8.9,
/// y from -5.5 to 5.5) for 20 s, by each method; the fraction of them that
/// touch a body. Sets `dense_release` in the Fig. 2 row's metrics.
pub fn dense_release(rows: &mut [Figure], robots: usize) -> Result<(), PaperError> {
    let starts: Vec<String> = (0..robots)
        .map(|k| format!("[-8.9, {}]", -5.5 + 11.0 * k as f64 / (robots.max(2) - 1) as f64))
        .collect();
    let base = vec![
        format!("agents.positions=[{}]", starts.join(", ")),
        "sim.dt=0.005".into(),
        "sim.duration=20.0".into(),
        "sim.record_every=4000".into(),
    ];
    let mut out = serde_json::Map::new();
    out.insert("robots".into(), json!(robots));
    for (name, over) in fig2_methods() {
        let mut o = base.clone();
        o.extend(over);
        let r = Headless.run("paper/fig02", "fig02dense", &o)?;
        out.insert(name.into(), json!(r.metrics.agents_collided.len() as f64 / robots.max(1) as f64));
    }
    if let Some(row) = rows.iter_mut().find(|r| r.figure == "2") {
        row.metrics["dense_release"] = Value::Object(out);
    }
    Ok(())
}

/// A runner for [`over_seeds`]: a scenario with random starts runs with
/// `sim.seed` set; one without runs once (it does not depend on the seed).
struct Seeded<'c> {
    seed: u64,
    fixed: &'c std::sync::Mutex<std::collections::HashMap<(String, Vec<String>), PaperRun>>,
    random: std::collections::BTreeSet<String>,
}

impl Runner for Seeded<'_> {
    type Error = PaperError;

    fn flow(&mut self, name: &str, stem: &str) -> Result<(Vec<Complex64>, Vec<String>), PaperError> {
        Headless.flow(name, stem)
    }

    fn run(&mut self, name: &str, stem: &str, overrides: &[String]) -> Result<PaperRun, PaperError> {
        let s = swarmflow_scenario::load(name, overrides)?;
        let random = s
            .agents
            .as_ref()
            .is_some_and(|a| matches!(a.starts, swarmflow_scenario::Starts::Random { .. }));
        if random {
            self.random.insert(name.to_string());
            let mut o = overrides.to_vec();
            o.push(format!("sim.seed={}", self.seed));
            return Headless.run(name, stem, &o);
        }
        let key = (name.to_string(), overrides.to_vec());
        if let Some(r) = self.fixed.lock().unwrap_or_else(|e| e.into_inner()).get(&key) {
            return Ok(r.clone());
        }
        let r = Headless.run(name, stem, overrides)?;
        self.fixed.lock().unwrap_or_else(|e| e.into_inner()).insert(key, r.clone());
        Ok(r)
    }
}

/// The claims over seeds `0 .. n` (`paper --seeds N`): the table is made
/// again with each seed as `sim.seed` of every scenario that starts at
/// random (those that do not run once: they do not depend on it), the
/// seeds side by side on the current rayon pool; each row of `rows` that
/// runs such a scenario gets how often its claim held, with the 95%
/// Wilson interval.
pub fn over_seeds(rows: &mut [Figure], n: usize) -> Result<(), PaperError> {
    use rayon::prelude::*;
    if n == 0 {
        return Ok(());
    }
    let fixed = std::sync::Mutex::new(std::collections::HashMap::new());
    let tables: Vec<(Vec<Figure>, std::collections::BTreeSet<String>)> = (0..n as u64)
        .into_par_iter()
        .map(|seed| {
            let mut runner = Seeded {
                seed,
                fixed: &fixed,
                random: Default::default(),
            };
            reproduce(&mut runner).map(|t| (t, runner.random))
        })
        .collect::<Result<_, _>>()?;
    let random: std::collections::BTreeSet<String> = tables.iter().flat_map(|t| t.1.iter().cloned()).collect();
    let reproduced = tables.first().map_or(0, |t| t.0.len());
    for (i, row) in rows.iter_mut().enumerate() {
        // Only the paper's rows are made again per seed (ours beyond it,
        // after them, judge themselves over their own seeds).
        if i >= reproduced || !row.scenarios.iter().any(|s| random.contains(*s)) {
            continue;
        }
        let held = tables.iter().filter(|t| t.0.get(i).is_some_and(|r| r.holds)).count();
        let interval = swarmflow_study::stats::wilson(held, n).unwrap_or((0.0, 1.0));
        row.over_seeds = Some(OverSeeds { seeds: n, held, interval });
        // The claim's numbers are one run's: said so beside a verdict
        // over the seeds.
        row.claim.push_str(" (the numbers: the built-in starts)");
    }
    Ok(())
}

/// `summary.json` of a table and its comparisons (`comparisons`, where
/// there are any): `{"headline", "figures": [{"figure", "scenario",
/// "scenarios", "claim", "holds", "metrics", "files"}, ...]}`; a row
/// checked over seeds adds `seeds`, `holds_fraction` and `holds_interval`
/// (`[low, high]`, 95% Wilson).
pub fn summary_json(rows: &[Figure], comparisons: &[Value]) -> Value {
    let figures: Vec<Value> = rows
        .iter()
        .map(|r| {
            let mut v = json!({
                "figure": r.figure,
                "scenario": r.scenario,
                "scenarios": r.scenarios,
                "claim": r.claim,
                "holds": r.holds,
                "metrics": r.metrics,
                "files": r.files,
            });
            if let Some(o) = &r.over_seeds {
                // Judged over the seeds: it holds where it held on every
                // one; the built-in starts' verdict is kept beside it.
                v["holds"] = json!(o.held == o.seeds);
                v["holds_builtin"] = json!(r.holds);
                v["verdict"] = json!(o.verdict());
                v["seeds"] = json!(o.seeds);
                v["held"] = json!(o.held);
                v["holds_fraction"] = json!(o.fraction());
                v["holds_interval"] = json!([o.interval.0, o.interval.1]);
            }
            v
        })
        .collect();
    let mut summary = json!({ "headline": headline(rows, comparisons), "figures": figures });
    if !comparisons.is_empty() {
        summary["comparisons"] = Value::Array(comparisons.to_vec());
    }
    summary
}

/// `summary.md` of a table: one row per figure, its claim, whether it
/// holds, collisions, the smallest clearance and its files (rendered from
/// [`summary_json`], as the docs' tables are by [`docs_section`]).
pub fn summary_markdown(rows: &[Figure], comparisons: &[Value]) -> String {
    let mut md = String::from("# The paper's figures, reproduced by swarmflow\n\n");
    md.push_str("Ye, Wang and Tanaka, \"Coordinated motion control of swarms with dynamic connectivity in potential flows\". ");
    md.push_str("Each row runs a built-in scenario (`swarmflow show paper/figNN` prints it; where the paper gives no value the scenario's description says which are ours).\n\n");
    md.push_str(&figures_markdown(&summary_json(rows, comparisons), true));
    md.push_str("\nFull metrics per figure: `summary.json`; each run's trajectory, metrics and resolved scenario: `runs/`.\n");
    if !comparisons.is_empty() {
        md.push_str(&comparisons::markdown(comparisons));
    }
    md
}

/// The headline and the table of a `summary.json` (`files`: with the
/// column of each row's files, linked).
fn figures_markdown(summary: &Value, files: bool) -> String {
    let mut md = format!("**{}.**\n\n", upper_first(summary["headline"].as_str().unwrap_or("")));
    md.push_str("| Figure | Claim | Holds | Collisions | Min clearance |");
    md.push_str(if files {
        " Files |\n|---|---|---|---|---|---|\n"
    } else {
        "\n|---|---|---|---|---|\n"
    });
    for r in summary["figures"].as_array().into_iter().flatten() {
        let (coll, clear) = summary_numbers(&r["metrics"]);
        let yes = |v: &Value| if v.as_bool() == Some(true) { "yes" } else { "**no**" };
        let holds = match (r["seeds"].as_u64(), r["held"].as_u64()) {
            (Some(n), Some(k)) => {
                let o = OverSeeds {
                    seeds: n as usize,
                    held: k as usize,
                    interval: (
                        r["holds_interval"][0].as_f64().unwrap_or(0.0),
                        r["holds_interval"][1].as_f64().unwrap_or(1.0),
                    ),
                };
                let verdict = match o.verdict() {
                    "every seed" => format!("yes, {}", o.words()),
                    "no seed" => format!("**no**, {}", o.words()),
                    _ => format!("**{}**", o.words()),
                };
                let builtin = if r["holds_builtin"].as_bool() == Some(true) { "yes" } else { "no" };
                format!("{verdict}; the built-in starts: {builtin}")
            }
            _ => yes(&r["holds"]).to_string(),
        };
        md.push_str(&format!(
            "| {} | {} | {} | {} | {} |",
            r["figure"].as_str().unwrap_or(""),
            r["claim"].as_str().unwrap_or(""),
            holds,
            coll,
            clear
        ));
        if files {
            let links: Vec<String> = r["files"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(Value::as_str)
                .map(|f| format!("[{f}]({f})"))
                .collect();
            md.push_str(&format!(" {} |", links.join(" ")));
        }
        md.push('\n');
    }
    md
}

/// Where the generated part of docs/paper.md begins and ends.
pub const DOCS_BEGIN: &str = "<!-- BEGIN GENERATED from docs/paper-summary.json: do not edit by hand -->";
/// See [`DOCS_BEGIN`].
pub const DOCS_END: &str = "<!-- END GENERATED -->";

/// The generated section of docs/paper.md from a `summary.json` of
/// `paper --seeds N`: the headline, the table of claims with their
/// verdicts, and the comparisons with their effects and tests, between
/// [`DOCS_BEGIN`] and [`DOCS_END`].
pub fn docs_section(summary: &Value) -> String {
    let mut md = format!("{DOCS_BEGIN}\n\n");
    md.push_str(&figures_markdown(summary, false));
    if let Some(c) = summary["comparisons"].as_array() {
        md.push_str(&comparisons::markdown(c).replacen("\n## ", "\n### ", 1));
    }
    md.push_str(&format!("\n{DOCS_END}"));
    md
}

/// `doc` with its generated section (from [`DOCS_BEGIN`] to [`DOCS_END`])
/// made again from `summary`; `None` where `doc` has no such section.
pub fn regenerate_docs(doc: &str, summary: &Value) -> Option<String> {
    let begin = doc.find(DOCS_BEGIN)?;
    let end = doc[begin..].find(DOCS_END)? + begin + DOCS_END.len();
    Some(format!("{}{}{}", &doc[..begin], docs_section(summary), &doc[end..]))
}

fn upper_first(s: &str) -> String {
    let mut c = s.chars();
    c.next().map_or_else(String::new, |f| f.to_uppercase().chain(c).collect())
}

fn summary_numbers(m: &Value) -> (String, String) {
    let one = |m: &Value| -> Option<(String, String)> {
        let c = m.get("collisions")?.get("agent_obstacle")?.as_u64()?;
        let clear = m
            .get("min_clearance")
            .and_then(Value::as_f64)
            .map_or("-".into(), |v| format!("{v:.3}"));
        Some((c.to_string(), clear))
    };
    if let Some(v) = one(m) {
        return v;
    }
    if let (Some(a), Some(b)) = (m.get("without_escape").and_then(one), m.get("with_escape").and_then(one)) {
        return (format!("{} / {}", a.0, b.0), format!("{} / {}", a.1, b.1));
    }
    ("-".into(), "-".into())
}
