//! The elementary flows of the paper's section 2: uniform flow, sinks and
//! vortices, and the free stream they add up to.
//!
//! Signs follow the paper (and MODEL.md section 1): a sink of strength `C` at
//! `s` is `-C ln(z - s)`, a vortex of strength `C` at `b` is `i C ln(z - b)`,
//! which turns clockwise for `C > 0`; a uniform flow of speed `U` at angle
//! `alpha` is `U e^{-i alpha} z`.

use num_complex::Complex64;

/// A uniform flow `U e^{-i alpha} z` (paper section 2, `f_u = U z`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Uniform {
    /// Speed `U >= 0`.
    pub speed: f64,
    /// Direction of travel, radians counter-clockwise from the x axis.
    pub angle: f64,
}

impl Uniform {
    /// The constant `U e^{-i alpha}`, which is `w'(z)` of this flow.
    #[inline]
    pub fn coefficient(&self) -> Complex64 {
        Complex64::from_polar(self.speed, -self.angle)
    }
    /// The unit vector of the flow direction, `e^{i alpha}`.
    #[inline]
    pub fn direction(&self) -> Complex64 {
        Complex64::from_polar(1.0, self.angle)
    }
}

/// A sink `-C ln(z - s)`: a goal that draws the flow in with speed `C / r`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sink {
    /// Position `s`.
    pub at: Complex64,
    /// Strength `C > 0`.
    pub strength: f64,
    /// Agents closer than this to the sink have arrived (0: never).
    pub capture: f64,
}

impl Sink {
    /// Whether an agent at `z` is captured: within a positive `capture`
    /// radius, the edge included.
    #[inline]
    pub fn captures(&self, z: Complex64) -> bool {
        self.capture > 0.0 && (z - self.at).norm_sqr() <= self.capture * self.capture
    }
}

/// The free stream `f(z)`: the uniform flow plus the sinks (MODEL.md section 2).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FreeStream {
    /// The uniform part, if any.
    pub uniform: Option<Uniform>,
    /// The goals.
    pub sinks: Vec<Sink>,
}

impl FreeStream {
    /// `f(z)`, with principal branches of the logarithms.
    #[inline]
    pub fn w(&self, z: Complex64) -> Complex64 {
        let mut w = Complex64::new(0.0, 0.0);
        if let Some(u) = &self.uniform {
            w += u.coefficient() * z;
        }
        for s in &self.sinks {
            w -= s.strength * (z - s.at).ln();
        }
        w
    }

    /// `f'(z)`.
    #[inline]
    pub fn dw(&self, z: Complex64) -> Complex64 {
        let mut d = match &self.uniform {
            Some(u) => u.coefficient(),
            None => Complex64::new(0.0, 0.0),
        };
        for s in &self.sinks {
            d -= s.strength / (z - s.at);
        }
        d
    }

    /// `f''(z)`.
    #[inline]
    pub fn d2w(&self, z: Complex64) -> Complex64 {
        let mut d = Complex64::new(0.0, 0.0);
        for s in &self.sinks {
            let r = z - s.at;
            d += s.strength / (r * r);
        }
        d
    }

    /// The uniform speed, or 0.
    pub fn uniform_speed(&self) -> f64 {
        self.uniform.map_or(0.0, |u| u.speed)
    }
}
