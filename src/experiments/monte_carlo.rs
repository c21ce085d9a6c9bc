//! Monte Carlo over realizations at each sweep point, in parallel and bit-identical for any
//! thread count (SPEC 9).
//!
//! Realization r at point p runs on the streams keyed by (seed, p, r), whichever thread runs
//! it; results are collected in realization order and reduced sequentially, so the
//! statistics are the same for 1 or 64 threads. Each point runs in two stages: first the
//! schemes that depend on no other, then the matched ones, which need their reference's
//! average interval over all realizations of the point — a periodic scheme copies it, a
//! threshold-type scheme calibrates its `L_max` to it ([`super::calibration`]).

use super::calibration::{Calibration, calibrate};
use super::stats::{Accumulator, Summary};
use super::units::{PointTotals, UnitResult, assemble, point_units, run_unit};
use super::{Environment, Experiment, IntervalSpec, Matching, Point, SchemeSpec, TriggerSpec};
use crate::simulation::{
    Cancel, LinkParams, RealizationSeed, RunMetrics, Scheme, SimConfig, SimError, SlotRecord,
    TriggerPolicy, simulate, simulate_with_trace,
};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use thiserror::Error;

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
    /// The threshold the scheme ran with, if calibrated (likewise).
    pub threshold: Option<f64>,
    /// What went wrong.
    pub source: SimError,
}

impl FailedRealization {
    /// The `eventmimo simulate` command that reruns this realization alone, with its trace:
    /// the stream key, and the interval or threshold that depended on the other
    /// realizations. `experiment` is the experiment file, if not the paper's.
    pub fn replay_command(&self, experiment: Option<&std::path::Path>) -> String {
        use std::fmt::Write as _;
        let mut command = String::from("eventmimo simulate");
        if let Some(path) = experiment {
            let _ = write!(command, " --experiment {}", path.display());
        }
        let _ = write!(
            command,
            " --scheme {} --snr-db {} --l-max {} --seed {} --point-key {} --realization {}",
            self.scheme, self.snr_db, self.l_max, self.seed, self.point_key, self.realization
        );
        if self.sweep != "trajectory" {
            let _ = write!(command, " --sweep {}", self.sweep);
        }
        if let Some(interval) = self.interval {
            let _ = write!(command, " --interval {interval}");
        }
        if let Some(threshold) = self.threshold {
            let _ = write!(command, " --threshold {threshold}");
        }
        command
    }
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
    #[serde(with = "super::json_float::optional")]
    pub configured_interval: Option<f64>,
    /// How its threshold was calibrated to another scheme's interval, if it was.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration: Option<Calibration>,
    /// Each realization's metrics, in realization order (40 bytes each, never a trace): the
    /// paired comparisons of [`super::claims`] need them, because all schemes of a
    /// realization share its plant noise and channels.
    pub realizations: Vec<RunMetrics>,
    /// A formation's followers, each one's statistics over the realizations (SPEC 12);
    /// empty for one follower.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub followers: Vec<FollowerSummary>,
    /// The statistics of each realization's worst follower (its largest `e_iᵀPe_i`, and
    /// largest `‖u_{F,i}‖²`), for a formation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub worst: Option<FollowerSummary>,
    /// A matched periodic scheme's runs beside its matched interval, which the paired
    /// verdicts use to count that interval's uncertainty ([`super::sensitivity`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensitivity: Option<super::sensitivity::Sensitivity>,
}

/// One follower's (or the worst follower's) statistics over the realizations of a point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FollowerSummary {
    /// Per-realization mean `e_iᵀPe_i`.
    pub deviation: Summary,
    /// Per-realization mean `‖u_{F,i}‖²`.
    pub input_power: Summary,
}

/// Which follower a row of a formation's sweep table describes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FollowerRow {
    /// The mean over the followers (the scheme's own statistics).
    Mean,
    /// The worst follower of each realization.
    Worst,
    /// Follower i (0-based).
    Index(usize),
}

impl SchemeResult {
    /// The deviation and input-power statistics of `row`; one follower's own for every row
    /// without a formation.
    pub fn follower_metrics(&self, row: FollowerRow) -> (&Summary, &Summary) {
        let own = (&self.deviation, &self.input_power);
        match row {
            FollowerRow::Mean => own,
            FollowerRow::Worst => self
                .worst
                .as_ref()
                .map_or(own, |w| (&w.deviation, &w.input_power)),
            FollowerRow::Index(i) => self
                .followers
                .get(i)
                .map_or(own, |f| (&f.deviation, &f.input_power)),
        }
    }
}

