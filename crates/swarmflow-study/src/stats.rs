//! The statistics of a study: means with Student-t intervals, and
//! proportions with Wilson intervals, at 95%; and for comparisons on the
//! same seeds, paired tests: McNemar's exact test for paired outcomes
//! (with the Agresti-Min interval of the difference of rates) and the
//! Wilcoxon signed-rank test for paired measures (with the paired mean
//! difference's t interval).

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

/// McNemar's exact test of paired outcomes: `b` pairs where only the
/// first side succeeded, `c` where only the second did (the concordant
/// pairs say nothing about the difference). Under no difference the
/// discordant pairs split as a fair coin: the two-sided p-value is
/// `min(1, 2 P(X <= min(b, c)))`, `X ~ Binomial(b + c, 1/2)`; 1 with no
/// discordant pair.
pub fn mcnemar_exact(b: usize, c: usize) -> f64 {
    let n = b + c;
    if n == 0 {
        return 1.0;
    }
    let k = b.min(c);
    // P(X <= k) = sum_{i <= k} C(n, i) / 2^n, summed in logs (n may be large).
    let ln_half_n = -(n as f64) * std::f64::consts::LN_2;
    let mut ln_choose = 0.0; // ln C(n, 0)
    let mut tail = 0.0;
    for i in 0..=k {
        if i > 0 {
            ln_choose += ((n - i + 1) as f64).ln() - (i as f64).ln();
        }
        tail += (ln_choose + ln_half_n).exp();
    }
    (2.0 * tail).min(1.0)
}

/// The difference of two paired rates, `(b - c) / n` of `n` pairs (`b`:
/// only the first side succeeded, `c`: only the second), with Agresti and
/// Min's 95% interval ("Simple improved confidence intervals for comparing
/// matched proportions", Stat. Med. 24, 2005: the Wald interval after
/// adding 1/2 to every cell of the 2 x 2 table), within `[-1, 1]`.
pub fn paired_rate_difference(b: usize, c: usize, n: usize) -> Option<(f64, f64, f64)> {
    if n == 0 || b + c > n {
        return None;
    }
    let d = (b as f64 - c as f64) / n as f64;
    let (b, c, n) = (b as f64 + 0.5, c as f64 + 0.5, n as f64 + 2.0);
    let da = (b - c) / n;
    let se = ((b + c) - (b - c).powi(2) / n).max(0.0).sqrt() / n;
    Some((d, (da - Z975 * se).max(-1.0), (da + Z975 * se).min(1.0)))
}

/// The Wilcoxon signed-rank test of paired differences `d` (first minus
/// second): zeros are dropped, the others ranked by `|d|` (ties share
/// their mean rank), `W+` is the sum of the positive ones' ranks. The
/// two-sided p-value is exact (the distribution of `W+` over the `2^m`
/// sign patterns, counted) for `m <= 60` differences without ties, and
/// otherwise from the normal approximation with the tie correction and a
/// continuity correction of 1/2. Returns `(W+, m, p)`; `p = 1` with no
/// non-zero difference.
pub fn wilcoxon_signed_rank(d: &[f64]) -> (f64, usize, f64) {
    let mut nz: Vec<f64> = d.iter().copied().filter(|v| *v != 0.0 && v.is_finite()).collect();
    let m = nz.len();
    if m == 0 {
        return (0.0, 0, 1.0);
    }
    nz.sort_by(|a, b| a.abs().total_cmp(&b.abs()));
    // Mean ranks of runs of equal |d|.
    let mut ranks = vec![0.0; m];
    let mut ties = false;
    let mut tie_term = 0.0; // sum (t^3 - t) over tie groups
    let mut i = 0;
    while i < m {
        let mut j = i;
        while j + 1 < m && nz[j + 1].abs() == nz[i].abs() {
            j += 1;
        }
        let t = (j - i + 1) as f64;
        if j > i {
            ties = true;
            tie_term += t * t * t - t;
        }
        let rank = (i + j) as f64 / 2.0 + 1.0;
        ranks[i..=j].iter_mut().for_each(|r| *r = rank);
        i = j + 1;
    }
    let w_plus: f64 = nz.iter().zip(&ranks).filter(|(v, _)| **v > 0.0).map(|(_, r)| r).sum();
    let total = (m * (m + 1)) as f64 / 2.0;
    let p = if !ties && m <= 60 {
        // counts[w]: sign patterns of ranks 1..=m with W+ = w.
        let max = m * (m + 1) / 2;
        let mut counts = vec![0.0f64; max + 1];
        counts[0] = 1.0;
        for r in 1..=m {
            for w in (r..=max).rev() {
                counts[w] += counts[w - r];
            }
        }
        let all = 2f64.powi(m as i32);
        let low = w_plus.min(total - w_plus).round() as usize;
        let tail: f64 = counts[..=low].iter().sum::<f64>() / all;
        (2.0 * tail).min(1.0)
    } else {
        let mean = total / 2.0;
        let var = (m * (m + 1) * (2 * m + 1)) as f64 / 24.0 - tie_term / 48.0;
        if var <= 0.0 {
            1.0
        } else {
            let z = ((w_plus - mean).abs() - 0.5).max(0.0) / var.sqrt();
            (2.0 * normal_upper_tail(z)).min(1.0)
        }
    };
    (w_plus, m, p)
}

