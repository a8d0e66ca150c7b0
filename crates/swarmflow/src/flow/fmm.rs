//! A fast multipole method for the fields of many circles (Greengard and
//! Rokhlin's, in the form of a dual-tree traversal).
//!
//! Each obstacle `j` adds to `w'` a function `g_j(z)` analytic outside its
//! disk and zero at infinity (its image of the free stream, its vortex, its
//! translating-cylinder term, its Laurent corrections). [`Tree`] sorts the
//! obstacles into a quadtree and [`Tree::expand`] turns the `g_j` into
//!
//! - a multipole expansion per cell, `sum_{m>=1} M_m (rho / (z - c))^m`,
//!   valid outside the disk of radius `source_radius` about the centre `c`
//!   that holds every obstacle of the cell (`rho = 1.5 source_radius`, so
//!   that the coefficients are of one size);
//! - a local expansion per cell, `sum_{l>=0} L_l ((z - c) / tau)^l` with
//!   `tau = target_radius`, of every obstacle far enough from the cell.
//!
//! A leaf's multipole comes from sampling its obstacles' `g_j` on a circle
//! and a discrete Fourier transform (so any `g_j` will do, sinks' images
//! included); parents' multipoles from their children's (M2M), locals from
//! multipoles of well-separated cells (M2L: `target_radius + source_radius
//! < THETA` times the distance of the centres) and from the parent's local
//! (L2L). At a point, `sum_j g_j(z)` is the local expansion of the leaf that
//! holds it plus the obstacles of the leaves too near it, which the caller
//! sums directly: O(1) work in the number of obstacles. For evaluations at
//! many points ([`Tree::expand_for_points`]), leaves with many near
//! obstacles have target-only fine cells below them, whose local
//! expansions take in the near obstacles far enough from them (see
//! [`FINE_NEAR`]). The `g_j` are given from the offset `z - b_j`, so that
//! sampling them about their centres is exact at any distance from the
//! origin.
//!
//! With `THETA = 0.5` every expansion's ratio is at most 1/2, and `ORDER`
//! terms leave `2^-ORDER` of the far field: about 3.6e-15 of it.
//!
//! Every coefficient is computed by one thread from inputs fixed before it
//! (cells of one level in parallel, each from its own list in a fixed
//! order), so the expansions are the same bits for any number of threads.

use super::Obstacle;
use num_complex::Complex64;
use rayon::prelude::*;
use std::f64::consts::TAU;

/// Terms of every expansion.
pub(super) const ORDER: usize = 48;
/// The separation at which two cells interact through expansions.
const THETA: f64 = 0.5;
/// Obstacles per leaf at most (unless the tree is at its depth limit).
const LEAF: usize = 2;
/// A cell is split while more than this many obstacle centres lie in it
/// and its eight neighbours of its size, even with [`LEAF`] obstacles or
/// fewer of its own: a cell large against the obstacles beside it (an
/// empty box by a dense cluster, or the box of a large body) would
/// otherwise have them all among its near obstacles.
const CROWD: usize = 40;
const MAX_DEPTH: u32 = 40;
/// Target-only cells below a leaf, for evaluations at points: a cell with
/// more than this many near obstacles is split in four (at most
/// [`FINE_DEPTH`] times below its leaf), and each quarter takes the near
/// obstacles far enough from it into its own local expansion.
const FINE_NEAR: usize = 4;
const FINE_DEPTH: u32 = 2;
/// Points on the circle a leaf's multipole is sampled on: the coefficient
/// `m` picks up `(1/1.5)^SAMPLES` of coefficient `m + SAMPLES` (aliasing).
const SAMPLES: usize = 128;
const NONE: u32 = u32::MAX;
/// Bins of `|w|^2` for the local expansion's terms.
const LOCAL_BINS: usize = 64;
/// The terms of a local expansion needed at `|w|^2 <= (bin + 1) / LOCAL_BINS`:
/// `(|w| / 2)^m <= 2^-ORDER`.
const LOCAL_TERMS: [u8; LOCAL_BINS + 1] = local_terms();

const fn local_terms() -> [u8; LOCAL_BINS + 1] {
    // In squares: (|w|^2 / 4)^m <= 4^-ORDER.
    let mut goal = 1.0f64;
    let mut i = 0;
    while i < ORDER {
        goal *= 0.25;
        i += 1;
    }
    let mut t = [ORDER as u8; LOCAL_BINS + 1];
    let mut bin = 0;
    while bin < LOCAL_BINS {
        let step = (bin + 1) as f64 / (4 * LOCAL_BINS) as f64;
        let (mut m, mut p) = (1, step);
        while m < ORDER && p > goal {
            p *= step;
            m += 1;
        }
        t[bin] = m as u8;
        bin += 1;
    }
    t
}

/// The tree's square over the obstacles' bounding square.
const MARGIN: f64 = 1.5;

#[derive(Debug, Clone)]
struct Cell {
    center: Complex64,
    half: f64,
    /// Every obstacle disk of the cell lies within this of its centre.
    source_radius: f64,
    /// The local expansion holds within this of the centre: the box's
    /// circumradius (it is used at points of the box only, and at points
    /// just outside the tree's square, within this radius).
    target_radius: f64,
    children: [u32; 4],
    parent: u32,
    /// The cell's obstacles are `order[first..first + count]`.
    first: u32,
    count: u32,
}

impl Cell {
    fn is_leaf(&self) -> bool {
        self.children[0] == NONE
    }

    /// The multipole scale.
    fn rho(&self) -> f64 {
        1.5 * self.source_radius
    }

    fn source_frame(&self) -> Frame {
        Frame {
            center: self.center,
            scale: self.rho(),
        }
    }

    fn target_frame(&self) -> Frame {
        Frame {
            center: self.center,
            scale: self.target_radius,
        }
    }
}

/// A target-only cell below a leaf (see [`FINE_NEAR`]): a box with a local
/// expansion and a near list, and no obstacles of its own.
#[derive(Debug, Clone)]
struct Fine {
    center: Complex64,
    half: f64,
    /// The target (a cell or a fine cell) it is a quarter of.
    parent: u32,
    children: [u32; 4],
}

