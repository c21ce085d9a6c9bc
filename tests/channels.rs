//! The link-model experiment end to end (SPEC 10): `experiments/channels.toml` writes its five
//! sweeps with a column per varied field, their figures against the field, and the report's
//! section; neutral settings written out give the paper's CSV files byte for byte; a sweep
//! over two fields is their grid.

use std::path::Path;
use std::process::Command;

fn eventmimo(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_eventmimo"))
        .args(args)
        .output()
        .unwrap()
}

fn run(file: &Path, out: &Path, runs: &str) {
    let r = eventmimo(&[
        "run",
        file.to_str().unwrap(),
        "--runs",
        runs,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
}

#[test]
fn the_channels_experiment_writes_every_sweep_figure_and_finding() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("channels");
    run(Path::new("experiments/channels.toml"), &out, "4");
    for (sweep, field) in [
        ("rician", "channel.rician_k"),
        ("correlation", "correlation"),
        ("mobility", "channel.doppler_hz"),
        ("csi_error", "channel.csi_error"),
        ("erasure", "channel.erasure_probability"),
    ] {
        let csv = std::fs::read_to_string(out.join(format!("{sweep}.csv"))).unwrap();
        let mut lines = csv.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let column = header
            .iter()
            .position(|h| *h == field)
            .unwrap_or_else(|| panic!("{sweep}: {header:?}"));
        let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
        assert_eq!(rows.len(), 6 * 2, "{sweep}");
        // The column holds the point's value, the same for both schemes of a point.
        let values: Vec<f64> = rows.iter().map(|r| r[column].parse().unwrap()).collect();
        assert!(values.windows(2).step_by(2).all(|w| w[0] == w[1]));
        assert!(
            values.windows(3).any(|w| w[0] != w[2]),
            "{sweep}: the field does not vary"
        );
        for metric in ["deviation", "input_power", "interval"] {
            for ext in ["svg", "png", "tex"] {
                assert!(
                    out.join(format!("{sweep}_{metric}.{ext}")).exists(),
                    "{sweep}_{metric}.{ext}"
                );
            }
        }
        let tex = std::fs::read_to_string(out.join(format!("{sweep}_deviation.tex"))).unwrap();
        assert!(
            tex.contains("\\texttt{"),
            "{sweep}: the axis names the field"
        );
    }
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("## Link models"));
    for question in [
        "Line of sight",
        "Spatial correlation",
        "Mobility",
        "Imperfect channel knowledge",
        "Lost packets",
    ] {
        let at = report
            .find(&format!("### {question}"))
            .unwrap_or_else(|| panic!("{question}"));
        assert!(
            report[at..].contains("Over the sweep the eᵀPe advantage"),
            "{question}"
        );
    }
}

/// Every link model at its neutral value, written out, is the paper's link: the CSV files are
/// the plain paper experiment's, byte for byte.
#[test]
fn neutral_settings_written_out_are_the_papers_link() {
    let tmp = tempfile::tempdir().unwrap();
    let paper = include_str!("../experiments/paper.toml");
    let neutral = paper.replacen(
        "[[scheme]]",
        "[channel]\nrician_k = 0.0\nleader_correlation = 0.0\nfollower_correlation = 0.0\n\
         time_correlation = 0.0\ncsi_error = 0.0\nerasure_probability = 0.0\n\n[[scheme]]",
        1,
    );
    let (plain_file, neutral_file) = (
        tmp.path().join("plain.toml"),
        tmp.path().join("neutral.toml"),
    );
    std::fs::write(&plain_file, paper).unwrap();
    std::fs::write(&neutral_file, neutral).unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    run(&plain_file, &a, "6");
    run(&neutral_file, &b, "6");
    for name in ["snr_sweep.csv", "lmax_sweep.csv", "trajectory.csv"] {
        assert_eq!(
            std::fs::read(a.join(name)).unwrap(),
            std::fs::read(b.join(name)).unwrap(),
            "{name}"
        );
    }
}

/// Two varied fields make a grid, the first outermost, each with its column.
#[test]
fn two_varied_fields_make_a_grid() {
    let tmp = tempfile::tempdir().unwrap();
    let text = format!(
        "{}\n[[sweep]]\nname = \"grid\"\nsnr_db = [0.0, 10.0]\nl_max = 1.0\nvary = [\n  {{ field = \"channel.rician_k\", values = [0, 3] }},\n  {{ field = \"link.leader_antennas\", values = [4, 6, 8] }},\n]\n",
        include_str!("../experiments/paper.toml")
            .split("[[sweep]]")
            .next()
            .unwrap()
    );
    let file = tmp.path().join("grid.toml");
    std::fs::write(&file, text).unwrap();
    let out = tmp.path().join("out");
    run(&file, &out, "2");
    let csv = std::fs::read_to_string(out.join("grid.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(
        &header[header.len() - 2..],
        &["channel.rician_k", "link.leader_antennas"]
    );
    let points: Vec<(String, String, String)> = csv
        .lines()
        .skip(1)
        .step_by(2)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[1].to_string(),
                f[f.len() - 2].to_string(),
                f[f.len() - 1].to_string(),
            )
        })
        .collect();
    assert_eq!(points.len(), 2 * 2 * 3);
    let expected: Vec<(String, String, String)> = ["0", "10"]
        .iter()
        .flat_map(|s| {
            ["0", "3"].iter().flat_map(move |k| {
                ["4", "6", "8"]
                    .iter()
                    .map(move |n| (s.to_string(), k.to_string(), n.to_string()))
            })
        })
        .collect();
    assert_eq!(points, expected);
}
