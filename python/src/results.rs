//! `Results`: a finished run, as NumPy columns of the very tables the CSV files hold (one
//! source, `eventmimo::output::csv::sweep_columns`, so the numbers are the CSV's bit for
//! bit), the paper's claims, and the outputs `eventmimo run` writes. Its DataFrames are in
//! frames.rs, its pickling in conventions.rs.

use crate::errors::value_error;
use eventmimo::cluster::identity;
use eventmimo::experiments::{self as core, ExperimentResults, PointStore, claims};
use eventmimo::output::csv::{ColumnValues, sweep_columns};
use eventmimo::output::record::{OpenMode, RecordError, RunRecord};
use eventmimo::output::{self, RunSummary, report};
use eventmimo::plant::index;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::PathBuf;
use std::sync::Arc;

/// What a run measured of itself.
pub struct Summary {
    pub threads: usize,
    pub total_slots: u64,
    pub wall_time_s: f64,
}

/// The results of `Experiment.run()`: every sweep's table, the traced realization, the
/// paper's claims, and `write(dir)` for the files `eventmimo run` writes.
#[pyclass(frozen, module = "eventmimo")]
pub struct Results {
    pub(crate) experiment: Arc<core::Experiment>,
    pub(crate) results: ExperimentResults,
    pub(crate) summary: Summary,
}

impl Results {
    pub fn new(
        experiment: Arc<core::Experiment>,
        results: ExperimentResults,
        summary: Summary,
    ) -> Self {
        Self {
            experiment,
            results,
            summary,
        }
    }

    fn run_summary(&self) -> RunSummary {
        let s = &self.summary;
        RunSummary {
            version: env!("CARGO_PKG_VERSION").into(),
            experiment: self.experiment.name.clone(),
            seed: self.experiment.seed,
            runs: self.experiment.runs,
            threads: s.threads,
            total_slots: s.total_slots,
            simulated_slots: s.total_slots,
            wall_time_s: s.wall_time_s,
            slots_per_second: s.total_slots as f64 / s.wall_time_s,
            ns_per_slot: s.wall_time_s * 1e9 / s.total_slots.max(1) as f64,
        }
    }

    /// The index of the sweep named `name`, or a ValueError naming `sweep` and the known names.
    pub(crate) fn sweep_index(&self, name: &str) -> PyResult<usize> {
        self.results
            .sweeps
            .iter()
            .position(|s| s.name == name)
            .ok_or_else(|| {
                let known: Vec<&str> = self
                    .results
                    .sweeps
                    .iter()
                    .map(|s| s.name.as_str())
                    .collect();
                value_error(format!(
                    "sweep: no sweep is named \"{name}\" (known: {})",
                    known.join(", ")
                ))
            })
    }
}

#[pymethods]
impl Results {
    /// The sweeps' names, in order.
    #[getter]
    fn sweeps(&self) -> Vec<String> {
        self.results.sweeps.iter().map(|s| s.name.clone()).collect()
    }

