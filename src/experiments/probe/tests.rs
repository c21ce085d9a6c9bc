//! `draw_channel` against the slot loop: a recording channel model inside `simulate_with`
//! sees, in every transmitting slot, the matrix `draw_channel` returns for that slot.

use super::*;
use crate::experiments::run_point;
use crate::link::{ChannelParams, Fading};
use crate::simulation::simulate_with;

/// The configuration's own fading model, recording each matrix the slot loop asks it to
/// draw with the slot it asked for: the loop's channels, seen from inside it.
struct Recording {
    params: ChannelParams,
    ts: f64,
    slots: u64,
    dims: (usize, usize),
    fixed: Option<Fading<U8, U8>>,
    dynamic: Option<Fading<Dyn, Dyn>>,
    drawn: Vec<(u64, ChannelMatrix<Dyn, Dyn>)>,
}

impl ChannelModel<U8, U8> for Recording {
    fn start(&mut self, streams: &Streams) {
        let mut model = self.params.fading(self.ts, self.slots, U8, U8);
        model.start(streams);
        self.fixed = Some(model);
    }
    fn draw(&mut self, slot: u64, streams: &Streams, h: &mut ChannelMatrix<U8, U8>) {
        self.fixed.as_mut().expect("started").draw(slot, streams, h);
        self.drawn.push((slot, dynamic(h)));
    }
    // The estimate of imperfect CSI: not a channel a transmission goes through.
    fn draw_perturbed(
        &mut self,
        slot: u64,
        streams: &Streams,
        h: &mut ChannelMatrix<U8, U8>,
        perturb: impl FnMut(&mut ChannelMatrix<U8, U8>),
    ) {
        let model = self.fixed.as_mut().expect("started");
        model.draw_perturbed(slot, streams, h, perturb);
    }
}

impl ChannelModel<Dyn, Dyn> for Recording {
    fn start(&mut self, streams: &Streams) {
        let (nf, nl) = self.dims;
        let mut model = self.params.fading(self.ts, self.slots, Dyn(nf), Dyn(nl));
        model.start(streams);
        self.dynamic = Some(model);
    }
    fn draw(&mut self, slot: u64, streams: &Streams, h: &mut ChannelMatrix<Dyn, Dyn>) {
        self.dynamic
            .as_mut()
            .expect("started")
            .draw(slot, streams, h);
        self.drawn.push((slot, h.clone()));
    }
    fn draw_perturbed(
        &mut self,
        slot: u64,
        streams: &Streams,
        h: &mut ChannelMatrix<Dyn, Dyn>,
        perturb: impl FnMut(&mut ChannelMatrix<Dyn, Dyn>),
    ) {
        let model = self.dynamic.as_mut().expect("started");
        model.draw_perturbed(slot, streams, h, perturb);
    }
}

/// Runs realization `r` of scheme `scheme` at point `point` of sweep `sweep` through the
/// recording model; checks that it is the realization the experiment's run computes (its
/// metrics are the run's), then that `draw_channel` gives, for every transmitting slot,
/// the matrix the transmission went through. Returns how many slots were checked.
fn check(experiment: &Experiment, sweep: usize, point: usize, r: u64, scheme: usize) -> usize {
    let p = &experiment.sweeps[sweep].points[point];
    let config = config_at(
        experiment,
        p,
        experiment.sweeps[sweep].environments.get(point),
    );
    let mut recording = Recording {
        params: config.channel.clone(),
        ts: config.model.params().sample_time,
        slots: config.slots(),
        dims: (config.link.follower_antennas, config.link.leader_antennas),
        fixed: None,
        dynamic: None,
        drawn: Vec::new(),
    };
    let resolved = experiment.schemes[scheme].at(p, |_| None);
    let mut trigger = resolved.instantiate().unwrap();
    let mut precoder = resolved.precoder;
    let key = RealizationSeed {
        seed: experiment.seed,
        point: point_key(sweep, point),
        realization: r,
    };
    let run = simulate_with(
        &config,
        &mut precoder,
        &mut trigger,
        &mut recording,
        key,
        true,
    )
    .unwrap();
    let computed = run_point(experiment, sweep, point, &|_: u64| {}).unwrap();
    assert_eq!(
        run.metrics, computed.schemes[scheme].realizations[r as usize],
        "the recorded realization is the run's"
    );
    let sent: Vec<u64> = run
        .trace
        .unwrap()
        .iter()
        .filter(|s| s.transmitted)
        .map(|s| s.slot)
        .collect();
    // With outdated, otherwise exact CSI the loop draws the channel the transmission
    // goes through, then the one the leader estimated (`Csi::estimate`).
    let csi = config.channel.csi();
    let per = if csi.delay > 0 && csi.error == 0.0 {
        2
    } else {
        1
    };
    assert_eq!(recording.drawn.len(), per * sent.len());
    for (i, &k) in sent.iter().enumerate() {
        let (asked, through) = &recording.drawn[per * i];
        assert_eq!(*asked, k + csi.delay, "the transmission of slot {k}");
        let probed = draw_channel(experiment, Some(sweep), point, r, k).unwrap();
        assert_eq!(&probed, through, "slot {k}: bit for bit");
    }
    sent.len()
}

fn small(values: &[(&str, toml::Value)]) -> Experiment {
    let mut all = vec![
        ("runs", Some(toml::Value::Integer(3))),
        ("scenario.horizon", Some(toml::Value::Float(8.0))),
    ];
    all.extend(values.iter().map(|(p, v)| (*p, Some(v.clone()))));
    Experiment::paper().with_values(&all).unwrap()
}

