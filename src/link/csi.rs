//! The leader's channel knowledge (SPEC 10): imperfect (an estimation error of variance
//! σ_e²) and outdated (the channel d slots ago, under time correlation).
//!
//! ```text
//! true channel of slot k:   H_k = X_{k+d}         (X the fading process)
//! the leader's estimate:    Ĥ_k = (1 − σ_e²) X_k + √(σ_e²(1 − σ_e²)) ξ,   ξ i.i.d. CN(0, 1)
//! ```
//!
//! The estimate is the MMSE one from a pilot through unit-variance entries: for i.i.d.
//! Rayleigh X, `Ĥ ~ CN(0, 1 − σ_e²)` and the error `E = X − Ĥ ~ CN(0, σ_e²)` are independent,
//! SPEC 10's model; for other models the error still has variance σ_e² per entry. The follower
//! learns its effective channel `G = HF` from pilots sent through the precoder, so its filter
//! uses the true H: with imperfect CSI the information is computed from `G`, not taken from
//! the precoder's claim about Ĥ.

use super::{C64, ChannelMatrix, ChannelModel};
use crate::streams::{Purpose, Streams};
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim};
use rand_distr::{Distribution, StandardNormal};

/// How the leader knows the channel.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Csi {
    /// The estimation-error variance σ_e² per entry, in `[0, 1)`.
    pub error: f64,
    /// The delay d in slots between the channel the leader estimated and the one it sends on.
    pub delay: u64,
}

impl Csi {
    /// Whether the leader knows the channel exactly (the paper's assumption).
    pub fn perfect(&self) -> bool {
        self.error == 0.0 && self.delay == 0
    }

    /// The slot of the fading process that carries slot `slot`'s transmission.
    pub fn true_slot(&self, slot: u64) -> u64 {
        slot + self.delay
    }

    /// Writes the leader's estimate of slot `slot`'s channel into `estimate`; `channel` holds
    /// the true one (used when there is no delay).
    pub fn estimate<NF: Dim, NL: Dim, C: ChannelModel<NF, NL>>(
        &self,
        slot: u64,
        model: &mut C,
        streams: &Streams,
        channel: &ChannelMatrix<NF, NL>,
        estimate: &mut ChannelMatrix<NF, NL>,
    ) where
        DefaultAllocator: Allocator<NF, NL>,
    {
        if self.delay > 0 {
            model.draw(slot, streams, estimate);
        } else {
            estimate.copy_from(channel);
        }
        if self.error > 0.0 {
            let keep = 1.0 - self.error;
            let scale = (self.error * keep / 2.0).sqrt();
            let mut rng = streams.at(Purpose::CsiError, slot);
            for entry in estimate.iter_mut() {
                let re: f64 = StandardNormal.sample(&mut rng);
                let im: f64 = StandardNormal.sample(&mut rng);
                *entry = *entry * keep + C64::new(scale * re, scale * im);
            }
        }
    }
}
