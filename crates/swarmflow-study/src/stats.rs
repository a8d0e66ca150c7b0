//! The statistics of a study: means with Student-t intervals, and
//! proportions with Wilson intervals, at 95%.

/// `t_{0.975, df}` for `df = 1 ..= 30` (the usual table, to four places);
/// past 30 the value for the degrees of freedom is interpolated in `1/df`
/// towards the normal's 1.96 (good to 1e-3).
const T975: [f64; 30] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093,
    2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
];

/// The normal quantile at 0.975.
pub const Z975: f64 = 1.959_963_984_540_054;

/// `t_{0.975, df}` (`df >= 1`).
pub fn t975(df: usize) -> f64 {
    match df {
        0 => f64::NAN,
        1..=30 => T975[df - 1],
        _ => Z975 + (T975[29] - Z975) * 30.0 / df as f64,
    }
}

/// Mean, sample standard deviation and the 95% interval of the mean
/// (`mean -+ t s / sqrt(n)`) of `values`; `None` where there is none (no
/// value; one value has a mean but no spread or interval: NaN there).
pub fn mean_interval(values: &[f64]) -> Option<(f64, f64, f64, f64)> {
    let n = values.len();
    if n == 0 {
        return None;
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    if n == 1 {
        return Some((mean, f64::NAN, f64::NAN, f64::NAN));
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let sd = var.sqrt();
    let half = t975(n - 1) * sd / (n as f64).sqrt();
    Some((mean, sd, mean - half, mean + half))
}

/// The Wilson score interval at 95% of `k` successes in `n` trials
/// (`None` for `n = 0`).
pub fn wilson(k: usize, n: usize) -> Option<(f64, f64)> {
    if n == 0 {
        return None;
    }
    let (n, p, z) = (n as f64, k as f64 / n as f64, Z975);
    let denom = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denom;
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / denom;
    Some(((centre - half).max(0.0), (centre + half).min(1.0)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intervals_match_known_values() {
        // 2, 4, 4, 4, 5, 5, 7, 9: mean 5, s = 2.138, t_7 = 2.365.
        let (m, s, lo, hi) = mean_interval(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]).unwrap();
        assert_eq!(m, 5.0);
        assert!((s - 2.138_089_935).abs() < 1e-9);
        assert!((hi - m - 2.365 * s / 8f64.sqrt()).abs() < 1e-12 && (m - lo - (hi - m)).abs() < 1e-12);
        assert!(mean_interval(&[]).is_none());
        assert!(mean_interval(&[3.0]).unwrap().1.is_nan());
        // Wilson, 0 of 20: [0, 0.161]; 20 of 20: [0.839, 1]; 5 of 10: [0.237, 0.763].
        let (lo, hi) = wilson(0, 20).unwrap();
        assert!(lo == 0.0 && (hi - 0.1611).abs() < 1e-4, "{hi}");
        let (lo, hi) = wilson(20, 20).unwrap();
        assert!((lo - 0.8389).abs() < 1e-4 && (hi - 1.0).abs() < 1e-12, "{lo} {hi}");
        let (lo, hi) = wilson(5, 10).unwrap();
        assert!((lo - 0.2366).abs() < 1e-4 && (hi - 0.7634).abs() < 1e-4);
        assert!((t975(1000) - 1.962).abs() < 2e-3);
    }
}
