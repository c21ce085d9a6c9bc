//! Sweeps past one machine (SPEC 13): an experiment's deterministic units
//! ([`crate::experiments::units`]) computed by shards, each writing its own unit files into
//! the output folder's record, then merged into the outputs of a single run, byte for byte;
//! and the Slurm scripts that do it on a cluster ([`slurm`]).
//!
//! ```text
//! DIR/.eventmimo/experiment.toml       the experiment as run and the build: written once, by whoever comes first
//! DIR/.eventmimo/units/s1-S-P-rR.json  stage 1, sweep S, point P, realizations from R
//! DIR/.eventmimo/units/s2-…            stage 2: matched periodic blocks, calibrations (-cK)
//! DIR/.eventmimo/totals/s1-….json      a stage-1 unit's slots and transmissions per scheme:
//!                                      all that stage 2 reads of stage 1
//! shard I of N, stage s:  every N-th unit of stage s, from the I-th
//! ```
//!
//! Every file is written atomically (a uniquely named temporary, then a rename) and no two
//! shards write the same one; a shard run again skips the units already there, so a failed
//! task is simply resubmitted. A unit file is sealed with the SHA-256 of its content
//! ([`crate::output::seal`]), carries the experiment's identity hash, the build
//! ([`crate::BUILD`]: version and source hash) and the seed, and must hold exactly the
//! schemes and realizations its unit names, every value in range
//! ([`crate::experiments::verify`]); the merge refuses a folder with a unit missing, damaged
//! or not of this experiment, naming it. Shards hold the folder's lock shared, a merge
//! holds it alone ([`crate::output::lock`]).

pub mod slurm;

use crate::experiments::units::{
    PointTotals, Unit, UnitResult, all_units, expected_schemes, point_units, shard_units,
};
use crate::experiments::verify::check_unit;
use crate::experiments::{Experiment, ExperimentFile, ExperimentResults, RunError, SweepResult};
use crate::experiments::{Progress, run_trajectory, units};
use crate::output::lock::{FolderLock, LockError, LockKind};
use crate::output::record::{add_to_manifest, differences, planned_outputs};
use crate::output::seal::{seal, sha256_hex, unseal};
use crate::output::{OutputError, ensure_dir, temporary_path, write_atomic};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use thiserror::Error;

const RECORD_DIR: &str = ".eventmimo";
const IDENTITY: &str = "experiment.toml";
const UNITS: &str = "units";
const TOTALS: &str = "totals";
/// A completed plain run's summary: without a record it marks results of unknown origin.
const COMPLETED_MARKER: &str = "summary.json";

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
    /// Slurm refused or failed (after the jobs listed, if any, were submitted).
    #[error("{0}")]
    Slurm(String),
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
    /// The build that computed it ([`crate::BUILD`]).
    pub version: String,
    /// The experiment's seed.
    pub seed: u64,
    /// The parts of one's own that computed it (issue 26), as in the identity.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub parts: Vec<crate::parts::PartId>,
    /// The results.
    pub result: UnitResult,
}

/// A stage-1 unit's totals file: what stage 2 needs of it ([`PointTotals`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct TotalsFile {
    experiment: String,
    version: String,
    seed: u64,
    unit: Unit,
    totals: PointTotals,
}

/// The identity text of an experiment as run: the build ([`crate::BUILD`]), the parts of
/// one's own it uses (name, version, source hash: [`crate::experiments::Experiment::part_ids`])
/// and the file as resolved options left it (with `--runs`). Equal texts mean the same
/// experiment, computed by the same code; an experiment without parts of one's own has the
/// identity it always had.
pub fn identity(
    file: &ExperimentFile,
    parts: &[crate::parts::PartId],
) -> Result<String, ClusterError> {
    let text = toml::to_string(file)
        .map_err(|e| ClusterError::Input(format!("cannot serialise the experiment: {e}")))?;
    let parts: String = parts.iter().map(|p| p.identity_line() + "\n").collect();
    Ok(format!(
        "# eventmimo {}: the experiment whose results this folder holds\n{parts}{text}",
        crate::BUILD
    ))
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ClusterError + '_ {
    move |source| {
        ClusterError::Io(OutputError {
            path: path.to_path_buf(),
            source,
        })
    }
}

