//! Gazi-Passino attraction and repulsion (paper eq. 10; Gazi and Passino,
//! "Stability analysis of swarms", IEEE TAC 48(4), 2003).

use num_complex::Complex64;

/// `g(y) = -y (k1 - k2 exp(-|y|^2 / k3))`: linear attraction, bounded
/// Gaussian repulsion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interaction {
    /// `k1 > 0`, the attraction.
    pub attraction: f64,
    /// `k2 >= 0`, the repulsion.
    pub repulsion: f64,
    /// `k3 > 0`, the spread of the repulsion.
    pub spread: f64,
}

impl Default for Interaction {
    fn default() -> Self {
        Interaction {
            attraction: 1.0,
            repulsion: 20.0,
            spread: 0.2,
        }
    }
}

impl Interaction {
    /// `g(y)` for `y = x_i - x_j`: the velocity agent `i` gets from `j`.
    #[inline]
    pub fn gazi_passino(&self, y: Complex64) -> Complex64 {
        -y * self.weight(y.norm_sqr())
    }

    /// `k1 - k2 exp(-d^2 / k3)` for `d2 = |y|^2`, so that `g(y) = -y` times
    /// it: positive beyond the equilibrium distance (attraction).
    #[inline]
    pub fn weight(&self, d2: f64) -> f64 {
        self.attraction - self.repulsion * (-d2 / self.spread).exp()
    }

    /// The distance at which two agents are in equilibrium,
    /// `sqrt(k3 ln(k2 / k1))` (`None` when `k2 <= k1`: no repulsion zone).
    pub fn equilibrium_distance(&self) -> Option<f64> {
        (self.repulsion > self.attraction).then(|| (self.spread * (self.repulsion / self.attraction).ln()).sqrt())
    }

    /// Gazi and Passino's bound on the swarm's size: every agent ends within
    /// `(k2 / k1) sqrt(k3 / 2) exp(-1/2)` of the centre.
    pub fn swarm_radius_bound(&self) -> f64 {
        self.repulsion / self.attraction * (self.spread / 2.0).sqrt() * (-0.5f64).exp()
    }
}
