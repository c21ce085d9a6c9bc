//! Sweeps past one machine (SPEC 13): an experiment's deterministic units
//! ([`crate::experiments::units`]) computed by shards, each writing its own unit files into
//! the output folder's run record, then merged into the outputs of a single run, byte for
//! byte; and the Slurm scripts that do it on a cluster ([`slurm`]).
//!
//! ```text
//! DIR/.eventmimo/experiment.toml      the experiment as run: written once, by whoever comes first
//! DIR/.eventmimo/units/s1-S-P-rR.json  stage 1, sweep S, point P, realizations from R
//! DIR/.eventmimo/units/s2-…            stage 2: matched periodic blocks, calibrations (-cK)
//! shard I of N, stage s:  every N-th unit of stage s, from the I-th
//! ```
//!
//! Every file is written atomically (a temporary name, then a rename) and no two shards write
//! the same one; a shard run again skips the units already there, so a failed task is simply
//! resubmitted. A unit file carries the experiment's identity hash, eventmimo's version and
//! the seed; the merge refuses a folder with a unit missing or from another experiment.

pub mod slurm;

use crate::experiments::units::{UnitResult, all_units, shard_units};
use crate::experiments::{Experiment, ExperimentFile, ExperimentResults, RunError, SweepResult};
use crate::experiments::{Progress, run_trajectory, units};
use crate::output::{OutputError, ensure_dir, write_atomic};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use thiserror::Error;

const RECORD_DIR: &str = ".eventmimo";
const IDENTITY: &str = "experiment.toml";
const UNITS: &str = "units";

/// Why a shard, a merge or a status could not be done.
#[derive(Debug, Error)]
pub enum ClusterError {
    /// Bad input: a malformed shard, a folder of another experiment, missing or foreign units.
    #[error("{0}")]
    Input(String),
    /// A realization failed.
    #[error(transparent)]
    Realization(#[from] RunError),
    /// Reading or writing failed.
    #[error(transparent)]
    Io(#[from] OutputError),
}

/// Shard `index` of `count`, 1-based (`--shard 2/4`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 1 to `count`.
    pub index: usize,
    /// The number of shards.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        let parse = || -> Option<Shard> {
            let (i, n) = text.split_once('/')?;
            let (index, count) = (i.trim().parse().ok()?, n.trim().parse().ok()?);
            (1..=count)
                .contains(&index)
                .then_some(Shard { index, count })
        };
        parse().ok_or_else(|| format!("\"{text}\" is not I/N with 1 ≤ I ≤ N"))
    }
}

/// One unit's file: the unit's results and what they belong to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UnitFile {
    /// SHA-256 of the experiment's identity text ([`identity`]).
    pub experiment: String,
    /// eventmimo's version.
    pub version: String,
    /// The experiment's seed.
    pub seed: u64,
    /// The results.
    pub result: UnitResult,
}

/// The identity text of an experiment as run: eventmimo's version and the file as resolved
/// options left it (with `--runs`). Equal texts mean the same experiment.
pub fn identity(file: &ExperimentFile) -> Result<String, ClusterError> {
    let text = toml::to_string(file)
        .map_err(|e| ClusterError::Input(format!("cannot serialise the experiment: {e}")))?;
    Ok(format!(
        "# eventmimo {}: the experiment whose results this folder holds\n{text}",
        env!("CARGO_PKG_VERSION")
    ))
}