/// Writes `text` to `path` only if no file is there, atomically where the file system has
/// hard links (a complete temporary, linked into place, which fails if another was first),
/// exclusively otherwise.
fn write_once(path: &Path, text: &str) -> Result<(), ClusterError> {
    if path.exists() {
        return Ok(());
    }
    let tmp = temporary_path(path);
    std::fs::write(&tmp, text).map_err(io(&tmp))?;
    let linked = std::fs::hard_link(&tmp, path);
    let _ = std::fs::remove_file(&tmp);
    match linked {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Ok(()),
        Err(_) => {
            // No hard links here: create it exclusively; the loser of a race reads the
            // winner's, which `claim` waits to see complete.
            use std::io::Write as _;
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(path)
            {
                Ok(mut file) => file.write_all(text.as_bytes()).map_err(io(path)),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Ok(()),
                Err(e) => Err(io(path)(e)),
            }
        }
    }
}

/// The refusal of a folder whose record (`found`) is another experiment's or build's.
fn other_record(dir: &Path, found: &str, identity: &str) -> ClusterError {
    ClusterError::Input(format!(
        "{} holds the record of another experiment (it differs in {}); choose another --out",
        dir.display(),
        differences(found, identity)
    ))
}

/// Makes `dir` the record of the experiment `identity` and holds it for a shard's work (the
/// lock shared with the other shards, never with a run or a merge): writes its identity if
/// there is none — once, whichever shard is first — and refuses a folder of another
/// experiment or build, or one holding results of unknown origin (a `summary.json` without a
/// record), before anything is written.
pub fn claim(dir: &Path, identity: &str, what: &str) -> Result<FolderLock, ClusterError> {
    crate::output::record::check_folder(dir)
        .map_err(|e| ClusterError::Input(format!("--out: {e}")))?;
    let record = dir.join(RECORD_DIR);
    let path = record.join(IDENTITY);
    if !path.exists() && dir.join(COMPLETED_MARKER).exists() {
        return Err(ClusterError::Input(format!(
            "{} holds results of unknown origin (a summary.json without a run record); \
             choose another --out",
            dir.display()
        )));
    }
    // A complete identity of another experiment is refused before the lock creates a file.
    if let Ok(found) = std::fs::read_to_string(&path)
        && found != identity
        && !(identity.starts_with(&found) && found.len() < identity.len())
    {
        return Err(other_record(dir, &found, identity));
    }
    let lock = FolderLock::acquire(dir, LockKind::Shared, what).map_err(lock_error)?;
    ensure_dir(&record.join(UNITS))?;
    ensure_dir(&record.join(TOTALS))?;
    write_once(&path, identity)?;
    // Without hard links another shard's identity may still be being written: wait for it.
    for _ in 0..100 {
        let found = std::fs::read_to_string(&path).map_err(io(&path))?;
        if found == identity {
            return Ok(lock);
        }
        if !(identity.starts_with(&found) && found.len() < identity.len()) {
            return Err(other_record(dir, &found, identity));
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    Err(ClusterError::Input(format!(
        "{} is incomplete after 2 s",
        path.display()
    )))
}

/// A held folder is bad input (exit 2), naming the holder; a failure to lock is an I/O error.
fn lock_error(e: LockError) -> ClusterError {
    match e {
        LockError::Io(e) => ClusterError::Io(e),
        busy => ClusterError::Input(busy.to_string()),
    }
}

fn unit_path(dir: &Path, unit: &Unit) -> PathBuf {
    dir.join(RECORD_DIR).join(UNITS).join(unit.file_name())
}

fn totals_path(dir: &Path, unit: &Unit) -> PathBuf {
    dir.join(RECORD_DIR).join(TOTALS).join(unit.file_name())
}

/// What identifies this experiment's files: its identity hash and seed.
struct Owner<'a> {
    hash: String,
    experiment: &'a Experiment,
}

impl Owner<'_> {
    fn check(&self, experiment: &str, version: &str, seed: u64) -> Result<(), String> {
        if experiment != self.hash {
            return Err("from another experiment".into());
        }
        if version != crate::BUILD {
            return Err(format!(
                "from another build of eventmimo ({version}, this is {})",
                crate::BUILD
            ));
        }
        if seed != self.experiment.seed {
            return Err(format!("from seed {seed}"));
        }
        Ok(())
    }
}

