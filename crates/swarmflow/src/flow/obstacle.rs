//! Circular obstacles: the flow cylinder, the physical body, circulation.

use num_complex::Complex64;

/// A circular obstacle (MODEL.md section 2).
///
/// The flow is made tangent to the *flow cylinder* of radius `radius`; the
/// paper inflates it over the physical `body` for safety, so `body <= radius`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    /// Centre `b`.
    pub center: Complex64,
    /// Flow-cylinder radius `a > 0`.
    pub radius: f64,
    /// Physical radius used for collisions, `0 < body <= radius`.
    pub body: f64,
    /// Constant circulation `C`: a vortex `i C ln((z - b)/a)` at the centre.
    pub circulation: f64,
}

impl Obstacle {
    /// An obstacle whose body is its flow cylinder and with no circulation.
    pub fn new(center: Complex64, radius: f64) -> Self {
        Obstacle {
            center,
            radius,
            body: radius,
            circulation: 0.0,
        }
    }

    /// The same obstacle with circulation `c`.
    pub fn with_circulation(mut self, c: f64) -> Self {
        self.circulation = c;
        self
    }

    /// Whether `z` is strictly inside the flow cylinder.
    #[inline]
    pub fn contains(&self, z: Complex64) -> bool {
        (z - self.center).norm_sqr() < self.radius * self.radius
    }

    /// The distance from `z` to the body's surface (negative inside).
    #[inline]
    pub fn clearance(&self, z: Complex64) -> f64 {
        crate::geometry::abs(z - self.center) - self.body
    }
}
