//! Sweeps past one machine (issue "Sweeps past one machine", SPEC 13): any split into shards,
//! merged, writes the outputs of a plain run byte for byte; a merge with a unit missing or
//! from another experiment or seed is refused, naming the unit; `status` counts per stage.

use sha2::Digest as _;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn eventmimo(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_eventmimo"))
        .args(args)
        .output()
        .unwrap()
}

fn ok(args: &[&str]) -> String {
    let out = eventmimo(args);
    assert!(
        out.status.success(),
        "eventmimo {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn refused(args: &[&str]) -> String {
    let out = eventmimo(args);
    assert_eq!(
        out.status.code(),
        Some(2),
        "eventmimo {args:?} should be refused (exit 2); stdout {} stderr {}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stderr).unwrap()
}

fn paper() -> String {
    format!("{}/experiments/paper.toml", env!("CARGO_MANIFEST_DIR"))
}

/// Every output file of a run, by name; `summary.json` without what depends on the machine
/// (the wall time, the threads, the slots simulated by this process).
fn outputs(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut files = BTreeMap::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let entry = entry.unwrap();
        let name = entry.file_name().to_string_lossy().into_owned();
        if entry.file_type().unwrap().is_dir() {
            continue;
        }
        let mut bytes = std::fs::read(entry.path()).unwrap();
        if name == "summary.json" {
            let mut summary: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
            let map = summary.as_object_mut().unwrap();
            for timing in [
                "threads",
                "simulated_slots",
                "wall_time_s",
                "slots_per_second",
                "ns_per_slot",
            ] {
                assert!(map.remove(timing).is_some(), "summary.json has no {timing}");
            }
            bytes = serde_json::to_vec(&summary).unwrap();
        }
        files.insert(name, bytes);
    }
    files
}

fn assert_same_outputs(plain: &Path, merged: &Path, what: &str) {
    let (a, b) = (outputs(plain), outputs(merged));
    assert_eq!(
        a.keys().collect::<Vec<_>>(),
        b.keys().collect::<Vec<_>>(),
        "{what}: other files"
    );
    for (name, bytes) in &a {
        assert!(
            bytes == &b[name],
            "{what}: {name} differs from the plain run's"
        );
    }
}

/// The units computed and reused that a shard reports, over all its stages.
fn counts(report: &str) -> (usize, usize) {
    let mut total = (0, 0);
    for line in report.lines().filter(|l| l.contains("units computed")) {
        let number = |after: &str| -> usize {
            let before = line.split(after).next().unwrap();
            before.split_whitespace().last().unwrap().parse().unwrap()
        };
        total.0 += number(" units computed");
        total.1 += number(" already there");
    }
    total
}

/// Runs every shard of `count` (each its own process, in reverse order, as a cluster might)
/// and merges; returns the folder. Each unit is computed by exactly one shard: the shards'
/// computed counts add up to the experiment's units and none finds another's.
fn sharded(file: &str, extra: &[&str], count: usize, dir: &Path) -> PathBuf {
    let out = dir.to_str().unwrap();
    let (mut computed, mut reused) = (0, 0);
    for stage in ["1", "2"] {
        for index in (1..=count).rev() {
            let shard = format!("{index}/{count}");
            let mut args = vec![
                "run", file, "--out", out, "--shard", &shard, "--stage", stage,
            ];
            args.extend_from_slice(extra);
            let (c, r) = counts(&ok(&args));
            computed += c;
            reused += r;
        }
    }
    let status = ok(&["status", out]);
    let total: usize = status
        .lines()
        .filter_map(|l| l.split(" of ").nth(1))
        .map(|rest| {
            rest.split_whitespace()
                .next()
                .unwrap()
                .parse::<usize>()
                .unwrap()
        })
        .sum();
    assert_eq!((computed, reused), (total, 0), "{count} shards: {status}");
    ok(&["merge", out, "--threads", "1"]);
    dir.to_path_buf()
}

#[test]
fn any_split_of_the_paper_merges_to_the_plain_run_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let plain = tmp.path().join("plain");
    let file = paper();
    ok(&[
        "run",
        &file,
        "--runs",
        "8",
        "--out",
        plain.to_str().unwrap(),
    ]);
    // 13 points, each one stage-1 unit (proposed) and one stage-2 unit (baseline, matched to
    // its interval): 40 shards leave most of them idle.
    for count in [1, 2, 3, 4, 5, 6, 7, 40] {
        let dir = sharded(
            &file,
            &["--runs", "8", "--threads", "2"],
            count,
            &tmp.path().join(format!("n{count}")),
        );
        assert_same_outputs(&plain, &dir, &format!("{count} shards"));
    }
}

