//! `swarmflow paper`: every figure of the paper from the built-in
//! scenarios, with the metrics that say whether each of its claims holds.

use super::run::simulate_into;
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
    /// SVG only (skip the PNG and PDF renderings).
    #[arg(long)]
    pub no_png: bool,
    /// Also check each claim whose scenarios start at random over seeds
    /// 0..N-1 (how often it holds, with its 95% Wilson interval), and
    /// release 2,000 robots in Fig. 2's flow by each method (a minute or
    /// two more).
    #[arg(long, value_name = "N")]
    pub seeds: Option<usize>,
    /// With `--seeds`: the swarm sizes of the cohesion-against-N row,
    /// comma-separated (each from 2 to 100000 agents).
    #[arg(long, value_name = "N,N,...", value_delimiter = ',', default_values_t = swarmflow_paper::scaling::SIZES)]
    pub cohesion_sizes: Vec<usize>,
}

/// The command-line runner: each run's folder under `runs/` and each
/// figure (SVG, and PNG and PDF unless `--no-png`) written as the table is
/// made.
struct Ctx<'a> {
    out: &'a Path,
    png: bool,
    /// Each figure's SVG by its stem, for the multi-panel figures.
    drawn: std::collections::BTreeMap<String, String>,
}

/// Robots of Fig. 2's dense release (`--seeds`).
const DENSE_RELEASE: usize = 2000;

/// The multi-panel figures: stem, caption, panels (figure stems), columns.
const PANELS: [(&str, &str, &[&str], usize); 6] = [
    (
        "fig01",
        "Fig. 1: a cylinder in a uniform flow (left) and in a sink flow (right)",
        &["fig01a", "fig01b"],
        2,
    ),
    (
        "fig03",
        "Fig. 3: a robot stuck at a stagnation point (left), freed by the escape vortex (right)",
        &["fig03a", "fig03b"],
        2,
    ),
    (
        "fig04",
        "Fig. 4: the three cases of eq. 9, C < 2aU, C = 2aU, C > 2aU",
        &["fig04a", "fig04b", "fig04c"],
        3,
    ),
    (
        "fig07-09",
        "Figs. 7-9: simple superposition, switching, repellent obstacle profiles",
        &["fig07", "fig08", "fig09"],
        3,
    ),
    (
        "fig10-all",
        "Fig. 10, line-of-sight connectivity, against every agent connected (ours)",
        &["fig10", "fig10all"],
        2,
    ),
    (
        "fig10-11",
        "Figs. 10 and 11: line-of-sight against random connectivity",
        &["fig10", "fig11"],
        2,
    ),
];

impl Ctx<'_> {
    fn figure(&mut self, stem: &str, svg: &str) -> Result<Vec<String>> {
        let mut files = vec![format!("{stem}.svg")];
        if self.png {
            files.push(format!("{stem}.png"));
            files.push(format!("{stem}.pdf"));
        }
        for f in &files {
            super::plot::write_figure(svg, &self.out.join(f))?;
        }
        if !self.png {
            // An earlier run's renderings would pass for this one's.
            for ext in ["png", "pdf"] {
                let p = self.out.join(format!("{stem}.{ext}"));
                if p.is_file() {
                    std::fs::remove_file(&p).map_err(|e| io(&p, e))?;
                }
            }
        }
        self.drawn.insert(stem.to_string(), svg.to_string());
        Ok(files)
    }

    /// Writes the multi-panel figures of those drawn; returns their lines
    /// for summary.md.
    fn panels(&mut self) -> Result<Vec<String>> {
        let mut lines = Vec::new();
        for (stem, caption, parts, columns) in PANELS {
            let docs: Option<Vec<String>> = parts.iter().map(|p| self.drawn.get(*p).cloned()).collect();
            let Some(svg) = docs.and_then(|d| swarmflow_plot::compose(caption, &d, columns)) else {
                continue;
            };
            let files = self.figure(stem, &svg)?;
            let links: Vec<String> = files.iter().map(|f| format!("[{f}]({f})")).collect();
            lines.push(format!("- {caption}: {}", links.join(", ")));
        }
        Ok(lines)
    }
}

