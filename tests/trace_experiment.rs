//! `[channel] model = "trace"` in whole experiments (issue 26): a trace recorded from a
//! built-in model plays that model's experiment back byte for byte through the CLI, CSI and
//! erasures apply on top, a bad trace is refused before anything is written, and the trace's
//! hash is part of the experiment's identity.

use eventmimo::experiments::point_key;
use eventmimo::link::trace::{record, write_npz};
use eventmimo::link::{ChannelParams, RayleighFading};
use eventmimo::streams::RealizationSeed;
use nalgebra::Dyn;
use std::path::Path;
use std::process::{Command, Output};

fn eventmimo(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_eventmimo"))
        .args(args)
        .output()
        .unwrap()
}

const SEED: u64 = 11;
const RUNS: u64 = 6;
/// 10 s of 0.1 s slots.
const SLOTS: u64 = 100;

/// One sweep of one point (a trace is per realization, the same at every point), the paper's
/// two schemes, `channel` as the `[channel]` section.
fn experiment(channel: &str) -> String {
    format!(
        "name = \"traced\"\nseed = {SEED}\nruns = {RUNS}\n[link]\nleader_antennas = {nl}\nfollower_antennas = {nf}\n\
         [scenario]\nhorizon = 10.0\n[channel]\n{channel}\n\
         [[scheme]]\nname = \"proposed\"\ntrigger = \"event\"\nprecoder = \"lyapunov_drift\"\n\
         [[scheme]]\nname = \"baseline\"\ntrigger = \"periodic\"\nprecoder = \"water_filling\"\ninterval = \"proposed\"\n\
         [[sweep]]\nname = \"s\"\nsnr_db = [10.0]\nl_max = 1.0\n",
        nl = 8,
        nf = 8
    )
}

/// Realization r of the sweep's one point: the streams the run gives it.
fn seeds() -> Vec<RealizationSeed> {
    (0..RUNS)
        .map(|realization| RealizationSeed {
            seed: SEED,
            point: point_key(0, 0),
            realization,
        })
        .collect()
}

