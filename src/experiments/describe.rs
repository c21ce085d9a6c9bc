//! The resolved experiment written back as a person would write it: the experiment file's
//! format with every default filled in, each sweep's points listed and each match spelt out
//! (what `eventmimo check` prints).

use super::{Experiment, IntervalSpec, Matching, TriggerSpec};
use crate::link::{ChannelParams, Sampling};
use crate::plant::{INPUT_DIM, STATE_DIM};
use crate::scenario::LeaderInput;
use crate::trigger::DriftForm;
use nalgebra::SMatrix;
use std::fmt::Write as _;

/// Free text as a TOML string, quotes and backslashes escaped. (Names need no escaping: they
/// are letters, digits, `_` and `-`.)
fn quoted(text: &str) -> String {
    toml::Value::String(text.to_string()).to_string()
}

/// A number in the shortest form that reads back to it.
fn num(v: f64) -> String {
    let text = format!("{v:?}");
    text.strip_suffix(".0").map(str::to_string).unwrap_or(text)
}

/// A matrix in the file's shorthand: `s` for `s·I`, a list for a diagonal, rows otherwise.
fn matrix<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> String {
    let diagonal = R == C && (0..R).all(|i| (0..C).all(|j| i == j || m[(i, j)] == 0.0));
    if diagonal {
        let d: Vec<f64> = (0..R).map(|i| m[(i, i)]).collect();
        if d.iter().all(|&x| x == d[0]) {
            return num(d[0]);
        }
        return format!(
            "[{}]",
            d.iter().map(|&x| num(x)).collect::<Vec<_>>().join(", ")
        );
    }
    let rows: Vec<String> = (0..R)
        .map(|i| {
            let row: Vec<String> = (0..C).map(|j| num(m[(i, j)])).collect();
            format!("[{}]", row.join(", "))
        })
        .collect();
    format!("[{}]", rows.join(", "))
}