/// [`every_kind_of_unit`] at `runs` realizations, written to `units.toml` in `dir`: its path.
fn units_file(dir: &std::path::Path, runs: u64) -> String {
    let file = dir.join("units.toml");
    std::fs::write(&file, every_kind_of_unit(runs)).unwrap();
    file.to_str().unwrap().to_string()
}

/// A short experiment with every kind of unit: points split into blocks of realizations
/// (more than one block), a periodic scheme matched to an interval, a calibrated threshold,
/// and a sweep over a field of the link model.
fn every_kind_of_unit(runs: u64) -> String {
    format!(
        r#"name = "units"
seed = 11
runs = {runs}
[scenario]
horizon = 3.0
[[scheme]]
name = "proposed"
trigger = "event"
precoder = "lyapunov_drift"
[[scheme]]
name = "estimation_error"
trigger = "estimation_error"
precoder = "lyapunov_drift"
match_interval = "proposed"
[[scheme]]
name = "baseline"
trigger = "periodic"
precoder = "water_filling"
interval = "proposed"
[[sweep]]
name = "snr"
snr_db = [0.0, 20.0]
l_max = 1.0
[[sweep]]
name = "fading"
snr_db = 10.0
l_max = 1.0
vary = [{{ field = "channel.rician_k", values = [0.0, 3.0] }}]
"#
    )
}

#[test]
fn blocks_calibrations_and_varied_fields_merge_to_the_plain_run_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    // 2 blocks of 1000 realizations and one of 5 per point and stage.
    let file = units_file(tmp.path(), 2005);
    let plain = tmp.path().join("plain");
    ok(&["run", &file, "--out", plain.to_str().unwrap()]);
    for count in [3, 7] {
        let dir = sharded(&file, &[], count, &tmp.path().join(format!("n{count}")));
        assert_same_outputs(&plain, &dir, &format!("{count} shards"));
        let status = ok(&["status", dir.to_str().unwrap()]);
        // 4 points × (3 stage-1 blocks; 3 stage-2 blocks and 1 calibration).
        assert!(status.contains("stage 1: 12 of 12 units done"), "{status}");
        assert!(status.contains("stage 2: 16 of 16 units done"), "{status}");
        assert!(status.contains("\ncomplete"), "{status}");
    }
}