fn run(dir: &Path, toml: &str, out: &str) -> Output {
    let file = dir.join(format!("{out}.toml"));
    std::fs::write(&file, toml).unwrap();
    let out = dir.join(out);
    eventmimo(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
}

fn csv(dir: &Path, out: &str) -> Vec<u8> {
    std::fs::read(dir.join(out).join("s.csv")).unwrap()
}

fn succeeded(out: &Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_rayleigh_trace_plays_the_rayleigh_experiment_back_byte_for_byte_with_csi_and_losses() {
    let dir = tempfile::tempdir().unwrap();
    let h = record(|| RayleighFading, &seeds(), SLOTS, 8, 8).unwrap();
    write_npz(
        &dir.path().join("rayleigh.npz"),
        &h,
        [RUNS as usize, SLOTS as usize, 8, 8],
    )
    .unwrap();
    let on_top = "csi_error = 0.2\nerasure_probability = 0.1\n";
    succeeded(&run(dir.path(), &experiment(on_top), "built_in"));
    let traced = format!("model = \"trace\"\nfile = \"rayleigh.npz\"\n{on_top}");
    succeeded(&run(dir.path(), &experiment(&traced), "trace"));
    let (a, b) = (csv(dir.path(), "built_in"), csv(dir.path(), "trace"));
    assert!(a.len() > 200);
    // More runs than the trace holds plays it again, and says so.
    let more = experiment(&traced).replace(&format!("runs = {RUNS}"), "runs = 8");
    let out = run(dir.path(), &more, "more");
    succeeded(&out);
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(said.contains("holds 6 realizations and runs = 8"), "{said}");
    assert_eq!(a, b, "the trace's CSV differs from the model's");
    // Another trace (the channels of another seed) is another experiment: resume refuses.
    let other: Vec<RealizationSeed> = seeds()
        .into_iter()
        .map(|s| RealizationSeed { seed: 99, ..s })
        .collect();
    let h = record(|| RayleighFading, &other, SLOTS, 8, 8).unwrap();
    write_npz(
        &dir.path().join("rayleigh.npz"),
        &h,
        [RUNS as usize, SLOTS as usize, 8, 8],
    )
    .unwrap();
    let file = dir.path().join("trace.toml");
    let out = dir.path().join("trace");
    let resumed = eventmimo(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--resume",
    ]);
    assert_eq!(
        resumed.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
}

#[test]
fn a_kronecker_trace_plays_the_kronecker_experiment_back_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let params = ChannelParams {
        leader_correlation: 0.6,
        follower_correlation: 0.3,
        ..ChannelParams::default()
    };
    let h = record(
        || params.fading(0.1, SLOTS, Dyn(8), Dyn(8)),
        &seeds(),
        SLOTS,
        8,
        8,
    )
    .unwrap();
    write_npz(
        &dir.path().join("k.npz"),
        &h,
        [RUNS as usize, SLOTS as usize, 8, 8],
    )
    .unwrap();
    let model = "leader_correlation = 0.6\nfollower_correlation = 0.3\n";
    succeeded(&run(dir.path(), &experiment(model), "built_in"));
    succeeded(&run(
        dir.path(),
        &experiment("model = \"trace\"\nfile = \"k.npz\"\n"),
        "trace",
    ));
    assert_eq!(csv(dir.path(), "built_in"), csv(dir.path(), "trace"));
}

#[test]
fn a_bad_trace_is_refused_naming_channel_file_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let good = record(|| RayleighFading, &seeds(), SLOTS, 8, 8).unwrap();
    let narrow = record(|| RayleighFading, &seeds(), SLOTS, 8, 4).unwrap();
    let short = record(|| RayleighFading, &seeds(), SLOTS - 1, 8, 8).unwrap();
    write_npz(
        &dir.path().join("narrow.npz"),
        &narrow,
        [RUNS as usize, SLOTS as usize, 8, 4],
    )
    .unwrap();
    write_npz(
        &dir.path().join("short.npz"),
        &short,
        [RUNS as usize, SLOTS as usize - 1, 8, 8],
    )
    .unwrap();
    write_npz(
        &dir.path().join("good.npz"),
        &good,
        [RUNS as usize, SLOTS as usize, 8, 8],
    )
    .unwrap();
    let bytes = std::fs::read(dir.path().join("good.npz")).unwrap();
    std::fs::write(dir.path().join("cut.npz"), &bytes[..bytes.len() / 2]).unwrap();
    for (file, says) in [
        ("narrow.npz", "8×4"),
        ("short.npz", "slots"),
        ("cut.npz", "cut.npz"),
        ("missing.npz", "missing.npz"),
    ] {
        let toml = experiment(&format!("model = \"trace\"\nfile = \"{file}\"\n"));
        let name = file.trim_end_matches(".npz");
        let out = run(dir.path(), &toml, name);
        let said = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{file}: {said}");
        assert!(
            said.contains("channel.file") && said.contains(says),
            "{file}: {said}"
        );
        assert!(
            !dir.path().join(name).exists(),
            "{file}: an output folder was made"
        );
    }
    // A trace needs its file, and a file needs model = "trace".
    for (channel, field) in [
        ("model = \"trace\"\n", "channel.file"),
        ("file = \"good.npz\"\n", "channel.file"),
        (
            "model = \"trace\"\nfile = \"good.npz\"\nrician_k = 1.0\n",
            "channel.rician_k",
        ),
    ] {
        let out = run(dir.path(), &experiment(channel), "fields");
        let said = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{channel}: {said}");
        assert!(said.contains(field), "{channel}: {said}");
    }
}

#[test]
fn a_delayed_estimate_needs_the_trace_to_hold_the_horizon_and_the_delay() {
    // With csi_delay = d the leader's estimate of slot k is H[k + d]: the horizon's SLOTS
    // slots and d more. A trace of SLOTS slots is refused, one of SLOTS + d runs.
    let dir = tempfile::tempdir().unwrap();
    let delay = 3;
    for (slots, name) in [(SLOTS, "exact"), (SLOTS + delay, "longer")] {
        let h = record(|| RayleighFading, &seeds(), slots, 8, 8).unwrap();
        write_npz(
            &dir.path().join(format!("{name}.npz")),
            &h,
            [RUNS as usize, slots as usize, 8, 8],
        )
        .unwrap();
    }
    let delayed = |file: &str| {
        experiment(&format!(
            "model = \"trace\"\nfile = \"{file}\"\ncsi_delay = {delay}\n"
        ))
    };
    let out = run(dir.path(), &delayed("exact.npz"), "exact");
    let said = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{said}");
    assert!(
        said.contains("channel.file") && said.contains(&format!("holds {SLOTS} slots")),
        "{said}"
    );
    assert!(
        said.contains(&format!("the horizon is {} slots", SLOTS + delay)),
        "{said}"
    );
    succeeded(&run(dir.path(), &delayed("longer.npz"), "longer"));
}
