//! The run record: what a run has finished, kept in its output folder, so that an
//! interrupted run resumes where it stopped and a folder holding another experiment's
//! results is not overwritten by accident.
//!
//! ```text
//! DIR/.eventmimo/experiment.toml    the experiment as run, with eventmimo's build: its identity
//! DIR/.eventmimo/points/S-P.json    sweep S, point P: every realization's metrics, written atomically
//! ```
//!
//! A point's file holds each realization's metrics in shortest round-trip form, so a
//! resumed run rebuilds bit for bit the statistics an uninterrupted one computes.

use super::{OutputError, ensure_dir, write_atomic};
use crate::experiments::{Experiment, PointResult, PointStore};
use std::fs;
use std::path::{Path, PathBuf};
use thiserror::Error;

const RECORD_DIR: &str = ".eventmimo";
const IDENTITY: &str = "experiment.toml";
const POINTS: &str = "points";
/// A completed run's summary: its presence without a record marks results of unknown origin.
const COMPLETED_MARKER: &str = "summary.json";

/// How to treat an output folder that already holds results.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OpenMode {
    /// Start afresh; refuse a folder that holds another experiment's results.
    Fresh,
    /// Keep the finished points of the same experiment and compute only the missing ones.
    Resume,
    /// Start afresh even over another experiment's results.
    Force,
}

/// Why an output folder cannot take this run.
#[derive(Debug, Error)]
pub enum RecordError {
    /// The folder holds results of another experiment (or of unknown origin).
    #[error(
        "{} holds the results of another experiment{}; choose another --out, or pass --force to replace them",
        dir.display(),
        detail
    )]
    OtherExperiment {
        /// The folder.
        dir: PathBuf,
        /// What was found.
        detail: String,
    },
    /// Reading or writing the record failed.
    #[error(transparent)]
    Io(#[from] OutputError),
}

/// The record of one run in its output folder.
#[derive(Debug)]
pub struct RunRecord {
    points: PathBuf,
    expected: Vec<Vec<crate::experiments::Point>>,
    schemes: Vec<String>,
    runs: u64,
    /// Slots behind the points this run took from the record (calibrations included).
    reused_slots: std::sync::atomic::AtomicU64,
}

impl RunRecord {
    /// Opens (creating if needed) the record of the run identified by `identity` in `dir`;
    /// returns it and the number of finished points it holds for this run.
    pub fn open(
        dir: &Path,
        identity: &str,
        experiment: &Experiment,
        mode: OpenMode,
    ) -> Result<(Self, usize), RecordError> {
        let record_dir = dir.join(RECORD_DIR);
        let identity_path = record_dir.join(IDENTITY);
        let points = record_dir.join(POINTS);
        let existing = fs::read_to_string(&identity_path).ok();
        let same = existing.as_deref() == Some(identity);
        // The first line names the build: results of the same experiment by another build
        // are replaced by a fresh run (after `git pull`, `reproduce` just runs), but never
        // resumed from.
        let body = |text: &str| {
            text.split_once('\n')
                .map_or("", |(_, rest)| rest)
                .to_string()
        };
        let same_experiment = existing.as_deref().map(body) == Some(body(identity));
        if mode == OpenMode::Fresh {
            if let Some(found) = &existing
                && !same_experiment
            {
                let name = found
                    .lines()
                    .find_map(|l| l.strip_prefix("name = "))
                    .unwrap_or("unnamed")
                    .to_string();
                return Err(RecordError::OtherExperiment {
                    dir: dir.to_path_buf(),
                    detail: format!(" ({name}, or another version or number of realizations)"),
                });
            }
            if existing.is_none() && dir.join(COMPLETED_MARKER).exists() {
                return Err(RecordError::OtherExperiment {
                    dir: dir.to_path_buf(),
                    detail: " (a summary.json without a run record)".into(),
                });
            }
        }
        let keep = mode == OpenMode::Resume && same;
        // A run afresh also drops a sharded run's units (SPEC 13): they would be another
        // computation's, and a later shard would refuse them.
        for folder in [POINTS, "units", "totals"] {
            let path = record_dir.join(folder);
            if !keep && path.exists() {
                fs::remove_dir_all(&path).map_err(|source| OutputError {
                    path: path.clone(),
                    source,
                })?;
            }
        }
        ensure_dir(&points)?;
        write_atomic(&identity_path, identity.as_bytes())?;
        let record = Self {
            points,
            expected: experiment.sweeps.iter().map(|s| s.points.clone()).collect(),
            schemes: experiment.schemes.iter().map(|s| s.name.clone()).collect(),
            runs: experiment.runs,
            reused_slots: 0.into(),
        };
        let finished = (0..record.expected.len())
            .flat_map(|s| (0..record.expected[s].len()).map(move |p| (s, p)))
            .filter(|&(s, p)| record.read(s, p).is_some())
            .count();
        Ok((record, finished))
    }

