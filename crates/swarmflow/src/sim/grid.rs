//! The neighbour grid: a uniform grid rebuilt every step (cell = sensor
//! range), filled by a counting sort, with the agents' positions copied in
//! cell order so that the candidates of a cell are contiguous in memory.
//! Cells are half the search radius and a query visits the 5 x 5 cells
//! around an agent (a tighter cover of the search disk than 3 x 3 cells of
//! the full radius: about 40% fewer candidates): every agent within the
//! search radius is found, in O(1) per agent at constant density.

use super::metrics::DisjointSets;
use rayon::prelude::*;
use std::ops::Range;

/// NaN entries after the positions, so that a query can read a whole group
/// of lanes from any slot.
pub const PAD: usize = 4;

/// Below this many agents the grid is built on one thread.
const PARALLEL_MIN: usize = 32_768;

/// Agents per parallel task of the build.
const CHUNK: usize = 4096;

/// Bands, and blocks of agents, of the parallel counting sort: a few per
/// thread, for balance, but no more than there are build chunks (the sort's
/// bookkeeping grows with their product).
fn sort_parts(n: usize) -> usize {
    (4 * rayon::current_num_threads()).min(n.div_ceil(CHUNK)).max(1)
}

/// The slots a query reads: one contiguous range per row of cells.
pub type Rows = [Range<usize>; 2 * REACH + 1];

/// Cells a query reaches on each side.
const REACH: usize = 2;

/// The grid. Reused between steps: building it allocates only when the
/// swarm grows.
#[derive(Debug, Clone, Default)]
pub struct NeighborGrid {
    cell: f64,
    search: f64,
    inv_cell: f64,
    min_x: f64,
    min_y: f64,
    nx: usize,
    ny: usize,
    /// `start[c]..start[c + 1]` indexes the agents of cell `c`.
    start: Vec<u32>,
    /// Agent index of each slot, in cell order.
    pub(crate) index: Vec<u32>,
    /// Positions in cell order.
    pub(crate) xs: Vec<f64>,
    /// Positions in cell order.
    pub(crate) ys: Vec<f64>,
    /// Slot of each agent (the inverse of `index`).
    slot_of: Vec<u32>,
    cell_of: Vec<u32>,
    fill: Vec<u32>,
    /// The parallel sort's space: the band of each agent (bands of a power
    /// of two rows of cells), the start of each (block, band) run and of
    /// each band, the agents by band, each agent's place there and the slot
    /// of each place.
    band_of: Vec<u32>,
    run_start: Vec<u32>,
    band_start: Vec<u32>,
    by_band: Vec<u32>,
    band_pos: Vec<u32>,
    slot_by_pos: Vec<u32>,
    /// What its caller named the last build (with [`set_key`](Self::set_key)):
    /// cleared by every build and [`hide`](Self::hide), so that a grid
    /// with a key is the one built for it.
    key: Option<GridKey>,
}

/// A caller's name for the input of a build: the same key, the same grid.
pub type GridKey = [u64; 5];

impl NeighborGrid {
    /// Rebuilds the grid over `xs, ys` so that every agent within `radius`
    /// of a query point is a candidate. An infinite `radius` makes one cell
    /// holding every agent; a NaN `radius` picks one from the density (about
    /// four agents per search disk), for callers that only need the closest
    /// pairs.
    ///
    /// # Panics
    ///
    /// If `xs` and `ys` differ in length.
    pub fn build(&mut self, xs: &[f64], ys: &[f64], radius: f64) {
        self.build_at_least(xs, ys, radius, 0.0);
    }

