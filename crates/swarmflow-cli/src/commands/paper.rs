//! `swarmflow paper`: every figure of the paper from the built-in
//! scenarios, with the metrics that say whether each of its claims holds.

use super::run::{RunResult, simulate_into, write_outputs};
use crate::failure::{Result, io, tell};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use swarmflow::Complex64;
use swarmflow::flow::stagnation;
use swarmflow_io::{TrajectoryCsv, TrajectorySink, metrics_json, write_atomic};
use swarmflow_scenario::Scenario;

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

struct Row {
    figure: &'static str,
    scenario: &'static str,
    scenarios: Vec<&'static str>,
    claim: String,
    holds: bool,
    metrics: Value,
    files: Vec<String>,
}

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

    fn load(&self, name: &str, overrides: &[String]) -> Result<Scenario> {
        Ok(swarmflow_scenario::load(name, overrides)?)
    }

    /// Plots a flow-only scenario and returns its stagnation points.
    fn flow_figure(&self, name: &str, stem: &str) -> Result<(Vec<Complex64>, Vec<String>)> {
        let s = self.load(name, &[])?;
        let field = s.field()?;
        let pts = stagnation::find(&field, 0.0, s.region()).iter().map(|p| p.z).collect();
        let files = self.figure(stem, &super::plot::flow_svg(&s, &field, 0.0, None))?;
        Ok((pts, files))
    }

    /// Runs a scenario, writes its run directory and figure.
    fn run_figure(&self, name: &str, stem: &str, overrides: &[String]) -> Result<(RunResult, Value, Vec<String>)> {
        let s = self.load(name, overrides)?;
        let field = std::sync::Arc::new(s.field()?);
        let dir = self.out.join("runs").join(stem);
        super::run::make_dir(&dir)?;
        let traj = dir.join("trajectory.csv");
        let csv = TrajectorySink::Csv(TrajectoryCsv::create(&traj).map_err(|e| io(&traj, e))?);
        let r = simulate_into(&s, &field, csv, &traj, None, false)?;
        write_outputs(&s, &field, &r, &dir)?;
        let svg = super::plot::flow_svg(&s, &field, 0.0, Some(r.layer.clone()));
        let files = self.figure(stem, &svg)?;
        let mut m = metrics_json(&s.name, &r.metrics, s.sim.map_or(1.0, |x| x.dt), r.wall_seconds);
        m["mean_swarm_radius"] = json!(mean_swarm_radius(&r));
        Ok((r, m, files))
    }
}

