//! `swarmflow plot`: a scenario's flow, or a run directory's flow and trajectories.

use crate::failure::{Failure, Result, io};
use std::path::Path;
use swarmflow::flow::stagnation;
use swarmflow_plot::Scene;
use swarmflow_scenario::Scenario;

/// The output format, from the file's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Svg,
    Png,
}

pub fn format_of(out: &Path) -> std::result::Result<Format, Failure> {
    match out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("svg") => Ok(Format::Svg),
        Some("png") => Ok(Format::Png),
        _ => Err(Failure::Input(format!(
            "--out {}: the file must end in .svg or .png",
            out.display()
        ))),
    }
}

/// Writes `svg` to `out` as SVG or PNG, whole or not at all.
pub fn write_figure(svg: &str, out: &Path) -> Result {
    let bytes = match format_of(out)? {
        Format::Svg => svg.as_bytes().to_vec(),
        Format::Png => swarmflow_plot::png(svg, 2.0).map_err(|e| Failure::Run(e.to_string()))?,
    };
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| io(parent, e))?;
    }
    swarmflow_io::write_atomic(out, &bytes).map_err(|e| io(out, e))
}

/// A scene of a scenario's flow with its stagnation points.
pub fn flow_svg(s: &Scenario, field: &swarmflow::flow::Field, time: f64, run: Option<swarmflow_plot::RunLayer>) -> String {
    let region = s.region();
    let mut scene = Scene::new(field, region, s.name.clone());
    scene.time = time;
    scene.span = (
        0.0,
        s.sim.map_or(0.0, |sim| swarmflow::sim::step_count(sim.duration, sim.dt) * sim.dt),
    );
    scene.goal = s.goal();
    scene.stagnation = stagnation::find(field, time, region).iter().map(|p| p.z).collect();
    scene.run = run;
    swarmflow_plot::svg(&scene)
}

pub fn plot(input: &str, set: &[String], out: &Path, time: f64) -> Result {
    format_of(out)?;
    if !time.is_finite() {
        return Err(Failure::Input(format!("--time {time}: must be a finite number")));
    }
    let dir = Path::new(input);
    if dir.is_dir() {
        return super::run::plot_run_dir(dir, set, out, time);
    }
    let s = swarmflow_scenario::load(input, set)?;
    let field = s.field()?;
    super::probe::frozen_at(&field, time)?;
    write_figure(&flow_svg(&s, &field, time, None), out)
}
