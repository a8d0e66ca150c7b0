//! Random connectivity (paper eq. 13): follow one neighbour `m` drawn with
//! probability `p(m) = (1 / d_m) / sum_k (1 / d_k)`.

/// Picks the index into `distances` for a uniform draw `u` in `[0, 1)`:
/// the first `m` whose cumulative probability exceeds `u`. `None` when
/// there is no candidate. Zero distances (coincident agents) get all the
/// weight between them.
pub fn choose(distances: &[f64], u: f64) -> Option<usize> {
    choose_with(distances, |d| *d, u)
}

/// [`choose`] over any candidates, with `distance` reading each one's
/// distance (no allocation).
pub fn choose_with<T>(items: &[T], distance: impl Fn(&T) -> f64, u: f64) -> Option<usize> {
    if items.is_empty() {
        return None;
    }
    let zeros = items.iter().filter(|c| distance(c) <= 0.0).count();
    if zeros > 0 {
        let pick = ((u * zeros as f64) as usize).min(zeros - 1);
        return items
            .iter()
            .enumerate()
            .filter(|(_, c)| distance(c) <= 0.0)
            .nth(pick)
            .map(|(m, _)| m);
    }
    let total: f64 = items.iter().map(|c| 1.0 / distance(c)).sum();
    let target = u * total;
    let mut acc = 0.0;
    for (m, c) in items.iter().enumerate() {
        acc += 1.0 / distance(c);
        if target < acc {
            return Some(m);
        }
    }
    Some(items.len() - 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's worked example after eq. 13: d = 4 and 6 give p = 3/5
    /// and 2/5, and a draw of 0.45 picks the first.
    #[test]
    fn paper_example() {
        assert_eq!(choose(&[4.0, 6.0], 0.45), Some(0));
        assert_eq!(choose(&[4.0, 6.0], 0.59), Some(0));
        assert_eq!(choose(&[4.0, 6.0], 0.61), Some(1));
        assert_eq!(choose(&[], 0.3), None);
    }
}
