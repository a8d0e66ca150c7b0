//! The simulation: state, integrators, the step loop, events and metrics;
//! the neighbour grid and the velocity pass (`pass`, private: four `f64`
//! lanes over each agent's candidates) that the step loop runs on every core.

pub mod config;
pub mod grid;
pub mod metrics;
mod pass;
pub mod rng;
pub mod simulation;
pub mod world;

pub use config::{Contact, Goal, Integrator, OnArrival, SimConfig, step_count};
pub use metrics::Metrics;
pub use rng::CounterRng;
pub use simulation::{Both, Frame, NoObserver, Observer, Outcome, PassFlags, Simulation, StateSummary, StepEvents, StopReason};
pub use world::World;