/// A quadtree over obstacle centres with the lists of the dual traversal.
///
/// Evaluations at points go to *targets*: a cell `c` is target `c`, fine
/// cell `i` is target `cells.len() + i`.
#[derive(Debug, Clone)]
pub(super) struct Tree {
    cells: Vec<Cell>,
    /// Obstacles, leaf by leaf.
    order: Vec<u32>,
    /// Cells by depth, the root first.
    levels: Vec<Vec<u32>>,
    /// Per cell, the cells whose multipoles enter its local expansion.
    m2l: Vec<Vec<u32>>,
    /// Per leaf, the obstacles of the leaves too near it that are far
    /// enough on their own: each one's own multipole enters the local.
    p2l: Vec<Vec<u32>>,
    /// Per leaf, the obstacles summed directly at its points.
    near: Vec<Vec<u32>>,
    /// Centre and radius of each obstacle.
    disks: Vec<(Complex64, f64)>,
    /// Fine cells, by depth below their leaves (parents first).
    fine: Vec<Fine>,
    /// Per cell, the fine cells of its four quarters if it is a refined leaf.
    fine_root: Vec<[u32; 4]>,
    /// Per fine cell, the near obstacles of its parent target far enough
    /// from it: their own multipoles enter its local expansion.
    fine_p2l: Vec<Vec<u32>>,
    /// Per fine cell, the obstacles summed directly at its points.
    fine_near: Vec<Vec<u32>>,
    /// The fine cells' indices by depth below their leaves.
    fine_levels: Vec<Vec<u32>>,
    /// `binom[n * WIDTH + k] = C(n, k)` for `n < WIDTH`.
    binom: Vec<f64>,
    /// `C(l + k - 1, k - 1)` at `l * ORDER + k - 1`: the M2L weights, in
    /// the order they are read.
    m2l_binom: Vec<f64>,
    /// `e^{i 2 pi q / SAMPLES}`.
    roots: Vec<Complex64>,
}

const WIDTH: usize = 2 * ORDER + 1;

/// A set of expansions of one family of `g_j`.
#[derive(Debug, Clone)]
pub(super) struct Expansions {
    multipole: Vec<Complex64>,
    local: Vec<Complex64>,
    /// The fine cells' local expansions (empty unless expanded for
    /// points: [`Tree::expand_for_points`]).
    fine_local: Vec<Complex64>,
    /// Per target, in expansions for points: the terms of its local
    /// expansion needed at `|w|^2 <= (bin + 1) / TERM_BINS`, from its own
    /// coefficients (see [`terms_needed`]).
    terms: Vec<[u8; TERM_BINS]>,
}

/// Bins of `|w|^2` for the terms a target's own coefficients need.
const TERM_BINS: usize = 8;

/// The terms of local expansion `l` needed in each bin of `|w|^2`: the
/// fewest whose rest, `sum_{k>=m} |L_k| |w|^k` at the bin's edge, is at
/// most `2^-ORDER max_k |L_k| 2^k`, the bound that [`LOCAL_TERMS`]
/// keeps for any coefficients an M2L can give. A fine cell's expansion
/// mostly falls faster than `2^-k` (its far obstacles are far against its
/// size), and needs fewer terms than the bound's.
fn terms_needed(l: &[Complex64]) -> [u8; TERM_BINS] {
    let scale = l
        .iter()
        .enumerate()
        .map(|(k, a)| a.norm() * 2f64.powi(k as i32))
        .fold(0.0, f64::max);
    let mut out = [ORDER as u8; TERM_BINS];
    // (`f64::max` passes over NaN: every coefficient is looked at.)
    if !scale.is_finite() || l.iter().any(|a| !(a.re.is_finite() && a.im.is_finite())) {
        // NaN or infinite coefficients: every term, so that they show.
        return out;
    }
    let goal = scale * 0.5f64.powi(ORDER as i32 + 4);
    for (bin, slot) in out.iter_mut().enumerate() {
        let r = ((bin + 1) as f64 / TERM_BINS as f64).sqrt();
        let (mut m, mut rest) = (l.len(), 0.0);
        while m > 0 {
            // Weighted as the derivative's terms, `k L_k w^(k-1)`, which
            // bound the value's (`|w| <= 1`).
            let t = (m - 1).max(1) as f64 * l[m - 1].norm() * r.powi(m as i32 - 2);
            if rest + t > goal {
                break;
            }
            rest += t;
            m -= 1;
        }
        *slot = m as u8;
    }
    out
}

/// Where an expansion is centred and its scale.
#[derive(Clone, Copy)]
struct Frame {
    center: Complex64,
    scale: f64,
}

impl Tree {
    /// The tree of the obstacles' centres (at least one obstacle), with
    /// fine cells below its leaves if `fine` (for
    /// [`Tree::expand_for_points`]; without them, its expansions for
    /// points are the leaves').
    pub(super) fn new(obstacles: &[Obstacle], fine: bool) -> Tree {
        let (mut lo, mut hi) = (
            Complex64::new(f64::INFINITY, f64::INFINITY),
            Complex64::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
        );
        for o in obstacles {
            lo.re = lo.re.min(o.center.re - o.radius);
            lo.im = lo.im.min(o.center.im - o.radius);
            hi.re = hi.re.max(o.center.re + o.radius);
            hi.im = hi.im.max(o.center.im + o.radius);
        }
        let center = (lo + hi) * 0.5;
        // A margin around the obstacles, so that the points just beyond
        // them (agents on their way in or out) are inside the square.
        let half = 0.5 * (hi.re - lo.re).max(hi.im - lo.im) * MARGIN + f64::MIN_POSITIVE;
        let mut tree = Tree {
            cells: Vec::new(),
            order: Vec::with_capacity(obstacles.len()),
            levels: Vec::new(),
            m2l: Vec::new(),
            p2l: Vec::new(),
            near: Vec::new(),
            disks: obstacles.iter().map(|o| (o.center, o.radius)).collect(),
            fine: Vec::new(),
            fine_root: Vec::new(),
            fine_p2l: Vec::new(),
            fine_near: Vec::new(),
            fine_levels: Vec::new(),
            binom: binomials(),
            m2l_binom: Vec::new(),
            roots: (0..SAMPLES)
                .map(|q| Complex64::from_polar(1.0, TAU * q as f64 / SAMPLES as f64))
                .collect(),
        };
        tree.m2l_binom = (0..ORDER)
            .flat_map(|l| (1..=ORDER).map(move |k| (l, k)))
            .map(|(l, k)| tree.c(l + k - 1, k - 1))
            .collect();
        let all: Vec<u32> = (0..obstacles.len() as u32).collect();
        tree.split(obstacles, center, half, all.clone(), all, NONE, 0);
        tree.m2l = vec![Vec::new(); tree.cells.len()];
        tree.p2l = vec![Vec::new(); tree.cells.len()];
        tree.near = vec![Vec::new(); tree.cells.len()];
        tree.interact(0, 0);
        tree.fine_root = vec![[NONE; 4]; tree.cells.len()];
        if fine {
            tree.refine();
        }
        tree
    }

