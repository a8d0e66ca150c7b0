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

/// The distance from point `c` to the segment `p q`.
#[inline]
pub fn segment_point_distance(p: Complex64, q: Complex64, c: Complex64) -> f64 {
    let d = q - p;
    let len2 = d.norm_sqr();
    let t = if len2 > 0.0 {
        (((c - p) * d.conj()).re / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p + d * t - c).norm()
}