fn hash(text: &str) -> String {
    Sha256::digest(text.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ClusterError + '_ {
    move |source| {
        ClusterError::Io(OutputError {
            path: path.to_path_buf(),
            source,
        })
    }
}

/// Makes `dir` the record of the experiment `identity`: writes its identity if there is none
/// — with a link that fails if another shard was first, so it is written once — and refuses
/// a folder of another experiment.
pub fn claim(dir: &Path, identity: &str) -> Result<(), ClusterError> {
    let record = dir.join(RECORD_DIR);
    ensure_dir(&record.join(UNITS))?;
    let path = record.join(IDENTITY);
    if !path.exists() {
        let tmp = record.join(format!(".{IDENTITY}.tmp-{}", std::process::id()));
        std::fs::write(&tmp, identity).map_err(io(&tmp))?;
        let linked = std::fs::hard_link(&tmp, &path);
        let _ = std::fs::remove_file(&tmp);
        if let Err(e) = linked
            && e.kind() != std::io::ErrorKind::AlreadyExists
        {
            return Err(io(&path)(e));
        }
    }
    let found = std::fs::read_to_string(&path).map_err(io(&path))?;
    if found != identity {
        return Err(ClusterError::Input(format!(
            "{} holds the record of another experiment (or of another version or number of \
             realizations); choose another --out",
            dir.display()
        )));
    }
    Ok(())
}

fn unit_path(dir: &Path, unit: &units::Unit) -> PathBuf {
    dir.join(RECORD_DIR).join(UNITS).join(unit.file_name())
}

/// A unit's file if it exists and belongs to this experiment (identity, version, seed) and
/// is this unit; `Err` with the reason if it exists but does not.
fn read_unit(
    dir: &Path,
    unit: &units::Unit,
    identity_hash: &str,
    experiment: &Experiment,
) -> Result<Option<UnitResult>, String> {
    let path = unit_path(dir, unit);
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(None);
    };
    let file: UnitFile = serde_json::from_str(&text).map_err(|e| format!("unreadable: {e}"))?;
    if file.experiment != identity_hash {
        return Err("from another experiment".into());
    }
    if file.version != env!("CARGO_PKG_VERSION") {
        return Err(format!("from eventmimo {}", file.version));
    }
    if file.seed != experiment.seed {
        return Err(format!("from seed {}", file.seed));
    }
    if file.result.unit != *unit {
        return Err("not the unit its name says".into());
    }
    let expected = match unit.work {
        units::Work::Block { count, .. } => count,
        units::Work::Calibration { .. } => experiment.runs,
    };
    if file
        .result
        .schemes
        .iter()
        .any(|s| s.metrics.len() as u64 != expected)
    {
        return Err("with the wrong number of realizations".into());
    }
    Ok(Some(file.result))
}

/// What a shard did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShardReport {
    /// Units computed now.
    pub computed: usize,
    /// Units found already done (a resubmitted shard).
    pub reused: usize,
    /// Slots simulated now.
    pub slots: u64,
}

/// Computes shard `shard` of stage `stage` of `experiment` (identified by `identity`) into
/// `dir`'s record, skipping the units already there. A stage-2 unit needs every stage-1 unit
/// of its point: if one is missing it is an error naming it.
pub fn run_shard(
    experiment: &Experiment,
    identity: &str,
    dir: &Path,
    shard: Shard,
    stage: u8,
    progress: &dyn Progress,
) -> Result<ShardReport, ClusterError> {
    claim(dir, identity)?;
    let identity_hash = hash(identity);
    let mine = shard_units(experiment, stage, shard.index, shard.count);
    let mut report = ShardReport {
        computed: 0,
        reused: 0,
        slots: 0,
    };
    let foreign = |unit: &units::Unit, why: String| {
        ClusterError::Input(format!(
            "{}: {why}; remove it or choose another --out",
            unit_path(dir, unit).display()
        ))
    };
    for unit in &mine {
        if read_unit(dir, unit, &identity_hash, experiment)
            .map_err(|why| foreign(unit, why))?
            .is_some()
        {
            report.reused += 1;
            continue;
        }
        let earlier = if unit.stage == 2 {
            let mut earlier = Vec::new();
            for first in units::point_units(experiment, unit.sweep, unit.point)
                .into_iter()
                .filter(|u| u.stage == 1)
            {
                match read_unit(dir, &first, &identity_hash, experiment)
                    .map_err(|why| foreign(&first, why))?
                {
                    Some(r) => earlier.push(r),
                    None => {
                        return Err(ClusterError::Input(format!(
                            "stage 2 needs stage 1 of sweep {} point {} first: {} is missing",
                            unit.sweep,
                            unit.point,
                            first.file_name()
                        )));
                    }
                }
            }
            earlier
        } else {
            Vec::new()
        };
        let result = units::run_unit(experiment, unit, &earlier, progress)?;
        report.slots += result
            .schemes
            .iter()
            .flat_map(|s| &s.metrics)
            .map(|m| m.slots)
            .sum::<u64>()
            + result
                .schemes
                .iter()
                .filter_map(|s| s.calibration.as_ref())
                .map(|c| c.search_slots)
                .sum::<u64>();
        let file = UnitFile {
            experiment: identity_hash.clone(),
            version: env!("CARGO_PKG_VERSION").into(),
            seed: experiment.seed,
            result,
        };
        let json = serde_json::to_string(&file).expect("a unit serialises");
        write_atomic(&unit_path(dir, unit), json.as_bytes())?;
        report.computed += 1;
    }
    Ok(report)
}

