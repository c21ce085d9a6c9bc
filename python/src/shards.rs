//! Shards from Python (SPEC 13, issue 26): `Experiment.run(out=DIR, shard=(i, n))` computes
//! shard i of n into a record as `eventmimo run FILE --shard i/n --out DIR` does — with the
//! experiment's Python parts — and `eventmimo.merge(DIR, experiment)` assembles the record
//! into the files a plain run writes, byte for byte.
//!
//! ```text
//! shard (i, n), 1 ≤ i ≤ n      as --shard i/n
//! shard "slurm"                i = SLURM_ARRAY_TASK_ID − SLURM_ARRAY_TASK_MIN + 1,
//!                              n = SLURM_ARRAY_TASK_COUNT (any array numbering)
//! ```

use crate::errors::value_error;
use crate::experiment::Experiment;
use crate::results::{Results, Summary};
use eventmimo::cluster::{self, ClusterError, Shard};
use eventmimo::experiments as core;
use eventmimo::output::{self, RunSummary, record::add_to_manifest};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// The shard a Python argument names: `(i, n)` with 1 ≤ i ≤ n, or `"slurm"` for the array
/// task's own.
pub fn shard_of(value: &Bound<'_, PyAny>) -> PyResult<Shard> {
    if let Ok(text) = value.extract::<String>() {
        if text != "slurm" {
            return Err(value_error(format!(
                "shard: must be (i, n) or \"slurm\", got {text:?}"
            )));
        }
        let var = |name: &str| -> PyResult<usize> {
            std::env::var(name)
                .ok()
                .and_then(|v| v.trim().parse().ok())
                .ok_or_else(|| {
                    value_error(format!(
                        "shard: \"slurm\" reads {name}, which is not set to a number (is this an \
                         array task?)"
                    ))
                })
        };
        let (id, min, count) = (
            var("SLURM_ARRAY_TASK_ID")?,
            var("SLURM_ARRAY_TASK_MIN")?,
            var("SLURM_ARRAY_TASK_COUNT")?,
        );
        return format!("{}/{count}", id.wrapping_sub(min).wrapping_add(1))
            .parse()
            .map_err(|e| value_error(format!("shard: the Slurm array task: {e}")));
    }
    let (i, n): (usize, usize) = value
        .extract()
        .map_err(|_| value_error("shard: must be (i, n) with 1 ≤ i ≤ n, or \"slurm\""))?;
    format!("{i}/{n}")
        .parse()
        .map_err(|e| value_error(format!("shard: {e}")))
}

fn cluster_error(py: Python<'_>, experiment: &Experiment, e: ClusterError) -> PyErr {
    match e {
        ClusterError::Input(m) => value_error(m),
        ClusterError::Realization(e) => crate::parts::raised(py, &experiment.inner, &e)
            .unwrap_or_else(|| {
                crate::errors::run_error(py, &e, &experiment.origin, &experiment.toml())
            }),
        ClusterError::Io(e) => pyo3::exceptions::PyOSError::new_err(e.to_string()),
        ClusterError::Slurm(m) => pyo3::exceptions::PyRuntimeError::new_err(m),
    }
}

/// Computes `shard` of both stages of `experiment` into `out`'s record (stage 2's units whose
/// points wait for other shards' stage 1 are left for a later call); returns what it did.
pub fn run_shard<'py>(
    py: Python<'py>,
    experiment: &Experiment,
    inner: &Arc<core::Experiment>,
    out: &Path,
    shard: Shard,
    threads: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let identity = cluster::identity(inner.file(), &inner.part_ids())
        .map_err(|e| value_error(e.to_string()))?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| value_error(format!("threads: cannot start {threads}: {e}")))?;
    let start = Instant::now();
    let (mut computed, mut reused, mut waiting, mut slots) = (0, 0, 0, 0);
    for stage in [1, 2] {
        let report = py
            .detach(|| {
                pool.install(|| {
                    cluster::run_shard(inner, &identity, out, shard, stage, true, &|_: u64| {})
                })
            })
            .map_err(|e| cluster_error(py, experiment, e))?;
        computed += report.computed;
        reused += report.reused;
        waiting += report.waiting;
        slots += report.slots;
    }
    let d = PyDict::new(py);
    d.set_item("shard", (shard.index, shard.count))?;
    d.set_item("computed", computed)?;
    d.set_item("reused", reused)?;
    d.set_item("waiting", waiting)?;
    d.set_item("slots", slots)?;
    d.set_item("wall_time_s", start.elapsed().as_secs_f64())?;
    Ok(d)
}

