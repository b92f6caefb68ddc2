//! Summary statistics of relative cost gaps.

use serde::Serialize;

/// Mean, median and extremes of a sample of gaps (in %); all `None` for an
/// empty sample.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct GapStats {
    /// Number of values.
    pub count: usize,
    /// Arithmetic mean.
    pub mean: Option<f64>,
    /// Median (mean of the two middle values for an even count).
    pub median: Option<f64>,
    /// Smallest value.
    pub min: Option<f64>,
    /// Largest value.
    pub max: Option<f64>,
}

impl GapStats {
    /// Statistics of `values` (order irrelevant; NaN never occurs here because
    /// every gap is computed from finite costs with a positive denominator).
    pub(crate) fn of(values: &[f64]) -> GapStats {
        if values.is_empty() {
            return GapStats::default();
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let median = if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        };
        GapStats {
            count: n,
            mean: Some(v.iter().sum::<f64>() / n as f64),
            median: Some(median),
            min: Some(v[0]),
            max: Some(v[n - 1]),
        }
    }
}

/// `(mean(a) / mean(b) − 1) · 100`, `None` when empty or `mean(b) <= 0`.
pub(crate) fn ratio_of_means_percent(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.is_empty() || a.len() != b.len() {
        return None;
    }
    let (sa, sb): (f64, f64) = (a.iter().sum(), b.iter().sum());
    (sb > 0.0).then(|| (sa / sb - 1.0) * 100.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn odd_even_and_empty() {
        let s = GapStats::of(&[3.0, 1.0, 2.0]);
        assert_eq!(
            (s.count, s.mean, s.median, s.min, s.max),
            (3, Some(2.0), Some(2.0), Some(1.0), Some(3.0))
        );
        let e = GapStats::of(&[4.0, 1.0, 2.0, 10.0]);
        assert_eq!((e.median, e.mean), (Some(3.0), Some(4.25)));
        assert_eq!(GapStats::of(&[]), GapStats::default());
    }

    #[test]
    fn ratio_of_means() {
        assert_eq!(
            ratio_of_means_percent(&[2.0, 4.0], &[1.0, 2.0]),
            Some(100.0)
        );
        assert_eq!(ratio_of_means_percent(&[1.0], &[0.0]), None);
        assert_eq!(ratio_of_means_percent(&[], &[]), None);
    }
}