/// `P(Z > z)` of a standard normal (`erfc(z / sqrt 2) / 2`).
pub fn normal_upper_tail(z: f64) -> f64 {
    0.5 * libm::erfc(z / std::f64::consts::SQRT_2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mcnemar_matches_the_binomial_it_is() {
        // 5 discordant pairs all one way: 2 / 32 (the 0.0625).
        assert!((mcnemar_exact(5, 0) - 0.0625).abs() < 1e-15);
        assert!((mcnemar_exact(0, 5) - 0.0625).abs() < 1e-15);
        // 8 against 1: 2 (1 + 9) / 512 = 0.0390625.
        assert!((mcnemar_exact(8, 1) - 0.039_062_5).abs() < 1e-14);
        assert_eq!(mcnemar_exact(0, 0), 1.0);
        assert_eq!(mcnemar_exact(3, 3), 1.0);
        // A large table: 60 against 40, two-sided exact p = 0.0569 (R's
        // binom.test(40, 100): 0.05689).
        assert!((mcnemar_exact(60, 40) - 0.056_888).abs() < 1e-5, "{}", mcnemar_exact(60, 40));
    }

    #[test]
    fn the_paired_rate_difference_has_agresti_mins_interval() {
        // Worked by hand: b = 150, c = 86 of 1600 pairs; with 1/2 added to
        // each cell, (64 / 1602) -+ 1.96 sqrt(237 - 64^2 / 1602) / 1602.
        let (d, lo, hi) = paired_rate_difference(150, 86, 1600).unwrap();
        assert!((d - 0.04).abs() < 1e-12);
        assert!((lo - 0.021_217).abs() < 1e-5 && (hi - 0.058_683).abs() < 1e-5, "{lo} {hi}");
        let (d, lo, hi) = paired_rate_difference(0, 5, 20).unwrap();
        assert!((d + 0.25).abs() < 1e-12 && lo >= -1.0 && hi < 0.0, "{lo} {hi}");
        assert!(paired_rate_difference(3, 3, 2).is_none());
    }

    #[test]
    fn wilcoxon_matches_the_published_tables_and_its_approximation() {
        // The table of critical values (two-sided 0.05): n = 10, T = 8:
        // P(W+ <= 8) = 25 / 1024 exactly.
        let d: Vec<f64> = (1..=10).map(|r| if r <= 3 || r == 5 { r as f64 } else { -(r as f64) }).collect();
        // W+ = 1 + 2 + 3 + 5 = 11; P(W+ <= 11) for n = 10 is 54 / 1024.
        let (w, m, p) = wilcoxon_signed_rank(&d);
        assert_eq!((w, m), (11.0, 10));
        assert!((p - 2.0 * 54.0 / 1024.0).abs() < 1e-12, "{p}");
        let d: Vec<f64> = (1..=10).map(|r| if r == 8 { r as f64 } else { -(r as f64) }).collect();
        let (w, _, p) = wilcoxon_signed_rank(&d);
        assert_eq!(w, 8.0);
        assert!((p - 2.0 * 25.0 / 1024.0).abs() < 1e-12, "{p}");
        // n = 20: the critical value at two-sided 0.05 is 52: P(W+ <= 52) <= 0.025 < P(W+ <= 53).
        let signs = |w: usize| -> Vec<f64> {
            // Ranks summing to w taken positive, greedily from the top.
            let mut left = w;
            (1..=20)
                .rev()
                .map(|r| {
                    if r <= left {
                        left -= r;
                        r as f64
                    } else {
                        -(r as f64)
                    }
                })
                .collect()
        };
        assert!(wilcoxon_signed_rank(&signs(52)).2 <= 0.05);
        assert!(wilcoxon_signed_rank(&signs(53)).2 > 0.05);
        // Ties: the normal approximation (Wikipedia's worked example has
        // pairs with differences 15, -7, 5, 20, 0, -9, 17, -12, 5, -10:
        // W+ = 27 of 9 non-zero, not significant).
        let (w, m, p) = wilcoxon_signed_rank(&[15.0, -7.0, 5.0, 20.0, 0.0, -9.0, 17.0, -12.0, 5.0, -10.0]);
        assert_eq!((w, m), (27.0, 9));
        assert!(p > 0.5 && p < 0.7, "{p}");
        assert_eq!(wilcoxon_signed_rank(&[0.0, 0.0]), (0.0, 0, 1.0));
        // The normal tail.
        assert!((normal_upper_tail(1.959_963_984_540_054) - 0.025).abs() < 1e-12);
    }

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
