//! The reproduction end to end: the paper's claims from the embedded experiment, outputs that
//! do not depend on the thread count, and output files that exist and parse.

use eventmimo::experiments::claims::{self, Outcome, Verdict};
use eventmimo::experiments::{Experiment, run_experiment};
use eventmimo::output::csv::{SWEEP_HEADER, TRAJECTORY_HEADER};
use std::path::Path;
use std::process::Command;

fn binary() -> Command {
    Command::new(env!("CARGO_BIN_EXE_eventmimo"))
}

fn reproduce(out: &Path, threads: usize) {
    let status = binary()
        .args([
            "reproduce",
            "--runs",
            "8",
            "--threads",
            &threads.to_string(),
            "--out",
        ])
        .arg(out)
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
}

/// With the paper's 50 realizations per point and its seed, the README's findings follow
/// from the data: claims 2 (equal performance above 20 dB) and 4 (intervals grow with SNR)
/// hold at every point; claims 1, 3 and 5 are contradicted at no point and supported (paired
/// 95% interval above zero, counting the uncertainty of the baseline's matched interval) at
/// some — claim 3 at every point but 18.24 dB, where the matched interval's uncertainty
/// leaves the input-power margin unresolved. Fewer realizations do not resolve the margins
/// that sit near zero — claim 5's deviation at the shorter intervals, claim 1 at −4.77 dB,
/// where only rare runaway realizations make the baseline far worse — and then chance
/// decides them either way.
#[test]
fn embedded_experiment_supports_the_papers_claims() {
    let experiment = Experiment::paper();
    assert_eq!((experiment.runs, experiment.seed), (50, 20200315));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let results = pool
        .install(|| run_experiment(&experiment, &|_: u64| {}, &eventmimo::experiments::NoStore))
        .unwrap();
    let claims = claims::evaluate(&results.sweeps).expect("both sweeps and both schemes");
    let claim = |n: u8| claims.iter().find(|c| c.number == n).unwrap();
    for n in [2, 4] {
        assert_eq!(claim(n).verdict, Verdict::Holds, "{:#?}", claim(n));
        assert!(!claim(n).checks.is_empty());
    }
    for n in [1, 3, 5] {
        let c = claim(n);
        assert!(c.verdict.not_contradicted(), "claim {n}: {:#?}", c.checks);
        assert!(
            c.checks.iter().any(|k| k.outcome == Outcome::Supported),
            "claim {n}: nothing supported"
        );
    }
    let unresolved: Vec<&str> = claim(3)
        .checks
        .iter()
        .filter(|k| k.outcome != Outcome::Supported)
        .map(|k| k.at.as_str())
        .collect();
    assert_eq!(unresolved, ["18.24 dB"], "{:#?}", claim(3).checks);
}

