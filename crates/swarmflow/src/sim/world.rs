//! The world a swarm moves in: the flow, the obstacles and their
//! repellents, the sinks that capture, the swarm's laws and the goal.
//!
//! A [`World`] owns everything it holds; the flow is shared through an
//! [`Arc`], so that several simulations (a sweep, a Python object, a
//! viewer) run in one built field without copying it, and a simulation can
//! live as long as whoever owns it.

use super::config::Goal;
use crate::error::SimError;
use crate::flow::{Field, FlowField, Obstacle, Sink};
use crate::swarm::{Repellent, SwarmLaws};
use std::sync::Arc;

/// Everything that acts on the agents.
pub struct World<F: FlowField + ?Sized = Field> {
    /// The flow, shared.
    pub flow: Arc<F>,
    /// The obstacles (for line of sight, repellents, switching, collisions).
    pub obstacles: Vec<Obstacle>,
    /// One repellent slot per obstacle.
    pub repellents: Vec<Option<Repellent>>,
    /// The sinks (for capture).
    pub sinks: Vec<Sink>,
    /// The swarm's laws; `None`: pure streamlines.
    pub swarm: Option<SwarmLaws>,
    /// A goal line.
    pub goal: Option<Goal>,
}

impl<F: FlowField + ?Sized> Clone for World<F> {
    fn clone(&self) -> Self {
        World {
            flow: Arc::clone(&self.flow),
            obstacles: self.obstacles.clone(),
            repellents: self.repellents.clone(),
            sinks: self.sinks.clone(),
            swarm: self.swarm,
            goal: self.goal,
        }
    }
}

impl<F: FlowField + ?Sized> World<F> {
    /// A world of `flow` alone: no obstacles, sinks, swarm or goal.
    pub fn of_flow(flow: Arc<F>) -> Self {
        World {
            flow,
            obstacles: Vec::new(),
            repellents: Vec::new(),
            sinks: Vec::new(),
            swarm: None,
            goal: None,
        }
    }

    /// The same world with the swarm's laws `laws`.
    pub fn with_swarm(mut self, laws: Option<SwarmLaws>) -> Self {
        self.swarm = laws;
        self
    }

    /// The same world with one repellent slot per obstacle.
    pub fn with_repellents(mut self, repellents: Vec<Option<Repellent>>) -> Self {
        self.repellents = repellents;
        self
    }

    /// The same world with a goal line.
    pub fn with_goal(mut self, goal: Option<Goal>) -> Self {
        self.goal = goal;
        self
    }

    /// Whether the parts fit together (one repellent slot per obstacle).
    pub fn validate(&self) -> Result<(), SimError> {
        if self.repellents.len() != self.obstacles.len() {
            return Err(SimError::InvalidConfig(format!(
                "one repellent slot per obstacle is needed ({} obstacles, {} slots)",
                self.obstacles.len(),
                self.repellents.len()
            )));
        }
        Ok(())
    }
}

impl World<Field> {
    /// The world of a built field: its obstacles (no repellents) and its
    /// sinks, the field shared.
    pub fn of_field(field: Arc<Field>) -> Self {
        let obstacles = field.obstacles().to_vec();
        let sinks = field.free_stream().sinks.clone();
        World {
            repellents: vec![None; obstacles.len()],
            obstacles,
            sinks,
            flow: field,
            swarm: None,
            goal: None,
        }
    }
}
