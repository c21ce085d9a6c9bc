//! The vocabulary of an experiment's deterministic work (SPEC 13): a unit, what it computes,
//! what it gives, and the counts of a point's stage 1 that its stage 2 needs. The stages
//! that make, run and reduce units ([`super::plan`], [`super::execute`],
//! [`super::reduce`]) speak it; a sharded run writes it to its unit files.

use super::calibration::Calibration;
use crate::simulation::RunMetrics;
use serde::{Deserialize, Serialize};

/// What a unit computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Work {
    /// Realizations `first .. first + count` of the stage's block schemes.
    Block {
        /// The first realization.
        first: u64,
        /// How many.
        count: u64,
    },
    /// The calibration of this scheme's threshold over all of the point's realizations.
    Calibration {
        /// The scheme's index.
        scheme: usize,
    },
}

/// One deterministic piece of an experiment's work.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Unit {
    /// 1 (the schemes that match no other) or 2 (the matched ones).
    pub stage: u8,
    /// The sweep's index.
    pub sweep: usize,
    /// The point's index in the sweep.
    pub point: usize,
    /// What it computes.
    pub work: Work,
}

impl Unit {
    /// The unit's file name in a run record: unique per unit.
    pub fn file_name(&self) -> String {
        match self.work {
            Work::Block { first, .. } => {
                format!(
                    "s{}-{}-{}-r{first}.json",
                    self.stage, self.sweep, self.point
                )
            }
            Work::Calibration { scheme } => {
                format!(
                    "s{}-{}-{}-c{scheme}.json",
                    self.stage, self.sweep, self.point
                )
            }
        }
    }
}

/// What one scheme of a unit produced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UnitScheme {
    /// The scheme's index.
    pub scheme: usize,
    /// The metrics of the unit's realizations, in order.
    pub metrics: Vec<RunMetrics>,
    /// How its threshold was calibrated (calibration units).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration: Option<Calibration>,
    /// A matched periodic scheme's runs beside its interval, for the verdicts' uncertainty
    /// ([`super::sensitivity`]): the unit's realizations at Δ̂ ∓ two standard errors.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensitivity: Option<Sensitivity>,
}

/// A unit's results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UnitResult {
    /// The unit.
    pub unit: Unit,
    /// One entry per scheme it ran.
    pub schemes: Vec<UnitScheme>,
}

impl UnitResult {
    /// The slots simulated for this unit: its realizations, a calibration's search, and a
    /// matched scheme's runs beside its interval.
    pub fn simulated_slots(&self) -> u64 {
        self.schemes
            .iter()
            .map(|s| {
                let beside = s.sensitivity.as_ref().map_or(0, |b| {
                    b.lower.iter().chain(&b.upper).map(|m| m.slots).sum::<u64>()
                });
                let search = s.calibration.as_ref().map_or(0, |c| c.search_slots);
                s.metrics.iter().map(|m| m.slots).sum::<u64>() + beside + search
            })
            .sum()
    }
}

/// One scheme's counts over a set of realizations: what a matched interval and its
/// standard error follow from. The sums of products are exact integers, so that totals add
/// in any order to the same values.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SchemeTotals {
    /// The scheme's index.
    pub scheme: usize,
    /// Realizations counted.
    pub realizations: u64,
    /// Σ slots.
    pub slots: u64,
    /// Σ transmissions.
    pub transmissions: u64,
    /// Σ slots², Σ slots·transmissions, Σ transmissions².
    pub squares: [u128; 3],
}

/// What stage 2 needs of a point's stage 1: per scheme, the counts over all its
/// realizations ([`SchemeTotals`]), from which a reference's pooled interval
/// `Σ slots / Σ transmissions` and its standard error follow. Small, so that a shard of
/// stage 2 reads it instead of every realization's metrics (a unit file of 1000
/// realizations is about 130 kB per scheme).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PointTotals {
    /// One entry per scheme, summed over the units given.
    pub schemes: Vec<SchemeTotals>,
}

impl PointTotals {
    /// The totals of the schemes in `results`.
    pub fn of(results: &[UnitResult]) -> Self {
        let mut totals = Self::default();
        for r in results {
            totals.add(&Self::of_unit(r));
        }
        totals
    }