#[test]
fn outputs_do_not_depend_on_the_thread_count_and_parse() {
    let one = tempfile::tempdir().unwrap();
    let two = tempfile::tempdir().unwrap();
    reproduce(one.path(), 1);
    reproduce(two.path(), 2);
    let figure_files = [
        "fig2_trajectory",
        "fig3a_snr_deviation",
        "fig3b_snr_input_power",
        "fig3c_snr_interval",
        "fig4a_interval_deviation",
        "fig4b_interval_input_power",
    ]
    .iter()
    .flat_map(|f| ["svg", "png", "tex"].map(|ext| format!("{f}.{ext}")));
    for name in [
        "snr_sweep.csv",
        "lmax_sweep.csv",
        "trajectory.csv",
        "report.md",
    ]
    .map(String::from)
    .into_iter()
    .chain(figure_files)
    {
        let name = name.as_str();
        let a = std::fs::read(one.path().join(name)).unwrap();
        let b = std::fs::read(two.path().join(name)).unwrap();
        assert!(a == b, "{name} differs between 1 and 2 threads");
    }

    let dir = two.path();
    for (name, header, columns) in [
        ("snr_sweep.csv", SWEEP_HEADER, 14),
        ("lmax_sweep.csv", SWEEP_HEADER, 14),
        ("trajectory.csv", TRAJECTORY_HEADER, 6),
    ] {
        let text = std::fs::read_to_string(dir.join(name)).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next().unwrap(), header);
        let rows: Vec<&str> = lines.collect();
        assert!(!rows.is_empty());
        for row in rows {
            let fields: Vec<&str> = row.split(',').collect();
            assert_eq!(fields.len(), columns, "{name}: {row}");
            assert!(["proposed", "baseline"].contains(&fields[0]));
            for f in &fields[1..] {
                let v: f64 = f
                    .parse()
                    .unwrap_or_else(|_| panic!("{name}: not a number: {f:?}"));
                assert!(v.is_finite(), "{name}: {row}");
            }
        }
    }
    assert_eq!(
        std::fs::read_to_string(dir.join("snr_sweep.csv"))
            .unwrap()
            .lines()
            .count(),
        1 + 7 * 2
    );

    let figures = [
        "fig2_trajectory",
        "fig3a_snr_deviation",
        "fig3b_snr_input_power",
        "fig3c_snr_interval",
        "fig4a_interval_deviation",
        "fig4b_interval_input_power",
    ];
    for fig in figures {
        let svg = std::fs::read_to_string(dir.join(format!("{fig}.svg"))).unwrap();
        let doc = roxmltree::Document::parse(&svg).unwrap_or_else(|e| panic!("{fig}.svg: {e}"));
        assert_eq!(doc.root_element().tag_name().name(), "svg");
        assert!(
            doc.descendants().any(|n| n.tag_name().name() == "text"),
            "{fig}.svg has no text"
        );

        let png = std::fs::File::open(dir.join(format!("{fig}.png"))).unwrap();
        let mut reader = png::Decoder::new(std::io::BufReader::new(png))
            .read_info()
            .unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (900, 560));
        // Not blank: some pixels are dark (lines, text).
        assert!(
            buf.chunks(3).filter(|p| p.iter().all(|&c| c < 80)).count() > 500,
            "{fig}.png looks empty"
        );

        let tex = std::fs::read_to_string(dir.join(format!("{fig}.tex"))).unwrap();
        assert!(
            tex.contains("\\begin{tikzpicture}")
                && tex.trim_end().ends_with("\\end{tikzpicture}%\n\\endgroup%")
        );
        assert_eq!(
            tex.matches("\\addplot").count(),
            tex.matches("\\addlegendentry").count()
        );
    }
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    for n in 1..=5 {
        assert!(report.contains(&format!("**Claim {n}**")));
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["runs"], 8);
    assert_eq!(summary["threads"], 2);
    assert!(summary["total_slots"].as_u64().unwrap() > 0);
    // No temporary file is left behind; the run record is there.
    let names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.contains(".tmp-")), "{names:?}");
    assert!(dir.join(".eventmimo/experiment.toml").exists());
}

/// A user's experiment with one scheme and no figures list runs, with default figures and
/// no claims (they need both schemes).
#[test]
fn run_and_check_a_user_experiment() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("mine.toml");
    std::fs::write(
        &file,
        r#"
name = "mine"
runs = 3
[link]
leader_antennas = 4
follower_antennas = 2
[scenario]
horizon = 10.0
[[scheme]]
name = "event_waterfilling"
trigger = "event"
precoder = "water_filling"
[[sweep]]
name = "snr"
snr_db = [0.0, 20.0]
l_max = 0.5
"#,
    )
    .unwrap();
    let check = binary().arg("check").arg(&file).output().unwrap();
    assert!(check.status.success());
    assert!(String::from_utf8_lossy(&check.stdout).contains("2 points"));
    let out = dir.path().join("out");
    let run = binary()
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(out.join("snr.csv").exists());
    for metric in ["deviation", "input_power", "interval"] {
        assert!(out.join(format!("snr_{metric}.svg")).exists());
    }
    assert!(
        std::fs::read_to_string(out.join("report.md"))
            .unwrap()
            .contains("Not evaluated")
    );
}

#[test]
fn bad_experiment_is_an_input_error() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("bad.toml");
    std::fs::write(&file, "name = \"x\"\nrunz = 3\n").unwrap();
    let out = binary().arg("check").arg(&file).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("runz"));
}
