//! Ours, beyond the paper: Gazi and Passino's cohesion against the
//! swarm's size. Their bound on the final swarm radius does not depend on
//! the number of agents, and it is proved for all-to-all interaction;
//! front view (each agent sees only those ahead of it) breaks the
//! symmetry the proof rests on. This row runs the cohesion scenario for
//! growing N under both and says where, if anywhere, front view leaves
//! the bound, with the theorem's own case checked at every N.
//!
//! Each agent feels every other, so the right-hand side grows with N
//! (the attraction alone contracts at rate `k1 N`): an explicit step
//! stable for 20 agents is not for 1,000. The step is scaled with the
//! swarm, `dt = min(0.002, 0.1 / N)`, and the horizon is
//! `max(2, 400 / N)` seconds (20 s at N = 20, the scenario's own; 2 s from
//! N = 200, where the all-to-all swarm has settled within a second).

use crate::comparisons::cohesion_toml;
use crate::{Figure, PaperError, Runner, finite_or_null, simulate};
use rayon::prelude::*;
use serde_json::{Value, json};
use swarmflow::sim::Metrics;
use swarmflow_study::stats::{mean_interval, wilson};

/// The swarm sizes of `paper --seeds` (`--cohesion-sizes` changes them).
pub const SIZES: [usize; 6] = [20, 50, 100, 200, 500, 1000];

/// Seeds per size at most (the largest swarms cost a minute each).
pub const MAX_SEEDS: usize = 3;

/// The views compared: the proven case first.
const VIEWS: [(&str, &str); 2] = [("all", "all-to-all (the proven case)"), ("front", "front view")];

/// The step and the horizon for `n` agents.
pub fn step_and_horizon(n: usize) -> (f64, f64) {
    let n = n.max(1) as f64;
    ((0.1 / n).min(0.002), (400.0 / n).max(2.0))
}

/// The overrides of one run.
fn overrides(n: usize, view: &str, seed: u64) -> Vec<String> {
    let (dt, horizon) = step_and_horizon(n);
    vec![
        format!("agents.random.count={n}"),
        format!("swarm.view={view}"),
        format!("sim.dt={dt:?}"),
        format!("sim.duration={horizon:?}"),
        format!("sim.seed={seed}"),
    ]
}

/// One size under one view: its runs over the seeds.
struct Point {
    n: usize,
    runs: Vec<Metrics>,
}

impl Point {
    fn radii(&self) -> Vec<f64> {
        self.runs.iter().map(|m| m.final_swarm_radius).collect()
    }

    fn within(&self, bound: f64) -> usize {
        self.runs.iter().filter(|m| m.final_swarm_radius <= bound).count()
    }

    fn mean(&self) -> Option<(f64, f64, f64)> {
        mean_interval(&self.radii()).map(|(m, _, lo, hi)| (m, lo, hi))
    }
}

