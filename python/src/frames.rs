//! The tables as pandas DataFrames and an xarray Dataset, for a user who works in them
//! (SPEC 14). Each is built from the very NumPy columns `sweep()`, `trajectory()` and
//! `Realization.trace` return, so its numbers are theirs (and the CSV's) bit for bit; pandas
//! and xarray are optional, and a method that needs one raises ImportError naming it.
//!
//! ```text
//! Results.to_pandas(name)        index (scheme, point[, follower]): a sweep's rows
//! Results.to_xarray(name)        dims (scheme, point[, follower]); snr_db, l_max and the
//!                                varied fields are coordinates along point
//! Results.trajectory_to_pandas() index (scheme, slot): the traced realization
//! Realization.to_pandas()        index slot; a state xᵢ as columns leader_sx … leader_phi_rate
//! ```

use crate::errors::value_error;
use crate::realization::Realization;
use crate::results::Results;
use eventmimo::output::csv::{FOLLOWER_COLUMN, sweep_row_points};
use eventmimo::plant::{STATE_DIM, index};
use numpy::{PyArray1, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};

/// `module`, or an ImportError saying that `method` needs it and how to install it.
fn optional<'py>(py: Python<'py>, module: &str, method: &str) -> PyResult<Bound<'py, PyModule>> {
    py.import(module).map_err(|_| {
        pyo3::exceptions::PyImportError::new_err(format!(
            "{method} needs {module}, an optional dependency of eventmimo: pip install {module}"
        ))
    })
}

/// The `index` argument of the `to_pandas` methods: the table's own levels (the default),
/// none (`None`: a RangeIndex), or the columns named (one name, or a sequence of them).
pub enum Index {
    /// The method's default levels.
    Default,
    /// A plain RangeIndex.
    Range,
    /// These columns, outermost first.
    Columns(Vec<String>),
}

impl<'a, 'py> FromPyObject<'a, 'py> for Index {
    type Error = PyErr;

    fn extract(value: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        if value.is_none() {
            return Ok(Index::Range);
        }
        if let Ok(name) = value.cast::<PyString>() {
            return Ok(Index::Columns(vec![name.to_string()]));
        }
        let names: Option<Vec<String>> = value.try_iter().ok().and_then(|items| {
            items
                .map(|item| item.ok().and_then(|i| i.extract::<String>().ok()))
                .collect()
        });
        names.map(Index::Columns).ok_or_else(|| {
            value_error(format!(
                "index: must be a column name, a sequence of column names or None, got {}",
                value
                    .get_type()
                    .name()
                    .map_or("?".into(), |n| n.to_string())
            ))
        })
    }
}

impl Index {
    /// The levels of a table with `columns`, `default` standing for [`Index::Default`]; a
    /// ValueError naming `index` for a column that is not there or named twice.
    fn levels(self, default: Vec<String>, columns: &Bound<'_, PyDict>) -> PyResult<Vec<String>> {
        let levels = match self {
            Index::Default => default,
            Index::Range => Vec::new(),
            Index::Columns(c) => c,
        };
        let known = || -> PyResult<String> {
            let keys: Vec<String> = columns.keys().extract()?;
            Ok(keys.join(", "))
        };
        for (i, level) in levels.iter().enumerate() {
            if !columns.contains(level)? {
                return Err(value_error(format!(
                    "index: no column is named \"{level}\" (columns: {})",
                    known()?
                )));
            }
            if levels[..i].contains(level) {
                return Err(value_error(format!("index: \"{level}\" is named twice")));
            }
        }
        Ok(levels)
    }
}

/// `pandas.DataFrame(columns)` indexed by `levels` (outermost first; none: a RangeIndex).
fn frame<'py>(
    pandas: &Bound<'py, PyModule>,
    columns: &Bound<'py, PyDict>,
    levels: &[String],
) -> PyResult<Bound<'py, PyAny>> {
    let frame = pandas.call_method1("DataFrame", (columns,))?;
    if levels.is_empty() {
        return Ok(frame);
    }
    frame.call_method1("set_index", (PyList::new(pandas.py(), levels)?,))
}

