//! The Milne-Thomson circle theorem (paper eq. 5; MODEL.md section 3).
//!
//! For a free stream `f` with no singularity in the disk `|z - b| <= a`, the
//! complex potential `f(z) + I[f](z)` with
//!
//! `I[f](z) = conj(f(a^2 / conj(z - b) + b))`
//!
//! has the circle `|z - b| = a` as a streamline. For the uniform flow
//! `U e^{-i alpha} z` the image is the doublet `U e^{i alpha} a^2 / (z - b)`
//! (plus the constant `U e^{i alpha} conj(b)`, which the paper's eq. 5 keeps);
//! for a sink at `s` it is a sink at the inverse point `b + a^2 / conj(s - b)`
//! plus a source at the centre.

use super::elements::FreeStream;
use num_complex::Complex64;

/// The inverse point of `z` in the circle of centre `b` and radius `a`:
/// `b + a^2 / conj(z - b)`.
#[inline]
pub fn inverse_point(z: Complex64, b: Complex64, a2: f64) -> Complex64 {
    b + a2 / (z - b).conj()
}

/// The image `I[f](z)` of the free stream in the circle `(b, a)`.
#[inline]
pub fn image_w(f: &FreeStream, z: Complex64, b: Complex64, a2: f64) -> Complex64 {
    f.w(inverse_point(z, b, a2)).conj()
}

/// `I[f]'(z) = -a^2 / (z - b)^2 * conj(f'(zeta))`, `zeta` the inverse point.
#[inline]
pub fn image_dw(f: &FreeStream, z: Complex64, b: Complex64, a2: f64) -> Complex64 {
    image_dw_from(f, z - b, b, a2)
}

/// [`image_dw`] at `z = b + r`, from the offset `r` itself (exact where
/// `b + r` would round at the scale of `b`).
#[inline]
pub(crate) fn image_dw_from(f: &FreeStream, r: Complex64, b: Complex64, a2: f64) -> Complex64 {
    if f.sinks.is_empty() {
        // Uniform flow alone: the doublet's derivative, one division.
        let c = f.uniform.map_or(Complex64::new(0.0, 0.0), |u| u.coefficient().conj());
        return -a2 * c / (r * r);
    }
    let zeta = b + a2 / r.conj();
    -a2 / (r * r) * f.dw(zeta).conj()
}

/// `I[f]''(z) = 2 a^2 / (z-b)^3 conj(f'(zeta)) + a^4 / (z-b)^4 conj(f''(zeta))`.
#[inline]
pub fn image_d2w(f: &FreeStream, z: Complex64, b: Complex64, a2: f64) -> Complex64 {
    let r = z - b;
    let zeta = b + a2 / r.conj();
    let r2 = r * r;
    2.0 * a2 / (r2 * r) * f.dw(zeta).conj() + a2 * a2 / (r2 * r2) * f.d2w(zeta).conj()
}