    /// [`NeighborGrid::build`]; a NaN `radius` (one from the density) is at
    /// least `at_least` (for the closest pairs within a collision distance).
    pub fn build_at_least(&mut self, xs: &[f64], ys: &[f64], radius: f64, at_least: f64) {
        assert_eq!(xs.len(), ys.len(), "one y for each x");
        self.key = None;
        let n = xs.len();
        let parallel = n >= PARALLEL_MIN && rayon::current_num_threads() > 1;
        let bounds = |xs: &[f64], ys: &[f64]| {
            let mut b = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
            for (&x, &y) in xs.iter().zip(ys) {
                b = (b.0.min(x), b.1.min(y), b.2.max(x), b.3.max(y));
            }
            b
        };
        // Minima and maxima are exact: the same in any order (up to the
        // sign of a zero, which moves no agent to another cell).
        let (lx, ly, hx, hy) = if parallel {
            xs.par_chunks(CHUNK).zip(ys.par_chunks(CHUNK)).map(|(x, y)| bounds(x, y)).reduce(
                || (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY),
                |a, b| (a.0.min(b.0), a.1.min(b.1), a.2.max(b.2), a.3.max(b.3)),
            )
        } else {
            bounds(xs, ys)
        };
        let (w, h) = ((hx - lx).max(0.0), (hy - ly).max(0.0));
        let radius = if radius.is_nan() {
            let a = (w * h).max(w * w).max(h * h);
            if n > 1 && a > 0.0 {
                (2.0 * (a / n as f64).sqrt()).max(at_least)
            } else {
                f64::INFINITY
            }
        } else {
            radius
        };
        let mut c = radius / REACH as f64;
        let max_cells = (2 * n + 16) as f64;
        if !(c.is_finite() && c > 0.0 && w.is_finite() && h.is_finite()) {
            c = f64::INFINITY;
        } else {
            // Bound memory for sparse, spread-out swarms: larger cells are
            // still correct, only slower.
            while ((w / c).floor() + 1.0) * ((h / c).floor() + 1.0) > max_cells {
                c *= 2.0;
            }
        }
        let (nx, ny) = if c.is_finite() {
            ((w / c).floor() as usize + 1, (h / c).floor() as usize + 1)
        } else {
            (1, 1)
        };
        self.cell = c;
        self.search = c * REACH as f64;
        self.inv_cell = if c.is_finite() { 1.0 / c } else { 0.0 };
        self.min_x = if lx.is_finite() { lx } else { 0.0 };
        self.min_y = if ly.is_finite() { ly } else { 0.0 };
        self.nx = nx;
        self.ny = ny;
        let cells = nx * ny;
        // Every entry is written by the sort (no clearing here: a serial
        // pass over every cell and slot).
        self.start.resize(cells + 1, 0);
        self.cell_of.resize(n, 0);
        self.index.resize(n, 0);
        self.slot_of.resize(n, 0);
        // NaN past the end, so that a query may read whole lane groups (the
        // slots before it are all written by the sort).
        self.xs.truncate(n);
        self.ys.truncate(n);
        self.xs.resize(n + PAD, f64::NAN);
        self.ys.resize(n + PAD, f64::NAN);
        if parallel {
            self.sort_in_parallel(xs, ys);
        } else {
            self.sort(xs, ys);
        }
    }

    /// The cell of each agent and the stable counting sort of the agents by
    /// cell (each cell lists its agents in increasing index), on one thread.
    fn sort(&mut self, xs: &[f64], ys: &[f64]) {
        let cells = self.nx * self.ny;
        for i in 0..xs.len() {
            self.cell_of[i] = self.cell_index(xs[i], ys[i]) as u32;
        }
        self.start.fill(0);
        for &c in &self.cell_of {
            self.start[c as usize + 1] += 1;
        }
        for k in 1..self.start.len() {
            self.start[k] += self.start[k - 1];
        }
        self.fill.clear();
        self.fill.extend_from_slice(&self.start[..cells]);
        for i in 0..xs.len() {
            let c = self.cell_of[i] as usize;
            let slot = self.fill[c] as usize;
            self.fill[c] += 1;
            self.index[slot] = i as u32;
            self.slot_of[i] = slot as u32;
            self.xs[slot] = xs[i];
            self.ys[slot] = ys[i];
        }
    }

