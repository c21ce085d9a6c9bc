//! `Experiment`: an experiment file resolved and validated by the core, from the paper, TOML
//! text or a file, with any field set from Python; and its run, which releases the GIL while
//! Rust computes and stops cleanly on Ctrl-C (SPEC 14).

use crate::errors::{Origin, Whole, read_error, run_error, value_error, warn};
use crate::progress::Bar;
use crate::results::{Results, Summary};
use crate::values::{field_value, whole_numbers};
use eventmimo::experiments::{self as core, NoStore, Progress, RunFailure};
use eventmimo::simulation::{Cancel, SimError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// How often a waiting run looks for Ctrl-C and reports progress.
const POLL: Duration = Duration::from_millis(20);
/// How often `progress=True` prints.
const PRINT_EVERY: Duration = Duration::from_millis(500);

/// An experiment: model, link, link models, scenario, schemes, sweeps and figures, resolved
/// and validated exactly as `eventmimo run` resolves a file (guide/src/experiment-file.md).
/// Immutable: `with_values` returns a new one.
#[pyclass(frozen, module = "eventmimo")]
#[derive(Clone)]
pub struct Experiment {
    pub inner: Arc<core::Experiment>,
    /// Where it came from: the replay command of a failure names it.
    pub origin: Origin,
}

impl Experiment {
    fn new(inner: core::Experiment, origin: Origin) -> Self {
        Self {
            inner: Arc::new(inner),
            origin,
        }
    }

    /// The experiment as a TOML file (for a failure's `experiment_toml`).
    pub fn toml(&self) -> String {
        toml::to_string(self.inner.file()).unwrap_or_default()
    }
}

fn message(e: impl std::fmt::Display) -> PyErr {
    value_error(e.to_string())
}

/// The paper's experiment (`experiments/paper.toml`): Sec. IV, Figs. 2–4.
#[pyfunction]
pub fn paper() -> Experiment {
    Experiment::new(core::Experiment::paper(), Origin::Paper)
}

struct Control {
    cancel: Arc<AtomicBool>,
    done: Arc<AtomicU64>,
}

impl Progress for Control {
    fn advance(&self, realizations: u64) {
        self.done.fetch_add(realizations, Ordering::Relaxed);
    }
    fn cancel(&self) -> Cancel {
        Cancel::new(self.cancel.clone())
    }
}

impl Experiment {
    /// The experiment with `runs` realizations per point, validated.
    fn with_runs(&self, runs: Option<Whole>) -> PyResult<Arc<core::Experiment>> {
        let Some(runs) = runs else {
            return Ok(self.inner.clone());
        };
        let runs = runs.get("runs", || {
            // The core's range, as it words it for a count it refuses.
            let refused = self.with_file_runs(0).err().map(|e| e.to_string());
            bound(refused.as_deref().and_then(|m| m.strip_prefix("runs: ")))
        })?;
        self.with_file_runs(runs).map_err(message)
    }

    fn with_file_runs(&self, runs: u64) -> Result<Arc<core::Experiment>, core::ExperimentError> {
        let mut file = self.inner.file().clone();
        file.runs = runs;
        self.inner.with_file(&file).map(Arc::new)
    }

    /// The same experiment, changed by `change`, from the same origin.
    fn changed(&self, inner: core::Experiment) -> Self {
        Self {
            inner: Arc::new(inner),
            origin: self.origin.clone(),
        }
    }

    /// The fields of `pairs` set, validated.
    fn set(
        &self,
        pairs: &[(String, Option<toml::Value>)],
    ) -> Result<core::Experiment, core::ExperimentError> {
        let borrowed: Vec<(&str, Option<toml::Value>)> =
            pairs.iter().map(|(p, v)| (p.as_str(), v.clone())).collect();
        self.inner.with_values(&borrowed)
    }
}

/// What a range message of the core (`must be between 1 and 1000000, got 0`) says a value
/// must be, without the value it was given.
fn bound(message: Option<&str>) -> String {
    let message = message.unwrap_or("must be in range");
    let range = message
        .rsplit_once(", got ")
        .map_or(message, |(range, _)| range);
    range.strip_prefix("must be ").unwrap_or(range).to_string()
}

#[pymethods]
impl Experiment {
    /// An experiment from the text of a TOML experiment file. Raises ValueError naming the
    /// field when the text is invalid.
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Self> {
        core::Experiment::from_toml(text)
            .map(|e| Self::new(e, Origin::Text))
            .map_err(message)
    }

    /// An experiment from a TOML experiment file. Raises OSError when it cannot be read
    /// (FileNotFoundError for a missing file, with the path in the message and `filename`)
    /// and ValueError, with the CLI's message, when it is larger than 4 MB, not text, or
    /// invalid: a TOML error names the file, a value out of range its field.
    #[staticmethod]
    fn from_file(path: PathBuf) -> PyResult<Self> {
        let text = core::ExperimentFile::read_text(&path).map_err(read_error)?;
        // As `eventmimo run` words it: a parse error names the file, a value its field.
        let mut file = core::ExperimentFile::parse(&text)
            .map_err(|e| value_error(format!("{}: {e}", path.display())))?;
        // A relative `channel.file` is the experiment file's neighbour.
        file.folder = path
            .parent()
            .map(|p| std::path::absolute(p).unwrap_or_else(|_| p.into()));
        file.resolve()
            .map(|e| Self::new(e, Origin::File(path.clone())))
            .map_err(message)
    }

    /// The experiment with fields set by their dotted paths, e.g.
    /// `{"link.leader_antennas": 4, "scenario.horizon": 30.0}`: a top-level field (`seed`,
    /// `runs`), any field of a section (`model`, `link`, `channel`, `scenario`,
    /// `formation`, `trajectory`), or one of a scheme, sweep, figure or comparison selected by index or
    /// name (`"sweep.snr_sweep.snr_db": [0.0, 10.0]`, `"scheme.1.precoder"`); `None` resets a
    /// field to its default. A count may be given as a float that is a whole number (`4.0`,
    /// as NumPy holds it); the seed takes 0 … 2⁶⁴ − 1. Validated exactly as in a file: raises
    /// ValueError naming the field and what it takes for an unknown field, a value of the
    /// wrong type or one out of range.
    fn with_values(&self, values: &Bound<'_, PyDict>) -> PyResult<Self> {
        let mut pairs = Vec::with_capacity(values.len());
        for (key, value) in values.iter() {
            let path: String = key
                .extract()
                .map_err(|_| value_error("with_values: every key must be a field path (str)"))?;
            let value = field_value(&path, &value)?;
            pairs.push((path, value));
        }
        let refused = match self.set(&pairs) {
            Ok(e) => return Ok(Self::new(e, Origin::Text)),
            Err(e) => e,
        };
        // A count given as a float that is a whole number is that count: a value refused as
        // given, and not so (or not for the same reason) as whole numbers, is taken as whole
        // numbers. A float field keeps the floats it was given, as the file would.
        let mut changed = false;
        for (path, value) in &mut pairs {
            let Some(given) = value.clone() else {
                continue;
            };
            let Some(whole) = whole_numbers(&given) else {
                continue;
            };
            let alone = |v: toml::Value| {
                self.set(&[(path.clone(), Some(v))])
                    .map(|_| ())
                    .map_err(|e| e.to_string())
            };
            let as_given = alone(given);
            if as_given.is_err() && alone(whole.clone()) != as_given {
                *value = Some(whole);
                changed = true;
            }
        }
        if !changed {
            return Err(message(refused));
        }
        self.set(&pairs)
            .map(|e| Self::new(e, Origin::Text))
            .map_err(message)
    }

    /// The experiment with a precoder of one's own, `f(H, Sigma, noise_variance, power) ->
    /// F` as in `simulate`, registered as `name`: a scheme's `precoder = name` (in the file
    /// or `with_scheme`) runs it in every sweep, match and calibration. `version` is the one
    /// you declare; it and the SHA-256 of `f`'s source (where `inspect` reads it) join the
    /// experiment's identity, so that resuming or merging results of another version is
    /// refused. Raises ValueError for a built-in precoder's name or a bad name or version.
    #[pyo3(signature = (name, f, version="1"))]
    fn with_precoder(
        &self,
        py: Python<'_>,
        name: &str,
        f: &Bound<'_, PyAny>,
        version: &str,
    ) -> PyResult<Self> {
        crate::parts::with_precoder(py, &self.inner, name, f, version).map(|e| self.changed(e))
    }

    /// The experiment with a trigger of one's own, `f(expected_lyapunov, expected_drift,
    /// slot, l_max) -> bool`, registered as `name`: `l_max` is the point's threshold, or the
    /// calibrated one of `match_interval`. Identity as `with_precoder`.
    #[pyo3(signature = (name, f, version="1"))]
    fn with_trigger(
        &self,
        py: Python<'_>,
        name: &str,
        f: &Bound<'_, PyAny>,
        version: &str,
    ) -> PyResult<Self> {
        crate::parts::with_trigger(py, &self.inner, name, f, version).map(|e| self.changed(e))
    }

    /// The experiment with a channel model of one's own, `f(slot, rng) -> H` (complex
    /// N_F × N_L), registered as `name` for `[channel] model = name`: `rng` is a
    /// `numpy.random.Generator` seeded from the realization's own stream, so the channel is
    /// reproducible and independent of the thread count. The leader's CSI and erasures apply
    /// on top. Identity as `with_precoder`.
    #[pyo3(signature = (name, f, version="1"))]
    fn with_channel(
        &self,
        py: Python<'_>,
        name: &str,
        f: &Bound<'_, PyAny>,
        version: &str,
    ) -> PyResult<Self> {
        crate::parts::with_channel(py, &self.inner, name, f, version).map(|e| self.changed(e))
    }

    /// The experiment with one more scheme, as a `[[scheme]]` section would add it: `precoder`
    /// and `trigger` name built-in parts or registered ones; `match` names the scheme whose
    /// average interval this one takes (a periodic trigger) or is calibrated to (a threshold
    /// one); `interval` is a periodic scheme's fixed interval in slots; `drift` the event
    /// trigger's form; `plant` the plant it flies, `"linear"` or `"rigid_body"` (issue 27).
    /// Validated as the file is: ValueError naming the field.
    #[pyo3(signature = (name, precoder, trigger, r#match=None, interval=None, drift=None, plant=None))]
    #[allow(clippy::too_many_arguments)]
    fn with_scheme(
        &self,
        name: &str,
        precoder: &str,
        trigger: &str,
        r#match: Option<String>,
        interval: Option<f64>,
        drift: Option<String>,
        plant: Option<String>,
    ) -> PyResult<Self> {
        let mut file = self.inner.file().clone();
        let mut section = toml::Table::new();
        section.insert("name".into(), name.into());
        section.insert("precoder".into(), precoder.into());
        section.insert("trigger".into(), trigger.into());
        match (r#match, interval) {
            (Some(_), Some(_)) => {
                return Err(value_error(
                    "match: give match (another scheme) or interval (slots), not both",
                ));
            }
            (Some(m), None) if trigger == "periodic" => {
                section.insert("interval".into(), m.into());
            }
            (Some(m), None) => {
                section.insert("match_interval".into(), m.into());
            }
            (None, Some(slots)) => {
                section.insert("interval".into(), slots.into());
            }
            (None, None) => {}
        }
        if let Some(d) = drift {
            section.insert("drift".into(), d.into());
        }
        if let Some(p) = plant {
            section.insert("plant".into(), p.into());
        }
        let scheme: core::SchemeSection = toml::Value::Table(section)
            .try_into()
            .map_err(|e| value_error(format!("scheme[{}]: {e}", file.schemes.len())))?;
        file.schemes.push(scheme);
        self.inner
            .with_file(&file)
            .map(|e| self.changed(e))
            .map_err(message)
    }

    /// The experiment with one more paired comparison, as a `[[comparison]]` section adds
    /// it: `report()` and `report.md` answer whether scheme `better` has lower deviation and
    /// input power than scheme `than` at every point of `sweep`, with paired 95% margins.
    /// Validated as the file is: ValueError naming the field.
    #[pyo3(signature = (better, than, sweep, question=None, section=None))]
    fn with_comparison(
        &self,
        better: &str,
        than: &str,
        sweep: &str,
        question: Option<String>,
        section: Option<String>,
    ) -> PyResult<Self> {
        let mut file = self.inner.file().clone();
        file.comparisons.push(core::ComparisonSection {
            section,
            question: question
                .unwrap_or_else(|| format!("Does {better} do better than {than} in {sweep}?")),
            sweep: sweep.into(),
            better: better.into(),
            than: than.into(),
        });
        self.inner
            .with_file(&file)
            .map(|e| self.changed(e))
            .map_err(message)
    }

    /// Writes into `dir/slurm/` the sbatch scripts of a Slurm run whose every job runs the
    /// Python `script` (give `__file__`) with `args` and `python` (default: this
    /// interpreter): array
    /// tasks with `eventmimo.slurm_role() == "shard"`, which call
    /// `exp.run(out=dir, shard="slurm")`, then one job with role `"merge"`, which calls
    /// `eventmimo.merge(dir, exp)`; `submit=True` submits the chain (`dir/slurm/submit.sh`
    /// does so later). Everything is checked before anything is written; returns the
    /// scripts written, the plan of units per task, and the job ids when submitted.
    #[pyo3(signature = (dir, shards, script, args=None, python=None, partition=None, time=None, cpus_per_task=1, submit=false))]
    #[allow(clippy::too_many_arguments)]
    fn slurm<'py>(
        &self,
        py: Python<'py>,
        dir: PathBuf,
        shards: usize,
        script: PathBuf,
        args: Option<Vec<String>>,
        python: Option<PathBuf>,
        partition: Option<String>,
        time: Option<String>,
        cpus_per_task: usize,
        submit: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        self.inner.check_parts().map_err(message)?;
        let request = crate::shards::SlurmRequest {
            shards,
            script,
            args: args.unwrap_or_default(),
            python,
            partition,
            time,
            cpus_per_task,
            submit,
        };
        crate::shards::slurm(py, &self.inner, &dir, request)
    }

    /// Runs every sweep and the traced realization, `runs` realizations per point (default:
    /// the experiment's) on `threads` threads (default: all cores, or one when the experiment
    /// uses Python parts, which take turns at the GIL); the numbers do not depend on the
    /// thread count. The GIL is released while Rust computes; Ctrl-C stops the run
    /// within a fraction of a second with KeyboardInterrupt. `progress=True` shows a
    /// `tqdm.auto` bar (a widget in Jupyter) where tqdm is installed, closed however the run
    /// ends, and prints the realizations done to stderr otherwise; a callable is called as
    /// `progress(done, total)`.
    /// `threads` is at most 4 per core this process may use (and 1024), as `--threads`.
    /// Warns with EventmimoWarning, as the CLI does on stderr, of a Doppler past the slots'
    /// sampling limit (before the run) and of a scheme that lost at least 99% of its
    /// transmissions (after it). Raises ValueError naming `runs` or `threads` out of range,
    /// before anything runs, and SimulationError when a realization fails.
    ///
    /// `out=DIR` writes the results into DIR as `Results.write(DIR)` does. With
    /// `shard=(i, n)` (1 ≤ i ≤ n, as `--shard i/n`) or `shard="slurm"` (the Slurm array
    /// task's own, from `SLURM_ARRAY_TASK_ID`, `_MIN` and `_COUNT`) it computes only that
    /// shard's units into DIR's record, as `eventmimo run FILE --shard i/n --out DIR` does,
    /// and returns what it did (`computed`, `reused`, `waiting`, `slots`); once every shard
    /// has run, `eventmimo.merge(DIR, experiment)` writes what a plain run writes, byte for
    /// byte.
    #[pyo3(signature = (runs=None, threads=None, progress=None, out=None, shard=None))]
    fn run(
        &self,
        py: Python<'_>,
        runs: Option<Whole>,
        threads: Option<Whole>,
        progress: Option<Bound<'_, PyAny>>,
        out: Option<PathBuf>,
        shard: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Py<PyAny>> {
        let shard = shard.map(|s| crate::shards::shard_of(&s)).transpose()?;
        if shard.is_some() && out.is_none() {
            return Err(value_error(
                "out: a shard writes into a record: give out=DIR",
            ));
        }
        let experiment = self.with_runs(runs)?;
        experiment.check_parts().map_err(message)?;
        let requested = threads
            .map(|t| {
                t.get("threads", || {
                    bound(core::worker_threads(Some(0)).err().as_deref())
                })
            })
            .transpose()?;
        // Python parts run one at a time under the GIL, and threads that take turns at it
        // run slower than one (scripts/python-part-cost.py): by default, one thread.
        let requested = match requested {
            None if !experiment.own_names().is_empty() => Some(1),
            given => given,
        };
        let threads =
            core::worker_threads(requested.map(|n| usize::try_from(n).unwrap_or(usize::MAX)))
                .map_err(|e| value_error(format!("threads: {e}")))?;
        let points: u64 = experiment
            .sweeps
            .iter()
            .map(|s| s.points.len() as u64)
            .sum();
        let total = points * experiment.runs * experiment.schemes.len() as u64;
        // progress=True: a tqdm.auto bar where tqdm is installed, moved as a callable is and
        // closed when `bar` drops, however the run ends (progress.rs); else the count on
        // stderr. A callable is called; False or None: nothing.
        let bar = match &progress {
            Some(p) if !p.is_callable() && matches!(p.extract::<bool>(), Ok(true)) => {
                Bar::open(py, total, &experiment.name)
            }
            _ => None,
        };
        let report: Option<(bool, Bound<'_, PyAny>)> = match progress {
            None => None,
            Some(p) if p.is_callable() => Some((false, p)),
            Some(p) => match p.extract::<bool>() {
                Ok(true) => match &bar {
                    Some(bar) => Some((false, bar.updater()?)),
                    None => Some((true, py.import("sys")?.getattr("stderr")?)),
                },
                Ok(false) => None,
                Err(_) => {
                    return Err(value_error(
                        "progress: must be True, False, None or a callable progress(done, total)",
                    ));
                }
            },
        };
        let tell = |done: u64| -> PyResult<()> {
            match &report {
                Some((true, stderr)) => {
                    stderr.call_method1("write", (format!("\r{done}/{total} realizations"),))?;
                    Ok(())
                }
                Some((false, f)) => f.call1((done, total)).map(|_| ()),
                None => Ok(()),
            }
        };
        let printing = matches!(report, Some((true, _)));
        // Every argument is checked: what the CLI warns of, then the threads start.
        warn(py, &experiment.warnings())?;
        if let (Some(shard), Some(dir)) = (shard, &out) {
            return crate::shards::run_shard(py, self, &experiment, dir, shard, threads)
                .map(|d| d.into_any().unbind());
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| value_error(format!("threads: cannot start {threads}: {e}")))?;

        let cancel = Arc::new(AtomicBool::new(false));
        let done = Arc::new(AtomicU64::new(0));
        let control = Control {
            cancel: cancel.clone(),
            done: done.clone(),
        };
        let (sender, receiver) = std::sync::mpsc::channel();
        // A Receiver is not Sync; the detached waits below borrow it across threads.
        let receiver = std::sync::Mutex::new(receiver);
        let worker = {
            let experiment = experiment.clone();
            std::thread::spawn(move || {
                let start = Instant::now();
                let out = pool.install(|| core::run_experiment(&experiment, &control, &NoStore));
                let _ = sender.send((out, start.elapsed().as_secs_f64()));
            })
        };
        // Stop the worker and wait for it before any exception leaves: nothing runs on.
        let stop = |py: Python<'_>| {
            cancel.store(true, Ordering::Relaxed);
            py.detach(|| {
                let _ = receiver.lock().map(|r| r.recv());
            });
        };
        let mut last_print = Instant::now();
        let (outcome, wall) = loop {
            let waited = py.detach(|| match receiver.lock() {
                Ok(r) => r.recv_timeout(POLL),
                Err(_) => Err(std::sync::mpsc::RecvTimeoutError::Disconnected),
            });
            match waited {
                Ok(finished) => break finished,
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(pyo3::exceptions::PyRuntimeError::new_err(
                        "the run's thread ended without a result",
                    ));
                }
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
            }
            if let Err(interrupt) = py.check_signals() {
                stop(py);
                return Err(interrupt);
            }
            if report.is_some() && (!printing || last_print.elapsed() >= PRINT_EVERY) {
                last_print = Instant::now();
                if let Err(e) = tell(done.load(Ordering::Relaxed)) {
                    stop(py);
                    return Err(e);
                }
            }
        };
        let _ = worker.join();
        let results = match outcome {
            Ok(results) => results,
            Err(RunFailure::Realization(e)) if e.0.source == SimError::Cancelled => {
                return Err(pyo3::exceptions::PyKeyboardInterrupt::new_err(()));
            }
            Err(RunFailure::Realization(e)) => {
                return Err(crate::parts::raised(py, &experiment, &e)
                    .unwrap_or_else(|| run_error(py, &e, &self.origin, &self.toml())));
            }
            Err(RunFailure::Record(e)) => return Err(pyo3::exceptions::PyRuntimeError::new_err(e)),
        };
        tell(total)?;
        if let Some((true, stderr)) = &report {
            stderr.call_method1("write", ("\n",))?;
        }
        warn(py, &results.warnings())?;
        let total_slots = results.total_slots();
        let results = Results::new(
            experiment,
            results,
            Summary {
                threads,
                total_slots,
                wall_time_s: wall,
            },
        );
        let results = Bound::new(py, results)?;
        if let Some(dir) = out {
            results.call_method1("write", (dir,))?;
        }
        Ok(results.into_any().unbind())
    }

    /// The experiment's name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// The seed of every random stream.
    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed
    }

    /// Realizations per point.
    #[getter]
    fn runs(&self) -> u64 {
        self.inner.runs
    }

    /// The schemes' names, in order.
    #[getter]
    fn schemes(&self) -> Vec<String> {
        self.inner.schemes.iter().map(|s| s.name.clone()).collect()
    }

    /// The sweeps' names, in order.
    #[getter]
    fn sweeps(&self) -> Vec<String> {
        self.inner.sweeps.iter().map(|s| s.name.clone()).collect()
    }

    /// The experiment as a TOML experiment file (with any values set since it was loaded).
    fn to_toml(&self) -> PyResult<String> {
        toml::to_string(self.inner.file()).map_err(message)
    }

    /// The resolved experiment in words, every default, point and match spelt out: what
    /// `eventmimo check` prints.
    fn describe(&self) -> String {
        core::describe(&self.inner)
    }
}
