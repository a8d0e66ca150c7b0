//! `[sense]` (SCENARIO.md "Additions (wave 3)", MODEL.md section 12).

use super::{SimSpec, Walker};
use crate::error::ScenarioError;
use crate::tree::Node;
use swarmflow::sim::SenseSpec;

/// `[sense]` as the file gives it (the delay in seconds) and in steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SenseFile {
    /// `delay`, seconds.
    pub delay: f64,
    /// The same in steps, with the rest.
    pub spec: SenseSpec,
}

/// Reads `[sense]`; the delay must be a whole number of `[sim] dt`.
pub(crate) fn read_sense(w: &Walker, n: &Node, sim: Option<&SimSpec>) -> Result<SenseFile, ScenarioError> {
    let t = w.table(n, "sense")?;
    w.check_keys(&t, &["delay", "dropout", "position_noise", "actuation_noise"])?;
    let get = |key: &str| -> Result<f64, ScenarioError> {
        t.get(key)
            .map(|v| w.non_negative(v, &t.key(key)))
            .transpose()
            .map(|v| v.unwrap_or(0.0))
    };
    let delay = get("delay")?;
    let dropout = get("dropout")?;
    if dropout > 1.0
        && let Some(v) = t.get("dropout")
    {
        return Err(w.err(
            &v.origin,
            "sense.dropout",
            format!("must be a probability from 0 to 1, got {}", super::short(dropout)),
        ));
    }
    let delay_steps = if delay > 0.0 {
        let Some(sim) = sim else {
            return Err(w.err(
                t.origin,
                "sense.delay",
                "a delay is a whole number of steps: it needs a [sim] table with `dt`",
            ));
        };
        let ratio = delay / sim.dt;
        let k = ratio.round();
        let origin = t.get("delay").map_or(t.origin, |v| &v.origin);
        // Within 1e-9 of a whole number of steps, zero included (then no
        // delay: MODEL.md section 12 rounds it to k = 0).
        if !((ratio - k).abs() < 1e-9) {
            return Err(w.err(
                origin,
                "sense.delay",
                format!(
                    "{} s is {} steps of dt {}: a delay must be a whole number of steps (e.g. {} s)",
                    super::short(delay),
                    super::short(ratio),
                    super::short(sim.dt),
                    super::short(k.max(1.0) * sim.dt)
                ),
            ));
        }
        if k > super::MAX_STEPS {
            return Err(w.err(
                origin,
                "sense.delay",
                format!("{} steps: at most {:e}", super::short(k), super::MAX_STEPS),
            ));
        }
        k as u64
    } else {
        0
    };
    Ok(SenseFile {
        delay,
        spec: SenseSpec {
            delay_steps,
            dropout,
            position_noise: get("position_noise")?,
            actuation_noise: get("actuation_noise")?,
        },
    })
}

/// The most memory the delayed positions may take: as much as the most
/// agents a scenario may have (about 100 bytes each).
pub(crate) const MAX_RING_BYTES: f64 = super::MAX_AGENTS as f64 * 100.0;

/// Refuses a delay whose positions would not fit in memory: a run keeps
/// `min(k, steps)` past positions of each agent (16 bytes each), before
/// anything is allocated.
pub(crate) fn check_ring(w: &Walker, n: &Node, spec: &SenseSpec, sim: &SimSpec, agents: usize) -> Result<(), ScenarioError> {
    let steps = swarmflow::sim::step_count(sim.duration, sim.dt);
    let kept = (spec.delay_steps as f64).min(steps);
    let bytes = kept * agents as f64 * 16.0;
    if bytes <= MAX_RING_BYTES {
        return Ok(());
    }
    let t = w.table(n, "sense")?;
    let origin = t.get("delay").map_or(t.origin, |v| &v.origin);
    Err(w.err(
        origin,
        "sense.delay",
        format!(
            "{} steps of delay keep {} past positions of each of {agents} agents: {:.1} GB, more than the {:.0} GB allowed",
            spec.delay_steps,
            kept,
            bytes / 1e9,
            MAX_RING_BYTES / 1e9
        ),
    ))
}
