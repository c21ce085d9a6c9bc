//! The output folder's lock: one writer at a time, so that a folder holds one experiment,
//! whole.
//!
//! ```text
//! DIR/.eventmimo/lock    an advisory lock (flock): exclusive for a run, a merge or a write
//!                        of results; shared by the shards of one sharded run
//! ```
//!
//! The operating system releases the lock when its holder dies, SIGKILL included, so a lock
//! left by a dead process never blocks. The file's text names the holder, for the message
//! of the run it turns away; it says nothing about whether the lock is held.

use super::OutputError;
use std::fs::{File, OpenOptions, TryLockError};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The record folder inside an output folder.
pub(crate) const RECORD_DIR: &str = ".eventmimo";
const LOCK: &str = "lock";

/// How a folder is held.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LockKind {
    /// Alone: a run, a merge, a write of results.
    Exclusive,
    /// Beside other shards of a sharded run, but never beside an exclusive holder.
    Shared,
}

/// Why a folder could not be locked.
#[derive(Debug, Error)]
pub enum LockError {
    /// Another process holds it.
    #[error("{} is in use by another eventmimo process ({holder}); wait for it to end", dir.display())]
    Busy {
        /// The output folder.
        dir: PathBuf,
        /// Who holds it, as its lock file says (`pid 1234, a run`).
        holder: String,
    },
    /// The lock file could not be created or locked.
    #[error(transparent)]
    Io(#[from] OutputError),
}

/// A held lock on an output folder; released when dropped (or when the process ends).
#[derive(Debug)]
pub struct FolderLock {
    // Holding the open file holds the lock.
    _file: File,
}

impl FolderLock {
    /// Locks `dir` (created if missing, with its record folder) as `kind`; `what` names the
    /// holder's work in the message a refused process prints (`a run`, `shard 2/4`).
    pub fn acquire(dir: &Path, kind: LockKind, what: &str) -> Result<Self, LockError> {
        let record = dir.join(RECORD_DIR);
        super::ensure_dir(&record)?;
        let path = record.join(LOCK);
        let at = |source| OutputError {
            path: path.clone(),
            source,
        };
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(at)?;
        let locked = match kind {
            LockKind::Exclusive => file.try_lock(),
            LockKind::Shared => file.try_lock_shared(),
        };
        match locked {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let holder = std::fs::read_to_string(&path).unwrap_or_default();
                let holder = holder.trim();
                return Err(LockError::Busy {
                    dir: dir.to_path_buf(),
                    holder: if holder.is_empty() {
                        "its pid unknown".into()
                    } else {
                        holder.to_string()
                    },
                });
            }
            Err(TryLockError::Error(e)) => return Err(at(e).into()),
        }
        // Shared holders take turns writing their name; any one of them names the group.
        let name = format!("pid {}, {what}", std::process::id());
        let _ = file
            .set_len(0)
            .and_then(|()| file.write_all(name.as_bytes()));
        Ok(Self { _file: file })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Within one process each `open` is its own open file description, so flock treats two
    /// of them as two holders: the same rules as between processes.
    #[test]
    fn exclusive_excludes_everyone_and_shared_only_exclusive() {
        let dir = tempfile::tempdir().unwrap();
        let first = FolderLock::acquire(dir.path(), LockKind::Exclusive, "a run").unwrap();
        match FolderLock::acquire(dir.path(), LockKind::Exclusive, "another run") {
            Err(LockError::Busy { holder, .. }) => {
                assert_eq!(holder, format!("pid {}, a run", std::process::id()));
            }
            other => panic!("{other:?}"),
        }
        assert!(FolderLock::acquire(dir.path(), LockKind::Shared, "shard 1/2").is_err());
        drop(first);
        let a = FolderLock::acquire(dir.path(), LockKind::Shared, "shard 1/2").unwrap();
        let b = FolderLock::acquire(dir.path(), LockKind::Shared, "shard 2/2").unwrap();
        assert!(FolderLock::acquire(dir.path(), LockKind::Exclusive, "a merge").is_err());
        drop((a, b));
        FolderLock::acquire(dir.path(), LockKind::Exclusive, "a merge").unwrap();
    }
}
