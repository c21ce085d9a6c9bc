//! eventmimo from Python (SPEC 14): the Rust core as the extension module
//! `eventmimo._eventmimo`, which the package `eventmimo` re-exports. Nothing is computed here
//! that the core does not compute; this crate converts, checks the callables a user brings,
//! and keeps the interpreter responsive (the GIL released while Rust runs, Ctrl-C honoured).
//!
//! ```text
//! errors.rs      ValueError, OSError, SimulationError (with the replay key), EventmimoWarning
//! values.rs      Python values → TOML values for Experiment.with_values
//! experiment.rs  Experiment: paper(), from_toml, from_file, with_values, run
//! progress.rs    run(progress=True)'s tqdm bar, closed however the run ends
//! results.rs     Results: sweep (NumPy columns of the CSV), claims, write
//! callables.rs   a Python precoder or trigger inside the slot loop, checked
//! parts.rs       Python precoders, triggers and channels by name in a whole experiment
//! shards.rs      run(out=DIR, shard=(i, n) or "slurm") and merge(DIR, experiment)
//! simulate.rs    simulate(): one realization of a scheme, as a Realization
//! realization.rs Realization: its metrics and per-slot NumPy arrays
//! frames.rs      the tables as pandas DataFrames and an xarray Dataset
//! conventions.rs pickling, == and hash of Experiment, the reprs
//! builtins.rs    precode() and draw_channel(): the built-in parts, callable directly
//! ```

mod builtins;
mod callables;
mod conventions;
mod errors;
mod experiment;
mod frames;
mod parts;
mod progress;
mod realization;
mod results;
mod shards;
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
    m.add_function(wrap_pyfunction!(shards::merge, m)?)?;
    m.add_function(wrap_pyfunction!(shards::slurm_role, m)?)?;
    m.add_function(wrap_pyfunction!(callables::channel_modes, m)?)?;
    m.add_function(wrap_pyfunction!(callables::prior_modes, m)?)?;
    m.add_function(wrap_pyfunction!(builtins::precode, m)?)?;
    m.add_function(wrap_pyfunction!(builtins::draw_channel, m)?)?;
    // What pickles call to rebuild the three classes (conventions.rs): attributes, not in
    // `__all__`, for they are no part of the API.
    m.setattr(
        "_experiment",
        wrap_pyfunction!(conventions::_experiment, m)?,
    )?;
    m.setattr("_results", wrap_pyfunction!(conventions::_results, m)?)?;
    m.setattr(
        "_realization",
        wrap_pyfunction!(conventions::_realization, m)?,
    )?;
    Ok(())
}
