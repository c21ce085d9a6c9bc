//! The exceptions and warnings of the package: bad input is a `ValueError` with the CLI's
//! message (which names the field or argument); a file that cannot be read an `OSError`
//! naming it; a realization that failed during a run is a `SimulationError` that carries its
//! replay key, as the CLI's message does; what the CLI warns of is an `EventmimoWarning`.

use eventmimo::experiments::{FailedRealization, ReadError, RunError};
use pyo3::exceptions::{
    PyException, PyOSError, PyOverflowError, PyRuntimeWarning, PyTypeError, PyValueError,
};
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

pyo3::create_exception!(
    eventmimo,
    EventmimoWarning,
    PyRuntimeWarning,
    "A setting or a result that is legal but suspect, which the CLI warns of on stderr: a \
     Doppler frequency past the sampling limit of the slots (before a run), a scheme that lost \
     at least 99% of its transmissions (after it). A RuntimeWarning: \
     `warnings.simplefilter(\"error\", eventmimo.EventmimoWarning)` makes it an error."
);

/// Warns of each of `messages` as an `EventmimoWarning`, attributed to the caller's line; an
/// error where the warnings filter makes it one.
pub fn warn(py: Python<'_>, messages: &[String]) -> PyResult<()> {
    let category = py.get_type::<EventmimoWarning>();
    for message in messages {
        let text = std::ffi::CString::new(message.replace('\0', " "))
            .expect("no NUL is left in the message");
        PyErr::warn(py, category.as_any(), &text, 1)?;
    }
    Ok(())
}

/// The range of a seed, a point key and a realization index, as every interface takes it.
pub const UNSIGNED: &str = "a whole number from 0 to 2⁶⁴ − 1";

/// A whole-number argument as Python gave it, for the function to check where it knows the
/// argument's name: pyo3's own conversion raises `OverflowError: can't convert negative int
/// to unsigned` for `seed=-1`, naming nothing.
pub struct Whole(Result<u64, Refused>);

enum Refused {
    /// An int out of 0 … 2⁶⁴ − 1, as Python prints it.
    Range(String),
    /// Not an int: why not.
    Type(String),
}

impl Whole {
    /// 0, as a default.
    pub const ZERO: Whole = Whole(Ok(0));

    /// The value, or a `ValueError` naming `name` and saying it must be `range` (`TypeError`
    /// for a value that is not an int).
    pub fn get(self, name: &str, range: impl FnOnce() -> String) -> PyResult<u64> {
        match self.0 {
            Ok(v) => Ok(v),
            Err(Refused::Range(given)) => Err(value_error(format!(
                "{name}: must be {}, got {given}",
                range()
            ))),
            Err(Refused::Type(why)) => Err(PyTypeError::new_err(format!("{name}: {why}"))),
        }
    }

    /// The value in 0 … 2⁶⁴ − 1, or a `ValueError` naming `name`.
    pub fn unsigned(self, name: &str) -> PyResult<u64> {
        self.get(name, || UNSIGNED.into())
    }
}

impl<'a, 'py> FromPyObject<'a, 'py> for Whole {
    type Error = PyErr;

    fn extract(value: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let py = value.py();
        Ok(Whole(value.extract::<u64>().map_err(|e| {
            if e.is_instance_of::<PyOverflowError>(py) {
                Refused::Range(value.str().map_or_else(|_| "?".into(), |s| s.to_string()))
            } else {
                Refused::Type(e.value(py).to_string())
            }
        })))
    }
}

/// The exception of a file that cannot be read: an `OSError` of the errno's subclass
/// (`FileNotFoundError`, `IsADirectoryError`, …) with `filename` set, or a `ValueError` for a
/// file too large or not text. Each names the path.
pub fn read_error(e: ReadError) -> PyErr {
    match &e {
        ReadError::Io { path, source } => match source.raw_os_error() {
            // OSError(errno, strerror, filename) is the errno's subclass, as open() raises.
            Some(errno) => {
                let strerror = source.to_string();
                let strerror = strerror
                    .strip_suffix(&format!(" (os error {errno})"))
                    .unwrap_or(&strerror)
                    .to_string();
                PyOSError::new_err((errno, strerror, path.as_os_str().to_owned()))
            }
            None => PyOSError::new_err(e.to_string()),
        },
        ReadError::TooLarge { .. } | ReadError::NotText { .. } => value_error(e.to_string()),
    }
}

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