/// The names of the state vector's entries, in the paper's order ([`index`]).
fn state_names() -> [&'static str; STATE_DIM] {
    let mut names = [""; STATE_DIM];
    names[index::S_X] = "sx";
    names[index::V_X] = "vx";
    names[index::THETA] = "theta";
    names[index::THETA_RATE] = "theta_rate";
    names[index::S_Y] = "sy";
    names[index::V_Y] = "vy";
    names[index::PHI] = "phi";
    names[index::PHI_RATE] = "phi_rate";
    names
}

impl Results {
    /// The columns of `sweep(name)` with `point`, the index of each row's sweep point, after
    /// `scheme`; and the table's default levels.
    fn sweep_frame_columns<'py>(
        &self,
        py: Python<'py>,
        name: &str,
    ) -> PyResult<(Bound<'py, PyDict>, Vec<String>)> {
        let table = self.sweep(py, name)?;
        let sweep = &self.results.sweeps[self.sweep_index(name)?];
        let points: Vec<i64> = sweep_row_points(sweep)
            .into_iter()
            .map(|p| p as i64)
            .collect();
        let columns = PyDict::new(py);
        for (key, values) in table.iter() {
            columns.set_item(&key, values)?;
            if key.extract::<String>()? == "scheme" {
                columns.set_item("point", PyArray1::from_vec(py, points.clone()))?;
            }
        }
        let mut default = vec!["scheme".to_string(), "point".to_string()];
        if columns.contains(FOLLOWER_COLUMN)? {
            default.push(FOLLOWER_COLUMN.to_string());
        }
        Ok((columns, default))
    }
}

#[pymethods]
impl Results {
    /// One sweep's table as a pandas DataFrame: the columns of `sweep(name)`, bit for bit,
    /// and `point`, the index of the row's sweep point (from 0). By default it is indexed by
    /// (`scheme`, `point`), and by (`scheme`, `point`, `follower`) for a formation's table,
    /// whose rows are per follower too: one row per index entry. `index` names other
    /// columns (outermost first), or None for a plain RangeIndex; a column that does not
    /// exist is a ValueError naming `index`. Rows keep the CSV's order. Needs pandas, which
    /// eventmimo does not require: raises ImportError without it.
    #[pyo3(signature = (name, index=Index::Default), text_signature = "(self, name, index=('scheme', 'point'))")]
    fn to_pandas<'py>(
        &self,
        py: Python<'py>,
        name: &str,
        index: Index,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (columns, default) = self.sweep_frame_columns(py, name)?;
        let levels = index.levels(default, &columns)?;
        let pandas = optional(py, "pandas", "Results.to_pandas")?;
        frame(&pandas, &columns, &levels)
    }

    /// One sweep's table as an xarray Dataset with dims (`scheme`, `point`), and `follower`
    /// for a formation's: one variable per column of `sweep(name)`, each scheme, point and
    /// follower in the table's order, and `snr_db`, `l_max` and any varied field as
    /// coordinates along `point`, so that `ds.deviation_mean.sel(scheme="proposed")` is a
    /// curve over the sweep. A formation whose points fly different numbers of followers
    /// leaves NaN where a point has no such follower. Needs xarray (and pandas): raises
    /// ImportError naming xarray without it.
    fn to_xarray<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
        let xarray = optional(py, "xarray", "Results.to_xarray")?;
        let (columns, levels) = self.sweep_frame_columns(py, name)?;
        let pandas = optional(py, "pandas", "Results.to_xarray")?;
        let frame = frame(&pandas, &columns, &levels)?;
        let dataset = xarray
            .getattr("Dataset")?
            .call_method1("from_dataframe", (&frame,))?;
        // from_dataframe sorts each level; the table's order is the experiment's.
        let order = PyDict::new(py);
        let frame_index = frame.getattr("index")?;
        for level in &levels {
            let values = frame_index.call_method1("get_level_values", (level,))?;
            order.set_item(level, values.call_method0("unique")?)?;
        }
        let mut dataset = dataset.call_method1("reindex", (order,))?;
        let sweep = &self.results.sweeps[self.sweep_index(name)?];
        let along_point: Vec<(String, Vec<f64>)> = [
            (
                "snr_db".to_string(),
                sweep.points.iter().map(|p| p.point.snr_db).collect(),
            ),
            (
                "l_max".to_string(),
                sweep.points.iter().map(|p| p.point.l_max).collect(),
            ),
        ]
        .into_iter()
        .chain(sweep.fields.iter().enumerate().map(|(i, field)| {
            (
                field.clone(),
                sweep.points.iter().map(|p| p.point.values[i]).collect(),
            )
        }))
        .collect();
        for (column, values) in along_point {
            let coordinate = PyDict::new(py);
            coordinate.set_item(&column, ("point", PyArray1::from_vec(py, values)))?;
            dataset = dataset
                .call_method1("drop_vars", (&column,))?
                .call_method1("assign_coords", (coordinate,))?;
        }
        Ok(dataset)
    }

    /// The traced realization of Fig. 2 as a pandas DataFrame: the columns of
    /// `trajectory()`, bit for bit, indexed by (`scheme`, `slot`) by default; `index` names
    /// other columns, or None for a RangeIndex. None when the experiment traces no
    /// realization. Needs pandas: raises ImportError without it.
    #[pyo3(signature = (index=Index::Default), text_signature = "(self, index=('scheme', 'slot'))")]
    fn trajectory_to_pandas<'py>(
        &self,
        py: Python<'py>,
        index: Index,
    ) -> PyResult<Option<Bound<'py, PyAny>>> {
        let Some(columns) = self.trajectory(py)? else {
            return Ok(None);
        };
        let levels = index.levels(vec!["scheme".into(), "slot".into()], &columns)?;
        let pandas = optional(py, "pandas", "Results.trajectory_to_pandas")?;
        frame(&pandas, &columns, &levels).map(Some)
    }
}

