//! Events and metrics of a run (MODEL.md section 7, SCENARIO.md `metrics.json`):
//! [`Metrics`], and the recorder that gathers them state by state.

use rayon::prelude::*;

/// The metrics of a run, as `metrics.json` reports them.
#[derive(Debug, Clone, Default, PartialEq)]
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
    /// Swarm radius averaged over every state `t_0 ... t_S` (those with an
    /// agent in the swarm: with `on_arrival = "retire"`, not after the
    /// last has retired).
    pub mean_swarm_radius: f64,
    /// Connected components of the sensor-range graph at the last state.
    pub final_components: usize,
    /// Mean path length.
    pub path_length_mean: f64,
    /// `(agent, step, x, y)` of each collided agent's first collision.
    pub first_collisions: Vec<(usize, u64, f64, f64)>,
    /// Step at which each agent arrived (`None`: never).
    pub arrival_steps: Vec<Option<u64>>,
    /// How the robots tracked their commands (MODEL.md section 11);
    /// `None` for points.
    pub tracking: Option<TrackingMetrics>,
}

/// The `tracking` metrics of robots with bodies (MODEL.md section 11).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TrackingMetrics {
    /// Mean `|e|` (radians) over every agent and state `t_0 ... t_S`
    /// (`None` for the double integrator).
    pub heading_error_mean: Option<f64>,
    /// Fraction of the agent-steps in which some raw value was beyond a
    /// limit in some stage (`None` without steps).
    pub saturated_fraction: Option<f64>,
    /// The largest `|omega|` used in any stage (`None` for the double
    /// integrator, or without steps).
    pub turn_rate_max: Option<f64>,
}

/// What the tracking metrics are made of, state by state.
#[derive(Debug, Clone, Default)]
pub(crate) struct TrackingSums {
    /// The sum of `|e|` over the agents of each state, and how many.
    error_sum: f64,
    error_count: u64,
    /// Agent-steps with a limit acting, and agent-steps.
    saturated: u64,
    agent_steps: u64,
    /// The largest `|omega|` so far, and the steps counted.
    turn_max: f64,
    steps: u64,
}

