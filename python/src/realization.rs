//! `Realization`: one realization of one scheme — what ran (scheme, stream key, interval or
//! threshold), its metrics (SPEC 9) and, when traced, its per-slot NumPy arrays. `simulate()`
//! (simulate.rs) makes it; conventions.rs pickles it and frames.rs makes its DataFrame.

use eventmimo::simulation::{RunMetrics, SlotRecord};
use numpy::ndarray::Array2;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// One realization: what ran, its metrics, and (with `trace=True`) its per-slot arrays.
#[pyclass(frozen, module = "eventmimo")]
pub struct Realization {
    pub(crate) scheme: String,
    pub(crate) seed: u64,
    pub(crate) point_key: u64,
    pub(crate) realization: u64,
    pub(crate) metrics: RunMetrics,
    pub(crate) interval: Option<f64>,
    pub(crate) threshold: Option<f64>,
    pub(crate) trace: Option<Py<PyDict>>,
}

#[pymethods]
impl Realization {
    /// The scheme's name.
    #[getter]
    fn scheme(&self) -> String {
        self.scheme.clone()
    }

    /// The stream key `(seed, point_key, realization)` (SPEC 9).
    #[getter]
    fn key(&self) -> (u64, u64, u64) {
        (self.seed, self.point_key, self.realization)
    }

    /// The periodic interval the scheme ran with (matched to its reference in this
    /// realization, unless given), or None.
    #[getter]
    fn interval(&self) -> Option<f64> {
        self.interval
    }

    /// The threshold the scheme ran with, when calibrated or given, or None.
    #[getter]
    fn threshold(&self) -> Option<f64> {
        self.threshold
    }

    /// The metrics (SPEC 9): `slots`, `transmissions`, `lost`, `mean_deviation` (mean eᵀPe),
    /// `mean_input_power` (mean ‖u_F‖²), `energy` (Σ‖F x_L‖²) and `interval_slots` (ΔT/Ts,
    /// None without a transmission).
    #[getter]
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m = &self.metrics;
        let d = PyDict::new(py);
        d.set_item("slots", m.slots)?;
        d.set_item("transmissions", m.transmissions)?;
        d.set_item("lost", m.lost)?;
        d.set_item("mean_deviation", m.mean_deviation)?;
        d.set_item("mean_input_power", m.mean_input_power)?;
        d.set_item("energy", m.energy)?;
        d.set_item("interval_slots", m.interval_slots())?;
        Ok(d)
    }

    /// The per-slot trace, or None when run with `trace=False`: `slot` (int64), `time` (s),
    /// `leader`, `follower` and `estimate` (slots × 8, the paper's state order; the estimate
    /// is x̂_{k|k}), `expected_lyapunov` (E[L_k] the trigger saw), `expected_drift` (exact
    /// E[ΔL_k]), `transmitted` and `lost` (bool), `transmit_power` (‖F x_L‖², 0 without a
    /// transmission), `input_power` (‖u_F‖²) and `lyapunov` (eᵀPe). In a formation of
    /// several followers (SPEC 12), `follower`, `estimate` and `expected_drift` are the first
    /// follower's, `expected_lyapunov` the neediest's, `lyapunov` and `input_power` the means
    /// over the followers, and `followers` (followers × slots × 8) holds every follower's
    /// state.
    #[getter]
    fn trace<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyDict>> {
        self.trace.as_ref().map(|t| t.bind(py).clone())
    }

    /// What ran and what it measured, in one line: the scheme, the stream key, the metrics,
    /// the matched interval or calibrated threshold it ran with, and the trace's length.
    fn __repr__(&self) -> String {
        let m = &self.metrics;
        let mut out = format!(
            "Realization(scheme={:?}, key=({}, {}, {}), slots={}, transmissions={}, lost={}, \
             mean_deviation={}, mean_input_power={}, energy={}",
            self.scheme,
            self.seed,
            self.point_key,
            self.realization,
            m.slots,
            m.transmissions,
            m.lost,
            m.mean_deviation,
            m.mean_input_power,
            m.energy
        );
        if let Some(interval) = self.interval {
            out += &format!(", interval={interval}");
        }
        if let Some(threshold) = self.threshold {
            out += &format!(", threshold={threshold}");
        }
        // A trace holds every slot.
        match self.trace {
            Some(_) => out += &format!(", trace={} slots)", m.slots),
            None => out += ", trace=None)",
        }
        out
    }
}

/// The per-slot trace as `Realization.trace` holds it (its getter's docs list the arrays).
pub(crate) fn trace_dict<'py>(
    py: Python<'py>,
    records: &[SlotRecord],
    followers: &[Vec<eventmimo::plant::StateVector>],
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let num = |f: fn(&SlotRecord) -> f64| PyArray1::from_vec(py, records.iter().map(f).collect());
    let flag = |f: fn(&SlotRecord) -> bool| PyArray1::from_vec(py, records.iter().map(f).collect());
    let states = |f: fn(&SlotRecord) -> &eventmimo::plant::StateVector| {
        PyArray2::from_owned_array(
            py,
            Array2::from_shape_fn((records.len(), 8), |(k, i)| f(&records[k])[i]),
        )
    };
    d.set_item(
        "slot",
        PyArray1::from_vec(py, records.iter().map(|r| r.slot as i64).collect()),
    )?;
    d.set_item("time", num(|r| r.time))?;
    d.set_item("leader", states(|r| &r.leader))?;
    d.set_item("follower", states(|r| &r.follower))?;
    d.set_item("estimate", states(|r| &r.estimate))?;
    d.set_item("expected_lyapunov", num(|r| r.expected_lyapunov))?;
    d.set_item("expected_drift", num(|r| r.expected_drift))?;
    d.set_item("transmitted", flag(|r| r.transmitted))?;
    d.set_item("lost", flag(|r| r.lost))?;
    d.set_item("transmit_power", num(|r| r.transmit_power))?;
    d.set_item("input_power", num(|r| r.input_power))?;
    d.set_item("lyapunov", num(|r| r.lyapunov))?;
    if !followers.is_empty() {
        let slots = followers[0].len();
        let states =
            numpy::ndarray::Array3::from_shape_fn((followers.len(), slots, 8), |(f, k, i)| {
                followers[f][k][i]
            });
        d.set_item("followers", numpy::PyArray3::from_owned_array(py, states))?;
    }
    Ok(d)
}
