//! The four-lane CPU pass: the velocity of one agent at one state, together
//! with the events of that state (clearance, body hits, the closest pair,
//! close pairs, the eq. 13 draw), from one look at its neighbourhood.
//!
//! An agent's neighbours are found in two tight loops over flat arrays, so
//! that the common work is branch-free, runs four `f64` lanes at a time, and
//! allocates nothing once the scratch space has grown:
//!
//! 1. **scan**: every candidate of the grid (the 5 x 5 half-cells around
//!    the agent: five contiguous rows of the cell order, read in whole lane
//!    groups, the lanes past a row's end masked). The closest pair
//!    and the close pairs are taken here, and the candidates in range and in
//!    view are kept, in candidate order;
//! 2. **sum** over the kept neighbours: those that an obstacle hides are
//!    masked (line of sight, tested only against the obstacles that can hide
//!    anything in range, with the arithmetic of
//!    [`crate::swarm::line_of_sight::blocks`]), and the Gazi-Passino terms
//!    of the rest are added as four lane sums, combined in a fixed order.
//!
//! Random connectivity takes the kept list instead, drops the hidden ones
//! (the same lane test, the seen ones moved to the front) and draws its
//! partner from what is left, in the order of the agents (paper eq. 13).
//! Every order involved is the grid's, which depends only on the state, so
//! results do not depend on the number of threads.
//!
//! The agents are visited in the grid's cell order, in chunks of a fixed
//! size (one parallel task each), and the results gathered back to agent
//! order.

use super::{ChunkEvents, NO_PARTNER, Partners, PassInput, PassOutput, PassWork, Seen, VelocityPass};
use crate::flow::{FlowField, Obstacle};
use crate::geometry::DiskIndex;
use crate::sim::grid::{NeighborGrid, PAD, Rows};
use crate::sim::sense::{NOISE_REACH, Observer};
use crate::sim::state::CHUNK;
use crate::sim::world::World;
use crate::swarm::{Connectivity, Interaction, View, neighbors, random_partner};
use num_complex::Complex64;
use rayon::prelude::*;
use std::ops::Range;
use wide::{f64x4, u32x8};

/// Lanes of the branch-free neighbour loop.
const LANES: usize = 4;

/// The four-lane pass on every core (the default [`VelocityPass`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct LanePass;

