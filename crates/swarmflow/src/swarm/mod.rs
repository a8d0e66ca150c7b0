//! The swarm (paper section 5; MODEL.md section 5): how agents interact,
//! whom they see, and how obstacles push them away.
//!
//! Each law is a small function named after what it is:
//! [`Interaction::gazi_passino`] (paper eq. 10),
//! [`neighbors::in_front`] (the paper's Fig. 5 assumption),
//! [`line_of_sight::blocked`] (connectivity testing),
//! [`random_partner::choose`] (paper eq. 13),
//! [`Repellent::push`] (paper eq. 12), [`switching::any_near`] (Fig. 8),
//! and [`agent_velocity`]: all of eq. 12 for one agent from its own sensing.

pub mod agent;
pub mod interaction;
pub mod line_of_sight;
pub mod neighbors;
pub mod random_partner;
pub mod repellent;
pub mod switching;

pub use agent::{AgentVelocity, Sensing, agent_velocity, visible_neighbors};
pub use interaction::Interaction;
pub use repellent::Repellent;

/// Which neighbours an agent looks at (MODEL.md section 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum View {
    /// Only agents ahead along the local flow direction (the paper's choice).
    #[default]
    Front,
    /// Every agent within the sensor range.
    All,
}

/// How an agent's neighbour set is filtered (MODEL.md section 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Connectivity {
    /// Every neighbour in range (and in view).
    #[default]
    All,
    /// Drop neighbours hidden behind an obstacle (paper section 5.2).
    LineOfSight,
    /// Line of sight, then follow one neighbour drawn with probability
    /// proportional to `1 / distance` (paper eq. 13).
    Random,
}

impl View {
    /// The scenario-file name (`swarm.view`).
    pub fn name(&self) -> &'static str {
        match self {
            View::Front => "front",
            View::All => "all",
        }
    }
}

impl Connectivity {
    /// The scenario-file name (`swarm.connectivity`).
    pub fn name(&self) -> &'static str {
        match self {
            Connectivity::All => "all",
            Connectivity::LineOfSight => "line-of-sight",
            Connectivity::Random => "random",
        }
    }
}

/// The swarm's laws: everything of `[swarm]` in a scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwarmLaws {
    /// Gazi-Passino attraction and repulsion.
    pub interaction: Interaction,
    /// Sensor range; `f64::INFINITY` for unlimited.
    pub sensor_range: f64,
    /// Which neighbours are looked at.
    pub view: View,
    /// How neighbours are filtered.
    pub connectivity: Connectivity,
    /// Switching distance: the swarm term is off for every agent during a
    /// step that starts with any agent this close to any obstacle.
    pub switching: Option<f64>,
}

impl Default for SwarmLaws {
    fn default() -> Self {
        SwarmLaws {
            interaction: Interaction::default(),
            sensor_range: f64::INFINITY,
            view: View::Front,
            connectivity: Connectivity::All,
            switching: None,
        }
    }
}
