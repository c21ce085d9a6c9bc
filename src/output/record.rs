//! The run record: what a run has finished and what it wrote, kept in its output folder, so
//! that an interrupted run resumes where it stopped and a folder holds one experiment, whole.
//!
//! ```text
//! DIR/.eventmimo/experiment.toml    the experiment as run, with eventmimo's build: its identity
//! DIR/.eventmimo/lock               held for the whole run (output::lock)
//! DIR/.eventmimo/outputs.json       every file the experiment writes into DIR: what --force removes
//! DIR/.eventmimo/points/S-P.json    sweep S, point P: every realization's metrics, sealed (output::seal)
//! ```
//!
//! A point's file holds each realization's metrics in shortest round-trip form, so a
//! resumed run rebuilds bit for bit the statistics an uninterrupted one computes. Before a
//! resume trusts a point it verifies the file's checksum, every value's range and that the
//! statistics are those of the realizations ([`crate::experiments::verify`]); a point that
//! fails is computed again, and the run says so.

use super::lock::{FolderLock, LockError, LockKind, RECORD_DIR};
use super::seal::{seal, unseal};
use super::{OutputError, ensure_dir, write_atomic};
use crate::experiments::verify::check_point;
use crate::experiments::{Experiment, PointResult, PointStore};
use std::fs;
use std::path::{Path, PathBuf};
use thiserror::Error;

const IDENTITY: &str = "experiment.toml";
const POINTS: &str = "points";
const MANIFEST: &str = "outputs.json";
/// A completed run's summary: its presence without a record marks results of unknown origin.
const COMPLETED_MARKER: &str = "summary.json";
/// The folders of a sharded run's record (SPEC 13), which a fresh run drops with the points.
const SHARD_FOLDERS: [&str; 2] = ["units", "totals"];

/// How to treat an output folder that already holds results.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OpenMode {
    /// Start afresh; refuse a folder that holds another experiment's results.
    Fresh,
    /// Keep the finished points of the same experiment and compute only the missing ones;
    /// refuse a folder that holds another experiment's results, as a fresh run does.
    Resume,
    /// Start afresh even over another experiment's results, first removing every file the
    /// record lists as that experiment's.
    Force,
}

/// Why an output folder cannot take this run.
#[derive(Debug, Error)]
pub enum RecordError {
    /// The folder holds results of another experiment (or of unknown origin). The message
    /// names no flag: the command line and Python each say how to replace them.
    #[error("{} holds the results of another experiment{}", dir.display(), detail)]
    OtherExperiment {
        /// The folder.
        dir: PathBuf,
        /// What was found, in parentheses.
        detail: String,
    },
    /// The output path exists and is not a folder, or lies below a file.
    #[error("{} is not a folder: {why}", path.display())]
    NotAFolder {
        /// The output path.
        path: PathBuf,
        /// What is there instead.
        why: String,
    },
    /// Another process holds the folder.
    #[error(transparent)]
    Busy(LockError),
    /// Reading or writing the record failed.
    #[error(transparent)]
    Io(#[from] OutputError),
}

impl From<LockError> for RecordError {
    fn from(e: LockError) -> Self {
        match e {
            LockError::Io(e) => RecordError::Io(e),
            busy => RecordError::Busy(busy),
        }
    }
}

/// Checks that `dir` can be an output folder: a folder, or a path that can become one (its
/// nearest existing ancestor a folder). Reads only; nothing is created.
pub fn check_folder(dir: &Path) -> Result<(), RecordError> {
    let not = |why: String| RecordError::NotAFolder {
        path: dir.to_path_buf(),
        why,
    };
    let mut probe = Some(dir);
    while let Some(path) = probe {
        match fs::metadata(path) {
            Ok(m) if m.is_dir() => return Ok(()),
            Ok(_) if path == dir => return Err(not("a file is there".into())),
            Ok(_) => return Err(not(format!("{} is a file", path.display()))),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::NotFound | std::io::ErrorKind::NotADirectory
                ) =>
            {
                probe = path.parent()
            }
            Err(e) => return Err(not(e.to_string())),
        }
        if probe == Some(Path::new("")) {
            return Ok(());
        }
    }
    Ok(())
}

