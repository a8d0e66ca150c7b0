//! What one run cannot settle, over seeds (`paper --seeds N`): Fig. 9
//! against Fig. 8 from random starts, line-of-sight against random
//! connectivity (at the built-in repellent reach and at m = 1.0, inside the
//! paper's 1 <= m <= 1.5), and whether Gazi and Passino's cohesion bound,
//! proven for all-to-all interaction, holds under front view and a limited
//! sensor range.

use rayon::prelude::*;
use serde_json::{Value, json};
use swarmflow::Complex64;
use swarmflow::sim::Metrics;
use swarmflow_scenario::{Scenario, Starts};
use swarmflow_study::stats::{mcnemar_exact, mean_interval, paired_rate_difference, wilcoxon_signed_rank, wilson};

use crate::{PaperError, finite_or_null, simulate};

/// One side of a comparison: a scenario (built in, or TOML text), its
/// overrides, and the starts drawn from each seed.
struct Side {
    label: &'static str,
    scenario: Source,
    overrides: Vec<String>,
    /// Random starts in place of the scenario's positions.
    starts: Option<(usize, Complex64, Complex64)>,
}

enum Source {
    Builtin(&'static str),
    Text(&'static str, String),
}

impl Side {
    fn load(&self, seed: u64) -> Result<Scenario, PaperError> {
        let mut o = self.overrides.clone();
        o.push(format!("sim.seed={seed}"));
        let mut s = match &self.scenario {
            Source::Builtin(name) => swarmflow_scenario::load(name, &o)?,
            Source::Text(name, text) => swarmflow_scenario::parse(text, name, &o)?,
        };
        if let (Some((count, min, max)), Some(a)) = (self.starts, s.agents.as_mut()) {
            a.starts = Starts::Random { count, min, max };
        }
        Ok(s)
    }

    fn name(&self) -> &str {
        match &self.scenario {
            Source::Builtin(n) | Source::Text(n, _) => n,
        }
    }

    fn describe(&self) -> Value {
        json!({
            "label": self.label,
            "scenario": self.name(),
            "overrides": self.overrides,
            "starts": self.starts.map(|(n, a, b)| json!({"count": n, "min": [a.re, a.im], "max": [b.re, b.im]})),
        })
    }
}

/// The measures of one side over the seeds, with 95% intervals.
fn side_json(
    side: &Side,
    runs: &[Metrics],
    metric: &str,
    value: impl Fn(&Metrics) -> f64,
    holds: Option<&dyn Fn(&Metrics) -> bool>,
) -> Value {
    let n = runs.len();
    let values: Vec<f64> = runs.iter().map(&value).collect();
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    let free = runs.iter().filter(|m| m.agents_collided.is_empty()).count();
    let mut v = side.describe();
    v["collision_free"] = json!(free);
    v["collision_free_fraction"] = json!(free as f64 / n.max(1) as f64);
    v["collision_free_interval"] = interval(wilson(free, n));
    v["metric"] = json!(metric);
    match mean_interval(&finite) {
        Some((mean, sd, lo, hi)) => {
            v["mean"] = finite_or_null(mean);
            v["sd"] = finite_or_null(sd);
            v["interval"] = json!([finite_or_null(lo), finite_or_null(hi)]);
        }
        None => {
            v["mean"] = Value::Null;
            v["interval"] = Value::Null;
        }
    }
    v["values"] = json!(values.iter().map(|&x| finite_or_null(x)).collect::<Vec<_>>());
    if let Some(h) = holds {
        let k = runs.iter().filter(|m| h(m)).count();
        v["holds"] = json!(k);
        v["holds_fraction"] = json!(k as f64 / n.max(1) as f64);
        v["holds_interval"] = interval(wilson(k, n));
    }
    v
}

fn interval(w: Option<(f64, f64)>) -> Value {
    w.map_or(Value::Null, |(a, b)| json!([a, b]))
}

/// Every side's run for seeds `0 .. n`, the seeds side by side.
fn runs(sides: &[Side], n: usize) -> Result<Vec<Vec<Metrics>>, PaperError> {
    sides
        .iter()
        .map(|side| {
            (0..n as u64)
                .into_par_iter()
                .map(|seed| simulate(&side.load(seed)?))
                .collect::<Result<Vec<_>, _>>()
        })
        .collect()
}

/// A comparison's summary: its name and question, the seeds, how often its
/// claim held (95% Wilson), and each side.
fn comparison(name: &str, question: &str, n: usize, held: Option<usize>, sides: Vec<Value>) -> Value {
    let mut v = json!({"name": name, "question": question, "seeds": n, "sides": sides});
    if let Some(k) = held {
        v["verdict"] = json!(match k {
            0 => "no seed",
            k if k == n => "every seed",
            _ => "some seeds",
        });
        v["held"] = json!(k);
        v["holds_fraction"] = json!(k as f64 / n.max(1) as f64);
        v["holds_interval"] = interval(wilson(k, n));
    }
    v
}

/// A p-value as a reader takes it in: `p = 0.062`, `p < 0.001`.
fn p_text(p: f64) -> String {
    if p < 0.001 { "p < 0.001".into() } else { format!("p = {p:.3}") }
}

/// How strong a paired test's p-value says a difference is, in words.
fn strength(p: f64) -> &'static str {
    if p < 0.01 {
        "a clear difference"
    } else if p < 0.05 {
        "a difference at the 5% level"
    } else {
        "not distinguishable on these seeds"
    }
}

/// The effect of a paired binary outcome (`outcome`, per seed) between
/// sides `a` and `b` on the same seeds: both rates, their difference with
/// Agresti and Min's interval, and McNemar's exact test on the seeds where
/// they disagree; its `statement` follows from those numbers.
fn rate_effect(what: &str, a: (&str, &[bool]), b: (&str, &[bool])) -> Value {
    let n = a.1.len().min(b.1.len());
    let (ka, kb) = (
        a.1.iter().take(n).filter(|x| **x).count(),
        b.1.iter().take(n).filter(|x| **x).count(),
    );
    let only_a = (0..n).filter(|&k| a.1[k] && !b.1[k]).count();
    let only_b = (0..n).filter(|&k| !a.1[k] && b.1[k]).count();
    let p = mcnemar_exact(only_a, only_b);
    let (d, lo, hi) = paired_rate_difference(only_a, only_b, n).unwrap_or((f64::NAN, f64::NAN, f64::NAN));
    let mut statement = format!(
        "{what}: {} on {ka} of {n} seeds, {} on {kb}; difference {d:+.2} (95% [{lo:+.2}, {hi:+.2}]); they disagree on {} seeds ({only_a} for the first, {only_b} for the second), McNemar exact {}: {}",
        a.0,
        b.0,
        only_a + only_b,
        p_text(p),
        strength(p)
    );
    if p >= 0.05 && only_a + only_b < 6 {
        statement.push_str(" (no split of fewer than 6 disagreeing seeds can reach p < 0.05)");
    }
    json!({
        "kind": "paired rates",
        "measure": what,
        "sides": [a.0, b.0],
        "seeds": n,
        "counts": [ka, kb],
        "discordant": [only_a, only_b],
        "difference": finite_or_null(d),
        "interval": [finite_or_null(lo), finite_or_null(hi)],
        "test": "McNemar exact",
        "p": finite_or_null(p),
        "statement": statement,
    })
}

/// The effect of a paired measure (`metric`, per seed) between sides `a`
/// and `b`: the mean of the differences `a - b` with its t interval, and
/// the Wilcoxon signed-rank test; seeds where either is missing are left
/// out. Its `statement` follows from the numbers.
fn measure_effect(metric: &str, a: (&str, &[f64]), b: (&str, &[f64])) -> Value {
    let diffs: Vec<f64> = a.1.iter().zip(b.1).map(|(x, y)| x - y).filter(|d| d.is_finite()).collect();
    let (mean, lo, hi) = mean_interval(&diffs).map_or((f64::NAN, f64::NAN, f64::NAN), |(m, _, lo, hi)| (m, lo, hi));
    let (w, m, p) = wilcoxon_signed_rank(&diffs);
    let direction = if p < 0.05 {
        if mean > 0.0 {
            format!(": {} is larger", a.0)
        } else {
            format!(": {} is smaller", a.0)
        }
    } else {
        String::new()
    };
    json!({
        "kind": "paired measure",
        "measure": metric,
        "sides": [a.0, b.0],
        "seeds": diffs.len(),
        "mean_difference": finite_or_null(mean),
        "interval": [finite_or_null(lo), finite_or_null(hi)],
        "test": "Wilcoxon signed-rank",
        "w_plus": w,
        "nonzero": m,
        "p": finite_or_null(p),
        "statement": format!(
            "{metric}, {} minus {} paired over {} seeds: {mean:+.3} (95% [{lo:+.3}, {hi:+.3}]); Wilcoxon signed-rank {}: {}{direction}",
            a.0,
            b.0,
            diffs.len(),
            p_text(p),
            strength(p)
        ),
    })
}

fn collision_free(runs: &[Metrics]) -> Vec<bool> {
    runs.iter().map(|m| m.agents_collided.is_empty()).collect()
}

/// Fig. 8's five starts span x in [-3, -2] and y in [-6, 5]: the random
/// starts are drawn from a box around them.
const FIG8_BOX: (Complex64, Complex64) = (Complex64::new(-3.5, -6.0), Complex64::new(-1.5, 5.0));

/// A swarm alone in a uniform flow (no obstacles): Fig. 8's gains, 20
/// agents from random starts in a 12 x 12 box, 20 s.
pub(crate) fn cohesion_toml() -> String {
    r#"name = "cohesion"
description = "Gazi-Passino cohesion in a uniform flow: Fig. 8's gains (k1 = 1, k2 = 20, k3 = 0.2), 20 agents from random starts in a 12 x 12 box, no obstacles"
[flow]
uniform = { speed = 1.0, angle = 0.0 }
[swarm]
attraction = 1.0
repulsion = 20.0
spread = 0.2
view = "all"
[agents]
random = { count = 20, min = [-6.0, -6.0], max = [6.0, 6.0] }
[sim]
dt = 0.002
duration = 20.0
"#
    .to_string()
}

/// The comparisons over seeds `0 .. n`, as `summary.json`'s
/// `comparisons` has them.
pub fn comparisons(n: usize) -> Result<Vec<Value>, PaperError> {
    let mut out = Vec::new();
    fig09_vs_fig08(n, &mut out)?;
    connectivity(n, &mut out)?;
    gazi_passino(n, &mut out)?;
    Ok(out)
}

/// Fig. 9 against Fig. 8 on the same random starts.
fn fig09_vs_fig08(n: usize, out: &mut Vec<Value>) -> Result<(), PaperError> {
    // Fig. 9 against Fig. 8: the same random starts for both.
    let sides = [
        Side {
            label: "Fig. 8: switching",
            scenario: Source::Builtin("paper/fig08"),
            overrides: vec![],
            starts: Some((5, FIG8_BOX.0, FIG8_BOX.1)),
        },
        Side {
            label: "Fig. 9: repellents",
            scenario: Source::Builtin("paper/fig09"),
            overrides: vec![],
            starts: Some((5, FIG8_BOX.0, FIG8_BOX.1)),
        },
    ];
    let r = runs(&sides, n)?;
    let held = (0..n)
        .filter(|&k| r[1][k].agents_collided.is_empty() && r[1][k].mean_swarm_radius < r[0][k].mean_swarm_radius)
        .count();
    let radius = |m: &[Metrics]| m.iter().map(|m| m.mean_swarm_radius).collect::<Vec<f64>>();
    let effects = vec![
        measure_effect(
            "mean swarm radius",
            ("Fig. 8: switching", &radius(&r[0])),
            ("Fig. 9: repellents", &radius(&r[1])),
        ),
        rate_effect(
            "collision-free",
            ("Fig. 9: repellents", &collision_free(&r[1])),
            ("Fig. 8: switching", &collision_free(&r[0])),
        ),
    ];
    out.push(with_effects(comparison(
        "fig09-vs-fig08",
        "Do repellents (Fig. 9) keep the swarm tighter than switching (Fig. 8), without a collision? Per seed: Fig. 9 collision-free and its mean swarm radius below Fig. 8's on the same starts",
        n,
        Some(held),
        sides
            .iter()
            .zip(&r)
            .map(|(s, m)| side_json(s, m, "mean_swarm_radius", |m| m.mean_swarm_radius, None))
            .collect(),
    ), effects));
    Ok(())
}

/// Line-of-sight against random connectivity (and all-connected) on the same starts, at the built-in reach and at m = 1.0.
fn connectivity(n: usize, out: &mut Vec<Value>) -> Result<(), PaperError> {
    // Line-of-sight against random connectivity (and all-connected), on the
    // same starts, at the built-in reach and at m = 1.0.
    for (name, reach) in [("random-vs-line-of-sight", None), ("random-vs-line-of-sight-reach-1", Some(1.0))] {
        let o: Vec<String> = reach.map_or(vec![], |m: f64| {
            (0..5).map(|k| format!("obstacles[{k}].repel.reach={m:?}")).collect()
        });
        let sides = [
            Side {
                label: "Fig. 10: line-of-sight",
                scenario: Source::Builtin("paper/fig10"),
                overrides: o.clone(),
                starts: None,
            },
            Side {
                label: "Fig. 11: random",
                scenario: Source::Builtin("paper/fig11"),
                overrides: o.clone(),
                starts: None,
            },
            Side {
                label: "all connected",
                scenario: Source::Builtin("paper/fig10all"),
                overrides: o.clone(),
                starts: None,
            },
        ];
        let r = runs(&sides, n)?;
        let held = (0..n)
            .filter(|&k| r[0][k].agents_collided.is_empty() && r[1][k].agents_collided.is_empty())
            .count();
        let effects = vec![
            rate_effect(
                "collision-free",
                ("line-of-sight", &collision_free(&r[0])),
                ("all connected", &collision_free(&r[2])),
            ),
            rate_effect(
                "collision-free",
                ("random", &collision_free(&r[1])),
                ("all connected", &collision_free(&r[2])),
            ),
            rate_effect(
                "collision-free",
                ("line-of-sight", &collision_free(&r[0])),
                ("random", &collision_free(&r[1])),
            ),
        ];
        let question = match reach {
            None => "Do line-of-sight (Fig. 10) and random (Fig. 11) connectivity both avoid every collision on the same random starts? All-connected is the comparison".to_string(),
            Some(m) => format!("The same at repellent reach m = {m} (inside the paper's 1 <= m <= 1.5)"),
        };
        out.push(with_effects(
            comparison(
                name,
                &question,
                n,
                Some(held),
                sides
                    .iter()
                    .zip(&r)
                    .map(|(s, m)| side_json(s, m, "min_clearance", |m| m.min_clearance.unwrap_or(f64::NAN), None))
                    .collect(),
            ),
            effects,
        ));
    }
    Ok(())
}

/// Gazi-Passino's bound under all-to-all, front view and a limited range.
fn gazi_passino(n: usize, out: &mut Vec<Value>) -> Result<(), PaperError> {
    // Gazi-Passino's bound under front view and a limited range.
    let text = cohesion_toml();
    let law = swarmflow_scenario::parse(&text, "cohesion", &[])?
        .swarm
        .ok_or_else(|| PaperError::Run("cohesion: no swarm".into()))?;
    let bound = law.interaction.swarm_radius_bound();
    let sides = [
        ("all-to-all (the proven case)", vec!["swarm.view=all"]),
        ("front view", vec!["swarm.view=front"]),
        ("sensor range 3", vec!["swarm.view=all", "swarm.sensor_range=3.0"]),
        ("front view, sensor range 3", vec!["swarm.view=front", "swarm.sensor_range=3.0"]),
    ]
    .map(|(label, o)| Side {
        label,
        scenario: Source::Text("cohesion", text.clone()),
        overrides: o.into_iter().map(String::from).collect(),
        starts: None,
    });
    let r = runs(&sides, n)?;
    let within = |m: &Metrics| m.final_swarm_radius <= bound;
    let mut cohesion = comparison(
        "gazi-passino-bound",
        &format!(
            "Does every agent end within Gazi and Passino's bound (k2/k1) sqrt(k3/2) exp(-1/2) = {bound:.4} of the swarm's centre? Proven for all-to-all interaction; per side, the seeds on which the final swarm radius is within it"
        ),
        n,
        Some(r[0].iter().filter(|m| within(m)).count()),
        sides
            .iter()
            .zip(&r)
            .map(|(s, m)| {
                let mut v = side_json(s, m, "final_swarm_radius", |m| m.final_swarm_radius, Some(&within));
                let one = m.iter().filter(|m| m.final_components == 1).count();
                v["one_component"] = json!(one);
                v
            })
            .collect(),
    );
    cohesion["bound"] = json!(bound);
    cohesion["scenario_toml"] = json!(text);
    let final_radius = |m: &[Metrics]| m.iter().map(|m| m.final_swarm_radius).collect::<Vec<f64>>();
    let within_all = |m: &[Metrics]| m.iter().map(within).collect::<Vec<bool>>();
    let cohesion = with_effects(
        cohesion,
        vec![
            measure_effect(
                "final swarm radius",
                ("front view", &final_radius(&r[1])),
                ("all-to-all", &final_radius(&r[0])),
            ),
            rate_effect(
                "within the bound",
                ("all-to-all", &within_all(&r[0])),
                ("front view", &within_all(&r[1])),
            ),
        ],
    );
    out.push(cohesion);
    Ok(())
}

/// A comparison with its effects (`effects`: each with its statement).
fn with_effects(mut c: Value, effects: Vec<Value>) -> Value {
    c["effects"] = Value::Array(effects);
    c
}

/// The comparisons as a section of `summary.md`.
pub fn markdown(comparisons: &[Value]) -> String {
    let mut md = String::from("\n## Over seeds: what one run cannot settle\n\n");
    for c in comparisons {
        let f = |v: &Value| v.as_f64().map_or("-".to_string(), |x| format!("{x:.3}"));
        let pair = |v: &Value| match v.as_array() {
            Some(a) if a.len() == 2 => format!("[{}, {}]", f(&a[0]), f(&a[1])),
            _ => "-".into(),
        };
        md.push_str(&format!(
            "**{}** ({} seeds). {}\n\n",
            c["name"].as_str().unwrap_or(""),
            c["seeds"],
            c["question"].as_str().unwrap_or("")
        ));
        if let (Some(k), Some(n)) = (c["held"].as_u64(), c["seeds"].as_u64()) {
            let verdict = match k {
                0 => format!("**Holds on no seed** (0 of {n}, 95% {})", pair(&c["holds_interval"])),
                k if k == n => format!("Holds on every seed ({k} of {n}, 95% {})", pair(&c["holds_interval"])),
                k => format!(
                    "**Holds on {k} of {n} seeds** (95% {}): not a claim that holds",
                    pair(&c["holds_interval"])
                ),
            };
            md.push_str(&format!("{verdict}.\n\n"));
        }
        let cohesion = c.get("bound").is_some();
        md.push_str(if cohesion {
            "| Side | One component | Metric | Mean (95%) | Within bound (95%) |\n|---|---|---|---|---|\n"
        } else {
            "| Side | Collision-free (95%) | Metric | Mean (95%) | |\n|---|---|---|---|---|\n"
        });
        for s in c["sides"].as_array().into_iter().flatten() {
            let within = match s.get("holds") {
                Some(k) => format!("{k} ({})", pair(&s["holds_interval"])),
                None => "-".into(),
            };
            let first = if cohesion {
                format!("{} of {}", s["one_component"], c["seeds"])
            } else {
                format!("{} {}", s["collision_free"], pair(&s["collision_free_interval"]))
            };
            md.push_str(&format!(
                "| {} | {} | {} | {} {} | {} |\n",
                s["label"].as_str().unwrap_or(""),
                first,
                s["metric"].as_str().unwrap_or(""),
                f(&s["mean"]),
                pair(&s["interval"]),
                within
            ));
        }
        if c["effects"].as_array().is_some_and(|e| !e.is_empty()) {
            md.push('\n');
        }
        for e in c["effects"].as_array().into_iter().flatten() {
            md.push_str(&format!("- {}\n", e["statement"].as_str().unwrap_or("")));
        }
        md.push('\n');
    }
    md
}