    /// The same sort on every core, in two stable passes, so that no two
    /// threads write into the same stretch of memory (a single pass split
    /// by agents would have the threads interleave their slots within each
    /// cell: measured slower than one thread):
    ///
    /// 1. the agents are distributed into bands of rows of cells, block by
    ///    block of agents (few bands: each block writes a few long runs);
    /// 2. each band, on its own, is sorted into its cells, which are a
    ///    contiguous range of the cell order, as [`Self::sort`] does.
    ///
    /// A stable sort has one result, so this one is [`Self::sort`]'s,
    /// whatever the number of bands and blocks (tested).
    fn sort_in_parallel(&mut self, xs: &[f64], ys: &[f64]) {
        let n = xs.len();
        let (nx, ny) = (self.nx, self.ny);
        let cells = nx * ny;
        let parts = sort_parts(n);
        // Bands of 2^shift rows of cells: no more than `parts`.
        let mut shift = 0;
        while ny.div_ceil(1 << shift) > parts {
            shift += 1;
        }
        let band_cells = nx << shift;
        let bands = cells.div_ceil(band_cells);
        let block = n.div_ceil(parts).max(1);
        let blocks = n.div_ceil(block);
        // 0. The cell and the band of each agent.
        let (mut cell_of, mut band_of) = (std::mem::take(&mut self.cell_of), std::mem::take(&mut self.band_of));
        band_of.resize(n, 0);
        cell_of
            .par_chunks_mut(CHUNK)
            .zip(band_of.par_chunks_mut(CHUNK))
            .zip(xs.par_chunks(CHUNK).zip(ys.par_chunks(CHUNK)))
            .for_each(|((c, band), (x, y))| {
                for (((c, band), &x), &y) in c.iter_mut().zip(band).zip(x).zip(y) {
                    let (i, j) = self.cell_coords(x, y);
                    *c = (j * nx + i) as u32;
                    *band = (j >> shift) as u32;
                }
            });
        (self.cell_of, self.band_of) = (cell_of, band_of);
        let (cell_of, band_of) = (&self.cell_of, &self.band_of);
        // 1a. Agents per (block, band).
        let run_start = &mut self.run_start;
        run_start.clear();
        run_start.resize(blocks * bands, 0);
        run_start
            .par_chunks_mut(bands)
            .zip(band_of.par_chunks(block))
            .for_each(|(count, band_of)| {
                for &band in band_of {
                    count[band as usize] += 1;
                }
            });
        // 1b. Where each (block, band) run starts: band by band, and block
        // by block within a band (the stable order).
        let band_start = &mut self.band_start;
        band_start.clear();
        band_start.resize(bands + 1, 0);
        let mut at = 0u32;
        for band in 0..bands {
            band_start[band] = at;
            for b in 0..blocks {
                let count = run_start[b * bands + band];
                run_start[b * bands + band] = at;
                at += count;
            }
        }
        band_start[bands] = at;
        let (run_start, band_start) = (&*run_start, &*band_start);
        // 1c. Each block writes its agents into its runs of `by_band`, and
        // where it put each of them into `band_pos`.
        self.by_band.resize(n, 0);
        self.band_pos.resize(n, 0);
        let mut runs: Vec<Vec<&mut [u32]>> = (0..blocks).map(|_| Vec::with_capacity(bands)).collect();
        let mut rest = &mut self.by_band[..];
        for band in 0..bands {
            for (b, block_runs) in runs.iter_mut().enumerate() {
                let end = if b + 1 < blocks {
                    run_start[(b + 1) * bands + band]
                } else {
                    band_start[band + 1]
                };
                let (run, tail) = std::mem::take(&mut rest).split_at_mut((end - run_start[b * bands + band]) as usize);
                block_runs.push(run);
                rest = tail;
            }
        }
        runs.into_par_iter()
            .zip(band_of.par_chunks(block).zip(self.band_pos.par_chunks_mut(block)))
            .enumerate()
            .for_each(|(b, (mut runs, (band_of, pos)))| {
                let mut used = vec![0u32; bands];
                for (k, (&band, pos)) in band_of.iter().zip(pos).enumerate() {
                    let band = band as usize;
                    let u = used[band];
                    runs[band][u as usize] = (b * block + k) as u32;
                    *pos = run_start[b * bands + band] + u;
                    used[band] = u + 1;
                }
            });
        // 2. Each band into its cells: the start of each cell, the agent of
        // each slot, and the slot of each agent in `by_band`'s order.
        self.fill.resize(cells, 0);
        self.slot_by_pos.resize(n, 0);
        let mut bands_work = Vec::with_capacity(bands);
        let (mut start, mut fill) = (&mut self.start[..cells], &mut self.fill[..]);
        let (mut index, mut slot_by_pos, mut agents) = (&mut self.index[..], &mut self.slot_by_pos[..], &self.by_band[..]);
        for band in 0..bands {
            let nc = band_cells.min(cells - band * band_cells);
            let na = (band_start[band + 1] - band_start[band]) as usize;
            let (s, s_rest) = std::mem::take(&mut start).split_at_mut(nc);
            let (f, f_rest) = std::mem::take(&mut fill).split_at_mut(nc);
            let (ix, ix_rest) = std::mem::take(&mut index).split_at_mut(na);
            let (sp, sp_rest) = std::mem::take(&mut slot_by_pos).split_at_mut(na);
            let (ag, ag_rest) = agents.split_at(na);
            (start, fill, index, slot_by_pos, agents) = (s_rest, f_rest, ix_rest, sp_rest, ag_rest);
            bands_work.push((band, s, f, ix, sp, ag));
        }
        bands_work
            .into_par_iter()
            .for_each(|(band, start, fill, index, slot_by_pos, agents)| {
                let (c0, s0) = (band * band_cells, band_start[band]);
                start.fill(0);
                for &i in agents {
                    start[cell_of[i as usize] as usize - c0] += 1;
                }
                let mut at = s0;
                for v in start.iter_mut() {
                    let count = *v;
                    *v = at;
                    at += count;
                }
                fill.copy_from_slice(start);
                for (&i, slot) in agents.iter().zip(slot_by_pos.iter_mut()) {
                    let c = cell_of[i as usize] as usize - c0;
                    *slot = fill[c];
                    fill[c] += 1;
                    index[(*slot - s0) as usize] = i;
                }
            });
        self.start[cells] = n as u32;
        // 3. The slot of each agent, and the positions in cell order.
        let slot_by_pos = &self.slot_by_pos;
        self.slot_of
            .par_chunks_mut(CHUNK)
            .zip(self.band_pos.par_chunks(CHUNK))
            .for_each(|(out, pos)| {
                for (o, &p) in out.iter_mut().zip(pos) {
                    *o = slot_by_pos[p as usize];
                }
            });
        let index = &self.index;
        self.xs[..n]
            .par_chunks_mut(CHUNK)
            .zip(self.ys[..n].par_chunks_mut(CHUNK))
            .zip(index.par_chunks(CHUNK))
            .for_each(|((px, py), index)| {
                for ((px, py), &i) in px.iter_mut().zip(py.iter_mut()).zip(index) {
                    *px = xs[i as usize];
                    *py = ys[i as usize];
                }
            });
    }

