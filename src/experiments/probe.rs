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
    // A channel of one's own or a trace replaces the fading model (issue 26).
    if let Some(own) = config.parts.as_ref().and_then(|p| p.channel.as_ref()) {
        let seed = streams.seed();
        let mut model = (own.make)(&seed);
        // On the array path the slot loop takes: fixed 8×8 matrices, or dynamic ones.
        if (nf, nl) == (8, 8) {
            let mut h = ChannelMatrix::<U8, U8>::zeros();
            ChannelModel::<U8, U8>::start(&mut model, &streams);
            ChannelModel::<U8, U8>::draw(&mut model, true_slot, &streams, &mut h);
            return Ok(dynamic(&h));
        }
        let mut h = ChannelMatrix::<Dyn, Dyn>::zeros(nf, nl);
        ChannelModel::<Dyn, Dyn>::start(&mut model, &streams);
        ChannelModel::<Dyn, Dyn>::draw(&mut model, true_slot, &streams, &mut h);
        return Ok(h);
    }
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
mod tests;