/// A unit's file if it exists, its seal intact, and belongs to this experiment (identity,
/// build, seed) and holds exactly what the unit computes, every value in range
/// ([`check_unit`]); `Err` with the reason if it exists but does not.
fn read_unit(dir: &Path, unit: &Unit, owner: &Owner<'_>) -> Result<Option<UnitResult>, String> {
    let path = unit_path(dir, unit);
    let text = match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("unreadable: {e}")),
    };
    let file: UnitFile = unseal(&text)?;
    owner
        .check(&file.experiment, &file.version, file.seed)
        .map_err(|e| {
            // Another version of a part is the likeliest other experiment: name its parts.
            let parts: Vec<String> = file.parts.iter().map(|p| p.identity_line()).collect();
            if parts.is_empty() {
                e
            } else {
                format!("{e}, computed by: {}", parts.join("; ").replace("# ", ""))
            }
        })?;
    check_unit(owner.experiment, unit, &file.result)?;
    Ok(Some(file.result))
}

/// The totals of a stage-1 unit: its totals file if valid, otherwise from the unit's file;
/// `Ok(None)` if the unit is missing.
fn read_totals(dir: &Path, unit: &Unit, owner: &Owner<'_>) -> Result<Option<PointTotals>, String> {
    if let Ok(text) = std::fs::read_to_string(totals_path(dir, unit))
        && let Ok(file) = unseal::<TotalsFile>(&text)
        && owner
            .check(&file.experiment, &file.version, file.seed)
            .is_ok()
        && file.unit == *unit
    {
        let held: Vec<usize> = file.totals.schemes.iter().map(|s| s.scheme).collect();
        if held == expected_schemes(owner.experiment, unit) {
            return Ok(Some(file.totals));
        }
    }
    Ok(read_unit(dir, unit, owner)?.map(|r| PointTotals::of_unit(&r)))
}

/// What a shard did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShardReport {
    /// Units computed now.
    pub computed: usize,
    /// Units found already done (a resubmitted shard).
    pub reused: usize,
    /// Stage-2 units left for later because another shard's stage 1 of their point is not
    /// done yet (only when stage 2 was not asked for explicitly).
    pub waiting: usize,
    /// Slots simulated now.
    pub slots: u64,
}

