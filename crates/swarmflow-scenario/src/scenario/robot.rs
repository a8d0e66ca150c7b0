//! `[robot]` (SCENARIO.md "Additions (wave 3)", MODEL.md section 11).

use super::{Table, Walker};
use crate::error::ScenarioError;
use crate::tree::{Node, Value};
use swarmflow::sim::robot::{Feedforward, Model, RobotSpec, StartHeading, StartVelocity, Tracking};

/// The keys of `[robot]`.
pub(crate) const ROBOT_KEYS: &[&str] = &[
    "model",
    "tracking",
    "look_ahead",
    "max_speed",
    "max_turn_rate",
    "max_accel",
    "wheelbase",
    "wheel_speed",
    "k_heading",
    "k_velocity",
    "feedforward",
    "heading",
    "start_velocity",
];

/// Reads `[robot]`; `agents`: how many agents the scenario places (a
/// heading list must have one per agent). Every key is type-checked;
/// those the model does not use are ignored.
pub(crate) fn read_robot(w: &Walker, n: &Node, agents: Option<usize>) -> Result<RobotSpec, ScenarioError> {
    let t = w.table(n, "robot")?;
    w.check_keys(&t, ROBOT_KEYS)?;
    let d = RobotSpec::default();
    let names: Vec<&str> = Model::ALL.iter().map(Model::name).collect();
    let model = match t.get("model") {
        None => Model::Point,
        Some(v) => {
            let name = w.choice(v, "robot.model", &names)?;
            Model::ALL.into_iter().find(|m| m.name() == name).unwrap_or_default()
        }
    };
    // Keys the model does not use are type-checked, then ignored (MODEL.md
    // section 11): their values are not read.
    let uses = |key: &str| model_keys(model).contains(&key);
    for &key in ROBOT_KEYS.iter().filter(|&&k| k != "model" && k != "tracking" && !uses(k)) {
        if let Some(v) = t.get(key) {
            type_check(w, v, &t.key(key))?;
        }
    }
    let get = |key: &str| t.get(key).filter(|_| uses(key));
    let positive = |key: &str, default: f64| -> Result<f64, ScenarioError> {
        get(key)
            .map(|v| w.positive(v, &t.key(key)))
            .transpose()
            .map(|v| v.unwrap_or(default))
    };
    let gain = |key: &str, default: f64| -> Result<f64, ScenarioError> {
        get(key)
            .map(|v| w.non_negative(v, &t.key(key)))
            .transpose()
            .map(|v| v.unwrap_or(default))
    };
    let look_ahead = get("look_ahead").map(|v| w.positive(v, "robot.look_ahead")).transpose()?;
    let tracking = match t.get("tracking") {
        None => Tracking::Heading,
        Some(v) => match w.choice(v, "robot.tracking", &["heading", "look-ahead"])? {
            "heading" => Tracking::Heading,
            _ => {
                if matches!(model, Model::Point | Model::DoubleIntegrator) {
                    return Err(w.err(
                        &v.origin,
                        "robot.tracking",
                        format!(
                            "\"look-ahead\" needs a heading: it is for \"unicycle\" and \"diff-drive\", not \"{}\"",
                            model.name()
                        ),
                    ));
                }
                let l = look_ahead.ok_or_else(|| {
                    w.err(
                        t.origin,
                        "robot.look_ahead",
                        "missing: tracking = \"look-ahead\" needs the distance `look_ahead = l > 0` of the point ahead of the body",
                    )
                })?;
                Tracking::LookAhead(l)
            }
        },
    };
    let wheelbase = get("wheelbase").map(|v| w.positive(v, "robot.wheelbase")).transpose()?;
    if model == Model::DiffDrive && wheelbase.is_none() {
        return Err(w.err(
            t.origin,
            "robot.wheelbase",
            "missing: a \"diff-drive\" needs its wheelbase `wheelbase = L > 0` (the distance between its wheels)",
        ));
    }
    let feedforward = match get("feedforward") {
        None => Feedforward::None,
        Some(v) => match w.choice(v, "robot.feedforward", &["none", "flow"])? {
            "none" => Feedforward::None,
            _ => Feedforward::Flow,
        },
    };
    let start_velocity = match get("start_velocity") {
        None => StartVelocity::Command,
        Some(v) => match w.choice(v, "robot.start_velocity", &["command", "zero"])? {
            "command" => StartVelocity::Command,
            _ => StartVelocity::Zero,
        },
    };
    Ok(RobotSpec {
        model,
        tracking,
        max_speed: positive("max_speed", d.max_speed)?,
        max_turn_rate: positive("max_turn_rate", d.max_turn_rate)?,
        max_accel: positive("max_accel", d.max_accel)?,
        wheelbase: wheelbase.unwrap_or(d.wheelbase),
        wheel_speed: positive("wheel_speed", d.wheel_speed)?,
        k_heading: gain("k_heading", d.k_heading)?,
        k_velocity: gain("k_velocity", d.k_velocity)?,
        feedforward,
        heading: if uses("heading") {
            read_heading(w, &t, agents)?
        } else {
            StartHeading::Command
        },
        start_velocity,
        speed_scale: d.speed_scale,
    })
}

