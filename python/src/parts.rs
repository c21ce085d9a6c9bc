//! Parts of one's own from Python in a whole experiment (issue 26): `with_precoder`,
//! `with_trigger`, `with_channel` register a callable by name, `with_scheme` adds a scheme,
//! and `run` then runs them in the Rust engine over every sweep, match and calibration.
//!
//! ```text
//! precoder(H, Sigma, noise_variance, power) -> F          as in simulate()
//! trigger(expected_lyapunov, expected_drift, slot, l_max) -> bool
//! channel(slot, rng) -> H   complex (N_F, N_L); rng: numpy Generator of the realization
//! ```
//!
//! Each realization gets its own instance; a channel's `rng` is a `numpy.random.Generator`
//! (PCG64) seeded from 128 bits of the realization's own stream (`Purpose::Custom(1)`), so a
//! Python channel is reproducible and independent of the thread count. A part's identity is
//! its name, the version its author declares and the SHA-256 of its source where `inspect`
//! can read it. A failure inside a callable is kept here by part and realization, so that
//! `run` raises the callable's own exception, its traceback intact, with the realization's
//! place (scheme, sweep, point, realization, slot) as a note.

use crate::callables::{Failure, PyPrecoder, PyTrigger, Report};
use crate::errors::value_error;
use eventmimo::experiments as core;
use eventmimo::link::{C64, ChannelMatrix, ChannelModel};
use eventmimo::parts::{
    MakeChannel, MakePrecoder, MakeTrigger, OwnChannel, OwnPrecoder, PartId, PartKind, Registered,
};
use eventmimo::streams::{Purpose, RealizationSeed, Streams};
use eventmimo::trigger::Trigger;
use nalgebra::{DefaultAllocator, Dim};
use numpy::{Complex64, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use rand::Rng;
use std::sync::{Arc, Mutex};

/// The purpose of a Python channel's stream: custom purpose 1 (the built-in models use
/// none), so that a Python channel changes no other draw.
pub const CHANNEL_PURPOSE: Purpose = Purpose::Custom(1);
/// At most this many failures are kept between runs: a realization stops at its first, but
/// a run of many failing realizations needs only the first.
const KEPT: usize = 1024;

struct Kept {
    part: String,
    seed: RealizationSeed,
    failure: Failure,
}

static STASH: Mutex<Vec<Kept>> = Mutex::new(Vec::new());

/// Keeps the failure of part `part` in realization `seed`.
pub fn stash(part: &str, seed: RealizationSeed, failure: Failure) {
    if let Ok(mut kept) = STASH.lock()
        && kept.len() < KEPT
    {
        kept.push(Kept {
            part: part.to_string(),
            seed,
            failure,
        });
    }
}

/// The first failure kept of one of `parts` in realization `seed`, and forgets every failure
/// of `parts`.
pub fn take(parts: &[String], seed: RealizationSeed) -> Option<(String, Failure)> {
    let mut kept = STASH.lock().ok()?;
    let found = kept
        .iter()
        .position(|k| k.seed == seed && parts.contains(&k.part))
        .map(|i| kept.remove(i));
    kept.retain(|k| !parts.contains(&k.part));
    found.map(|k| (k.part, k.failure))
}

/// The SHA-256 of `f`'s source, when `inspect` can read it (not for a built-in, nor for a
/// function typed at an interactive prompt).
fn source_hash(py: Python<'_>, f: &Bound<'_, PyAny>) -> Option<String> {
    let source = py
        .import("inspect")
        .ok()?
        .call_method1("getsource", (f,))
        .ok()?;
    let digest = py
        .import("hashlib")
        .ok()?
        .call_method1("sha256", (source.call_method1("encode", ("utf-8",)).ok()?,))
        .ok()?
        .call_method0("hexdigest")
        .ok()?;
    Some(format!("sha256:{}", digest.extract::<String>().ok()?))
}

fn identity(
    py: Python<'_>,
    kind: PartKind,
    name: &str,
    f: &Bound<'_, PyAny>,
    version: &str,
) -> PyResult<PartId> {
    let what = kind.name();
    if !f.is_callable() {
        return Err(value_error(format!(
            "{what}: must be a callable, got {}",
            f.get_type().name()?
        )));
    }
    if version.is_empty() || version.len() > 64 {
        return Err(value_error("version: must be 1 to 64 characters"));
    }
    Ok(PartId {
        kind,
        name: name.to_string(),
        version: version.to_string(),
        source: source_hash(py, f),
    })
}

fn refused(e: core::ExperimentError) -> PyErr {
    value_error(e.to_string())
}

/// `experiment` with Python precoder `f` registered as `name`.
pub fn with_precoder(
    py: Python<'_>,
    experiment: &core::Experiment,
    name: &str,
    f: &Bound<'_, PyAny>,
    version: &str,
) -> PyResult<core::Experiment> {
    let id = identity(py, PartKind::Precoder, name, f, version)?;
    let func = Arc::new(f.clone().unbind());
    let part = name.to_string();
    let make: MakePrecoder = Arc::new(move |seed: &RealizationSeed| {
        Box::new(PyPrecoder {
            func: func.clone(),
            error: None,
            report: Some(Report {
                part: part.clone(),
                seed: *seed,
            }),
        }) as Box<dyn OwnPrecoder>
    });
    experiment
        .clone()
        .with_registered_precoder(Registered { id, make })
        .map_err(refused)
}

/// `experiment` with Python trigger `f` registered as `name`.
pub fn with_trigger(
    py: Python<'_>,
    experiment: &core::Experiment,
    name: &str,
    f: &Bound<'_, PyAny>,
    version: &str,
) -> PyResult<core::Experiment> {
    let id = identity(py, PartKind::Trigger, name, f, version)?;
    let func = Arc::new(f.clone().unbind());
    let part = name.to_string();
    let make: MakeTrigger = Arc::new(move |l_max: f64, seed: &RealizationSeed| {
        Box::new(PyTrigger {
            func: func.clone(),
            error: None,
            l_max: Some(l_max),
            report: Some(Report {
                part: part.clone(),
                seed: *seed,
            }),
        }) as Box<dyn Trigger>
    });
    experiment
        .clone()
        .with_registered_trigger(Registered { id, make })
        .map_err(refused)
}

/// `experiment` with Python channel `f` registered as `name`.
pub fn with_channel(
    py: Python<'_>,
    experiment: &core::Experiment,
    name: &str,
    f: &Bound<'_, PyAny>,
    version: &str,
) -> PyResult<core::Experiment> {
    let id = identity(py, PartKind::Channel, name, f, version)?;
    let func = Arc::new(f.clone().unbind());
    let part = name.to_string();
    let make: MakeChannel = Arc::new(move |seed: &RealizationSeed| {
        Box::new(PyChannel {
            func: func.clone(),
            rng: None,
            report: Report {
                part: part.clone(),
                seed: *seed,
            },
            failed: false,
        }) as Box<dyn OwnChannel>
    });
    experiment
        .clone()
        .with_registered_channel(Registered { id, make })
        .map_err(refused)
}

/// A Python callable `channel(slot, rng) -> H` as a [`ChannelModel`], with its realization's
/// generator. After a failure it writes NaN, which stops the realization at its next use of
/// the channel; the failure itself is kept for `run` to raise.
pub struct PyChannel {
    func: Arc<Py<PyAny>>,
    rng: Option<Py<PyAny>>,
    report: Report,
    failed: bool,
}

impl PyChannel {
    fn fail(&mut self, failure: Failure) {
        if !self.failed {
            self.failed = true;
            crate::parts::stash(&self.report.part, self.report.seed, failure);
        }
    }

    fn call<NF: Dim, NL: Dim>(
        &mut self,
        py: Python<'_>,
        slot: u64,
        h: &mut ChannelMatrix<NF, NL>,
    ) -> Result<(), Failure>
    where
        DefaultAllocator: nalgebra::allocator::Allocator<NF, NL>,
    {
        let rule = |m: String| Failure::Rule(value_error(m));
        let rng = match &self.rng {
            Some(rng) => rng.bind(py).clone(),
            None => return Err(rule("the channel's generator was not made".into())),
        };
        let out = self
            .func
            .bind(py)
            .call1((slot, rng))
            .map_err(Failure::Raised)?;
        let (nf, nl) = h.shape();
        let wanted = format!("H must be N_F × N_L = {nf} × {nl}");
        let array = py
            .import("numpy")
            .and_then(|np| np.call_method1("asarray", (&out,)))
            .map_err(|e| {
                rule(format!(
                    "type: the channel returned no array ({wanted}): {e}"
                ))
            })?;
        let dtype: String = array
            .getattr("dtype")
            .and_then(|d| d.getattr("name"))
            .and_then(|n| n.extract())
            .unwrap_or_else(|_| "?".into());
        if !["complex128", "float64"].contains(&dtype.as_str()) {
            return Err(rule(format!(
                "type: the channel returned dtype {dtype}; H must be complex128 (or float64), \
                 {wanted}"
            )));
        }
        let array = array
            .call_method1("astype", ("complex128",))
            .map_err(|e| rule(format!("type: {e}")))?;
        let array: PyReadonlyArray2<'_, Complex64> = array.extract().map_err(|_| {
            rule(format!(
                "shape: the channel returned no 2-d array; {wanted}"
            ))
        })?;
        if array.shape() != [nf, nl] {
            return Err(rule(format!(
                "shape: the channel returned shape ({}, {}); {wanted}",
                array.shape()[0],
                array.shape()[1]
            )));
        }
        for ((i, j), v) in array.as_array().indexed_iter() {
            if !(v.re.is_finite() && v.im.is_finite()) {
                return Err(rule(format!(
                    "finite: the channel's H[{i}, {j}] of slot {slot} is {v}"
                )));
            }
            h[(i, j)] = *v;
        }
        Ok(())
    }
}