/// The plain run's CSVs of [`every_kind_of_unit`] at 2005 realizations, pinned: computed by
/// the code before the work was split into units, so that a bug shared by the plain and the
/// sharded path (both run the units now) cannot pass as agreement.
#[test]
fn the_units_experiment_keeps_its_pinned_numbers() {
    let tmp = tempfile::tempdir().unwrap();
    let file = units_file(tmp.path(), 2005);
    let out = tmp.path().join("plain");
    ok(&["run", &file, "--out", out.to_str().unwrap()]);
    let pinned = std::fs::read_to_string(format!(
        "{}/tests/fixtures/units-csv.sha256",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    for line in pinned.lines() {
        let (hash, name) = line.split_once("  ").unwrap();
        let bytes = std::fs::read(out.join(name)).unwrap();
        let got: String = sha2::Sha256::digest(&bytes)
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        assert_eq!(got, hash, "{name} changed");
    }
}

/// A calibrated scheme whose reference never transmits runs with `L_max = ∞`: its unit and
/// the plain run's record must hold that, and the merge must read it back.
#[test]
fn an_infinite_calibrated_threshold_survives_the_record() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("never.toml");
    let text =
        every_kind_of_unit(6).replace("l_max = 1.0\n[[sweep]]", "l_max = [1.0, 1e12]\n[[sweep]]");
    assert!(text.contains("1e12"));
    std::fs::write(&file, text).unwrap();
    let file = file.to_str().unwrap().to_string();
    let plain = tmp.path().join("plain");
    ok(&["run", &file, "--out", plain.to_str().unwrap()]);
    let csv = std::fs::read_to_string(plain.join("snr.csv")).unwrap();
    assert!(
        csv.contains(",inf\n"),
        "the calibrated L_max is infinite:\n{csv}"
    );
    let dir = sharded(&file, &[], 3, &tmp.path().join("n3"));
    assert_same_outputs(&plain, &dir, "3 shards");
    // And a resumed plain run reads its own record back rather than recomputing.
    let again = eventmimo(&["run", &file, "--out", plain.to_str().unwrap(), "--resume"]);
    let said = String::from_utf8_lossy(&again.stderr);
    assert!(said.contains("6 of 6 points already finished"), "{said}");
}

#[test]
fn one_of_several_shards_without_stage_leaves_stage_two_for_later() {
    let tmp = tempfile::tempdir().unwrap();
    let file = units_file(tmp.path(), 2005);
    let dir = tmp.path().join("run");
    let out = dir.to_str().unwrap();
    // Shard 1 of 3 holds one block of every point's stage 1: no point is complete.
    let report = ok(&["run", &file, "--out", out, "--shard", "1/3"]);
    assert!(report.contains("stage 1: 4 units computed"), "{report}");
    assert!(
        report.contains("units wait for other shards' stage 1"),
        "{report}"
    );
    // Asked for explicitly, stage 2 refuses instead, naming what it needs.
    let message = refused(&["run", &file, "--out", out, "--shard", "1/3", "--stage", "2"]);
    assert!(message.contains("is missing"), "{message}");
}

#[test]
fn shards_refuse_results_of_unknown_origin_and_force_clears_units() {
    let tmp = tempfile::tempdir().unwrap();
    let file = paper();
    let dir = tmp.path().join("run");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("summary.json"), "{}").unwrap();
    let out = dir.to_str().unwrap();
    let message = refused(&["run", &file, "--runs", "2", "--out", out, "--shard", "1/2"]);
    assert!(message.contains("unknown origin"), "{message}");
    std::fs::remove_file(dir.join("summary.json")).unwrap();
    ok(&["run", &file, "--runs", "2", "--out", out, "--shard", "1/2"]);
    assert!(units_dir(&dir).read_dir().unwrap().count() > 0);
    ok(&["run", &file, "--runs", "3", "--out", out, "--force"]);
    assert!(
        !units_dir(&dir).exists(),
        "a forced run drops the other run's units"
    );
    // The folder is now the plain run's: a shard of its experiment builds on it.
    ok(&["run", &file, "--runs", "3", "--out", out, "--shard", "1/1"]);
}

fn units_dir(dir: &Path) -> PathBuf {
    dir.join(".eventmimo/units")
}

/// A unit file's content, inside its seal.
fn unsealed(bytes: &[u8]) -> serde_json::Value {
    serde_json::from_slice::<serde_json::Value>(bytes).unwrap()["content"].clone()
}

/// `content` sealed as a shard seals it (the SHA-256 of its JSON beside it), so that only
/// the checks of what it says can refuse it.
fn sealed(content: &serde_json::Value) -> Vec<u8> {
    let text = serde_json::to_string(content).unwrap();
    let sha = eventmimo::output::seal::sha256_hex(text.as_bytes());
    format!("{{\"sha256\":\"{sha}\",\"content\":{text}}}").into_bytes()
}

