//! eventmimo from Python (SPEC 14): the Rust core as the extension module
//! `eventmimo._eventmimo`, which the package `eventmimo` re-exports. Nothing is computed here
//! that the core does not compute; this crate converts, checks the callables a user brings,
//! and keeps the interpreter responsive (the GIL released while Rust runs, Ctrl-C honoured).
//!
//! ```text
//! errors.rs      ValueError, OSError, SimulationError (with the replay key), EventmimoWarning
//! values.rs      Python values → TOML values for Experiment.with_values
//! experiment.rs  Experiment: paper(), from_toml, from_file, with_values, run
//! results.rs     Results: sweep (NumPy columns of the CSV), claims, write
//! callables.rs   a Python precoder or trigger inside the slot loop, checked
//! simulate.rs    simulate(): one realization of a scheme, as a Realization
//! realization.rs Realization: its metrics and per-slot NumPy arrays
//! ```

mod callables;
mod errors;
mod experiment;
mod realization;
mod results;
mod simulate;
mod values;

use pyo3::prelude::*;

/// The Rust core of eventmimo; import the package `eventmimo`, not this module.
#[pymodule]
fn _eventmimo(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add(
        "SimulationError",
        m.py().get_type::<errors::SimulationError>(),
    )?;
    m.add(
        "EventmimoWarning",
        m.py().get_type::<errors::EventmimoWarning>(),
    )?;
    m.add_class::<experiment::Experiment>()?;
    m.add_class::<results::Results>()?;
    m.add_class::<realization::Realization>()?;
    m.add_function(wrap_pyfunction!(experiment::paper, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(callables::channel_modes, m)?)?;
    m.add_function(wrap_pyfunction!(callables::prior_modes, m)?)?;
    Ok(())
}
