//! Parts of one's own in a whole experiment (issue 26): a precoder, trigger or channel model
//! registered by name runs every sweep, match and calibration a built-in one runs, and gives
//! the built-in's numbers bit for bit when it computes what the built-in computes.

use eventmimo::estimation::Prior;
use eventmimo::experiments::{Experiment, ExperimentResults, NoStore, run_experiment};
use eventmimo::link::{ChannelMatrix, ChannelModel, LinkAllocator, PrecoderMatrix, RayleighFading};
use eventmimo::model::Model;
use eventmimo::precoding::{Allocation, LyapunovDrift, Precoder, PrecodingError};
use eventmimo::streams::Streams;
use eventmimo::trigger::{SlotState, ThresholdTrigger, Trigger};
use nalgebra::{DefaultAllocator, Dim, DimSub, U1};

/// F* behind a type of one's own: what the built-in `lyapunov_drift` computes, through the
/// registered, dynamically dispatched path.
struct MyDrift;

impl<NF: Dim, NL: DimSub<U1>> Precoder<NF, NL> for MyDrift
where
    DefaultAllocator: LinkAllocator<NF, NL>,
{
    fn precode(
        &mut self,
        h: &ChannelMatrix<NF, NL>,
        prior: &Prior,
        noise_variance: f64,
        power: f64,
        f: &mut PrecoderMatrix<NL>,
    ) -> Result<Allocation, PrecodingError> {
        LyapunovDrift.precode(h, prior, noise_variance, power, f)
    }
}

/// `E[L] > L_max` behind a type of one's own: the built-in `threshold` trigger's rule.
struct MyThreshold(ThresholdTrigger);

impl Trigger for MyThreshold {
    fn decide(&mut self, model: &Model, state: &SlotState<'_>) -> bool {
        self.0.decide(model, state)
    }
}

/// The paper's Rayleigh channel behind a type of one's own.
struct MyRayleigh;

impl<NF: Dim, NL: Dim> ChannelModel<NF, NL> for MyRayleigh
where
    DefaultAllocator: nalgebra::allocator::Allocator<NF, NL>,
{
    fn draw(&mut self, slot: u64, streams: &Streams, h: &mut ChannelMatrix<NF, NL>) {
        ChannelModel::<NF, NL>::draw(&mut RayleighFading, slot, streams, h);
    }
}

fn run(experiment: &Experiment) -> ExperimentResults {
    experiment.check_parts().unwrap();
    run_experiment(experiment, &|_| {}, &NoStore).unwrap()
}

/// The paper's experiment with `from` replaced by `to` in its file, and fewer runs.
fn paper_with(from: &str, to: &str, runs: u64) -> Experiment {
    let text = eventmimo::experiments::PAPER_EXPERIMENT.replace(from, to);
    assert_ne!(
        text,
        eventmimo::experiments::PAPER_EXPERIMENT,
        "{from} is in paper.toml"
    );
    let e = Experiment::from_toml(&text).unwrap();
    e.with_values(&[("runs", Some(toml::Value::Integer(runs as i64)))])
        .unwrap()
}

fn same_numbers(a: &ExperimentResults, b: &ExperimentResults) {
    assert_eq!(a.sweeps.len(), b.sweeps.len());
    for (sa, sb) in a.sweeps.iter().zip(&b.sweeps) {
        for (pa, pb) in sa.points.iter().zip(&sb.points) {
            for (x, y) in pa.schemes.iter().zip(&pb.schemes) {
                assert_eq!(
                    x.realizations, y.realizations,
                    "{} at {:?}",
                    x.scheme, pa.point
                );
                assert_eq!(x.deviation, y.deviation);
                assert_eq!(x.input_power, y.input_power);
                assert_eq!(x.configured_interval, y.configured_interval);
                assert_eq!(x.calibration, y.calibration);
                assert_eq!(x.sensitivity, y.sensitivity);
            }
        }
    }
    let traces = |r: &ExperimentResults| {
        r.trajectory
            .as_ref()
            .map(|t| t.iter().map(|t| t.records.clone()).collect::<Vec<_>>())
    };
    assert_eq!(traces(a), traces(b));
}

#[test]
fn a_newtype_of_f_star_gives_the_papers_numbers_bit_for_bit_with_its_matched_baseline() {
    let builtin = paper_with("name = \"paper\"", "name = \"paper\"\n", 12);
    let own = paper_with(
        "precoder = \"lyapunov_drift\"",
        "precoder = \"my_drift\"",
        12,
    )
    .with_precoder("my_drift", "1", || MyDrift)
    .unwrap();
    let (a, b) = (run(&builtin), run(&own));
    same_numbers(&a, &b);
    // The baseline was matched to the scheme of one's own: its interval is that scheme's.
    let p = &b.sweeps[0].points[3];
    let proposed = p.schemes[0].transmissions as f64 / p.schemes[0].runs as f64;
    assert!(proposed > 0.0);
    assert!(p.schemes[1].configured_interval.is_some());
}

