//! The time-varying escape vortex of the paper's section 4 (MODEL.md
//! section 5): each obstacle's circulation `C_k(t) = C_k + K_k sin(omega
//! t)`, `K_k = gain * a_k * U`, which moves the stagnation points on its
//! circle so that no agent stays stuck on one.

use super::Field;

/// The time-varying escape vortex of the paper's section 4:
/// `C_k(t) = C_k + K_k sin(omega t)` with `K_k = gain * a_k * U`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Escape {
    /// `K_k / (a_k U)`; the paper uses 1.5.
    pub gain: f64,
    /// Angular frequency in rad/s.
    pub omega: f64,
}

impl Default for Escape {
    fn default() -> Self {
        Escape { gain: 1.5, omega: 1.0 }
    }
}

impl Field {
    /// Circulation of obstacle `k` at time `t`: `C_k + K_k sin(omega t)`.
    #[inline]
    pub fn circulation(&self, k: usize, t: f64) -> f64 {
        self.circulation_at(k, self.escape_factor(t))
    }

    /// Circulation of obstacle `k` for the escape factor `sin(omega t)`.
    #[inline]
    pub(super) fn circulation_at(&self, k: usize, escape_factor: f64) -> f64 {
        let c = self.spec.obstacles[k].circulation;
        match self.spec.escape {
            Some(_) => c + self.escape_amplitude[k] * escape_factor,
            None => c,
        }
    }

    /// The escape factor at `t`, once per evaluation; `None` when no
    /// obstacle can circulate (then no vortex term is evaluated at all).
    #[inline]
    pub(super) fn spin(&self, t: f64) -> Option<f64> {
        self.circulating.then(|| self.escape_factor(t))
    }

    #[inline]
    pub(super) fn escape_factor(&self, t: f64) -> f64 {
        match self.spec.escape {
            Some(e) => (e.omega * t).sin(),
            None => 0.0,
        }
    }
}
