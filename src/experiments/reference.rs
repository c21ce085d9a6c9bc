//! The paper's own figure data (its pgfplots tables), embedded so that every reproduction can
//! draw and tabulate them beside ours. Transcribed in `data/paper_reference.toml`.

use serde::Deserialize;
use std::collections::BTreeMap;
use std::sync::OnceLock;

/// The text of `data/paper_reference.toml`.
pub const PAPER_REFERENCE: &str = include_str!("../../data/paper_reference.toml");

/// One of the paper's figures: per scheme name, its `(x, y)` points.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ReferenceFigure {
    /// The paper's file the values come from.
    pub source: String,
    /// The proposed scheme's curve.
    pub proposed: Vec<[f64; 2]>,
    /// The baseline's curve, where the paper draws one.
    pub baseline: Option<Vec<[f64; 2]>>,
}

impl ReferenceFigure {
    /// The curve of the named scheme (`proposed` or `baseline`), if the paper has it.
    pub fn series(&self, scheme: &str) -> Option<&[[f64; 2]]> {
        match scheme {
            "proposed" => Some(&self.proposed),
            "baseline" => self.baseline.as_deref(),
            _ => None,
        }
    }

    /// The paper's value of `scheme` at `x` by linear interpolation between its points;
    /// `None` outside the range the paper drew (no extrapolation).
    pub fn value_at(&self, scheme: &str, x: f64) -> Option<f64> {
        let points = self.series(scheme)?;
        let tolerance = 1e-9 * (1.0 + x.abs());
        points.windows(2).find_map(|w| {
            let ([x0, y0], [x1, y1]) = (w[0], w[1]);
            if (x - x0).abs() <= tolerance {
                Some(y0)
            } else if (x - x1).abs() <= tolerance {
                Some(y1)
            } else if (x0..=x1).contains(&x) {
                Some(y0 + (y1 - y0) * (x - x0) / (x1 - x0))
            } else {
                None
            }
        })
    }
}

fn table() -> &'static BTreeMap<String, ReferenceFigure> {
    static TABLE: OnceLock<BTreeMap<String, ReferenceFigure>> = OnceLock::new();
    TABLE.get_or_init(|| toml::from_str(PAPER_REFERENCE).expect("the embedded paper values parse"))
}

/// The paper's figure named `key` (e.g. `fig3a_snr_deviation`).
pub fn lookup(key: &str) -> Option<&'static ReferenceFigure> {
    table().get(key)
}

/// The names of all the paper's figures with data.
pub fn keys() -> Vec<&'static str> {
    table().keys().map(String::as_str).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_values_are_all_there() {
        assert_eq!(keys().len(), 5);
        let fig3a = lookup("fig3a_snr_deviation").unwrap();
        assert_eq!(fig3a.proposed.len(), 7);
        assert_eq!(
            fig3a.baseline.as_ref().unwrap()[0],
            [-4.77121254719663, 4.95822110400745]
        );
        assert!(lookup("fig3c_snr_interval").unwrap().baseline.is_none());
        assert_eq!(
            lookup("fig4b_interval_input_power").unwrap().proposed.len(),
            6
        );
    }

    #[test]
    fn interpolation_stays_inside_the_drawn_range() {
        let f = lookup("fig3c_snr_interval").unwrap();
        assert_eq!(f.value_at("proposed", 10.0), Some(10.346127852169));
        let mid = f.value_at("proposed", 5.0).unwrap();
        assert!(mid > 8.64 && mid < 10.35);
        assert_eq!(f.value_at("proposed", 31.0), None);
        assert_eq!(f.value_at("baseline", 10.0), None);
    }
}
