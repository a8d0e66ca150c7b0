//! Connectivity testing (paper section 5.2, Fig. 5): a neighbour is dropped
//! when the segment joining the two agents passes closer than `a_k` to the
//! centre of obstacle `k`.

use crate::flow::Obstacle;
use crate::geometry::segment_point_distance;
use num_complex::Complex64;

/// Whether obstacle `o` hides `xj` from `xi`.
#[inline]
pub fn blocks(o: &Obstacle, xi: Complex64, xj: Complex64) -> bool {
    segment_point_distance(xi, xj, o.center) < o.radius
}

/// Whether any of `obstacles` hides `xj` from `xi`.
#[inline]
pub fn blocked<'a>(obstacles: impl IntoIterator<Item = &'a Obstacle>, xi: Complex64, xj: Complex64) -> bool {
    obstacles.into_iter().any(|o| blocks(o, xi, xj))
}
