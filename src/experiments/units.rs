//! The work of an experiment split into deterministic units (SPEC 13), so that any split
//! over shards — one machine or a cluster — gives the results of one run, byte for byte.
//!
//! ```text
//! stage 1, per point:  blocks of ≤ BLOCK realizations of the schemes that match no other
//! stage 2, per point:  blocks of the periodic schemes matched to a stage-1 scheme's interval
//!                      (which needs all of stage 1's blocks of the point), and one unit per
//!                      scheme whose threshold is calibrated (each evaluation runs every
//!                      realization of the point, so it is a whole point)
//! ```
//!
//! A unit's realizations run on the same (seed, point, realization) streams as always, and a
//! point is assembled from its units' metrics in realization order with the same reduction,
//! so sharding changes no number. The traced realization of Fig. 2 is one realization per
//! scheme; whoever assembles the results runs it.

use super::calibration::{Calibration, calibrate};
use super::monte_carlo::{config_at, failed, point_key, reduce};
use super::sensitivity::{Sensitivity, intervals};
use super::{Experiment, Matching, PointResult, Progress, RunError};
use crate::simulation::{RealizationSeed, RunMetrics, Scheme, SimError, simulate};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The most realizations in one block: a point of 10⁶ realizations is a thousand units, a
/// point of the paper's 50 one.
pub const BLOCK: u64 = 1000;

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

/// The schemes of sweep `sweep` that stage `stage` runs in blocks.
fn block_schemes(experiment: &Experiment, sweep: usize, stage: u8) -> Vec<usize> {
    (0..experiment.schemes.len())
        .filter(|&i| match experiment.matching(Some(sweep), i) {
            Matching::None => stage == 1,
            Matching::Interval(_) => stage == 2,
            Matching::Threshold(_) => false,
        })
        .collect()
}

/// The units of one point, stage 1 first.
pub fn point_units(experiment: &Experiment, sweep: usize, point: usize) -> Vec<Unit> {
    let mut units = Vec::new();
    for stage in [1u8, 2] {
        if !block_schemes(experiment, sweep, stage).is_empty() {
            let mut first = 0;
            while first < experiment.runs {
                let count = BLOCK.min(experiment.runs - first);
                units.push(Unit {
                    stage,
                    sweep,
                    point,
                    work: Work::Block { first, count },
                });
                first += count;
            }
        }
        if stage == 2 {
            for scheme in 0..experiment.schemes.len() {
                if let Matching::Threshold(_) = experiment.matching(Some(sweep), scheme) {
                    units.push(Unit {
                        stage,
                        sweep,
                        point,
                        work: Work::Calibration { scheme },
                    });
                }
            }
        }
    }
    units
}

/// Every unit of the experiment, in a fixed order: sweep, point, stage 1 before 2.
pub fn all_units(experiment: &Experiment) -> Vec<Unit> {
    (0..experiment.sweeps.len())
        .flat_map(|s| (0..experiment.sweeps[s].points.len()).map(move |p| (s, p)))
        .flat_map(|(s, p)| point_units(experiment, s, p))
        .collect()
}