    /// One sweep's table as a dict of NumPy arrays, one per column of its CSV file and in
    /// its order, one row per (point, scheme): `scheme` (str), `snr_db`, `l_max`, `runs`,
    /// `slots`, the mean, 95% half-width and median of `deviation` (eᵀPe) and `input_power`
    /// (‖u_F‖²), `interval_slots` (ΔT/Ts), `transmissions`, `energy`, `lost_mean` (the
    /// lost transmissions per realization, which `transmissions` include) where the link can
    /// lose packets, then a column per varied field, `calibrated_l_max` where thresholds
    /// were calibrated, and `follower` (str: `mean`, `worst`, `1`…`N`, a formation's rows
    /// per point and scheme, SPEC 12) where a formation of several followers flies. The
    /// numbers are the CSV's bit for bit; a field the CSV leaves empty is NaN. Counts are
    /// int64.
    pub(crate) fn sweep<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyDict>> {
        let sweep = &self.results.sweeps[self.sweep_index(name)?];
        let numpy = py.import("numpy")?;
        let dict = PyDict::new(py);
        for column in sweep_columns(sweep) {
            let array: Bound<'py, PyAny> = match column.values {
                ColumnValues::Text(v) => numpy.call_method1("array", (PyList::new(py, v)?,))?,
                ColumnValues::Integer(v) => v
                    .into_iter()
                    .map(|x| x as i64)
                    .collect::<Vec<i64>>()
                    .into_pyarray(py)
                    .into_any(),
                ColumnValues::Number(v) => v
                    .into_iter()
                    .map(|x| x.unwrap_or(f64::NAN))
                    .collect::<Vec<f64>>()
                    .into_pyarray(py)
                    .into_any(),
            };
            dict.set_item(column.name, array)?;
        }
        Ok(dict)
    }

    /// Every realization's metrics in sweep `name`, as NumPy columns: `scheme` (str),
    /// `point` and `realization` (int64), then `slots`, `transmissions`, `lost` and
    /// `iterations` (int64) and `mean_deviation`, `mean_input_power` and `energy` (float64):
    /// one row per scheme, point and realization, in that order, the very values the run
    /// record keeps (`.eventmimo/points/`), from which the table's statistics are reduced.
    /// A formation's per-follower means are in its rows' `mean_deviation` as their mean
    /// over the followers (SPEC 12).
    fn realizations<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyDict>> {
        let sweep = &self.results.sweeps[self.sweep_index(name)?];
        let mut scheme = Vec::new();
        let (mut point, mut realization) = (Vec::<i64>::new(), Vec::<i64>::new());
        let (mut slots, mut sent, mut lost, mut iterations) = (
            Vec::<i64>::new(),
            Vec::<i64>::new(),
            Vec::<i64>::new(),
            Vec::<i64>::new(),
        );
        let (mut deviation, mut input, mut energy) =
            (Vec::<f64>::new(), Vec::<f64>::new(), Vec::<f64>::new());
        for (p, at) in sweep.points.iter().enumerate() {
            for s in &at.schemes {
                for (r, m) in s.realizations.iter().enumerate() {
                    scheme.push(s.scheme.clone());
                    point.push(p as i64);
                    realization.push(r as i64);
                    slots.push(m.slots as i64);
                    sent.push(m.transmissions as i64);
                    lost.push(m.lost as i64);
                    iterations.push(m.iterations as i64);
                    deviation.push(m.mean_deviation);
                    input.push(m.mean_input_power);
                    energy.push(m.energy);
                }
            }
        }
        let dict = PyDict::new(py);
        let numpy = py.import("numpy")?;
        dict.set_item(
            "scheme",
            numpy.call_method1("array", (PyList::new(py, scheme)?,))?,
        )?;
        for (key, column) in [
            ("point", point),
            ("realization", realization),
            ("slots", slots),
            ("transmissions", sent),
            ("lost", lost),
            ("iterations", iterations),
        ] {
            dict.set_item(key, column.into_pyarray(py))?;
        }
        for (key, column) in [
            ("mean_deviation", deviation),
            ("mean_input_power", input),
            ("energy", energy),
        ] {
            dict.set_item(key, column.into_pyarray(py))?;
        }
        Ok(dict)
    }

    /// The traced realization of Fig. 2 as the columns of `trajectory.csv` — `scheme`,
    /// `slot`, `time_s`, `leader_sy`, `follower_sy`, `transmitted` — or None when the
    /// experiment traces none.
    pub(crate) fn trajectory<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(traces) = &self.results.trajectory else {
            return Ok(None);
        };
        let records = || {
            traces
                .iter()
                .flat_map(|t| t.records.iter().map(move |r| (t, r)))
        };
        let dict = PyDict::new(py);
        let names: Vec<&str> = records().map(|(t, _)| t.scheme.as_str()).collect();
        dict.set_item(
            "scheme",
            py.import("numpy")?
                .call_method1("array", (PyList::new(py, names)?,))?,
        )?;
        let int = |f: &dyn Fn(&eventmimo::simulation::SlotRecord) -> i64| {
            PyArray1::from_vec(py, records().map(|(_, r)| f(r)).collect())
        };
        let num = |f: &dyn Fn(&eventmimo::simulation::SlotRecord) -> f64| {
            PyArray1::from_vec(py, records().map(|(_, r)| f(r)).collect())
        };
        dict.set_item("slot", int(&|r| r.slot as i64))?;
        dict.set_item("time_s", num(&|r| r.time))?;
        dict.set_item("leader_sy", num(&|r| r.leader[index::S_Y]))?;
        dict.set_item("follower_sy", num(&|r| r.follower[index::S_Y]))?;
        dict.set_item("transmitted", int(&|r| i64::from(r.transmitted)))?;
        Ok(Some(dict))
    }

    /// The paper's five claims (Sec. IV), each with its verdict and its margin at every point
    /// where it speaks, as `report.md` gives them: a list of dicts with `number`,
    /// `statement`, `test`, `verdict` ("holds", "holds where resolved", "does not hold") and
    /// `checks` (dicts with `at`, `margin`, `ci95`, `outcome`, `detail`). None when the
    /// experiment lacks the paper's proposed and baseline schemes in its two sweeps.
    fn claims<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyList>>> {
        let Some(claims) = claims::evaluate(&self.results.sweeps) else {
            return Ok(None);
        };
        let list = PyList::empty(py);
        for c in claims {
            let checks = PyList::empty(py);
            for check in &c.checks {
                let d = PyDict::new(py);
                d.set_item("at", &check.at)?;
                d.set_item("margin", check.margin)?;
                d.set_item("ci95", check.ci95)?;
                d.set_item(
                    "outcome",
                    match check.outcome {
                        claims::Outcome::Supported => "supported",
                        claims::Outcome::Unresolved => "unresolved",
                        claims::Outcome::Contradicted => "contradicted",
                    },
                )?;
                d.set_item("detail", &check.detail)?;
                checks.append(d)?;
            }
            let d = PyDict::new(py);
            d.set_item("number", c.number)?;
            d.set_item("statement", c.statement)?;
            d.set_item("test", c.test)?;
            d.set_item("verdict", c.verdict.describe())?;
            d.set_item("checks", checks)?;
            list.append(d)?;
        }
        Ok(Some(list))
    }

    /// `report.md` as text: every sweep, the claims, calibrations and comparisons.
    fn report(&self) -> String {
        report::report(&self.experiment, &self.results.sweeps)
    }

    /// What the run measured of itself: the content of `summary.json` (version, experiment,
    /// seed, runs, threads, total_slots, simulated_slots, wall_time_s, slots_per_second,
    /// ns_per_slot).
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.run_summary();
        let d = PyDict::new(py);
        d.set_item("version", s.version)?;
        d.set_item("experiment", s.experiment)?;
        d.set_item("seed", s.seed)?;
        d.set_item("runs", s.runs)?;
        d.set_item("threads", s.threads)?;
        d.set_item("total_slots", s.total_slots)?;
        d.set_item("simulated_slots", s.simulated_slots)?;
        d.set_item("wall_time_s", s.wall_time_s)?;
        d.set_item("slots_per_second", s.slots_per_second)?;
        d.set_item("ns_per_slot", s.ns_per_slot)?;
        Ok(d)
    }

    /// Writes into `dir` exactly what `eventmimo run` writes: one CSV per sweep,
    /// `trajectory.csv`, every figure as SVG, PNG and pgfplots `.tex`, `report.md`,
    /// `summary.json`, and the run record (so `eventmimo run --resume` continues from it).
    /// Every file is written atomically. A folder holding another experiment's results is
    /// refused with ValueError unless `force=True` (which first removes the files that
    /// experiment wrote), as are a path that is a file and a folder another eventmimo
    /// process writes into; each message names `dir`. Returns the paths of the files written.
    #[pyo3(signature = (dir, force=false))]
    fn write(&self, py: Python<'_>, dir: PathBuf, force: bool) -> PyResult<Vec<PathBuf>> {
        let identity = identity(self.experiment.file(), &self.experiment.part_ids())
            .map_err(|e| value_error(e.to_string()))?;
        let mode = if force {
            OpenMode::Force
        } else {
            OpenMode::Fresh
        };
        py.detach(|| {
            let (record, _) =
                RunRecord::open(&dir, &identity, &self.experiment, mode).map_err(|e| match e {
                    RecordError::OtherExperiment { .. } => value_error(format!(
                        "dir: {e}; choose another dir, or pass force=True to replace them"
                    )),
                    RecordError::NotAFolder { .. } | RecordError::Busy(_) => {
                        value_error(format!("dir: {e}"))
                    }
                    RecordError::Io(e) => pyo3::exceptions::PyOSError::new_err(e.to_string()),
                })?;
            for (s, sweep) in self.results.sweeps.iter().enumerate() {
                for (p, point) in sweep.points.iter().enumerate() {
                    record
                        .store(s, p, point)
                        .map_err(pyo3::exceptions::PyOSError::new_err)?;
                }
            }
            let written =
                output::write_all(&dir, &self.experiment, &self.results, &self.run_summary())
                    .map_err(|e| pyo3::exceptions::PyOSError::new_err(e.to_string()))?;
            record
                .record_outputs(&written)
                .map_err(|e| pyo3::exceptions::PyOSError::new_err(e.to_string()))?;
            Ok(written)
        })
    }

    /// The run in one line: the experiment's name, its runs and seed, each sweep with its
    /// points, whether a realization was traced, and the wall time.
    fn __repr__(&self) -> String {
        let sweeps: Vec<String> = self
            .results
            .sweeps
            .iter()
            .map(|s| format!("{:?}: {} points", s.name, s.points.len()))
            .collect();
        format!(
            "Results(experiment={:?}, runs={}, seed={}, sweeps={{{}}}, trajectory={}, \
             total_slots={}, wall_time_s={:.3})",
            self.experiment.name,
            self.experiment.runs,
            self.experiment.seed,
            sweeps.join(", "),
            if self.results.trajectory.is_some() {
                "True"
            } else {
                "False"
            },
            self.summary.total_slots,
            self.summary.wall_time_s
        )
    }
}
