//! `Experiment.run(progress=True)`'s bar: a `tqdm.auto` bar (a widget in Jupyter, text in a
//! terminal) where tqdm is installed, which eventmimo does not require. The bar is closed
//! when it is dropped, so however `run` ends — finished, failed, or stopped by Ctrl-C — no
//! bar is left open. Without tqdm, `run` prints the count on stderr instead.

use pyo3::prelude::*;
use pyo3::types::PyDict;

/// An open `tqdm.auto.tqdm` bar of a run's realizations, closed when dropped.
pub struct Bar<'py>(Bound<'py, PyAny>);

impl<'py> Bar<'py> {
    /// A bar of `total` realizations titled `name`, or None where tqdm cannot be imported
    /// (not installed, or hidden as `sys.modules["tqdm"] = None`) or cannot make a bar (a
    /// notebook without ipywidgets): the caller then prints plain text.
    pub fn open(py: Python<'py>, total: u64, name: &str) -> Option<Self> {
        let bar = || -> PyResult<Bound<'py, PyAny>> {
            // The package first: `tqdm.auto` stays in sys.modules once imported, and hiding
            // the package is how one says "no tqdm".
            py.import("tqdm")?;
            let kwargs = PyDict::new(py);
            kwargs.set_item("total", total)?;
            kwargs.set_item("unit", "realization")?;
            kwargs.set_item("desc", name)?;
            py.import("tqdm.auto")?
                .getattr("tqdm")?
                .call((), Some(&kwargs))
        };
        bar().ok().map(Bar)
    }

    /// A callable `update(done, total)` that moves the bar to `done` realizations, as
    /// `run` calls a progress callable.
    pub fn updater(&self) -> PyResult<Bound<'py, PyAny>> {
        Bound::new(
            self.0.py(),
            BarUpdate {
                bar: self.0.clone().unbind(),
            },
        )
        .map(Bound::into_any)
    }
}

impl Drop for Bar<'_> {
    fn drop(&mut self) {
        // Closing is best effort: an exception already leaving `run` is the one to see.
        let _ = self.0.call_method0("close");
    }
}

/// `update(done, total)`: moves a tqdm bar forward to `done`.
#[pyclass(frozen, module = "eventmimo")]
struct BarUpdate {
    bar: Py<PyAny>,
}

#[pymethods]
impl BarUpdate {
    /// Advances the bar by the realizations finished since it last moved.
    fn __call__(&self, py: Python<'_>, done: u64, _total: u64) -> PyResult<()> {
        let bar = self.bar.bind(py);
        let shown: u64 = bar.getattr("n")?.extract().unwrap_or(0);
        if done > shown {
            bar.call_method1("update", (done - shown,))?;
        }
        Ok(())
    }
}
