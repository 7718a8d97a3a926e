//! Aggregates over runs: quantiles, moments, Wilson intervals.

use serde::{Deserialize, Serialize};

/// Summary of one metric over the runs of a point. All `None` when n = 0;
/// `std` (with n − 1) is `None` when n < 2.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct Summary {
    /// Number of defined values used.
    pub n: usize,
    /// Mean (summed in run order).
    pub mean: Option<f64>,
    /// Sample standard deviation.
    pub std: Option<f64>,
    /// Minimum.
    pub min: Option<f64>,
    /// 5 % quantile.
    pub p05: Option<f64>,
    /// Median.
    pub p50: Option<f64>,
    /// 95 % quantile.
    pub p95: Option<f64>,
    /// Maximum.
    pub max: Option<f64>,
}

/// Quantile of sorted data by linear interpolation between order
/// statistics (h = (n − 1)·q, the "type 7" definition).
pub fn quantile_sorted(sorted: &[f64], q: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    let h = (sorted.len() - 1) as f64 * q;
    let lo = h.floor() as usize;
    let hi = h.ceil() as usize;
    Some(sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo]))
}

/// Summarises values given in run order (`values` is reordered).
pub fn summarize(values: &mut [f64]) -> Summary {
    let n = values.len();
    if n == 0 {
        return Summary::default();
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    let std = (n >= 2).then(|| {
        let ss: f64 = values.iter().map(|v| (v - mean) * (v - mean)).sum();
        (ss / (n - 1) as f64).sqrt()
    });
    values.sort_unstable_by(f64::total_cmp);
    Summary {
        n,
        mean: Some(mean),
        std,
        min: values.first().copied(),
        p05: quantile_sorted(values, 0.05),
        p50: quantile_sorted(values, 0.5),
        p95: quantile_sorted(values, 0.95),
        max: values.last().copied(),
    }
}

/// The Wilson score 95 % interval for `k` successes in `n` trials
/// (z = 1.959963984540054). `[0, 1]` when n = 0.
pub fn wilson(k: u64, n: u64) -> Option<[f64; 2]> {
    if n == 0 {
        return None;
    }
    let z = 1.959_963_984_540_054_f64;
    let nf = n as f64;
    let p = k as f64 / nf;
    let z2 = z * z;
    let denom = 1.0 + z2 / nf;
    let centre = p + z2 / (2.0 * nf);
    let half = z * (p * (1.0 - p) / nf + z2 / (4.0 * nf * nf)).sqrt();
    Some([
        ((centre - half) / denom).max(0.0),
        ((centre + half) / denom).min(1.0),
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_known_values() {
        // No runs: no interval (a point that never ran has no statistics).
        assert_eq!(wilson(0, 0), None);
        // 0/10: [0, 0.2775]; 10/10: [0.7225, 1]; 5/10: [0.2366, 0.7634].
        let [lo, hi] = wilson(0, 10).unwrap();
        assert!(
            lo.abs() < 1e-12 && (hi - 0.277_532).abs() < 1e-5,
            "{lo} {hi}"
        );
        let [lo, hi] = wilson(10, 10).unwrap();
        assert!(
            (lo - 0.722_468).abs() < 1e-5 && (hi - 1.0).abs() < 1e-12,
            "{lo} {hi}"
        );
        let [lo, hi] = wilson(5, 10).unwrap();
        assert!(
            (lo - 0.236_593).abs() < 1e-5 && (hi - 0.763_407).abs() < 1e-5,
            "{lo} {hi}"
        );
    }

    #[test]
    fn quantiles_interpolate_linearly() {
        let mut v = vec![4.0, 1.0, 3.0, 2.0, 5.0];
        let s = summarize(&mut v);
        assert_eq!(s.p50, Some(3.0));
        assert!((s.p05.unwrap() - 1.2).abs() < 1e-12);
        assert!((s.p95.unwrap() - 4.8).abs() < 1e-12);
        assert!((s.std.unwrap() - 2.5f64.sqrt()).abs() < 1e-12);
        let one = summarize(&mut [7.0]);
        assert_eq!((one.n, one.std, one.p95), (1, None, Some(7.0)));
        assert_eq!(summarize(&mut []), Summary::default());
    }
}