impl<F: FlowField + ?Sized> VelocityPass<F> for LanePass {
    fn run(&self, input: &PassInput<F>, work: &mut PassWork, out: PassOutput, events: Option<&mut Vec<ChunkEvents>>) -> bool {
        let n = input.x.len();
        // The grid holds the others where they are seen (delayed).
        let (gx, gy) = input.seen.map_or((input.x, input.y), |s| (s.x, s.y));
        // Others seen where they were (a delay) are seen at the same
        // positions at every stage of a step: a stage's pass keeps the grid
        // of the step's earlier pass (the state's pass, which any change
        // of the retired agents precedes, always builds its own).
        let key = input.seen.filter(|s| s.delayed).map(|s| {
            let at_least = if input.search_radius.is_nan() {
                2.0 * input.agent_radius
            } else {
                0.0
            };
            [
                s.version,
                input.step,
                input.search_radius.to_bits(),
                at_least.to_bits(),
                u64::from(input.retired.is_some()),
            ]
        });
        if events.is_some() || key.is_none() || work.grid.key() != key {
            work.grid.build_at_least(gx, gy, input.search_radius, 2.0 * input.agent_radius);
            if let Some(r) = input.retired {
                work.grid.hide(r);
            }
            if let Some(key) = key {
                work.grid.set_key(key);
            }
        }
        for v in [&mut work.svx, &mut work.svy] {
            v.resize(n, 0.0);
        }
        work.spartner.resize(n, NO_PARTNER);
        // With the others delayed, each agent's own present position in
        // cell order (one gather here instead of a scattered load per
        // agent in the pass).
        let delayed = input.seen.is_some_and(|s| s.delayed);
        work.searched = work.grid.search_radius();
        if let Some(seen) = input.seen.filter(|_| delayed) {
            // The present positions are also the state's pairs' (the
            // events): padded like the grid's, and a retired agent's
            // infinitely far as the grid hides it.
            let order = work.grid.order();
            for v in [&mut work.px, &mut work.py] {
                v.truncate(n);
                v.resize(n + PAD, f64::NAN);
            }
            work.px[..n]
                .par_chunks_mut(CHUNK)
                .zip(work.py[..n].par_chunks_mut(CHUNK))
                .enumerate()
                .for_each(|(c, (px, py))| {
                    for k in 0..px.len() {
                        let i = order[c * CHUNK + k] as usize;
                        (px[k], py[k]) = if input.retired.is_some_and(|r| r[i]) {
                            (f64::INFINITY, f64::INFINITY)
                        } else {
                            (input.x[i], input.y[i])
                        };
                    }
                });
            if events.is_some() {
                // Every pair at most `search - shift` apart now is among
                // the grid's candidates (each of the two was seen within
                // `shift` of where it is); the margin covers the rounding
                // of the distances.
                let shift = largest_shift(input.x, input.y, seen.x, seen.y, input.retired);
                let search = work.grid.search_radius();
                // Not finite (a grid of one cell, a shift that overflowed):
                // nothing known, and the step counts the pairs apart.
                work.searched = ((search - shift) - 1e-9 * (search + shift)).max(0.0);
                if !work.searched.is_finite() {
                    work.searched = 0.0;
                }
            }
        }
        let PassWork {
            grid,
            svx,
            svy,
            spartner,
            px,
            py,
            ..
        } = work;
        let grid: &NeighborGrid = grid;
        let lanes = Lanes {
            world: input.world,
            obstacles: input.obstacles,
            frozen_flow: input.frozen_flow,
            t: input.t,
            x: gx,
            y: gy,
            present: delayed.then_some((&px[..], &py[..])),
            seen: input.seen,
            events_only: input.events_only,
            step: input.step,
            frozen: input.frozen,
            any_frozen: input.any_frozen,
            grid,
            index: input.index,
            swarm_on: input.swarm_on,
            agent_radius: input.agent_radius,
            retired: input.retired,
        };
        let random = input.world.swarm.is_some_and(|s| s.connectivity == Connectivity::Random);
        let (rng, step, cancelled) = (input.rng, input.step, input.cancelled);
        let order = grid.order();
        let want_events = events.is_some();
        // Where the grid holds the others where they were sensed, the
        // state's pairs are taken where the agents are.
        let pairs_apart = want_events && delayed && work.searched > 0.0;
        let fixed = match input.partners {
            Partners::Draw => None,
            Partners::Fixed(p) => Some(p),
        };
        // Agents in cell order: neighbours and obstacles stay in cache.
        let chunks: Vec<Option<ChunkEvents>> = svx
            .par_chunks_mut(CHUNK)
            .zip(svy.par_chunks_mut(CHUNK))
            .zip(spartner.par_chunks_mut(CHUNK))
            .enumerate()
            .with_max_len(1)
            .map(|(c, ((vx, vy), partner))| {
                if cancelled() {
                    return None;
                }
                let mut ev = ChunkEvents::new();
                Scratch::with(|scratch| {
                    for k in 0..vx.len() {
                        let slot = c * CHUNK + k;
                        let v = match fixed {
                            None => {
                                let draw = random.then(|| rng.partner_draw(order[slot] as usize, step));
                                partner[k] = NO_PARTNER;
                                lanes.agent(slot, draw, &mut partner[k], scratch, want_events.then_some(&mut ev))
                            }
                            Some(p) => {
                                let mut p = p[order[slot] as usize];
                                lanes.agent(slot, None, &mut p, scratch, want_events.then_some(&mut ev))
                            }
                        };
                        vx[k] = v.re;
                        vy[k] = v.im;
                    }
                });
                if pairs_apart {
                    // The agents' own events (the bodies') are `agent`'s;
                    // the pairs it saw where the others were seen are
                    // replaced by those where they are.
                    let mut now = ChunkEvents::new();
                    let mut rows = None;
                    for k in 0..vx.len() {
                        lanes.pairs_now(c * CHUNK + k, &mut rows, &mut now);
                    }
                    (ev.min_pair, ev.pairs) = (now.min_pair, now.pairs);
                }
                Some(ev)
            })
            .collect();
        let Some(chunks) = chunks.into_iter().collect::<Option<Vec<ChunkEvents>>>() else {
            return false;
        };
        gather(grid.slots(), out.vx, svx);
        gather(grid.slots(), out.vy, svy);
        if random
            && fixed.is_none()
            && let Some(partner) = out.partner
        {
            gather(grid.slots(), partner, spartner);
        }
        if let Some(events) = events {
            events.extend(chunks);
        }
        true
    }
}

/// The largest distance between an agent's present position `(x, y)` and
/// where it is seen `(sx, sy)`, over the agents not retired (0 for none;
/// infinity where one is not a number).
fn largest_shift(x: &[f64], y: &[f64], sx: &[f64], sy: &[f64], retired: Option<&[bool]>) -> f64 {
    (0..x.len())
        .into_par_iter()
        .with_min_len(CHUNK)
        .filter(|&i| !retired.is_some_and(|r| r[i]))
        .map(|i| {
            let d = crate::geometry::length(x[i] - sx[i], y[i] - sy[i]);
            if d.is_nan() { f64::INFINITY } else { d }
        })
        .reduce(|| 0.0, f64::max)
}

/// `out[i] = from[slot[i]]` for every agent `i`, in parallel: results in
/// cell order back to agent order.
fn gather<T: Copy + Send + Sync>(slot: &[u32], out: &mut [T], from: &[T]) {
    out.par_chunks_mut(CHUNK).zip(slot.par_chunks(CHUNK)).for_each(|(out, slot)| {
        for (o, &k) in out.iter_mut().zip(slot) {
            *o = from[k as usize];
        }
    });
}

/// An obstacle that can hide a neighbour in range, seen from the agent.
#[derive(Clone, Copy)]
struct Hider {
    /// Centre.
    cx: f64,
    cy: f64,
    /// Centre minus the agent's position.
    px: f64,
    py: f64,
    /// `a^2`.
    a2: f64,
    /// Whether the agent is inside the flow cylinder (then it sees no one).
    inside: bool,
}

/// Four values from a slice of four.
#[inline(always)]
fn lanes(v: &[f64]) -> f64x4 {
    let a: [f64; LANES] = v.try_into().expect("four lanes");
    f64x4::new(a)
}

