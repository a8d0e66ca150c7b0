//! # swarmflow
//!
//! Coordinated motion control of robot swarms in potential flows, after
//! Ye, Wang and Tanaka, "Coordinated motion control of swarms with dynamic
//! connectivity in potential flows".
#![warn(missing_docs)]

pub mod error;
pub mod flow;
pub mod geometry;
pub mod sim;
pub mod swarm;

pub use error::{FlowError, SimError};
pub use num_complex::Complex64;
