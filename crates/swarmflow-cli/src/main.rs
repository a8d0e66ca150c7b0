//! The `swarmflow` command-line tool (SCENARIO.md, "Commands").
//!
//! Exit codes: 0 success, 1 a failure while running, 2 bad input or usage.

mod commands;
mod failure;
mod interrupt;

use clap::{Args, Parser, Subcommand};
use failure::tell;
use std::path::PathBuf;
use std::process::ExitCode;

/// Coordinated motion control of robot swarms in potential flows.
#[derive(Parser, Debug)]
#[command(name = "swarmflow", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// A scenario and its overrides.
#[derive(Args, Debug, Clone)]
pub struct ScenarioArgs {
    /// A scenario file, or a built-in scenario name (see `swarmflow list`).
    pub scenario: String,
    /// Override one value: a dotted key and a TOML value (repeatable),
    /// e.g. `--set swarm.connectivity=random --set sim.seed=7`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// List the built-in scenarios.
    List,
    /// Validate a scenario and print a one-line summary.
    Check {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Print JSON instead: the summary's facts and each obstacle with
        /// its resolved influence radius R_k (thresholded flows, "auto"
        /// included).
        #[arg(long)]
        json: bool,
    },
    /// Print a scenario resolved (every default written out) as TOML: a
    /// template to start from, which `check` and `run` accept and which
    /// gives the same run.
    Show(ScenarioArgs),
    /// Print the flow (velocity, potential, stream function) at points.
    Probe {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// A point `X,Y` (repeatable).
        #[arg(long = "at", value_name = "X,Y", required = true, allow_hyphen_values = true)]
        at: Vec<String>,
        /// The time (matters with the escape vortex and moving obstacles).
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        time: f64,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Print every stagnation point in the flow domain within the plot region.
    Stagnation {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// The time (matters with the escape vortex and moving obstacles).
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        time: f64,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Draw a scenario's flow, or a run directory's flow and trajectories.
    Plot {
        /// A scenario file, a built-in name, or a run directory.
        input: String,
        /// Override one value of the scenario (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// The output file, `.svg`, `.png` or `.pdf`.
        #[arg(long, required_unless_present = "metrics")]
        out: Option<PathBuf>,
        /// For a run directory: also (or only) draw its time series
        /// (timeseries.csv or .arrow) into this `.svg`, `.png` or `.pdf` file.
        #[arg(long, value_name = "FILE")]
        metrics: Option<PathBuf>,
        /// The time at which to draw the streamlines.
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        time: f64,
    },
    /// Run a scenario and write trajectory.csv, timeseries.csv, metrics.json, scenario.toml and plot.svg.
    Run(commands::run::RunArgs),
    /// Reproduce the paper's figures (1-4, 7-11) with a summary of its claims.
    Paper(commands::paper::PaperArgs),
    /// Run a scenario over every combination of varied values and seeds:
    /// runs.csv, summary.csv (means with 95% intervals), sweep.svg.
    Sweep(commands::sweep::SweepArgs),
    /// Watch a scenario live in the browser (play, pause, change the
    /// strategy, add agents, drag obstacles), or replay a run directory.
    Serve(commands::serve::ServeArgs),
    /// Measure agent-steps per second at constant density for growing swarms,
    /// and the machine's own parallel ceiling.
    Bench(commands::bench::BenchArgs),
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            let code = match e.kind() {
                ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => 0,
                _ => 2,
            };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    interrupt::install();
    let result = match cli.command {
        Command::List => commands::check::list(),
        Command::Check { scenario, json } => commands::check::check(&scenario, json),
        Command::Show(s) => commands::check::show(&s),
        Command::Probe { scenario, at, time, json } => commands::probe::probe(&scenario, &at, time, json),
        Command::Stagnation { scenario, time, json } => commands::probe::stagnation(&scenario, time, json),
        Command::Plot {
            input,
            set,
            out,
            metrics,
            time,
        } => commands::plot::plot(&input, &set, out.as_deref(), metrics.as_deref(), time),
        Command::Run(args) => commands::run::run(&args),
        Command::Paper(args) => commands::paper::paper(&args),
        Command::Bench(args) => commands::bench::bench(&args),
        Command::Sweep(args) => commands::sweep::sweep(&args),
        Command::Serve(args) => commands::serve::serve(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(failure::Failure::Closed) => ExitCode::SUCCESS,
        Err(f @ failure::Failure::Stopped(_)) => {
            tell!("{}", f.message());
            ExitCode::from(f.code())
        }
        Err(f) => {
            tell!("error: {}", f.message());
            ExitCode::from(f.code())
        }
    }
}
