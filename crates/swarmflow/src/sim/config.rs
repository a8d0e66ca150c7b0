//! What a run needs besides the world: time step, length, integrator, seed.

use num_complex::Complex64;

/// The time integrator (MODEL.md section 6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Integrator {
    /// Synchronous forward Euler: `x(t + dt) = x(t) + dt v(t)`.
    #[default]
    Euler,
    /// Classical fourth-order Runge-Kutta; the random partner and the
    /// switching state are fixed for the whole step.
    Rk4,
}

/// What happens when an agent's move ends inside a body (MODEL.md
/// section 10).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Contact {
    /// Bodies are solid: after the step's move (Euler, or the whole RK4
    /// step) an agent inside a body is put back on its surface along the
    /// radius, and counts as collided.
    #[default]
    Stop,
    /// The agent goes inside (counted as collided): the flow alone decides.
    Pass,
}

impl Contact {
    /// The scenario-file name.
    pub fn name(&self) -> &'static str {
        match self {
            Contact::Stop => "stop",
            Contact::Pass => "pass",
        }
    }
}

/// What happens to an agent once it has arrived (MODEL.md sections 7 and
/// 9; `[sim] on_arrival`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OnArrival {
    /// The paper's: an agent captured by a sink is frozen there but stays
    /// a neighbour of the others and is counted by every metric; one past
    /// a goal line keeps moving.
    #[default]
    Stay,
    /// An arrived agent (sink or goal line) stops where it arrived and
    /// leaves the swarm: it is in no other agent's neighbour set (no
    /// attraction, repulsion, line of sight or random partner), turns no
    /// switching on, and the state measures (clearance, agent distances
    /// and collisions, swarm radius, components, stuck) leave it out. Its
    /// arrival and any earlier collision stay counted.
    Retire,
}

impl OnArrival {
    /// The scenario-file name.
    pub fn name(&self) -> &'static str {
        match self {
            OnArrival::Stay => "stay",
            OnArrival::Retire => "retire",
        }
    }
}

/// A goal line: an agent has arrived once `Re(x e^{-i alpha}) >= x_goal`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Goal {
    /// The line's offset `X` along the flow direction.
    pub x: f64,
    /// `e^{i alpha}`, alpha of the uniform flow (1 without one).
    pub direction: Complex64,
}

impl Goal {
    /// Whether `z` is past the line.
    #[inline]
    pub fn reached(&self, z: Complex64) -> bool {
        (z * self.direction.conj()).re >= self.x
    }
}

/// The numbers of a run (MODEL.md sections 6, 7 and 9).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    /// Time step, `> 0`.
    pub dt: f64,
    /// Number of whole steps, `ceil(duration / dt - 1e-9)`.
    pub steps: u64,
    /// The integrator.
    pub integrator: Integrator,
    /// Seed of the random stream.
    pub seed: u64,
    /// Record a frame every this many steps (and the last step).
    pub record_every: u64,
    /// Absolute speed below which an agent counts as still.
    pub stuck_speed: f64,
    /// The stuck window in steps, `ceil(stuck_window / dt - 1e-9)`.
    pub stuck_window: u64,
    /// Agents' radius for agent-agent collisions (0: none counted).
    pub agent_radius: f64,
    /// Whether bodies are solid.
    pub contact: Contact,
    /// Whether arrived agents stay in the swarm.
    pub on_arrival: OnArrival,
}

/// `ceil(duration / dt - 1e-9)`: the number of whole steps of MODEL.md section 9.
pub fn step_count(duration: f64, dt: f64) -> f64 {
    (duration / dt - 1e-9).ceil().max(0.0)
}