/// What differs between two identity texts ([`crate::cluster::identity`]), in words: the
/// build, the name, the seed, the realizations per point, or the rest of the file.
pub fn differences(found: &str, ours: &str) -> String {
    let line = |text: &str, key: &str| {
        text.lines()
            .find(|l| l.starts_with(key))
            .map(str::to_string)
    };
    let mut what = Vec::new();
    if found.lines().next() != ours.lines().next() {
        what.push("the build");
    }
    for (key, name) in [
        ("name = ", "the name"),
        ("seed = ", "the seed"),
        ("runs = ", "the realizations per point"),
    ] {
        if line(found, key) != line(ours, key) {
            what.push(name);
        }
    }
    if what.is_empty() {
        what.push("its settings");
    }
    what.join(", ")
}

/// An identity text without its first line, which names the build: equal bodies are the
/// same experiment, perhaps computed by another build.
fn body(text: &str) -> &str {
    text.split_once('\n').map_or("", |(_, rest)| rest)
}

/// The refusal of a folder whose record (`found`, if any) is not of `identity`'s experiment,
/// or that holds results of unknown origin.
fn refusal(dir: &Path, found: Option<&str>, identity: &str) -> Option<RecordError> {
    let other = |detail: String| RecordError::OtherExperiment {
        dir: dir.to_path_buf(),
        detail,
    };
    match found {
        Some(found) if body(found) != body(identity) => {
            let name = found
                .lines()
                .find_map(|l| l.strip_prefix("name = "))
                .unwrap_or("unnamed");
            Some(other(format!(
                " ({name}; it differs in {})",
                differences(found, identity)
            )))
        }
        Some(_) => None,
        None if dir.join(COMPLETED_MARKER).exists() => {
            Some(other(" (a summary.json without a run record)".into()))
        }
        None => None,
    }
}

/// The files of an output folder that an experiment's run writes, relative to the folder:
/// what its manifest starts with, before a file is written.
pub fn planned_outputs(experiment: &Experiment) -> Vec<String> {
    let mut names: Vec<String> = experiment
        .sweeps
        .iter()
        .map(|s| format!("{}.csv", s.name))
        .collect();
    names.push("report.md".into());
    names.push("summary.json".into());
    let mut figures: Vec<String> = experiment.figures.iter().map(|f| f.name.clone()).collect();
    if experiment.trajectory.is_some() {
        names.push("trajectory.csv".into());
        figures.push(crate::experiments::TRAJECTORY_FIGURE.into());
        if experiment.formation.is_some() {
            names.push("formation_trajectory.csv".into());
            figures.push("formation_trajectory_sy".into());
            figures.push("formation_trajectory_sx".into());
        }
    }
    for f in figures {
        for ext in ["svg", "png", "tex"] {
            names.push(format!("{f}.{ext}"));
        }
    }
    names
}

/// The manifest of `dir`'s record: the files its experiment wrote (relative paths).
fn read_manifest(dir: &Path) -> Vec<String> {
    fs::read_to_string(dir.join(RECORD_DIR).join(MANIFEST))
        .ok()
        .and_then(|text| serde_json::from_str(&text).ok())
        .unwrap_or_default()
}

/// Adds `names` (relative to `dir`) to `dir`'s manifest, which stays sorted and free of
/// repeats. Whoever writes a file into an output folder lists it here first.
pub fn add_to_manifest(dir: &Path, names: &[String]) -> Result<(), OutputError> {
    let mut all = read_manifest(dir);
    let before = all.len();
    all.extend(names.iter().cloned());
    all.sort();
    all.dedup();
    if all.len() == before && before > 0 {
        return Ok(());
    }
    let json = serde_json::to_string_pretty(&all).expect("names serialise");
    write_atomic(&dir.join(RECORD_DIR).join(MANIFEST), json.as_bytes())
}

/// Removes every file `dir`'s manifest lists, with any temporary a killed write left beside
/// it, then the manifest: nothing the manifest does not name is touched. A path that leaves
/// the folder is ignored.
fn remove_listed(dir: &Path) -> Result<(), OutputError> {
    for name in read_manifest(dir) {
        let relative = Path::new(&name);
        if relative.is_absolute()
            || relative
                .components()
                .any(|c| !matches!(c, std::path::Component::Normal(_)))
        {
            continue;
        }
        let path = dir.join(relative);
        remove_file(&path)?;
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
        let prefix = format!(".{stem}.tmp-");
        if let (Some(parent), false) = (path.parent(), stem.is_empty())
            && let Ok(entries) = fs::read_dir(parent)
        {
            for entry in entries.flatten() {
                if entry.file_name().to_string_lossy().starts_with(&prefix) {
                    remove_file(&entry.path())?;
                }
            }
        }
    }
    remove_file(&dir.join(RECORD_DIR).join(MANIFEST))
}

