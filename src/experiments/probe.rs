//! Probe: the channel matrix a realization's slot loop uses in one slot, drawn alone — for
//! checking a channel model, or a precoder of one's own, against exactly what the loop sees.
//!
//! ```text
//! key    = (seed, point_key(sweep, point), realization)   (the traced realization: u64::MAX)
//! H_slot = the point's fading model, started on the key's streams, drawn at slot + d
//! ```
//!
//! With outdated CSI (`channel.csi_delay = d`) the transmission of slot k goes through the
//! process's slot `k + d` ([`crate::link::Csi::true_slot`]) while the leader precodes for its
//! estimate of slot k: the matrix returned is the one the transmission goes through, the one
//! the follower's observation `y = H F x_L + z` is made with. Every slot's channel is
//! positioned by its slot in the streams, so drawing one slot alone gives the bits the loop
//! draws in it when it transmits there.

use super::plan::{TRAJECTORY_KEY, config_at, point_key};
use super::{Experiment, Point};
use crate::link::{C64, ChannelMatrix, ChannelModel, FadingAllocator, Sampling};
use crate::simulation::{RealizationSeed, SimConfig};
use crate::streams::Streams;
use nalgebra::{DefaultAllocator, Dim, Dyn, OMatrix, U8};
use thiserror::Error;

/// Why [`draw_channel`] drew nothing: the argument out of range, named first in the message.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum ProbeError {
    /// No sweep has this index.
    #[error("sweep: the experiment has {count} sweep(s), indices 0 … {count} − 1, got {given}")]
    Sweep {
        /// The index asked for.
        given: usize,
        /// How many sweeps the experiment has.
        count: usize,
    },
    /// The sweep has no point of this index.
    #[error("point: sweep \"{sweep}\" has {count} point(s), indices 0 … {count} − 1, got {given}")]
    Point {
        /// The sweep's name (`trajectory` for the traced realization).
        sweep: String,
        /// The index asked for.
        given: usize,
        /// How many points it has.
        count: usize,
    },
    /// No sweep was named and the experiment traces no realization.
    #[error("sweep: the experiment has no [trajectory] to stand for a missing sweep; name a sweep")]
    NoTrajectory,
    /// The slot lies beyond the realization's horizon.
    #[error("slot: a realization at this point has {slots} slot(s), 0 … {slots} − 1, got {given}")]
    Slot {
        /// The slot asked for.
        given: u64,
        /// The realization's slots.
        slots: u64,
    },
    /// Spectral sampling draws singular values, not a matrix.
    #[error(
        "link.sampling: \"spectral\" draws only the singular values of a slot's channel, not \
         the matrix; set link.sampling = \"dense\" to draw it"
    )]
    Spectral,
    /// A formation of several followers has one channel per follower.
    #[error(
        "formation: the experiment flies {followers} followers, each with a channel of its own; \
         draw_channel serves one follower"
    )]
    Formation {
        /// How many followers fly.
        followers: usize,
    },
}

/// The channel `H` (`N_F × N_L`) through which the transmission of slot `slot` goes in
/// realization `realization` of point `point` of sweep `sweep` (`None`: the traced
/// realization of Fig. 2, whose one point is 0 and whose key is the trajectory's), as the
/// slot loop draws it: the point's configuration (its own environment when the sweep varies
/// fields), the streams of the key `(seed, point_key(sweep, point), realization)`, the
/// point's fading model started on them and drawn at `slot + csi_delay` (module docs). The
/// arguments are checked before anything is drawn. The 8×8 arrays are drawn on fixed-size
/// matrices, as the loop draws them, so the bits are the loop's.
pub fn draw_channel(
    experiment: &Experiment,
    sweep: Option<usize>,
    point: usize,
    realization: u64,
    slot: u64,
) -> Result<ChannelMatrix<Dyn, Dyn>, ProbeError> {
    let (config, key) = match sweep {
        Some(s) => {
            let count = experiment.sweeps.len();
            let found = experiment.sweeps.get(s);
            let found = found.ok_or(ProbeError::Sweep { given: s, count })?;
            let p = points_get(&found.points, point, &found.name)?;
            let config = config_at(experiment, p, found.environments.get(point));
            (config, point_key(s, point))
        }
        None => {
            let spec = experiment.trajectory.as_ref();
            let spec = spec.ok_or(ProbeError::NoTrajectory)?;
            let p = points_get(std::slice::from_ref(&spec.point), point, "trajectory")?;
            (config_at(experiment, p, None), TRAJECTORY_KEY)
        }
    };
    let slots = config.slots();
    if slot >= slots {
        return Err(ProbeError::Slot { given: slot, slots });
    }
    if config.link.sampling == Sampling::Spectral {
        return Err(ProbeError::Spectral);
    }
    // One follower, in a formation or not, is drawn on the unindexed streams (the file gives
    // the first follower the streams of index 0) with its own receive antennas.
    let nf = match &config.formation {
        Some(f) if f.len() > 1 => return Err(ProbeError::Formation { followers: f.len() }),
        Some(f) => f.followers()[0].antennas,
        None => config.link.follower_antennas,
    };
    let nl = config.link.leader_antennas;
    let streams = Streams::new(RealizationSeed {
        seed: experiment.seed,
        point: key,
        realization,
    });
    let true_slot = config.channel.csi().true_slot(slot);
    let at = Drawn {
        config: &config,
        streams: &streams,
        true_slot,
    };
    Ok(if (nf, nl) == (8, 8) {
        dynamic(&at.draw(U8, U8))
    } else {
        at.draw(Dyn(nf), Dyn(nl))
    })
}

/// What fixes a slot's draw: the point's configuration, the realization's streams and the
/// slot of the fading process.
struct Drawn<'a> {
    config: &'a SimConfig,
    streams: &'a Streams,
    true_slot: u64,
}

impl Drawn<'_> {
    /// The configuration's fading model for `nf × nl` arrays, started on the streams and
    /// drawn at the slot.
    fn draw<NF: Dim, NL: Dim>(&self, nf: NF, nl: NL) -> ChannelMatrix<NF, NL>
    where
        DefaultAllocator: FadingAllocator<NF, NL>,
    {
        let config = self.config;
        let ts = config.model.params().sample_time;
        let mut model = config.channel.fading(ts, config.slots(), nf, nl);
        model.start(self.streams);
        let mut h = OMatrix::from_element_generic(nf, nl, C64::new(0.0, 0.0));
        model.draw(self.true_slot, self.streams, &mut h);
        h
    }
}

fn points_get<'a>(points: &'a [Point], point: usize, sweep: &str) -> Result<&'a Point, ProbeError> {
    points.get(point).ok_or_else(|| ProbeError::Point {
        sweep: sweep.to_string(),
        given: point,
        count: points.len(),
    })
}

fn dynamic<NF: Dim, NL: Dim>(h: &ChannelMatrix<NF, NL>) -> ChannelMatrix<Dyn, Dyn>
where
    DefaultAllocator: FadingAllocator<NF, NL>,
{
    ChannelMatrix::<Dyn, Dyn>::from_fn(h.nrows(), h.ncols(), |i, j| h[(i, j)])
}

#[cfg(test)]
mod tests {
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
            params: config.channel,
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
        let baseline =
            experiment.with_values(&[("scheme.1.interval", Some(toml::Value::Float(7.0)))]);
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
        assert!(
            message(draw_channel(&formation, Some(0), several, 0, 0)).starts_with("formation: ")
        );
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
}
