//! `swarmflow run`: a scenario from start to end, and its outputs.

use crate::ScenarioArgs;
use crate::failure::{Failure, Result, tell};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Instant;
use swarmflow::Complex64;
use swarmflow::flow::Field;
use swarmflow::sim::{Cancel, Frame, Observer};
use swarmflow_run::{RunDir, RunFiles, RunResult, same_file};
use swarmflow_scenario::Scenario;

/// Arguments of `swarmflow run`.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// The output directory (created if needed).
    #[arg(long)]
    pub out: PathBuf,
    /// Worker threads (default: every core). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress (a bar on a terminal, a line every 5 s otherwise); warnings and the closing summary are still printed.
    #[arg(long, short)]
    pub quiet: bool,
    /// Also write an animation of the run (`.gif`, or `.mp4` through ffmpeg).
    #[arg(long, value_name = "FILE")]
    pub animate: Option<PathBuf>,
    /// The format of the trajectory and the time series: `csv`
    /// (trajectory.csv, timeseries.csv) or `arrow` (trajectory.arrow,
    /// timeseries.arrow: Arrow IPC / Feather v2, for big swarms).
    #[arg(long, default_value = "csv", value_parser = ["csv", "arrow"])]
    pub format: String,
}

/// How a run shows its progress on standard error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// None (`--quiet`, or inside `paper`).
    Hidden,
    /// A progress bar (standard error is a terminal).
    Bar,
    /// A line every few seconds (standard error is a log file or a pipe).
    Lines,
}

/// Seconds between two progress lines in a log: `SWARMFLOW_PROGRESS_SECONDS`
/// (a number >= 0), else 5.
fn line_every() -> f64 {
    std::env::var("SWARMFLOW_PROGRESS_SECONDS")
        .ok()
        .and_then(|v| v.trim().parse::<f64>().ok())
        .filter(|v| *v >= 0.0 && v.is_finite())
        .unwrap_or(5.0)
}

