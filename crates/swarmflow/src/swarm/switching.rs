//! Switching control (paper section 5.2, Fig. 8): while any agent is near an
//! obstacle, every agent follows the streamlines alone.

use crate::flow::Obstacle;
use num_complex::Complex64;

/// Whether any of `positions` is within `distance` of any obstacle's flow
/// cylinder (`|x_i - b_k| - a_k < distance`).
pub fn any_near(xs: &[f64], ys: &[f64], obstacles: &[Obstacle], distance: f64) -> bool {
    xs.iter().zip(ys).any(|(&x, &y)| {
        let z = Complex64::new(x, y);
        obstacles.iter().any(|o| crate::geometry::abs(z - o.center) - o.radius < distance)
    })
}