/// The keys of `[robot]` that `model` uses (besides `model` and
/// `tracking`).
fn model_keys(model: Model) -> &'static [&'static str] {
    match model {
        Model::Point => &[],
        Model::Unicycle => &["look_ahead", "max_speed", "max_turn_rate", "k_heading", "feedforward", "heading"],
        Model::DiffDrive => &[
            "look_ahead",
            "max_speed",
            "max_turn_rate",
            "wheelbase",
            "wheel_speed",
            "k_heading",
            "feedforward",
            "heading",
        ],
        Model::DoubleIntegrator => &["max_speed", "max_accel", "k_velocity", "start_velocity"],
    }
}

/// A key the model does not use, checked for its type alone: a number,
/// a string, or (`heading`) a string, a number or a list of numbers.
fn type_check(w: &Walker, v: &Node, key: &str) -> Result<(), ScenarioError> {
    let numeric = |v: &Node| matches!(v.value, Value::Int(_) | Value::Float(_));
    let (ok, expected) = match key {
        "robot.feedforward" | "robot.start_velocity" => (matches!(v.value, Value::Str(_)), "a string"),
        "robot.heading" => (
            match &v.value {
                Value::Str(_) | Value::Int(_) | Value::Float(_) => true,
                Value::Array(items) => items.iter().all(numeric),
                _ => false,
            },
            "\"command\", a number (radians) or a list of numbers",
        ),
        _ => (numeric(v), "a number"),
    };
    if ok {
        Ok(())
    } else {
        Err(w.err(&v.origin, key, format!("expected {expected}, got {}", v.value.type_name())))
    }
}

/// `heading = "command" | radians | [radians per agent]`.
fn read_heading(w: &Walker, t: &Table, agents: Option<usize>) -> Result<StartHeading, ScenarioError> {
    let Some(v) = t.get("heading") else {
        return Ok(StartHeading::Command);
    };
    match &v.value {
        Value::Str(_) => {
            w.choice(v, "robot.heading", &["command"])?;
            Ok(StartHeading::Command)
        }
        Value::Int(_) | Value::Float(_) => Ok(StartHeading::All(w.number(v, "robot.heading")?)),
        Value::Array(items) => {
            if let Some(n) = agents
                && items.len() != n
            {
                return Err(w.err(
                    &v.origin,
                    "robot.heading",
                    format!(
                        "{} headings for {n} agents: give one per agent, in the order of [agents], or one number for all",
                        items.len()
                    ),
                ));
            }
            let list = items
                .iter()
                .enumerate()
                .map(|(i, h)| w.number(h, &format!("robot.heading[{i}]")))
                .collect::<Result<Vec<f64>, _>>()?;
            Ok(StartHeading::Each(list))
        }
        other => Err(w.err(
            &v.origin,
            "robot.heading",
            format!(
                "expected \"command\", a number (radians) or a list of one per agent, got {}",
                other.type_name()
            ),
        )),
    }
}