    #[inline]
    fn cell_coords(&self, x: f64, y: f64) -> (usize, usize) {
        let fi = ((x - self.min_x) * self.inv_cell).max(0.0);
        let fj = ((y - self.min_y) * self.inv_cell).max(0.0);
        // Through i64 (one instruction; f64 to u64 is several): both are
        // >= 0, and the cast saturates at infinity.
        let i = (fi as i64 as usize).min(self.nx - 1);
        let j = (fj as i64 as usize).min(self.ny - 1);
        (i, j)
    }

    #[inline]
    fn cell_index(&self, x: f64, y: f64) -> usize {
        let (i, j) = self.cell_coords(x, y);
        j * self.nx + i
    }

    /// The radius within which every agent is a candidate (at least the one
    /// asked for).
    pub fn search_radius(&self) -> f64 {
        self.search
    }

    /// Takes the agents marked in `gone` out of every query: their slots
    /// keep their cells but read as infinitely far (no distance to them
    /// is finite, so no search radius keeps them and no closest pair is
    /// theirs). Their own slots must not be queried from.
    pub fn hide(&mut self, gone: &[bool]) {
        self.key = None;
        for (i, _) in gone.iter().enumerate().filter(|g| *g.1) {
            let k = self.slot_of[i] as usize;
            self.xs[k] = f64::INFINITY;
            self.ys[k] = f64::INFINITY;
        }
    }

