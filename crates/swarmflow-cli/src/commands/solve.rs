//! A long exact solve says how far it has got: `check` and `run` build
//! the field through [`field_showing_progress`], which prints a line on
//! standard error once the solve has taken a few seconds, and then every
//! few seconds, until it ends.

use crate::failure::tell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use swarmflow::flow::{Field, SolveProgress, SolveSnapshot};
use swarmflow_scenario::{Scenario, ScenarioError};

/// Seconds before the first line (a solve that ends sooner says nothing).
const FIRST: f64 = 3.0;
/// Seconds between lines.
const EVERY: f64 = 5.0;

/// The scenario's field; with `show`, a line on standard error every few
/// seconds while its exact solve runs (the same field either way).
pub fn field_showing_progress(s: &Scenario, show: bool) -> Result<Field, ScenarioError> {
    if !show {
        return s.field();
    }
    let progress = SolveProgress::new();
    let done = AtomicBool::new(false);
    std::thread::scope(|scope| {
        scope.spawn(|| {
            let start = Instant::now();
            let mut next = FIRST;
            let mut before: Option<SolveSnapshot> = None;
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(50));
                let elapsed = start.elapsed().as_secs_f64();
                if elapsed >= next && !done.load(Ordering::Relaxed) {
                    if let Some(p) = progress.snapshot() {
                        tell!("{}", line(&p, before.as_ref(), elapsed));
                        before = Some(p);
                    }
                    next += EVERY;
                }
            }
        });
        let field = s.field_with(Some(&progress));
        done.store(true, Ordering::Relaxed);
        field
    })
}

/// One progress line; from the line `before` it (the same round), how
/// many more sweeps the change's rate of decrease needs to get below
/// 1e-16.
fn line(p: &SolveSnapshot, before: Option<&SolveSnapshot>, elapsed: f64) -> String {
    let left = before
        .filter(|b| b.round == p.round && !p.tree && b.iterations < p.iterations)
        .and_then(|b| {
            let rate = (p.change / b.change).powf(1.0 / (p.iterations - b.iterations) as f64);
            (rate > 0.0 && rate < 1.0 && p.change > 1e-16).then(|| ((1e-16 / p.change).ln() / rate.ln()).ceil())
        })
        .filter(|n| n.is_finite());
    let what = if p.tree {
        format!("{} GMRES products through the multipole tree", p.iterations)
    } else if p.change.is_finite() {
        format!(
            "{} Gauss-Seidel sweeps, last change {:.1e} (done below 1e-16{})",
            p.iterations,
            p.change,
            left.map_or(String::new(), |n| format!(", about {n} more at this rate"))
        )
    } else {
        format!("{} Gauss-Seidel sweeps", p.iterations)
    };
    format!(
        "exact flow: solving for {} bodies, {} Laurent terms (round {}, the terms double each round): {what}; {elapsed:.0} s so far",
        p.bodies, p.terms, p.round
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_says_where_the_solve_is() {
        let p = SolveSnapshot {
            bodies: 100,
            terms: 37_100,
            round: 2,
            iterations: 412,
            tree: false,
            change: 3.1e-9,
        };
        let l = line(&p, None, 12.4);
        assert!(
            l.contains("100 bodies") && l.contains("37100 Laurent terms") && l.contains("412 Gauss-Seidel sweeps"),
            "{l}"
        );
        assert!(l.contains("3.1e-9") && l.ends_with("12 s so far"), "{l}");
        let l = line(
            &SolveSnapshot {
                tree: true,
                change: f64::NAN,
                ..p
            },
            None,
            3.0,
        );
        assert!(l.contains("412 GMRES products"), "{l}");
        // From 3.1e-9 to 3.1e-10 in 10 sweeps: 1e-16 is 65 more away.
        let later = SolveSnapshot {
            iterations: 422,
            change: 3.1e-10,
            ..p
        };
        let l = line(&later, Some(&p), 20.0);
        assert!(l.contains("about 65 more at this rate"), "{l}");
    }
}
