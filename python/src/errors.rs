//! The exceptions of the package: bad input is a `ValueError` with the CLI's message (which
//! names the field); a realization that failed during a run is a `SimulationError` that
//! carries its replay key, as the CLI's message does.

use eventmimo::experiments::{FailedRealization, RunError};
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;

pyo3::create_exception!(
    _eventmimo,
    SimulationError,
    PyException,
    "A realization failed during a run. Its attributes locate it and replay it alone: \
     `sweep`, `point`, `scheme`, `snr_db`, `l_max`, `seed`, `point_key`, `realization`, \
     `interval` and `threshold` (what it ran with, or None), and `replay`, the \
     `eventmimo simulate` command that reruns it."
);

/// A `ValueError` with `message`.
pub fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// The `SimulationError` of a failed realization, its key as attributes.
pub fn simulation_error(py: Python<'_>, failure: &FailedRealization) -> PyErr {
    let err = SimulationError::new_err(format!(
        "{failure}\n  replay it with: {}",
        failure.replay_command(None)
    ));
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
        value.setattr("replay", failure.replay_command(None))?;
        Ok(())
    };
    match set() {
        Ok(()) => err,
        Err(e) => e,
    }
}

/// A run's error as the exception Python sees.
pub fn run_error(py: Python<'_>, error: &RunError) -> PyErr {
    simulation_error(py, &error.0)
}
