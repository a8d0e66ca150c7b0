//! Events and metrics of a run (MODEL.md section 7, SCENARIO.md `metrics.json`).

/// The metrics of a run, as `metrics.json` reports them.
#[derive(Debug, Clone, PartialEq)]
pub struct Metrics {
    /// Number of agents.
    pub agents: usize,
    /// Steps taken.
    pub steps: u64,
    /// Time of the last state, `steps * dt`.
    pub time: f64,
    /// Whether the run went to its end (false when interrupted).
    pub complete: bool,
    /// Agents that entered a body at least once, in increasing order.
    pub agents_collided: Vec<usize>,
    /// Distinct pairs that came closer than twice the agent radius.
    pub agent_agent_collisions: usize,
    /// Smallest clearance over agents, obstacles and states (`None` without obstacles).
    pub min_clearance: Option<f64>,
    /// Smallest distance between two agents over all states (`None` for one agent).
    pub min_agent_distance: Option<f64>,
    /// Agents that arrived (sink capture or goal line).
    pub arrived: usize,
    /// Mean arrival time of those that arrived.
    pub arrival_time_mean: Option<f64>,
    /// Agents stuck at the end, in increasing order.
    pub stuck_agents: Vec<usize>,
    /// Largest swarm radius over the states.
    pub max_swarm_radius: f64,
    /// Swarm radius at the last state.
    pub final_swarm_radius: f64,
    /// Connected components of the sensor-range graph at the last state.
    pub final_components: usize,
    /// Mean path length.
    pub path_length_mean: f64,
    /// `(agent, step, x, y)` of each collided agent's first collision.
    pub first_collisions: Vec<(usize, u64, f64, f64)>,
    /// Step at which each agent arrived (`None`: never).
    pub arrival_steps: Vec<Option<u64>>,
}

impl Metrics {
    /// Fraction of agents that arrived.
    pub fn arrived_fraction(&self) -> f64 {
        if self.agents == 0 {
            0.0
        } else {
            self.arrived as f64 / self.agents as f64
        }
    }
}

/// Union-find over agents, for connected components.
pub(crate) struct DisjointSets {
    parent: Vec<u32>,
}

impl DisjointSets {
    pub(crate) fn new(n: usize) -> Self {
        DisjointSets {
            parent: (0..n as u32).collect(),
        }
    }
    pub(crate) fn find(&mut self, mut a: u32) -> u32 {
        while self.parent[a as usize] != a {
            let p = self.parent[self.parent[a as usize] as usize];
            self.parent[a as usize] = p;
            a = p;
        }
        a
    }
    pub(crate) fn union(&mut self, a: u32, b: u32) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
            self.parent[hi as usize] = lo;
        }
    }
    pub(crate) fn count(&mut self) -> usize {
        let n = self.parent.len();
        (0..n as u32).filter(|&i| self.find(i) == i).count()
    }
}