/// Runs scenario `s` through the pipeline ([`swarmflow_run::simulate`]),
/// streaming into `files`, with the progress shown as `progress` says;
/// with `interruptible`, Ctrl-C ends it early (`crate::interrupt`).
pub fn simulate_into(s: &Scenario, field: &Arc<Field>, files: RunFiles, interruptible: bool, progress: Progress) -> Result<RunResult> {
    let steps = s.sim.map_or(0, |sim| swarmflow::sim::step_count(sim.duration, sim.dt) as u64);
    let bar = (progress == Progress::Bar).then(|| {
        let b = ProgressBar::new(steps);
        b.set_style(
            ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} steps ({eta} left)")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    });
    let started = Instant::now();
    let mut last_line = started;
    let every = line_every();
    // The progress bar or the log's lines; the plot's frames and the
    // trajectory file are kept and written by the pipeline's observers.
    let progress = |f: &Frame| {
        if let Some(b) = &bar
            && f.step.is_multiple_of(64)
        {
            b.set_position(f.step);
        }
        if progress == Progress::Lines && f.step > 0 {
            let now = Instant::now();
            if now.duration_since(last_line).as_secs_f64() >= every {
                last_line = now;
                let spent = now.duration_since(started).as_secs_f64();
                let rate = f.step as f64 / spent;
                let left = steps.saturating_sub(f.step) as f64 / rate;
                tell!(
                    "{}: step {} of {} ({:.1}%), {} steps/s, about {:.0} s left",
                    s.name,
                    f.step,
                    steps,
                    100.0 * f.step as f64 / steps.max(1) as f64,
                    if rate < 10.0 { format!("{rate:.2}") } else { format!("{rate:.0}") },
                    left
                );
            }
        }
        ControlFlow::Continue(())
    };
    // The interrupt first: it sees the last state before it is written.
    let mut watch = Interruptible {
        observe: progress,
        interruptible,
    };
    let result = swarmflow_run::simulate(s, field, Some(files), &mut watch);
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    Ok(result?)
}

/// An observer that Ctrl-C can stop (`interruptible`): the state it stops
/// at is observed as the run's last, with the velocity at that state; a
/// pass still under way a second later is given up (`crate::interrupt`).
struct Interruptible<F> {
    observe: F,
    interruptible: bool,
}

impl<F: FnMut(&Frame) -> ControlFlow<()>> Observer for Interruptible<F> {
    fn observe(&mut self, frame: &Frame) -> ControlFlow<()> {
        if self.interruptible {
            // A whole state, written next (the last: the passes are over).
            crate::interrupt::writing(true);
        }
        (self.observe)(frame)
    }

    fn stop_requested(&mut self) -> bool {
        if self.interruptible {
            crate::interrupt::writing(false);
        }
        self.interruptible && crate::interrupt::STOP.load(Ordering::Relaxed)
    }

    fn cancel(&mut self) -> Cancel {
        if self.interruptible {
            crate::interrupt::cancel()
        } else {
            Cancel::default()
        }
    }
}

/// Collisions are counted at the states (MODEL.md section 9): warns when a
/// step at twice the speed scale is longer than the smallest body radius,
/// so that an agent could cross a body between two states unseen.
fn jump_warning(s: &Scenario, field: &Field, starts: &[Complex64]) {
    let Some(sim) = s.sim else { return };
    let thinnest = s.obstacles.iter().map(|o| o.obstacle.body).fold(f64::INFINITY, f64::min);
    // A moving body closes on an agent at its own speed too.
    let fastest_body = s
        .obstacles
        .iter()
        .filter_map(|o| o.obstacle.motion.as_ref().map(|m| m.max_speed()))
        .fold(0.0, f64::max);
    let reach = (2.0 * swarmflow::flow::speed_scale_at(field, starts) + fastest_body) * sim.dt;
    if reach > thinnest {
        tell!(
            "warning: {}: in one step an agent at twice the speed scale{} closes {reach:.3e} on a body, more than the smallest body radius ({thinnest:.3e}): collisions are counted at the states only, so a body may pass an agent between two unseen; a smaller sim.dt avoids it",
            s.source,
            if fastest_body > 0.0 { " and the fastest moving body" } else { "" }
        );
    }
}

/// Warns where a robot's feedback loop is past the integrator's stability
/// limit for `dt` (`k dt` above 2 for Euler, about 2.785 for RK4, on
/// `dx/dt = -k x`): the loop then overshoots at every step instead of
/// settling (a double integrator's velocity grows without bound, a heading
/// chatters), finite for a while, so nothing fails at once.
fn gain_warning(s: &Scenario) {
    use swarmflow::sim::Model;
    let (Some(sim), Some(robot)) = (s.sim, s.robot.as_ref()) else {
        return;
    };
    let limit = match sim.integrator {
        swarmflow::sim::Integrator::Euler => 2.0,
        swarmflow::sim::Integrator::Rk4 => 2.785,
    };
    let mut loops = Vec::new();
    match robot.model {
        Model::DoubleIntegrator if robot.max_accel.is_infinite() => loops.push(("robot.k_velocity", robot.k_velocity, "robot.max_accel")),
        Model::Unicycle | Model::DiffDrive if robot.max_turn_rate.is_infinite() => match robot.tracking {
            swarmflow::sim::Tracking::Heading => loops.push(("robot.k_heading", robot.k_heading, "robot.max_turn_rate")),
            // The turn rate is Im(u e^{-i theta}) / l: a gain of |u| / l.
            swarmflow::sim::Tracking::LookAhead(_) => {}
        },
        _ => {}
    }
    for (key, k, bound) in loops {
        if k * sim.dt > limit {
            tell!(
                "warning: {}: {key} * sim.dt = {:.3e}, past the stability limit of {} ({limit}): the loop overshoots at every step instead of settling (a velocity grows without bound, a heading chatters); take sim.dt below {:.3e}, a smaller gain, or a limit ({bound})",
                s.source,
                k * sim.dt,
                sim.integrator.name(),
                limit / k
            );
        }
    }
}

pub fn run(args: &RunArgs) -> Result {
    if let Some(t) = args.threads {
        super::check_threads(t)?;
    }
    if let Some(a) = &args.animate {
        super::animate::check_target(a)?;
    }
    let s = swarmflow_scenario::load(&args.scenario.scenario, &args.scenario.set)?;
    if s.agents.is_none() {
        return Err(Failure::Input(format!(
            "{}: agents: missing: `run` needs an [agents] table (and [sim])",
            s.source
        )));
    }
    // The folder first, so that a bad `--out` is found before any work.
    let dir = RunDir::create(&args.out, "--out")?;
    let input = Path::new(&args.scenario.scenario);
    let result = (|| {
        // An earlier run's folder that cannot be written is found now,
        // not after the whole run.
        dir.check_writable("--out")?;
        if let Some(a) = &args.animate {
            super::animate::check_folder(a)?;
        }
        let field = Arc::new(super::solve::field_showing_progress(&s, !args.quiet)?);
        // The starts are checked and warned about here, then dropped: the
        // run makes its own (16 bytes an agent not held twice).
        jump_warning(&s, &field, &s.starts_in(&field)?);
        gain_warning(&s);
        // An earlier run's `metrics.json` (written last, the mark of a
        // whole run) goes first, so that a failure leaves nothing that
        // passes for a whole run; the rest is replaced only by a run that
        // succeeds. The scenario being run is never touched.
        dir.remove_earlier("metrics.json", Some(input))?;
        // So does an earlier animation at the same path: it would pass for
        // this run's if this one is interrupted before drawing its own.
        if let Some(a) = args.animate.as_deref().filter(|a| a.is_file() && !same_file(a, input)) {
            std::fs::remove_file(a).map_err(|e| crate::failure::io(a, e))?;
        }
        run_into(args, &s, &field, &dir)
    })();
    if result.is_err() {
        // Nothing of a failed run stays behind: the folders it made, if
        // they are empty (`remove_dir` removes no other).
        dir.abandon();
    }
    result
}

fn run_into(args: &RunArgs, s: &Scenario, field: &Arc<Field>, dir: &RunDir) -> Result {
    // The run inside a pool of its own (every core unless --threads): from
    // the main thread, outside any pool, each parallel loop of a step would
    // be sent across threads, which costs small swarms more than their work.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.unwrap_or(0))
        .build()
        .map_err(|e| Failure::Run(e.to_string()))?;
    let input = Path::new(&args.scenario.scenario);
    let files = RunFiles::create(dir.path(), args.format == "arrow", s.has_robot_body())?;
    let names = files.names();
    let progress = if args.quiet {
        Progress::Hidden
    } else if std::io::stderr().is_terminal() {
        Progress::Bar
    } else {
        Progress::Lines
    };
    // Ctrl-C while stepping stops the run at the step's end (see
    // `interrupt`); before and after, it ends the process at once.
    let result = {
        let _watch = crate::interrupt::watch();
        pool.install(|| simulate_into(s, field, files, true, progress))
    };
    let result = result.inspect_err(|_| remove_earlier_outputs(args, dir))?;
    // The other format's trajectory of an earlier run would pass for this
    // run's.
    let other = if args.format == "arrow" { "csv" } else { "arrow" };
    for stem in ["trajectory", "timeseries"] {
        dir.remove_earlier(&format!("{stem}.{other}"), Some(input))?;
    }
    // Ctrl-C while plot.svg is drawn (after whole stepping) leaves it out
    // and marks the run incomplete; after an interrupted stepping the
    // drawing is not watched (a second Ctrl-C ends the command at once).
    let stop = (!result.interrupted).then_some(&**crate::interrupt::STOP);
    // (Ctrl-C while the last state was written: no drawing is begun.)
    let stopped_before = crate::interrupt::STOP.load(Ordering::Relaxed);
    let mut watched = |draw: swarmflow_run::Drawing| {
        let _watch = stop.map(|_| crate::interrupt::watch());
        draw()
    };
    let drawn = swarmflow_run::write_outputs_until(s, field, &result, dir, Some(input), stop, &mut watched).inspect_err(|_| {
        // This run's trajectory is whole and stays; an earlier animation
        // would pass for this run's.
        if let Some(a) = args.animate.as_deref().filter(|a| a.is_file() && !same_file(a, input)) {
            std::fs::remove_file(a).ok();
        }
    })?;
    if !drawn {
        return Err(Failure::Run(format!(
            "interrupted while {}: wrote the rest of the run to {} without plot.svg (metrics.json says \"complete\": false)",
            if stopped_before {
                "the run wrote its last state"
            } else {
                "drawing plot.svg"
            },
            args.out.display()
        )));
    }
    // An interrupted run is not drawn frame by frame: Ctrl-C ends it now.
    if let Some(a) = &args.animate
        && !result.interrupted
    {
        super::animate::animate(s, field, &result, a)?;
    }
    if result.interrupted {
        return Err(Failure::Run(format!(
            "interrupted at step {} of {}{}: wrote what was computed to {} (metrics.json says \"complete\": false)",
            result.metrics.steps,
            s.sim.map_or(0, |sim| swarmflow::sim::step_count(sim.duration, sim.dt) as u64),
            if result.gave_up_pass {
                format!(" (step {} was given up unfinished)", result.metrics.steps + 1)
            } else {
                String::new()
            },
            args.out.display()
        )));
    }
    let m = &result.metrics;
    let mut files = vec![
        names[0].clone(),
        names[1].clone(),
        "metrics.json".into(),
        "scenario.toml".into(),
        "plot.svg".into(),
    ];
    if let Some(a) = &args.animate {
        files.push(a.display().to_string());
    }
    tell!(
        "{}: {} agent{}, {} steps in {:.2} s: {} collided with obstacles, {} arrived, {} stuck; wrote {} in {}",
        s.name,
        m.agents,
        if m.agents == 1 { "" } else { "s" },
        m.steps,
        result.wall_seconds,
        m.agents_collided.len(),
        m.arrived,
        m.stuck_agents.len(),
        files.join(", "),
        args.out.display()
    );
    Ok(())
}

/// After a run whose simulation failed (before any of its own files took
/// their names): the earlier run's files that it would have replaced,
/// `--animate`'s included, so that nothing there passes for this run's
/// outputs. The scenario being run is never touched. Best effort: the
/// run's own error is what is reported. (A failure while writing the
/// outputs afterwards keeps what this run has written: its trajectory is
/// whole.)
fn remove_earlier_outputs(args: &RunArgs, dir: &RunDir) {
    let names = [
        "trajectory.csv",
        "trajectory.arrow",
        "timeseries.csv",
        "timeseries.arrow",
        "scenario.toml",
        "plot.svg",
        "metrics.json",
    ];
    let input = Path::new(&args.scenario.scenario);
    for n in names {
        dir.remove_earlier(n, Some(input)).ok();
    }
    if let Some(a) = args.animate.as_deref().filter(|a| a.is_file() && !same_file(a, input)) {
        std::fs::remove_file(a).ok();
    }
}

/// Runs `f` with the panic hook silenced: the Arrow reader catches the
/// panic of a damaged footer inside arrow-ipc and reports the file as
/// damaged, and its message would only confuse. The binary owns the
/// process, so it may swap the hook (the library does not).
pub(crate) fn quiet_panics<R>(f: impl FnOnce() -> R) -> R {
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let r = f();
    std::panic::set_hook(hook);
    r
}
