//! Nothing is lost (issue "Robustness"): a sweep killed with SIGKILL resumes with only the
//! missing points and ends byte-identical to an uninterrupted run; a folder holding another
//! experiment's results is refused unless --force; a failure during a run names the
//! realization, writes no result file, and its replay command reproduces it.

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn eventmimo(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_eventmimo"))
        .args(args)
        .output()
        .unwrap()
}

/// An experiment of many short points, so that a kill lands in the middle of the sweep.
fn many_points(name: &str, points: usize) -> String {
    let snrs: Vec<String> = (0..points)
        .map(|i| format!("{}", -5.0 + 35.0 * i as f64 / points as f64))
        .collect();
    format!(
        r#"name = "{name}"
runs = 20
seed = 7
[[scheme]]
name = "proposed"
trigger = "event"
precoder = "lyapunov_drift"
[[scheme]]
name = "baseline"
trigger = "periodic"
precoder = "water_filling"
interval = "proposed"
[[sweep]]
name = "snr"
snr_db = [{}]
l_max = 1.0
[[sweep]]
name = "lmax"
snr_db = 15.0
l_max = [0.5, 1.0, 2.0]
"#,
        snrs.join(", ")
    )
}

/// Finished points: `S-P.json` files (temporaries are hidden: `.S-P.tmp-PID.json`).
fn recorded(dir: &Path) -> usize {
    std::fs::read_dir(dir.join(".eventmimo/points"))
        .map(|d| {
            d.filter(|e| {
                !e.as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .starts_with('.')
            })
            .count()
        })
        .unwrap_or(0)
}

#[test]
fn a_killed_sweep_resumes_to_the_same_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("many.toml");
    let total = 120 + 3;
    std::fs::write(&file, many_points("many", 120)).unwrap();
    let (killed, clean) = (tmp.path().join("killed"), tmp.path().join("clean"));

    let mut child = Command::new(env!("CARGO_BIN_EXE_eventmimo"))
        .args([
            "run",
            file.to_str().unwrap(),
            "--out",
            killed.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while recorded(&killed) < 4 {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no point was recorded"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap(); // SIGKILL: no chance to clean up.
    child.wait().unwrap();
    let done = recorded(&killed);
    assert!(
        done >= 4 && done < total,
        "killed after {done} of {total} points"
    );
    assert!(
        !killed.join("snr.csv").exists(),
        "results must not exist before the sweep finished"
    );
    let leftovers: Vec<String> = std::fs::read_dir(killed.join(".eventmimo/points"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    // A point killed while being written leaves at most one temporary file, never a partial point.
    assert!(
        leftovers.len() <= 1 && leftovers.iter().all(|n| n.contains(".tmp-")),
        "{leftovers:?}"
    );

    let resumed = eventmimo(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        killed.to_str().unwrap(),
        "--resume",
    ]);
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    let note = String::from_utf8_lossy(&resumed.stderr);
    let reused: usize = note
        .split("resuming: ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no resume note in {note}"));
    assert_eq!(
        reused, done,
        "every finished point is reused, and only those"
    );

    let uninterrupted = eventmimo(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        clean.to_str().unwrap(),
    ]);
    assert!(uninterrupted.status.success());
    for name in ["snr.csv", "lmax.csv", "report.md"] {
        let (a, b) = (
            std::fs::read(killed.join(name)).unwrap(),
            std::fs::read(clean.join(name)).unwrap(),
        );
        assert!(a == b, "{name} differs after resuming");
    }
}

#[test]
fn another_experiments_folder_is_refused_unless_forced() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a.toml"), tmp.path().join("b.toml"));
    std::fs::write(&a, many_points("first", 2)).unwrap();
    std::fs::write(&b, many_points("second", 3)).unwrap();
    let out = tmp.path().join("out");
    let o = out.to_str().unwrap();
    assert!(
        eventmimo(&["run", a.to_str().unwrap(), "--out", o])
            .status
            .success()
    );
    let before = std::fs::read(out.join("snr.csv")).unwrap();

    let refused = eventmimo(&["run", b.to_str().unwrap(), "--out", o]);
    assert_eq!(refused.status.code(), Some(2));
    let message = String::from_utf8_lossy(&refused.stderr);
    assert!(
        message.contains("another experiment") && message.contains("--force"),
        "{message}"
    );
    assert_eq!(
        std::fs::read(out.join("snr.csv")).unwrap(),
        before,
        "refused run changed the results"
    );
    // So is a different number of realizations of the same file.
    assert_eq!(
        eventmimo(&["run", a.to_str().unwrap(), "--out", o, "--runs", "3"])
            .status
            .code(),
        Some(2)
    );

    // The same experiment again is fine; --force replaces another one.
    assert!(
        eventmimo(&["run", a.to_str().unwrap(), "--out", o])
            .status
            .success()
    );
    assert_eq!(std::fs::read(out.join("snr.csv")).unwrap(), before);
    assert!(
        eventmimo(&["run", b.to_str().unwrap(), "--out", o, "--force"])
            .status
            .success()
    );
    assert_ne!(std::fs::read(out.join("snr.csv")).unwrap(), before);

    // Results of unknown origin (a summary without a record) are protected too.
    let stray = tmp.path().join("stray");
    std::fs::create_dir(&stray).unwrap();
    std::fs::write(stray.join("summary.json"), "{}").unwrap();
    assert_eq!(
        eventmimo(&["run", a.to_str().unwrap(), "--out", stray.to_str().unwrap()])
            .status
            .code(),
        Some(2)
    );
}

