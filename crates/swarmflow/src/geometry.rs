//! Plane geometry shared by the flow and the swarm: boxes and segments.

use num_complex::Complex64;

/// An axis-aligned box `[min.re, max.re] x [min.im, max.im]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Region {
    /// Lower-left corner.
    pub min: Complex64,
    /// Upper-right corner.
    pub max: Complex64,
}

impl Region {
    /// A box from two corners.
    pub fn new(min: Complex64, max: Complex64) -> Self {
        Region { min, max }
    }
    /// Whether `z` is in the closed box.
    #[inline]
    pub fn contains(&self, z: Complex64) -> bool {
        z.re >= self.min.re && z.re <= self.max.re && z.im >= self.min.im && z.im <= self.max.im
    }
    /// Width.
    pub fn width(&self) -> f64 {
        self.max.re - self.min.re
    }
    /// Height.
    pub fn height(&self) -> f64 {
        self.max.im - self.min.im
    }
    /// Length of the diagonal.
    pub fn diagonal(&self) -> f64 {
        (self.max - self.min).norm()
    }
}

/// `|z|` as `sqrt(x^2 + y^2)`: several times faster than `hypot`, and exact
/// enough for the coordinates of a scene.
#[inline]
pub fn abs(z: Complex64) -> f64 {
    z.norm_sqr().sqrt()
}

/// The length of `(dx, dy)`: `sqrt(dx^2 + dy^2)`, the same bits as ever
/// where the squares neither overflow nor underflow; past that (lengths
/// beyond about 1e154 or below 1e-150) `hypot`, so that two agents 1e160
/// apart are 1e160 apart, not infinitely.
#[inline]
pub fn length(dx: f64, dy: f64) -> f64 {
    let d = (dx * dx + dy * dy).sqrt();
    if d.is_finite() && (d > 1e-150 || (dx == 0.0 && dy == 0.0)) {
        d
    } else {
        dx.hypot(dy)
    }
}

/// The distance from point `c` to the segment `p q`.
#[inline]
pub fn segment_point_distance(p: Complex64, q: Complex64, c: Complex64) -> f64 {
    segment_point_distance2(p, q, c).sqrt()
}