/// Assembles the complete record in `dir` into the files a plain run writes (CSVs, figures,
/// report, `summary.json`), as `eventmimo merge DIR` does, and returns the results. A record
/// computed with Python parts needs `experiment`, the experiment that registers them (the
/// traced realization runs them); its identity, the parts' versions included, must be the
/// record's. Raises ValueError naming missing, damaged or foreign units, or another
/// experiment's record.
#[pyfunction]
#[pyo3(signature = (dir, experiment=None, threads=None))]
pub fn merge(
    py: Python<'_>,
    dir: PathBuf,
    experiment: Option<&Bound<'_, Experiment>>,
    threads: Option<usize>,
) -> PyResult<Results> {
    let given = experiment.map(|e| e.get().clone());
    let threads =
        core::worker_threads(threads).map_err(|e| value_error(format!("threads: {e}")))?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| value_error(format!("threads: cannot start {threads}: {e}")))?;
    let start = Instant::now();
    let inner = given.as_ref().map(|e| e.inner.clone());
    let merged = py.detach(|| pool.install(|| cluster::merge_as(&dir, inner.as_deref())));
    let merged = match (merged, &given) {
        (Ok(m), _) => m,
        (Err(e), Some(g)) => return Err(cluster_error(py, g, e)),
        (Err(e), None) => return Err(value_error(e.to_string())),
    };
    let wall = start.elapsed().as_secs_f64();
    let cluster::Merged {
        experiment,
        results,
        lock,
    } = merged;
    let summary = RunSummary::of_merge(&experiment, &results, threads, wall);
    let written = output::write_all(&dir, &experiment, &results, &summary)
        .map_err(|e| pyo3::exceptions::PyOSError::new_err(e.to_string()))?;
    let names: Vec<String> = written
        .iter()
        .filter_map(|p| p.strip_prefix(&dir).ok())
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    add_to_manifest(&dir, &names)
        .map_err(|e| pyo3::exceptions::PyOSError::new_err(e.to_string()))?;
    drop(lock);
    let total_slots = results.total_slots();
    Ok(Results::new(
        Arc::new(experiment),
        results,
        Summary {
            threads,
            total_slots,
            wall_time_s: wall,
        },
    ))
}

/// What `Experiment.slurm` asks of Slurm.
pub struct SlurmRequest {
    pub shards: usize,
    pub script: PathBuf,
    pub args: Vec<String>,
    pub python: Option<PathBuf>,
    pub partition: Option<String>,
    pub time: Option<String>,
    pub cpus_per_task: usize,
    pub submit: bool,
}

/// Writes (and with `submit`, submits) the sbatch scripts of a Slurm run of `inner` whose
/// every job runs the Python script `request.script` ([`slurm::Runner::Python`]); checks
/// everything before writing. Returns the scripts written, the plan and the job ids.
pub fn slurm<'py>(
    py: Python<'py>,
    inner: &core::Experiment,
    dir: &Path,
    request: SlurmRequest,
) -> PyResult<Bound<'py, PyDict>> {
    use eventmimo::cluster::slurm::{self, Runner, SlurmOptions};
    let absolute = |p: &Path, what: &str| {
        std::path::absolute(p).map_err(|e| value_error(format!("{what}: {}: {e}", p.display())))
    };
    let script = absolute(&request.script, "script")?;
    if !script.is_file() {
        return Err(value_error(format!(
            "script: {} is not a file (give script=__file__)",
            script.display()
        )));
    }
    let python = match request.python {
        Some(p) => p,
        None => py
            .import("sys")?
            .getattr("executable")?
            .extract::<PathBuf>()?,
    };
    let options = SlurmOptions {
        shards: request.shards,
        partition: request.partition,
        time: request.time,
        cpus_per_task: request.cpus_per_task,
        runs: None,
    };
    let runner = Runner::Python {
        python,
        script,
        args: request.args,
    };
    let identity = cluster::identity(inner.file(), &inner.part_ids())
        .map_err(|e| value_error(e.to_string()))?;
    let out = absolute(dir, "dir")?;
    let scripts = slurm::scripts_for(&runner, &out, &inner.name, &options)
        .map_err(|e| value_error(e.to_string().replace("--out", "dir")))?;
    let lock = cluster::claim(&out, &identity, "Experiment.slurm")
        .map_err(|e| value_error(e.to_string()))?;
    let written = slurm::write_scripts(&out, &scripts).map_err(|e| value_error(e.to_string()))?;
    drop(lock);
    let d = PyDict::new(py);
    d.set_item("written", written)?;
    d.set_item("plan", slurm::plan(inner, options.shards))?;
    if request.submit {
        let [one, two, three] = slurm::submit(&out)
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
        d.set_item("jobs", (one, two, three))?;
    }
    Ok(d)
}

/// The part of this process in a Slurm run of [`slurm`]'s scripts: `"shard"`, `"merge"`, or
/// None outside one.
#[pyfunction]
pub fn slurm_role() -> Option<String> {
    std::env::var(eventmimo::cluster::slurm::ROLE)
        .ok()
        .filter(|r| r == "shard" || r == "merge")
}
