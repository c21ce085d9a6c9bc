//! What the link tests share: a realization's streams, the composed channel model of a
//! `[channel]` table on 8×8 arrays, and a zero channel to draw into.

use eventmimo::link::{ChannelMatrix, ChannelModel, ChannelParams};
use eventmimo::streams::{RealizationSeed, Streams};
use nalgebra::U8;

/// The streams of realization `realization` of point 0 under seed 17.
pub fn streams(realization: u64) -> Streams {
    Streams::new(RealizationSeed {
        seed: 17,
        point: 0,
        realization,
    })
}

/// A channel model built from `[channel]` parameters for 8×8 arrays over 64 slots.
pub fn model(params: ChannelParams) -> impl ChannelModel<U8, U8> {
    params.validate(0.1).unwrap();
    params.fading(0.1, 64, U8, U8)
}

/// An 8×8 channel of zeros to draw into.
pub fn zero() -> ChannelMatrix<U8, U8> {
    ChannelMatrix::<U8, U8>::zeros()
}