/// The experiment as TOML-like text: valid TOML for every section but the points, which
/// are listed as inline tables under their sweep.
pub fn describe(e: &Experiment) -> String {
    let mut t = String::new();
    let slots = e.scenario.slots(e.model.params().sample_time);
    let _ = writeln!(
        t,
        "# experiment \"{}\": valid; {} slots per realization, {} slots in all (not counting the searches of calibrated thresholds)",
        e.name,
        slots,
        e.total_slots()
    );
    let _ = writeln!(
        t,
        "name = \"{}\"\nseed = {}\nruns = {}",
        e.name, e.seed, e.runs
    );

    let p = e.model.params();
    let _ = writeln!(t, "\n[model]");
    let _ = writeln!(t, "sample_time = {}", num(p.sample_time));
    let _ = writeln!(t, "gravity = {}", num(p.gravity));
    if let Some(a) = &p.continuous_a {
        let _ = writeln!(t, "continuous_a = {}", matrix(a));
    }
    if let Some(b) = &p.continuous_b {
        let _ = writeln!(t, "continuous_b = {}", matrix::<STATE_DIM, INPUT_DIM>(b));
    }
    let offset: Vec<String> = p.formation_offset.iter().map(|&v| num(v)).collect();
    for (key, value) in [
        ("formation_selector", matrix(&p.formation_selector)),
        ("formation_offset", format!("[{}]", offset.join(", "))),
        ("lyapunov_weight", matrix(&p.lyapunov_weight)),
        ("state_weight", matrix(&p.state_weight)),
        ("input_weight", matrix(&p.input_weight)),
        ("leader_noise", matrix(&p.leader_noise)),
        ("follower_noise", matrix(&p.follower_noise)),
        (
            "leader_input_covariance",
            matrix(&p.leader_input_covariance),
        ),
    ] {
        let _ = writeln!(t, "{key} = {value}");
    }

    let l = &e.link;
    let _ = writeln!(
        t,
        "\n[link]\nleader_antennas = {}\nfollower_antennas = {}\nmax_power = {}\nstate_bound = {}",
        l.leader_antennas,
        l.follower_antennas,
        num(l.max_power),
        num(l.state_bound)
    );
    if l.sampling == Sampling::Spectral {
        let _ = writeln!(t, "sampling = \"spectral\"");
    }

    if e.channel != ChannelParams::default() {
        // The section as TOML, every field the file gave or took by default.
        let mut channel = toml::Table::new();
        channel.insert(
            "channel".into(),
            toml::Value::try_from(e.channel).expect("the channel parameters serialise"),
        );
        let _ = write!(
            t,
            "\n{}",
            toml::to_string(&channel).expect("a table serialises")
        );
    }

    let s = &e.scenario;
    let _ = writeln!(t, "\n[scenario]");
    for (key, value) in [
        ("cruise_speed", s.cruise_speed),
        ("ramp_duration", s.ramp_duration),
        ("swerve_offset", s.swerve_offset),
        ("swerve_start", s.swerve_start),
        ("swerve_end", s.swerve_end),
        ("horizon", s.horizon),
        ("initial_covariance", s.initial_covariance),
    ] {
        let _ = writeln!(t, "{key} = {}", num(value));
    }
    let leader = match s.leader_input {
        LeaderInput::Tracking => "tracking",
        LeaderInput::WhiteNoise => "white_noise",
    };
    let _ = writeln!(t, "leader_input = \"{leader}\"");

    for scheme in &e.schemes {
        let _ = writeln!(t, "\n[[scheme]]\nname = \"{}\"", scheme.name);
        let trigger = match scheme.trigger {
            TriggerSpec::Event { drift } => {
                let form = match drift {
                    DriftForm::Exact => "exact",
                    DriftForm::Paper => "paper",
                };
                format!("trigger = \"event\"\ndrift = \"{form}\"")
            }
            TriggerSpec::Threshold => "trigger = \"threshold\"".into(),
            TriggerSpec::EstimationError => "trigger = \"estimation_error\"".into(),
            TriggerSpec::Periodic(IntervalSpec::Slots(v)) => {
                format!("trigger = \"periodic\"\ninterval = {}", num(v))
            }
            TriggerSpec::Periodic(IntervalSpec::MatchedTo(r)) => format!(
                "trigger = \"periodic\"\ninterval = \"{0}\"   # {0}'s ΔT/Ts at each point",
                e.schemes[r].name
            ),
        };
        let _ = writeln!(t, "{trigger}");
        if let Some(r) = scheme.match_interval {
            let _ = writeln!(
                t,
                "match_interval = \"{0}\"   # L_max calibrated to {0}'s ΔT/Ts at each point",
                e.schemes[r].name
            );
        }
        let _ = writeln!(t, "precoder = \"{}\"", scheme.precoder.name());
    }

    for (k, sweep) in e.sweeps.iter().enumerate() {
        let _ = writeln!(t, "\n[[sweep]]\nname = \"{}\"", sweep.name);
        if let Some(r) = sweep.match_interval {
            let calibrated: Vec<&str> = (0..e.schemes.len())
                .filter(|&i| matches!(e.matching(Some(k), i), Matching::Threshold(_)))
                .map(|i| e.schemes[i].name.as_str())
                .collect();
            let _ = writeln!(
                t,
                "match_interval = \"{}\"   # calibrated here: {}",
                e.schemes[r].name,
                calibrated.join(", ")
            );
        }
        let _ = writeln!(t, "points = [   # {} points", sweep.points.len());
        for point in &sweep.points {
            let fields: String = sweep
                .fields
                .iter()
                .zip(&point.values)
                .map(|(f, v)| format!(", \"{f}\" = {}", num(*v)))
                .collect();
            let _ = writeln!(
                t,
                "  {{ snr_db = {}, l_max = {}{fields} }},",
                num(point.snr_db),
                num(point.l_max)
            );
        }
        let _ = writeln!(t, "]");
    }

    if let Some(traj) = &e.trajectory {
        let _ = writeln!(
            t,
            "\n[trajectory]\nsnr_db = {}\nl_max = {}\nrealization = {}",
            num(traj.point.snr_db),
            num(traj.point.l_max),
            traj.realization
        );
    }
    for f in &e.figures {
        let _ = writeln!(
            t,
            "\n[[figure]]\nname = \"{}\"\nsweep = \"{}\"\nx = \"{}\"\ny = \"{}\"",
            f.name,
            e.sweeps[f.sweep].name,
            f.x.key(&e.sweeps[f.sweep]),
            f.y.name()
        );
        if let Some(r) = &f.reference {
            let _ = writeln!(t, "reference = \"{r}\"");
        }
        if !f.medians {
            let _ = writeln!(t, "medians = false");
        }
    }
    for c in &e.comparisons {
        let _ = writeln!(
            t,
            "\n[[comparison]]\nsection = {}\nquestion = {}\nsweep = \"{}\"\nbetter = \"{}\"\nthan = \"{}\"",
            quoted(&c.section),
            quoted(&c.question),
            e.sweeps[c.sweep].name,
            e.schemes[c.better].name,
            e.schemes[c.than].name
        );
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::{ExperimentFile, PAPER_EXPERIMENT};

    /// The description of the paper's experiment parses back, once its point lists are
    /// turned into the file's `snr_db`/`l_max` lists, into the same experiment.
    #[test]
    fn the_description_reads_back_as_the_same_experiment() {
        let paper = Experiment::paper();
        let text = describe(&paper);
        assert!(text.contains("interval = \"proposed\""), "{text}");
        assert!(text.contains("leader_noise = 1e-5"), "{text}");
        // Replace each sweep's point list by the lists the file format takes.
        let mut file = String::new();
        let mut lines = text.lines().peekable();
        while let Some(line) = lines.next() {
            if line.starts_with("points = [") {
                let mut snr = Vec::new();
                let mut lmax = Vec::new();
                for point in lines.by_ref().take_while(|l| *l != "]") {
                    let fields: Vec<&str> = point
                        .trim_matches(|c| " {},".contains(c))
                        .split(", ")
                        .map(|kv| kv.split(" = ").nth(1).unwrap())
                        .collect();
                    if !snr.contains(&fields[0]) {
                        snr.push(fields[0]);
                    }
                    if !lmax.contains(&fields[1]) {
                        lmax.push(fields[1]);
                    }
                }
                let _ = writeln!(
                    file,
                    "snr_db = [{}]\nl_max = [{}]",
                    snr.join(", "),
                    lmax.join(", ")
                );
            } else {
                let _ = writeln!(file, "{line}");
            }
        }
        let again = ExperimentFile::parse(&file)
            .unwrap_or_else(|e| panic!("{e}\n{file}"))
            .resolve()
            .unwrap();
        let original = ExperimentFile::parse(PAPER_EXPERIMENT)
            .unwrap()
            .resolve()
            .unwrap();
        assert_eq!(again.schemes, original.schemes);
        assert_eq!(again.sweeps, original.sweeps);
        assert_eq!(again.figures, original.figures);
        assert_eq!(again.scenario, original.scenario);
        assert_eq!(again.model.params(), original.model.params());
        assert_eq!(again.link, original.link);
        assert_eq!((again.seed, again.runs), (original.seed, original.runs));
    }
}
