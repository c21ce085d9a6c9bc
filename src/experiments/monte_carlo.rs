//! Monte Carlo over realizations at each sweep point, in parallel and bit-identical for any
//! thread count (SPEC 9).
//!
//! Realization r at point p runs on the streams keyed by (seed, p, r), whichever thread runs
//! it; results are collected in realization order and reduced sequentially, so the
//! statistics are the same for 1 or 64 threads. Schemes run in order at each point because a
//! matched periodic scheme needs the average interval of an earlier one.

use super::stats::{Accumulator, Summary};
use super::{Experiment, Point, SchemeSpec};
use crate::simulation::{
    RealizationSeed, RunMetrics, Scheme, SimConfig, SimError, SlotRecord, TriggerPolicy, simulate,
    simulate_with_trace,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// A realization failed (boxed: the details are large and errors are rare).
#[derive(Debug, Error, Clone, PartialEq)]
#[error("{0}")]
pub struct RunError(pub Box<FailedRealization>);

impl From<FailedRealization> for RunError {
    fn from(failure: FailedRealization) -> Self {
        Self(Box::new(failure))
    }
}

/// Where a realization failed, so that `eventmimo simulate` can replay it.
#[derive(Debug, Error, Clone, PartialEq)]
#[error(
    "sweep \"{sweep}\" point {point} (SNR {snr_db} dB, L_max {l_max}), scheme \"{scheme}\", \
     realization {realization} (stream key: seed {seed}, point key {point_key}): {source}"
)]
pub struct FailedRealization {
    /// The sweep's name (`trajectory` for Fig. 2).
    pub sweep: String,
    /// The point's index in the sweep.
    pub point: usize,
    /// The point's SNR.
    pub snr_db: f64,
    /// The point's threshold.
    pub l_max: f64,
    /// The scheme's name.
    pub scheme: String,
    /// The realization's index.
    pub realization: u64,
    /// The experiment seed.
    pub seed: u64,
    /// The point key of the random streams ([`point_key`]).
    pub point_key: u64,
    /// The periodic interval the scheme ran with, if periodic (a matched interval depends on
    /// the other realizations, so a replay needs it).
    pub interval: Option<f64>,
    /// What went wrong.
    pub source: SimError,
}

/// The statistics of one scheme at one point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SchemeResult {
    /// The scheme's name.
    pub scheme: String,
    /// Realizations.
    pub runs: u64,
    /// Slots over all realizations.
    pub slots: u64,
    /// Transmissions over all realizations.
    pub transmissions: u64,
    /// Per-realization mean `eᵀPe`.
    pub deviation: Summary,
    /// Per-realization mean `‖u_F‖²`.
    pub input_power: Summary,
    /// Per-realization radiated energy.
    pub energy: Summary,
    /// The periodic interval the scheme ran with, if periodic.
    pub configured_interval: Option<f64>,
    /// Each realization's metrics, in realization order (40 bytes each, never a trace): the
    /// paired comparisons of [`super::claims`] need them, because all schemes of a
    /// realization share its plant noise and channels.
    pub realizations: Vec<RunMetrics>,
}

impl SchemeResult {
    /// `ΔT/T_s` = total slots / total transmissions; `None` without transmissions.
    pub fn interval_slots(&self) -> Option<f64> {
        (self.transmissions > 0).then(|| self.slots as f64 / self.transmissions as f64)
    }

    /// A figure's metric: `(mean, 95% half-width, median)`; the interval, a pooled ratio,
    /// has neither, and is `None` without transmissions.
    pub fn metric(&self, y: super::FigureY) -> Option<(f64, Option<f64>, Option<f64>)> {
        use super::FigureY;
        let summary = |s: &Summary| Some((s.mean, s.ci95, Some(s.median)));
        match y {
            FigureY::Deviation => summary(&self.deviation),
            FigureY::InputPower => summary(&self.input_power),
            FigureY::Energy => summary(&self.energy),
            FigureY::IntervalSlots => self.interval_slots().map(|v| (v, None, None)),
        }
    }
}

