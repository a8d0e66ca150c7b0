//! The velocity pass: every agent's command (the right-hand side of the
//! paper's eq. 12, MODEL.md section 5) at one state or stage, together with
//! that state's events (clearance, body hits, the closest pair, close
//! pairs, the eq. 13 draw), behind one interface, [`VelocityPass`].
//!
//! - [`LanePass`] (the default): the neighbour grid and four `f64` lanes
//!   over each agent's candidates, on every core (`lanes`);
//! - [`ScalarPass`]: the scalar twin, each agent's velocity by
//!   [`crate::swarm::agent_velocity`] from what it senses, over every other
//!   agent (O(N^2): a reference for tests and for a new backend).
//!
//! A new backend (a GPU pass) is a third implementation: it fills the same
//! outputs from the same input, and the stepper takes it as it is
//! ([`Simulation::with_pass`](super::Simulation::with_pass)).
//!
//! ```
//! use swarmflow::sim::{ChunkEvents, PassInput, PassOutput, PassWork, ScalarPass, VelocityPass};
//! use swarmflow::flow::FlowField;
//!
//! /// A pass that delegates to the scalar twin and counts its calls.
//! struct Counting(ScalarPass, std::sync::atomic::AtomicUsize);
//!
//! impl<F: FlowField + ?Sized> VelocityPass<F> for Counting {
//!     fn run(&self, input: &PassInput<F>, work: &mut PassWork, out: PassOutput, events: Option<&mut Vec<ChunkEvents>>) -> bool {
//!         self.1.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
//!         self.0.run(input, work, out, events)
//!     }
//! }
//! ```

mod lanes;
mod scalar;

pub use lanes::LanePass;
pub use scalar::ScalarPass;
pub use scalar::sensed_others;

use super::grid::NeighborGrid;
use super::rng::CounterRng;
use super::world::World;
use crate::flow::{FlowField, Obstacle};
use crate::geometry::DiskIndex;

/// No partner drawn (or none to draw).
pub const NO_PARTNER: u32 = u32::MAX;

/// How a pass treats random connectivity's partner.
#[derive(Debug, Clone, Copy)]
pub enum Partners<'a> {
    /// Draw each agent's partner (a state's pass: the eq. 13 draw keyed
    /// by agent and step) into [`PassOutput::partner`].
    Draw,
    /// Use these, in agent order (the integrator's later stages).
    Fixed(&'a [u32]),
}

/// What a pass computes from.
pub struct PassInput<'a, F: FlowField + ?Sized> {
    /// The world: flow, repellents, laws.
    pub world: &'a World<F>,
    /// The obstacles where they are at `t` (the world's own when none moves).
    pub obstacles: &'a [Obstacle],
    /// Their index (each disk as far as anything acting on an agent reaches).
    pub index: &'a DiskIndex,
    /// The flow frozen at `t`, where the world's flow gave one.
    pub frozen_flow: Option<&'a dyn FlowField>,
    /// The time.
    pub t: f64,
    /// Where each agent's command is computed (its reference point),
    /// agent order.
    pub x: &'a [f64],
    /// See `x`.
    pub y: &'a [f64],
    /// Which agents are frozen (velocity 0, no swarm or repellent term).
    pub frozen: &'a [bool],
    /// Whether any is (most runs: none, and no lookup).
    pub any_frozen: bool,
    /// Agents that have left the swarm, if any: still, and seen by no one.
    pub retired: Option<&'a [bool]>,
    /// Whether the swarm term is on (switching).
    pub swarm_on: bool,
    /// Agents' radius for the close pairs (0: none).
    pub agent_radius: f64,
    /// The radius within which the neighbour grid finds every candidate.
    pub search_radius: f64,
    /// Random connectivity's partners.
    pub partners: Partners<'a>,
    /// The run's random stream and the step, for the draws.
    pub rng: &'a CounterRng,
    /// The step index `n` of the state.
    pub step: u64,
    /// Asked before each chunk of agents: `true` gives the pass up.
    pub cancelled: &'a (dyn Fn() -> bool + Sync),
    /// How each agent sees the others (MODEL.md section 12), where not as
    /// they are now at `x, y`.
    pub seen: Option<Seen<'a>>,
    /// Only the state's events (no velocity, no swarm term): the events
    /// at the body centres when the commands are computed elsewhere.
    pub events_only: bool,
}

