//! Repellent obstacle profiles (paper eq. 12, after Gazi and Passino 2004):
//! the gradient of a Gaussian `sigma(y) = -(A/2) exp(-|y - c|^2 / l)`,
//! signed so that it pushes away from the obstacle (MODEL.md section 5).

use num_complex::Complex64;

/// A repellent profile on an obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Repellent {
    /// `A > 0`.
    pub strength: f64,
    /// `l > 0`.
    pub width: f64,
    /// Acts while `|x - b| <= reach * a` (the paper's `m`, `1 <= m <= 1.5`).
    pub reach: f64,
}

impl Repellent {
    /// `(A / l) (x - b) exp(-|x - b|^2 / l)` while `|x - b| <= reach * a`, else 0.
    #[inline]
    pub fn push(&self, x: Complex64, center: Complex64, radius: f64) -> Complex64 {
        self.push_within(x, center, radius).unwrap_or(Complex64::new(0.0, 0.0))
    }

    /// [`Repellent::push`] where `x` is within reach, `None` past it (so
    /// that a sum of pushes does not depend on how many repellents out of
    /// reach it was handed: adding a zero push would turn a `-0.0` into
    /// `+0.0`).
    #[inline]
    pub fn push_within(&self, x: Complex64, center: Complex64, radius: f64) -> Option<Complex64> {
        let y = x - center;
        let r2 = y.norm_sqr();
        let reach = self.reach * radius;
        if r2 > reach * reach {
            return None;
        }
        Some(y * (self.strength / self.width * (-r2 / self.width).exp()))
    }
}
