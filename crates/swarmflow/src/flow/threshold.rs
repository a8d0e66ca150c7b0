//! Thresholding (MODEL.md section 3, `thresholded`): each obstacle's
//! correction to the free stream weighted by `s_k(r)`, 1 within `R_k` of
//! its centre, 0 beyond `2 R_k`, a smoothstep between, so that far
//! obstacles cost nothing.

/// The value of a term's weight in the thresholded method, `s(r)`.
#[inline]
pub fn threshold_weight(r: f64, big_r: f64) -> f64 {
    if r <= big_r {
        1.0
    } else if r >= 2.0 * big_r {
        0.0
    } else {
        let t = (r - big_r) / big_r;
        1.0 - (3.0 * t * t - 2.0 * t * t * t)
    }
}
