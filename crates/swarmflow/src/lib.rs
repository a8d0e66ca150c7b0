//! # swarmflow
//!
//! Coordinated motion control of robot swarms in potential flows, after
//! Ye, Wang and Tanaka, "Coordinated motion control of swarms with dynamic
//! connectivity in potential flows". This crate is the core: no I/O, light
//! dependencies (complex numbers, rayon, a counter-based random stream).
//!
//! ## A guided tour
//!
//! - [`flow`]: the navigation field. [`flow::FreeStream`] (uniform flow and
//!   sinks), [`flow::Obstacle`], the circle theorem ([`flow::circle_theorem`],
//!   paper eq. 5), the three multi-obstacle [`flow::Method`]s and the
//!   [`flow::Escape`] vortex, built once into a [`flow::Field`] that is
//!   evaluated without allocating. [`flow::stagnation`] finds the zeros of
//!   `w'` (paper eqs. 8-9).
//! - [`swarm`]: the laws acting on agents: Gazi-Passino
//!   [`swarm::Interaction`] (eq. 10), the view and sensor range
//!   ([`swarm::neighbors`]), [`swarm::line_of_sight`], [`swarm::random_partner`]
//!   (eq. 13), [`swarm::Repellent`] (eq. 12), [`swarm::switching`].
//!   [`swarm::agent_velocity`] is all of eq. 12 for one agent from its own
//!   sensing, for code that runs on one robot.
//! - [`sim`]: a [`sim::World`] (the flow, shared through an `Arc`;
//!   obstacles, laws) and a [`sim::SimConfig`] go into a
//!   [`sim::Simulation`], which steps the agents (Euler or RK4, in
//!   parallel, bit-identical for any thread count): one step at a time
//!   ([`sim::Simulation::step`], with the state read and set between steps
//!   and an extra velocity per agent as control input), or to the end with
//!   [`sim::Observer`]s watching ([`sim::Simulation::run`]); it reports
//!   [`sim::Metrics`] at the end or at any point.
//!
//! ```
//! use swarmflow::flow::{Field, FieldSpec, FreeStream, Method, Obstacle, Uniform};
//! use swarmflow::sim::{Integrator, NoObserver, SimConfig, Simulation, World};
//! use swarmflow::Complex64;
//! use std::sync::Arc;
//!
//! // Paper Fig. 1: one cylinder of radius 2 in a uniform flow.
//! let field = Field::build(FieldSpec {
//!     free: FreeStream { uniform: Some(Uniform { speed: 1.0, angle: 0.0 }), sinks: vec![] },
//!     obstacles: vec![Obstacle::new(Complex64::new(0.0, 0.0), 2.0)],
//!     method: Method::Exact,
//!     escape: None,
//! })
//! .unwrap();
//! // The stagnation points A and C of the paper.
//! let region = swarmflow::geometry::Region::new(Complex64::new(-5.0, -5.0), Complex64::new(5.0, 5.0));
//! let sp = swarmflow::flow::stagnation::find(&field, 0.0, region);
//! assert_eq!(sp.len(), 2);
//!
//! // A robot that follows the streamlines past it.
//! let world = World::of_field(Arc::new(field));
//! let config = SimConfig {
//!     dt: 0.01, steps: 800, integrator: Integrator::Rk4, seed: 0, record_every: 1,
//!     stuck_speed: 1e-3, stuck_window: 100, agent_radius: 0.0, contact: swarmflow::sim::Contact::Stop,
//!     on_arrival: swarmflow::sim::OnArrival::Stay,
//! };
//! let out = Simulation::new(world, config, &[Complex64::new(-5.0, 0.5)]).unwrap().run(&mut NoObserver).unwrap();
//! assert!(out.metrics.agents_collided.is_empty());
//! assert!(out.x[0] > 2.0);
//!
//! // The same robot stepped by hand, pushed upwards by a controller.
//! let mut sim = Simulation::new(World::of_field(Arc::new(field2())), config, &[Complex64::new(-5.0, 0.5)]).unwrap();
//! sim.set_extra_velocity(Some((&[0.0], &[0.5]))).unwrap();
//! while !sim.is_finished() {
//!     let events = sim.step().unwrap();
//!     assert!(events.inside.is_empty());
//! }
//! assert!(sim.positions().1[0] > 0.5);
//! # fn field2() -> Field {
//! #     Field::build(FieldSpec {
//! #         free: FreeStream { uniform: Some(Uniform { speed: 1.0, angle: 0.0 }), sinks: vec![] },
//! #         obstacles: vec![Obstacle::new(Complex64::new(0.0, 0.0), 2.0)],
//! #         method: Method::Exact,
//! #         escape: None,
//! #     }).unwrap()
//! # }
//! ```

pub mod error;
pub mod flow;
pub mod geometry;
pub mod sim;
pub mod swarm;
#[cfg(test)]
mod testing;

pub use error::{ExactCulprit, FlowError, SimError};
pub use num_complex::Complex64;

/// The architecture guide, docs/architecture.md: its examples (a new
/// robot model, swarm law, flow element and pass backend) run as this
/// crate's doctests.
#[cfg(doctest)]
#[doc = include_str!("../../../docs/architecture.md")]
pub struct ArchitectureGuide;