fn remove_file(path: &Path) -> Result<(), OutputError> {
    match fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(OutputError {
            path: path.to_path_buf(),
            source: e,
        }),
        _ => Ok(()),
    }
}

/// What opening a record found.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Opened {
    /// Finished points it holds for this run, verified.
    pub finished: usize,
    /// Point files that failed verification, with the reason: they are computed again.
    pub rejected: Vec<(PathBuf, String)>,
}

/// The record of one run in its output folder, which it holds locked until dropped.
#[derive(Debug)]
pub struct RunRecord {
    dir: PathBuf,
    points: PathBuf,
    experiment: Experiment,
    /// Slots behind the points this run took from the record (calibrations and the runs
    /// beside matched intervals included).
    reused_slots: std::sync::atomic::AtomicU64,
    _lock: FolderLock,
}

impl RunRecord {
    /// Opens (creating if needed) the record of the run identified by `identity` in `dir`,
    /// locked for this process. Refuses, before anything is written, a path that cannot be
    /// a folder, a folder another process holds, and one of another experiment (unless
    /// `Force`); returns the record and what it found.
    pub fn open(
        dir: &Path,
        identity: &str,
        experiment: &Experiment,
        mode: OpenMode,
    ) -> Result<(Self, Opened), RecordError> {
        check_folder(dir)?;
        let record_dir = dir.join(RECORD_DIR);
        let identity_path = record_dir.join(IDENTITY);
        let read_identity = || fs::read_to_string(&identity_path).ok();
        // Refuse before the lock creates anything; then again under it, where nothing can
        // change the folder behind this run's back.
        if mode != OpenMode::Force
            && let Some(e) = refusal(dir, read_identity().as_deref(), identity)
        {
            return Err(e);
        }
        let lock = FolderLock::acquire(dir, LockKind::Exclusive, "a run")?;
        let existing = read_identity();
        if mode != OpenMode::Force
            && let Some(e) = refusal(dir, existing.as_deref(), identity)
        {
            return Err(e);
        }
        let same = existing.as_deref() == Some(identity);
        // Another experiment's or another build's outputs go, so that none stays beside ours.
        if existing.is_some() && !same {
            remove_listed(dir)?;
        }
        // A run afresh drops the points, and a sharded run's units (SPEC 13): they would be
        // another computation's, and a later shard would refuse them.
        let keep = mode == OpenMode::Resume && same;
        for folder in std::iter::once(POINTS).chain(SHARD_FOLDERS) {
            let path = record_dir.join(folder);
            if !keep && path.exists() {
                fs::remove_dir_all(&path).map_err(|source| OutputError {
                    path: path.clone(),
                    source,
                })?;
            }
        }
        let points = record_dir.join(POINTS);
        ensure_dir(&points)?;
        write_atomic(&identity_path, identity.as_bytes())?;
        add_to_manifest(dir, &planned_outputs(experiment))?;
        let record = Self {
            dir: dir.to_path_buf(),
            points,
            experiment: experiment.clone(),
            reused_slots: 0.into(),
            _lock: lock,
        };
        let mut opened = Opened::default();
        for (s, sweep) in experiment.sweeps.iter().enumerate() {
            for p in 0..sweep.points.len() {
                match record.read(s, p) {
                    Ok(Some(_)) => opened.finished += 1,
                    Ok(None) => {}
                    Err(why) => opened.rejected.push((record.path(s, p), why)),
                }
            }
        }
        Ok((record, opened))
    }

    fn path(&self, sweep: usize, point: usize) -> PathBuf {
        self.points.join(format!("{sweep}-{point}.json"))
    }

