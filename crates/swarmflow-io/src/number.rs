//! Numbers as text, fast: the bytes of Rust's `Display` (`format!("{v}")`)
//! from `ryu`'s and `itoa`'s digits. A trajectory file is mostly numbers,
//! and `Display`'s own shortest-digit search was half of a recorded run's
//! time.

use std::fmt::Write as _;

/// Appends `v` exactly as `format!("{v}")` writes it: the shortest digits
/// that read back as `v`, in plain decimal notation (no exponent), `-0`
/// for negative zero, `NaN`, `inf` and `-inf`.
pub fn push_f64(out: &mut String, v: f64) {
    if !v.is_finite() {
        let _ = write!(out, "{v}");
        return;
    }
    let mut buffer = ryu::Buffer::new();
    let text = buffer.format_finite(v);
    if may_tie(v, text) {
        let _ = write!(out, "{v}");
        return;
    }
    let bytes = text.as_bytes();
    // ryu writes an exponent only below 1e-5 and from 1e16 on, within its
    // last five bytes.
    let Some(e) = bytes.iter().rposition(|&b| b == b'e') else {
        // Plain already ("123.45", "0.001"), but for the ".0" of a whole number.
        out.push_str(if bytes.ends_with(b".0") { &text[..text.len() - 2] } else { text });
        return;
    };
    let (mantissa, exponent) = (&text[..e], &text[e + 1..]);
    let (negative, mantissa) = match mantissa.strip_prefix('-') {
        Some(rest) => (true, rest),
        None => (false, mantissa),
    };
    if negative {
        out.push('-');
    }
    // `d.ddd` times `10^e`: the digits, and how many of them come before
    // the decimal point.
    let (whole, fraction) = mantissa.split_once('.').unwrap_or((mantissa, ""));
    let Ok(exponent) = exponent.parse::<i64>() else {
        // Never (ryu writes a decimal exponent); `Display` itself then.
        out.truncate(out.len() - usize::from(negative));
        let _ = write!(out, "{v}");
        return;
    };
    let digits = whole.len() + fraction.len();
    let point = exponent + whole.len() as i64;
    let zeros = |out: &mut String, n: i64| out.extend(std::iter::repeat_n('0', n.max(0) as usize));
    if point <= 0 {
        // Below 1e-5: "0.0000" and the digits.
        out.push_str("0.");
        zeros(out, -point);
        out.push_str(whole);
        out.push_str(fraction);
    } else if point as usize >= digits {
        // From 1e16: the digits and zeros.
        out.push_str(whole);
        out.push_str(fraction);
        zeros(out, point - digits as i64);
    } else {
        // Never (ryu writes an exponent only below 1e-5 and from 1e16 on,
        // where the point is not among the digits); `Display` itself then.
        out.truncate(out.len() - usize::from(negative));
        let _ = write!(out, "{v}");
    }
}

/// Whether `v` may lie exactly halfway between two shortest candidates,
/// where `ryu` takes the even digit and `Display` the one above (for
/// example `1658206780088562.25`: "…562.2" and "…562.3"). Both candidates
/// read back as `v` only if a unit of their last digit is at most `v`'s
/// spacing, so the digits are 16 or more (15 here, to spare); and `v`
/// ends exactly on the digit after them, so its exact expansion has at most
/// 18 significant digits: `v = m 2^q` with `m` odd has those of `m 5^-q`
/// for `q < 0` (odd, so no trailing zero), at least 19 when `q < -26`.
/// Such `v` are written by `Display` itself (rare in a run's numbers:
/// integers and values of few binary digits with 15 or more decimal
/// digits).
fn may_tie(v: f64, text: &str) -> bool {
    let bits = v.to_bits();
    let field = ((bits >> 52) & 0x7ff) as i64;
    let fraction = bits & ((1u64 << 52) - 1);
    let (m, q) = if field == 0 {
        (fraction, -1074)
    } else {
        (fraction | (1u64 << 52), field - 1075)
    };
    if m == 0 || q + i64::from(m.trailing_zeros()) < -26 {
        return false;
    }
    let mantissa = text.split_once('e').map_or(text, |(m, _)| m);
    let mantissa = mantissa.strip_suffix(".0").unwrap_or(mantissa);
    let significant = mantissa.bytes().filter(u8::is_ascii_digit).skip_while(|&b| b == b'0').count();
    significant >= 15
}

/// Appends `n` as `format!("{n}")` writes it.
pub fn push_usize(out: &mut String, n: usize) {
    out.push_str(itoa::Buffer::new().format(n));
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(v: f64) {
        let mut got = String::new();
        push_f64(&mut got, v);
        assert_eq!(got, format!("{v}"), "bits {:#018x}", v.to_bits());
    }

    /// Every kind of `f64`: random bit patterns (every exponent,
    /// subnormals among them), the values a run writes (times on a grid of
    /// `dt`, positions, velocities), whole numbers, powers of ten and the
    /// limits.
    #[test]
    fn numbers_are_written_as_display_writes_them() {
        let mut s: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        for _ in 0..400_000 {
            check(f64::from_bits(next()));
        }
        for k in 0..20_000u64 {
            check(k as f64 * 0.01);
            check(k as f64 * 0.05 - 300.0);
            let u = (next() >> 11) as f64 / (1u64 << 53) as f64;
            check(1000.0 * u - 500.0);
            check(u * 1e-3);
            check((k as f64).powi(3));
        }
        // Halfway cases: values of few binary digits near 2^50..2^57
        // (quarters, halves, integers), where 17 digits may tie.
        for _ in 0..200_000 {
            let shift = (next() % 10) as i32 - 3;
            let m = (next() >> 11) | (1u64 << 52);
            check(m as f64 * 2f64.powi(shift));
            check(-(m as f64) * 2f64.powi(shift) / 8.0);
        }
        check(f64::from_bits(0x4317_9085_685d_83c9));
        for e in -330..=310 {
            for m in [1.0, 1.5, 2.0, 9.999_999_999_999_999, 1.234_567_890_123_456_7] {
                check(m * 10f64.powi(e));
                check(-m * 10f64.powi(e));
            }
        }
        for v in [
            0.0,
            -0.0,
            1.0,
            -1.0,
            f64::MIN_POSITIVE,
            f64::MAX,
            f64::MIN,
            f64::EPSILON,
            5e-324,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e15,
            1e16,
            1e17,
            123_456_789_012_345_680.0,
            0.1 + 0.2,
            1e-5,
            1e-6,
            1.5e-7,
        ] {
            check(v);
        }
    }

    #[test]
    fn counts_are_written_as_display_writes_them() {
        for n in [0usize, 1, 9, 10, 99, 100, 12_345, usize::MAX] {
            let mut got = String::new();
            push_usize(&mut got, n);
            assert_eq!(got, n.to_string());
        }
    }
}