/// For each mask of kept lanes, the 32-bit permutation that moves the kept
/// `f64` lanes to the front, in order (the rest: whatever, never read).
/// One `vpermd` with AVX2.
const TO_FRONT: [[u32; 2 * LANES]; 16] = {
    let mut t = [[0u32; 2 * LANES]; 16];
    let mut mask = 0;
    while mask < 16 {
        let mut to = 0;
        let mut lane = 0;
        while lane < LANES {
            if mask >> lane & 1 == 1 {
                t[mask][2 * to] = 2 * lane as u32;
                t[mask][2 * to + 1] = 2 * lane as u32 + 1;
                to += 1;
            }
            lane += 1;
        }
        mask += 1;
    }
    t
};

/// The lanes of `v` picked by a [`TO_FRONT`] permutation.
#[inline(always)]
fn compress(v: f64x4, to_front: u32x8) -> [f64; LANES] {
    let words: u32x8 = bytemuck::cast(v);
    bytemuck::cast(words.shuffle(to_front))
}

/// The slots of `v` picked by a [`TO_FRONT`] permutation (each slot
/// doubled into the two words of an `f64` lane, then every other word).
#[inline(always)]
fn compress_slots(v: [u32; LANES], to_front: u32x8) -> [u32; LANES] {
    let words = u32x8::new([v[0], v[0], v[1], v[1], v[2], v[2], v[3], v[3]]);
    let c: [u32; 2 * LANES] = bytemuck::cast(words.shuffle(to_front));
    [c[0], c[2], c[4], c[6]]
}

/// The events' part of a lane group of candidates at offsets `(dx, dy)`
/// (`off`: each lane's slot minus the agent's, `end`: the row's end
/// likewise): which lanes are others in the row (`other`), their squared
/// distances, and the closest (`best`) and close (`close`, under `two_r2`)
/// pairs taken in. One arithmetic for the scan and for the pairs at the
/// present positions.
#[inline(always)]
fn pair_lanes(dx: f64x4, dy: f64x4, off: f64x4, end: f64x4, two_r2: f64x4, best: &mut f64x4, close: &mut f64x4) -> (f64x4, f64x4) {
    let d2 = dx * dx + dy * dy;
    let other = off.simd_ne(f64x4::ZERO) & off.simd_lt(end);
    // No NaN reaches the minimum (masked lanes are infinity).
    *best = best.fast_min(other.select(d2, f64x4::splat(f64::INFINITY)));
    *close |= other & d2.simd_lt(two_r2);
    (d2, other)
}

/// A [`Hider`] in every lane.
#[derive(Clone, Copy, Default)]
struct HiderLanes {
    cx: f64x4,
    cy: f64x4,
    px: f64x4,
    py: f64x4,
    a2: f64x4,
    /// All bits set when the agent is inside.
    inside: f64x4,
}

impl HiderLanes {
    #[inline]
    fn new(h: &Hider) -> Self {
        HiderLanes {
            cx: f64x4::splat(h.cx),
            cy: f64x4::splat(h.cy),
            px: f64x4::splat(h.px),
            py: f64x4::splat(h.py),
            a2: f64x4::splat(h.a2),
            inside: if h.inside { f64x4::ZERO.simd_eq(f64x4::ZERO) } else { f64x4::ZERO },
        }
    }

    /// Whether the segments from the agent to the neighbours at offsets
    /// `(dx, dy)`, `d2 = dx^2 + dy^2`, pass closer than `a` to the centre,
    /// in four lanes (a mask): [`crate::swarm::line_of_sight::blocks`],
    /// with the same arithmetic where it decides.
    #[inline]
    fn blocks(&self, x: f64x4, y: f64x4, dx: f64x4, dy: f64x4, d2: f64x4) -> f64x4 {
        let s = self.px * dx + self.py * dy;
        let t = (s / d2).max(f64x4::ZERO).min(f64x4::ONE);
        let ex = (x + dx * t) - self.cx;
        let ey = (y + dy * t) - self.cy;
        let near = (ex * ex + ey * ey).simd_lt(self.a2);
        s.simd_le(f64x4::ZERO).select(self.inside, near)
    }
}

/// Scratch space of one parallel task, reused from agent to agent.
#[derive(Default)]
struct Scratch {
    /// Offsets `x_j - x_i` of the kept neighbours, in candidate order (and
    /// NaN in the lanes past the last).
    dx: Vec<f64>,
    dy: Vec<f64>,
    /// Their squared distances (random connectivity only).
    d2: Vec<f64>,
    /// Their slots.
    k: Vec<u32>,
    /// The obstacles that can hide a neighbour of the agent, each in every
    /// lane (made as they are found).
    hiders: Vec<HiderLanes>,
    /// The random partner's candidates: their agents in candidate order,
    /// then their agents and distances in agent order.
    agents: Vec<u32>,
    partners: Vec<u32>,
    distances: Vec<f64>,
    /// The same, to sort (many candidates).
    pairs: Vec<(u32, f64)>,
    /// The slots of the last agent's cell, and its rows.
    cell: Range<usize>,
    rows: Rows,
    /// Where the grid holds the others where they were sensed: the cell
    /// that the last agent is in now, whose rows `rows` are.
    present_cell: Option<(usize, usize)>,
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::new(Scratch::default());
}

impl Scratch {
    /// Runs `f` with this thread's scratch space (grown once, then reused:
    /// no allocation in the step loop), its cell cache cleared. If the
    /// thread's space is in use (a user's flow that runs rayon work of its
    /// own can make this thread pick up another chunk), a fresh one.
    fn with<R>(f: impl FnOnce(&mut Scratch) -> R) -> R {
        SCRATCH.with(|cell| match cell.try_borrow_mut() {
            Ok(mut s) => {
                s.cell = 0..0;
                s.present_cell = None;
                f(&mut s)
            }
            Err(_) => f(&mut Scratch::default()),
        })
    }