/// The swarm radius averaged over the recorded frames.
fn mean_swarm_radius(r: &RunResult) -> f64 {
    let radii: Vec<f64> = r
        .frames_kept
        .iter()
        .filter(|f| !f.1.is_empty())
        .map(|(_, p)| {
            let c = p.iter().sum::<Complex64>() / p.len() as f64;
            p.iter().map(|z| (z - c).norm()).fold(0.0, f64::max)
        })
        .collect();
    if radii.is_empty() {
        0.0
    } else {
        radii.iter().sum::<f64>() / radii.len() as f64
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

fn finite_or_null(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

pub fn paper(args: &PaperArgs) -> Result {
    super::run::make_dir(&args.out)?;
    let ctx = Ctx {
        out: &args.out,
        png: !args.no_png,
    };
    let mut rows: Vec<Row> = Vec::new();

    // Fig. 1: stagnation points A and C.
    let (pa, fa) = ctx.flow_figure("paper/fig01a", "fig01a")?;
    let (pb, fb) = ctx.flow_figure("paper/fig01b", "fig01b")?;
    let ea = max_error(&pa, &[Complex64::new(-2.0, 0.0), Complex64::new(2.0, 0.0)]);
    let eb = max_error(&pb, &[Complex64::new(-2.0, 0.0), Complex64::new(2.0, 0.0)]);
    rows.push(Row {
        figure: "1",
        scenario: "paper/fig01a",
        scenarios: vec!["paper/fig01a", "paper/fig01b"],
        claim: "A cylinder of radius 2 in a uniform flow and in a sink flow: no streamline enters it, and the stagnation points are A = (-2, 0) and C = (2, 0) in both".into(),
        holds: ea < 1e-9 && eb < 1e-9,
        metrics: json!({"uniform": {"stagnation_points": points(&pa), "max_error": finite_or_null(ea)}, "sink": {"stagnation_points": points(&pb), "max_error": finite_or_null(eb)}}),
        files: [fa, fb].concat(),
    });

    // Fig. 2: streamlines from upstream reach the goal around three obstacles.
    let seeds: Vec<String> = (0..25).map(|k| format!("[-8.9, {}]", -5.5 + 11.0 * k as f64 / 24.0)).collect();
    let over = vec![
        format!("agents.positions=[{}]", seeds.join(", ")),
        "sim.dt=0.005".into(),
        "sim.duration=40.0".into(),
        "sim.record_every=4".into(),
    ];
    let (r2, mut m2, f2) = ctx.run_figure("paper/fig02", "fig02", &over)?;
    let mut over_exact = over.clone();
    over_exact.push("flow.method=exact".into());
    let (r2x, m2x, f2x) = ctx.run_figure("paper/fig02", "fig02exact", &over_exact)?;
    m2["comparison_exact_method"] = m2x;
    let m = &r2.metrics;
    rows.push(Row {
        figure: "2",
        scenario: "paper/fig02",
        scenarios: vec!["paper/fig02"],
        claim: format!(
            "Addition and thresholding: 25 robots released along the upstream edge follow the flow around three obstacles to the sink without touching any (thresholded: {} touch; the exact method on the same seeds: {})",
            m.agents_collided.len(),
            r2x.metrics.agents_collided.len()
        ),
        holds: m.agents_collided.is_empty() && m.arrived == m.agents,
        metrics: m2,
        files: [f2, f2x].concat(),
    });

    // Fig. 3: stuck on a stagnation point, freed by the escape vortex.
    let (ra, ma, fa) = ctx.run_figure("paper/fig03a", "fig03a", &[])?;
    let (rb, mb, fb) = ctx.run_figure("paper/fig03b", "fig03b", &[])?;
    rows.push(Row {
        figure: "3",
        scenario: "paper/fig03a",
        scenarios: vec!["paper/fig03a", "paper/fig03b"],
        claim: "Without escape a robot is stuck at a stagnation point; with the time-varying escape vortex every robot passes".into(),
        holds: !ra.metrics.stuck_agents.is_empty()
            && rb.metrics.stuck_agents.is_empty()
            && rb.metrics.arrived == rb.metrics.agents
            && rb.metrics.agents_collided.is_empty(),
        metrics: json!({"without_escape": ma, "with_escape": mb}),
        files: [fa, fb].concat(),
    });

    // Fig. 4: the three cases of eq. 9.
    let (u, a) = (1.0f64, 1.0f64);
    let mut m4 = serde_json::Map::new();
    let mut f4 = Vec::new();
    let mut ok4 = true;
    for (panel, c) in [("a", 1.0f64), ("b", 2.0), ("c", 3.0)] {
        let (p, f) = ctx.flow_figure(&format!("paper/fig04{panel}"), &format!("fig04{panel}"))?;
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
    rows.push(Row {
        figure: "4",
        scenario: "paper/fig04a",
        scenarios: vec!["paper/fig04a", "paper/fig04b", "paper/fig04c"],
        claim: "Eq. 9: with circulation C the stagnation points move below the centre on the body (C < 2aU), meet at -ia (C = 2aU), and leave the body to -i(C + sqrt(C^2 - 4U^2a^2))/(2U) (C > 2aU)".into(),
        holds: ok4,
        metrics: Value::Object(m4),
        files: f4,
    });

    // Figs. 7-9.
    let (r7, m7, f7) = ctx.run_figure("paper/fig07", "fig07", &[])?;
    rows.push(Row {
        figure: "7",
        scenario: "paper/fig07",
        scenarios: vec!["paper/fig07"],
        claim: "Simple superposition of flow and swarm lets at least one robot hit an obstacle".into(),
        holds: !r7.metrics.agents_collided.is_empty(),
        metrics: m7,
        files: f7,
    });
    let (r8, m8, f8) = ctx.run_figure("paper/fig08", "fig08", &[])?;
    let spread8 = mean_swarm_radius(&r8);
    rows.push(Row {
        figure: "8",
        scenario: "paper/fig08",
        scenarios: vec!["paper/fig08"],
        claim: format!(
            "Switching: no collision, but the swarm spreads (largest swarm radius {:.2}, mean {:.2})",
            r8.metrics.max_swarm_radius, spread8
        ),
        holds: r8.metrics.agents_collided.is_empty(),
        metrics: m8,
        files: f8,
    });
    let (r9, m9, f9) = ctx.run_figure("paper/fig09", "fig09", &[])?;
    let spread9 = mean_swarm_radius(&r9);
    rows.push(Row {
        figure: "9",
        scenario: "paper/fig09",
        scenarios: vec!["paper/fig09"],
        claim: format!("Repellents: no collision, and the swarm stays tighter than with switching (mean swarm radius {spread9:.2} vs {spread8:.2} in Fig. 8)"),
        holds: r9.metrics.agents_collided.is_empty() && spread9 < spread8,
        metrics: m9,
        files: f9,
    });

    // Figs. 10-11 and the all-connected comparison on the same starts.
    let (rall, _, fall) = ctx.run_figure("paper/fig10all", "fig10all", &[])?;
    for (fig, name, stem, what) in [
        ("10", "paper/fig10", "fig10", "line-of-sight"),
        ("11", "paper/fig11", "fig11", "random"),
    ] {
        let (r, mut m, mut f) = ctx.run_figure(name, stem, &[])?;
        let c_all = rall.metrics.min_clearance.unwrap_or(f64::NAN);
        let c = r.metrics.min_clearance.unwrap_or(f64::NAN);
        m["comparison_all_connected"] = json!({
            "scenario": "paper/fig10all",
            "agent_obstacle": rall.metrics.agents_collided.len(),
            "min_clearance": finite_or_null(c_all),
            "min_clearance_difference": finite_or_null(c - c_all),
        });
        f.extend(fall.clone());
        rows.push(Row {
            figure: fig,
            scenario: name,
            scenarios: vec![name, "paper/fig10all"],
            claim: format!(
                "{} connectivity: no collision on 15 random starts; the same starts all-connected give {} collision{} (closest approach {:.3} vs {:.3})",
                if what == "random" { "Random" } else { "Line-of-sight" },
                rall.metrics.agents_collided.len(),
                if rall.metrics.agents_collided.len() == 1 { "" } else { "s" },
                c,
                c_all
            ),
            holds: r.metrics.agents_collided.is_empty(),
            metrics: m,
            files: f,
        });
    }
    write_summary(&args.out, &rows)?;
    let held = rows.iter().filter(|r| r.holds).count();
    tell!(
        "paper: {held} of {} claims hold; wrote {}",
        rows.len(),
        args.out.join("summary.md").display()
    );
    Ok(())
}

fn write_summary(dir: &Path, rows: &[Row]) -> Result {
    let figures: Vec<Value> = rows
        .iter()
        .map(|r| {
            json!({
                "figure": r.figure,
                "scenario": r.scenario,
                "scenarios": r.scenarios,
                "claim": r.claim,
                "holds": r.holds,
                "metrics": r.metrics,
                "files": r.files,
            })
        })
        .collect();
    let text = serde_json::to_string_pretty(&json!({ "figures": figures })).unwrap_or_default() + "\n";
    let p = dir.join("summary.json");
    write_atomic(&p, text.as_bytes()).map_err(|e| io(&p, e))?;
    let mut md = String::from("# The paper's figures, reproduced by swarmflow\n\n");
    md.push_str("Ye, Wang and Tanaka, \"Coordinated motion control of swarms with dynamic connectivity in potential flows\". ");
    md.push_str("Each row runs a built-in scenario (`swarmflow check paper/figNN` shows it; where the paper gives no value the scenario's description says which are ours).\n\n");
    md.push_str("| Figure | Claim | Holds | Collisions | Min clearance | Files |\n|---|---|---|---|---|---|\n");
    for r in rows {
        let (coll, clear) = summary_numbers(&r.metrics);
        let files: Vec<String> = r.files.iter().map(|f| format!("[{f}]({f})")).collect();
        md.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            r.figure,
            r.claim,
            if r.holds { "yes" } else { "**no**" },
            coll,
            clear,
            files.join(" ")
        ));
    }
    md.push_str("\nFull metrics per figure: `summary.json`; each run's trajectory, metrics and resolved scenario: `runs/`.\n");
    let p = dir.join("summary.md");
    write_atomic(&p, md.as_bytes()).map_err(|e| io(&p, e))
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
