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
    Pdf,
}

pub fn format_of(out: &Path) -> std::result::Result<Format, Failure> {
    match out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("svg") => Ok(Format::Svg),
        Some("png") => Ok(Format::Png),
        Some("pdf") => Ok(Format::Pdf),
        _ => Err(Failure::Input(format!(
            "{}: a figure's file must end in .svg, .png or .pdf",
            out.display()
        ))),
    }
}

/// Refuses (exit 2) a figure path whose folder cannot be there: one of
/// its ancestors is a file. Checked before anything is drawn or written.
pub fn check_writable(out: &Path) -> Result {
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        for a in parent.ancestors().filter(|a| !a.as_os_str().is_empty()) {
            if a.exists() {
                if !a.is_dir() {
                    return Err(Failure::Input(format!(
                        "{}: cannot write there: {} is not a folder",
                        out.display(),
                        a.display()
                    )));
                }
                break;
            }
        }
    }
    if out.is_dir() {
        return Err(Failure::Input(format!("{}: is a folder, not a figure's file", out.display())));
    }
    Ok(())
}

/// Writes `svg` to `out` as SVG or PNG, whole or not at all.
pub fn write_figure(svg: &str, out: &Path) -> Result {
    let bytes = match format_of(out)? {
        Format::Svg => svg.as_bytes().to_vec(),
        Format::Png => swarmflow_plot::png(svg, 2.0).map_err(|e| Failure::Run(e.to_string()))?,
        Format::Pdf => swarmflow_plot::pdf(svg).map_err(|e| Failure::Run(e.to_string()))?,
    };
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| io(parent, e))?;
    }
    swarmflow_io::write_atomic(out, &bytes).map_err(|e| io(out, e))
}

/// A scene of a scenario's flow with its stagnation points.
pub fn flow_svg(s: &Scenario, field: &swarmflow::flow::Field, time: f64, run: Option<swarmflow_plot::RunLayer>) -> String {
    flow_svg_until(s, field, time, run, true, &std::sync::atomic::AtomicBool::new(false)).unwrap_or_default()
}

/// [`flow_svg`], given up (`None`) once `stop` is set: the stagnation
/// search and the streamlines look at it as they go, so a run's plot.svg
/// ends within a moment of Ctrl-C. Otherwise the same drawing, bit for bit.
/// `stagnation`: whether the stagnation points are searched and marked.
pub fn flow_svg_until(
    s: &Scenario,
    field: &swarmflow::flow::Field,
    time: f64,
    run: Option<swarmflow_plot::RunLayer>,
    stagnation: bool,
    stop: &std::sync::atomic::AtomicBool,
) -> Option<String> {
    let region = s.region();
    let mut scene = Scene::new(field, region, caption(s));
    scene.subtitle = subtitle(s);
    let agents = run.as_ref().map_or(0, |r| r.agents.max(r.paths.len()));
    scene.colouring = colouring(s, agents);
    scene.time = time;
    scene.span = (
        0.0,
        s.sim.map_or(0.0, |sim| swarmflow::sim::step_count(sim.duration, sim.dt) * sim.dt),
    );
    scene.goal = s.goal();
    if stagnation {
        scene.stagnation = stagnation::find_until(field, time, region, stop)?.iter().map(|p| p.z).collect();
    }
    scene.stagnation_searched = stagnation;
    // The streamlines of the field at `time` (frozen where bodies move),
    // as the drawing would trace them itself.
    let frozen;
    let now = match field.is_moving().then(|| field.frozen_at(time)) {
        Some(Ok(f)) => {
            frozen = f;
            &frozen
        }
        _ => field,
    };
    scene.streamlines = Some(swarmflow_plot::trace_streamlines_until(now, time, region, scene.density, stop)?);
    scene.run = run;
    Some(swarmflow_plot::svg(&scene))
}