/// The experiment a record holds, from its identity file.
pub fn recorded_experiment(dir: &Path) -> Result<(Experiment, String), ClusterError> {
    let path = dir.join(RECORD_DIR).join(IDENTITY);
    let identity = std::fs::read_to_string(&path).map_err(|_| {
        ClusterError::Input(format!(
            "{} holds no run record (no {})",
            dir.display(),
            path.display()
        ))
    })?;
    let experiment = ExperimentFile::parse(&identity)
        .and_then(|f| f.resolve())
        .map_err(|e| ClusterError::Input(format!("{}: {e}", path.display())))?;
    Ok((experiment, identity))
}

/// How far a record is: per stage, the units done and the names of the missing ones.
#[derive(Debug, Clone, PartialEq)]
pub struct Status {
    /// `(stage, done, missing unit file names)` for stages 1 and 2.
    pub stages: Vec<(u8, usize, Vec<String>)>,
    /// Unit files that belong to another experiment, version or seed, with the reason.
    pub foreign: Vec<(String, String)>,
}

/// The status of `dir`'s record.
pub fn status(dir: &Path) -> Result<(Experiment, Status), ClusterError> {
    let (experiment, identity) = recorded_experiment(dir)?;
    let identity_hash = hash(&identity);
    let mut stages: Vec<(u8, usize, Vec<String>)> = vec![(1, 0, Vec::new()), (2, 0, Vec::new())];
    let mut foreign = Vec::new();
    let expected = all_units(&experiment);
    for unit in &expected {
        let entry = &mut stages[usize::from(unit.stage) - 1];
        match read_unit(dir, unit, &identity_hash, &experiment) {
            Ok(Some(_)) => entry.1 += 1,
            Ok(None) => entry.2.push(unit.file_name()),
            Err(why) => {
                entry.2.push(unit.file_name());
                foreign.push((unit.file_name(), why));
            }
        }
    }
    // A file that is no unit of this experiment at all.
    let names: Vec<String> = expected.iter().map(|u| u.file_name()).collect();
    let folder = dir.join(RECORD_DIR).join(UNITS);
    if let Ok(entries) = std::fs::read_dir(&folder) {
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if !name.starts_with('.') && !names.contains(&name) {
                foreign.push((name, "no unit of this experiment".into()));
            }
        }
    }
    foreign.sort();
    Ok((experiment, Status { stages, foreign }))
}

/// The results of a complete record, assembled as a single run computes them (the traced
/// realization is run here); refuses, naming them, missing and foreign units.
pub fn merge(dir: &Path) -> Result<(Experiment, ExperimentResults), ClusterError> {
    let (experiment, status) = status(dir)?;
    if !status.foreign.is_empty() {
        let list: Vec<String> = status
            .foreign
            .iter()
            .map(|(name, why)| format!("{name} ({why})"))
            .collect();
        return Err(ClusterError::Input(format!(
            "{} holds units that do not belong to its experiment: {}",
            dir.display(),
            list.join(", ")
        )));
    }
    let missing: Vec<&String> = status.stages.iter().flat_map(|s| &s.2).collect();
    if !missing.is_empty() {
        let shown: Vec<&str> = missing.iter().take(10).map(|s| s.as_str()).collect();
        return Err(ClusterError::Input(format!(
            "{} misses {} unit(s): {}{}",
            dir.display(),
            missing.len(),
            shown.join(", "),
            if missing.len() > shown.len() {
                ", …"
            } else {
                ""
            }
        )));
    }
    let identity = std::fs::read_to_string(dir.join(RECORD_DIR).join(IDENTITY))
        .map_err(io(&dir.join(RECORD_DIR).join(IDENTITY)))?;
    let identity_hash = hash(&identity);
    let mut sweeps = Vec::with_capacity(experiment.sweeps.len());
    for (s, sweep) in experiment.sweeps.iter().enumerate() {
        let mut points = Vec::with_capacity(sweep.points.len());
        for p in 0..sweep.points.len() {
            let results: Vec<UnitResult> = units::point_units(&experiment, s, p)
                .iter()
                .map(|u| {
                    read_unit(dir, u, &identity_hash, &experiment)
                        .ok()
                        .flatten()
                        .expect("checked complete above")
                })
                .collect();
            points.push(units::assemble(&experiment, s, p, &results));
        }
        sweeps.push(SweepResult {
            name: sweep.name.clone(),
            fields: sweep.fields.clone(),
            points,
        });
    }
    let trajectory = run_trajectory(&experiment)?;
    Ok((experiment, ExperimentResults { sweeps, trajectory }))
}
