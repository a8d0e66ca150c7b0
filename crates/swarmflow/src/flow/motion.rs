//! Obstacles that move (MODEL.md section 10): a body's centre `b(t)` and
//! velocity `V(t) = b'(t)`, and the checks that keep moving bodies apart
//! over a whole run.
//!
//! Two motions are offered, both piecewise linear in time, so that every
//! question about them has a closed form:
//!
//! - [`Motion::Velocity`]: `b(t) = b(0) + V t` at every time;
//! - [`Motion::Path`]: through points `(t_i, p_i)` with strictly increasing
//!   times, at rest at the first point before `t_0` and at the last after
//!   the last time. `V` is the segment's slope on `[t_i, t_{i+1})` and 0
//!   outside the path's times.
//!
//! The flow past a moving body gets the translating-cylinder term
//! `-V a^2 / (z - b)` (see [`crate::flow::Field::frozen_at`]).

use crate::error::FlowError;
use crate::flow::{Obstacle, Sink};
use num_complex::Complex64;
use std::sync::Arc;

/// One point of a [`Motion::Path`]: where the centre is at time `t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPoint {
    /// The time.
    pub t: f64,
    /// The centre at that time.
    pub at: Complex64,
}

/// How an obstacle's centre moves.
#[derive(Debug, Clone, PartialEq)]
pub enum Motion {
    /// A constant velocity: `b(t) = b(0) + V t` (for negative times too).
    Velocity(Complex64),
    /// Piecewise linear through the points (at least two, times strictly
    /// increasing); at rest at the ends.
    Path(Arc<[PathPoint]>),
}

impl Motion {
    /// A path through `(t, x, y)` points.
    pub fn path(points: &[(f64, f64, f64)]) -> Motion {
        Motion::Path(
            points
                .iter()
                .map(|&(t, x, y)| PathPoint {
                    t,
                    at: Complex64::new(x, y),
                })
                .collect(),
        )
    }

