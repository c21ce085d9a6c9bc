//! Slurm scripts for a sharded experiment (SPEC 13): one array job per stage, the second
//! `--dependency=afterok` on the first, and a merge job after both; Slurm schedules, nothing
//! home-made does.
//!
//! ```text
//! DIR/slurm/stage1.sbatch   array 1..N:  eventmimo run FILE --out DIR --shard $ID/N --stage 1
//! DIR/slurm/stage2.sbatch   array 1..N:  … --stage 2              (afterok: stage 1)
//! DIR/slurm/merge.sbatch    eventmimo merge DIR                    (afterok: stage 2)
//! DIR/slurm/submit.sh       sbatch the three in order, print their ids
//! ```
//!
//! Every path is absolute, so a script runs from any directory on any node that sees the
//! same file system. Stage 2 and the merge are cancelled when a task they wait for fails
//! (`--kill-on-invalid-dep`), so nothing is left pending forever. Running `submit.sh` again
//! resubmits everything, and every shard skips the units already written: only the failed
//! work runs again (`resubmit.sh K…` does it for stage-1 tasks K… alone). Logs are named by
//! job and task (`%A_%a`), so a resubmission keeps the failed task's log.

use super::ClusterError;
use crate::experiments::Experiment;
use crate::experiments::units::all_units;
use crate::output::record::add_to_manifest;
use crate::output::{ensure_dir, write_atomic};
use std::path::{Path, PathBuf};
use std::process::Command;

/// What the array jobs ask of Slurm.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SlurmOptions {
    /// Shards (array tasks) per stage, at least 1.
    pub shards: usize,
    /// `--partition`, if any.
    pub partition: Option<String>,
    /// `--time` per task, if any (Slurm's formats, e.g. `30`, `1:00:00`, `1-12:00:00`).
    pub time: Option<String>,
    /// CPUs per task; each shard runs that many threads.
    pub cpus_per_task: usize,
    /// A `--runs` override, if any.
    pub runs: Option<u64>,
}

/// Slurm's default `MaxArraySize` (slurm.conf): array task indices run up to one less.
pub const DEFAULT_MAX_ARRAY_SIZE: usize = 1001;

/// How the shards share each stage's units, a line per stage: how many array tasks have
/// work, since tasks beyond the stage's units start and end at once.
pub fn plan(experiment: &Experiment, shards: usize) -> Vec<String> {
    let units = all_units(experiment);
    [1u8, 2]
        .into_iter()
        .map(|stage| {
            let count = units.iter().filter(|u| u.stage == stage).count();
            let busy = count.min(shards);
            let idle = if busy < shards {
                format!("; tasks {}–{shards} have none", busy + 1)
            } else {
                String::new()
            };
            match busy {
                0 => format!("stage {stage}: no units; its {shards} tasks have no work"),
                1 => format!("stage {stage}: {count} units, all in task 1{idle}"),
                _ => format!("stage {stage}: {count} units over tasks 1–{busy}{idle}"),
            }
        })
        .collect()
}

/// A warning when `--shards` asks for more array tasks than Slurm's default
/// [`DEFAULT_MAX_ARRAY_SIZE`] allows.
pub fn array_size_warning(shards: usize) -> Option<String> {
    (shards >= DEFAULT_MAX_ARRAY_SIZE).then(|| {
        format!(
            "--shards {shards} writes --array=1-{shards}, beyond Slurm's default MaxArraySize \
             of {DEFAULT_MAX_ARRAY_SIZE} (task indices up to {}): sbatch refuses it unless the \
             cluster's slurm.conf sets MaxArraySize above {shards}",
            DEFAULT_MAX_ARRAY_SIZE - 1
        )
    })
}

/// A value in single quotes for the shell.
fn quote(text: &str) -> String {
    format!("'{}'", text.replace('\'', r"'\''"))
}

fn check_option(name: &str, value: &Option<String>) -> Result<(), ClusterError> {
    if let Some(v) = value
        && (v.is_empty()
            || !v
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "_-:.,".contains(c)))
    {
        return Err(ClusterError::Input(format!(
            "--{name}: \"{v}\" is not a Slurm {name} (letters, digits, '_', '-', ':', '.', ',')"
        )));
    }
    Ok(())
}