/// The units of stage `stage` that shard `shard` of `shards` (1-based) computes: every
/// `shards`-th unit of the stage, starting at the `shard`-th.
pub fn shard_units(experiment: &Experiment, stage: u8, shard: usize, shards: usize) -> Vec<Unit> {
    all_units(experiment)
        .into_iter()
        .filter(|u| u.stage == stage)
        .enumerate()
        .filter(|(i, _)| i % shards == shard - 1)
        .map(|(_, u)| u)
        .collect()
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

/// The schemes a unit's file must hold, in order: a block's stage schemes, or the one
/// scheme a calibration calibrates.
pub fn expected_schemes(experiment: &Experiment, unit: &Unit) -> Vec<usize> {
    match unit.work {
        Work::Block { .. } => block_schemes(experiment, unit.sweep, unit.stage),
        Work::Calibration { scheme } => vec![scheme],
    }
}

/// Runs `unit`; a stage-2 unit needs the totals of its point's stage 1 (`earlier`), from
/// which its references' intervals come. `progress` is told of each finished realization
/// and asked before each whether to stop.
pub fn run_unit(
    experiment: &Experiment,
    unit: &Unit,
    earlier: &PointTotals,
    progress: &dyn Progress,
) -> Result<UnitResult, RunError> {
    let (sweep, point) = (unit.sweep, unit.point);
    let p = &experiment.sweeps[sweep].points[point];
    let mut config = config_at(
        experiment,
        p,
        experiment.sweeps[sweep].environments.get(point),
    );
    config.cancel = progress.cancel();
    let key = point_key(sweep, point);
    let sweep_name = &experiment.sweeps[sweep].name;
    let interval = |r: usize| earlier.interval(r);
    let seed = |realization: u64| RealizationSeed {
        seed: experiment.seed,
        point: key,
        realization,
    };
    let realizations =
        |scheme: &Scheme, index: usize, range: std::ops::Range<u64>, counted: bool| {
            let outcomes: Vec<Result<RunMetrics, SimError>> = range
                .clone()
                .into_par_iter()
                .map(|realization| {
                    if progress.cancelled() {
                        return Err(SimError::Cancelled);
                    }
                    let out = simulate(&config, scheme, seed(realization)).map(|r| r.metrics);
                    if counted {
                        progress.advance(1);
                    }
                    out
                })
                .collect();
            let spec = &experiment.schemes[index];
            outcomes
                .into_iter()
                .zip(range)
                .map(|(outcome, r)| {
                    outcome.map_err(|e| failed(sweep_name, point, p, spec, scheme, seed(r), e))
                })
                .collect::<Result<Vec<_>, _>>()
        };
    let schemes = match unit.work {
        Work::Block { first, count } => block_schemes(experiment, sweep, unit.stage)
            .into_iter()
            .map(|index| {
                let spec = &experiment.schemes[index];
                let scheme = spec.at(p, interval);
                let metrics = realizations(&scheme, index, first..first + count, true)?;
                // A matched scheme's verdicts need its margins' slope in the interval.
                let sensitivity = match experiment.matching(Some(sweep), index) {
                    Matching::Interval(r) => match intervals(earlier, r) {
                        Some((interval, lower, upper)) => {
                            let at = |i: f64| {
                                realizations(
                                    &spec.at(p, |_| Some(i)),
                                    index,
                                    first..first + count,
                                    false,
                                )
                            };
                            Some(Sensitivity {
                                reference: r,
                                interval,
                                lower_interval: lower,
                                upper_interval: upper,
                                lower: at(lower)?,
                                upper: at(upper)?,
                            })
                        }
                        None => None,
                    },
                    _ => None,
                };
                Ok(UnitScheme {
                    scheme: index,
                    metrics,
                    calibration: None,
                    sensitivity,
                })
            })
            .collect::<Result<Vec<_>, RunError>>()?,
        Work::Calibration { scheme: index } => {
            let Matching::Threshold(r) = experiment.matching(Some(sweep), index) else {
                unreachable!("a calibration unit is a calibrated scheme's");
            };
            let scheme = experiment.schemes[index].at(p, interval);
            let (metrics, calibration) = calibrate(interval(r), p.l_max, |l_max| {
                let trial = Scheme {
                    trigger: scheme.trigger.with_l_max(l_max),
                    ..scheme
                };
                realizations(&trial, index, 0..experiment.runs, false)
            })?;
            progress.advance(experiment.runs);
            vec![UnitScheme {
                scheme: index,
                metrics,
                calibration: Some(calibration),
                sensitivity: None,
            }]
        }
    };
    Ok(UnitResult {
        unit: *unit,
        schemes,
    })
}

/// The result of one point from the results of all its units (in any order): each scheme's
/// metrics in realization order, reduced as a single run reduces them.
pub fn assemble(
    experiment: &Experiment,
    sweep: usize,
    point: usize,
    results: &[UnitResult],
) -> PointResult {
    let p = &experiment.sweeps[sweep].points[point];
    let mut ordered: Vec<&UnitResult> = results
        .iter()
        .filter(|r| r.unit.sweep == sweep && r.unit.point == point)
        .collect();
    ordered.sort_by_key(|r| match r.unit.work {
        Work::Block { first, .. } => first,
        Work::Calibration { .. } => 0,
    });
    let mut stage_one = PointTotals::default();
    for r in ordered.iter().filter(|r| r.unit.stage == 1) {
        stage_one.add(&PointTotals::of_unit(r));
    }
    let interval = |r: usize| stage_one.interval(r);
    let schemes = experiment
        .schemes
        .iter()
        .enumerate()
        .map(|(index, spec)| {
            let mut metrics = Vec::with_capacity(experiment.runs as usize);
            let mut calibration = None;
            let mut sensitivity: Option<Sensitivity> = None;
            for s in ordered
                .iter()
                .flat_map(|r| &r.schemes)
                .filter(|s| s.scheme == index)
            {
                metrics.extend_from_slice(&s.metrics);
                calibration = calibration.or_else(|| s.calibration.clone());
                if let Some(part) = &s.sensitivity {
                    match &mut sensitivity {
                        Some(whole) => {
                            whole.lower.extend_from_slice(&part.lower);
                            whole.upper.extend_from_slice(&part.upper);
                        }
                        None => sensitivity = Some(part.clone()),
                    }
                }
            }
            let mut scheme = spec.at(p, interval);
            if let Some(c) = &calibration {
                scheme.trigger = scheme.trigger.with_l_max(c.l_max);
            }
            let mut result = reduce(spec, &scheme, &metrics, calibration);
            result.sensitivity = sensitivity;
            result
        })
        .collect();
    PointResult {
        point: p.clone(),
        schemes,
    }
}
