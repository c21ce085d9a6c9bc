//! A run: the Monte Carlo over realizations at each sweep point (SPEC 9), plan → execute →
//! reduce, point by point.
//!
//! Takes an [`Experiment`] and the points already finished ([`PointStore`]); gives its
//! [`ExperimentResults`], the statistics of every point of every sweep and the traces of
//! the traced realization, which the outputs ([`crate::output`]) write.
//!
//! ```text
//! for each sweep, for each point: its units (plan), stage 1 before stage 2 (execute),
//! assembled (reduce); then the traced realization of Fig. 2
//! ```
//!
//! Each point runs in two stages: first the schemes that depend on no other, then the
//! matched ones, which need their reference's average interval over all realizations of the
//! point — a periodic scheme copies it, a threshold-type scheme calibrates its `L_max` to it
//! ([`super::calibration`]). Finished points are taken from and recorded in the store, so
//! an interrupted run resumes with the missing points only.

use super::Experiment;
use super::execute::{Progress, run_unit};
use super::failure::RunError;
use super::plan::point_units;
use super::reduce::assemble;
use super::results::{PointResult, SweepResult, Trace};
use super::traced::trajectory;
use super::work::{PointTotals, UnitResult};
use thiserror::Error;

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

/// Runs every point of sweep `sweep` that `store` has not finished, recording each as it
/// completes; `progress` is told how many realizations finished (loaded points count at once).
pub fn run_sweep(
    experiment: &Experiment,
    sweep: usize,
    progress: &dyn Progress,
    store: &dyn PointStore,
) -> Result<SweepResult, RunFailure> {
    let per_point = experiment.runs * experiment.schemes.len() as u64;
    let mut points = Vec::with_capacity(experiment.sweeps[sweep].points.len());
    for p in 0..experiment.sweeps[sweep].points.len() {
        let result = match store.load(sweep, p) {
            Some(done) => {
                progress.advance(per_point);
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
        fields: experiment.sweeps[sweep].fields.clone(),
        points,
        lossy: experiment.can_lose_packets(sweep),
    })
}

/// Runs all schemes at point `point` of sweep `sweep`: its units ([`super::units`]), stage 1
/// before stage 2, assembled — the same computation a sharded run spreads over machines.
pub fn run_point(
    experiment: &Experiment,
    sweep: usize,
    point: usize,
    progress: &dyn Progress,
) -> Result<PointResult, RunError> {
    let units = point_units(experiment, sweep, point);
    let mut done: Vec<UnitResult> = Vec::with_capacity(units.len());
    for stage in [1, 2] {
        let earlier = PointTotals::of(&done);
        for unit in units.iter().filter(|u| u.stage == stage) {
            let result = run_unit(experiment, unit, &earlier, progress)?;
            done.push(result);
        }
    }
    Ok(assemble(experiment, sweep, point, &done))
}

/// All results of one experiment run.
#[derive(Debug, Clone, PartialEq)]
pub struct ExperimentResults {
    /// One per sweep, in order.
    pub sweeps: Vec<SweepResult>,
    /// The traced realization, one trace per scheme.
    pub trajectory: Option<Vec<Trace>>,
}

impl ExperimentResults {
    /// Slots simulated to produce these results, the evaluations of calibrations and the
    /// runs beside matched intervals included.
    pub fn total_slots(&self) -> u64 {
        let sweeps: u64 = self
            .sweeps
            .iter()
            .flat_map(|s| &s.points)
            .flat_map(|p| &p.schemes)
            .map(|s| s.slots + s.extra_slots())
            .sum();
        let traces: u64 = self
            .trajectory
            .iter()
            .flatten()
            .map(|t| t.records.len() as u64)
            .sum();
        sweeps + traces
    }
}

/// Runs every sweep and the trajectory of `experiment` on the current rayon pool, taking
/// finished points from `store` and recording new ones there; `progress` is told how many
/// realizations finished.
pub fn run_experiment(
    experiment: &Experiment,
    progress: &dyn Progress,
    store: &dyn PointStore,
) -> Result<ExperimentResults, RunFailure> {
    let sweeps = (0..experiment.sweeps.len())
        .map(|i| run_sweep(experiment, i, progress, store))
        .collect::<Result<_, _>>()?;
    Ok(ExperimentResults {
        sweeps,
        trajectory: trajectory(experiment, &progress.cancel())?,
    })
}