/// Computes shard `shard` of stage `stage` of `experiment` (identified by `identity`) into
/// `dir`'s record, skipping the units already there. A stage-2 unit needs every stage-1 unit
/// of its point: if one is missing it is an error naming it, or, with `wait`, the unit is
/// left for a later run (counted in [`ShardReport::waiting`]).
pub fn run_shard(
    experiment: &Experiment,
    identity: &str,
    dir: &Path,
    shard: Shard,
    stage: u8,
    wait: bool,
    progress: &dyn Progress,
) -> Result<ShardReport, ClusterError> {
    let _lock = claim(
        dir,
        identity,
        &format!("shard {}/{} of a sharded run", shard.index, shard.count),
    )?;
    let owner = Owner {
        hash: sha256_hex(identity.as_bytes()),
        experiment,
    };
    let mine = shard_units(experiment, stage, shard.index, shard.count);
    let mut report = ShardReport {
        computed: 0,
        reused: 0,
        waiting: 0,
        slots: 0,
    };
    let foreign = |path: PathBuf, why: String| {
        ClusterError::Input(format!(
            "{}: {why}; remove it or choose another --out",
            path.display()
        ))
    };
    // Stage 1's totals per point, read once per shard.
    let mut earlier: HashMap<(usize, usize), PointTotals> = HashMap::new();
    for unit in &mine {
        if read_unit(dir, unit, &owner)
            .map_err(|why| foreign(unit_path(dir, unit), why))?
            .is_some()
        {
            report.reused += 1;
            continue;
        }
        let key = (unit.sweep, unit.point);
        if unit.stage == 2 && !earlier.contains_key(&key) {
            let mut totals = PointTotals::default();
            let mut missing = None;
            for first in point_units(experiment, unit.sweep, unit.point)
                .into_iter()
                .filter(|u| u.stage == 1)
            {
                match read_totals(dir, &first, &owner)
                    .map_err(|why| foreign(unit_path(dir, &first), why))?
                {
                    Some(t) => totals.add(&t),
                    None => {
                        missing = Some(first);
                        break;
                    }
                }
            }
            match missing {
                None => {
                    earlier.insert(key, totals);
                }
                Some(_) if wait => {
                    report.waiting += 1;
                    continue;
                }
                Some(first) => {
                    return Err(ClusterError::Input(format!(
                        "stage 2 needs stage 1 of sweep {} point {} first: {} is missing",
                        unit.sweep,
                        unit.point,
                        first.file_name()
                    )));
                }
            }
        }
        let none = PointTotals::default();
        let totals = earlier.get(&key).unwrap_or(&none);
        let result = units::run_unit(experiment, unit, totals, progress)?;
        report.slots += result.simulated_slots();
        let stamp = |totals| TotalsFile {
            experiment: owner.hash.clone(),
            version: crate::BUILD.into(),
            seed: experiment.seed,
            unit: *unit,
            totals,
        };
        let totals = (unit.stage == 1).then(|| stamp(PointTotals::of_unit(&result)));
        let file = UnitFile {
            experiment: owner.hash.clone(),
            version: crate::BUILD.into(),
            seed: experiment.seed,
            parts: experiment.part_ids(),
            result,
        };
        write_atomic(&unit_path(dir, unit), seal(&file).as_bytes())?;
        // After the unit: a totals file never stands for a unit that is not there.
        if let Some(totals) = totals {
            write_atomic(&totals_path(dir, unit), seal(&totals).as_bytes())?;
        }
        report.computed += 1;
    }
    Ok(report)
}

/// The identity text of a record.
fn recorded_identity(dir: &Path) -> Result<String, ClusterError> {
    let path = dir.join(RECORD_DIR).join(IDENTITY);
    std::fs::read_to_string(&path).map_err(|_| {
        ClusterError::Input(format!(
            "{} holds no run record (no {})",
            dir.display(),
            path.display()
        ))
    })
}

/// The experiment a record holds, with its identity: the one given, if its identity is the
/// record's (an experiment with parts of one's own, which the identity text only names), or
/// else the one the identity text resolves to.
fn held_experiment(
    dir: &Path,
    given: Option<&Experiment>,
) -> Result<(Experiment, String), ClusterError> {
    let Some(experiment) = given else {
        return recorded_experiment(dir);
    };
    let found = recorded_identity(dir)?;
    let ours = identity(experiment.file(), &experiment.part_ids())?;
    if found != ours {
        return Err(ClusterError::Input(format!(
            "{} holds the record of another experiment (it differs in {})",
            dir.display(),
            differences(&found, &ours)
        )));
    }
    Ok((experiment.clone(), found))
}

