//! Thresholding (MODEL.md section 3, `thresholded`): each obstacle's
//! correction to the free stream weighted by `s_k(r)`, 1 within `R_k` of
//! its centre, 0 beyond `2 R_k`, a smoothstep between, so that far
//! obstacles cost nothing.

/// The value of a term's weight in the thresholded method, `s(r)`: 1 for
/// `r <= R`, 0 for `r >= 2R`, the smoothstep between (NaN for NaN). Every
/// case is computed and one kept, without a branch: the velocity's loop
/// over the obstacles near a point would mispredict one (whether the point
/// is in a band is a coin's toss).
#[inline(always)]
pub fn threshold_weight(r: f64, big_r: f64) -> f64 {
    let t = (r - big_r) / big_r;
    let blend = 1.0 - (3.0 * t * t - 2.0 * t * t * t);
    let outer = if r >= 2.0 * big_r { 0.0 } else { blend };
    if r <= big_r { 1.0 } else { outer }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The weight written with branches, as MODEL.md states it.
    fn branches(r: f64, big_r: f64) -> f64 {
        if r <= big_r {
            1.0
        } else if r >= 2.0 * big_r {
            0.0
        } else {
            let t = (r - big_r) / big_r;
            1.0 - (3.0 * t * t - 2.0 * t * t * t)
        }
    }

    /// The branch-free form gives the branches' bits, at the band's edges,
    /// in it, past it and for NaN.
    #[test]
    fn the_select_form_is_the_weight() {
        let mut r = crate::testing::uniforms(5);
        for big_r in [1.0, 3.0, 0.7, 1e-3, 2.5e7] {
            let mut at = vec![0.0, big_r, 2.0 * big_r, f64::NAN, f64::INFINITY, -1.0];
            for k in [-3i64, -1, 1, 3] {
                for edge in [big_r, 2.0 * big_r] {
                    at.push(f64::from_bits((edge.to_bits() as i64 + k) as u64));
                }
            }
            at.extend((0..10_000).map(|_| 2.5 * big_r * r()));
            for x in at {
                let (a, b) = (branches(x, big_r), threshold_weight(x, big_r));
                assert!(
                    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                    "r = {x:e}, R = {big_r}: {a:e} against {b:e}"
                );
            }
        }
    }
}