impl Runner for Ctx<'_> {
    type Error = Failure;

    /// Plots a flow-only scenario and returns its stagnation points.
    fn flow(&mut self, name: &str, stem: &str) -> Result<(Vec<Complex64>, Vec<String>)> {
        let s = swarmflow_scenario::load(name, &[])?;
        let field = s.field()?;
        let pts = stagnation::find(&field, 0.0, s.region()).iter().map(|p| p.z).collect();
        let files = self.figure(stem, &swarmflow_run::figure::flow_svg(&s, &field, 0.0, None))?;
        Ok((pts, files))
    }

    /// Writes a row's chart (SVG, PNG and PDF).
    fn chart(&mut self, stem: &str, svg: &str) -> Result<Vec<String>> {
        self.figure(stem, svg)
    }

    /// Runs a scenario, writes its run directory and figure.
    fn run(&mut self, name: &str, stem: &str, overrides: &[String]) -> Result<PaperRun> {
        let s = swarmflow_scenario::load(name, overrides)?;
        let field = std::sync::Arc::new(s.field()?);
        // A run folder like any other: held while written, and what an
        // earlier run left there that this one does not replace (its
        // metrics.json first, the mark of a whole run; an Arrow trajectory)
        // goes before anything is written.
        let dir = swarmflow_run::RunDir::create(&self.out.join("runs").join(stem), "--out")?;
        for old in ["metrics.json", "trajectory.arrow", "timeseries.arrow"] {
            dir.remove_earlier(old, None)?;
        }
        let files = swarmflow_run::RunFiles::create(dir.path(), false, s.has_robot_body())?;
        let r = simulate_into(&s, &field, files, false, super::run::Progress::Hidden)?;
        swarmflow_run::write_outputs(&s, &field, &r, &dir, None)?;
        let svg = swarmflow_run::figure::flow_svg(&s, &field, 0.0, Some(r.layer.clone()));
        let files = self.figure(stem, &svg)?;
        Ok(swarmflow_paper::paper_run(&s, r.metrics, r.wall_seconds, files))
    }
}

pub fn paper(args: &PaperArgs) -> Result {
    if let Some(n) = args.seeds
        && !(1..=10_000).contains(&n)
    {
        return Err(Failure::Input(format!("--seeds {n}: from 1 to 10000")));
    }
    if let Some(n) = args.cohesion_sizes.iter().find(|n| !(2..=100_000).contains(*n)) {
        return Err(Failure::Input(format!("--cohesion-sizes {n}: each from 2 to 100000 agents")));
    }
    // One writer at a time (held to the end; the system drops it however
    // the process ends).
    let _dir = swarmflow_run::RunDir::create(&args.out, "--out")?;
    let mut ctx = Ctx {
        out: &args.out,
        png: !args.no_png,
        drawn: Default::default(),
    };
    let mut rows = swarmflow_paper::reproduce(&mut ctx)?;
    rows.extend(swarmflow_paper::beyond(&mut ctx, args.seeds.unwrap_or(swarmflow_paper::ROW_SEEDS))?);
    let panels = ctx.panels()?;
    let mut comparisons = Vec::new();
    if let Some(n) = args.seeds {
        swarmflow_paper::over_seeds(&mut rows, n).map_err(|e| Failure::Run(e.to_string()))?;
        swarmflow_paper::dense_release(&mut rows, DENSE_RELEASE).map_err(|e| Failure::Run(e.to_string()))?;
        comparisons = swarmflow_paper::comparisons::comparisons(n).map_err(|e| Failure::Run(e.to_string()))?;
        let mut sizes = args.cohesion_sizes.clone();
        sizes.sort_unstable();
        sizes.dedup();
        if !sizes.is_empty() {
            rows.push(swarmflow_paper::scaling::cohesion_vs_size(&mut ctx, n, &sizes)?);
        }
    }
    write_summary(&args.out, &rows, &panels, &comparisons)?;
    tell!(
        "paper: {}; wrote {}",
        swarmflow_paper::headline(&rows, &comparisons),
        args.out.join("summary.md").display()
    );
    Ok(())
}

/// Writes `summary.json` and `summary.md` (with `--seeds`, the
/// comparisons over seeds in both).
fn write_summary(dir: &Path, rows: &[Figure], panels: &[String], comparisons: &[serde_json::Value]) -> Result {
    let text = swarmflow_run::json_text(&swarmflow_paper::summary_json(rows, comparisons))?;
    let p = dir.join("summary.json");
    write_atomic(&p, text.as_bytes()).map_err(|e| io(&p, e))?;
    let p = dir.join("summary.md");
    let mut md = swarmflow_paper::summary_markdown(rows, comparisons);
    if !panels.is_empty() {
        md.push_str("\nMulti-panel figures (the figures above side by side):\n\n");
        for l in panels {
            md.push_str(l);
            md.push('\n');
        }
    }
    write_atomic(&p, md.as_bytes()).map_err(|e| io(&p, e))
}