impl SchemeResult {
    /// The slots simulated for this result beyond its realizations: a calibration's search
    /// and a matched scheme's runs beside its interval.
    pub fn extra_slots(&self) -> u64 {
        let search = self.calibration.as_ref().map_or(0, |c| c.search_slots);
        let beside = self.sensitivity.as_ref().map_or(0, |s| {
            s.lower.iter().chain(&s.upper).map(|m| m.slots).sum::<u64>()
        });
        search + beside
    }

    /// The mean number of lost transmissions per realization (SPEC 10's erasures).
    pub fn lost_mean(&self) -> f64 {
        let lost: u64 = self.realizations.iter().map(|m| m.lost).sum();
        lost as f64 / self.realizations.len().max(1) as f64
    }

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
            FigureY::WorstDeviation => summary(self.follower_metrics(FollowerRow::Worst).0),
            FigureY::WorstInputPower => summary(self.follower_metrics(FollowerRow::Worst).1),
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
    /// The fields it varies beyond SNR and `L_max` ([`super::Sweep::fields`]).
    pub fields: Vec<String>,
    /// One result per point, in order.
    pub points: Vec<PointResult>,
    /// Whether a point of the sweep runs on a link that can lose packets (SPEC 10's
    /// erasures): its table then lists the mean lost transmissions per realization.
    pub lossy: bool,
}

/// The per-slot trace of one scheme in the traced realization.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    /// The scheme's name.
    pub scheme: String,
    /// Its slots.
    pub records: Vec<SlotRecord>,
    /// A formation's followers: each one's state `x_{F,i}` per slot (SPEC 12); empty for
    /// one follower, whose states are in the records.
    pub followers: Vec<Vec<crate::plant::StateVector>>,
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

/// The results of the schemes that have run at a point.
#[derive(Clone, Copy)]
struct Done<'a>(&'a [Option<SchemeResult>]);

impl Done<'_> {
    /// The result of scheme `r`, which has run: a reference runs in the first stage.
    fn get(&self, r: usize) -> &SchemeResult {
        self.0[r]
            .as_ref()
            .expect("a reference runs in the first stage")
    }
}

/// Runs `run(index, spec, matching, results so far)` for every scheme: first the schemes that
/// depend on no other, then the matched ones (whose references, validated to be unmatched,
/// are then done); returns the results in the experiment's order (`None` where `run` skipped
/// a scheme).
fn in_stages(
    experiment: &Experiment,
    sweep: Option<usize>,
    mut run: impl FnMut(
        usize,
        &SchemeSpec,
        Matching,
        Done<'_>,
    ) -> Result<Option<SchemeResult>, RunError>,
) -> Result<Vec<Option<SchemeResult>>, RunError> {
    let mut results: Vec<Option<SchemeResult>> = vec![None; experiment.schemes.len()];
    for matched in [false, true] {
        for (index, spec) in experiment.schemes.iter().enumerate() {
            let matching = experiment.matching(sweep, index);
            if (matching != Matching::None) != matched {
                continue;
            }
            results[index] = run(index, spec, matching, Done(&results))?;
        }
    }
    Ok(results)
}

/// Runs the traced realization of Fig. 2 for every scheme; matched intervals and
/// calibrated thresholds come from the same realization of the scheme they match.
pub fn run_trajectory(experiment: &Experiment) -> Result<Option<Vec<Trace>>, RunError> {
    trajectory(experiment, &Cancel::default())
}

/// [`run_trajectory`], stopped early when `cancel` is set.
pub(super) fn trajectory(
    experiment: &Experiment,
    cancel: &Cancel,
) -> Result<Option<Vec<Trace>>, RunError> {
    let Some(spec) = &experiment.trajectory else {
        return Ok(None);
    };
    let seed = RealizationSeed {
        seed: experiment.seed,
        point: TRAJECTORY_KEY,
        realization: spec.realization,
    };
    let runs = traced(
        experiment,
        &spec.point,
        seed,
        None,
        &Replay::default(),
        cancel,
    )?;
    Ok(Some(
        runs.into_iter()
            .map(|run| run.expect("every scheme ran").trace)
            .collect(),
    ))
}

/// What a replay of one realization fixes instead of deriving it from other schemes.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Replay {
    /// Only this scheme (and the references it needs) runs; `None`: every scheme.
    pub only: Option<usize>,
    /// The interval of a matched periodic scheme.
    pub interval: Option<f64>,
    /// The threshold of a calibrated scheme.
    pub threshold: Option<f64>,
}

/// One scheme's run in [`run_traced`]: its metrics, its trace, and the scheme as it ran —
/// with the interval or threshold its match gave it, so that a precoder or trigger of one's
/// own can run in its place on the same terms ([`crate::simulation::simulate_custom`]).
#[derive(Debug, Clone, PartialEq)]
pub struct TracedRun {
    /// The realization's metrics.
    pub metrics: RunMetrics,
    /// Its per-slot trace.
    pub trace: Trace,
    /// The scheme with its matched interval or calibrated threshold.
    pub scheme: Scheme,
}

