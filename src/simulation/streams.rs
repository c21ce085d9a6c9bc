//! The random streams of a realization: independent ChaCha8 streams keyed by (seed, sweep
//! point, realization, purpose), each seeding the xoshiro256++ generator that draws its
//! numbers (module docs of [`super`]).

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

/// What a random stream is used for; each purpose is an independent ChaCha stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub(crate) enum Purpose {
    PlantNoise = 1,
    Channel = 2,
    ReceiverNoise = 3,
    LeaderInput = 4,
}

/// 32-bit words reserved per slot in the slot-positioned streams; a channel and its noise
/// use a few hundred, so a slot never reads into the next one's.
pub(crate) const WORDS_PER_SLOT: u128 = 1 << 20;

impl RealizationSeed {
    pub(crate) fn stream(&self, purpose: Purpose) -> ChaCha8Rng {
        let mut key = [0u8; 32];
        key[..8].copy_from_slice(&self.seed.to_le_bytes());
        key[8..16].copy_from_slice(&self.point.to_le_bytes());
        key[16..24].copy_from_slice(&self.realization.to_le_bytes());
        let mut rng = ChaCha8Rng::from_seed(key);
        rng.set_stream(purpose as u64);
        rng
    }
}

/// The generator that draws a stream's numbers, seeded with 256 bits of its ChaCha key
/// stream (at the current position): the keys stay ChaCha's, collision-free by
/// construction, and the bulk of the numbers comes cheaply.
pub(crate) fn drawing_generator(key_stream: &mut ChaCha8Rng) -> Xoshiro256PlusPlus {
    let mut seed = [0u8; 32];
    rand::Rng::fill_bytes(key_stream, &mut seed);
    Xoshiro256PlusPlus::from_seed(seed)
}