    /// Splits the leaves whose near lists are long into fine cells (see
    /// [`FINE_NEAR`]), level by level.
    fn refine(&mut self) {
        let cells = self.cells.len() as u32;
        let mut frontier: Vec<u32> = (0..cells).filter(|&c| self.cells[c as usize].is_leaf()).collect();
        for _ in 0..FINE_DEPTH {
            let mut level = Vec::new();
            for t in frontier {
                let (center, half) = self.target_box(t);
                let near = self.near_of(t).to_vec();
                // A box inside one disk holds no point the flow is asked at.
                let inside = near.iter().any(|&j| {
                    let (b, a) = self.disks[j as usize];
                    (b - center).norm() + half * std::f64::consts::SQRT_2 <= a
                });
                if near.len() <= FINE_NEAR || inside {
                    continue;
                }
                let h = 0.5 * half;
                let reach = h * std::f64::consts::SQRT_2;
                let mut children = [NONE; 4];
                for (q, child) in children.iter_mut().enumerate() {
                    let c = center + Complex64::new(if q & 1 == 1 { h } else { -h }, if q & 2 == 2 { h } else { -h });
                    let (far, close): (Vec<u32>, Vec<u32>) = near.iter().partition(|&&j| {
                        let (b, a) = self.disks[j as usize];
                        reach + a < THETA * (b - c).norm()
                    });
                    let id = cells + self.fine.len() as u32;
                    self.fine.push(Fine {
                        center: c,
                        half: h,
                        parent: t,
                        children: [NONE; 4],
                    });
                    self.fine_p2l.push(far);
                    self.fine_near.push(close);
                    level.push(id);
                    *child = id;
                }
                if t < cells {
                    self.fine_root[t as usize] = children;
                } else {
                    self.fine[(t - cells) as usize].children = children;
                }
            }
            if level.is_empty() {
                break;
            }
            frontier = level.clone();
            self.fine_levels.push(level);
        }
    }

    /// The centre and half-width of target `t`'s box.
    fn target_box(&self, t: u32) -> (Complex64, f64) {
        match t.checked_sub(self.cells.len() as u32) {
            None => (self.cells[t as usize].center, self.cells[t as usize].half),
            Some(i) => (self.fine[i as usize].center, self.fine[i as usize].half),
        }
    }

    /// Target `t`'s local frame: its centre and the radius its local
    /// expansion holds within.
    fn target_frame_of(&self, t: u32) -> Frame {
        match t.checked_sub(self.cells.len() as u32) {
            None => self.cells[t as usize].target_frame(),
            Some(i) => {
                let f = &self.fine[i as usize];
                Frame {
                    center: f.center,
                    scale: f.half * std::f64::consts::SQRT_2,
                }
            }
        }
    }

    /// The obstacles summed directly at target `t`'s points.
    fn near_of(&self, t: u32) -> &[u32] {
        match t.checked_sub(self.cells.len() as u32) {
            None => &self.near[t as usize],
            Some(i) => &self.fine_near[i as usize],
        }
    }