#[test]
fn a_merge_names_missing_and_foreign_units_and_refuses() {
    let tmp = tempfile::tempdir().unwrap();
    let file = paper();
    let dir = tmp.path().join("run");
    let out = dir.to_str().unwrap();
    // Shard 1 of 2 only: the other half is missing.
    ok(&["run", &file, "--runs", "4", "--out", out, "--shard", "1/2"]);
    let status = ok(&["status", out]);
    assert!(status.contains("stage 1: 7 of 13 units done"), "{status}");
    assert!(status.contains("missing s1-0-1-r0.json"), "{status}");
    assert!(status.contains("incomplete"), "{status}");
    let message = refused(&["merge", out]);
    assert!(message.contains("misses 12 unit(s)"), "{message}");
    assert!(message.contains("s1-0-1-r0.json"), "{message}");
    assert!(
        !dir.join("snr_sweep.csv").exists(),
        "a refused merge writes nothing"
    );

    // Stage 2 before its stage 1 is refused, naming the stage-1 unit it needs.
    let message = refused(&[
        "run", &file, "--runs", "4", "--out", out, "--shard", "2/2", "--stage", "2",
    ]);
    assert!(message.contains("s1-0-1-r0.json is missing"), "{message}");

    ok(&["run", &file, "--runs", "4", "--out", out, "--shard", "2/2"]);
    assert!(ok(&["status", out]).contains("\ncomplete"));

    // A unit of another seed: the same experiment with seed + 1, its unit copied in.
    let text = std::fs::read_to_string(&file)
        .unwrap()
        .replace("seed = 20200315", "seed = 20200316");
    let other_file = tmp.path().join("other.toml");
    std::fs::write(&other_file, text).unwrap();
    let other = tmp.path().join("other");
    ok(&[
        "run",
        other_file.to_str().unwrap(),
        "--runs",
        "4",
        "--out",
        other.to_str().unwrap(),
        "--shard",
        "1/1",
        "--stage",
        "1",
    ]);
    let name = "s1-0-3-r0.json";
    let original = std::fs::read(units_dir(&dir).join(name)).unwrap();
    std::fs::copy(units_dir(&other).join(name), units_dir(&dir).join(name)).unwrap();
    let message = refused(&["merge", out]);
    assert!(message.contains(name), "{message}");
    assert!(message.contains("from another experiment"), "{message}");
    // A shard run again refuses to build on it, too.
    let message = refused(&["run", &file, "--runs", "4", "--out", out, "--shard", "2/2"]);
    assert!(message.contains(name), "{message}");

    // The same unit with only its seed changed: named for the seed.
    let mut unit = unsealed(&original);
    unit["seed"] = serde_json::json!(1);
    std::fs::write(units_dir(&dir).join(name), sealed(&unit)).unwrap();
    let message = refused(&["merge", out]);
    assert!(
        message.contains(&format!("{name} (from seed 1)")),
        "{message}"
    );

    // Of another version.
    let mut unit = unsealed(&original);
    unit["version"] = serde_json::json!("0.0.1");
    std::fs::write(units_dir(&dir).join(name), sealed(&unit)).unwrap();
    let message = refused(&["merge", out]);
    assert!(
        message.contains("from another build of eventmimo (0.0.1"),
        "{message}"
    );

    // Valid JSON of the right experiment, but not what the unit computes: no schemes, a
    // scheme twice, a calibration where none belongs.
    for (what, edit) in [
        ("no schemes", serde_json::json!([])),
        ("a scheme twice", {
            let mut twice = unsealed(&original)["result"]["schemes"].clone();
            let first = twice[0].clone();
            twice.as_array_mut().unwrap().push(first);
            twice
        }),
    ] {
        let mut unit = unsealed(&original);
        unit["result"]["schemes"] = edit;
        std::fs::write(units_dir(&dir).join(name), sealed(&unit)).unwrap();
        let message = refused(&["merge", out]);
        assert!(
            message.contains(&format!("{name} (with the schemes")),
            "{what}: {message}"
        );
        assert!(!ok(&["status", out]).contains("\ncomplete"), "{what}");
    }

    // One number edited in place, as `sed -i` would: the seal no longer matches.
    let text = String::from_utf8(original.clone()).unwrap();
    let at = text.find("\"mean_deviation\":").unwrap() + "\"mean_deviation\":".len();
    let end = at + text[at..].find([',', '}']).unwrap();
    let edited = format!("{}99.0{}", &text[..at], &text[end..]);
    std::fs::write(units_dir(&dir).join(name), edited).unwrap();
    let message = refused(&["merge", out]);
    assert!(
        message.contains(&format!("{name} (its checksum does not match")),
        "{message}"
    );
    // Cut short, as a copy that stopped would leave it.
    std::fs::write(units_dir(&dir).join(name), &original[..original.len() / 2]).unwrap();
    let message = refused(&["merge", out]);
    assert!(
        message.contains(&format!("{name} (not a sealed")),
        "{message}"
    );
    // Bytes that are no text at all: unreadable, named, never taken for a missing unit.
    std::fs::write(units_dir(&dir).join(name), [0xff, 0xfe, 0x00, 0x80]).unwrap();
    let message = refused(&["merge", out]);
    assert!(
        message.contains(&format!("{name} (unreadable")),
        "{message}"
    );
    // Sealed anew, with values no run of this experiment gives: only their checks can tell.
    for (what, field, value, wanted) in [
        ("slots", "slots", serde_json::json!(5000), "5000 slots"),
        (
            "a negative deviation",
            "mean_deviation",
            serde_json::json!(-0.5),
            "mean_deviation = -0.5",
        ),
        (
            "more transmissions than slots",
            "transmissions",
            serde_json::json!(501),
            "501 transmissions",
        ),
    ] {
        let mut unit = unsealed(&original);
        unit["result"]["schemes"][0]["metrics"][1][field] = value;
        std::fs::write(units_dir(&dir).join(name), sealed(&unit)).unwrap();
        let message = refused(&["merge", out]);
        assert!(
            message.contains(name) && message.contains(wanted),
            "{what}: {message}"
        );
    }

    // A file that is no unit of this experiment.
    std::fs::write(units_dir(&dir).join(name), &original).unwrap();
    std::fs::write(units_dir(&dir).join("s1-9-9-r0.json"), "{}").unwrap();
    let message = refused(&["merge", out]);
    assert!(
        message.contains("s1-9-9-r0.json (no unit of this experiment)"),
        "{message}"
    );
    std::fs::remove_file(units_dir(&dir).join("s1-9-9-r0.json")).unwrap();

    // Restored, it merges.
    ok(&["merge", out]);
    assert!(dir.join("snr_sweep.csv").exists());
}

