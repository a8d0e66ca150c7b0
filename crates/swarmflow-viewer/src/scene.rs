//! What the page draws once per scene: the region, the bodies (and where
//! the moving ones go), sinks, the goal line, and the flow's streamlines
//! and stagnation points at a time.

use serde_json::{Value, json};
use swarmflow::Complex64;
use swarmflow::flow::{Field, stagnation};
use swarmflow_scenario::Scenario;

/// Streamlines across the region's larger side.
const STREAMLINES: usize = 28;

/// Rounds for the page (a thousandth of a unit is below a pixel of any
/// sensible view); non-finite values become null.
fn r(v: f64) -> Value {
    if v.is_finite() {
        json!((v * 1e4).round() / 1e4)
    } else {
        Value::Null
    }
}

fn point(z: Complex64) -> Value {
    json!([r(z.re), r(z.im)])
}

/// The static part of the scene: `{"type": "scene", ...}` without the
/// mode's own keys, which the caller adds.
pub fn scene(s: &Scenario, field: &Field, duration: f64) -> serde_json::Map<String, Value> {
    let region = s.region();
    let obstacles: Vec<Value> = field
        .obstacles()
        .iter()
        .map(|o| {
            let path: Vec<Value> = if o.moves() {
                (0..=64).map(|k| point(o.center_at(duration * k as f64 / 64.0))).collect()
            } else {
                Vec::new()
            };
            json!({
                "center": point(o.center),
                "radius": r(o.radius),
                "body": r(o.body),
                "moves": o.moves(),
                "path": path,
            })
        })
        .collect();
    let sinks: Vec<Value> = field
        .free_stream()
        .sinks
        .iter()
        .map(|k| json!({"at": point(k.at), "capture": r(k.capture)}))
        .collect();
    let title = s.caption();
    let mut m = serde_json::Map::new();
    m.insert("type".into(), json!("scene"));
    m.insert("name".into(), json!(s.name));
    m.insert("title".into(), json!(title));
    m.insert("description".into(), json!(s.description));
    m.insert("method".into(), json!(field.method().name()));
    m.insert("region".into(), json!({"min": point(region.min), "max": point(region.max)}));
    m.insert("obstacles".into(), Value::Array(obstacles));
    m.insert("sinks".into(), Value::Array(sinks));
    m.insert("goal".into(), s.goal.map_or(Value::Null, r));
    m.insert("sensor_range".into(), s.swarm.map_or(Value::Null, |w| r(w.sensor_range)));
    m
}

/// Whether the drawn flow changes with time (moving bodies, the escape vortex).
pub fn varies(field: &Field) -> bool {
    field.is_moving() || field.spec().escape.is_some()
}

/// `{"type": "field", ...}`: the streamlines and stagnation points at `t`.
pub fn field_message(s: &Scenario, field: &Field, t: f64) -> Value {
    let region = s.region();
    let lines: Vec<Value> = swarmflow_plot::trace_streamlines(field, t, region, STREAMLINES)
        .iter()
        .map(|l| Value::Array(l.points.iter().flat_map(|z| [r(z.re), r(z.im)]).collect()))
        .collect();
    let stagnation: Vec<Value> = stagnation::find(field, t, region).iter().map(|p| point(p.z)).collect();
    json!({"type": "field", "time": r(t), "streamlines": lines, "stagnation": stagnation})
}
