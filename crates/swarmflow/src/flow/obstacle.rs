//! Circular obstacles: the flow cylinder, the physical body, circulation,
//! and motion.

use super::motion::Motion;
use num_complex::Complex64;

/// A circular obstacle (MODEL.md section 2).
///
/// The flow is made tangent to the *flow cylinder* of radius `radius`; the
/// paper inflates it over the physical `body` for safety, so `body <= radius`.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// Centre `b`.
    pub center: Complex64,
    /// Flow-cylinder radius `a > 0`.
    pub radius: f64,
    /// Physical radius used for collisions, `0 < body <= radius`.
    pub body: f64,
    /// Constant circulation `C`: a vortex `i C ln((z - b)/a)` at the centre.
    pub circulation: f64,
    /// How the centre moves (`None`: it stays at `center`, which is then
    /// the centre at every time; otherwise `center` is the one at `t = 0`).
    pub motion: Option<Motion>,
    /// The velocity of the body at this instant, which the flow's normal
    /// velocity matches on the circle. 0 for a fixed obstacle; a field
    /// with a `motion` takes it from the motion at each time
    /// ([`Obstacle::at`] sets it), so it is only set by hand for a body
    /// frozen at an instant.
    pub velocity: Complex64,
    /// The thresholded method's `R_k` for this obstacle (`None`:
    /// `influence * radius`); `influence = "auto"` sets it from the
    /// geometry (MODEL.md section 10).
    pub threshold: Option<f64>,
}

impl Obstacle {
    /// An obstacle whose body is its flow cylinder and with no circulation.
    pub fn new(center: Complex64, radius: f64) -> Self {
        Obstacle {
            center,
            radius,
            body: radius,
            circulation: 0.0,
            motion: None,
            velocity: Complex64::new(0.0, 0.0),
            threshold: None,
        }
    }

    /// `R_k` of the thresholded method: [`Obstacle::threshold`], else
    /// `influence * radius`.
    #[inline]
    pub fn threshold_radius(&self, influence: f64) -> f64 {
        self.threshold.unwrap_or(influence * self.radius)
    }

    /// The same obstacle moving with `motion`.
    pub fn with_motion(mut self, motion: Motion) -> Self {
        if let Motion::Path(_) = &motion {
            self.center = motion.position(self.center, 0.0);
        }
        self.motion = Some(motion);
        self
    }

    /// Whether the obstacle moves.
    #[inline]
    pub fn moves(&self) -> bool {
        self.motion.is_some()
    }

    /// The centre at time `t`.
    #[inline]
    pub fn center_at(&self, t: f64) -> Complex64 {
        match &self.motion {
            None => self.center,
            Some(m) => m.position(self.center, t),
        }
    }

    /// The body's velocity at time `t`.
    #[inline]
    pub fn velocity_at(&self, t: f64) -> Complex64 {
        match &self.motion {
            None => self.velocity,
            Some(m) => m.velocity(t),
        }
    }

    /// The obstacle as it is at time `t`: centre `b(t)`, velocity `V(t)`,
    /// no motion (a fixed obstacle is returned as it is).
    pub fn at(&self, t: f64) -> Obstacle {
        Obstacle {
            center: self.center_at(t),
            velocity: self.velocity_at(t),
            motion: None,
            ..self.clone()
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
