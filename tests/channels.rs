//! The link-model experiment end to end (SPEC 10): `experiments/channels.toml` writes its five
//! sweeps with a column per varied field, their figures against the field, and the report's
//! section; neutral settings written out give the paper's CSV files byte for byte; a sweep
//! over two fields is their grid; and a point of each sweep is what direct `simulate` calls
//! with that link model give, the baseline's transmissions what its schedule counts.

use eventmimo::link::ChannelParams;
use eventmimo::model::Model;
use eventmimo::scenario::Scenario;
use eventmimo::simulation::{
    LinkParams, PrecoderKind, RealizationSeed, Scheme, SimConfig, TriggerPolicy, simulate,
};
use eventmimo::trigger::DriftForm;
use std::collections::HashMap;
use std::path::Path;
use std::process::Command;

#[path = "common/table.rs"]
mod table;
use table::{number, periodic_transmissions, rows};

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

/// The metrics of `scheme` over realizations `0..runs` at the stream key of point `point`
/// of sweep `sweep` (experiment seed, sweep index in the high 32 bits and point index in the
/// low ones: the documented key of `experiments::point_key`), by direct `simulate` calls:
/// the mean over realizations of the mean deviation and input power, slots over
/// transmissions, and the transmissions.
fn direct(
    channel: ChannelParams,
    scheme: &Scheme,
    (seed, sweep, point): (u64, u64, u64),
    runs: u64,
) -> (f64, f64, f64, u64) {
    let mut config = SimConfig::new(
        Model::paper(),
        LinkParams {
            snr_db: 10.0,
            ..LinkParams::default()
        },
        Scenario::default(),
    )
    .unwrap();
    config.channel = channel;
    let (mut deviation, mut input, mut slots, mut transmissions) = (0.0, 0.0, 0, 0);
    for realization in 0..runs {
        let m = simulate(
            &config,
            scheme,
            RealizationSeed {
                seed,
                point: (sweep << 32) | point,
                realization,
            },
        )
        .unwrap()
        .metrics;
        deviation += m.mean_deviation / runs as f64;
        input += m.mean_input_power / runs as f64;
        slots += m.slots;
        transmissions += m.transmissions;
    }
    (
        deviation,
        input,
        slots as f64 / transmissions as f64,
        transmissions,
    )
}

/// One point of each link-model sweep of `experiments/channels.toml`, as the CLI writes it,
/// is what a loop of `simulate` calls written here gives with that link model set directly
/// in `ChannelParams` — the proposed scheme at L_max = 1, then the baseline at the interval
/// the proposed scheme's row reports — and at every point the baseline's transmissions are
/// the count of its schedule at that interval (a closed form: nothing simulated). The means
/// agree to rounding: Welford's running mean against a plain sum of 6 terms of order one
/// differs by a few ulps, so 10⁻¹² relative; counts and intervals (ratios of the same
/// integers) exactly. Nothing is pinned: the CSI-error point is on the Rayleigh link, and a
/// change of the estimate changes both sides alike.
#[test]
fn a_point_of_each_sweep_is_its_direct_simulation() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("channels");
    let runs = 6;
    run(
        Path::new("experiments/channels.toml"),
        &out,
        &runs.to_string(),
    );
    let seed = 20200315;
    let slots = 500;
    let rician = ChannelParams {
        rician_k: Some(3.0),
        ..ChannelParams::default()
    };
    let correlated = ChannelParams {
        leader_correlation: 0.7,
        follower_correlation: 0.7,
        ..ChannelParams::default()
    };
    let mobile = ChannelParams {
        doppler_hz: Some(2.0),
        csi_delay: 1,
        ..ChannelParams::default()
    };
    let estimated = ChannelParams {
        csi_error: 0.2,
        ..ChannelParams::default()
    };
    let lossy = ChannelParams {
        erasure_probability: 0.3,
        ..ChannelParams::default()
    };
    // (sweep name, its index in the file, the point's index, its field's column and value,
    // the link model it stands for)
    let cases = [
        ("rician", 0, 2, "channel.rician_k", 3.0, rician),
        ("correlation", 1, 3, "correlation", 0.7, correlated),
        ("mobility", 2, 4, "channel.doppler_hz", 2.0, mobile),
        ("csi_error", 3, 3, "channel.csi_error", 0.2, estimated),
        ("erasure", 4, 3, "channel.erasure_probability", 0.3, lossy),
    ];
    for (sweep, index, point, field, value, channel) in cases {
        let table = rows(&std::fs::read_to_string(out.join(format!("{sweep}.csv"))).unwrap());
        // Every point: the baseline runs at the proposed scheme's interval of that point.
        for pair in table.chunks(2) {
            let (proposed, baseline) = (&pair[0], &pair[1]);
            assert_eq!(
                (&*proposed["scheme"], &*baseline["scheme"]),
                ("proposed", "baseline")
            );
            assert_eq!(proposed[field], baseline[field]);
            let interval = number(proposed, "interval_slots");
            assert_eq!(
                number(baseline, "transmissions") as u64,
                runs * periodic_transmissions(interval, slots),
                "{sweep} at {field} = {}: the baseline's schedule at ΔT/T_s = {interval}",
                proposed[field]
            );
        }
        let at: Vec<&HashMap<String, String>> =
            table.iter().filter(|r| number(r, field) == value).collect();
        assert_eq!(
            at.len(),
            2,
            "{sweep}: one row per scheme at {field} = {value}"
        );
        let proposed = Scheme {
            trigger: TriggerPolicy::Event {
                l_max: 1.0,
                drift: DriftForm::Exact,
            },
            precoder: PrecoderKind::LyapunovDrift,
            plant: eventmimo::airframe::PlantKind::Linear,
        };
        let interval = number(at[0], "interval_slots");
        let baseline = Scheme {
            trigger: TriggerPolicy::Periodic { interval },
            precoder: PrecoderKind::WaterFilling,
            plant: eventmimo::airframe::PlantKind::Linear,
        };
        for (row, scheme, name) in [(at[0], proposed, "proposed"), (at[1], baseline, "baseline")] {
            assert_eq!(row["scheme"], name);
            let (deviation, input, interval, transmissions) =
                direct(channel.clone(), &scheme, (seed, index, point), runs);
            let close = |column: &str, expected: f64| {
                let got = number(row, column);
                assert!(
                    (got - expected).abs() <= 1e-12 * expected.abs(),
                    "{sweep} {name} {column}: CSV {got}, direct {expected}"
                );
            };
            close("deviation_mean", deviation);
            close("input_power_mean", input);
            assert_eq!(number(row, "interval_slots"), interval, "{sweep} {name}");
            assert_eq!(
                number(row, "transmissions") as u64,
                transmissions,
                "{sweep} {name}"
            );
        }
    }
}