/// The `cohesion-vs-N` row: for each size in `sizes` and each view, the
/// final swarm radius over `min(seeds, MAX_SEEDS)` seeds against the
/// bound; it holds where every all-to-all run ends within the bound.
pub fn cohesion_vs_size<R: Runner>(runner: &mut R, seeds: usize, sizes: &[usize]) -> Result<Figure, R::Error>
where
    R::Error: From<PaperError>,
{
    let seeds = seeds.clamp(1, MAX_SEEDS);
    let text = cohesion_toml();
    let bound = swarmflow_scenario::parse(&text, "cohesion", &[])
        .map_err(PaperError::from)?
        .swarm
        .map_or(f64::NAN, |l| l.interaction.swarm_radius_bound());
    // Every run side by side, the largest first (they set the wall time).
    let mut jobs: Vec<(usize, usize, u64)> = Vec::new();
    for &n in sizes {
        for v in 0..VIEWS.len() {
            jobs.extend((0..seeds as u64).map(|s| (n, v, s)));
        }
    }
    jobs.sort_by_key(|j| std::cmp::Reverse(j.0));
    let done: Vec<((usize, usize, u64), Metrics)> = jobs
        .par_iter()
        .map(|&(n, v, seed)| {
            let s = swarmflow_scenario::parse(&text, "cohesion", &overrides(n, VIEWS[v].0, seed))?;
            Ok(((n, v, seed), simulate(&s)?))
        })
        .collect::<Result<_, PaperError>>()?;
    let point = |n: usize, v: usize| {
        let mut runs: Vec<(u64, Metrics)> = done
            .iter()
            .filter(|((m, w, _), _)| *m == n && *w == v)
            .map(|((_, _, s), r)| (*s, r.clone()))
            .collect();
        runs.sort_by_key(|r| r.0);
        Point {
            n,
            runs: runs.into_iter().map(|r| r.1).collect(),
        }
    };
    let curves: Vec<Vec<Point>> = (0..VIEWS.len()).map(|v| sizes.iter().map(|&n| point(n, v)).collect()).collect();
    let (all, front) = (&curves[0], &curves[1]);
    let holds = all.iter().all(|p| p.within(bound) == p.runs.len());
    let largest = |c: &[Point]| {
        c.iter()
            .filter_map(|p| p.mean().map(|m| (p.n, m.0)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
    };
    let exceeds: Vec<usize> = front
        .iter()
        .filter(|p| p.mean().is_some_and(|m| m.0 > bound))
        .map(|p| p.n)
        .collect();
    let numbers = |c: &[Point]| {
        c.iter()
            .filter_map(|p| p.mean().map(|m| format!("{:.2} at N = {}", m.0, p.n)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let all_words = if holds {
        let (n, r) = largest(all).unwrap_or((0, f64::NAN));
        format!("all-to-all ends within it at every N and seed (largest mean radius {r:.2}, at N = {n})")
    } else {
        let broken: Vec<String> = all
            .iter()
            .filter(|p| p.within(bound) < p.runs.len())
            .map(|p| format!("N = {} ({} of {} within)", p.n, p.within(bound), p.runs.len()))
            .collect();
        format!("all-to-all leaves it at {}", broken.join(", "))
    };
    let front_words = match exceeds.first() {
        None => "front view stays within it on average at every N".to_string(),
        Some(n) => format!(
            "front view's mean radius exceeds it from N = {n} ({} of the {} sizes)",
            exceeds.len(),
            sizes.len()
        ),
    };
    let claim = format!(
        "Ours, beyond the paper: Gazi-Passino's bound {bound:.3} holds for any N under all-to-all interaction; the cohesion scenario at N = {} ({seeds} seed{} each, dt = min(0.002, 0.1/N), horizon max(2, 400/N) s): {all_words}; {front_words}. Front view: {}",
        sizes.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(", "),
        if seeds == 1 { "" } else { "s" },
        numbers(front),
    );
    let svg = chart(all, front, seeds, bound);
    let files = runner.chart("cohesion-vs-N", &svg)?;
    let json_curve = |c: &[Point]| -> Vec<Value> {
        c.iter()
            .map(|p| {
                let (dt, horizon) = step_and_horizon(p.n);
                let within = p.within(bound);
                json!({
                    "agents": p.n,
                    "dt": dt,
                    "duration": horizon,
                    "final_swarm_radius": p.radii().into_iter().map(finite_or_null).collect::<Vec<_>>(),
                    "mean": p.mean().map_or(Value::Null, |m| finite_or_null(m.0)),
                    "interval": p.mean().map_or(Value::Null, |m| json!([finite_or_null(m.1), finite_or_null(m.2)])),
                    "within_bound": within,
                    "within_bound_interval": wilson(within, p.runs.len()).map_or(Value::Null, |(a, b)| json!([a, b])),
                })
            })
            .collect()
    };
    Ok(Figure {
        figure: "cohesion-vs-N",
        scenario: "cohesion",
        scenarios: vec![],
        claim,
        holds,
        metrics: json!({
            "seeds": seeds,
            "bound": finite_or_null(bound),
            "sizes": sizes,
            "all": json_curve(all),
            "front": json_curve(front),
            "front_exceeds_from": exceeds.first(),
        }),
        files,
        over_seeds: None,
    })
}

/// The figure: the final radius (mean and 95% t interval over the seeds)
/// against log10 N for both views, with the bound.
fn chart(all: &[Point], front: &[Point], seeds: usize, bound: f64) -> String {
    use swarmflow_plot::{Panel, Series};
    let x = |n: usize| (n as f64).log10();
    let curve = |label: &str, c: &[Point]| {
        let mut s = Series {
            label: label.into(),
            markers: true,
            ..Default::default()
        };
        for p in c {
            if let Some((m, lo, hi)) = p.mean() {
                s.points.push((x(p.n), Some(m)));
                if lo.is_finite() && hi.is_finite() {
                    s.intervals.push((x(p.n), lo, hi));
                }
            }
        }
        s
    };
    let span = (all.first().map_or(1.0, |p| x(p.n)), all.last().map_or(3.0, |p| x(p.n)));
    let panels = [Panel {
        title: format!("final swarm radius over {seeds} seed{} (95% t)", if seeds == 1 { "" } else { "s" }),
        series: vec![
            curve(VIEWS[0].1, all),
            curve(VIEWS[1].1, front),
            Series {
                label: format!("Gazi-Passino bound {bound:.3}"),
                points: vec![(span.0, Some(bound)), (span.1, Some(bound))],
                ..Default::default()
            },
        ],
    }];
    swarmflow_plot::panels_svg(
        "Gazi-Passino cohesion against the swarm's size (ours)",
        "Fig. 8's gains, a uniform flow, random starts in a 12 x 12 box",
        "log10 N (1.3 = 20 agents, 2 = 100, 3 = 1,000)",
        &panels,
        1,
    )
}
