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

/// Whether obstacle `o`, `dist` from `xi` (its centre's distance,
/// computed to a few ulps), surely does not hide from `xi` any point at
/// most `len` away: every point of such a segment is at least
/// `dist - len` from the centre, and that is farther than the radius by a
/// margin (`1e-9` of the coordinates' and lengths' sizes) that dwarfs any
/// rounding of [`blocks`], so that `blocks` would say `false` too. Not
/// finite: never sure.
#[inline]
pub fn surely_clear(o: &Obstacle, xi: Complex64, dist: f64, len: f64) -> bool {
    let scale = xi.re.abs() + xi.im.abs() + o.center.re.abs() + o.center.im.abs() + dist + len + o.radius;
    dist - o.radius - len > 1e-9 * scale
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

    /// What `surely_clear` calls clear, `blocks` never hides: random
    /// segments and obstacles near and far from the origin (to 1e12, where
    /// rounding is largest), many of them grazing.
    #[test]
    fn surely_clear_never_contradicts_blocks() {
        let mut u = crate::testing::uniforms(11);
        let (mut clear, mut grazing) = (0, 0);
        for trial in 0..200_000 {
            let far = [0.0, 1.0, 1e3, 1e6, 1e9, 1e12][trial % 6];
            let xi = c(far * (u() - 0.5), far * (u() - 0.5));
            let d = c(u() * 6.0 - 3.0, u() * 6.0 - 3.0);
            let len = d.norm();
            let a = 0.01 + u() * 2.0;
            // Centres from well inside reach to just past it.
            let dist = len + a + (u() - 0.3) * [1.0, 1e-6, 1e-9, 1e-12][trial % 4];
            let angle = u() * std::f64::consts::TAU;
            let o = Obstacle::new(xi + dist * c(angle.cos(), angle.sin()), a);
            let measured = (o.center - xi).norm();
            if surely_clear(&o, xi, measured, len) {
                clear += 1;
                assert!(!blocks(&o, xi, xi + d), "trial {trial}: called clear, but hidden");
            } else if dist > len + a {
                grazing += 1;
            }
        }
        // Both kinds occur: the test looks at the margin from both sides.
        assert!(clear > 20_000 && grazing > 10_000, "clear {clear}, grazing {grazing}");
    }
}