    /// Names the grid as it is now (until the next build or hide).
    pub fn set_key(&mut self, key: GridKey) {
        self.key = Some(key);
    }

    /// The name given to the grid as it is, if any.
    pub fn key(&self) -> Option<GridKey> {
        self.key
    }

    /// Slot `k` of the cell order: `(agent, x, y)`.
    #[inline]
    pub fn slot(&self, k: usize) -> (u32, f64, f64) {
        (self.index[k], self.xs[k], self.ys[k])
    }

    /// The agents in cell order (slot to agent).
    pub fn order(&self) -> &[u32] {
        &self.index
    }

    /// The slot of each agent (agent to slot).
    pub fn slots(&self) -> &[u32] {
        &self.slot_of
    }

    /// Positions in cell order.
    #[inline]
    pub fn xs(&self) -> &[f64] {
        &self.xs[..self.index.len()]
    }

    /// Positions in cell order.
    #[inline]
    pub fn ys(&self) -> &[f64] {
        &self.ys[..self.index.len()]
    }

    /// Positions in cell order, followed by [`PAD`] NaN.
    #[inline]
    pub fn padded_xs(&self) -> &[f64] {
        &self.xs
    }

    /// Positions in cell order, followed by [`PAD`] NaN.
    #[inline]
    pub fn padded_ys(&self) -> &[f64] {
        &self.ys
    }

    /// The slots of the 5 x 5 cells around `(x, y)`, as one contiguous
    /// range per row of cells (empty ranges past the grid's edge): every
    /// agent within the search radius, and some farther.
    #[inline]
    pub fn rows(&self, x: f64, y: f64) -> Rows {
        self.rows_and_cell(x, y).0
    }

    /// [`rows`](Self::rows), and the slots of the cell of `(x, y)` itself
    /// (every agent there has the same rows).
    #[inline]
    pub fn rows_and_cell(&self, x: f64, y: f64) -> (Rows, Range<usize>) {
        let (i, j) = self.cell_coords(x, y);
        let c = j * self.nx + i;
        let cell = self.start[c] as usize..self.start[c + 1] as usize;
        (self.rows_around(i, j), cell)
    }

    /// The cell that `(x, y)` falls in, as `(column, row)`: every point of
    /// one cell has the same [`rows`](Self::rows)
    /// ([`rows_of_cell`](Self::rows_of_cell)).
    #[inline]
    pub fn cell_at(&self, x: f64, y: f64) -> (usize, usize) {
        self.cell_coords(x, y)
    }

    /// The [`rows`](Self::rows) of the points of cell `(column, row)`.
    #[inline]
    pub fn rows_of_cell(&self, (i, j): (usize, usize)) -> Rows {
        self.rows_around(i, j)
    }

    #[inline]
    fn rows_around(&self, i: usize, j: usize) -> Rows {
        let j0 = j.saturating_sub(REACH);
        let j1 = (j + REACH).min(self.ny - 1);
        let i0 = i.saturating_sub(REACH);
        let i1 = (i + REACH).min(self.nx - 1);
        let mut rows = [0..0, 0..0, 0..0, 0..0, 0..0];
        for (r, cj) in rows.iter_mut().zip(j0..=j1) {
            // Cells i0..=i1 of a row are contiguous.
            let row = cj * self.nx;
            *r = self.start[row + i0] as usize..self.start[row + i1 + 1] as usize;
        }
        rows
    }