/// What each job of the scripts runs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Runner {
    /// `eventmimo run FILE --shard …` and `eventmimo merge DIR`.
    Cli {
        /// The eventmimo binary.
        binary: PathBuf,
        /// The experiment file.
        file: PathBuf,
    },
    /// A Python script of one's own (issue 26), run as it is by every job with
    /// `EVENTMIMO_SLURM_ROLE` set to `shard` (an array task: it calls
    /// `exp.run(out=DIR, shard="slurm")`) or `merge` (it calls `eventmimo.merge(DIR, exp)`).
    Python {
        /// The interpreter (the one the script was started with).
        python: PathBuf,
        /// The script.
        script: PathBuf,
        /// Its arguments, the same for every job.
        args: Vec<String>,
    },
}

/// The environment variable that tells a Python script its part in a Slurm run
/// ([`Runner::Python`]).
pub const ROLE: &str = "EVENTMIMO_SLURM_ROLE";

/// The scripts' contents: `(file name, text)` for the three jobs and the submitter.
pub fn scripts(
    binary: &Path,
    file: &Path,
    dir: &Path,
    name: &str,
    options: &SlurmOptions,
) -> Result<Vec<(&'static str, String)>, ClusterError> {
    let runner = Runner::Cli {
        binary: binary.into(),
        file: file.into(),
    };
    scripts_for(&runner, dir, name, options)
}

/// [`scripts`] for any [`Runner`].
pub fn scripts_for(
    runner: &Runner,
    dir: &Path,
    name: &str,
    options: &SlurmOptions,
) -> Result<Vec<(&'static str, String)>, ClusterError> {
    if options.shards == 0 || options.shards > 100_000 {
        return Err(ClusterError::Input(format!(
            "--shards: must be between 1 and 100000, got {}",
            options.shards
        )));
    }
    if options.cpus_per_task == 0 || options.cpus_per_task > 4096 {
        return Err(ClusterError::Input(format!(
            "--cpus-per-task: must be between 1 and 4096, got {}",
            options.cpus_per_task
        )));
    }
    check_option("partition", &options.partition)?;
    check_option("time", &options.time)?;
    // `#SBATCH --output=` takes the path unquoted, and Slurm expands `%` in it.
    let shown = dir.display().to_string();
    if shown
        .chars()
        .any(|c| c.is_whitespace() || c.is_control() || "%#'\"\\$`".contains(c))
    {
        return Err(ClusterError::Input(format!(
            "--out: \"{shown}\" holds a space, a quote or one of % # $ `, which an #SBATCH \
             line cannot hold; choose another folder"
        )));
    }
    let logs = dir.join("slurm").join("logs");
    // The experiment's name, as a job name and in a comment: one line of safe characters.
    let name: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "_-.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    let out = quote(&dir.display().to_string());
    let runs = options
        .runs
        .map(|r| format!(" --runs {r}"))
        .unwrap_or_default();
    let shown = |p: &Path| quote(&p.display().to_string());
    // Stage k's command, and the merge's.
    let (stage_command, merge_command): (Box<dyn Fn(u8) -> String>, String) = match runner {
        Runner::Cli { binary, file } => {
            let (binary, file) = (shown(binary), shown(file));
            let shards = options.shards;
            let merge = format!("exec {binary} merge {out}\n");
            (
                Box::new(move |k| {
                    format!(
                        "exec {binary} run {file} --out {out}{runs} --shard \"$SLURM_ARRAY_TASK_ID/{shards}\" \
                         --stage {k} --threads \"${{SLURM_CPUS_PER_TASK:-1}}\"\n"
                    )
                }),
                merge,
            )
        }
        Runner::Python {
            python,
            script,
            args,
        } => {
            let (python, mut script) = (shown(python), shown(script));
            for a in args {
                script = format!("{script} {}", quote(a));
            }
            let merge = format!("{ROLE}=merge exec {python} {script}\n");
            // Each array task runs both stages of its shard; stage 2's units whose points
            // wait for other tasks' stage 1 are finished by the stage-2 array.
            (
                Box::new(move |_| format!("{ROLE}=shard exec {python} {script}\n")),
                merge,
            )
        }
    };
    let header = |job: &str, array: bool| {
        let mut h = format!(
            "#!/bin/bash\n# eventmimo: {job} of experiment \"{name}\" (written by `eventmimo slurm`).\n\
             #SBATCH --job-name=eventmimo-{name}-{job}\n#SBATCH --cpus-per-task={}\n",
            if array { options.cpus_per_task } else { 1 }
        );
        if array {
            h += &format!(
                "#SBATCH --array=1-{}\n#SBATCH --output={}/{job}-%A_%a.out\n",
                options.shards,
                logs.display()
            );
        } else {
            h += &format!("#SBATCH --output={}/{job}-%j.out\n", logs.display());
        }
        if let Some(p) = &options.partition {
            h += &format!("#SBATCH --partition={p}\n");
        }
        if let Some(t) = &options.time {
            h += &format!("#SBATCH --time={t}\n");
        }
        if job != "stage1" {
            // Cancelled, not pending forever, when a task it waits for failed.
            h += "#SBATCH --kill-on-invalid-dep=yes\n";
        }
        h + "set -euo pipefail\n"
    };
    let stage = |k: u8| format!("{}{}", header(&format!("stage{k}"), true), stage_command(k));
    let merge = format!("{}{merge_command}", header("merge", false));
    let submit = "#!/usr/bin/env bash\n\
        # Submits stage 1, stage 2 after it (afterok) and the merge after that; prints the ids.\n\
        # Run again after a failure: every shard skips the units already written.\n\
        set -euo pipefail\n\
        cd \"$(dirname \"$0\")\"\n\
        one=$(sbatch --parsable stage1.sbatch); one=${one%%;*}\n\
        two=$(sbatch --parsable --dependency=afterok:$one stage2.sbatch); two=${two%%;*}\n\
        three=$(sbatch --parsable --dependency=afterok:$two merge.sbatch); three=${three%%;*}\n\
        echo \"stage 1: $one  stage 2: $two  merge: $three\"\n"
        .to_string();
    let resubmit = "#!/usr/bin/env bash\n\
        # Resubmits stage-1 tasks K… (e.g. `resubmit.sh 3 7`), then all of stage 2 and the\n\
        # merge after them: shards skip the units already written.\n\
        set -euo pipefail\n\
        [ $# -ge 1 ] || { echo \"usage: $0 TASK…\" >&2; exit 2; }\n\
        cd \"$(dirname \"$0\")\"\n\
        tasks=$(IFS=,; echo \"$*\")\n\
        one=$(sbatch --parsable --array=\"$tasks\" stage1.sbatch); one=${one%%;*}\n\
        two=$(sbatch --parsable --dependency=afterok:$one stage2.sbatch); two=${two%%;*}\n\
        three=$(sbatch --parsable --dependency=afterok:$two merge.sbatch); three=${three%%;*}\n\
        echo \"stage 1: $one  stage 2: $two  merge: $three\"\n"
        .to_string();
    Ok(vec![
        ("stage1.sbatch", stage(1)),
        ("stage2.sbatch", stage(2)),
        ("merge.sbatch", merge),
        ("submit.sh", submit),
        ("resubmit.sh", resubmit),
    ])
}