    /// The slots simulated to make the points this run loaded from the record (what it did
    /// not have to simulate itself).
    pub fn reused_slots(&self) -> u64 {
        self.reused_slots.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Lists files written into the folder beyond the planned outputs in the manifest.
    pub fn record_outputs(&self, written: &[PathBuf]) -> Result<(), OutputError> {
        let names: Vec<String> = written
            .iter()
            .filter_map(|p| p.strip_prefix(&self.dir).ok())
            .map(|p| p.to_string_lossy().into_owned())
            .collect();
        add_to_manifest(&self.dir, &names)
    }

    /// A finished point: `Ok(None)` if its file is missing, `Err` with the reason if the file
    /// is there but fails verification (its checksum, its values, its statistics).
    fn read(&self, sweep: usize, point: usize) -> Result<Option<PointResult>, String> {
        let text = match fs::read_to_string(self.path(sweep, point)) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(format!("unreadable: {e}")),
        };
        let result: PointResult = unseal(&text)?;
        check_point(&self.experiment, sweep, point, &result)?;
        Ok(Some(result))
    }
}

impl PointStore for RunRecord {
    /// A finished point, if recorded and verified; anything else is recomputed.
    fn load(&self, sweep: usize, point: usize) -> Option<PointResult> {
        let result = self.read(sweep, point).ok().flatten()?;
        let slots: u64 = result
            .schemes
            .iter()
            .map(|s| s.slots + s.extra_slots())
            .sum();
        self.reused_slots
            .fetch_add(slots, std::sync::atomic::Ordering::Relaxed);
        Some(result)
    }