/// The others as each agent senses them: where they were (delayed), some
/// missing, the rest displaced by noise drawn per pair.
#[derive(Clone, Copy)]
pub struct Seen<'a> {
    /// The others' positions as sensed before noise (delayed reference
    /// points), agent order.
    pub x: &'a [f64],
    /// See `x`.
    pub y: &'a [f64],
    /// The probability of missing a neighbour.
    pub dropout: f64,
    /// The same as [`crate::sim::sense::dropout_threshold`] gives it.
    pub dropout_threshold: u64,
    /// `sigma` of each coordinate of a seen position's noise.
    pub noise: f64,
    /// The keyed draws.
    pub rng: &'a crate::sim::sense::SenseRng,
    /// Whether `x, y` are where the others were (a delay), not where the
    /// agents' command points are now.
    pub delayed: bool,
    /// Where delayed, the ring's version: at one step and one version,
    /// the same positions (a stage's pass may keep the grid that the
    /// step's earlier pass built over them).
    pub version: u64,
}

impl Seen<'_> {
    /// Whether pairs are drawn (dropout or noise).
    pub fn draws(&self) -> bool {
        self.dropout > 0.0 || self.noise > 0.0
    }
}

/// Where a pass writes, in agent order.
pub struct PassOutput<'a> {
    /// Each agent's command.
    pub vx: &'a mut [f64],
    /// See `vx`.
    pub vy: &'a mut [f64],
    /// The partner drawn ([`Partners::Draw`] with random connectivity
    /// only; [`NO_PARTNER`] for none); `None` with [`Partners::Fixed`].
    pub partner: Option<&'a mut [u32]>,
}

/// The events one task of a pass found (a state's pass only).
#[derive(Debug, Default)]
pub struct ChunkEvents {
    /// The smallest distance between two agents it saw.
    pub min_pair: f64,
    /// The smallest clearance it saw.
    pub min_clearance: f64,
    /// Agents inside a body.
    pub inside: Vec<u32>,
    /// Pairs `(i, j)`, `j > i`, closer than twice the agent radius.
    pub pairs: Vec<(u32, u32)>,
}

impl ChunkEvents {
    /// Nothing seen yet.
    pub fn new() -> Self {
        ChunkEvents {
            min_pair: f64::INFINITY,
            min_clearance: f64::INFINITY,
            ..Default::default()
        }
    }
}

/// A pass's working space, kept by the simulation between passes (no
/// allocation once grown): the neighbour grid and results in its cell
/// order.
#[derive(Default)]
pub struct PassWork {
    /// The neighbour grid, rebuilt by each pass.
    pub grid: NeighborGrid,
    pub(crate) svx: Vec<f64>,
    pub(crate) svy: Vec<f64>,
    pub(crate) spartner: Vec<u32>,
    /// The agents' present positions in the grid's cell order (a grid of
    /// delayed positions).
    pub(crate) px: Vec<f64>,
    pub(crate) py: Vec<f64>,
    /// The radius within which the last pass saw every pair of agents (at
    /// their present positions): its closest pair is exact when below it,
    /// and its close pairs complete when twice the agent radius is. A
    /// pass sets it (0, nothing known, leaves the closest pair to a full
    /// count).
    pub searched: f64,
}

/// Computes every agent's command at one state or stage.
pub trait VelocityPass<F: FlowField + ?Sized>: Send + Sync {
    /// Fills `out` (agent order) from `input`; with `events`, also this
    /// state's events, pushed as one or more [`ChunkEvents`]. Returns
    /// `false` when [`PassInput::cancelled`] gave it up; then `out` and
    /// `events` are left as they were.
    ///
    /// The events are always those of the positions `input.x, input.y`
    /// (the present), also where [`PassInput::seen`] holds the others
    /// where they were (a delay), and the pass sets
    /// [`PassWork::searched`] to the radius within which it saw every
    /// pair: the stepper keeps the pairs only where the closest is
    /// nearer than that, and counts them again otherwise (a pass that
    /// leaves it at 0 always has them counted again).
    fn run(&self, input: &PassInput<F>, work: &mut PassWork, out: PassOutput, events: Option<&mut Vec<ChunkEvents>>) -> bool;
}
