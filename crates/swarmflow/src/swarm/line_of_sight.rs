//! Connectivity testing (paper section 5.2, Fig. 5): a neighbour is dropped
//! when the segment joining the two agents passes closer than `a_k` to the
//! centre of obstacle `k`.

use crate::flow::Obstacle;
use crate::geometry::segment_point_distance2;
use num_complex::Complex64;

/// Whether obstacle `o` hides `xj` from `xi`.
#[inline]
pub fn blocks(o: &Obstacle, xi: Complex64, xj: Complex64) -> bool {
    segment_point_distance2(xi, xj, o.center) < o.radius * o.radius
}

/// Whether any of `obstacles` hides `xj` from `xi`.
#[inline]
pub fn blocked<'a>(obstacles: impl IntoIterator<Item = &'a Obstacle>, xi: Complex64, xj: Complex64) -> bool {
    obstacles.into_iter().any(|o| blocks(o, xi, xj))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(x: f64, y: f64) -> Complex64 {
        Complex64::new(x, y)
    }

    #[test]
    fn segments_that_cross_graze_and_miss() {
        let o = Obstacle::new(c(0.0, 0.0), 1.0);
        // Crosses through the middle.
        assert!(blocks(&o, c(-3.0, 0.0), c(3.0, 0.0)));
        // Passes at 0.999 of the radius: blocked; at 1.001: clear.
        assert!(blocks(&o, c(-3.0, 0.999), c(3.0, 0.999)));
        assert!(!blocks(&o, c(-3.0, 1.001), c(3.0, 1.001)));
        // Exactly tangent: not closer than a, so not blocked.
        assert!(!blocks(&o, c(-3.0, 1.0), c(3.0, 1.0)));
        // Both ends on one side, the line would cross but the segment stops short.
        assert!(!blocks(&o, c(-5.0, 0.0), c(-1.5, 0.0)));
        // One end inside the disk.
        assert!(blocks(&o, c(0.5, 0.0), c(4.0, 4.0)));
        // The paper's Fig. 5 situation: two robots on either side of an obstacle.
        assert!(blocked([&o, &Obstacle::new(c(10.0, 0.0), 1.0)], c(0.0, -2.0), c(0.0, 2.0)));
        assert!(!blocked([&Obstacle::new(c(10.0, 0.0), 1.0)], c(0.0, -2.0), c(0.0, 2.0)));
    }
}
