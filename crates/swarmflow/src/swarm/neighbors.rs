//! Who is a neighbour: the sensor range and the view (MODEL.md section 5).

use num_complex::Complex64;

/// Below this flow speed an agent has no direction and sees all around.
pub const MIN_DIRECTION_SPEED: f64 = 1e-12;

/// The unit direction of the flow velocity `v`, or `None` when it is too
/// slow to define one.
#[inline]
pub fn heading(v: Complex64) -> Option<Complex64> {
    let s = v.norm_sqr().sqrt();
    (s >= MIN_DIRECTION_SPEED).then(|| v / s)
}

/// Whether `x_j` is in front of `x_i` for heading `d` (`(x_j - x_i) . d > 0`);
/// always true without a heading.
#[inline]
pub fn in_front(xi: Complex64, xj: Complex64, d: Option<Complex64>) -> bool {
    match d {
        Some(d) => {
            let r = xj - xi;
            r.re * d.re + r.im * d.im > 0.0
        }
        None => true,
    }
}