/// A swerve of 10³⁰⁰ m overflows the states: the run stops with exit code 1, names the
/// sweep, point, scheme and realization, writes no result, and its replay command
/// reproduces the failure.
#[test]
fn a_failing_realization_is_named_and_replayable() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("overflow.toml");
    let text = many_points("overflow", 2).replacen(
        "[[scheme]]",
        "[scenario]\nswerve_offset = 1e300\n\n[[scheme]]",
        1,
    );
    std::fs::write(&file, text).unwrap();
    let out = tmp.path().join("out");
    let r = eventmimo(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let message = String::from_utf8_lossy(&r.stderr).into_owned();
    assert_eq!(r.status.code(), Some(1), "{message}");
    for fragment in [
        "sweep \"snr\"",
        "point 0",
        "scheme \"proposed\"",
        "realization",
        "non-finite",
        "replay it with: eventmimo simulate",
    ] {
        assert!(
            message.contains(fragment),
            "missing {fragment:?} in {message}"
        );
    }
    assert!(!out.join("snr.csv").exists() && !out.join("report.md").exists());
    assert!(!message.contains("panicked"));

    let replay = message.split("replay it with: ").nth(1).unwrap().trim();
    let args: Vec<&str> = replay.split_whitespace().skip(1).collect();
    // The replay names the very realization that failed: its stream key, read off the
    // message, is the one on the command line.
    let after = |key: &str| {
        message
            .split(key)
            .nth(1)
            .unwrap()
            .split([',', ')', ' '])
            .next()
            .unwrap()
            .to_string()
    };
    let (realization, point_key) = (after("realization "), after("point key "));
    let flag = |name: &str| args.iter().position(|a| *a == name).map(|i| args[i + 1]);
    assert_eq!(
        flag("--realization"),
        Some(realization.as_str()),
        "{replay}"
    );
    assert_eq!(flag("--point-key"), Some(point_key.as_str()), "{replay}");
    assert_eq!(flag("--seed"), Some("7"), "{replay}");
    assert_eq!(flag("--scheme"), Some("proposed"), "{replay}");
    let again = eventmimo(&args);
    assert_eq!(
        again.status.code(),
        Some(1),
        "replay: {}",
        String::from_utf8_lossy(&again.stderr)
    );
    assert!(String::from_utf8_lossy(&again.stderr).contains("non-finite"));
}