#[test]
fn an_unregistered_or_builtin_named_part_is_refused_naming_the_field() {
    let e = paper_with(
        "precoder = \"lyapunov_drift\"",
        "precoder = \"my_drift\"",
        2,
    );
    let message = e.check_parts().unwrap_err().to_string();
    assert!(message.starts_with("scheme[0].precoder"), "{message}");
    assert!(
        message.contains("lyapunov_drift") && message.contains("with_precoder"),
        "{message}"
    );
    let shadow = Experiment::paper().with_precoder("water_filling", "1", || MyDrift);
    let message = shadow.unwrap_err().to_string();
    assert!(message.contains("built-in precoder"), "{message}");
    // A typo in a file is a name of no part: the same message, before anything runs.
    let text = eventmimo::experiments::PAPER_EXPERIMENT
        .replace("trigger = \"event\"", "trigger = \"evnet\"");
    let message = Experiment::from_toml(&text).unwrap_err().to_string();
    assert!(message.starts_with("scheme[0].trigger"), "{message}");
    assert!(
        message.contains("event, threshold") && message.contains("drift"),
        "{message}"
    );
    let text = text.replace("drift = \"exact\"\n", "");
    let message = Experiment::from_toml(&text)
        .unwrap()
        .check_parts()
        .unwrap_err()
        .to_string();
    assert!(message.starts_with("scheme[0].trigger"), "{message}");
    assert!(
        message.contains("event, threshold") && message.contains("with_trigger"),
        "{message}"
    );
}

#[test]
fn a_trigger_of_ones_own_is_calibrated_to_its_reference_as_the_builtin_threshold_is() {
    // The threshold trigger calibrated to a periodic scheme of 8 slots, once built in and
    // once of one's own.
    let text = |trigger: &str| {
        format!(
            "name = \"calibrated\"\nruns = 40\n[scenario]\nhorizon = 20.0\n\
             [[scheme]]\nname = \"every8\"\ntrigger = \"periodic\"\nprecoder = \"water_filling\"\ninterval = 8.0\n\
             [[scheme]]\nname = \"mine\"\ntrigger = \"{trigger}\"\nprecoder = \"lyapunov_drift\"\nmatch_interval = \"every8\"\n\
             [[sweep]]\nname = \"s\"\nsnr_db = [0.0, 10.0]\nl_max = 1.0\n"
        )
    };
    let builtin = Experiment::from_toml(&text("threshold")).unwrap();
    let own = Experiment::from_toml(&text("my_threshold"))
        .unwrap()
        .with_trigger("my_threshold", "1", |l_max| {
            MyThreshold(ThresholdTrigger { l_max })
        })
        .unwrap();
    let (a, b) = (run(&builtin), run(&own));
    same_numbers(&a, &b);
    for point in &b.sweeps[0].points {
        let mine = &point.schemes[1];
        let calibration = mine.calibration.as_ref().expect("calibrated");
        let interval = mine.runs as f64 * 200.0 / mine.transmissions as f64;
        let target = 8.0;
        assert!(calibration.within_tolerance, "{calibration:?}");
        assert!(
            (interval - target).abs()
                <= eventmimo::experiments::calibration::MATCH_TOLERANCE * target + 1e-12,
            "interval {interval} vs {target}"
        );
    }
}

#[test]
fn a_channel_model_of_ones_own_replaces_the_fading_model_and_keeps_csi_on_top() {
    let text = |model: &str| {
        format!(
            "name = \"own-channel\"\nruns = 6\n[scenario]\nhorizon = 10.0\n[channel]\n{model}csi_error = 0.2\nerasure_probability = 0.1\n\
             [[scheme]]\nname = \"proposed\"\ntrigger = \"event\"\nprecoder = \"lyapunov_drift\"\n\
             [[scheme]]\nname = \"baseline\"\ntrigger = \"periodic\"\nprecoder = \"water_filling\"\ninterval = \"proposed\"\n\
             [[sweep]]\nname = \"s\"\nsnr_db = [10.0]\nl_max = 1.0\n"
        )
    };
    let builtin = Experiment::from_toml(&text("")).unwrap();
    let own = Experiment::from_toml(&text("model = \"my_rayleigh\"\n"))
        .unwrap()
        .with_channel("my_rayleigh", "1", || MyRayleigh)
        .unwrap();
    same_numbers(&run(&builtin), &run(&own));
    // The layers of the built-in fading model do not apply to one's own: refused, named.
    let layered = Experiment::from_toml(&text("model = \"my_rayleigh\"\nrician_k = 2.0\n"));
    let message = layered.unwrap_err().to_string();
    assert!(message.starts_with("channel.rician_k"), "{message}");
}

#[test]
fn the_parts_versions_join_the_experiments_identity() {
    let e = |version: &str| {
        paper_with(
            "precoder = \"lyapunov_drift\"",
            "precoder = \"my_drift\"",
            2,
        )
        .with_precoder("my_drift", version, || MyDrift)
        .unwrap()
    };
    let (one, two) = (e("1"), e("2"));
    let id = |x: &Experiment| eventmimo::cluster::identity(x.file(), &x.part_ids()).unwrap();
    assert_ne!(id(&one), id(&two));
    assert!(
        id(&one).contains("\"my_drift\", version \"1\""),
        "{}",
        id(&one)
    );
    // Without parts of one's own the identity is the file's, as before.
    let paper = Experiment::paper();
    assert!(!id(&paper).contains("of one's own"));
}