/// Writes the scripts into `DIR/slurm/` (and the log folder Slurm writes into), each
/// atomically and executable, after listing them in the folder's manifest (so that
/// `--force` of another experiment removes them); returns their paths.
pub fn write_scripts(
    dir: &Path,
    scripts: &[(&'static str, String)],
) -> Result<Vec<PathBuf>, ClusterError> {
    let folder = dir.join("slurm");
    let names: Vec<String> = scripts
        .iter()
        .map(|(name, _)| format!("slurm/{name}"))
        .collect();
    add_to_manifest(dir, &names)?;
    ensure_dir(&folder.join("logs"))?;
    let mut written = Vec::new();
    for (name, text) in scripts {
        let path = folder.join(name);
        write_atomic(&path, text.as_bytes())?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let _ = std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755));
        }
        written.push(path);
    }
    Ok(written)
}

/// Submits the three jobs with `sbatch`, each after the last (`afterok`); returns the ids.
/// If one fails, the error lists the jobs already submitted.
pub fn submit(dir: &Path) -> Result<[String; 3], ClusterError> {
    let folder = dir.join("slurm");
    let mut submitted: Vec<String> = Vec::new();
    let mut sbatch = |script: &str, after: Option<&str>| -> Result<String, ClusterError> {
        let fail = |why: String, submitted: &[String]| {
            ClusterError::Slurm(if submitted.is_empty() {
                why
            } else {
                format!(
                    "{why} (already submitted: job {}; cancel with scancel)",
                    submitted.join(", job ")
                )
            })
        };
        let mut command = Command::new("sbatch");
        command.arg("--parsable");
        if let Some(id) = after {
            command.arg(format!("--dependency=afterok:{id}"));
        }
        let out = command
            .arg(folder.join(script))
            .output()
            .map_err(|e| fail(format!("cannot run sbatch: {e}"), &submitted))?;
        if !out.status.success() {
            return Err(fail(
                format!(
                    "sbatch {script} failed: {}",
                    String::from_utf8_lossy(&out.stderr).trim()
                ),
                &submitted,
            ));
        }
        let text = String::from_utf8_lossy(&out.stdout);
        let id = text.trim().split(';').next().unwrap_or("").to_string();
        if id.is_empty() {
            return Err(fail(
                format!("sbatch {script} printed no job id"),
                &submitted,
            ));
        }
        submitted.push(id.clone());
        Ok(id)
    };
    let one = sbatch("stage1.sbatch", None)?;
    let two = sbatch("stage2.sbatch", Some(&one))?;
    let three = sbatch("merge.sbatch", Some(&two))?;
    Ok([one, two, three])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scripts_chain_the_stages_and_quote_paths() {
        let options = SlurmOptions {
            shards: 4,
            partition: Some("debug".into()),
            time: Some("1:00:00".into()),
            cpus_per_task: 2,
            runs: Some(8),
        };
        let s = scripts(
            Path::new("/opt/bin/eventmimo"),
            Path::new("/data/it's.toml"),
            Path::new("/scratch/out"),
            "paper",
            &options,
        )
        .unwrap();
        let text = |name: &str| s.iter().find(|(n, _)| *n == name).unwrap().1.clone();
        let one = text("stage1.sbatch");
        for needle in [
            "#SBATCH --array=1-4",
            "#SBATCH --cpus-per-task=2",
            "#SBATCH --partition=debug",
            "#SBATCH --time=1:00:00",
            "--shard \"$SLURM_ARRAY_TASK_ID/4\" --stage 1",
            "--threads \"${SLURM_CPUS_PER_TASK:-1}\"",
            "'/data/it'\\''s.toml'",
            "--runs 8",
        ] {
            assert!(one.contains(needle), "missing {needle} in\n{one}");
        }
        assert!(one.contains("#SBATCH --output=/scratch/out/slurm/logs/stage1-%A_%a.out"));
        assert!(
            !one.contains("kill-on-invalid-dep"),
            "stage 1 waits for nothing"
        );
        for later in ["stage2.sbatch", "merge.sbatch"] {
            assert!(
                text(later).contains("#SBATCH --kill-on-invalid-dep=yes"),
                "{later}"
            );
        }
        assert!(text("stage2.sbatch").contains("--stage 2"));
        let resubmit = text("resubmit.sh");
        assert!(resubmit.contains("--array=\"$tasks\" stage1.sbatch"));
        assert!(resubmit.contains("--dependency=afterok:$one stage2.sbatch"));
        // A folder an #SBATCH line cannot hold is refused, and the name made safe.
        for bad in ["/scratch/my out", "/scratch/100%", "/scratch/a#b"] {
            let refused = scripts(
                Path::new("/b"),
                Path::new("/f"),
                Path::new(bad),
                "x",
                &options,
            );
            assert!(refused.unwrap_err().to_string().contains("--out"), "{bad}");
        }
        let odd = scripts(
            Path::new("/b"),
            Path::new("/f"),
            Path::new("/d"),
            "a b\n#SBATCH x",
            &options,
        )
        .unwrap();
        assert!(
            odd[0]
                .1
                .contains("--job-name=eventmimo-a_b__SBATCH_x-stage1\n")
        );
        assert_eq!(
            odd[0].1.matches("#SBATCH").count(),
            one.matches("#SBATCH").count()
        );
        assert!(text("merge.sbatch").contains("merge '/scratch/out'"));
        let submit = text("submit.sh");
        assert!(submit.contains("--dependency=afterok:$one stage2.sbatch"));
        assert!(submit.contains("--dependency=afterok:$two merge.sbatch"));
        let bad = SlurmOptions {
            partition: Some("a b".into()),
            ..options
        };
        assert!(scripts(Path::new("/b"), Path::new("/f"), Path::new("/d"), "x", &bad).is_err());
    }
}