    /// Whether the motion is usable: finite numbers, and for a path at
    /// least two points with strictly increasing times. The message says
    /// what is wrong.
    pub fn check(&self) -> Result<(), String> {
        match self {
            Motion::Velocity(v) => {
                if !(v.re.is_finite() && v.im.is_finite()) {
                    return Err(format!("velocity must be finite, got [{}, {}]", v.re, v.im));
                }
            }
            Motion::Path(p) => {
                if p.len() < 2 {
                    return Err(format!("a path needs at least two points [t, x, y], got {}", p.len()));
                }
                for (i, q) in p.iter().enumerate() {
                    if !(q.t.is_finite() && q.at.re.is_finite() && q.at.im.is_finite()) {
                        return Err(format!("point {i} must be finite, got [{}, {}, {}]", q.t, q.at.re, q.at.im));
                    }
                    if i > 0 && !(q.t > p[i - 1].t) {
                        return Err(format!(
                            "times must be strictly increasing: point {i} has t = {} after t = {}",
                            q.t,
                            p[i - 1].t
                        ));
                    }
                    // Slopes must be finite too (times too close for the distance).
                    if i > 0 {
                        let v = (q.at - p[i - 1].at) / (q.t - p[i - 1].t);
                        if !(v.re.is_finite() && v.im.is_finite()) {
                            return Err(format!("the segment from point {} to point {i} moves at an infinite speed", i - 1));
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// The centre at time `t`, for a body whose centre at `t = 0` is
    /// `center` (a path ignores it: its points say where the body is).
    #[inline]
    pub fn position(&self, center: Complex64, t: f64) -> Complex64 {
        match self {
            Motion::Velocity(v) => center + v * t,
            Motion::Path(p) => {
                // An empty path (refused by `check`) leaves the body where it is.
                let (Some(&first), Some(&last)) = (p.first(), p.last()) else {
                    return center;
                };
                if t <= first.t {
                    return first.at;
                }
                if t >= last.t {
                    return last.at;
                }
                let i = segment(p, t);
                let (a, b) = (p[i], p[i + 1]);
                let s = (t - a.t) / (b.t - a.t);
                a.at + (b.at - a.at) * s
            }
        }
    }

    /// The velocity `b'(t)`: the segment's slope on `[t_i, t_{i+1})`, 0
    /// before the first and from the last time of a path.
    #[inline]
    pub fn velocity(&self, t: f64) -> Complex64 {
        match self {
            Motion::Velocity(v) => *v,
            Motion::Path(p) => {
                let (Some(first), Some(last)) = (p.first(), p.last()) else {
                    return Complex64::new(0.0, 0.0);
                };
                if t < first.t || t >= last.t {
                    return Complex64::new(0.0, 0.0);
                }
                let i = segment(p, t);
                (p[i + 1].at - p[i].at) / (p[i + 1].t - p[i].t)
            }
        }
    }

    /// The largest speed of the motion at any time.
    pub fn max_speed(&self) -> f64 {
        match self {
            Motion::Velocity(v) => v.norm(),
            Motion::Path(p) => p
                .windows(2)
                .map(|w| (w[1].at - w[0].at).norm() / (w[1].t - w[0].t))
                .fold(0.0, f64::max),
        }
    }

    /// The times strictly inside `(t0, t1)` where the velocity changes.
    fn breaks(&self, t0: f64, t1: f64, out: &mut Vec<f64>) {
        if let Motion::Path(p) = self {
            out.extend(p.iter().map(|q| q.t).filter(|&t| t > t0 && t < t1));
        }
    }
}

/// The index `i` of the segment `[t_i, t_{i+1})` holding `t`, for
/// `t_0 <= t < t_last`.
#[inline]
fn segment(p: &[PathPoint], t: f64) -> usize {
    // The first point with time > t, less one.
    let k = p.partition_point(|q| q.t <= t);
    k.clamp(1, p.len() - 1) - 1
}

/// The closest approach over `[t0, t1]` between obstacles `j` and `k` (at
/// least one moving): the time and the distance of their centres. Both
/// centres are linear between the motions' break points, so each piece has
/// its minimum in closed form.
pub fn closest_approach(j: &Obstacle, k: &Obstacle, t0: f64, t1: f64) -> (f64, f64) {
    closest(&[j, k], None, t0, t1)
}

/// The closest approach of a moving obstacle to a fixed point over
/// `[t0, t1]`: the time and the distance.
pub fn closest_to_point(o: &Obstacle, p: Complex64, t0: f64, t1: f64) -> (f64, f64) {
    closest(&[o], Some(p), t0, t1)
}

fn closest(bodies: &[&Obstacle], point: Option<Complex64>, t0: f64, t1: f64) -> (f64, f64) {
    let mut times = vec![t0, t1];
    for o in bodies {
        if let Some(m) = &o.motion {
            m.breaks(t0, t1, &mut times);
        }
    }
    times.sort_by(f64::total_cmp);
    times.dedup();
    let rel = |t: f64| {
        let a = bodies[0].center_at(t);
        match point {
            Some(p) => a - p,
            None => a - bodies[1].center_at(t),
        }
    };
    // Each piece `p + s (q - p)`, `s` in [0, 1]: its point nearest 0.
    let mut best = (t0, rel(t0).norm());
    for w in times.windows(2) {
        let (ta, tb) = (w[0], w[1]);
        let (p, q) = (rel(ta), rel(tb));
        let d = q - p;
        let len2 = d.norm_sqr();
        let s = if len2 > 0.0 {
            ((-p * d.conj()).re / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let dist = (p + d * s).norm();
        if dist < best.1 {
            best = (ta + s * (tb - ta), dist);
        }
    }
    best
}

/// For the exact method: whether its series can resolve the bodies at
/// every pair's closest approach over `[t0, t1]` (one of the pair moving),
/// the whole scene placed at that time, from the geometry alone
/// ([`crate::flow::exact_feasible`]). The error names the pair and the time.
pub fn check_exact_motions(obstacles: &[Obstacle], sinks: &[Sink], t0: f64, t1: f64) -> Result<(), (f64, FlowError)> {
    if !obstacles.iter().any(|o| o.moves()) {
        return Ok(());
    }
    let mut times = Vec::new();
    for k in 0..obstacles.len() {
        for j in 0..k {
            if obstacles[j].moves() || obstacles[k].moves() {
                times.push(closest_approach(&obstacles[j], &obstacles[k], t0, t1).0);
            }
        }
    }
    times.sort_by(f64::total_cmp);
    times.dedup();
    for t in times {
        let placed: Vec<Obstacle> = obstacles.iter().map(|o| o.at(t)).collect();
        crate::flow::exact_feasible(&placed, sinks).map_err(|e| (t, e))?;
    }
    Ok(())
}

/// Checks that over `[t0, t1]` no two circles (radius `a`) overlap or
/// touch and no sink is inside or on a circle, for every pair in which an
/// obstacle moves (fixed pairs are the business of [`crate::flow::Field::build`]).
/// The first pair in file order is reported, with the time of its closest
/// approach.
pub fn check_motions(obstacles: &[Obstacle], sinks: &[Sink], t0: f64, t1: f64) -> Result<(), FlowError> {
    for (k, o) in obstacles.iter().enumerate() {
        if let Some(m) = &o.motion {
            m.check().map_err(|message| FlowError::InvalidParameter {
                what: format!("obstacle {k} motion"),
                message,
            })?;
        }
    }
    if !obstacles.iter().any(|o| o.motion.is_some()) {
        return Ok(());
    }
    for k in 0..obstacles.len() {
        for j in 0..k {
            let (a, b) = (&obstacles[j], &obstacles[k]);
            if a.motion.is_none() && b.motion.is_none() {
                continue;
            }
            let (time, distance) = closest_approach(a, b, t0, t1);
            if distance <= a.radius + b.radius {
                return Err(FlowError::OverlapInMotion {
                    first: j,
                    second: k,
                    time,
                    distance,
                    radii: a.radius + b.radius,
                });
            }
        }
    }
    for (k, o) in obstacles.iter().enumerate().filter(|(_, o)| o.moves()) {
        for (i, s) in sinks.iter().enumerate() {
            let (time, distance) = closest_to_point(o, s.at, t0, t1);
            if distance <= o.radius {
                return Err(FlowError::SinkInMotion {
                    sink: i,
                    obstacle: k,
                    time,
                    distance,
                    radius: o.radius,
                });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(x: f64, y: f64) -> Complex64 {
        Complex64::new(x, y)
    }

    #[test]
    fn a_path_rests_at_its_ends_and_is_linear_between() {
        let m = Motion::path(&[(1.0, 0.0, 0.0), (3.0, 4.0, 2.0), (4.0, 4.0, 0.0)]);
        assert!(m.check().is_ok());
        assert_eq!(m.position(c(9.0, 9.0), -5.0), c(0.0, 0.0));
        assert_eq!(m.position(c(9.0, 9.0), 2.0), c(2.0, 1.0));
        assert_eq!(m.position(c(9.0, 9.0), 3.5), c(4.0, 1.0));
        assert_eq!(m.position(c(9.0, 9.0), 10.0), c(4.0, 0.0));
        assert_eq!(m.velocity(0.5), c(0.0, 0.0));
        assert_eq!(m.velocity(1.0), c(2.0, 1.0));
        assert_eq!(m.velocity(3.0), c(0.0, -2.0));
        assert_eq!(m.velocity(4.0), c(0.0, 0.0));
        // The velocity is the derivative of the position.
        for t in [1.3, 2.7, 3.2, 3.9] {
            let h = 1e-6;
            let fd = (m.position(c(0.0, 0.0), t + h) - m.position(c(0.0, 0.0), t - h)) / (2.0 * h);
            assert!((fd - m.velocity(t)).norm() < 1e-8, "t {t}");
        }
    }

    #[test]
    fn bad_motions_are_named() {
        assert!(Motion::path(&[(0.0, 0.0, 0.0)]).check().unwrap_err().contains("two points"));
        assert!(
            Motion::path(&[(1.0, 0.0, 0.0), (1.0, 1.0, 0.0)])
                .check()
                .unwrap_err()
                .contains("increasing")
        );
        assert!(
            Motion::path(&[(0.0, f64::NAN, 0.0), (1.0, 1.0, 0.0)])
                .check()
                .unwrap_err()
                .contains("finite")
        );
        assert!(Motion::Velocity(c(f64::INFINITY, 0.0)).check().is_err());
        // An empty path, refused, and no panic on the way.
        let empty = Motion::Path(Vec::new().into());
        assert!(empty.check().is_err());
        assert_eq!(empty.position(c(1.0, 2.0), 3.0), c(1.0, 2.0));
        assert_eq!(empty.velocity(3.0), c(0.0, 0.0));
        let spec = crate::flow::FieldSpec {
            free: crate::flow::FreeStream {
                uniform: Some(crate::flow::Uniform { speed: 1.0, angle: 0.0 }),
                sinks: vec![],
            },
            obstacles: vec![Obstacle::new(c(0.0, 0.0), 1.0).with_motion(empty)],
            method: crate::flow::Method::Exact,
            escape: None,
        };
        assert!(crate::flow::Field::build(spec).is_err());
        assert!(
            Motion::path(&[(0.0, 0.0, 0.0), (5e-324, 1e300, 0.0)])
                .check()
                .unwrap_err()
                .contains("infinite speed")
        );
    }

    /// Two bodies on crossing straight lines: the closest approach against
    /// a fine sampling of the distance.
    #[test]
    fn closest_approach_matches_sampling() {
        let mut a = Obstacle::new(c(-5.0, 0.0), 1.0);
        a.motion = Some(Motion::Velocity(c(2.0, 0.0)));
        let mut b = Obstacle::new(c(0.0, -6.0), 1.0);
        b.motion = Some(Motion::path(&[(0.0, 0.0, -6.0), (2.0, 0.0, -1.0), (4.0, 3.0, 2.0)]));
        let (t, d) = closest_approach(&a, &b, 0.0, 5.0);
        let mut best = (0.0, f64::INFINITY);
        for i in 0..=500_000 {
            let s = 5.0 * i as f64 / 500_000.0;
            let dd = (a.center_at(s) - b.center_at(s)).norm();
            if dd < best.1 {
                best = (s, dd);
            }
        }
        assert!((d - best.1).abs() < 1e-8, "{d} against {}", best.1);
        assert!((t - best.0).abs() < 1e-4, "{t} against {}", best.0);
        assert!(check_motions(&[a.clone(), b.clone()], &[], 0.0, 5.0).is_err() == (d <= 2.0));
        // A sink on the path of a body.
        let sink = Sink {
            at: c(3.0, 0.0),
            strength: 1.0,
            capture: 0.0,
        };
        match check_motions(&[a.clone()], &[sink], 0.0, 5.0) {
            Err(FlowError::SinkInMotion { time, .. }) => assert!((time - 4.0).abs() < 1e-12),
            other => panic!("{other:?}"),
        }
        // But not before the body gets there.
        assert!(check_motions(&[a], &[sink], 0.0, 3.0).is_ok());
    }
}
