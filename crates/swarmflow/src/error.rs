//! Errors of the core, as data: every variant carries the numbers.

use thiserror::Error;

/// Why a flow field could not be built.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum FlowError {
    /// The exact solve was given up: the flag it was given was set (an
    /// interrupt, [`crate::flow::FlowField::frozen_at_until`]).
    #[error("the exact solve was given up (interrupted)")]
    Interrupted,
    /// A parameter out of its range.
    #[error("{what}: {message}")]
    InvalidParameter {
        /// What the parameter belongs to.
        what: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// Two obstacles' flow cylinders overlap or touch.
    #[error(
        "obstacles {first} and {second} overlap: their centres are {distance} apart, less than or equal to the sum of their radii {radii}"
    )]
    Overlap {
        /// Index of the first obstacle.
        first: usize,
        /// Index of the second obstacle.
        second: usize,
        /// Distance between the centres.
        distance: f64,
        /// Sum of the radii.
        radii: f64,
    },
    /// A sink lies inside (or on) an obstacle's flow cylinder.
    #[error("sink {sink} is inside obstacle {obstacle}: {distance} from its centre, radius {radius}")]
    SinkInsideObstacle {
        /// Index of the sink.
        sink: usize,
        /// Index of the obstacle.
        obstacle: usize,
        /// Distance of the sink from the centre.
        distance: f64,
        /// Radius of the obstacle.
        radius: f64,
    },
    /// Two obstacles' circles meet during the run, one of them moving.
    #[error(
        "obstacles {first} and {second} meet at t = {time}: their centres come {distance} apart, less than or equal to the sum of their radii {radii}"
    )]
    OverlapInMotion {
        /// Index of the first obstacle.
        first: usize,
        /// Index of the second obstacle.
        second: usize,
        /// The time of their closest approach.
        time: f64,
        /// The distance of the centres then.
        distance: f64,
        /// Sum of the radii.
        radii: f64,
    },
    /// A moving obstacle's circle reaches a sink during the run.
    #[error("moving obstacle {obstacle} reaches sink {sink} at t = {time}: {distance} from its centre, radius {radius}")]
    SinkInMotion {
        /// Index of the sink.
        sink: usize,
        /// Index of the obstacle.
        obstacle: usize,
        /// The time of the closest approach.
        time: f64,
        /// The distance then.
        distance: f64,
        /// Radius of the obstacle.
        radius: f64,
    },
    /// The exact method's iteration did not settle, or met a number that
    /// is not finite.
    #[error(
        "the exact flow's iteration did not converge after {sweeps} {solver}; obstacles may be nearly touching: use method = \"thresholded\" or \"superposed\", or move them apart"
    )]
    ExactDiverged {
        /// Sweeps (Gauss-Seidel) or products with the system (GMRES) done.
        sweeps: usize,
        /// What `sweeps` counts: `"Gauss-Seidel sweeps"` or `"GMRES products"`.
        solver: &'static str,
    },
    /// The exact method would need more Laurent terms than it allows: two
    /// obstacles are so close that their series decay too slowly (known
    /// from the geometry, before any solve).
    #[error(
        "the exact flow would need about {needed:.0} Laurent terms per obstacle, more than the {terms} it allows: obstacles {first} and {second} are only {gap} apart; move them apart or use method = \"thresholded\""
    )]
    ExactTooClose {
        /// Terms the closest obstacle's series would need (infinite when
        /// the gap is below what f64 resolves).
        needed: f64,
        /// Terms allowed.
        terms: usize,
        /// Closest pair, first.
        first: usize,
        /// Closest pair, second.
        second: usize,
        /// Their gap.
        gap: f64,
    },
    /// The exact method cannot reach its tolerance because of one term's
    /// size against the speed scale (f64 round-off alone is above the
    /// target), not because of the geometry.
    #[error(
        "the exact flow cannot reach its boundary target (1e-11 of the speed scale {speed_scale:e}): {cause}, so f64 round-off alone is above the target; {advice}"
    )]
    ExactRoundOff {
        /// What is too large or too small.
        cause: String,
        /// What to do.
        advice: String,
        /// Which input: the obstacle whose circulation or motion, or the
        /// sink, or neither (the free stream's speed).
        culprit: ExactCulprit,
        /// The speed scale the target is relative to.
        speed_scale: f64,
    },
    /// The exact method could not reach its tolerance.
    #[error(
        "the exact flow cannot reach its boundary target, 1e-11 of the speed scale (a margin below the contract's 1e-10 for what the samples miss), within {terms} Laurent terms per obstacle (best residual {residual:.2e}): obstacles {first} and {second} are only {gap} apart; move them apart or use method = \"thresholded\""
    )]
    ExactNotConverged {
        /// Best relative normal velocity reached.
        residual: f64,
        /// Terms used.
        terms: usize,
        /// Closest pair, first.
        first: usize,
        /// Closest pair, second.
        second: usize,
        /// Their gap.
        gap: f64,
    },
}

/// The input that keeps the exact flow from its target ([`FlowError::ExactRoundOff`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExactCulprit {
    /// Obstacle `k`'s circulation (with its escape amplitude).
    Circulation(usize),
    /// Obstacle `k`'s speed.
    Motion(usize),
    /// Obstacle `k` so far from the origin, for its size, that f64
    /// positions there are coarser than the target, or so far (past
    /// 1e70) that powers of its distances leave f64's range.
    Position(usize),
    /// Obstacle `k`'s radius so small or so large, at the speed scale,
    /// that products of its lengths and speeds leave f64's range.
    Size(usize),
    /// Sink `i`'s strength.
    Sink(usize),
    /// The free stream's speed scale itself.
    SpeedScale,
}

/// Why a simulation stopped with an error.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum SimError {
    /// The configuration is unusable.
    #[error("invalid simulation: {0}")]
    InvalidConfig(String),
    /// The run is over: every step was taken, or it was ended.
    #[error("the run is over at step {step}: a finished simulation takes no more steps")]
    Finished {
        /// The step it ended at.
        step: u64,
    },
    /// The flow could not be built at a time of the run (moving obstacles:
    /// their geometry at that time).
    #[error("the flow at t = {time}: {source}")]
    Flow {
        /// The time.
        time: f64,
        /// Why.
        source: FlowError,
    },
    /// A velocity or position became NaN or infinite.
    #[error("agent {agent} got a non-finite velocity at step {step} (t = {time}{}) at ({}, {}): {cause}", rk_stage(*stage), short(*x), short(*y))]
    NonFinite {
        /// The first agent (lowest index) affected.
        agent: usize,
        /// The step.
        step: u64,
        /// Its time.
        time: f64,
        /// Where the agent was.
        x: f64,
        /// Where the agent was.
        y: f64,
        /// The RK4 stage (2-4) whose velocity it was; 0 for the velocity
        /// of the step itself (Euler's, or RK4's first stage and its sum).
        stage: usize,
        /// The likely cause.
        cause: String,
    },
}

fn rk_stage(stage: usize) -> String {
    if stage == 0 { String::new() } else { format!(", RK stage {stage}") }
}

/// A number as Rust writes it, or in scientific notation when that would
/// take hundreds of digits.
fn short(v: f64) -> String {
    if v.is_finite() && v != 0.0 && !(1e-6..1e15).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}
