//! The build's identity: a SHA-256 of every source that decides a number (`src/`, the
//! embedded paper experiment, the manifest and the lock file), so that the run record and the
//! unit files of a sharded run tell two builds apart even when the version is the same — a
//! shard resubmitted with a rebuilt binary must not be merged with the others' units.

use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            files(&path, out);
        } else {
            out.push(path);
        }
    }
}

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let mut sources = Vec::new();
    files(&root.join("src"), &mut sources);
    for extra in [
        "Cargo.toml",
        "Cargo.lock",
        "experiments/paper.toml",
        "data/paper_reference.toml",
    ] {
        sources.push(root.join(extra));
    }
    sources.sort();
    let mut hash = Sha256::new();
    for path in &sources {
        let relative = path.strip_prefix(&root).unwrap_or(path);
        hash.update(relative.to_string_lossy().as_bytes());
        hash.update([0]);
        hash.update(std::fs::read(path).unwrap_or_default());
        hash.update([0]);
    }
    let digest: String = hash.finalize()[..6]
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    println!("cargo:rustc-env=EVENTMIMO_SOURCE_HASH={digest}");
    println!("cargo:rerun-if-changed=src");
    println!("cargo:rerun-if-changed=Cargo.toml");
    println!("cargo:rerun-if-changed=Cargo.lock");
    println!("cargo:rerun-if-changed=experiments/paper.toml");
    println!("cargo:rerun-if-changed=data/paper_reference.toml");
}