    /// The first `kept` neighbours as the random partner's candidates, in
    /// the order of their agents (`order` maps slots to agents): into
    /// `partners` and `distances`.
    fn by_agent(&mut self, order: &[u32], kept: usize) {
        /// Up to this many, each one's place is counted, eight at a time
        /// and without a branch (agents are distinct, so the places are
        /// too); past it, sorted.
        const COUNTED: usize = 64;
        const WIDE: usize = 8;
        self.agents.clear();
        self.agents.extend(self.k[..kept].iter().map(|&k| order[k as usize]));
        self.partners.clear();
        self.distances.clear();
        if kept <= COUNTED {
            // Padding that no agent is above.
            self.agents.resize(kept.next_multiple_of(WIDE), u32::MAX);
            self.partners.resize(kept, 0);
            self.distances.resize(kept, 0.0);
            for m in 0..kept {
                let j = self.agents[m];
                let below = self.agents.chunks_exact(WIDE).map(|others| {
                    let others: [u32; WIDE] = others.try_into().expect("eight lanes");
                    u32x8::new(others).simd_lt(u32x8::splat(j)).to_bitmask().count_ones()
                });
                let place = below.sum::<u32>() as usize;
                self.partners[place] = j;
                self.distances[place] = self.d2[m].sqrt();
            }
        } else {
            self.pairs.clear();
            self.pairs.extend(self.agents.iter().zip(&self.d2).map(|(&j, d2)| (j, d2.sqrt())));
            self.pairs.sort_unstable_by_key(|&(j, _)| j);
            self.partners.extend(self.pairs.iter().map(|p| p.0));
            self.distances.extend(self.pairs.iter().map(|p| p.1));
        }
    }

    /// Makes room for `n` neighbours and a lane group past them (grows only).
    #[inline]
    fn room(&mut self, n: usize) {
        if self.dx.len() < n + LANES {
            self.grow(n + LANES);
        }
    }

    #[cold]
    fn grow(&mut self, n: usize) {
        self.dx.resize(n, 0.0);
        self.dy.resize(n, 0.0);
        self.d2.resize(n, 0.0);
        self.k.resize(n, 0);
    }
}

/// The kernel of one velocity pass over a state.
struct Lanes<'p, F: FlowField + ?Sized> {
    pub world: &'p World<F>,
    /// The obstacles where they are at `t` (the world's own when none moves).
    pub obstacles: &'p [Obstacle],
    /// The flow frozen at `t`, where the world's flow gave one.
    pub frozen_flow: Option<&'p dyn FlowField>,
    pub t: f64,
    /// The others' positions as sensed (before noise), agent order: for a
    /// fixed partner.
    pub x: &'p [f64],
    pub y: &'p [f64],
    /// The agents' own positions, in cell order, where the grid holds the
    /// others as sensed (delayed), not as they are.
    pub present: Option<(&'p [f64], &'p [f64])>,
    /// How the others are sensed, if not exactly and at once.
    pub seen: Option<Seen<'p>>,
    /// The events only: no velocity, no swarm or repellent term.
    pub events_only: bool,
    /// The step, for the sensing draws.
    pub step: u64,
    pub frozen: &'p [bool],
    /// Whether any agent is frozen (most runs: none, and no lookup).
    pub any_frozen: bool,
    pub grid: &'p NeighborGrid,
    pub index: &'p DiskIndex,
    pub swarm_on: bool,
    pub agent_radius: f64,
    /// Agents that have left the swarm (hidden in the grid), if any.
    pub retired: Option<&'p [bool]>,
}