/// One step's stage: the sum of its heading errors (fixed chunks, summed
/// in order), how many agents a limit held, its largest turn rate.
pub(crate) fn stage_sums(tr: &crate::sim::dynamics::TrackingStage) -> (f64, u64, f64) {
    let chunk = crate::sim::state::CHUNK;
    let sums: Vec<f64> = tr.heading_error.par_chunks(chunk).map(|c| c.iter().sum::<f64>()).collect();
    let error = sums.iter().fold(0.0, |a, b| a + b);
    let saturated = tr.saturated.iter().filter(|&&s| s).count() as u64;
    let turn = tr.turn_rate.iter().copied().fold(0.0, f64::max);
    (error, saturated, turn)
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

/// Merges the sorted `new` into the sorted `known` (duplicates once);
/// returns how many were not there.
fn merge_sorted(known: &mut Vec<u32>, new: impl Iterator<Item = u32> + Clone) -> usize {
    let missing = new.clone().filter(|j| known.binary_search(j).is_err()).count();
    if missing > 0 {
        let mut merged = Vec::with_capacity(known.len() + missing);
        let mut old = known.iter().copied().peekable();
        for j in new {
            while let Some(&o) = old.peek().filter(|&&o| o < j) {
                merged.push(o);
                old.next();
            }
            if old.peek() != Some(&j) && merged.last() != Some(&j) {
                merged.push(j);
            }
        }
        merged.extend(old);
        *known = merged;
    }
    missing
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

/// Each agent's first body collision, `(step, x, y)`: few agents have
/// one, so each agent holds only the place of its record (4 bytes, not
/// the 32 of an `Option` of it).
#[derive(Debug, Clone, Default)]
pub(crate) struct FirstCollisions {
    /// Each agent's record in `records`, or [`FirstCollisions::NONE`].
    place: Vec<u32>,
    records: Vec<(u64, f64, f64)>,
}

impl FirstCollisions {
    const NONE: u32 = u32::MAX;

    /// `n` agents, none collided.
    pub fn new(n: usize) -> Self {
        FirstCollisions {
            place: vec![Self::NONE; n],
            records: Vec::new(),
        }
    }

    /// Agent `i`'s first collision.
    pub fn get(&self, i: usize) -> Option<(u64, f64, f64)> {
        let p = self.place[i];
        (p != Self::NONE).then(|| self.records[p as usize])
    }

    /// Records `(step, x, y)` as agent `i`'s first collision unless it has
    /// one; whether it is its first.
    pub fn first(&mut self, i: usize, record: (u64, f64, f64)) -> bool {
        if self.place[i] != Self::NONE {
            return false;
        }
        // Fewer agents than u32::MAX (NO_PARTNER bounds them), so every
        // place fits.
        self.place[i] = self.records.len() as u32;
        self.records.push(record);
        true
    }

    /// How many agents have collided.
    pub fn count(&self) -> usize {
        self.records.len()
    }

    /// Whether each agent has collided.
    pub fn collided(&self) -> impl Iterator<Item = bool> + '_ {
        self.place.iter().map(|&p| p != Self::NONE)
    }

    /// One more agent, not collided.
    pub fn add_agent(&mut self) {
        self.place.push(Self::NONE);
    }
}

/// What a run has seen so far, state by state: everything its metrics are
/// made from (MODEL.md sections 7 and 9). The simulation feeds it at each
/// state; [`Recorder::metrics`] turns it into [`Metrics`] at any point.
#[derive(Debug, Clone)]
pub(crate) struct Recorder {
    /// `(step, x, y)` of each agent's first body collision.
    pub collided_first: FirstCollisions,
    /// Pairs that came closer than twice the agent radius: the partners
    /// `j > i` of each agent `i`, sorted (empty until the first pair).
    pub pairs: Vec<Vec<u32>>,
    /// How many pairs `pairs` holds.
    pub pair_count: usize,
    pub min_clearance: f64,
    pub min_pair: f64,
    /// Step of each agent's arrival.
    pub arrival: Vec<Option<u64>>,
    /// First step of each agent's current run of slow states.
    pub slow_since: Vec<Option<u64>>,
    /// Path lengths.
    pub path: Vec<f64>,
    pub max_radius: f64,
    pub final_radius: f64,
    /// The sum of the swarm radius over the states, and their number.
    pub radius_sum: f64,
    pub radius_states: u64,
    /// The last state recorded.
    pub last_step: u64,
    /// The robots' tracking (`None` for points).
    pub tracking: Option<TrackingSums>,
}

impl Recorder {
    pub fn new(n: usize) -> Self {
        Recorder {
            collided_first: FirstCollisions::new(n),
            pairs: Vec::new(),
            pair_count: 0,
            min_clearance: f64::INFINITY,
            min_pair: f64::INFINITY,
            arrival: vec![None; n],
            slow_since: vec![None; n],
            path: vec![0.0; n],
            max_radius: 0.0,
            final_radius: 0.0,
            radius_sum: 0.0,
            radius_states: 0,
            last_step: 0,
            tracking: None,
        }
    }

    /// A settled state's heading errors (its first stage's).
    pub fn note_state_tracking(&mut self, tr: &crate::sim::dynamics::TrackingStage, turns: bool) {
        if let Some(t) = &mut self.tracking
            && turns
        {
            let (error, _, _) = stage_sums(tr);
            t.error_sum += error;
            t.error_count += tr.heading_error.len() as u64;
        }
    }

    /// A step taken: how often a limit held, and its turn rates.
    pub fn note_step_tracking(&mut self, tr: &crate::sim::dynamics::TrackingStage, turns: bool) {
        if let Some(t) = &mut self.tracking {
            let (_, saturated, turn) = stage_sums(tr);
            t.saturated += saturated;
            t.agent_steps += tr.saturated.len() as u64;
            t.steps += 1;
            if turns {
                t.turn_max = t.turn_max.max(turn);
            }
        }
    }

    /// Makes room for one more agent, with nothing recorded.
    pub fn add_agent(&mut self) {
        self.collided_first.add_agent();
        if !self.pairs.is_empty() {
            self.pairs.push(Vec::new());
        }
        self.arrival.push(None);
        self.slow_since.push(None);
        self.path.push(0.0);
    }

    /// Adds the close pairs `(i, j)`, `j > i`, of one state, given in
    /// pieces (one per task of the velocity pass; each sorted here).
    /// Agents are split into a fixed number of contiguous shards, each
    /// updated by one task: as parallel as the pass that found the pairs,
    /// and the same set for any thread count.
    pub fn add_pairs(&mut self, pieces: &mut [&mut Vec<(u32, u32)>]) {
        /// Shards of the agents, each one task.
        const SHARDS: usize = 64;
        let n = self.arrival.len();
        if n == 0 || pieces.iter().all(|p| p.is_empty()) {
            return;
        }
        if self.pairs.is_empty() {
            self.pairs.resize(n, Vec::new());
        }
        pieces.par_iter_mut().for_each(|p| p.sort_unstable());
        let pieces: Vec<&[(u32, u32)]> = pieces.iter().map(|p| p.as_slice()).filter(|p| !p.is_empty()).collect();
        let len = n.div_ceil(SHARDS);
        let added: usize = self
            .pairs
            .par_chunks_mut(len)
            .enumerate()
            .map(|(s, agents)| {
                let (lo, hi) = ((s * len) as u32, (s * len + agents.len()) as u32);
                let mut added = 0;
                for piece in &pieces {
                    let from = piece.partition_point(|p| p.0 < lo);
                    let to = piece.partition_point(|p| p.0 < hi);
                    // Each agent's pairs are one sorted run of the piece
                    // (an agent's pairs all come from the task that had it).
                    for run in piece[from..to].chunk_by(|a, b| a.0 == b.0) {
                        let known = &mut agents[(run[0].0 - lo) as usize];
                        added += merge_sorted(known, run.iter().map(|p| p.1));
                    }
                }
                added
            })
            .sum();
        self.pair_count += added;
    }

    /// Whether agent `i` is stuck at state `step` taken as the last (MODEL.md
    /// section 9): not arrived, and slow at every state of the last
    /// `window` steps.
    pub fn stuck(&self, i: usize, step: u64, window: u64) -> bool {
        self.arrival[i].is_none() && step >= window && self.slow_since[i].is_some_and(|s| s <= step - window)
    }

    /// The metrics, with the last recorded state as the run's last.
    pub fn metrics(
        &self,
        dt: f64,
        stuck_window: u64,
        has_obstacles: bool,
        complete: bool,
        final_components: usize,
        turns: bool,
    ) -> Metrics {
        let n = self.arrival.len();
        let last_step = self.last_step;
        let agents_collided: Vec<usize> = (0..n).filter(|&i| self.collided_first.get(i).is_some()).collect();
        let first_collisions = agents_collided
            .iter()
            .filter_map(|&i| self.collided_first.get(i).map(|(s, x, y)| (i, s, x, y)))
            .collect();
        let arrived_times: Vec<f64> = self.arrival.iter().flatten().map(|&s| s as f64 * dt).collect();
        let w = stuck_window;
        let stuck_agents = (0..n).filter(|&i| self.stuck(i, last_step, w)).collect();
        Metrics {
            agents: n,
            steps: last_step,
            time: last_step as f64 * dt,
            complete,
            agents_collided,
            agent_agent_collisions: self.pair_count,
            // (Infinite where no state had two agents in the swarm: all
            // but one retired at once.)
            min_clearance: (has_obstacles && n > 0 && self.min_clearance.is_finite()).then_some(self.min_clearance),
            min_agent_distance: (n > 1 && self.min_pair.is_finite()).then_some(self.min_pair),
            arrived: arrived_times.len(),
            arrival_time_mean: (!arrived_times.is_empty()).then(|| arrived_times.iter().sum::<f64>() / arrived_times.len() as f64),
            stuck_agents,
            max_swarm_radius: self.max_radius,
            final_swarm_radius: self.final_radius,
            mean_swarm_radius: if self.radius_states == 0 {
                0.0
            } else {
                self.radius_sum / self.radius_states as f64
            },
            final_components,
            path_length_mean: if n == 0 { 0.0 } else { self.path.iter().sum::<f64>() / n as f64 },
            first_collisions,
            arrival_steps: self.arrival.clone(),
            tracking: self.tracking.as_ref().map(|t| TrackingMetrics {
                heading_error_mean: (turns && t.error_count > 0).then(|| t.error_sum / t.error_count as f64),
                saturated_fraction: (t.agent_steps > 0).then(|| t.saturated as f64 / t.agent_steps as f64),
                turn_rate_max: (turns && t.steps > 0).then_some(t.turn_max),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;

    /// The sharded, merged pair sets count what one set of every pair
    /// counts, state after state, however the pairs come in pieces.
    #[test]
    fn pairs_are_counted_once_as_one_set_counts_them() {
        let n = 1000u32;
        let mut rec = Recorder::new(n as usize);
        let mut all = BTreeSet::new();
        let mut s = 7u64;
        let mut next = move || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 33) as u32
        };
        for _state in 0..20 {
            // Pieces of disjoint first agents, as the pass's tasks give them.
            let mut pieces: Vec<Vec<(u32, u32)>> = vec![Vec::new(); 7];
            for i in 0..n {
                for _ in 0..(next() % 4) {
                    let j = i + 1 + next() % 30;
                    if j < n && !pieces[(i % 7) as usize].contains(&(i, j)) {
                        pieces[(i % 7) as usize].push((i, j));
                        all.insert((i, j));
                    }
                }
            }
            rec.add_pairs(&mut pieces.iter_mut().collect::<Vec<_>>());
            assert_eq!(rec.pair_count, all.len());
        }
        let flat: Vec<(u32, u32)> = rec
            .pairs
            .iter()
            .enumerate()
            .flat_map(|(i, js)| js.iter().map(move |&j| (i as u32, j)))
            .collect();
        assert_eq!(flat, all.into_iter().collect::<Vec<_>>());
        assert!(rec.pairs.iter().all(|js| js.is_sorted()));
    }
}