/// The squared distance from point `c` to the segment `p q`.
#[inline]
pub fn segment_point_distance2(p: Complex64, q: Complex64, c: Complex64) -> f64 {
    let d = q - p;
    let len2 = d.norm_sqr();
    let t = if len2 > 0.0 {
        (((c - p) * d.conj()).re / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p + d * t - c).norm_sqr()
}

/// The first pair `(j, k)`, `j < k`, of disks that overlap or touch
/// (`|b_j - b_k| <= r_j + r_k`), found through a grid in about O(n).
pub fn first_overlap(disks: &[(Complex64, f64)]) -> Option<(usize, usize)> {
    let r_max = disks.iter().map(|d| d.1).fold(0.0, f64::max);
    let grown: Vec<(Complex64, f64)> = disks.iter().map(|&(c, r)| (c, r + r_max)).collect();
    let index = DiskIndex::new(&grown);
    let mut best: Option<(usize, usize)> = None;
    for (k, &(c, r)) in disks.iter().enumerate() {
        for &j in index.near(c) {
            let j = j as usize;
            if j < k && (c - disks[j].0).norm_sqr() <= (r + disks[j].1) * (r + disks[j].1) {
                // The lowest second index, then the lowest first: file order.
                if best.is_none_or(|(bj, bk)| (k, j) < (bk, bj)) {
                    best = Some((j, k));
                }
            }
        }
        if best.is_some_and(|(_, bk)| bk == k) {
            return best;
        }
    }
    best
}

/// A static uniform grid over disks: for a point, the disks whose (grown)
/// disk may contain it. With few disks it simply lists them all.
///
/// Used to cull obstacles: each agent looks only at the obstacles whose
/// influence (repellent reach, thresholding band, line-of-sight reach)
/// can touch it, so a field of thousands of obstacles costs per agent what
/// a handful costs.
#[derive(Debug, Clone)]
pub struct DiskIndex {
    min: Complex64,
    inv_cell: f64,
    nx: usize,
    ny: usize,
    start: Vec<u32>,
    items: Vec<u32>,
    all: Vec<u32>,
    grid: bool,
}

/// Below this many disks the index lists them all.
const INDEX_MIN_DISKS: usize = 12;

/// The index's cell against the median disk's radius (a finer grid lists
/// fewer disks that a point's cell meets but the point does not).
const CELL_PER_RADIUS: f64 = 0.25;

/// At most about this many cells per disk on average (a coarser grid past
/// it).
const CELLS_PER_DISK: usize = 64;

/// At most about this many listings per disk on average, counted by the
/// disks' bounding squares (a coarser grid past it): a few large disks
/// among many small ones would otherwise each be listed in most of the
/// cells.
const LISTINGS_PER_DISK: usize = 96;

impl DiskIndex {
    /// An index over disks `(centre, radius)`.
    pub fn new(disks: &[(Complex64, f64)]) -> Self {
        let all: Vec<u32> = (0..disks.len() as u32).collect();
        let finite = disks.iter().all(|(c, r)| c.re.is_finite() && c.im.is_finite() && r.is_finite());
        if disks.len() < INDEX_MIN_DISKS || !finite {
            return DiskIndex {
                min: Complex64::new(0.0, 0.0),
                inv_cell: 0.0,
                nx: 0,
                ny: 0,
                start: Vec::new(),
                items: Vec::new(),
                all,
                grid: false,
            };
        }
        let mut lo = Complex64::new(f64::INFINITY, f64::INFINITY);
        let mut hi = Complex64::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
        let mut radii: Vec<f64> = Vec::with_capacity(disks.len());
        for &(c, r) in disks {
            lo.re = lo.re.min(c.re - r);
            lo.im = lo.im.min(c.im - r);
            hi.re = hi.re.max(c.re + r);
            hi.im = hi.im.max(c.im + r);
            radii.push(r);
        }
        radii.sort_by(f64::total_cmp);
        let (w, h) = ((hi.re - lo.re).max(1e-300), (hi.im - lo.im).max(1e-300));
        let mut cell = (CELL_PER_RADIUS * radii[radii.len() / 2]).max(1e-300);
        // Keep the grid at most a few tens of cells per disk, and the
        // listings as many (the counts are `u32`: far below 2^32).
        let max_cells = (CELLS_PER_DISK * disks.len() + 64) as f64;
        let max_listings = ((LISTINGS_PER_DISK * disks.len() + 4096) as f64).min(f64::from(u32::MAX / 2));
        // Where a point lands is rounded (`near`'s `(z - min) / cell`, to
        // about 1e-16 of the coordinates), so a disk is listed in every
        // cell that it meets grown by a margin far above that rounding:
        // still a superset of the disks that contain a point of the cell,
        // by any test of the caller's.
        let margin = 1e-13 * (w + h + lo.re.abs() + lo.im.abs());
        let listings = |cell: f64| {
            disks
                .iter()
                .map(|&(_, r)| ((2.0 * (r + margin + 1e-13 * cell) / cell).ceil() + 1.0).powi(2))
                .sum::<f64>()
        };
        while ((w / cell).ceil() + 1.0) * ((h / cell).ceil() + 1.0) > max_cells || (listings(cell) > max_listings && cell < 2.0 * (w + h)) {
            cell *= 1.5;
        }
        let nx = (w / cell).ceil() as usize + 1;
        let ny = (h / cell).ceil() as usize + 1;
        let inv_cell = 1.0 / cell;
        let margin = margin + 1e-13 * cell;
        let cells = |c: Complex64, r: f64| {
            let r = r + margin;
            let i0 = (((c.re - r - lo.re) * inv_cell).floor().max(0.0) as usize).min(nx - 1);
            let i1 = (((c.re + r - lo.re) * inv_cell).floor().max(0.0) as usize).min(nx - 1);
            let j0 = (((c.im - r - lo.im) * inv_cell).floor().max(0.0) as usize).min(ny - 1);
            let j1 = (((c.im + r - lo.im) * inv_cell).floor().max(0.0) as usize).min(ny - 1);
            (j0..=j1).flat_map(move |j| {
                (i0..=i1).filter_map(move |i| {
                    // The cell's nearest point to the centre (the corner
                    // cells of the span may miss the disk).
                    let (x0, y0) = (lo.re + i as f64 * cell, lo.im + j as f64 * cell);
                    let dx = (x0 - c.re).max(c.re - (x0 + cell)).max(0.0);
                    let dy = (y0 - c.im).max(c.im - (y0 + cell)).max(0.0);
                    (dx * dx + dy * dy <= r * r).then_some(j * nx + i)
                })
            })
        };
        let mut count = vec![0u32; nx * ny + 1];
        for &(c, r) in disks {
            for k in cells(c, r) {
                count[k + 1] += 1;
            }
        }
        for k in 1..count.len() {
            count[k] += count[k - 1];
        }
        let start = count.clone();
        let mut fill = count;
        let mut items = vec![0u32; *start.last().unwrap() as usize];
        for (d, &(c, r)) in disks.iter().enumerate() {
            for k in cells(c, r) {
                let slot = &mut fill[k];
                items[*slot as usize] = d as u32;
                *slot += 1;
            }
        }
        DiskIndex {
            min: lo,
            inv_cell,
            nx,
            ny,
            start,
            items,
            all,
            grid: true,
        }
    }

    /// The disks that may contain `z` (a superset, in increasing order).
    #[inline]
    pub fn near(&self, z: Complex64) -> &[u32] {
        if !self.grid {
            return &self.all;
        }
        let fi = (z.re - self.min.re) * self.inv_cell;
        let fj = (z.im - self.min.im) * self.inv_cell;
        if !(fi >= 0.0 && fj >= 0.0) || fi >= self.nx as f64 || fj >= self.ny as f64 {
            return &[];
        }
        // Through i64: one instruction (f64 to u64 is several); both are >= 0.
        let c = fj as i64 as usize * self.nx + fi as i64 as usize;
        &self.items[self.start[c] as usize..self.start[c + 1] as usize]
    }

    /// Whether the index culls (a grid) or lists every disk.
    pub fn is_grid(&self) -> bool {
        self.grid
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_overlap_matches_brute_force() {
        let r = crate::sim::CounterRng::new(3);
        for trial in 0..40 {
            let n = 5 + trial * 3;
            let disks: Vec<(Complex64, f64)> = (0..n)
                .map(|i| {
                    let (u, v) = r.start_draw(i, trial as u64);
                    (
                        Complex64::new(40.0 * u, 40.0 * v),
                        0.2 + 1.5 * r.uniform(7, (trial * 1000 + i) as u64),
                    )
                })
                .collect();
            let mut brute = None;
            'outer: for k in 0..n {
                for j in 0..k {
                    if (disks[j].0 - disks[k].0).norm() <= disks[j].1 + disks[k].1 {
                        brute = Some((j, k));
                        break 'outer;
                    }
                }
            }
            assert_eq!(first_overlap(&disks), brute, "trial {trial}");
        }
    }

    /// `near` lists every disk that holds a point (by the callers' test,
    /// `|z - c|^2 < r^2` or `<=`), in increasing order, for fields near
    /// and far from the origin, with points on and near the circles; and a
    /// few large disks among many small ones do not blow the index up.
    #[test]
    fn near_lists_every_disk_that_holds_a_point() {
        let mut r = crate::testing::uniforms(11);
        for (offset, large) in [(0.0, 0), (1e9, 0), (-3e12, 0), (0.0, 40), (5e6, 200)] {
            let mut disks: Vec<(Complex64, f64)> = (0..2000)
                .map(|_| (Complex64::new(offset + 300.0 * r(), offset - 300.0 * r()), 0.1 + 2.0 * r()))
                .collect();
            disks.extend((0..large).map(|_| (Complex64::new(offset + 300.0 * r(), offset - 300.0 * r()), 100.0 + 200.0 * r())));
            let index = DiskIndex::new(&disks);
            assert!(index.is_grid());
            assert!(
                index.items.len() <= LISTINGS_PER_DISK * disks.len() + 4096,
                "{} listings for {} disks ({offset}, {large}; {} cells)",
                index.items.len(),
                disks.len(),
                index.start.len()
            );
            for _ in 0..20_000 {
                let (c, rad) = disks[(r() * disks.len() as f64) as usize];
                // On the circle, a hair inside or outside, or anywhere.
                let z = match (r() * 3.0) as u32 {
                    0 => c + Complex64::from_polar(rad * (1.0 + 1e-15 * (r() - 0.5)), std::f64::consts::TAU * r()),
                    1 => c + Complex64::from_polar(rad * r(), std::f64::consts::TAU * r()),
                    _ => Complex64::new(offset - 10.0 + 320.0 * r(), offset + 10.0 - 320.0 * r()),
                };
                let near = index.near(z);
                assert!(near.windows(2).all(|w| w[0] < w[1]), "not in increasing order");
                for (k, &(c, rad)) in disks.iter().enumerate() {
                    if (z - c).norm_sqr() <= rad * rad {
                        assert!(near.contains(&(k as u32)), "disk {k} {c} r {rad} holds {z} but is not listed");
                    }
                }
            }
        }
    }
}
