//! Execute: one unit's realizations, in parallel and bit-identical for any thread count
//! (SPEC 9, 13).
//!
//! Takes a [`Unit`] of the plan ([`super::plan`]) and, for a stage-2 unit, the totals of
//! its point's stage 1 ([`PointTotals`]); gives its [`UnitResult`]: each scheme's metrics
//! in realization order, a calibration's search, a matched scheme's runs beside its
//! interval. Realization r at point p runs on the streams keyed by (seed, p, r), whichever
//! thread runs it, and results are collected in realization order, so they are the same for
//! 1 or 64 threads.

use super::Experiment;
use super::Matching;
use super::calibration::calibrate;
use super::failure::{RunError, failed};
use super::plan::{block_schemes, config_at, point_key};
use super::sensitivity::{Sensitivity, intervals};
use super::work::{PointTotals, Unit, UnitResult, UnitScheme, Work};
use crate::simulation::{RealizationSeed, RunMetrics, Scheme, SimError, simulate};
use rayon::prelude::*;

/// What a long run tells its caller and asks of it: realizations finished, for a progress
/// bar, and whether to stop — a notebook's Ctrl-C (SPEC 14). A closure `Fn(u64)` is a
/// progress that never stops the run.
pub trait Progress: Sync {
    /// `realizations` more have finished.
    fn advance(&self, realizations: u64);

    /// Whether the caller wants the run to stop. Asked before every realization, with
    /// [`Self::cancel`] inside each: a run stops within a few thousand slots per thread, with
    /// [`SimError::Cancelled`].
    fn cancelled(&self) -> bool {
        self.cancel().is_set()
    }

    /// The token the realizations watch while they run; by default one never set.
    fn cancel(&self) -> crate::simulation::Cancel {
        crate::simulation::Cancel::default()
    }
}

impl<F: Fn(u64) + Sync> Progress for F {
    fn advance(&self, realizations: u64) {
        self(realizations)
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