/// `simulate --trace` writes the per-slot trace of every scheme: 500 slots each.
#[test]
fn simulate_writes_its_trace() {
    let tmp = tempfile::tempdir().unwrap();
    let trace = tmp.path().join("trace.csv");
    let r = eventmimo(&[
        "simulate",
        "--snr-db",
        "0",
        "--seed",
        "3",
        "--trace",
        trace.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = std::fs::read_to_string(&trace).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 9 + 3 * 8);
    assert_eq!(&header[..4], &["scheme", "slot", "time_s", "transmitted"]);
    let rows: Vec<&str> = lines.collect();
    assert!(rows.iter().all(|r| r.split(',').count() == header.len()));
    for scheme in ["proposed", "baseline"] {
        let count = rows
            .iter()
            .filter(|r| r.starts_with(&format!("{scheme},")))
            .count();
        assert_eq!(count, 500, "{scheme}");
    }
}

/// `--resume` reuses what the record holds rather than recomputing it, and trusts nothing it
/// cannot verify: a point whose file was edited by hand (checksum broken) or edited and
/// sealed anew with statistics its realizations do not give is recomputed, and the run says
/// so; a deleted point is simulated again; every other point is reused, and the summary
/// counts exactly the slots simulated. The results are those of the first run, byte for byte.
#[test]
fn a_resume_reuses_verified_points_and_recomputes_the_rest() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("reuse.toml");
    std::fs::write(&file, many_points("reuse", 3)).unwrap();
    let out = tmp.path().join("out");
    let args = [
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    assert!(eventmimo(&args).status.success());
    let csv = |dir: &Path| std::fs::read_to_string(dir.join("snr.csv")).unwrap();
    let before = csv(&out);

    // SNR point 1: one number changed in place, as `sed -i` would.
    let edited = out.join(".eventmimo/points/0-1.json");
    let text = std::fs::read_to_string(&edited).unwrap();
    let at = text.find("\"mean_deviation\":").unwrap() + "\"mean_deviation\":".len();
    let end = at + text[at..].find([',', '}']).unwrap();
    std::fs::write(&edited, format!("{}99.0{}", &text[..at], &text[end..])).unwrap();
    // SNR point 2: its mean deviation raised by 1000 and the file sealed anew, so that only
    // the check of its statistics against its realizations can tell.
    let resealed = out.join(".eventmimo/points/0-2.json");
    let sealed: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&resealed).unwrap()).unwrap();
    let mut point = sealed["content"].clone();
    let mean = point["schemes"][0]["deviation"]["mean"].as_f64().unwrap();
    point["schemes"][0]["deviation"]["mean"] = serde_json::json!(mean + 1000.0);
    let content = serde_json::to_string(&point).unwrap();
    let sha = eventmimo::output::seal::sha256_hex(content.as_bytes());
    std::fs::write(
        &resealed,
        format!("{{\"sha256\":\"{sha}\",\"content\":{content}}}"),
    )
    .unwrap();
    std::fs::remove_file(out.join(".eventmimo/points/1-2.json")).unwrap();

    let mut resume = args.to_vec();
    resume.push("--resume");
    let r = eventmimo(&resume);
    let said = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{said}");
    assert!(said.contains("resuming: 3 of 6 points"), "{said}");
    assert!(
        said.contains("0-1.json: its checksum does not match its content"),
        "{said}"
    );
    assert!(
        said.contains("0-2.json: its statistics are not those of its realizations"),
        "{said}"
    );
    assert_eq!(csv(&out), before);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    // Three points of six: each 20 realizations × 500 slots of the proposed scheme, of the
    // baseline, and of the baseline's two runs beside its matched interval.
    assert_eq!(summary["simulated_slots"], 3 * 20 * 4 * 500);
    assert_eq!(summary["total_slots"], 6 * 20 * 4 * 500);
}

/// The record names the build that computed it: a fresh run of the same experiment by
/// another build replaces its results (the README's `reproduce` after `git pull`), but a
/// resume never reuses them, and shards refuse to mix them.
#[test]
fn results_of_another_build_are_replaced_never_resumed_from() {
    let tmp = tempfile::tempdir().unwrap();
    let a = tmp.path().join("a.toml");
    std::fs::write(&a, many_points("first", 3)).unwrap();
    let out = tmp.path().join("out");
    let o = out.to_str().unwrap();
    assert!(
        eventmimo(&["run", a.to_str().unwrap(), "--out", o])
            .status
            .success()
    );
    let identity = out.join(".eventmimo/experiment.toml");
    let older = |path: &Path| {
        let text = std::fs::read_to_string(path).unwrap();
        let (first, rest) = text.split_once('\n').unwrap();
        assert!(
            first.contains(&format!("eventmimo {}", eventmimo::BUILD)),
            "{first}"
        );
        std::fs::write(
            path,
            format!("# eventmimo 0.0.0+000000000000: older\n{rest}"),
        )
        .unwrap();
    };
    older(&identity);
    let resumed = eventmimo(&["run", a.to_str().unwrap(), "--out", o, "--resume"]);
    assert!(resumed.status.success());
    let said = String::from_utf8_lossy(&resumed.stderr);
    assert!(
        said.contains("resuming: 0 of 6 points already finished"),
        "{said}"
    );
    older(&identity);
    assert!(
        eventmimo(&["run", a.to_str().unwrap(), "--out", o])
            .status
            .success()
    );
    older(&identity);
    let shard = eventmimo(&["run", a.to_str().unwrap(), "--out", o, "--shard", "1/2"]);
    assert_eq!(shard.status.code(), Some(2));
    let said = String::from_utf8_lossy(&shard.stderr);
    assert!(said.contains("differs in the build"), "{said}");
}
