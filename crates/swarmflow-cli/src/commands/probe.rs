//! `swarmflow probe` and `swarmflow stagnation`.

use crate::ScenarioArgs;
use crate::failure::{Failure, Result, say};
use serde_json::{Value, json};
use swarmflow::Complex64;
use swarmflow::flow::{Field, stagnation};
use swarmflow_io::finite_or_null;
use swarmflow_scenario::{MAX_MAGNITUDE, short};

/// Parses `X,Y`: two numbers within the scenario files' magnitude limit
/// (past it the flow's products overflow, and a velocity would read null).
pub fn parse_point(s: &str) -> std::result::Result<Complex64, Failure> {
    let bad = || Failure::Input(format!("--at {s}: expected X,Y with two finite numbers, e.g. --at -3,0.5"));
    let (x, y) = s.split_once(',').ok_or_else(bad)?;
    let x: f64 = x.trim().parse().map_err(|_| bad())?;
    let y: f64 = y.trim().parse().map_err(|_| bad())?;
    if !(x.is_finite() && y.is_finite()) {
        return Err(bad());
    }
    if x.abs().max(y.abs()) > MAX_MAGNITUDE {
        return Err(Failure::Input(format!(
            "--at {s}: too large: at most {MAX_MAGNITUDE:e} in magnitude, as in scenario files"
        )));
    }
    Ok(Complex64::new(x, y))
}

fn check_time(time: f64) -> Result {
    if time.is_finite() {
        Ok(())
    } else {
        Err(Failure::Input(format!("--time {time}: must be a finite number")))
    }
}

/// The field at `time`: frozen there where obstacles move (refused where
/// they overlap at that time), as it is otherwise.
fn field_at(s: &swarmflow_scenario::Scenario, time: f64) -> std::result::Result<Field, Failure> {
    let field = s.field()?;
    frozen_at(&field, time)
}

/// A field with moving obstacles frozen at `time` (as it is where none
/// moves), refused (exit code 2) where a body would be beyond 1e99 of the
/// origin then, or where the bodies cannot be placed or solved for: one
/// rule for `probe`, `stagnation` and `plot`.
/// The field at `time` (moving bodies placed), or `--time`'s refusal.
pub fn frozen_at(field: &Field, time: f64) -> std::result::Result<Field, Failure> {
    Ok(swarmflow_run::figure::field_at(field, time, "--time")?)
}

pub fn probe(args: &ScenarioArgs, at: &[String], time: f64, as_json: bool) -> Result {
    check_time(time)?;
    let points = at.iter().map(|s| parse_point(s)).collect::<std::result::Result<Vec<_>, _>>()?;
    let s = swarmflow_scenario::load(&args.scenario, &args.set)?;
    let field = field_at(&s, time)?;
    let rows: Vec<Value> = points
        .iter()
        .map(|&z| {
            let v = field.velocity(z, time);
            let w = field.w(z, time);
            let (u, vv) = if v.re.is_finite() && v.im.is_finite() {
                (finite_or_null(v.re), finite_or_null(v.im))
            } else {
                (Value::Null, Value::Null)
            };
            // At a sink or vortex core the potential is singular: its
            // argument (psi of a sink, phi of a vortex) has no value either.
            let singular = !(w.re.is_finite() && w.im.is_finite());
            let (psi, phi) = if singular {
                (Value::Null, Value::Null)
            } else {
                (finite_or_null(w.im), finite_or_null(w.re))
            };
            // Inside a flow cylinder the numbers are the image field's, not
            // a flow: said, not left to pass for one.
            let inside = field.inside_at(z, time);
            json!({"x": z.re, "y": z.im, "u": u, "v": vv, "psi": psi, "phi": phi, "inside": inside.is_some(), "obstacle": inside})
        })
        .collect();
    if as_json {
        say!("{}", json!({"time": time, "points": rows}));
    } else {
        say!("flow at t = {}:", short(time));
        say!(
            "{:>12} {:>12} {:>14} {:>14} {:>14} {:>14}  inside",
            "x",
            "y",
            "u",
            "v",
            "psi",
            "phi"
        );
        // Eight decimals, and no "-0.00000000" for what rounds to zero.
        let show = |v: &Value| {
            v.as_f64().map_or("null".to_string(), |f| {
                let t = format!("{f:.8}");
                if t.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
                    t.trim_start_matches('-').to_string()
                } else {
                    t
                }
            })
        };
        for r in &rows {
            say!(
                "{:>12} {:>12} {:>14} {:>14} {:>14} {:>14}  {}",
                show(&r["x"]),
                show(&r["y"]),
                show(&r["u"]),
                show(&r["v"]),
                show(&r["psi"]),
                show(&r["phi"]),
                r["obstacle"].as_u64().map_or("-".to_string(), |k| format!("obstacle {k}"))
            );
        }
    }
    Ok(())
}

pub fn stagnation(args: &ScenarioArgs, time: f64, as_json: bool) -> Result {
    check_time(time)?;
    let s = swarmflow_scenario::load(&args.scenario, &args.set)?;
    let field = field_at(&s, time)?;
    let pts = stagnation::find(&field, time, s.region());
    for k in 0..field.obstacles().len() {
        if stagnation::rides_the_flow(&field, k, time) {
            eprintln!(
                "note: obstacle {k} moves with the flow at t = {time}: every point of its circle moves with it; the circle is listed once, at its point at angle 0"
            );
        }
    }
    if as_json {
        let rows: Vec<Value> = pts
            .iter()
            .map(|p| json!({"x": p.z.re, "y": p.z.im, "on_boundary": p.on_boundary.is_some()}))
            .collect();
        say!("{}", json!({"time": time, "points": rows}));
    } else {
        say!(
            "{} stagnation point{} at t = {time}:",
            pts.len(),
            if pts.len() == 1 { "" } else { "s" }
        );
        for p in &pts {
            match p.on_boundary {
                Some(k) => say!("  ({:.10}, {:.10})  on obstacle {k}", p.z.re, p.z.im),
                None => say!("  ({:.10}, {:.10})", p.z.re, p.z.im),
            }
        }
    }
    Ok(())
}
