//! `swarmflow list` and `swarmflow check`.

use crate::ScenarioArgs;
use crate::failure::{Failure, Result, say};
use swarmflow_scenario::builtin;

pub fn list() -> Result {
    for (name, what, _) in builtin::SCENARIOS {
        say!("{name:<20} {what}");
    }
    Ok(())
}

pub fn check(args: &ScenarioArgs, as_json: bool) -> Result {
    let s = swarmflow_scenario::load(&args.scenario, &args.set)?;
    let field = super::solve::field_showing_progress(&s, true)?;
    if s.agents.is_some() {
        s.starts_in(&field)?;
    }
    let mut parts = vec![format!(
        "{} obstacle{}",
        s.obstacles.len(),
        if s.obstacles.len() == 1 { "" } else { "s" }
    )];
    if !s.flow.sinks.is_empty() {
        parts.push(format!(
            "{} sink{}",
            s.flow.sinks.len(),
            if s.flow.sinks.len() == 1 { "" } else { "s" }
        ));
    }
    parts.push(format!("method {}", s.flow.method.name()));
    if let Some(r) = field.exact_report() {
        parts.push(format!("{} Laurent terms, boundary residual {:.1e}", r.total_terms, r.residual));
    }
    if s.flow.escape.is_some() {
        parts.push("escape vortex".into());
    }
    if let Some(n) = s.agent_count() {
        parts.push(format!("{n} agent{}", if n == 1 { "" } else { "s" }));
    }
    match &s.swarm {
        Some(w) => parts.push(format!("swarm connectivity {}, view {}", w.connectivity.name(), w.view.name())),
        None => parts.push("no swarm".into()),
    }
    if let Some(r) = &s.robot {
        parts.push(format!("robot {}", r.model.name()));
    }
    if let Some(f) = s.sense.as_ref().filter(|f| f.spec.is_active()) {
        let p = &f.spec;
        parts.push(format!(
            "sensing delay {} s ({} steps), dropout {}, position noise {}, actuation noise {}",
            f.delay, p.delay_steps, p.dropout, p.position_noise, p.actuation_noise
        ));
    }
    if let Some(sim) = s.sim {
        parts.push(format!(
            "{} steps of dt {}",
            swarmflow::sim::step_count(sim.duration, sim.dt),
            sim.dt
        ));
    }
    if as_json {
        say!("{}", check_json(&s, &field, &parts.join(", ")));
    } else {
        say!("ok: {}: {}", s.name, parts.join(", "));
    }
    Ok(())
}

/// `check --json`: the summary's facts, and each obstacle as the flow
/// uses it: its centre, radius and body, and its `influence_radius` `R_k`
/// where the method is thresholded (resolved under `influence = "auto"`;
/// null for the other methods, which have none).
fn check_json(s: &swarmflow_scenario::Scenario, field: &swarmflow::flow::Field, summary: &str) -> serde_json::Value {
    use serde_json::json;
    let influence = match s.flow.method {
        swarmflow::flow::Method::Thresholded { influence } => Some(influence),
        _ => None,
    };
    let obstacles: Vec<serde_json::Value> = field
        .obstacles()
        .iter()
        .map(|o| {
            json!({
                "center": [o.center.re, o.center.im],
                "radius": o.radius,
                "body": o.body,
                "influence_radius": influence.map(|i| o.threshold_radius(i)).filter(|r| r.is_finite()),
            })
        })
        .collect();
    json!({
        "ok": true,
        "name": s.name,
        "method": s.flow.method.name(),
        "influence": if s.flow.influence_auto { json!("auto") } else { json!(influence) },
        "obstacles": obstacles,
        "sinks": s.flow.sinks.len(),
        "agents": s.agent_count(),
        "steps": s.sim.map(|sim| swarmflow::sim::step_count(sim.duration, sim.dt)),
        "summary": summary,
    })
}

/// `swarmflow show`: the resolved scenario on standard output.
pub fn show(args: &ScenarioArgs) -> Result {
    let s = swarmflow_scenario::load(&args.scenario, &args.set)?;
    let field = s.field()?;
    // The stuck speed as a run uses it (its default depends on the flow).
    let stuck = match &s.sim {
        Some(sim) => Some(match sim.stuck_speed {
            Some(v) => v,
            None => {
                let starts = if s.agents.is_some() { s.starts_in(&field)? } else { Vec::new() };
                1e-3 * swarmflow::flow::speed_scale_at(&field, &starts)
            }
        }),
        None => None,
    };
    // The command as a comment: one line whatever the arguments hold
    // (control characters written as escapes).
    let plain = |s: &str| -> String {
        s.chars()
            .map(|c| {
                if c.is_control() {
                    c.escape_default().to_string()
                } else {
                    c.to_string()
                }
            })
            .collect()
    };
    let mut how = format!("swarmflow show {}", plain(&args.scenario));
    for o in &args.set {
        how.push_str(&format!(" --set '{}'", plain(o)));
    }
    say!("# {how}");
    say!("# Every default written out: `swarmflow run` of this file gives the same run.");
    say!("{}", s.to_resolved_toml(stuck).map_err(Failure::Run)?.trim_end());
    Ok(())
}
