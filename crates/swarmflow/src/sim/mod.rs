//! The simulation: state, integrators, the step loop, events and metrics.

pub mod config;
pub mod grid;
pub mod metrics;
mod pass;
pub mod rng;
pub mod simulation;

pub use config::{Goal, Integrator, SimConfig, step_count};
pub use metrics::Metrics;
pub use rng::CounterRng;
pub use simulation::{Frame, NoObserver, Observer, Outcome, Simulation, StopReason, World};
