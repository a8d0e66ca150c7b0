//! The obstacles as a step sees them: indexed as far as anything acting
//! on an agent reaches, and, where bodies move (MODEL.md section 10),
//! placed at each time the step evaluates (a state, the integrator's
//! stages, the next state for contacts) with the flow frozen there.

use super::cancel::GivenUp;
use super::config::SimConfig;
use super::world::World;
use crate::error::{FlowError, SimError};
use crate::flow::{FlowField, Obstacle};
use crate::geometry::DiskIndex;
use crate::swarm::Connectivity;
use num_complex::Complex64;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// How many times' placed obstacles are kept: a state, RK4's two stage
/// times and the next state.
const PLACED_KEPT: usize = 4;

/// The obstacles where they are at one time, their index, and the flow
/// frozen at that time.
struct Placed {
    t: u64,
    obstacles: Vec<Obstacle>,
    index: DiskIndex,
    bodies: DiskIndex,
    flow: Option<Arc<dyn FlowField>>,
}

/// The obstacles, their index and the frozen flow at one time.
pub(crate) struct At<'a> {
    /// The obstacles where they are.
    pub obstacles: &'a [Obstacle],
    /// Their index.
    pub index: &'a DiskIndex,
    /// Their bodies' index (each disk the body alone: the contacts').
    pub bodies: &'a DiskIndex,
    /// The flow frozen at that time, where the world's flow gave one.
    pub flow: Option<&'a dyn FlowField>,
}

/// What a simulation derives from its world for its steps.
pub(crate) struct Scene {
    /// The obstacles' index (each disk as far as anything acting on an
    /// agent reaches), where they are at `t = 0`.
    index: DiskIndex,
    /// The bodies' own disks, for the contacts after a move.
    bodies: DiskIndex,
    /// `min_k (index radius_k - body_k)`: below it the culled clearance is exact.
    pub clearance_exact_below: f64,
    /// The index radius of each obstacle (about its centre at any time).
    reach: Vec<f64>,
    /// Whether any obstacle moves: then each time evaluated has its own
    /// placed obstacles, index and frozen flow.
    pub moving: bool,
    /// The neighbour grid's search radius.
    pub cell: f64,
    /// The last few times' placed obstacles.
    placed: Vec<Placed>,
}

/// Where the obstacles are at a time: the world's own, or a placed slot.
pub(crate) type Slot = Option<usize>;

impl Scene {
    /// The scene of `world`; `extra_reach` widens the grid's search
    /// (sensing noise: a neighbour may be seen nearer than it is).
    pub fn of<F: FlowField + ?Sized>(world: &World<F>, config: &SimConfig, extra_reach: f64) -> Scene {
        let range = world.swarm.map_or(f64::INFINITY, |s| s.sensor_range);
        let los = world.swarm.is_some_and(|s| !matches!(s.connectivity, Connectivity::All));
        let switch = world.swarm.and_then(|s| s.switching).unwrap_or(0.0);
        let radii: Vec<(Complex64, f64)> = world
            .obstacles
            .iter()
            .zip(&world.repellents)
            .map(|(o, r)| {
                let mut reach = o.radius * 1.5;
                if let Some(r) = r {
                    reach = reach.max(r.reach * o.radius);
                }
                if los {
                    reach = reach.max(o.radius + range);
                }
                reach = reach.max(o.radius + switch);
                (o.center, reach)
            })
            .collect();
        let clearance_exact_below = world
            .obstacles
            .iter()
            .zip(&radii)
            .map(|(o, (_, r))| r - o.body)
            .fold(f64::INFINITY, f64::min);
        // The grid's search radius: the sensor range (or the collision
        // distance if larger); without a swarm, one chosen from the density.
        let cell = match world.swarm {
            Some(s) => (s.sensor_range + extra_reach).max(2.0 * config.agent_radius),
            None if config.agent_radius > 0.0 => 2.0 * config.agent_radius,
            None => f64::NAN,
        };
        Scene {
            index: DiskIndex::new(&radii),
            bodies: bodies_index(&world.obstacles),
            clearance_exact_below,
            reach: radii.iter().map(|r| r.1).collect(),
            moving: world.obstacles.iter().any(|o| o.moves()),
            cell,
            placed: Vec::new(),
        }
    }

    /// The obstacles placed at time `t` (`None` where none moves: the
    /// world's own), built once per time and kept for a few. `stop` gives
    /// an exact solve of moving bodies up.
    pub fn place<F: FlowField + ?Sized>(&mut self, world: &World<F>, t: f64, stop: Option<&AtomicBool>) -> Result<Slot, Placing> {
        if !self.moving {
            return Ok(None);
        }
        if let Some(i) = self.placed.iter().position(|p| p.t == t.to_bits()) {
            return Ok(Some(i));
        }
        let obstacles: Vec<Obstacle> = world.obstacles.iter().map(|o| o.at(t)).collect();
        let disks: Vec<(Complex64, f64)> = obstacles.iter().zip(&self.reach).map(|(o, &r)| (o.center, r)).collect();
        // Bodies at rest (a path's ends) leave the geometry as it was: the
        // frozen flow of the last time serves again (the escape vortex
        // turns with the time each evaluation is given).
        let same = self.placed.last().filter(|p| {
            p.obstacles
                .iter()
                .zip(&obstacles)
                .all(|(a, b)| a.center == b.center && a.velocity == b.velocity)
        });
        let flow = match same {
            Some(p) => p.flow.clone(),
            None => match world.flow.frozen_at_until(t, stop) {
                Ok(f) => f,
                Err(FlowError::Interrupted) => return Err(Placing::GivenUp(GivenUp)),
                Err(source) => return Err(Placing::Failed(SimError::Flow { time: t, source })),
            },
        };
        if self.placed.len() >= PLACED_KEPT {
            self.placed.remove(0);
        }
        let bodies = bodies_index(&obstacles);
        self.placed.push(Placed {
            t: t.to_bits(),
            obstacles,
            index: DiskIndex::new(&disks),
            bodies,
            flow,
        });
        Ok(Some(self.placed.len() - 1))
    }

    /// The obstacles at `slot`.
    pub fn at<'a, F: FlowField + ?Sized>(&'a self, world: &'a World<F>, slot: Slot) -> At<'a> {
        match slot {
            None => At {
                obstacles: &world.obstacles,
                index: &self.index,
                bodies: &self.bodies,
                flow: None,
            },
            Some(i) => {
                let p = &self.placed[i];
                At {
                    obstacles: &p.obstacles,
                    index: &p.index,
                    bodies: &p.bodies,
                    flow: p.flow.as_deref(),
                }
            }
        }
    }
}

/// The index of the obstacles' bodies.
fn bodies_index(obstacles: &[Obstacle]) -> DiskIndex {
    DiskIndex::new(&obstacles.iter().map(|o| (o.center, o.body)).collect::<Vec<_>>())
}

/// Why obstacles could not be placed.
#[derive(Debug)]
pub(crate) enum Placing {
    /// The solve was given up ([`super::Cancel`]).
    GivenUp(GivenUp),
    /// The flow could not be built there.
    Failed(SimError),
}
