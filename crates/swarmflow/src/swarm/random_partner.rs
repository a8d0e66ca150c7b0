//! Random connectivity (paper eq. 13): follow one neighbour `m` drawn with
//! probability `p(m) = (1 / d_m) / sum_k (1 / d_k)`.

/// Picks the index into `distances` for a uniform draw `u` in `[0, 1)`:
/// the first `m` whose cumulative probability exceeds `u`. `None` when
/// there is no candidate. Zero distances (coincident agents) get all the
/// weight between them.
pub fn choose(distances: &[f64], u: f64) -> Option<usize> {
    if distances.is_empty() {
        return None;
    }
    if distances.iter().any(|&d| d <= 0.0) {
        let zeros: Vec<usize> = (0..distances.len()).filter(|&m| distances[m] <= 0.0).collect();
        let pick = ((u * zeros.len() as f64) as usize).min(zeros.len() - 1);
        return Some(zeros[pick]);
    }
    let total: f64 = distances.iter().map(|d| 1.0 / d).sum();
    let target = u * total;
    let mut acc = 0.0;
    for (m, d) in distances.iter().enumerate() {
        acc += 1.0 / d;
        if target < acc {
            return Some(m);
        }
    }
    Some(distances.len() - 1)
}