/// The experiment a record holds, from its identity file, with that identity.
pub fn recorded_experiment(dir: &Path) -> Result<(Experiment, String), ClusterError> {
    let path = dir.join(RECORD_DIR).join(IDENTITY);
    let identity = recorded_identity(dir)?;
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
    /// Unit files that are not this experiment's, with the reason.
    pub foreign: Vec<(String, String)>,
}

/// The status of a record and the units read to find it.
fn survey(
    dir: &Path,
    given: Option<&Experiment>,
) -> Result<(Experiment, Status, Vec<UnitResult>), ClusterError> {
    let (experiment, identity) = held_experiment(dir, given)?;
    let built_by = identity.lines().next().unwrap_or("");
    if !built_by.contains(crate::BUILD) {
        return Err(ClusterError::Input(format!(
            "{} was computed by another build of eventmimo ({}); this is {}",
            dir.display(),
            built_by.trim_start_matches("# "),
            crate::BUILD
        )));
    }
    let owner = Owner {
        hash: sha256_hex(identity.as_bytes()),
        experiment: &experiment,
    };
    let mut stages: Vec<(u8, usize, Vec<String>)> = vec![(1, 0, Vec::new()), (2, 0, Vec::new())];
    let mut foreign = Vec::new();
    let mut found = Vec::new();
    let expected = all_units(&experiment);
    for unit in &expected {
        let entry = &mut stages[usize::from(unit.stage) - 1];
        match read_unit(dir, unit, &owner) {
            Ok(Some(result)) => {
                entry.1 += 1;
                found.push(result);
            }
            Ok(None) => entry.2.push(unit.file_name()),
            Err(why) => {
                entry.2.push(unit.file_name());
                foreign.push((unit.file_name(), why));
            }
        }
    }
    // A file that is no unit of this experiment at all.
    let names: std::collections::HashSet<String> = expected.iter().map(|u| u.file_name()).collect();
    if let Ok(entries) = std::fs::read_dir(dir.join(RECORD_DIR).join(UNITS)) {
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if !name.starts_with('.') && !names.contains(&name) {
                foreign.push((name, "no unit of this experiment".into()));
            }
        }
    }
    foreign.sort();
    drop(owner);
    Ok((experiment, Status { stages, foreign }, found))
}

/// The status of `dir`'s record.
pub fn status(dir: &Path) -> Result<(Experiment, Status), ClusterError> {
    survey(dir, None).map(|(e, s, _)| (e, s))
}

/// A merged record: the experiment, its results, and the folder's lock, held alone until
/// the caller has written the outputs (whose names are already in the folder's manifest).
#[derive(Debug)]
pub struct Merged {
    /// The experiment the record holds.
    pub experiment: Experiment,
    /// Its results, as a single run computes them.
    pub results: ExperimentResults,
    /// The folder, held for this process alone.
    pub lock: FolderLock,
}

/// The results of a complete record, assembled as a single run computes them (the traced
/// realization is run here); refuses, naming them, missing, damaged and foreign units, and a
/// folder that shards or another merge are still working in.
pub fn merge(dir: &Path) -> Result<Merged, ClusterError> {
    merge_as(dir, None)
}