    /// The totals of one unit's schemes.
    pub fn of_unit(result: &UnitResult) -> Self {
        Self {
            schemes: result
                .schemes
                .iter()
                .map(|s| {
                    let mut t = SchemeTotals {
                        scheme: s.scheme,
                        ..SchemeTotals::default()
                    };
                    for m in &s.metrics {
                        let (slots, sent) = (u128::from(m.slots), u128::from(m.transmissions));
                        t.realizations += 1;
                        t.slots += m.slots;
                        t.transmissions += m.transmissions;
                        t.squares[0] += slots * slots;
                        t.squares[1] += slots * sent;
                        t.squares[2] += sent * sent;
                    }
                    t
                })
                .collect(),
        }
    }

    /// Adds `other`'s counts.
    pub fn add(&mut self, other: &Self) {
        for t in &other.schemes {
            match self.schemes.iter_mut().find(|s| s.scheme == t.scheme) {
                Some(entry) => {
                    entry.realizations += t.realizations;
                    entry.slots += t.slots;
                    entry.transmissions += t.transmissions;
                    for (a, b) in entry.squares.iter_mut().zip(t.squares) {
                        *a += b;
                    }
                }
                None => self.schemes.push(*t),
            }
        }
    }

    fn of_scheme(&self, scheme: usize) -> Option<&SchemeTotals> {
        self.schemes.iter().find(|s| s.scheme == scheme)
    }

    /// The pooled interval of scheme `scheme`; `None` if it never transmitted or is not
    /// among the totals.
    pub fn interval(&self, scheme: usize) -> Option<f64> {
        self.of_scheme(scheme)
            .and_then(|t| (t.transmissions > 0).then(|| t.slots as f64 / t.transmissions as f64))
    }

    /// The standard error of [`Self::interval`], a ratio estimator, by the delta method:
    /// `se² = Σ (s_r − Δ̂ t_r)² / (R (R − 1) t̄²)`; `None` without an interval or with fewer
    /// than two realizations.
    pub fn interval_error(&self, scheme: usize) -> Option<f64> {
        let t = self.of_scheme(scheme)?;
        let interval = self.interval(scheme)?;
        if t.realizations < 2 {
            return None;
        }
        let [ss, st, tt] = t.squares.map(|v| v as f64);
        let spread = (ss - 2.0 * interval * st + interval * interval * tt).max(0.0);
        let r = t.realizations as f64;
        let mean_sent = t.transmissions as f64 / r;
        Some((spread / (r * (r - 1.0))).sqrt() / mean_sent)
    }
}

/// The half-width of the central difference, in standard errors of the estimated interval:
/// wide enough that the difference is not lost in the realizations' noise, narrow enough
/// that the margin is close to linear over it (Δ̂ lies within ±2 standard errors of Δ in
/// 95% of runs).
pub const STEP: f64 = 2.0;

/// A matched scheme's runs beside its matched interval, from which a verdict measures how
/// its margins move with the interval ([`super::sensitivity`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sensitivity {
    /// The reference scheme's index, whose realizations gave the interval.
    pub reference: usize,
    /// The estimated interval Δ̂ the scheme ran with.
    pub interval: f64,
    /// The intervals of the two runs beside it, Δ̂ ∓ [`STEP`] standard errors (the lower one
    /// at least 1 slot).
    pub lower_interval: f64,
    /// See [`Self::lower_interval`].
    pub upper_interval: f64,
    /// The metrics of each realization at the lower interval, in realization order.
    pub lower: Vec<RunMetrics>,
    /// The same at the upper interval.
    pub upper: Vec<RunMetrics>,
}

/// The intervals `(Δ̂, Δ̂₋, Δ̂₊)` at which a scheme matched to `reference` runs, from the
/// reference's totals at the point; `None` when the interval has no spread to measure (the
/// reference never sent, sent equally often in every realization, or ran one realization).
pub fn intervals(totals: &PointTotals, reference: usize) -> Option<(f64, f64, f64)> {
    let interval = totals.interval(reference)?;
    let se = totals.interval_error(reference)?;
    let step = STEP * se;
    (step > 0.0 && step.is_finite())
        .then(|| (interval, (interval - step).max(1.0), interval + step))
}