    fn store(&self, sweep: usize, point: usize, result: &PointResult) -> Result<(), String> {
        write_atomic(&self.path(sweep, point), seal(result).as_bytes()).map_err(|e| e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::run_point;

    fn small() -> Experiment {
        let mut experiment = Experiment::paper();
        experiment.runs = 3;
        experiment.scenario.horizon = 5.0;
        experiment
    }

    /// A stored point reloads bit for bit (serde_json needs its `float_roundtrip` feature for
    /// that: by default about a third of random doubles come back one ulp off); a record of
    /// another experiment is refused, also on resume, and one of the same experiment by
    /// another build is replaced by a fresh run but never resumed from.
    #[test]
    fn points_round_trip_exactly() {
        let experiment = small();
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("out");
        let (a, a_later, b) = (
            "build 1\nexperiment A",
            "build 2\nexperiment A",
            "build 1\nB",
        );
        let (record, opened) = RunRecord::open(&dir, a, &experiment, OpenMode::Fresh).unwrap();
        assert_eq!(opened, Opened::default());
        let point = run_point(&experiment, 0, 2, &|_: u64| {}).unwrap();
        record.store(0, 2, &point).unwrap();
        assert_eq!(record.load(0, 2), Some(point.clone()));
        assert_eq!(record.load(0, 3), None);
        drop(record);
        let (again, opened) = RunRecord::open(&dir, a, &experiment, OpenMode::Resume).unwrap();
        assert_eq!((opened.finished, again.load(0, 2)), (1, Some(point)));
        drop(again);
        for mode in [OpenMode::Fresh, OpenMode::Resume] {
            assert!(matches!(
                RunRecord::open(&dir, b, &experiment, mode),
                Err(RecordError::OtherExperiment { .. })
            ));
        }
        let (_, opened) = RunRecord::open(&dir, a_later, &experiment, OpenMode::Resume).unwrap();
        assert_eq!(
            opened.finished, 0,
            "another build's points are never resumed from"
        );
        let (_, opened) = RunRecord::open(&dir, a, &experiment, OpenMode::Fresh).unwrap();
        assert_eq!(opened.finished, 0);
        let (_, opened) = RunRecord::open(&dir, b, &experiment, OpenMode::Force).unwrap();
        assert_eq!(opened.finished, 0);
    }

    /// A point file changed in any way — one number, its slots, a value out of range with a
    /// checksum made to match — is rejected with a reason, never loaded.
    #[test]
    fn an_altered_point_is_rejected() {
        let experiment = small();
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("out");
        let (record, _) = RunRecord::open(&dir, "b\ne", &experiment, OpenMode::Fresh).unwrap();
        let point = run_point(&experiment, 0, 1, &|_: u64| {}).unwrap();
        record.store(0, 1, &point).unwrap();
        let path = record.path(0, 1);
        let good = fs::read_to_string(&path).unwrap();
        let reason = |text: &str| {
            fs::write(&path, text).unwrap();
            record.read(0, 1).unwrap_err()
        };
        let mean = format!("\"mean\":{:?}", point.schemes[0].deviation.mean);
        assert!(good.contains(&mean), "{good}");
        assert!(reason(&good.replacen(&mean, "\"mean\":99.0", 1)).contains("checksum"));
        assert!(reason(&good[..good.len() / 2]).contains("not a sealed"));
        // Sealed anew, so that only the values' checks can find what is wrong.
        let resealed = |edit: &dyn Fn(&mut PointResult)| {
            let mut p = point.clone();
            edit(&mut p);
            reason(&seal(&p))
        };
        let r = resealed(&|p| p.schemes[0].realizations[1].slots = 5000);
        assert!(r.contains("5000 slots"), "{r}");
        let r = resealed(&|p| p.schemes[1].realizations[0].mean_deviation = -1.0);
        assert!(r.contains("mean_deviation = -1"), "{r}");
        // JSON has no NaN: serde_json writes null, which no metric reads back as.
        let r = resealed(&|p| p.schemes[1].realizations[0].energy = f64::NAN);
        assert!(r.contains("invalid type: null"), "{r}");
        let r = resealed(&|p| p.schemes[0].deviation.mean = 99.0);
        assert!(r.contains("statistics"), "{r}");
        // The proposed scheme's transmissions give the baseline's interval: one more, and
        // the baseline's runs beside it no longer fit.
        let r = resealed(&|p| p.schemes[0].realizations[2].transmissions += 1);
        assert!(r.contains("reference's realizations do not give"), "{r}");
        let r = resealed(&|p| p.schemes[1].realizations[2].transmissions += 1);
        assert!(r.contains("statistics"), "{r}");
        let r = resealed(&|p| {
            let s = p.schemes[1].sensitivity.as_mut().unwrap();
            s.upper[0].mean_deviation = -2.0;
        });
        assert!(r.contains("mean_deviation = -2"), "{r}");
        let r = resealed(&|p| {
            p.schemes[0].realizations.pop();
        });
        assert!(r.contains("2 realizations"), "{r}");
        fs::write(&path, &good).unwrap();
        assert_eq!(record.read(0, 1), Ok(Some(point)));
    }

    /// `--force` removes exactly the files the earlier experiment listed, and their
    /// leftover temporaries; a file of the user's beside them stays.
    #[test]
    fn force_removes_the_listed_outputs_and_nothing_else() {
        let experiment = small();
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("out");
        let (record, _) = RunRecord::open(&dir, "b\nA", &experiment, OpenMode::Fresh).unwrap();
        for name in [
            "snr_sweep.csv",
            "report.md",
            ".snr_sweep.tmp-1-2.csv",
            "notes.txt",
        ] {
            fs::write(dir.join(name), "x").unwrap();
        }
        record
            .record_outputs(&[dir.join("extra.csv"), tmp.path().join("elsewhere.csv")])
            .unwrap();
        fs::write(dir.join("extra.csv"), "x").unwrap();
        fs::write(tmp.path().join("elsewhere.csv"), "x").unwrap();
        drop(record);
        let mut other = experiment.clone();
        other.sweeps.truncate(1);
        let (_, _) = RunRecord::open(&dir, "b\nB", &other, OpenMode::Force).unwrap();
        let mut left: Vec<String> = fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(left, [".eventmimo", "notes.txt"]);
        assert!(tmp.path().join("elsewhere.csv").exists());
        assert_eq!(read_manifest(&dir), {
            let mut names = planned_outputs(&other);
            names.sort();
            names
        });
    }

    #[test]
    fn a_file_is_not_an_output_folder() {
        let tmp = tempfile::tempdir().unwrap();
        let file = tmp.path().join("f");
        fs::write(&file, "x").unwrap();
        assert!(matches!(
            check_folder(&file),
            Err(RecordError::NotAFolder { .. })
        ));
        let below = file.join("sub/out");
        match check_folder(&below) {
            Err(RecordError::NotAFolder { why, .. }) => assert!(why.contains("is a file"), "{why}"),
            other => panic!("{other:?}"),
        }
        check_folder(&tmp.path().join("new/out")).unwrap();
        check_folder(Path::new("relative-new-folder")).unwrap();
        assert!(!tmp.path().join("new").exists());
    }

    /// A point file that is there but cannot be read (here, bytes that are no UTF-8) is
    /// rejected with the reason, as a damaged one is: only a missing file is "not yet run".
    #[test]
    fn an_unreadable_point_is_rejected_not_taken_for_missing() {
        let experiment = small();
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("out");
        let (record, _) = RunRecord::open(&dir, "b\ne", &experiment, OpenMode::Fresh).unwrap();
        fs::write(record.path(0, 1), [0xff, 0xfe, 0x00, 0x80]).unwrap();
        let why = record.read(0, 1).unwrap_err();
        assert!(why.starts_with("unreadable"), "{why}");
        assert_eq!(record.read(0, 2), Ok(None));
        drop(record);
        let (_, opened) = RunRecord::open(&dir, "b\ne", &experiment, OpenMode::Resume).unwrap();
        assert_eq!(opened.finished, 0);
        assert_eq!(opened.rejected.len(), 1, "{:?}", opened.rejected);
        assert!(opened.rejected[0].0.ends_with("points/0-1.json"));
    }

    /// Opening the record of the same experiment by the same build keeps the outputs its
    /// manifest lists, fresh or resumed (the run writes them over); another build's or
    /// another experiment's (forced) are removed first.
    #[test]
    fn the_same_experiments_outputs_stay_until_written_over() {
        let experiment = small();
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("out");
        let csv = dir.join("snr_sweep.csv");
        let (record, _) = RunRecord::open(&dir, "b\ne", &experiment, OpenMode::Fresh).unwrap();
        fs::write(&csv, "x").unwrap();
        drop(record);
        for mode in [OpenMode::Resume, OpenMode::Fresh, OpenMode::Force] {
            let (record, _) = RunRecord::open(&dir, "b\ne", &experiment, mode).unwrap();
            assert!(csv.exists(), "{mode:?}");
            drop(record);
        }
        let (record, _) = RunRecord::open(&dir, "c\ne", &experiment, OpenMode::Resume).unwrap();
        assert!(!csv.exists(), "another build's outputs go");
        fs::write(&csv, "x").unwrap();
        drop(record);
        let (_, _) = RunRecord::open(&dir, "c\nf", &experiment, OpenMode::Force).unwrap();
        assert!(!csv.exists(), "another experiment's outputs go");
    }

    /// A path whose status cannot be read for another reason than its absence (here, a
    /// symbolic link that points at itself) is refused with that reason, not walked past
    /// to a folder above it.
    #[cfg(unix)]
    #[test]
    fn a_path_that_cannot_be_examined_is_not_an_output_folder() {
        let tmp = tempfile::tempdir().unwrap();
        let looped = tmp.path().join("loop");
        std::os::unix::fs::symlink(&looped, &looped).unwrap();
        for dir in [looped.clone(), looped.join("out")] {
            match check_folder(&dir) {
                Err(RecordError::NotAFolder { why, .. }) => {
                    assert!(why.contains("symbolic links"), "{}: {why}", dir.display())
                }
                other => panic!("{}: {other:?}", dir.display()),
            }
        }
    }

    /// `--force` removes only what lies inside the folder: a manifest entry that climbs out
    /// of it (`..`) or is absolute is passed over, and a listed output that cannot be removed
    /// (here, a folder where a file was listed) fails the opening, naming it, rather than
    /// staying beside the new run's outputs.
    #[test]
    fn force_removes_nothing_outside_the_folder_and_fails_on_what_it_cannot_remove() {
        let experiment = small();
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("out");
        let (record, _) = RunRecord::open(&dir, "b\nA", &experiment, OpenMode::Fresh).unwrap();
        let outside = tmp.path().join("outside.csv");
        let absolute = tmp.path().join("absolute.csv");
        fs::create_dir_all(dir.join("sub")).unwrap();
        for f in [&outside, &absolute] {
            fs::write(f, "x").unwrap();
        }
        let names = [
            "../outside.csv".to_string(),
            "sub/../../outside.csv".to_string(),
            absolute.display().to_string(),
        ];
        add_to_manifest(&dir, &names).unwrap();
        drop(record);
        let (record, _) = RunRecord::open(&dir, "b\nB", &experiment, OpenMode::Force).unwrap();
        assert!(outside.exists() && absolute.exists());
        drop(record);
        fs::create_dir_all(dir.join("report.md")).unwrap();
        match RunRecord::open(&dir, "b\nC", &experiment, OpenMode::Force) {
            Err(RecordError::Io(e)) => assert!(e.path.ends_with("out/report.md"), "{e}"),
            other => panic!("{other:?}"),
        }
    }
}
