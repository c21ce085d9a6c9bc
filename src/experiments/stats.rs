//! Statistics of Monte Carlo metrics over realizations (SPEC 9): the mean with a 95%
//! Student-t confidence half-width, and the median.
//!
//! ```text
//! mean = Σxᵢ/R,   s² = Σ(xᵢ − mean)²/(R − 1),   CI95 = t_{0.975, R−1} · s/√R
//! ```
//!
//! Values are folded in realization order (Welford's update), so the result does not depend
//! on how realizations were spread over threads. The exact median needs the values
//! themselves: one number per realization is kept, never a trace.

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, StudentsT};

/// Mean, 95% confidence half-width and median of one metric at one point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Number of values.
    pub count: u64,
    /// Sample mean.
    pub mean: f64,
    /// Half-width of the 95% Student-t confidence interval of the mean; `None` for fewer
    /// than two values.
    pub ci95: Option<f64>,
    /// Sample median (mean of the middle two for an even count).
    pub median: f64,
}

/// Accumulates one metric over realizations in order.
#[derive(Debug, Clone, Default)]
pub struct Accumulator {
    count: u64,
    mean: f64,
    squares: f64,
    values: Vec<f64>,
}

impl Accumulator {
    /// An empty accumulator with room for `capacity` values.
    pub fn with_capacity(capacity: usize) -> Self {
        Self {
            values: Vec::with_capacity(capacity),
            ..Self::default()
        }
    }

    /// Adds the next realization's value (Welford's numerically stable update).
    pub fn push(&mut self, x: f64) {
        self.count += 1;
        let delta = x - self.mean;
        self.mean += delta / self.count as f64;
        self.squares += delta * (x - self.mean);
        self.values.push(x);
    }

    /// The summary of the values so far; `None` when empty.
    pub fn summary(&self) -> Option<Summary> {
        if self.count == 0 {
            return None;
        }
        let mut sorted = self.values.clone();
        sorted.sort_by(f64::total_cmp);
        let mid = sorted.len() / 2;
        let median = if sorted.len() % 2 == 1 {
            sorted[mid]
        } else {
            0.5 * (sorted[mid - 1] + sorted[mid])
        };
        let ci95 = (self.count >= 2).then(|| {
            let variance = self.squares / (self.count - 1) as f64;
            t_quantile_975(self.count - 1) * (variance / self.count as f64).sqrt()
        });
        Some(Summary {
            count: self.count,
            mean: self.mean,
            ci95,
            median,
        })
    }
}

/// The 0.975 quantile of Student's t with `dof` degrees of freedom.
pub fn t_quantile_975(dof: u64) -> f64 {
    StudentsT::new(0.0, 1.0, dof as f64)
        .expect("positive degrees of freedom")
        .inverse_cdf(0.975)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Tabulated t quantiles (e.g. NIST/SEMATECH handbook, table of t critical values).
    #[test]
    fn t_quantiles_match_tables() {
        for (dof, t) in [
            (1, 12.706),
            (7, 2.365),
            (10, 2.228),
            (49, 2.010),
            (100, 1.984),
        ] {
            assert!((t_quantile_975(dof) - t).abs() < 1e-3, "dof {dof}");
        }
    }

    #[test]
    fn summary_of_small_samples() {
        let mut acc = Accumulator::default();
        for x in [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0] {
            acc.push(x);
        }
        let s = acc.summary().unwrap();
        assert_eq!(s.mean, 5.0);
        assert_eq!(s.median, 4.5);
        // s² = 32/7; half-width t_{7}·s/√8.
        let expected = 2.364624251592785 * (32.0f64 / 7.0 / 8.0).sqrt();
        assert!((s.ci95.unwrap() - expected).abs() < 1e-9);
        let mut one = Accumulator::default();
        one.push(3.0);
        let s = one.summary().unwrap();
        assert_eq!((s.mean, s.median, s.ci95), (3.0, 3.0, None));
        assert!(Accumulator::default().summary().is_none());
    }

    /// Welford's update against the two-pass formula on values with a large common offset,
    /// where the naive Σx² − (Σx)²/n loses all digits.
    #[test]
    fn welford_is_stable() {
        let mut acc = Accumulator::default();
        let values: Vec<f64> = (0..1000).map(|i| 1e9 + (i % 7) as f64).collect();
        for &v in &values {
            acc.push(v);
        }
        let mean = values.iter().sum::<f64>() / 1000.0;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 999.0;
        let s = acc.summary().unwrap();
        let expected = t_quantile_975(999) * (var / 1000.0).sqrt();
        assert!((s.ci95.unwrap() - expected).abs() < 1e-9 * expected);
    }
}
