//! Summary statistics of measured samples (times, counts), shared by every
//! report that prints a median or a tail.

/// The `q`-quantile (`0 <= q <= 1`) of ascending `sorted` samples: the
/// sample at rank `round((n - 1) q)` (so the median of an even count is the
/// upper middle sample). 0 for no samples.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let k = ((sorted.len() as f64 - 1.0) * q).round() as usize;
    sorted[k.min(sorted.len() - 1)]
}

/// Sorts `samples` ascending (NaN last) and returns them.
pub fn sorted(mut samples: Vec<f64>) -> Vec<f64> {
    samples.sort_by(f64::total_cmp);
    samples
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_is_the_upper_middle_and_p99_rounds() {
        assert_eq!(quantile(&[1.0, 2.0, 3.0, 4.0], 0.5), 3.0);
        assert_eq!(quantile(&[1.0, 2.0, 3.0], 0.5), 2.0);
        let xs: Vec<f64> = (0..200).map(f64::from).collect();
        assert_eq!(quantile(&xs, 0.99), 197.0);
        assert_eq!(quantile(&[], 0.5), 0.0);
    }
}