#[test]
fn a_shard_refuses_a_folder_of_another_experiment_and_bad_shards() {
    let tmp = tempfile::tempdir().unwrap();
    let file = paper();
    let out = tmp.path().join("run");
    let out = out.to_str().unwrap();
    ok(&["run", &file, "--runs", "4", "--out", out, "--shard", "1/3"]);
    // Another number of realizations is another experiment.
    let message = refused(&["run", &file, "--runs", "5", "--out", out, "--shard", "2/3"]);
    assert!(message.contains("another experiment"), "{message}");
    for bad in ["0/3", "4/3", "3", "a/b", "1/0"] {
        let message = refused(&["run", &file, "--out", out, "--shard", bad]);
        assert!(message.contains("--shard"), "{bad}: {message}");
    }
    let message = refused(&["merge", tmp.path().to_str().unwrap()]);
    assert!(message.contains("no run record"), "{message}");
    let message = refused(&["status", tmp.path().join("nowhere").to_str().unwrap()]);
    assert!(message.contains("no run record"), "{message}");
}

/// A resubmitted shard computes nothing it already wrote, and a unit deleted (a task killed
/// before its rename) is computed again, to the same bytes.
#[test]
fn a_resubmitted_shard_redoes_only_what_is_missing() {
    let tmp = tempfile::tempdir().unwrap();
    let file = paper();
    let out = tmp.path().join("run");
    let out = out.to_str().unwrap();
    let first = ok(&["run", &file, "--runs", "4", "--out", out, "--shard", "1/1"]);
    assert!(
        first.contains("stage 1: 13 units computed, 0 already there"),
        "{first}"
    );
    let name = "s2-1-2-r0.json";
    let before = std::fs::read(units_dir(Path::new(out)).join(name)).unwrap();
    std::fs::remove_file(units_dir(Path::new(out)).join(name)).unwrap();
    let again = ok(&["run", &file, "--runs", "4", "--out", out, "--shard", "1/1"]);
    assert!(
        again.contains("stage 1: 0 units computed, 13 already there"),
        "{again}"
    );
    // The one unit's slots: 4 realizations of 500 slots, and as many at each of the two
    // intervals beside its matched one.
    assert!(
        again.contains("stage 2: 1 units computed, 12 already there, 6000 slots"),
        "{again}"
    );
    assert!(again.contains("13 already there, 0 slots"), "{again}");
    assert_eq!(
        std::fs::read(units_dir(Path::new(out)).join(name)).unwrap(),
        before
    );
}

