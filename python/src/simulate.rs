//! `simulate()`: one realization of one scheme, as `eventmimo simulate` runs it, with its
//! metrics and per-slot NumPy arrays (a [`Realization`]) — and with a precoder or trigger
//! written in Python in place of the scheme's own (SPEC 14).

use crate::callables::{Failure, PyPrecoder, PyTrigger};
use crate::errors::{Origin, Whole, add_note, run_error, simulation_error, value_error};
use crate::experiment::{Experiment, paper};
use crate::realization::{Realization, trace_dict};
use eventmimo::experiments::{
    FailedRealization, Matching, Point, Replay, TracedRun, resolve_scheme, run_traced,
};
use eventmimo::precoding::Precoder;
use eventmimo::simulation::{
    ConfigError, RealizationSeed, RunResult, Scheme, SimError, simulate_custom,
};
use eventmimo::trigger::Trigger;
use nalgebra::{Dyn, U8};
use pyo3::prelude::*;
use std::sync::Arc;

fn periodic_interval(scheme: &Scheme) -> Option<f64> {
    match scheme.trigger {
        eventmimo::simulation::TriggerPolicy::Periodic { interval } => Some(interval),
        _ => None,
    }
}

/// Runs one realization of scheme `scheme` of `exp` (default: the paper's) at `snr_db` and
/// `l_max`, on the stream key `(seed, point_key, realization)` (`seed` defaults to the
/// experiment's; each of the three is a whole number from 0 to 2⁶⁴ − 1), as `eventmimo
/// simulate` does: a matched scheme takes its reference's interval in this realization, or
/// calibrates its threshold to it, unless `interval` or `threshold` is given (`sweep`
/// applies a sweep's `match_interval`). A formation's schemes (SPEC 12) run as they do in
/// its sweeps. Returns a Realization with its metrics and, with `trace=True`, per-slot
/// arrays. Raises ValueError naming the argument that is out of range.
///
/// `precoder=f` replaces the scheme's precoder by a Python callable
/// `f(H, Sigma, noise_variance, power) -> F`, called on each transmission: H complex
/// (N_F, N_L), Sigma (8, 8) the prior covariance, noise_variance σ² per real dimension,
/// power = P_max/q, and F complex (N_L, 8) with tr(FᴴF) ≤ power. `trigger=g` replaces the
/// scheme's trigger by `g(expected_lyapunov, expected_drift, slot) -> bool`. The scheme's
/// other half, its interval or threshold, and every random stream stay as they are. Either
/// serves one follower of the paper's link: with a formation of several followers it is a
/// ValueError. An F of the wrong shape, not finite or over the budget, or a trigger that
/// does not return a bool, raises ValueError naming the rule and the slot; an exception of
/// the callable propagates with a note of the slot.
#[pyfunction]
#[pyo3(
    signature = (
        exp=None, scheme="proposed", snr_db=10.0, l_max=1.0, seed=None,
        realization=Whole::ZERO, trace=true, precoder=None, trigger=None,
        point_key=Whole::ZERO, interval=None, threshold=None, sweep=None
    ),
    // As the signature above: its `Whole::ZERO` is the int 0.
    text_signature = "(exp=None, scheme='proposed', snr_db=10.0, l_max=1.0, seed=None, \
                      realization=0, trace=True, precoder=None, trigger=None, point_key=0, \
                      interval=None, threshold=None, sweep=None)"
)]
#[allow(clippy::too_many_arguments)]
pub fn simulate<'py>(
    py: Python<'py>,
    exp: Option<&Experiment>,
    scheme: &str,
    snr_db: f64,
    l_max: f64,
    seed: Option<Whole>,
    realization: Whole,
    trace: bool,
    precoder: Option<Bound<'py, PyAny>>,
    trigger: Option<Bound<'py, PyAny>>,
    point_key: Whole,
    interval: Option<f64>,
    threshold: Option<f64>,
    sweep: Option<&str>,
) -> PyResult<Realization> {
    let experiment = exp.cloned().unwrap_or_else(paper).inner;
    let exp = exp.cloned();
    let exp = exp.as_ref();
    let seed = seed.map(|s| s.unsigned("seed")).transpose()?;
    let realization = realization.unsigned("realization")?;
    let point_key = point_key.unsigned("point_key")?;
    let index = experiment
        .schemes
        .iter()
        .position(|s| s.name == scheme)
        .ok_or_else(|| {
            let names: Vec<&str> = experiment.schemes.iter().map(|s| s.name.as_str()).collect();
            value_error(format!(
                "scheme: no scheme is named \"{scheme}\" (known: {})",
                names.join(", ")
            ))
        })?;
    let point = Point::new(snr_db, l_max);
    let config = experiment.config(&point);
    config.validate().map_err(|e| match e {
        // The argument is the link's SNR: named once, as the argument.
        ConfigError::Link {
            field: "snr_db",
            message,
        } => value_error(format!("snr_db: {message}, got {snr_db}")),
        other => value_error(other.to_string()),
    })?;
    for (name, value, low) in [
        ("l_max", Some(l_max), 0.0),
        ("interval", interval, 1.0),
        ("threshold", threshold, 0.0),
    ] {
        if let Some(v) = value
            && !(v.is_finite() && v >= low)
        {
            return Err(value_error(format!(
                "{name}: must be a finite number ≥ {low}, got {v}"
            )));
        }
    }
    let sweep_index = match sweep {
        None => None,
        Some(name) => Some(
            experiment
                .sweeps
                .iter()
                .position(|s| s.name == name)
                .ok_or_else(|| value_error(format!("sweep: no sweep is named \"{name}\"")))?,
        ),
    };
    let matching = experiment.matching(sweep_index, index);
    if interval.is_some() && !matches!(matching, Matching::Interval(_)) {
        return Err(value_error(format!(
            "interval: scheme \"{scheme}\" does not have its interval matched to another's"
        )));
    }
    if threshold.is_some() && !matches!(matching, Matching::Threshold(_)) {
        return Err(value_error(format!(
            "threshold: scheme \"{scheme}\" does not have its threshold matched to another's"
        )));
    }
    for (name, f) in [("precoder", &precoder), ("trigger", &trigger)] {
        let Some(f) = f else { continue };
        if !f.is_callable() {
            return Err(value_error(format!("{name}: must be a callable")));
        }
        if let Some(formation) = config.formation.as_ref().filter(|f| !f.is_single()) {
            return Err(value_error(format!(
                "{name}: the experiment flies a formation of {} follower{}, which only the \
                 built-in schemes serve (leave out precoder and trigger); a {name} of one's \
                 own serves one follower of the paper's link (formation.count = 1, no noise_db)",
                formation.len(),
                if formation.len() == 1 { "" } else { "s" }
            )));
        }
    }
    let key = RealizationSeed {
        seed: seed.unwrap_or(experiment.seed),
        point: point_key,
        realization,
    };
    let replay = Replay {
        only: Some(index),
        interval,
        threshold,
    };
    let toml = exp.map_or_else(|| paper().toml(), Experiment::toml);
    let origin = exp.map_or(Origin::Paper, |e| e.origin.clone());
    if precoder.is_none() && trigger.is_none() {
        // The scheme as it is: what `eventmimo simulate` runs, a formation's schemes included.
        let runs = py
            .detach(|| run_traced(&experiment, &point, key, sweep_index, &replay))
            .map_err(|e| run_error(py, &e, &origin, &toml))?;
        let TracedRun {
            metrics,
            trace: traced,
            scheme: resolved,
        } = runs
            .into_iter()
            .nth(index)
            .flatten()
            .expect("the scheme asked for runs");
        let trace = trace
            .then(|| trace_dict(py, &traced.records, &traced.followers).map(Bound::unbind))
            .transpose()?;
        return Ok(Realization {
            scheme: scheme.to_string(),
            seed: key.seed,
            point_key,
            realization,
            metrics,
            interval: periodic_interval(&resolved),
            threshold: resolved.trigger.l_max().filter(|&l| l != l_max),
            trace,
        });
    }
    // The scheme as it runs here: its match resolved in this realization (the references
    // run untraced; nothing else does).
    let resolved = py
        .detach(|| resolve_scheme(&experiment, &point, key, sweep_index, &replay, index))
        .map_err(|e| run_error(py, &e, &origin, &toml))?;
    let failure = |source: SimError| FailedRealization {
        sweep: sweep.unwrap_or("trajectory").to_string(),
        point: 0,
        snr_db,
        l_max,
        scheme: scheme.to_string(),
        realization,
        seed: key.seed,
        point_key,
        interval: matches!(matching, Matching::Interval(_))
            .then(|| periodic_interval(&resolved))
            .flatten(),
        threshold: resolved.trigger.l_max().filter(|&l| l != l_max),
        source,
    };
    let mut own_precoder = precoder.map(|f| PyPrecoder {
        func: Arc::new(f.unbind()),
        error: None,
        report: None,
    });
    let mut own_trigger = trigger.map(|f| PyTrigger {
        func: Arc::new(f.unbind()),
        error: None,
        l_max: None,
        report: None,
    });
    let mut scheme_trigger = resolved
        .instantiate()
        .map_err(|e| value_error(e.to_string()))?;
    let mut scheme_precoder = resolved.precoder;
    // Without the GIL: the callables take it for each call, and other threads run between.
    let outcome = py.detach(|| match (&mut own_precoder, &mut own_trigger) {
        (Some(p), Some(t)) => run(&config, p, t, key, trace),
        (Some(p), None) => run(&config, p, &mut scheme_trigger, key, trace),
        (None, Some(t)) => run(&config, &mut scheme_precoder, t, key, trace),
        (None, None) => unreachable!("without a callable the scheme ran as it is, above"),
    });
    let result = match outcome {
        Ok(run) => run,
        Err(e) => {
            let slot = match &e {
                SimError::Precoding { slot, .. } | SimError::Trigger { slot, .. } => Some(*slot),
                _ => None,
            };
            let kept = match &e {
                SimError::Precoding { .. } => own_precoder
                    .and_then(|p| p.error)
                    .map(|err| ("precoder", err)),
                SimError::Trigger { .. } => own_trigger
                    .and_then(|t| t.error)
                    .map(|err| ("trigger", err)),
                _ => None,
            };
            return Err(match (kept, slot) {
                (Some((who, Failure::Rule(err))), Some(slot)) => {
                    value_error(format!("{who}, slot {slot}: {}", err.value(py)))
                }
                (Some((who, Failure::Raised(err))), Some(slot)) => {
                    add_note(
                        py,
                        &err,
                        format!("raised by the {who} passed to simulate, in slot {slot}"),
                    );
                    err
                }
                // Bad input that only the parts reveal: spectral sampling with a precoder
                // or channel model of one's own, which need the whole channel matrix.
                _ if matches!(e, SimError::Config(_)) => value_error(e.to_string()),
                _ if e == SimError::Cancelled => pyo3::exceptions::PyKeyboardInterrupt::new_err(()),
                _ => simulation_error(py, &failure(e), &origin, &toml),
            });
        }
    };
    let trace = result
        .trace
        .as_deref()
        .map(|r| trace_dict(py, r, &[]).map(Bound::unbind))
        .transpose()?;
    Ok(Realization {
        scheme: scheme.to_string(),
        seed: key.seed,
        point_key,
        realization,
        metrics: result.metrics,
        interval: periodic_interval(&resolved),
        threshold: resolved.trigger.l_max().filter(|&l| l != l_max),
        trace,
    })
}

fn run<P, T>(
    config: &eventmimo::simulation::SimConfig,
    precoder: &mut P,
    trigger: &mut T,
    key: RealizationSeed,
    trace: bool,
) -> Result<RunResult, SimError>
where
    P: Precoder<U8, U8> + Precoder<Dyn, Dyn>,
    T: Trigger,
{
    simulate_custom(config, precoder, trigger, key, trace)
}