    /// The number of connected components of the graph that links agents
    /// at most `range` apart, for a grid built with a search radius of at
    /// least `range`.
    ///
    /// When a cell's diagonal is within `range` (the usual half-range
    /// cells), the agents of a cell are all linked, so the sets are of
    /// cells: two neighbouring cells are joined by the first linked pair
    /// found, and not looked at once they are in one set.
    pub fn components(&self, range: f64) -> usize {
        let n = self.index.len();
        if n == 0 {
            return 0;
        }
        let r2 = range * range;
        let linked = |a: usize, b: usize| {
            let (dx, dy) = (self.xs[a] - self.xs[b], self.ys[a] - self.ys[b]);
            dx * dx + dy * dy <= r2
        };
        if !(self.cell * std::f64::consts::SQRT_2 <= range) {
            // Agent by agent, in cell order.
            let mut sets = DisjointSets::new(n);
            for a in 0..n {
                for r in self.rows(self.xs[a], self.ys[a]) {
                    for b in r.filter(|&b| b > a) {
                        if linked(a, b) {
                            sets.union(a as u32, b as u32);
                        }
                    }
                }
            }
            return sets.count();
        }
        let cells = self.nx * self.ny;
        let mut sets = DisjointSets::new(cells);
        let cell = |c: usize| self.start[c] as usize..self.start[c + 1] as usize;
        for c in 0..cells {
            let here = cell(c);
            if here.is_empty() {
                continue;
            }
            let (ci, cj) = (c % self.nx, c / self.nx);
            // The stencil's cells after this one (the rest see it from theirs).
            for dj in 0..=REACH {
                let j = cj + dj;
                if j >= self.ny {
                    break;
                }
                let i0 = if dj == 0 { ci + 1 } else { ci.saturating_sub(REACH) };
                for i in i0..=(ci + REACH).min(self.nx - 1) {
                    let d = j * self.nx + i;
                    let there = cell(d);
                    if there.is_empty() || sets.find(c as u32) == sets.find(d as u32) {
                        continue;
                    }
                    if here.clone().any(|a| there.clone().any(|b| linked(a, b))) {
                        sets.union(c as u32, d as u32);
                    }
                }
            }
        }
        (0..cells)
            .filter(|&c| !cell(c).is_empty() && sets.find(c as u32) == c as u32)
            .count()
    }

