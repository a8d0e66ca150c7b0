//! The simulation: state, integrators, the step loop, events and metrics.

pub mod config;
pub mod rng;

pub use config::{Goal, Integrator, SimConfig, step_count};
pub use rng::CounterRng;
