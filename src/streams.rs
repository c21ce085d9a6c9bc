//! Random streams: every random number of a realization comes from an independent ChaCha8
//! stream keyed by (experiment seed, sweep point, realization) and a stream id (purpose,
//! index), so that a realization is reproducible on its own, on any thread, and a model
//! switched on draws from a stream of its own without changing any other draw.
//!
//! ```text
//! key = (seed, point, realization)      stream id = purpose code + index·2³²
//! at(purpose, position) = xoshiro256++ seeded by the 256 bits at word 2²⁰·position
//! ```
//!
//! ChaCha only keys: each stream, and each position in the position-keyed ones (a slot, a
//! node of a time-correlated process), seeds a xoshiro256++ generator that draws the numbers
//! at a third of ChaCha's cost per normal (Blackman & Vigna 2021). Positioning by slot is what
//! lets two schemes of a realization see the same channel in a slot where both transmit, and
//! a slot without a transmission draw nothing.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

/// The key of one realization's random streams: (experiment seed, sweep point, realization).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct RealizationSeed {
    /// The experiment's seed.
    pub seed: u64,
    /// The sweep point's index.
    pub point: u64,
    /// The realization's index within the point.
    pub realization: u64,
}

impl From<u64> for RealizationSeed {
    fn from(seed: u64) -> Self {
        Self {
            seed,
            point: 0,
            realization: 0,
        }
    }
}

/// What a random stream is used for. Each purpose (and index, e.g. a follower) is an
/// independent ChaCha stream; a model of one's own takes [`Purpose::Custom`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Purpose {
    /// Plant noise of leader and follower, in slot order.
    PlantNoise,
    /// The i.i.d. channel of each slot (positioned by slot).
    Channel,
    /// Receiver noise of each transmission (positioned by slot).
    ReceiverNoise,
    /// The model-matched leader's white input and initial error.
    LeaderInput,
    /// The line-of-sight angles of a Rician channel, drawn once per realization.
    LosAngles,
    /// The nodes of a time-correlated channel process (positioned by node).
    ChannelProcess,
    /// The leader's channel-estimation error (positioned by slot).
    CsiError,
    /// Whether a transmission is lost (positioned by slot).
    Erasure,
    /// The nodes of a Gilbert–Elliott loss chain (positioned by node).
    ErasureProcess,
    /// The singular values of a spectrally sampled i.i.d. Rayleigh channel (positioned by
    /// slot; issue 14's `sampling = "spectral"`).
    ChannelSpectrum,
    /// A purpose of one's own (a user's model), numbered.
    Custom(u16),
}

impl Purpose {
    /// The stream id's low word: the paper's three purposes keep their historical codes, so
    /// its numbers do not move.
    fn code(self) -> u64 {
        match self {
            Purpose::PlantNoise => 1,
            Purpose::Channel => 2,
            Purpose::ReceiverNoise => 3,
            Purpose::LeaderInput => 4,
            Purpose::LosAngles => 5,
            Purpose::ChannelProcess => 6,
            Purpose::CsiError => 7,
            Purpose::Erasure => 8,
            Purpose::ErasureProcess => 9,
            Purpose::ChannelSpectrum => 10,
            Purpose::Custom(n) => 1 << 16 | u64::from(n),
        }
    }
}

/// 32-bit words reserved per position in the position-keyed streams; a channel and its noise
/// use a few hundred, so a position never reads into the next one's.
const WORDS_PER_POSITION: u128 = 1 << 20;

/// The random streams of one realization.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Streams {
    seed: RealizationSeed,
    index: u32,
}

impl Streams {
    /// The streams of the realization with key `seed`.
    pub fn new(seed: RealizationSeed) -> Self {
        Self { seed, index: 0 }
    }

    /// The same realization's streams with index `index` (0 is the paper's): independent
    /// copies of every purpose, e.g. one per follower of a formation.
    pub fn indexed(self, index: u32) -> Self {
        Self { index, ..self }
    }

    /// The realization's key.
    pub fn seed(&self) -> RealizationSeed {
        self.seed
    }

    fn key_stream(&self, purpose: Purpose) -> ChaCha8Rng {
        let mut key = [0u8; 32];
        key[..8].copy_from_slice(&self.seed.seed.to_le_bytes());
        key[8..16].copy_from_slice(&self.seed.point.to_le_bytes());
        key[16..24].copy_from_slice(&self.seed.realization.to_le_bytes());
        let mut rng = ChaCha8Rng::from_seed(key);
        rng.set_stream(purpose.code() | u64::from(self.index) << 32);
        rng
    }

    /// The generator of `purpose` at `position` (a slot, or a node of a process): the same
    /// numbers whenever it is asked for, whatever was drawn before.
    pub fn at(&self, purpose: Purpose, position: u64) -> Xoshiro256PlusPlus {
        let mut key = self.key_stream(purpose);
        key.set_word_pos(u128::from(position) * WORDS_PER_POSITION);
        drawing_generator(&mut key)
    }

    /// The generator of `purpose` from its start, for numbers drawn in sequence.
    pub fn sequential(&self, purpose: Purpose) -> Xoshiro256PlusPlus {
        drawing_generator(&mut self.key_stream(purpose))
    }
}

/// The generator that draws a stream's numbers, seeded with 256 bits of its ChaCha key
/// stream (at the current position): the keys stay ChaCha's, collision-free by
/// construction, and the bulk of the numbers comes cheaply.
fn drawing_generator(key_stream: &mut ChaCha8Rng) -> Xoshiro256PlusPlus {
    let mut seed = [0u8; 32];
    rand::Rng::fill_bytes(key_stream, &mut seed);
    Xoshiro256PlusPlus::from_seed(seed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    /// Positions, purposes, indices and each part of the key give other numbers; the same
    /// ones give the same numbers, in any order of asking.
    #[test]
    fn streams_are_keyed_by_everything_and_nothing_else() {
        let seed = RealizationSeed {
            seed: 3,
            point: 1,
            realization: 2,
        };
        let s = Streams::new(seed);
        let first = |mut g: Xoshiro256PlusPlus| g.random::<u64>();
        let base = first(s.at(Purpose::Channel, 7));
        let _ = first(s.at(Purpose::Channel, 8));
        assert_eq!(first(s.at(Purpose::Channel, 7)), base);
        let others = [
            first(s.at(Purpose::Channel, 8)),
            first(s.at(Purpose::ReceiverNoise, 7)),
            first(s.at(Purpose::Custom(2), 7)),
            first(s.indexed(1).at(Purpose::Channel, 7)),
            first(Streams::new(RealizationSeed { seed: 4, ..seed }).at(Purpose::Channel, 7)),
            first(Streams::new(RealizationSeed { point: 0, ..seed }).at(Purpose::Channel, 7)),
            first(
                Streams::new(RealizationSeed {
                    realization: 0,
                    ..seed
                })
                .at(Purpose::Channel, 7),
            ),
        ];
        for (i, v) in others.iter().enumerate() {
            assert_ne!(*v, base, "variant {i}");
        }
        // Position 0 is the sequential stream's start.
        assert_eq!(
            first(s.sequential(Purpose::PlantNoise)),
            first(s.at(Purpose::PlantNoise, 0))
        );
    }
}