#[pymethods]
impl Realization {
    /// The per-slot trace as a pandas DataFrame indexed by `slot` (by default; `index`
    /// names other columns, or None for a RangeIndex): one column per array of `trace`, bit
    /// for bit, a state (slots × 8) as eight columns in the paper's order, e.g. `leader_sx`,
    /// `leader_vx`, `leader_theta`, `leader_theta_rate`, `leader_sy`, …, `leader_phi_rate`,
    /// and a formation's `followers` (followers × slots × 8) as `follower_1_sx` … . Raises
    /// ValueError naming `trace` for a realization run with `trace=False`, and ImportError
    /// without pandas.
    #[pyo3(signature = (index=Index::Default), text_signature = "(self, index='slot')")]
    fn to_pandas<'py>(&self, py: Python<'py>, index: Index) -> PyResult<Bound<'py, PyAny>> {
        let Some(trace) = &self.trace else {
            return Err(value_error(
                "trace: the realization was run with trace=False; run simulate(..., trace=True)",
            ));
        };
        let trace = trace.bind(py);
        let names = state_names();
        let columns = PyDict::new(py);
        for (key, values) in trace.iter() {
            let key: String = key.extract()?;
            let ndim: usize = values.getattr("ndim")?.extract()?;
            match ndim {
                2 => {
                    let states: PyReadonlyArray2<'_, f64> = values.extract()?;
                    let states = states.as_array();
                    for (i, state) in names.iter().enumerate() {
                        let column = states.column(i).to_vec();
                        columns
                            .set_item(format!("{key}_{state}"), PyArray1::from_vec(py, column))?;
                    }
                }
                3 => {
                    // `followers`: each follower's states, numbered from 1 as in the sweeps.
                    let all: PyReadonlyArray3<'_, f64> = values.extract()?;
                    let all = all.as_array();
                    for f in 0..all.shape()[0] {
                        for (i, state) in names.iter().enumerate() {
                            let column: Vec<f64> =
                                (0..all.shape()[1]).map(|k| all[(f, k, i)]).collect();
                            let name = format!("follower_{}_{state}", f + 1);
                            columns.set_item(name, PyArray1::from_vec(py, column))?;
                        }
                    }
                }
                _ => columns.set_item(key, values)?,
            }
        }
        let levels = index.levels(vec!["slot".into()], &columns)?;
        let pandas = optional(py, "pandas", "Realization.to_pandas")?;
        frame(&pandas, &columns, &levels)
    }
}