    /// Calls `f(j, xj, yj)` for every agent in the 5 x 5 cells around
    /// `(x, y)`: every agent within the search radius, and some farther.
    #[inline]
    pub fn for_each_candidate(&self, x: f64, y: f64, mut f: impl FnMut(u32, f64, f64)) {
        for r in self.rows(x, y) {
            for k in r {
                f(self.index[k], self.xs[k], self.ys[k]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_every_pair_within_the_cell_size() {
        let n = 500;
        let mut s = 12345u64;
        let mut r = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let xs: Vec<f64> = (0..n).map(|_| 20.0 * r()).collect();
        let ys: Vec<f64> = (0..n).map(|_| 10.0 * r()).collect();
        let mut g = NeighborGrid::default();
        for &cell in &[0.7, 3.0, f64::INFINITY] {
            g.build(&xs, &ys, cell);
            assert!(g.search_radius() >= cell);
            for i in 0..n {
                let mut found = vec![false; n];
                g.for_each_candidate(xs[i], ys[i], |j, _, _| found[j as usize] = true);
                for j in 0..n {
                    let d = ((xs[i] - xs[j]).powi(2) + (ys[i] - ys[j]).powi(2)).sqrt();
                    if d <= cell {
                        assert!(found[j], "pair {i} {j} at {d} missed with cell {cell}");
                    }
                }
            }
        }
    }

    #[test]
    fn components_match_brute_force() {
        let mut r = crate::testing::uniforms(99);
        // Dense and sparse fields, and a few far-flung agents that make the
        // grid coarsen its cells (the agent-by-agent path).
        for &(n, side, range, outliers) in &[(400, 30.0, 1.5, 0), (400, 60.0, 2.0, 0), (300, 20.0, 1.0, 3), (50, 10.0, 0.8, 0)] {
            let mut xs: Vec<f64> = (0..n).map(|_| side * r()).collect();
            let mut ys: Vec<f64> = (0..n).map(|_| side * r()).collect();
            for k in 0..outliers {
                xs.push(1e5 * (k + 1) as f64);
                ys.push(-3e4 * k as f64);
            }
            let m = xs.len();
            let mut sets = DisjointSets::new(m);
            for i in 0..m {
                for j in i + 1..m {
                    if (xs[i] - xs[j]).powi(2) + (ys[i] - ys[j]).powi(2) <= range * range {
                        sets.union(i as u32, j as u32);
                    }
                }
            }
            let want = sets.count();
            let mut g = NeighborGrid::default();
            g.build(&xs, &ys, range);
            assert_eq!(g.components(range), want, "n {n} side {side} range {range} outliers {outliers}");
        }
    }

    /// A key names only the grid it was given to: any build or hide after
    /// it forgets it.
    #[test]
    fn a_build_or_a_hide_forgets_the_key() {
        let (xs, ys) = (vec![0.0, 1.0, 2.0], vec![0.0, 0.5, 1.0]);
        let mut g = NeighborGrid::default();
        g.build(&xs, &ys, 1.0);
        assert_eq!(g.key(), None);
        g.set_key([1, 2, 3, 4, 5]);
        assert_eq!(g.key(), Some([1, 2, 3, 4, 5]));
        g.build(&xs, &ys, 1.0);
        assert_eq!(g.key(), None);
        g.set_key([1, 2, 3, 4, 5]);
        g.hide(&[false, true, false]);
        assert_eq!(g.key(), None);
    }

    #[test]
    fn the_parallel_build_is_the_serial_one() {
        let n = 3 * PARALLEL_MIN;
        let mut r = crate::testing::uniforms(7);
        // Clumped (cells hold agents of every block, some bands none),
        // spread, and all on one row of cells.
        let clumped: (Vec<f64>, Vec<f64>) = (
            (0..n).map(|_| 200.0 * r() * r()).collect(),
            (0..n).map(|_| 150.0 * r() * r() * r()).collect(),
        );
        let spread: (Vec<f64>, Vec<f64>) = ((0..n).map(|_| 400.0 * r()).collect(), (0..n).map(|_| 300.0 * r()).collect());
        let line: (Vec<f64>, Vec<f64>) = ((0..n).map(|_| 5000.0 * r()).collect(), (0..n).map(|_| r()).collect());
        for (name, (xs, ys)) in [("clumped", clumped), ("spread", spread), ("line", line)] {
            let build = |threads: usize| {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                pool.install(|| {
                    let mut g = NeighborGrid::default();
                    g.build(&xs, &ys, 3.0);
                    // Built twice: the second reuses the first's space.
                    g.build(&xs, &ys, 3.0);
                    g
                })
            };
            let one = build(1);
            for (k, &i) in one.index.iter().enumerate() {
                assert_eq!(one.slot_of[i as usize] as usize, k);
            }
            for threads in [2, 3, 4, 7] {
                let many = build(threads);
                assert_eq!(one.start, many.start, "{name}, {threads} threads");
                assert_eq!(one.index, many.index, "{name}, {threads} threads");
                assert_eq!(one.slot_of, many.slot_of, "{name}, {threads} threads");
                assert!(one.xs.iter().zip(&many.xs).all(|(a, b)| a.to_bits() == b.to_bits()));
                assert!(one.ys.iter().zip(&many.ys).all(|(a, b)| a.to_bits() == b.to_bits()));
            }
        }
    }
}
