//! `swarmflow paper`: every figure of the paper from the built-in
//! scenarios, with the metrics that say whether each of its claims holds.

use super::run::{simulate_into, write_outputs};
use crate::failure::{Failure, Result, io, tell};
use std::path::{Path, PathBuf};
use swarmflow::Complex64;
use swarmflow::flow::stagnation;
use swarmflow_io::write_atomic;
use swarmflow_paper::{Figure, PaperRun, Runner};

/// Arguments of `swarmflow paper`.
#[derive(clap::Args, Debug)]
pub struct PaperArgs {
    /// The output directory (created if needed).
    #[arg(long)]
    pub out: PathBuf,
    /// SVG only (skip the PNG renderings).
    #[arg(long)]
    pub no_png: bool,
}

/// The command-line runner: each run's folder under `runs/` and each
/// figure (SVG, and PNG unless `--no-png`) written as the table is made.
struct Ctx<'a> {
    out: &'a Path,
    png: bool,
}

impl Ctx<'_> {
    fn figure(&self, stem: &str, svg: &str) -> Result<Vec<String>> {
        let mut files = vec![format!("{stem}.svg")];
        super::plot::write_figure(svg, &self.out.join(&files[0]))?;
        if self.png {
            files.push(format!("{stem}.png"));
            super::plot::write_figure(svg, &self.out.join(&files[1]))?;
        }
        Ok(files)
    }
}

impl Runner for Ctx<'_> {
    type Error = Failure;

    /// Plots a flow-only scenario and returns its stagnation points.
    fn flow(&mut self, name: &str, stem: &str) -> Result<(Vec<Complex64>, Vec<String>)> {
        let s = swarmflow_scenario::load(name, &[])?;
        let field = s.field()?;
        let pts = stagnation::find(&field, 0.0, s.region()).iter().map(|p| p.z).collect();
        let files = self.figure(stem, &super::plot::flow_svg(&s, &field, 0.0, None))?;
        Ok((pts, files))
    }

    /// Runs a scenario, writes its run directory and figure.
    fn run(&mut self, name: &str, stem: &str, overrides: &[String]) -> Result<PaperRun> {
        let s = swarmflow_scenario::load(name, overrides)?;
        let field = std::sync::Arc::new(s.field()?);
        let dir = self.out.join("runs").join(stem);
        super::run::make_dir(&dir)?;
        // A run folder like any other: held while written, and what an
        // earlier run left there that this one does not replace (its
        // metrics.json first, the mark of a whole run; an Arrow trajectory)
        // goes before anything is written.
        let _lock = super::run::lock_dir(&dir)?;
        for old in ["metrics.json", "trajectory.arrow", "timeseries.arrow"] {
            let p = dir.join(old);
            if p.is_file() {
                std::fs::remove_file(&p).map_err(|e| io(&p, e))?;
            }
        }
        let files = super::run::RunFiles::create(&dir, false)?;
        let r = simulate_into(&s, &field, files, None, super::run::Progress::Hidden)?;
        write_outputs(&s, &field, &r, &dir, None)?;
        let svg = super::plot::flow_svg(&s, &field, 0.0, Some(r.layer.clone()));
        let files = self.figure(stem, &svg)?;
        Ok(swarmflow_paper::paper_run(&s, r.metrics, r.wall_seconds, files))
    }
}

pub fn paper(args: &PaperArgs) -> Result {
    super::run::make_dir(&args.out)?;
    // One writer at a time (held to the end; the system drops it however
    // the process ends).
    let _lock = super::run::lock_dir(&args.out)?;
    let mut ctx = Ctx {
        out: &args.out,
        png: !args.no_png,
    };
    let rows = swarmflow_paper::reproduce(&mut ctx)?;
    write_summary(&args.out, &rows)?;
    let held = rows.iter().filter(|r| r.holds).count();
    tell!(
        "paper: {held} of {} claims hold; wrote {}",
        rows.len(),
        args.out.join("summary.md").display()
    );
    Ok(())
}

/// Writes `summary.json` and `summary.md`.
fn write_summary(dir: &Path, rows: &[Figure]) -> Result {
    let text = serde_json::to_string_pretty(&swarmflow_paper::summary_json(rows)).unwrap_or_default() + "\n";
    let p = dir.join("summary.json");
    write_atomic(&p, text.as_bytes()).map_err(|e| io(&p, e))?;
    let p = dir.join("summary.md");
    write_atomic(&p, swarmflow_paper::summary_markdown(rows).as_bytes()).map_err(|e| io(&p, e))
}