    /// Target `t`'s local expansion in `e`.
    fn local_of<'a>(&self, e: &'a Expansions, t: u32) -> &'a [Complex64] {
        match t.checked_sub(self.cells.len() as u32) {
            None => &e.local[t as usize * ORDER..][..ORDER],
            Some(i) => &e.fine_local[i as usize * ORDER..][..ORDER],
        }
    }

    /// Builds the cell of `members` and its subtree; `around`: the
    /// obstacles whose centres lie in the cell or its eight neighbours of
    /// its size (each child's are among its parent's). Returns its index.
    #[allow(clippy::too_many_arguments)]
    fn split(
        &mut self,
        obstacles: &[Obstacle],
        center: Complex64,
        half: f64,
        members: Vec<u32>,
        around: Vec<u32>,
        parent: u32,
        depth: u32,
    ) -> u32 {
        let index = self.cells.len() as u32;
        if self.levels.len() <= depth as usize {
            self.levels.push(Vec::new());
        }
        self.levels[depth as usize].push(index);
        self.cells.push(Cell {
            center,
            half,
            source_radius: 0.0,
            target_radius: half * std::f64::consts::SQRT_2,
            children: [NONE; 4],
            parent,
            first: self.order.len() as u32,
            count: members.len() as u32,
        });
        let extent = |k: u32| {
            let o = &obstacles[k as usize];
            (o.center - center).norm() + o.radius
        };
        let near_of = |c: Complex64, h: f64, k: &u32| {
            let d = obstacles[*k as usize].center - c;
            d.re.abs() <= 3.0 * h && d.im.abs() <= 3.0 * h
        };
        // An empty cell beside a cluster much smaller than itself is left
        // whole: splitting it would not shorten its near list until its
        // children were the cluster's size, and the levels between (36
        // cells each, around every such cluster) cost memory for nothing.
        let crowded = {
            let (mut count, mut lo, mut hi) = (
                0,
                Complex64::new(f64::INFINITY, f64::INFINITY),
                Complex64::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
            );
            for &k in &around {
                let z = obstacles[k as usize].center;
                count += 1;
                lo = Complex64::new(lo.re.min(z.re), lo.im.min(z.im));
                hi = Complex64::new(hi.re.max(z.re), hi.im.max(z.im));
            }
            count > CROWD && (!members.is_empty() || (hi.re - lo.re).max(hi.im - lo.im) >= 0.5 * half)
        };
        if (members.len() <= LEAF && !crowded) || depth >= MAX_DEPTH {
            // The local expansion is used in the box only (a point on a
            // large obstacle's circle beyond it is in another leaf's box).
            let reach = members.iter().map(|&k| extent(k)).fold(0.0, f64::max);
            self.order.extend_from_slice(&members);
            self.cells[index as usize].source_radius = reach;
            return index;
        }
        let mut quarters: [Vec<u32>; 4] = Default::default();
        for &k in &members {
            let z = obstacles[k as usize].center;
            quarters[usize::from(z.re >= center.re) + 2 * usize::from(z.im >= center.im)].push(k);
        }
        let h = 0.5 * half;
        let mut children = [NONE; 4];
        for (q, part) in quarters.into_iter().enumerate() {
            let offset = Complex64::new(if q & 1 == 1 { h } else { -h }, if q & 2 == 2 { h } else { -h });
            let c = center + offset;
            let near: Vec<u32> = around.iter().copied().filter(|k| near_of(c, h, k)).collect();
            children[q] = self.split(obstacles, c, h, part, near, index, depth + 1);
        }
        let (mut source, mut target) = (0.0f64, self.cells[index as usize].target_radius);
        for &c in &children {
            let child = &self.cells[c as usize];
            let d = (child.center - center).norm();
            if child.count > 0 {
                source = source.max(d + child.source_radius);
            }
            target = target.max(d + child.target_radius);
        }
        let cell = &mut self.cells[index as usize];
        cell.children = children;
        cell.source_radius = source;
        cell.target_radius = target;
        index
    }

    /// The dual traversal: how target cell `t` sees source cell `s`.
    fn interact(&mut self, t: u32, s: u32) {
        let (ct, cs) = (&self.cells[t as usize], &self.cells[s as usize]);
        if cs.count == 0 {
            return;
        }
        if ct.target_radius + cs.source_radius < THETA * (ct.center - cs.center).norm() {
            self.m2l[t as usize].push(s);
            return;
        }
        match (ct.is_leaf(), cs.is_leaf()) {
            (true, true) => {
                // Obstacle by obstacle: a leaf's radius counts its box.
                let (center, reach) = (ct.center, ct.target_radius);
                let range = cs.first as usize..(cs.first + cs.count) as usize;
                for i in range {
                    let j = self.order[i];
                    let (b, a) = self.disks[j as usize];
                    if reach + a < THETA * (b - center).norm() {
                        self.p2l[t as usize].push(j);
                    } else {
                        self.near[t as usize].push(j);
                    }
                }
            }
            (false, true) => self.split_target(t, s),
            (true, false) => self.split_source(t, s),
            (false, false) => {
                if ct.target_radius >= cs.source_radius {
                    self.split_target(t, s)
                } else {
                    self.split_source(t, s)
                }
            }
        }
    }

    fn split_target(&mut self, t: u32, s: u32) {
        for c in self.cells[t as usize].children {
            self.interact(c, s);
        }
    }

    fn split_source(&mut self, t: u32, s: u32) {
        for c in self.cells[s as usize].children {
            self.interact(t, c);
        }
    }

    fn c(&self, n: usize, k: usize) -> f64 {
        self.binom[n * WIDTH + k]
    }

    /// The expansions of `sum_j g_j(z)`, for [`Tree::leaf_at`]'s leaves;
    /// `g(j, r)` is `g_j` at `z = b_j + r` (an offset from obstacle `j`'s
    /// centre, so that it is exact at any distance from the origin).
    pub(super) fn expand(&self, g: impl Fn(usize, Complex64) -> Complex64 + Sync) -> Expansions {
        self.expand_with(g, false)
    }

    /// [`Tree::expand`] and the fine cells' local expansions, for
    /// [`Tree::target_at`]'s targets: what evaluations at many points use.
    pub(super) fn expand_for_points(&self, g: impl Fn(usize, Complex64) -> Complex64 + Sync) -> Expansions {
        self.expand_with(g, true)
    }

    fn expand_with(&self, g: impl Fn(usize, Complex64) -> Complex64 + Sync, fine: bool) -> Expansions {
        let cells = self.cells.len();
        // Each obstacle's own multipole (about its centre, scale `1.5 a_j`),
        // from its field on a circle.
        let own: Vec<Complex64> = (0..self.disks.len())
            .into_par_iter()
            .flat_map_iter(|j| self.sample(j, &g))
            .collect();
        let own_of = |j: usize| &own[j * ORDER..][..ORDER];
        let mut multipole = vec![Complex64::new(0.0, 0.0); cells * ORDER];
        // Upward: leaves from their obstacles, parents from children, the
        // deepest level first.
        for level in self.levels.iter().rev() {
            let done: Vec<(u32, Vec<Complex64>)> = level
                .par_iter()
                .filter(|&&c| self.cells[c as usize].count > 0)
                .map(|&c| {
                    let cell = &self.cells[c as usize];
                    let mut m = vec![Complex64::new(0.0, 0.0); ORDER];
                    if cell.is_leaf() {
                        for &j in &self.order[cell.first as usize..(cell.first + cell.count) as usize] {
                            self.m2m(self.obstacle_frame(j as usize), own_of(j as usize), cell.source_frame(), &mut m);
                        }
                    } else {
                        for &k in &cell.children {
                            let child = &self.cells[k as usize];
                            if child.count > 0 {
                                self.m2m(
                                    child.source_frame(),
                                    &multipole[k as usize * ORDER..][..ORDER],
                                    cell.source_frame(),
                                    &mut m,
                                );
                            }
                        }
                    }
                    (c, m)
                })
                .collect();
            for (c, m) in done {
                multipole[c as usize * ORDER..][..ORDER].copy_from_slice(&m);
            }
        }
        // Downward: each cell's own interactions plus its parent's local.
        let mut local = vec![Complex64::new(0.0, 0.0); cells * ORDER];
        for level in &self.levels {
            let done: Vec<(u32, Vec<Complex64>)> = level
                .par_iter()
                .map(|&c| {
                    let cell = &self.cells[c as usize];
                    let target = cell.target_frame();
                    let mut l = vec![Complex64::new(0.0, 0.0); ORDER];
                    if cell.parent != NONE {
                        let parent = &self.cells[cell.parent as usize];
                        self.l2l(
                            parent.target_frame(),
                            &local[cell.parent as usize * ORDER..][..ORDER],
                            target,
                            &mut l,
                        );
                    }
                    for &s in &self.m2l[c as usize] {
                        self.m2l(
                            self.cells[s as usize].source_frame(),
                            &multipole[s as usize * ORDER..][..ORDER],
                            target,
                            &mut l,
                        );
                    }
                    for &j in &self.p2l[c as usize] {
                        self.m2l(self.obstacle_frame(j as usize), own_of(j as usize), target, &mut l);
                    }
                    (c, l)
                })
                .collect();
            for (c, l) in done {
                local[c as usize * ORDER..][..ORDER].copy_from_slice(&l);
            }
        }
        let mut e = Expansions {
            multipole,
            local,
            fine_local: Vec::new(),
            terms: Vec::new(),
        };
        if fine {
            // Each fine cell: its parent's local and its own obstacles'.
            e.fine_local = vec![Complex64::new(0.0, 0.0); self.fine.len() * ORDER];
            let first = cells as u32;
            for level in &self.fine_levels {
                let done: Vec<(u32, Vec<Complex64>)> = level
                    .par_iter()
                    .map(|&t| {
                        let i = (t - first) as usize;
                        let target = self.target_frame_of(t);
                        let parent = self.fine[i].parent;
                        let mut l = vec![Complex64::new(0.0, 0.0); ORDER];
                        self.l2l(self.target_frame_of(parent), self.local_of(&e, parent), target, &mut l);
                        for &j in &self.fine_p2l[i] {
                            self.m2l(self.obstacle_frame(j as usize), own_of(j as usize), target, &mut l);
                        }
                        (t, l)
                    })
                    .collect();
                for (t, l) in done {
                    e.fine_local[(t - first) as usize * ORDER..][..ORDER].copy_from_slice(&l);
                }
            }
            e.terms = (0..self.target_count() as u32)
                .map(|t| terms_needed(self.local_of(&e, t)))
                .collect();
        }
        e
    }

    /// Obstacle `j`'s own multipole frame: its centre, scale `1.5 a_j`.
    fn obstacle_frame(&self, j: usize) -> Frame {
        let (center, a) = self.disks[j];
        Frame { center, scale: 1.5 * a }
    }

    /// Obstacle `j`'s multipole from its field on the circle of radius
    /// `1.5 a_j` about its centre.
    fn sample(&self, j: usize, g: &(impl Fn(usize, Complex64) -> Complex64 + Sync)) -> Vec<Complex64> {
        let frame = self.obstacle_frame(j);
        // `g` takes the offset from the centre, not the point: a point
        // `b + r` would round at the scale of `b`, far from the origin
        // much coarser than `r`.
        let values: Vec<Complex64> = self.roots.iter().map(|&e| g(j, frame.scale * e)).collect();
        // g(b + rho e^{i t}) = sum_m M_m e^{-i m t}, so M_m = mean of g e^{i m t}.
        let inv = 1.0 / SAMPLES as f64;
        (1..=ORDER)
            .map(|m| {
                let mut acc = Complex64::new(0.0, 0.0);
                for (q, v) in values.iter().enumerate() {
                    acc += v * self.roots[(m * q) % SAMPLES];
                }
                acc * inv
            })
            .collect()
    }

    /// Child multipole `a` (centre `c1`, scale `r1`) into the parent's
    /// (`c`, `r`): `B_l = sum_{k<=l} a_k (r1/r)^k (z0/r)^{l-k} C(l-1, k-1)`,
    /// `z0 = c1 - c`.
    fn m2m(&self, child: Frame, a: &[Complex64], parent: Frame, out: &mut [Complex64]) {
        let (r1, r) = (child.scale, parent.scale);
        let z0 = (child.center - parent.center) / r;
        let powers = powers(z0, ORDER);
        let ratio = r1 / r;
        let mut scaled = [Complex64::new(0.0, 0.0); ORDER];
        let mut f = 1.0;
        for k in 1..=ORDER {
            f *= ratio;
            scaled[k - 1] = a[k - 1] * f;
        }
        for l in 1..=ORDER {
            let mut acc = Complex64::new(0.0, 0.0);
            for k in 1..=l {
                acc += scaled[k - 1] * powers[l - k] * self.c(l - 1, k - 1);
            }
            out[l - 1] += acc;
        }
    }

    /// Source multipole `a` (`c_s`, `r_s`) into the target's local
    /// (`c_t`, `tau`): with `u = c_s - c_t`,
    /// `L_l = (tau/u)^l sum_k a_k (r_s/u)^k (-1)^k C(l+k-1, k-1)`.
    fn m2l(&self, source: Frame, a: &[Complex64], target: Frame, out: &mut [Complex64]) {
        let u = source.center - target.center;
        let qs = source.scale / u;
        let qt = target.scale / u;
        let mut v = [Complex64::new(0.0, 0.0); ORDER];
        let mut p = Complex64::new(1.0, 0.0);
        for k in 1..=ORDER {
            p *= -qs;
            v[k - 1] = a[k - 1] * p;
        }
        let mut t = Complex64::new(1.0, 0.0);
        for (slot, weights) in out.iter_mut().zip(self.m2l_binom.chunks_exact(ORDER)) {
            let (mut re, mut im) = (0.0, 0.0);
            for (x, w) in v.iter().zip(weights) {
                re += x.re * w;
                im += x.im * w;
            }
            *slot += Complex64::new(re, im) * t;
            t *= qt;
        }
    }

    /// Parent local `a` (`c`, `tau`) into the child's (`c1`, `tau1`):
    /// `L1_l = (tau1/tau)^l sum_{k>=l} a_k C(k, l) (z0/tau)^{k-l}`.
    fn l2l(&self, parent: Frame, a: &[Complex64], child: Frame, out: &mut [Complex64]) {
        let tau = parent.scale;
        let z0 = (child.center - parent.center) / tau;
        let powers = powers(z0, ORDER);
        let ratio = child.scale / tau;
        let mut f = 1.0;
        for (l, slot) in out.iter_mut().enumerate() {
            let mut acc = Complex64::new(0.0, 0.0);
            for k in l..ORDER {
                acc += a[k] * powers[k - l] * self.c(k, l);
            }
            *slot += acc * f;
            f *= ratio;
        }
    }

    /// The leaf whose local expansion holds at `z`: the one whose box
    /// holds it, or for a point outside the tree's square, the one whose
    /// box holds the nearest point of the square if `z` is within that
    /// leaf's target radius. `None` otherwise (or where `z` is not finite).
    pub(super) fn leaf_at(&self, z: Complex64) -> Option<u32> {
        if !(z.re.is_finite() && z.im.is_finite()) {
            return None;
        }
        let root = &self.cells[0];
        let d = z - root.center;
        let inside = d.re.abs() <= root.half && d.im.abs() <= root.half;
        let p = if inside {
            z
        } else {
            root.center + Complex64::new(d.re.clamp(-root.half, root.half), d.im.clamp(-root.half, root.half))
        };
        let mut c = 0u32;
        loop {
            let cell = &self.cells[c as usize];
            if cell.is_leaf() {
                return (inside || (z - cell.center).norm() <= cell.target_radius).then_some(c);
            }
            let q = usize::from(p.re >= cell.center.re) + 2 * usize::from(p.im >= cell.center.im);
            c = cell.children[q];
        }
    }

    /// The target whose local expansion in `e` holds at `z`: in
    /// expansions for points ([`Tree::expand_for_points`]) the deepest
    /// fine cell whose box holds `z` below [`Tree::leaf_at`]'s leaf, or
    /// that leaf where it has none, where `z` is outside its box, or in
    /// expansions without fine cells.
    #[inline]
    pub(super) fn target_at(&self, e: &Expansions, z: Complex64) -> Option<u32> {
        let leaf = self.leaf_at(z)?;
        let cell = &self.cells[leaf as usize];
        let d = z - cell.center;
        if e.terms.is_empty() || !(d.re.abs() <= cell.half && d.im.abs() <= cell.half) {
            return Some(leaf);
        }
        let (mut t, mut children, mut center) = (leaf, self.fine_root[leaf as usize], cell.center);
        while children[0] != NONE {
            t = children[usize::from(z.re >= center.re) + 2 * usize::from(z.im >= center.im)];
            let f = &self.fine[t as usize - self.cells.len()];
            (children, center) = (f.children, f.center);
        }
        Some(t)
    }

    /// Every target's near obstacles (the leaves' and the fine cells'
    /// without quarters) with the centre and radius of its local
    /// expansion: `(target, centre, radius, near obstacles)`.
    pub(super) fn near_lists(&self) -> impl Iterator<Item = (u32, Complex64, f64, &[u32])> + '_ {
        let cells = self.cells.len() as u32;
        let leaves = (0..cells).filter(|&c| self.cells[c as usize].is_leaf());
        let fine = (0..self.fine.len() as u32)
            .filter(|&i| self.fine[i as usize].children[0] == NONE)
            .map(move |i| cells + i);
        leaves.chain(fine).map(|t| {
            let frame = self.target_frame_of(t);
            (t, frame.center, frame.scale, self.near_of(t))
        })
    }

    /// The number of targets (cells and fine cells).
    pub(super) fn target_count(&self) -> usize {
        self.cells.len() + self.fine.len()
    }

    /// The obstacles summed directly at a point of target `t`.
    pub(super) fn near(&self, t: u32) -> impl Iterator<Item = usize> + '_ {
        self.near_of(t).iter().map(|&j| j as usize)
    }

    /// `(sum, d/dz sum)` of the far obstacles' `g_j` at `z` in target `t`
    /// (a fine one only in expansions for points), by its local expansion.
    #[inline]
    pub(super) fn local(&self, e: &Expansions, t: u32, z: Complex64, derivative: bool) -> (Complex64, Complex64) {
        let frame = self.target_frame_of(t);
        let tau = frame.scale;
        let w = (z - frame.center) / tau;
        // Every M2L keeps the local coefficients shrinking at least as
        // 2^-l, so at |w| the terms fall as (|w| / 2)^l: the ones past
        // those that reach 2^-ORDER add nothing the full sum would keep.
        let w2 = w.norm_sqr();
        let bin = ((w2 * LOCAL_BINS as f64) as usize).min(LOCAL_BINS);
        let mut m = LOCAL_TERMS[bin] as usize;
        if let Some(needed) = e.terms.get(t as usize) {
            m = m.min(needed[((w2 * TERM_BINS as f64) as usize).min(TERM_BINS - 1)] as usize);
        }
        let l = &self.local_of(e, t)[..m];
        let v = polynomial(l.len(), |k| l[k], w);
        let mut d = Complex64::new(0.0, 0.0);
        if derivative && l.len() > 1 {
            d = polynomial(l.len() - 1, |k| l[k + 1] * (k + 1) as f64, w) / tau;
        }
        (v, d)
    }

    /// For a point outside the tree's square: `(sum, derivative)` of the
    /// cells far enough from `z` by their multipoles, and the obstacles of
    /// the rest passed to `direct`.
    pub(super) fn outside(&self, e: &Expansions, z: Complex64, derivative: bool, direct: &mut impl FnMut(usize)) -> (Complex64, Complex64) {
        let mut v = Complex64::new(0.0, 0.0);
        let mut d = Complex64::new(0.0, 0.0);
        if !(z.re.is_finite() && z.im.is_finite()) {
            let nan = Complex64::new(f64::NAN, f64::NAN);
            return (nan, nan);
        }
        let mut stack = vec![0u32];
        while let Some(c) = stack.pop() {
            let cell = &self.cells[c as usize];
            if cell.count == 0 {
                continue;
            }
            let r = z - cell.center;
            if cell.source_radius < THETA * r.norm() {
                let q = cell.rho() / r;
                let m = &e.multipole[c as usize * ORDER..][..ORDER];
                let (mut s, mut sd) = (Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0));
                for (k, a) in m.iter().enumerate().rev() {
                    s = (s + a) * q;
                    sd = (sd + a * (k + 1) as f64) * q;
                }
                v += s;
                if derivative {
                    d -= sd / r;
                }
            } else if cell.is_leaf() {
                for &j in &self.order[cell.first as usize..(cell.first + cell.count) as usize] {
                    direct(j as usize);
                }
            } else {
                stack.extend(cell.children.iter().rev());
            }
        }
        (v, d)
    }
}