/// All schemes at one point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointResult {
    /// The point.
    pub point: Point,
    /// One result per scheme, in the experiment's order.
    pub schemes: Vec<SchemeResult>,
}

/// One sweep's results.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepResult {
    /// The sweep's name.
    pub name: String,
    /// One result per point, in order.
    pub points: Vec<PointResult>,
}

/// The per-slot trace of one scheme in the traced realization.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    /// The scheme's name.
    pub scheme: String,
    /// Its slots.
    pub records: Vec<SlotRecord>,
}

/// Where finished points are kept between runs (the run record of an output folder), so
/// that an interrupted run resumes with the missing points only.
pub trait PointStore: Sync {
    /// The finished result of point `point` of sweep `sweep`, if recorded.
    fn load(&self, sweep: usize, point: usize) -> Option<PointResult>;
    /// Records a finished point.
    fn store(&self, sweep: usize, point: usize, result: &PointResult) -> Result<(), String>;
}

/// No record: every point is computed, nothing is kept.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoStore;

impl PointStore for NoStore {
    fn load(&self, _: usize, _: usize) -> Option<PointResult> {
        None
    }
    fn store(&self, _: usize, _: usize, _: &PointResult) -> Result<(), String> {
        Ok(())
    }
}

/// Why a run stopped.
#[derive(Debug, Error)]
pub enum RunFailure {
    /// A realization failed.
    #[error(transparent)]
    Realization(#[from] RunError),
    /// A finished point could not be recorded.
    #[error("cannot record a finished point: {0}")]
    Record(String),
}

/// The key of a point's random streams: sweep index in the high 32 bits, point index in the
/// low ones, so adding points to one sweep leaves every other sweep's numbers unchanged.
pub fn point_key(sweep: usize, point: usize) -> u64 {
    ((sweep as u64) << 32) | point as u64
}

/// The point key of the traced realization (outside every sweep's range).
const TRAJECTORY_KEY: u64 = u64::MAX;

/// Runs every point of sweep `sweep` that `store` has not finished, recording each as it
/// completes; `progress` is told how many realizations finished (loaded points count at once).
pub fn run_sweep(
    experiment: &Experiment,
    sweep: usize,
    progress: &(dyn Fn(u64) + Sync),
    store: &dyn PointStore,
) -> Result<SweepResult, RunFailure> {
    let per_point = experiment.runs * experiment.schemes.len() as u64;
    let mut points = Vec::with_capacity(experiment.sweeps[sweep].points.len());
    for p in 0..experiment.sweeps[sweep].points.len() {
        let result = match store.load(sweep, p) {
            Some(done) => {
                progress(per_point);
                done
            }
            None => {
                let result = run_point(experiment, sweep, p, progress)?;
                store.store(sweep, p, &result).map_err(RunFailure::Record)?;
                result
            }
        };
        points.push(result);
    }
    Ok(SweepResult {
        name: experiment.sweeps[sweep].name.clone(),
        points,
    })
}

/// Runs all schemes at point `point` of sweep `sweep`.
pub fn run_point(
    experiment: &Experiment,
    sweep: usize,
    point: usize,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<PointResult, RunError> {
    let p = experiment.sweeps[sweep].points[point];
    let config = config_at(experiment, &p);
    let key = point_key(sweep, point);
    let mut schemes: Vec<SchemeResult> = Vec::with_capacity(experiment.schemes.len());
    for spec in &experiment.schemes {
        let scheme = scheme_at(spec, &p, &schemes);
        let fail = |realization: u64, source: SimError| FailedRealization {
            sweep: experiment.sweeps[sweep].name.clone(),
            point,
            snr_db: p.snr_db,
            l_max: p.l_max,
            scheme: spec.name.clone(),
            realization,
            seed: experiment.seed,
            point_key: key,
            interval: periodic_interval(&scheme),
            source,
        };
        let outcomes: Vec<Result<RunMetrics, SimError>> = (0..experiment.runs)
            .into_par_iter()
            .map(|realization| {
                let seed = RealizationSeed {
                    seed: experiment.seed,
                    point: key,
                    realization,
                };
                let out = simulate(&config, &scheme, seed).map(|r| r.metrics);
                progress(1);
                out
            })
            .collect();
        let mut metrics = Vec::with_capacity(outcomes.len());
        for (realization, outcome) in outcomes.into_iter().enumerate() {
            metrics.push(outcome.map_err(|e| RunError::from(fail(realization as u64, e)))?);
        }
        schemes.push(reduce(spec, &scheme, &metrics));
    }
    Ok(PointResult { point: p, schemes })
}

/// Runs the traced realization of Fig. 2 for every scheme; matched intervals come from the
/// same realization of the scheme they match.
pub fn run_trajectory(experiment: &Experiment) -> Result<Option<Vec<Trace>>, RunError> {
    let Some(spec) = experiment.trajectory else {
        return Ok(None);
    };
    let config = config_at(experiment, &spec.point);
    let seed = RealizationSeed {
        seed: experiment.seed,
        point: TRAJECTORY_KEY,
        realization: spec.realization,
    };
    let mut traces = Vec::new();
    let mut earlier: Vec<SchemeResult> = Vec::new();
    for scheme_spec in &experiment.schemes {
        let scheme = scheme_at(scheme_spec, &spec.point, &earlier);
        let run = simulate_with_trace(&config, &scheme, seed)
            .map_err(|source| FailedRealization {
                sweep: "trajectory".into(),
                point: 0,
                snr_db: spec.point.snr_db,
                l_max: spec.point.l_max,
                scheme: scheme_spec.name.clone(),
                realization: spec.realization,
                seed: experiment.seed,
                point_key: TRAJECTORY_KEY,
                interval: periodic_interval(&scheme),
                source,
            })
            .map_err(RunError::from)?;
        earlier.push(reduce(scheme_spec, &scheme, &[run.metrics]));
        traces.push(Trace {
            scheme: scheme_spec.name.clone(),
            records: run.trace.unwrap_or_default(),
        });
    }
    Ok(Some(traces))
}

fn config_at(experiment: &Experiment, p: &Point) -> SimConfig {
    let mut link = experiment.link;
    link.snr_db = p.snr_db;
    SimConfig {
        model: experiment.model.clone(),
        link,
        scenario: experiment.scenario,
    }
}

/// The concrete scheme of `spec` at point `p`, given the results of the earlier schemes.
fn scheme_at(spec: &SchemeSpec, p: &Point, earlier: &[SchemeResult]) -> Scheme {
    spec.at(p, |index| earlier[index].interval_slots())
}

fn periodic_interval(scheme: &Scheme) -> Option<f64> {
    match scheme.trigger {
        TriggerPolicy::Periodic { interval } => Some(interval),
        _ => None,
    }
}

fn reduce(spec: &SchemeSpec, scheme: &Scheme, metrics: &[RunMetrics]) -> SchemeResult {
    let n = metrics.len();
    let (mut deviation, mut input, mut energy) = (
        Accumulator::with_capacity(n),
        Accumulator::with_capacity(n),
        Accumulator::with_capacity(n),
    );
    let (mut slots, mut transmissions) = (0, 0);
    for m in metrics {
        deviation.push(m.mean_deviation);
        input.push(m.mean_input_power);
        energy.push(m.energy);
        slots += m.slots;
        transmissions += m.transmissions;
    }
    let summary = |a: &Accumulator| a.summary().expect("runs ≥ 1");
    SchemeResult {
        scheme: spec.name.clone(),
        runs: n as u64,
        slots,
        transmissions,
        deviation: summary(&deviation),
        input_power: summary(&input),
        energy: summary(&energy),
        configured_interval: periodic_interval(scheme),
        realizations: metrics.to_vec(),
    }
}
