//! The exceptions of the package: bad input is a `ValueError` with the CLI's message (which
//! names the field); a realization that failed during a run is a `SimulationError` that
//! carries its replay key, as the CLI's message does.

use eventmimo::experiments::{FailedRealization, RunError};
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;

pyo3::create_exception!(
    eventmimo,
    SimulationError,
    PyException,
    "A realization failed during a run. Its attributes locate it and replay it alone: \
     `sweep`, `point`, `scheme`, `snr_db`, `l_max`, `seed`, `point_key`, `realization`, \
     `interval` and `threshold` (a matched interval or calibrated threshold it ran with, or \
     None), `experiment_toml` (the experiment as run), and `replay`, the `eventmimo \
     simulate` command that reruns it (with `--experiment` naming the file it came from, or \
     EXPERIMENT.toml: write `experiment_toml` there)."
);

/// Where an experiment came from, for the replay command of its failures.
#[derive(Debug, Clone, PartialEq)]
pub enum Origin {
    /// `eventmimo.paper()`, unchanged: the CLI's default.
    Paper,
    /// `Experiment.from_file(path)`, unchanged.
    File(std::path::PathBuf),
    /// TOML text or a changed experiment: only its `experiment_toml` reproduces it.
    Text,
}

/// A `ValueError` with `message`.
pub fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// The `SimulationError` of a failed realization, its key as attributes; `origin` and
/// `toml` say how to give the replay its experiment.
pub fn simulation_error(
    py: Python<'_>,
    failure: &FailedRealization,
    origin: &Origin,
    toml: &str,
) -> PyErr {
    let replay = match origin {
        Origin::Paper => failure.replay_command(None),
        Origin::File(path) => failure.replay_command(Some(path)),
        Origin::Text => failure.replay_command(Some(std::path::Path::new("EXPERIMENT.toml"))),
    };
    let hint = if *origin == Origin::Text {
        " (after writing the error's experiment_toml to EXPERIMENT.toml)"
    } else {
        ""
    };
    let err = SimulationError::new_err(format!("{failure}\n  replay it with: {replay}{hint}"));
    let value = err.value(py);
    let set = || -> PyResult<()> {
        value.setattr("sweep", &failure.sweep)?;
        value.setattr("point", failure.point)?;
        value.setattr("scheme", &failure.scheme)?;
        value.setattr("snr_db", failure.snr_db)?;
        value.setattr("l_max", failure.l_max)?;
        value.setattr("seed", failure.seed)?;
        value.setattr("point_key", failure.point_key)?;
        value.setattr("realization", failure.realization)?;
        value.setattr("interval", failure.interval)?;
        value.setattr("threshold", failure.threshold)?;
        value.setattr("experiment_toml", toml)?;
        value.setattr("replay", &replay)?;
        Ok(())
    };
    match set() {
        Ok(()) => err,
        Err(e) => e,
    }
}

/// A run's error as the exception Python sees.
pub fn run_error(py: Python<'_>, error: &RunError, origin: &Origin, toml: &str) -> PyErr {
    simulation_error(py, &error.0, origin, toml)
}

/// Attaches `note` to a user's exception (`add_note` from Python 3.11; the `__notes__`
/// attribute it sets, before).
pub fn add_note(py: Python<'_>, err: &PyErr, note: String) {
    let value = err.value(py);
    if value.call_method1("add_note", (note.clone(),)).is_err() {
        let _ = value.setattr("__notes__", vec![note]);
    }
}