/// [`merge`] of the record of `experiment`, which must be the record's (its identity, parts
/// of one's own included): how a program that registered parts of one's own merges, since
/// the traced realization runs them. `None` is the experiment the record names.
pub fn merge_as(dir: &Path, experiment: Option<&Experiment>) -> Result<Merged, ClusterError> {
    let (held, _) = held_experiment(dir, experiment)?;
    if let Err(e) = held.check_parts() {
        return Err(ClusterError::Input(format!(
            "{} was computed with parts of one's own, which its traced realization runs: merge \
             it from the program that registers them (eventmimo.merge(dir, experiment) in \
             Python, cluster::merge_as in Rust); {e}",
            dir.display()
        )));
    }
    let lock = FolderLock::acquire(dir, LockKind::Exclusive, "a merge").map_err(lock_error)?;
    let (experiment, status, found) = survey(dir, experiment)?;
    if !status.foreign.is_empty() {
        let list: Vec<String> = status
            .foreign
            .iter()
            .map(|(name, why)| format!("{name} ({why})"))
            .collect();
        return Err(ClusterError::Input(format!(
            "{} holds units that cannot be merged: {}",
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
    // Every unit was read, checked and kept by the survey: assemble from those.
    let mut by_point: HashMap<(usize, usize), Vec<UnitResult>> = HashMap::new();
    for result in found {
        by_point
            .entry((result.unit.sweep, result.unit.point))
            .or_default()
            .push(result);
    }
    let mut sweeps = Vec::with_capacity(experiment.sweeps.len());
    for (s, sweep) in experiment.sweeps.iter().enumerate() {
        let mut points = Vec::with_capacity(sweep.points.len());
        for p in 0..sweep.points.len() {
            let results = by_point.remove(&(s, p)).unwrap_or_default();
            points.push(units::assemble(&experiment, s, p, &results));
        }
        sweeps.push(SweepResult {
            name: sweep.name.clone(),
            fields: sweep.fields.clone(),
            points,
            lossy: experiment.can_lose_packets(s),
        });
    }
    let trajectory = run_trajectory(&experiment)?;
    add_to_manifest(dir, &planned_outputs(&experiment))?;
    Ok(Merged {
        experiment,
        results: ExperimentResults { sweeps, trajectory },
        lock,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn listing(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = walk(dir);
        names.sort();
        names
    }

    fn walk(dir: &Path) -> Vec<String> {
        let mut names = Vec::new();
        for e in std::fs::read_dir(dir).unwrap() {
            let path = e.unwrap().path();
            names.push(path.display().to_string());
            if path.is_dir() {
                names.extend(walk(&path));
            }
        }
        names
    }

    /// A folder whose record is another experiment's — a longer identity, a shorter one that
    /// is no beginning of ours, or one that differs inside — is refused before the lock or
    /// anything else is created in it.
    #[test]
    fn another_experiments_record_is_refused_before_anything_is_written() {
        let identity = "build 1\nname = \"a\"\nseed = 1\n";
        for found in [
            "build 1\nname = \"a\"\nseed = 1\nruns = 5\n",
            "build 2\n",
            "build 1\nname = \"b\"\nseed = 1\n",
        ] {
            let tmp = tempfile::tempdir().unwrap();
            let record = tmp.path().join(RECORD_DIR);
            std::fs::create_dir_all(&record).unwrap();
            std::fs::write(record.join(IDENTITY), found).unwrap();
            let before = listing(tmp.path());
            match claim(tmp.path(), identity, "a shard") {
                Err(ClusterError::Input(why)) => {
                    assert!(why.contains("another experiment"), "{found:?}: {why}")
                }
                other => panic!("{found:?}: {other:?}"),
            }
            assert_eq!(listing(tmp.path()), before, "{found:?}");
        }
    }

    /// Another shard's identity still being written (a beginning of ours, where there are no
    /// hard links to write it at once) is waited for, not refused: the claim succeeds once it
    /// is whole.
    #[test]
    fn an_identity_being_written_by_another_shard_is_waited_for() {
        let identity = "build 1\nname = \"a\"\nseed = 1\nruns = 5\n";
        let tmp = tempfile::tempdir().unwrap();
        let record = tmp.path().join(RECORD_DIR);
        std::fs::create_dir_all(&record).unwrap();
        let path = record.join(IDENTITY);
        std::fs::write(&path, &identity[..12]).unwrap();
        let writer = {
            let path = path.clone();
            std::thread::spawn(move || {
                std::thread::sleep(std::time::Duration::from_millis(150));
                std::fs::write(&path, identity).unwrap();
            })
        };
        let lock = claim(tmp.path(), identity, "a shard");
        writer.join().unwrap();
        assert!(lock.is_ok(), "{:?}", lock.err());
        assert_eq!(std::fs::read_to_string(&path).unwrap(), identity);
    }
}