pub fn plot(input: &str, set: &[String], out: Option<&Path>, metrics: Option<&Path>, time: f64) -> Result {
    for f in out.iter().chain(metrics.iter()) {
        format_of(f)?;
        check_writable(f)?;
    }
    if !time.is_finite() {
        return Err(Failure::Input(format!("--time {time}: must be a finite number")));
    }
    let dir = Path::new(input);
    if dir.is_dir() {
        if let Some(m) = metrics {
            // Read before anything is written: a bad series writes nothing.
            let svg = timeseries_svg(dir, set)?;
            if let Some(out) = out {
                super::run::plot_run_dir(dir, set, out, time)?;
            }
            return write_figure(&svg, m);
        }
        return match out {
            Some(out) => super::run::plot_run_dir(dir, set, out, time),
            None => Err(Failure::Input("--out FILE: missing".into())),
        };
    }
    if metrics.is_some() {
        return Err(Failure::Input(format!(
            "--metrics: {input} is not a run directory; a time series is a run's (swarmflow run SCENARIO --out DIR, then swarmflow plot DIR --metrics FILE)"
        )));
    }
    let Some(out) = out else {
        return Err(Failure::Input("--out FILE: missing".into()));
    };
    let s = swarmflow_scenario::load(input, set)?;
    let field = s.field()?;
    super::probe::frozen_at(&field, time)?;
    write_figure(&flow_svg(&s, &field, time, None), out)
}

/// The chart of a run directory's time series: one panel per measure
/// against time.
fn timeseries_svg(dir: &Path, set: &[String]) -> std::result::Result<String, Failure> {
    let (csv, arrow) = (dir.join("timeseries.csv"), dir.join("timeseries.arrow"));
    let read = if csv.is_file() {
        (&csv, swarmflow_io::read_timeseries_csv(&csv))
    } else if arrow.is_file() {
        (&arrow, swarmflow_io::read_timeseries_arrow(&arrow))
    } else {
        return Err(Failure::Input(format!(
            "{}: no timeseries.csv or timeseries.arrow (every run of this version writes one)",
            dir.display()
        )));
    };
    let (names, rows) = match read {
        (_, Ok(t)) => t,
        (p, Err(e)) if e.line.is_some() => return Err(Failure::Input(format!("{}:{e}", p.display()))),
        (p, Err(e)) => return Err(Failure::Input(format!("{}: {e}", p.display()))),
    };
    // The title: the scenario's caption.
    let scen = dir.join("scenario.toml");
    let title = if scen.is_file() {
        caption(&swarmflow_scenario::load(&scen.to_string_lossy(), set)?)
    } else {
        dir.display().to_string()
    };
    let panels: Vec<swarmflow_plot::Panel> = names
        .iter()
        .enumerate()
        .skip(1)
        .map(|(k, name)| swarmflow_plot::Panel {
            title: name.clone(),
            series: vec![swarmflow_plot::Series {
                points: rows.iter().map(|r| (r[0].unwrap_or(f64::NAN), r[k])).collect(),
                ..Default::default()
            }],
        })
        .collect();
    let subtitle = format!("{}: {} recorded states", dir.display(), rows.len());
    Ok(swarmflow_plot::panels_svg(&title, &subtitle, "t", &panels, 3))
}

/// A figure's caption: `[plot] title`, else the scenario's name and the
/// first sentence of its description.
pub fn caption(s: &Scenario) -> String {
    s.caption()
}

/// A figure's subtitle: the `--set` overrides it was drawn with.
pub fn subtitle(s: &Scenario) -> String {
    if s.overrides.is_empty() {
        String::new()
    } else {
        format!("--set {}", s.overrides.join(", "))
    }
}

/// How a figure colours its agents: `[plot] color`, else by agent up to
/// ten agents and as a group above.
pub fn colouring(s: &Scenario, agents: usize) -> swarmflow_plot::Colouring {
    s.plot_color
        .as_deref()
        .and_then(swarmflow_plot::Colouring::from_name)
        .unwrap_or(swarmflow_plot::Colouring::default_for(agents))
}