/// `sum_{k<n} a(k) w^k`, by Horner's rule in `w^2` for the even and the
/// odd terms at once: two independent chains of multiply-adds, half the
/// latency of one.
#[inline]
pub(super) fn polynomial(n: usize, a: impl Fn(usize) -> Complex64, w: Complex64) -> Complex64 {
    let w2 = w * w;
    let zero = Complex64::new(0.0, 0.0);
    let (mut even, mut odd) = (zero, zero);
    let mut k = n;
    if k % 2 == 1 {
        k -= 1;
        even = a(k);
    }
    while k >= 2 {
        even = even * w2 + a(k - 2);
        odd = odd * w2 + a(k - 1);
        k -= 2;
    }
    even + odd * w
}

/// `1, z, z^2, ..., z^(n-1)`.
fn powers(z: Complex64, n: usize) -> Vec<Complex64> {
    let mut p = Vec::with_capacity(n);
    let mut x = Complex64::new(1.0, 0.0);
    for _ in 0..n {
        p.push(x);
        x *= z;
    }
    p
}

fn binomials() -> Vec<f64> {
    let mut b = vec![0.0; WIDTH * WIDTH];
    for n in 0..WIDTH {
        b[n * WIDTH] = 1.0;
        for k in 1..=n {
            b[n * WIDTH + k] = b[(n - 1) * WIDTH + k - 1] + if k < n { b[(n - 1) * WIDTH + k] } else { 0.0 };
        }
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// Random well-separated circles, each with a random series
    /// `sum_n c_n (a / (z - b))^n`: the tree's sum at points on the
    /// circles, between them and outside the tree against the direct one.
    fn field(n: usize, seed: u64) -> (Vec<Obstacle>, Vec<Vec<Complex64>>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let side = (n as f64 * 50.0).sqrt();
        let mut obstacles: Vec<Obstacle> = Vec::new();
        while obstacles.len() < n {
            let z = Complex64::new(rng.random_range(0.0..side), rng.random_range(0.0..side));
            let a = rng.random_range(0.3..1.5);
            if obstacles.iter().all(|o| (o.center - z).norm() > o.radius + a + 0.2) {
                obstacles.push(Obstacle::new(z, a));
            }
        }
        let series = obstacles
            .iter()
            .map(|_| {
                (0..20)
                    .map(|k| Complex64::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)) * 0.5f64.powi(k))
                    .collect()
            })
            .collect();
        (obstacles, series)
    }

    fn one(o: &Obstacle, c: &[Complex64], z: Complex64) -> Complex64 {
        one_at(o, c, z - o.center)
    }

    /// [`one`] at `z = b + r`.
    fn one_at(o: &Obstacle, c: &[Complex64], r: Complex64) -> Complex64 {
        let q = o.radius / r;
        let mut acc = Complex64::new(0.0, 0.0);
        for cn in c.iter().rev() {
            acc = (acc + cn) * q;
        }
        acc + Complex64::new(0.0, 0.7) / r
    }

    fn one_d(o: &Obstacle, c: &[Complex64], z: Complex64) -> Complex64 {
        let r = z - o.center;
        let q = o.radius / r;
        let mut acc = Complex64::new(0.0, 0.0);
        for (i, cn) in c.iter().enumerate().rev() {
            acc = (acc + cn * (i + 1) as f64) * q;
        }
        -acc / r - Complex64::new(0.0, 0.7) / (r * r)
    }

    fn tree_sum(tree: &Tree, e: &Expansions, obstacles: &[Obstacle], series: &[Vec<Complex64>], z: Complex64) -> (Complex64, Complex64) {
        let (mut v, mut d);
        let mut near = Vec::new();
        match tree.target_at(e, z) {
            Some(leaf) => {
                (v, d) = tree.local(e, leaf, z, true);
                near.extend(tree.near(leaf));
            }
            None => (v, d) = tree.outside(e, z, true, &mut |j| near.push(j)),
        }
        for j in near {
            v += one(&obstacles[j], &series[j], z);
            d += one_d(&obstacles[j], &series[j], z);
        }
        (v, d)
    }

    /// The largest error of the tree's sum and derivative at `points`
    /// (outside every disk), relative to the sum of the terms' magnitudes:
    /// the scale of round-off in the direct sum.
    fn worst_error(obstacles: &[Obstacle], series: &[Vec<Complex64>], points: &[Complex64]) -> f64 {
        let tree = Tree::new(obstacles, true);
        let coarse = tree.expand(|j, r| one_at(&obstacles[j], &series[j], r));
        let fine = tree.expand_for_points(|j, r| one_at(&obstacles[j], &series[j], r));
        assert!(obstacles.len() < 50 || !fine.fine_local.is_empty(), "no fine cells");
        let mut worst: f64 = 0.0;
        for (&z, e) in points.iter().flat_map(|z| [(z, &coarse), (z, &fine)]) {
            if obstacles.iter().any(|o| (z - o.center).norm() < o.radius) {
                continue;
            }
            let (v, d) = tree_sum(&tree, e, obstacles, series, z);
            let (mut dv, mut dd) = (Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0));
            let (mut scale, mut dscale) = (1e-300, 1e-300);
            for (o, c) in obstacles.iter().zip(series) {
                let (t, td) = (one(o, c, z), one_d(o, c, z));
                dv += t;
                dd += td;
                scale += t.norm();
                dscale += td.norm();
            }
            worst = worst.max((v - dv).norm() / scale).max((d - dd).norm() / dscale);
        }
        worst
    }

    /// Far from the origin, where `b + r` rounds at the scale of `b`:
    /// each obstacle's terms are sampled about its centre, so the tree
    /// loses nothing to the coordinates' size (sampled at absolute points
    /// it was about 1e-13 off here).
    #[test]
    fn the_tree_holds_far_from_the_origin() {
        let (mut obstacles, series) = field(300, 5);
        let shift = Complex64::new(3e5, -1e5);
        for o in &mut obstacles {
            o.center += shift;
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(6);
        let points: Vec<Complex64> = obstacles
            .iter()
            .take(200)
            .map(|o| o.center + (o.radius + rng.random_range(1e-6..2.0)) * Complex64::from_polar(1.0, rng.random_range(0.0..TAU)))
            .collect();
        let worst = worst_error(&obstacles, &series, &points);
        assert!(worst < 1e-14, "relative error {worst:e}");
    }

    #[test]
    fn the_tree_sums_what_the_direct_sum_does() {
        for (n, seed) in [(1, 1), (7, 2), (300, 3), (1000, 4)] {
            let (obstacles, series) = field(n, seed);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed + 100);
            let side = (n as f64 * 50.0).sqrt();
            let mut points: Vec<Complex64> = (0..400)
                .map(|_| Complex64::new(rng.random_range(-0.5 * side..1.5 * side), rng.random_range(-0.5 * side..1.5 * side)))
                .collect();
            for o in obstacles.iter().take(50) {
                points.push(o.center + o.radius * Complex64::from_polar(1.0, rng.random_range(0.0..TAU)));
            }
            points.push(Complex64::new(1e6, -3e6));
            let worst = worst_error(&obstacles, &series, &points);
            assert!(worst < 1e-14, "{n} circles: relative error {worst:e}");
        }
    }

    /// A dense cluster of small circles beside one large body: the large
    /// body's box and the empty boxes by the cluster are split until few
    /// obstacles are near any leaf (they were all near the large body's
    /// leaf before), and the sums still hold, on the large circle too.
    #[test]
    fn a_large_body_beside_a_cluster_keeps_the_near_lists_short() {
        let (mut obstacles, mut series) = (Vec::new(), Vec::new());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        for i in 0..20 {
            for j in 0..20 {
                obstacles.push(Obstacle::new(Complex64::new(5.5 * i as f64, 5.5 * j as f64), 1.0));
            }
        }
        obstacles.push(Obstacle::new(Complex64::new(-110.0, 50.0), 100.0));
        for _ in &obstacles {
            series.push(
                (0..20)
                    .map(|k| Complex64::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)) * 0.5f64.powi(k))
                    .collect::<Vec<_>>(),
            );
        }
        let tree = Tree::new(&obstacles, true);
        let longest = tree.near_lists().map(|(_, _, _, near)| near.len()).max().unwrap();
        assert!(longest <= 64, "a leaf has {longest} near obstacles of {}", obstacles.len());
        let big = &obstacles[400];
        let mut points: Vec<Complex64> = (0..300)
            .map(|_| Complex64::new(rng.random_range(-230.0..130.0), rng.random_range(-70.0..170.0)))
            .collect();
        points.extend((0..200).map(|m| big.center + big.radius * Complex64::from_polar(1.0, TAU * m as f64 / 200.0)));
        let worst = worst_error(&obstacles, &series, &points);
        assert!(worst < 1e-14, "relative error {worst:e}");
    }

    #[test]
    fn the_expansions_are_the_same_on_any_number_of_threads() {
        let (obstacles, series) = field(400, 9);
        let tree = Tree::new(&obstacles, true);
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| tree.expand_for_points(|j, r| one_at(&obstacles[j], &series[j], r)))
        };
        let (a, b) = (run(1), run(3));
        assert!(!a.fine_local.is_empty());
        assert!(
            a.fine_local
                .iter()
                .zip(&b.fine_local)
                .all(|(x, y)| x.re.to_bits() == y.re.to_bits() && x.im.to_bits() == y.im.to_bits())
        );
        assert_eq!(a.terms, b.terms);
        assert!(
            a.multipole
                .iter()
                .zip(&b.multipole)
                .all(|(x, y)| x.re.to_bits() == y.re.to_bits() && x.im.to_bits() == y.im.to_bits())
        );
        assert!(
            a.local
                .iter()
                .zip(&b.local)
                .all(|(x, y)| x.re.to_bits() == y.re.to_bits() && x.im.to_bits() == y.im.to_bits())
        );
    }

    /// Below the leaves, the fine cells take most near obstacles into
    /// their local expansions: at points between the circles, far fewer
    /// obstacles are summed one by one than the leaves alone would, and
    /// no fine cell with quarters of its own keeps more than
    /// [`FINE_NEAR`] near ones where it was split.
    #[test]
    fn fine_cells_shorten_what_a_point_sums_directly() {
        let (obstacles, _) = field(1000, 11);
        let tree = Tree::new(&obstacles, true);
        let e = tree.expand_for_points(|j, r| one_at(&obstacles[j], &[], r));
        let side = (1000.0f64 * 50.0).sqrt();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
        let (mut leaf_sum, mut fine_sum, mut n) = (0, 0, 0);
        while n < 2000 {
            let z = Complex64::new(rng.random_range(0.0..side), rng.random_range(0.0..side));
            if obstacles.iter().any(|o| o.contains(z)) {
                continue;
            }
            n += 1;
            leaf_sum += tree.near(tree.leaf_at(z).unwrap()).count();
            fine_sum += tree.near(tree.target_at(&e, z).unwrap()).count();
        }
        assert!(
            2 * fine_sum < leaf_sum,
            "{fine_sum} near obstacles summed in fine cells, {leaf_sum} in leaves"
        );
        for (i, f) in tree.fine.iter().enumerate() {
            if f.children[0] == NONE {
                continue;
            }
            let t = tree.cells.len() as u32 + i as u32;
            assert!(tree.near_of(t).len() > FINE_NEAR, "a fine cell was split with few near obstacles");
        }
    }

    /// A local expansion with a NaN or an infinity keeps every term, so
    /// that the sum shows it; zeros need none.
    #[test]
    fn terms_needed_never_hides_a_non_finite_coefficient() {
        let mut l = vec![Complex64::new(0.0, 0.0); ORDER];
        assert_eq!(terms_needed(&l), [0; TERM_BINS]);
        l[0] = Complex64::new(1.0, 0.0);
        l[ORDER - 1] = Complex64::new(f64::NAN, 0.0);
        assert_eq!(terms_needed(&l), [ORDER as u8; TERM_BINS]);
        l[ORDER - 1] = Complex64::new(0.0, f64::INFINITY);
        assert_eq!(terms_needed(&l), [ORDER as u8; TERM_BINS]);
        let all_nan = vec![Complex64::new(f64::NAN, f64::NAN); ORDER];
        assert_eq!(terms_needed(&all_nan), [ORDER as u8; TERM_BINS]);
    }

    #[test]
    fn binomials_are_pascals() {
        let t = Tree::new(&[Obstacle::new(Complex64::new(0.0, 0.0), 1.0)], false);
        assert_eq!(t.c(10, 3), 120.0);
        assert_eq!(t.c(2 * ORDER, ORDER), t.c(2 * ORDER - 1, ORDER - 1) * 2.0);
    }
}