impl<F: FlowField + ?Sized> Lanes<'_, F> {
    /// The velocity of the agent in slot `slot` of the grid's cell order,
    /// and with `ev` the events of this state. `draw` chooses a random
    /// partner (stage 1); otherwise `partner` is used as fixed.
    #[inline]
    fn agent(&self, slot: usize, draw: Option<f64>, partner: &mut u32, s: &mut Scratch, mut ev: Option<&mut ChunkEvents>) -> Complex64 {
        let (i, gx, gy) = self.grid.slot(slot);
        if self.retired.is_some_and(|r| r[i as usize]) {
            // Gone: still, and seen by no one.
            return Complex64::new(0.0, 0.0);
        }
        // Where the agent is (the grid may hold it where it was seen).
        let (x, y) = match self.present {
            Some((px, py)) => (px[slot], py[slot]),
            None => (gx, gy),
        };
        let z = Complex64::new(x, y);
        if self.events_only {
            // The state's events alone: the bodies' and the pairs'.
            if let Some(ev) = ev {
                self.body_events(i, x, y, ev);
                self.scan::<false>(slot, i, x, y, -1.0, None, s, Some(ev));
            }
            return Complex64::new(0.0, 0.0);
        }
        let near = self.index.near(z);
        let obstacles = self.obstacles;
        let frozen = self.any_frozen && self.frozen[i as usize];
        let v_flow = if frozen || self.events_only {
            Complex64::new(0.0, 0.0)
        } else {
            match self.frozen_flow {
                None => self.world.flow.velocity(z, self.t),
                Some(f) => f.velocity(z, self.t),
            }
        };
        let laws = self.world.swarm.as_ref().filter(|_| !frozen && self.swarm_on && !self.events_only);
        // The draws this agent makes of the others at this step.
        let observer = self.seen.filter(Seen::draws).map(|s| s.rng.observer(i as usize, self.step));
        let random = laws.is_some_and(|l| l.connectivity == Connectivity::Random);
        // Stages 2-4 of RK4 with a fixed partner need no neighbour search.
        let search = ev.is_some() || laws.is_some_and(|_| !random || draw.is_some());
        // Line of sight: the obstacles that can hide a neighbour in range,
        // those whose centre is closer than `a_k + range`.
        let hide_reach = laws
            .filter(|l| search && l.connectivity != Connectivity::All)
            .map(|l| l.sensor_range);
        s.hiders.clear();
        // One look at each obstacle near the agent (one loop: its exit is a
        // branch to mispredict): the events' clearance and body hits, the
        // repellents' push (added in the order of `near`) and the hiders.
        let mut v = v_flow;
        let mut inside = false;
        for &k in near {
            let k = k as usize;
            let o = &obstacles[k];
            let (px, py) = (o.center.re - x, o.center.im - y);
            let d2 = px * px + py * py;
            if let Some(ev) = ev.as_deref_mut() {
                // The square root only where it can lower the minimum (the
                // margin covers rounding; the test after it is exact).
                let lim = ev.min_clearance + o.body;
                if !(lim <= 0.0) && !(d2 > lim * lim * (1.0 + 1e-12)) {
                    let c = d2.sqrt() - o.body;
                    if c < ev.min_clearance {
                        ev.min_clearance = c;
                    }
                }
                inside |= d2 < o.body * o.body;
            }
            if !frozen
                && !self.events_only
                && let Some(r) = &self.world.repellents[k]
            {
                // Only within reach: the obstacles listed near the agent
                // depend on the index's cells, and a zero push would still
                // turn a -0.0 of the velocity into +0.0.
                if let Some(p) = r.push_within(z, o.center, o.radius) {
                    v += p;
                }
            }
            if let Some(range) = hide_reach {
                let reach = o.radius + range;
                if d2 < reach * reach {
                    let a2 = o.radius * o.radius;
                    s.hiders.push(HiderLanes::new(&Hider {
                        cx: o.center.re,
                        cy: o.center.im,
                        px,
                        py,
                        a2,
                        inside: d2 < a2,
                    }));
                }
            }
        }
        if inside && let Some(ev) = ev.as_deref_mut() {
            ev.inside.push(i);
        }
        if search {
            let (range2, heading) = match laws {
                Some(l) => (
                    // With retired agents hidden in the grid (infinitely
                    // far), finite, so that no range keeps them (a pair
                    // more than 1e154 apart, a blown-up state, is then
                    // out of range too).
                    if self.retired.is_some() {
                        (l.sensor_range * l.sensor_range).min(f64::MAX)
                    } else {
                        l.sensor_range * l.sensor_range
                    },
                    match l.view {
                        View::Front => neighbors::heading(v_flow),
                        View::All => None,
                    },
                ),
                None => (-1.0, None),
            };
            let kept = match (observer, laws, self.seen) {
                // Sensing with draws: the candidates within reach of the
                // noise, then each one as this agent senses it.
                (Some(o), Some(l), Some(seen)) => {
                    let loose = l.sensor_range + NOISE_REACH * seen.noise;
                    let loose2 = if self.retired.is_some() {
                        (loose * loose).min(f64::MAX)
                    } else {
                        loose * loose
                    };
                    // In front as sensed needs `d . h > -reach` as it is.
                    let front = heading.map(|h| (h, -NOISE_REACH * seen.noise));
                    let kept = self.scan::<true>(slot, i, x, y, loose2, front, s, ev);
                    self.perceive(kept, range2, heading, &o, &seen, s)
                }
                _ if random => self.scan::<true>(slot, i, x, y, range2, heading.map(|h| (h, 0.0)), s, ev),
                _ => self.scan::<false>(slot, i, x, y, range2, heading.map(|h| (h, 0.0)), s, ev),
            };
            if random {
                let kept = self.sight(x, y, kept, s);
                if let Some(u) = draw {
                    s.by_agent(self.grid.order(), kept);
                    *partner = random_partner::choose(&s.distances, u).map_or(NO_PARTNER, |m| s.partners[m]);
                }
            } else if let Some(l) = laws {
                v += self.sum(x, y, kept, &l.interaction, s);
            }
        }
        if random
            && let Some(l) = laws
            && *partner != NO_PARTNER
        {
            let m = *partner as usize;
            let mut q = Complex64::new(self.x[m], self.y[m]);
            if let (Some(o), Some(seen)) = (observer, self.seen) {
                q += seen.noise * o.noise(m as u32);
            }
            v += l.interaction.gazi_passino(z - q);
        }
        v
    }

    /// The clearance and the body hits of agent `i` at `(x, y)`.
    fn body_events(&self, i: u32, x: f64, y: f64, ev: &mut ChunkEvents) {
        let mut inside = false;
        for &k in self.index.near(Complex64::new(x, y)) {
            let o = &self.obstacles[k as usize];
            let (px, py) = (o.center.re - x, o.center.im - y);
            let d2 = px * px + py * py;
            // The arithmetic of the pass's own loop: the same numbers.
            let lim = ev.min_clearance + o.body;
            if !(lim <= 0.0) && !(d2 > lim * lim * (1.0 + 1e-12)) {
                let c = d2.sqrt() - o.body;
                if c < ev.min_clearance {
                    ev.min_clearance = c;
                }
            }
            inside |= d2 < o.body * o.body;
        }
        if inside {
            ev.inside.push(i);
        }
    }

    /// Sensing with draws (MODEL.md section 12): of the first `kept`
    /// candidates in `s` (offsets to where they are sensed before noise,
    /// with their slots), drops the missing ones, adds each one's noise,
    /// and keeps those then within `sqrt(range2)` and in front of
    /// `heading`, in order; returns how many.
    #[inline]
    fn perceive(&self, kept: usize, range2: f64, heading: Option<Complex64>, o: &Observer, seen: &Seen, s: &mut Scratch) -> usize {
        let order = self.grid.order();
        let (kdx, kdy, kd2, kk) = (&mut s.dx[..], &mut s.dy[..], &mut s.d2[..], &mut s.k[..]);
        let (h, ahead) = match heading {
            Some(h) => (h, 0.0),
            None => (Complex64::new(0.0, 0.0), f64::NEG_INFINITY),
        };
        let mut m = 0;
        // Without a branch per neighbour (which way each goes is a coin's
        // toss): every one is written at `m <= n`, and `m` moves on for
        // those kept.
        for n in 0..kept {
            let j = order[kk[n] as usize];
            let here = seen.dropout == 0.0 || !o.missing(j, seen.dropout_threshold);
            let (mut dx, mut dy) = (kdx[n], kdy[n]);
            if seen.noise > 0.0 {
                let z = o.noise(j);
                dx += seen.noise * z.re;
                dy += seen.noise * z.im;
            }
            let d2 = dx * dx + dy * dy;
            let keep = here & (d2 <= range2) & (dx * h.re + dy * h.im > ahead);
            (kdx[m], kdy[m], kd2[m], kk[m]) = (dx, dy, d2, kk[n]);
            m += usize::from(keep);
        }
        // The lanes past the last kept neighbour.
        kdx[m..m + LANES].fill(f64::NAN);
        kdy[m..m + LANES].fill(f64::NAN);
        kd2[m..m + LANES].fill(f64::NAN);
        m
    }

    /// Loop 1: every candidate of the grid around slot `slot` (agent `i` at
    /// `(x, y)`), four lanes at a time straight from the grid's rows (the
    /// lanes past a row's end and the agent's own lane are masked by their
    /// slots). Takes the closest pair
    /// and the close pairs into `ev`, and keeps the candidates within
    /// `sqrt(range2)` and in front of `heading` in `s`, in candidate order
    /// (with their slots if `SLOTS`); returns how many.
    #[inline]
    fn scan<const SLOTS: bool>(
        &self,
        slot: usize,
        i: u32,
        x: f64,
        y: f64,
        range2: f64,
        front: Option<(Complex64, f64)>,
        s: &mut Scratch,
        ev: Option<&mut ChunkEvents>,
    ) -> usize {
        let grid = self.grid;
        let (xs, ys) = (grid.padded_xs(), grid.padded_ys());
        // Agents come in cell order, and those of one cell share their rows
        // (not where the grid holds the others where they were sensed).
        if self.present.is_some() {
            // The agents in the cell order of where they were seen are
            // mostly in one cell where they are, too.
            let cell = grid.cell_at(x, y);
            if s.present_cell != Some(cell) {
                s.rows = grid.rows_of_cell(cell);
                s.present_cell = Some(cell);
            }
            s.cell = 0..0;
        } else if !s.cell.contains(&slot) {
            (s.rows, s.cell) = grid.rows_and_cell(x, y);
        }
        let rows = s.rows.clone();
        s.room(rows.iter().map(|r| r.len()).sum());
        let zero = f64x4::ZERO;
        let (xv, yv) = (f64x4::splat(x), f64x4::splat(y));
        // In front: (x_j - x_i) . h > ahead (0, or less where sensing may
        // move a neighbour); without a heading, 0 > -inf (all).
        let (ahead, hx, hy) = match front {
            Some((h, ahead)) => (f64x4::splat(ahead), f64x4::splat(h.re), f64x4::splat(h.im)),
            None => (f64x4::splat(f64::NEG_INFINITY), zero, zero),
        };
        let range2 = f64x4::splat(range2);
        let two_r2 = f64x4::splat(4.0 * self.agent_radius * self.agent_radius);
        let step = f64x4::splat(LANES as f64);
        let lane = f64x4::new([0.0, 1.0, 2.0, 3.0]);
        let mut best = f64x4::splat(f64::INFINITY);
        let mut close = zero;
        let mut m = 0;
        // Plain slices: their lengths and pointers stay in registers.
        let (kdx, kdy, kd2, kk) = (&mut s.dx[..], &mut s.dy[..], &mut s.d2[..], &mut s.k[..]);
        for r in &rows {
            // Each lane's slot minus the agent's, exact in f64 (and through
            // i64, one instruction): 0 marks the agent, and lanes at or past
            // the row's end are not candidates (they may hold the next
            // cells' agents, or the grid's NaN padding).
            let rel = |k: usize| (k as i64 - slot as i64) as f64;
            let mut off = f64x4::splat(rel(r.start)) + lane;
            let end = f64x4::splat(rel(r.end));
            let mut k = r.start;
            while k < r.end {
                let px = lanes(&xs[k..k + LANES]);
                let py = lanes(&ys[k..k + LANES]);
                let dx = px - xv;
                let dy = py - yv;
                let (d2, other) = pair_lanes(dx, dy, off, end, two_r2, &mut best, &mut close);
                let keep = other & d2.simd_le(range2) & (dx * hx + dy * hy).simd_gt(ahead);
                // The kept lanes moved to the front and written whole at
                // `m` (always: no branch to mispredict); the lanes after
                // them are overwritten next.
                let bits = keep.to_bitmask() as usize;
                let to_front = u32x8::new(TO_FRONT[bits]);
                kdx[m..m + LANES].copy_from_slice(&compress(dx, to_front));
                kdy[m..m + LANES].copy_from_slice(&compress(dy, to_front));
                if SLOTS {
                    kd2[m..m + LANES].copy_from_slice(&compress(d2, to_front));
                    let k = k as u32;
                    kk[m..m + LANES].copy_from_slice(&compress_slots([k, k + 1, k + 2, k + 3], to_front));
                }
                m += bits.count_ones() as usize;
                off += step;
                k += LANES;
            }
        }
        // The lanes past the last kept neighbour.
        kdx[m..m + LANES].fill(f64::NAN);
        kdy[m..m + LANES].fill(f64::NAN);
        if SLOTS {
            kd2[m..m + LANES].fill(f64::NAN);
        }
        if let Some(ev) = ev {
            let b = best.to_array();
            ev.min_pair = ev.min_pair.min(b[0].min(b[1]).min(b[2].min(b[3])).sqrt());
            if close.any() {
                self.close_pairs(i, x, y, &rows, ev);
            }
        }
        m
    }

    /// Loop 2 (all connectivities but random): the Gazi-Passino sum over
    /// the first `kept` neighbours in `s` that no obstacle of `s.hiders`
    /// hides from `(x, y)`, four lanes at a time.
    #[inline]
    fn sum(&self, x: f64, y: f64, kept: usize, g: &Interaction, s: &mut Scratch) -> Complex64 {
        let zero = f64x4::ZERO;
        let (xv, yv) = (f64x4::splat(x), f64x4::splat(y));
        let (k1, k2, k3) = (f64x4::splat(g.attraction), f64x4::splat(g.repulsion), f64x4::splat(g.spread));
        let (mut sx, mut sy) = (zero, zero);
        for m in (0..kept).step_by(LANES) {
            let dx = lanes(&s.dx[m..m + LANES]);
            let dy = lanes(&s.dy[m..m + LANES]);
            // As the scan computed it: the same bits.
            let d2 = dx * dx + dy * dy;
            // Not NaN: a kept lane.
            let mut keep = d2.simd_eq(d2);
            for h in &s.hiders {
                keep &= !h.blocks(xv, yv, dx, dy, d2);
            }
            // g(x_i - x_j) = (x_j - x_i) (k1 - k2 exp(-d^2 / k3)).
            let w = k1 - k2 * ((-d2) / k3).exp();
            sx += keep.select(dx * w, zero);
            sy += keep.select(dy * w, zero);
        }
        let (a, b) = (sx.to_array(), sy.to_array());
        Complex64::new((a[0] + a[1]) + (a[2] + a[3]), (b[0] + b[1]) + (b[2] + b[3]))
    }

    /// Random connectivity: drops the first `kept` neighbours in `s` that
    /// one of `s.hiders` hides from `(x, y)` (paper section 5.2), keeping
    /// the order, four lanes at a time; returns how many are left.
    #[inline]
    fn sight(&self, x: f64, y: f64, kept: usize, s: &mut Scratch) -> usize {
        if s.hiders.is_empty() {
            return kept;
        }
        let (xv, yv) = (f64x4::splat(x), f64x4::splat(y));
        let (kdx, kdy, kd2, kk) = (&mut s.dx[..], &mut s.dy[..], &mut s.d2[..], &mut s.k[..]);
        let mut m = 0;
        for n in (0..kept).step_by(LANES) {
            let dx = lanes(&kdx[n..n + LANES]);
            let dy = lanes(&kdy[n..n + LANES]);
            let d2 = lanes(&kd2[n..n + LANES]);
            let k: [u32; LANES] = kk[n..n + LANES].try_into().expect("four lanes");
            // Not NaN: a kept lane.
            let mut keep = d2.simd_eq(d2);
            for h in &s.hiders {
                keep &= !h.blocks(xv, yv, dx, dy, d2);
            }
            // The seen lanes moved to the front and written at `m <= n`:
            // over this group or the ones before it, already read.
            let bits = keep.to_bitmask() as usize;
            let to_front = u32x8::new(TO_FRONT[bits]);
            kdx[m..m + LANES].copy_from_slice(&compress(dx, to_front));
            kdy[m..m + LANES].copy_from_slice(&compress(dy, to_front));
            kd2[m..m + LANES].copy_from_slice(&compress(d2, to_front));
            kk[m..m + LANES].copy_from_slice(&compress_slots(k, to_front));
            m += bits.count_ones() as usize;
        }
        m
    }

    /// Where the grid holds the others where they were sensed (a delay):
    /// the closest pair and the close pairs of the agent in slot `slot`
    /// among the grid's candidates around where it is, at their present
    /// positions (cell order, padded like the grid's; a retired agent's
    /// infinitely far), with the arithmetic of [`scan`](Self::scan).
    /// `last` keeps the rows of the last agent's cell.
    fn pairs_now(&self, slot: usize, last: &mut Option<((usize, usize), Rows)>, ev: &mut ChunkEvents) {
        let Some(now) = self.present else { return };
        let i = self.grid.order()[slot];
        if self.retired.is_some_and(|r| r[i as usize]) {
            return;
        }
        let (x, y) = (now.0[slot], now.1[slot]);
        let cell = self.grid.cell_at(x, y);
        let rows = match last {
            Some((c, rows)) if *c == cell => rows.clone(),
            _ => {
                let rows = self.grid.rows_of_cell(cell);
                *last = Some((cell, rows.clone()));
                rows
            }
        };
        let zero = f64x4::ZERO;
        let (xv, yv) = (f64x4::splat(x), f64x4::splat(y));
        let two_r2 = f64x4::splat(4.0 * self.agent_radius * self.agent_radius);
        let step = f64x4::splat(LANES as f64);
        let lane = f64x4::new([0.0, 1.0, 2.0, 3.0]);
        let mut best = f64x4::splat(f64::INFINITY);
        let mut close = zero;
        for r in &rows {
            let rel = |k: usize| (k as i64 - slot as i64) as f64;
            let mut off = f64x4::splat(rel(r.start)) + lane;
            let end = f64x4::splat(rel(r.end));
            let mut k = r.start;
            while k < r.end {
                let dx = lanes(&now.0[k..k + LANES]) - xv;
                let dy = lanes(&now.1[k..k + LANES]) - yv;
                pair_lanes(dx, dy, off, end, two_r2, &mut best, &mut close);
                off += step;
                k += LANES;
            }
        }
        let b = best.to_array();
        ev.min_pair = ev.min_pair.min(b[0].min(b[1]).min(b[2].min(b[3])).sqrt());
        if close.any() {
            self.close_pairs_at(i, x, y, &rows, now, ev);
        }
    }

    /// The pairs `(i, j)`, `j > i`, closer than twice the agent radius
    /// (rare: a second look at the candidates, in candidate order).
    #[cold]
    fn close_pairs(&self, i: u32, x: f64, y: f64, rows: &[Range<usize>], ev: &mut ChunkEvents) {
        self.close_pairs_at(i, x, y, rows, (self.grid.xs(), self.grid.ys()), ev);
    }

    /// [`close_pairs`](Self::close_pairs) at `xs, ys` (cell order).
    #[cold]
    fn close_pairs_at(&self, i: u32, x: f64, y: f64, rows: &[Range<usize>], (xs, ys): (&[f64], &[f64]), ev: &mut ChunkEvents) {
        let two_r2 = 4.0 * self.agent_radius * self.agent_radius;
        let index = self.grid.order();
        for r in rows {
            for k in r.clone() {
                let (dx, dy) = (xs[k] - x, ys[k] - y);
                let j = index[k];
                if j > i && dx * dx + dy * dy < two_r2 {
                    ev.pairs.push((i, j));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flow::Obstacle;
    use crate::swarm::line_of_sight;

    use crate::testing::uniforms as rng;

    /// The lane test of a hider agrees with
    /// `line_of_sight::blocks` on random segments, grazing ones among them.
    #[test]
    fn hiders_decide_like_line_of_sight() {
        let mut r = rng(17);
        let mut grazing = 0;
        for _ in 0..200_000 {
            let o = Obstacle::new(Complex64::new(40.0 * r() - 20.0, 40.0 * r() - 20.0), 0.2 + 2.0 * r());
            let (x, y) = (40.0 * r() - 20.0, 40.0 * r() - 20.0);
            // Some segments end on or near the circle, some pass it at a hair.
            let q = if r() < 0.3 {
                let th = std::f64::consts::TAU * r();
                o.center + Complex64::from_polar(o.radius * (1.0 + 1e-12 * (r() - 0.5)), th)
            } else {
                Complex64::new(x + 8.0 * r() - 4.0, y + 8.0 * r() - 4.0)
            };
            let z = Complex64::new(x, y);
            let want = line_of_sight::blocks(&o, z, q);
            let (dx, dy) = (q.re - x, q.im - y);
            let d2 = dx * dx + dy * dy;
            let (px, py) = (o.center.re - x, o.center.im - y);
            let a2 = o.radius * o.radius;
            let h = Hider {
                cx: o.center.re,
                cy: o.center.im,
                px,
                py,
                a2,
                inside: px * px + py * py < a2,
            };
            let lane = HiderLanes::new(&h).blocks(
                f64x4::splat(x),
                f64x4::splat(y),
                f64x4::splat(dx),
                f64x4::splat(dy),
                f64x4::splat(d2),
            );
            assert_eq!(lane.to_bitmask() == 0b1111, want, "{o:?} from {z} to {q} (lanes)");
            grazing += usize::from((crate::geometry::segment_point_distance(z, q, o.center) - o.radius).abs() < 1e-9);
        }
        assert!(grazing > 100, "only {grazing} grazing segments");
    }

    /// `wide`'s exponential, as the Gaussian uses it, is within 2 ulp of the
    /// C library's where the result is a normal number.
    #[test]
    fn lane_exp_is_within_two_ulp() {
        let mut r = rng(3);
        for k in 0..100_000 {
            let x = if k % 2 == 0 { -60.0 * r() } else { -708.0 * r() };
            let got = f64x4::splat(x).exp().to_array()[0];
            let want = x.exp();
            let ulps = (got.to_bits() as i64 - want.to_bits() as i64).unsigned_abs();
            assert!(ulps <= 2, "exp({x}) = {got:e}, libm {want:e}: {ulps} ulp");
        }
    }
}