#[test]
fn the_paper_channel_is_the_one_its_transmissions_go_through() {
    let experiment = small(&[]);
    // Both paper schemes: the event trigger and the periodic baseline at its interval.
    assert!(check(&experiment, 0, 2, 1, 0) >= 3);
    let baseline = experiment.with_values(&[("scheme.1.interval", Some(toml::Value::Float(7.0)))]);
    assert!(check(&baseline.unwrap(), 1, 0, 2, 1) >= 3);
}

#[test]
fn outdated_csi_returns_the_channel_of_slot_plus_delay_on_any_array() {
    // A time-correlated Rician channel over correlated 4 × 3 arrays (dynamic matrices),
    // the leader precoding for the channel two slots before.
    let experiment = small(&[
        ("link.follower_antennas", toml::Value::Integer(4)),
        ("link.leader_antennas", toml::Value::Integer(3)),
        ("channel.doppler_hz", toml::Value::Float(0.3)),
        ("channel.csi_delay", toml::Value::Integer(2)),
        ("channel.rician_k", toml::Value::Float(1.5)),
        ("channel.leader_correlation", toml::Value::Float(0.4)),
    ]);
    assert!(check(&experiment, 0, 1, 2, 0) >= 3);
    let h = draw_channel(&experiment, Some(0), 1, 2, 0).unwrap();
    assert_eq!(h.shape(), (4, 3));
    // Imperfect, undelayed CSI: the true channel, not the leader's estimate of it.
    let noisy = small(&[("channel.csi_error", toml::Value::Float(0.2))]);
    assert!(check(&noisy, 0, 3, 0, 0) >= 3);
}

#[test]
fn a_sweep_that_varies_the_arrays_draws_each_points_own() {
    // The paper's model, link and schemes, with one sweep over the follower's array.
    let paper = crate::experiments::PAPER_EXPERIMENT;
    let head = &paper[..paper.find("\n[[sweep]]").unwrap()];
    let text = format!(
        "{head}\n[[sweep]]\nname = \"arrays\"\nsnr_db = 10.0\nl_max = 1.0\n\
         [[sweep.vary]]\nfield = \"link.follower_antennas\"\nvalues = [2, 8]\n"
    );
    let experiment = Experiment::from_toml(&text).unwrap();
    let experiment = experiment
        .with_values(&[
            ("runs", Some(toml::Value::Integer(2))),
            ("scenario.horizon", Some(toml::Value::Float(8.0))),
        ])
        .unwrap();
    for point in 0..2 {
        assert!(check(&experiment, 0, point, 1, 0) >= 3);
    }
    let shapes: Vec<_> = (0..2)
        .map(|p| draw_channel(&experiment, Some(0), p, 0, 0).unwrap().shape())
        .collect();
    assert_eq!(shapes, [(2, 8), (8, 8)]);
}

#[test]
fn the_trajectory_has_its_own_key_and_one_point() {
    let experiment = small(&[]);
    let traced = draw_channel(&experiment, None, 0, 0, 5).unwrap();
    let swept = draw_channel(&experiment, Some(0), 0, 0, 5).unwrap();
    assert_ne!(traced, swept, "another point key, other streams");
    assert_eq!(draw_channel(&experiment, None, 0, 0, 5).unwrap(), traced);
    assert_eq!(
        draw_channel(&experiment, None, 1, 0, 5),
        Err(ProbeError::Point {
            sweep: "trajectory".into(),
            given: 1,
            count: 1
        })
    );
}

#[test]
fn arguments_out_of_range_are_refused_naming_them() {
    let experiment = small(&[]);
    let message = |r: Result<_, ProbeError>| r.unwrap_err().to_string();
    let slots = experiment
        .scenario
        .slots(experiment.model.params().sample_time);
    assert!(message(draw_channel(&experiment, Some(2), 0, 0, 0)).starts_with("sweep: "));
    assert!(message(draw_channel(&experiment, Some(0), 99, 0, 0)).starts_with("point: "));
    let last = draw_channel(&experiment, Some(0), 0, 0, slots - 1);
    assert!(last.is_ok());
    assert_eq!(
        draw_channel(&experiment, Some(0), 0, 0, slots),
        Err(ProbeError::Slot {
            given: slots,
            slots
        })
    );
    let spectral = experiment.with_values(&[(
        "link.sampling",
        Some(toml::Value::String("spectral".into())),
    )]);
    assert_eq!(
        draw_channel(&spectral.unwrap(), Some(0), 0, 0, 0),
        Err(ProbeError::Spectral)
    );
    let formation = Experiment::from_toml(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/experiments/formation.toml"
        ))
        .unwrap(),
    )
    .unwrap();
    let several = (0..formation.sweeps[0].points.len())
        .find(|&p| {
            let environment = &formation.sweeps[0].environments[p];
            environment.formation.as_ref().is_some_and(|f| f.len() > 1)
        })
        .unwrap();
    assert!(message(draw_channel(&formation, Some(0), several, 0, 0)).starts_with("formation: "));
    let untraced = Experiment::from_toml(
        "name = \"x\"\n[[scheme]]\nname = \"a\"\ntrigger = \"event\"\nprecoder = \"lyapunov_drift\"\n\
         [[sweep]]\nname = \"s\"\nsnr_db = 10.0\nl_max = 1.0\n",
    )
    .unwrap();
    assert_eq!(
        draw_channel(&untraced, None, 0, 0, 0),
        Err(ProbeError::NoTrajectory)
    );
}
