//! The traced realization: one realization of every scheme at a point, with its per-slot
//! trace — the trajectory of Fig. 2 and the replay of a failed realization.
//!
//! Takes an experiment, a point and a stream key; gives each scheme's metrics and trace. In
//! stages as a sweep point: a matched scheme takes its reference's interval, or calibrates
//! its threshold to it, in this one realization.

use super::calibration::calibrate;
use super::failure::{RunError, failed};
use super::plan::{TRAJECTORY_KEY, config_at};
use super::reduce::reduce;
use super::results::{SchemeResult, Trace};
use super::{Environment, Experiment, Matching, Point, SchemeSpec};
use crate::simulation::{
    Cancel, RealizationSeed, RunMetrics, Scheme, simulate, simulate_with_trace,
};
use std::sync::Arc;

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

/// The environment of the realization keyed `key` of sweep `sweep`: its point's own when
/// that sweep varies fields ([`super::point_key`] is `sweep·2³² + point`), the named sweep
/// point's for the trajectory, else `None` (the experiment's). A replay of a failed
/// realization (which names its sweep) thereby runs in the environment it failed in; a key
/// given without a sweep keeps the experiment's own.
fn environment_of(
    experiment: &Experiment,
    key: u64,
    sweep: Option<usize>,
) -> Option<&Arc<Environment>> {
    let (s, point) = if key == TRAJECTORY_KEY {
        experiment.trajectory.as_ref()?.sweep_point?
    } else {
        let s = sweep?;
        if (key >> 32) as usize != s {
            return None;
        }
        (s, (key & 0xffff_ffff) as usize)
    };
    experiment.sweeps.get(s)?.environments.get(point)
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
    let mut config = config_at(
        experiment,
        point,
        environment_of(experiment, seed.point, sweep),
    );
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
    let config = config_at(
        experiment,
        point,
        environment_of(experiment, seed.point, sweep),
    );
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