    fn path(&self, sweep: usize, point: usize) -> PathBuf {
        self.points.join(format!("{sweep}-{point}.json"))
    }

    /// The slots simulated to make the points this run loaded from the record (what it did
    /// not have to simulate itself).
    pub fn reused_slots(&self) -> u64 {
        self.reused_slots.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// A finished point, if its file exists, parses and matches this run (its point, schemes
    /// and number of realizations).
    fn read(&self, sweep: usize, point: usize) -> Option<PointResult> {
        let text = fs::read_to_string(self.path(sweep, point)).ok()?;
        let result: PointResult = serde_json::from_str(&text).ok()?;
        let expected = self.expected.get(sweep)?.get(point)?;
        let fits = result.point == *expected
            && result.schemes.len() == self.schemes.len()
            && result.schemes.iter().zip(&self.schemes).all(|(s, name)| {
                &s.scheme == name && s.runs == self.runs && s.realizations.len() as u64 == self.runs
            });
        fits.then_some(result)
    }
}

impl PointStore for RunRecord {
    /// A finished point, if recorded and matching this run; anything else is recomputed.
    fn load(&self, sweep: usize, point: usize) -> Option<PointResult> {
        let result = self.read(sweep, point)?;
        let slots: u64 = result
            .schemes
            .iter()
            .map(|s| s.slots + s.calibration.as_ref().map_or(0, |c| c.search_slots))
            .sum();
        self.reused_slots
            .fetch_add(slots, std::sync::atomic::Ordering::Relaxed);
        Some(result)
    }

    fn store(&self, sweep: usize, point: usize, result: &PointResult) -> Result<(), String> {
        let json = serde_json::to_string(result).map_err(|e| e.to_string())?;
        write_atomic(&self.path(sweep, point), json.as_bytes()).map_err(|e| e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::run_point;

    /// A stored point reloads bit for bit (serde_json needs its `float_roundtrip` feature for
    /// that: by default about a third of random doubles come back one ulp off); a record of
    /// another experiment is refused, and one of the same experiment by another build is
    /// replaced by a fresh run but never resumed from.
    #[test]
    fn points_round_trip_exactly() {
        let mut experiment = Experiment::paper();
        experiment.runs = 3;
        experiment.scenario.horizon = 5.0;
        let dir = std::env::temp_dir().join(format!("eventmimo-record-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        let (a, a_later, b) = (
            "build 1\nexperiment A",
            "build 2\nexperiment A",
            "build 1\nB",
        );
        let (record, finished) = RunRecord::open(&dir, a, &experiment, OpenMode::Fresh).unwrap();
        assert_eq!(finished, 0);
        let point = run_point(&experiment, 0, 2, &|_: u64| {}).unwrap();
        record.store(0, 2, &point).unwrap();
        assert_eq!(record.load(0, 2), Some(point.clone()));
        assert_eq!(record.load(0, 3), None);
        let (again, finished) = RunRecord::open(&dir, a, &experiment, OpenMode::Resume).unwrap();
        assert_eq!((finished, again.load(0, 2)), (1, Some(point)));
        assert!(matches!(
            RunRecord::open(&dir, b, &experiment, OpenMode::Fresh),
            Err(RecordError::OtherExperiment { .. })
        ));
        let (_, finished) = RunRecord::open(&dir, a_later, &experiment, OpenMode::Resume).unwrap();
        assert_eq!(finished, 0, "another build's points are never resumed from");
        let (_, finished) = RunRecord::open(&dir, a, &experiment, OpenMode::Fresh).unwrap();
        assert_eq!(finished, 0);
        let (_, finished) = RunRecord::open(&dir, b, &experiment, OpenMode::Force).unwrap();
        assert_eq!(finished, 0);
        fs::remove_dir_all(&dir).unwrap();
    }
}