impl<NF: Dim, NL: Dim> ChannelModel<NF, NL> for PyChannel
where
    DefaultAllocator: nalgebra::allocator::Allocator<NF, NL>,
{
    fn start(&mut self, streams: &Streams) {
        let mut stream = streams.sequential(CHANNEL_PURPOSE);
        let words: Vec<u32> = (0..4).map(|_| stream.next_u32()).collect();
        let made = Python::attach(|py| -> PyResult<Py<PyAny>> {
            let random = py.import("numpy")?.getattr("random")?;
            let bits = random.call_method1("PCG64", (words,))?;
            Ok(random.call_method1("Generator", (bits,))?.unbind())
        });
        match made {
            Ok(rng) => self.rng = Some(rng),
            Err(e) => self.fail(Failure::Raised(e)),
        }
    }

    fn draw(&mut self, slot: u64, _streams: &Streams, h: &mut ChannelMatrix<NF, NL>) {
        if !self.failed
            && let Err(e) = Python::attach(|py| self.call(py, slot, h))
        {
            self.fail(e);
        }
        if self.failed {
            h.fill(C64::new(f64::NAN, f64::NAN));
        }
    }
}

/// The exception of the Python part that made realization `error` fail, with the
/// realization's place as a note: its own exception as raised, its traceback intact, or the
/// ValueError of a rule its output broke. `None` when no Python part failed there (the run's
/// own SimulationError then says what did).
pub fn raised(
    py: Python<'_>,
    experiment: &core::Experiment,
    error: &core::RunError,
) -> Option<PyErr> {
    let failure = &error.0;
    let index = experiment
        .schemes
        .iter()
        .position(|s| s.name == failure.scheme)?;
    let section = &experiment.file().schemes[index];
    let mut names = vec![section.precoder.clone(), section.trigger.clone()];
    names.extend(experiment.own_names().channel.clone());
    let seed = RealizationSeed {
        seed: failure.seed,
        point: failure.point_key,
        realization: failure.realization,
    };
    let (part, kept) = take(&names, seed)?;
    let slot = match &failure.source {
        eventmimo::simulation::SimError::Precoding { slot, .. }
        | eventmimo::simulation::SimError::Trigger { slot, .. }
        | eventmimo::simulation::SimError::NonFinite { slot, .. }
        | eventmimo::simulation::SimError::Estimation { slot, .. } => format!(", slot {slot}"),
        _ => String::new(),
    };
    let place = format!(
        "scheme \"{}\", sweep \"{}\" point {} (SNR {} dB, L_max {}), realization {}{slot}",
        failure.scheme,
        failure.sweep,
        failure.point,
        failure.snr_db,
        failure.l_max,
        failure.realization
    );
    Some(match kept {
        Failure::Rule(err) => value_error(format!("{part}: {place}: {}", err.value(py))),
        Failure::Raised(err) => {
            crate::errors::add_note(py, &err, format!("raised by \"{part}\" in {place}"));
            err
        }
    })
}