/// Runs one realization (stream key `seed`) of the experiment's schemes at `point` with a
/// per-slot trace, in stages as a sweep point does (sweep-level matching from `sweep`, if
/// any): a matched scheme takes its reference's interval, or calibrates its threshold to it,
/// in this realization — unless `replay` fixes them. Returns each scheme's metrics and trace
/// (`None` for schemes `replay.only` leaves out). This is the trajectory of Fig. 2 and the
/// replay of a failed realization.
pub fn run_traced(
    experiment: &Experiment,
    point: &Point,
    seed: RealizationSeed,
    sweep: Option<usize>,
    replay: &Replay,
) -> Result<Vec<Option<TracedRun>>, RunError> {
    traced(experiment, point, seed, sweep, replay, &Cancel::default())
}

fn traced(
    experiment: &Experiment,
    point: &Point,
    seed: RealizationSeed,
    sweep: Option<usize>,
    replay: &Replay,
    cancel: &Cancel,
) -> Result<Vec<Option<TracedRun>>, RunError> {
    let mut config = config_at(experiment, point, None);
    config.cancel = cancel.clone();
    let sweep_name = sweep.map_or("trajectory", |s| experiment.sweeps[s].name.as_str());
    // The schemes to run: all, or the one asked for and the reference it needs.
    let needed: Vec<bool> = (0..experiment.schemes.len())
        .map(|i| match replay.only {
            None => true,
            Some(only) => {
                let fixed = match experiment.matching(sweep, only) {
                    Matching::Interval(_) => replay.interval.is_some(),
                    Matching::Threshold(_) => replay.threshold.is_some(),
                    Matching::None => true,
                };
                i == only || (!fixed && experiment.matching(sweep, only).reference() == Some(i))
            }
        })
        .collect();
    let mut runs: Vec<Option<TracedRun>> = vec![None; experiment.schemes.len()];
    in_stages(experiment, sweep, |index, scheme_spec, matching, done| {
        if !needed[index] {
            return Ok(None);
        }
        let mut scheme = scheme_spec.at(point, |r| {
            replay.interval.or_else(|| done.get(r).interval_slots())
        });
        let mut calibration = None;
        if let Matching::Threshold(r) = matching {
            if let Some(threshold) = replay.threshold {
                scheme.trigger = scheme.trigger.with_l_max(threshold);
            } else {
                let (_, found) = calibrate(done.get(r).interval_slots(), point.l_max, |l_max| {
                    let trial = Scheme {
                        trigger: scheme.trigger.with_l_max(l_max),
                        ..scheme
                    };
                    simulate(&config, &trial, seed)
                        .map(|run| vec![run.metrics])
                        .map_err(|e| failed(sweep_name, 0, point, scheme_spec, &trial, seed, e))
                })?;
                scheme.trigger = scheme.trigger.with_l_max(found.l_max);
                calibration = Some(found);
            }
        }
        let run = simulate_with_trace(&config, &scheme, seed)
            .map_err(|e| failed(sweep_name, 0, point, scheme_spec, &scheme, seed, e))?;
        let trace = Trace {
            scheme: scheme_spec.name.clone(),
            records: run.trace.unwrap_or_default(),
            followers: run.followers.into_iter().map(|f| f.states).collect(),
        };
        runs[index] = Some(TracedRun {
            metrics: run.metrics.clone(),
            trace,
            scheme,
        });
        Ok(Some(reduce(
            scheme_spec,
            &scheme,
            &[run.metrics],
            calibration,
        )))
    })?;
    Ok(runs)
}