/// The unit files and the merged CSV checked against `simulate` called directly, outside the
/// unit machinery: realization r of a 2000-run point (two blocks of 1000) holds the metrics
/// of the realization keyed (seed, point, r) — so a stream key relative to the block, or the
/// blocks taken in the wrong order, cannot pass — and a point's mean recomputed from the
/// direct calls in realization order (Welford's update, written out here) equals the CSV's,
/// bit for bit.
#[test]
fn sharded_units_hold_what_direct_simulation_gives() {
    use eventmimo::experiments::{Experiment, point_key};
    use eventmimo::simulation::{RealizationSeed, RunMetrics, simulate};
    let text = r#"name = "direct"
runs = 2000
seed = 11
[scenario]
horizon = 3.0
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
snr_db = [0.0, 10.0]
l_max = 1.0
"#;
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("direct.toml");
    std::fs::write(&file, text).unwrap();
    let (file, dir) = (file.to_str().unwrap(), tmp.path().join("run"));
    let out = dir.to_str().unwrap();
    for shard in ["1/3", "2/3", "3/3"] {
        ok(&["run", file, "--out", out, "--shard", shard, "--stage", "1"]);
    }
    for shard in ["1/3", "2/3", "3/3"] {
        ok(&["run", file, "--out", out, "--shard", shard, "--stage", "2"]);
    }
    ok(&["merge", out]);

    let experiment = Experiment::from_toml(text).unwrap();
    let point = 1;
    let p = &experiment.sweeps[0].points[point];
    let config = experiment.config(p);
    let key = |r: u64| RealizationSeed {
        seed: 11,
        point: point_key(0, point),
        realization: r,
    };
    let proposed_scheme = experiment.schemes[0].at(p, |_| None);
    let proposed: Vec<RunMetrics> = (0..2000)
        .map(|r| simulate(&config, &proposed_scheme, key(r)).unwrap().metrics)
        .collect();
    // The baseline's interval: the proposed scheme's pooled one over the whole point.
    let slots: u64 = proposed.iter().map(|m| m.slots).sum();
    let sent: u64 = proposed.iter().map(|m| m.transmissions).sum();
    let interval = slots as f64 / sent as f64;
    let baseline_scheme = experiment.schemes[1].at(p, |_| Some(interval));
    let unit = |stage: u8, first: u64| -> serde_json::Value {
        let name = format!("s{stage}-0-{point}-r{first}.json");
        unsealed(&std::fs::read(units_dir(&dir).join(name)).unwrap())
    };
    let held = |unit: &serde_json::Value, offset: u64| -> RunMetrics {
        serde_json::from_value(unit["result"]["schemes"][0]["metrics"][offset as usize].clone())
            .unwrap()
    };
    for r in [0u64, 999, 1000, 1500, 1999] {
        let (first, offset) = (r / 1000 * 1000, r % 1000);
        assert_eq!(
            held(&unit(1, first), offset),
            proposed[r as usize],
            "proposed r = {r}"
        );
        let direct = simulate(&config, &baseline_scheme, key(r)).unwrap().metrics;
        assert_eq!(held(&unit(2, first), offset), direct, "baseline r = {r}");
    }
    // The CSV's mean deviation of the proposed scheme at the point, from the direct calls.
    let (mut count, mut mean) = (0.0f64, 0.0f64);
    for m in &proposed {
        count += 1.0;
        mean += (m.mean_deviation - mean) / count;
    }
    let csv = std::fs::read_to_string(dir.join("snr.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let column = header.iter().position(|h| *h == "deviation_mean").unwrap();
    let row: Vec<&str> = csv
        .lines()
        .filter(|l| l.starts_with("proposed,10,"))
        .map(|l| l.split(',').collect())
        .next()
        .unwrap();
    assert_eq!(row[column].parse::<f64>().unwrap(), mean, "{row:?}");
}

/// A stage-1 totals file that is not its unit's — another unit's file under its name, or
/// its schemes edited and sealed anew — is passed over for the unit's own file: stage 2
/// runs at the intervals of the plain run, to its bytes.
#[test]
fn stage_two_passes_over_totals_that_are_not_their_units() {
    let tmp = tempfile::tempdir().unwrap();
    let file = paper();
    let plain = tmp.path().join("plain");
    ok(&[
        "run",
        &file,
        "--runs",
        "4",
        "--out",
        plain.to_str().unwrap(),
    ]);
    for what in ["moved", "edited"] {
        let dir = tmp.path().join(what);
        let out = dir.to_str().unwrap();
        let shard = |stage: &str| {
            ok(&[
                "run", &file, "--runs", "4", "--out", out, "--shard", "1/1", "--stage", stage,
            ])
        };
        shard("1");
        let totals = dir.join(".eventmimo/totals");
        let target = totals.join("s1-0-0-r0.json");
        if what == "edited" {
            let mut t = unsealed(&std::fs::read(&target).unwrap());
            t["totals"]["schemes"][0]["scheme"] = serde_json::json!(1);
            std::fs::write(&target, sealed(&t)).unwrap();
        } else {
            std::fs::copy(totals.join("s1-0-1-r0.json"), &target).unwrap();
        }
        shard("2");
        ok(&["merge", out]);
        assert_same_outputs(&plain, &dir, what);
    }
}