/// Scheme `index` at `point` as it runs in realization `seed`, without a trace: its interval
/// matched to its reference's in this realization, or its threshold calibrated to it,
/// unless `replay` fixes them — what [`run_traced`] runs, at the cost of the references'
/// untraced runs only. How a precoder or trigger of one's own runs on a scheme's terms.
pub fn resolve_scheme(
    experiment: &Experiment,
    point: &Point,
    seed: RealizationSeed,
    sweep: Option<usize>,
    replay: &Replay,
    index: usize,
) -> Result<Scheme, RunError> {
    let config = config_at(experiment, point, None);
    let sweep_name = sweep.map_or("trajectory", |s| experiment.sweeps[s].name.as_str());
    let spec = &experiment.schemes[index];
    let reference = |r: usize| -> Result<Option<f64>, RunError> {
        let other = &experiment.schemes[r];
        let scheme = other.at(point, |_| None);
        simulate(&config, &scheme, seed)
            .map(|run| run.metrics.interval_slots())
            .map_err(|e| failed(sweep_name, 0, point, other, &scheme, seed, e))
    };
    Ok(match experiment.matching(sweep, index) {
        Matching::None => spec.at(point, |_| None),
        Matching::Interval(r) => {
            let interval = match replay.interval {
                Some(i) => Some(i),
                None => reference(r)?,
            };
            spec.at(point, |_| interval)
        }
        Matching::Threshold(r) => {
            let mut scheme = spec.at(point, |_| None);
            let l_max = match replay.threshold {
                Some(t) => t,
                None => {
                    let (_, found) = calibrate(reference(r)?, point.l_max, |l_max| {
                        let trial = Scheme {
                            trigger: scheme.trigger.with_l_max(l_max),
                            ..scheme
                        };
                        simulate(&config, &trial, seed)
                            .map(|run| vec![run.metrics])
                            .map_err(|e| failed(sweep_name, 0, point, spec, &trial, seed, e))
                    })?;
                    found.l_max
                }
            };
            scheme.trigger = scheme.trigger.with_l_max(l_max);
            scheme
        }
    })
}

/// The error of a realization that failed: where it was (sweep, point, scheme, stream key)
/// and what the scheme ran with, so that `eventmimo simulate` can replay it.
pub(super) fn failed(
    sweep: &str,
    point_index: usize,
    point: &Point,
    spec: &SchemeSpec,
    scheme: &Scheme,
    seed: RealizationSeed,
    source: SimError,
) -> RunError {
    RunError::from(FailedRealization {
        sweep: sweep.to_string(),
        point: point_index,
        snr_db: point.snr_db,
        l_max: point.l_max,
        scheme: spec.name.clone(),
        realization: seed.realization,
        seed: seed.seed,
        point_key: seed.point,
        // Only what the replay cannot derive by itself: a matched interval (a fixed one is
        // in the file), a calibrated threshold.
        interval: matches!(
            spec.trigger,
            TriggerSpec::Periodic(IntervalSpec::MatchedTo(_))
        )
        .then(|| periodic_interval(scheme))
        .flatten(),
        threshold: scheme.trigger.l_max().filter(|&l| l != point.l_max),
        source,
    })
}

/// The configuration of point `p`: the experiment's, or the point's own environment when its
/// sweep varies fields; the SNR is the point's.
pub(super) fn config_at(
    experiment: &Experiment,
    p: &Point,
    environment: Option<&Arc<Environment>>,
) -> SimConfig {
    let (model, link, channel, scenario, formation) = match environment {
        Some(e) => (&e.model, e.link, e.channel, e.scenario, &e.formation),
        None => (
            &experiment.model,
            experiment.link,
            experiment.channel,
            experiment.scenario,
            &experiment.formation,
        ),
    };
    SimConfig {
        model: model.clone(),
        link: LinkParams {
            snr_db: p.snr_db,
            ..link
        },
        channel,
        scenario,
        cancel: Default::default(),
        formation: formation.clone(),
    }
}

fn periodic_interval(scheme: &Scheme) -> Option<f64> {
    match scheme.trigger {
        TriggerPolicy::Periodic { interval } => Some(interval),
        _ => None,
    }
}

pub(super) fn reduce(
    spec: &SchemeSpec,
    scheme: &Scheme,
    metrics: &[RunMetrics],
    calibration: Option<Calibration>,
) -> SchemeResult {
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
    // A formation's followers and its worst follower, per realization.
    let count = metrics.iter().map(|m| m.followers.len()).max().unwrap_or(0);
    let of = |values: &mut dyn Iterator<Item = (f64, f64)>| {
        let (mut d, mut u) = (Accumulator::with_capacity(n), Accumulator::with_capacity(n));
        for (x, y) in values {
            d.push(x);
            u.push(y);
        }
        FollowerSummary {
            deviation: summary(&d),
            input_power: summary(&u),
        }
    };
    let followers: Vec<FollowerSummary> = (0..count)
        .map(|i| {
            of(&mut metrics.iter().map(|m| {
                let f = m.per_follower()[i.min(m.per_follower().len() - 1)];
                (f.mean_deviation, f.mean_input_power)
            }))
        })
        .collect();
    let worst = (count > 0).then(|| of(&mut metrics.iter().map(RunMetrics::worst)));
    SchemeResult {
        scheme: spec.name.clone(),
        runs: n as u64,
        slots,
        transmissions,
        deviation: summary(&deviation),
        input_power: summary(&input),
        energy: summary(&energy),
        configured_interval: periodic_interval(scheme),
        calibration,
        realizations: metrics.to_vec(),
        followers,
        worst,
        sensitivity: None,
    }
}
