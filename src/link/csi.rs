//! The leader's channel knowledge (SPEC 10): imperfect (an estimation error of variance
//! σ_e² per entry of the white scattered process) and outdated (the channel d slots ago,
//! under time correlation).
//!
//! ```text
//! true channel of slot k:   H_k = √(K/(K+1)) a_F a_Lᴴ + √(1/(K+1)) R_F^{1/2} X_{k+d} R_L^{1/2}
//! the leader's estimate:    Ĥ_k = √(K/(K+1)) a_F a_Lᴴ + √(1/(K+1)) R_F^{1/2} X̂_k R_L^{1/2}
//!                           X̂_k = (1 − σ_e²) X_k + √(σ_e²(1 − σ_e²)) ξ,   ξ i.i.d. CN(0, 1)
//! its error (d = 0):        E = H_k − Ĥ_k ~ CN(0, σ_e²/(K+1) · R_Lᵀ ⊗ R_F),   independent of Ĥ_k
//! ```
//!
//! The line of sight and the correlation factors are long-term knowledge; what the leader
//! estimates from a pilot is the white process `X`, through its unit-variance entries, by
//! the MMSE estimate: `X̂ ~ CN(0, 1 − σ_e²)` and `X − X̂ ~ CN(0, σ_e²)` are independent. Its
//! estimate is the composed model drawn with `X̂_k` in place of `X_k`
//! ([`ChannelModel::draw_perturbed`]), so the error is the layers' image of `X − X̂`: zero
//! mean, independent of `Ĥ` (the MMSE estimate of `H`), of power per entry σ_e²/(K+1) times
//! the diagonal of `R_Lᵀ ⊗ R_F`, which is 1 for the exponential model: σ_e²/(K+1). `X_k` is
//! the process's own draw of slot k and ξ comes from a stream of its own, so switching the
//! error on changes no other draw; with K = 0 and no correlation `Ĥ_k` is `X̂_k` itself, SPEC
//! 10's `Ĥ ~ CN(0, 1 − σ_e²)`. With a delay the estimate is of `X_k` while the transmission
//! goes through `X_{k+d}`. A channel model of one's own is taken whole for `X`. The follower
//! learns its effective channel `G = HF` from pilots sent through the precoder, so its filter
//! uses the true H: with imperfect CSI the information is computed from `G`, not taken from
//! the precoder's claim about Ĥ.

use super::{C64, ChannelMatrix, ChannelModel};
use crate::streams::{Purpose, Streams};
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim};
use rand_distr::{Distribution, StandardNormal};

/// How the leader knows the channel (SPEC 10): its estimate of the white scattered process
/// has error variance σ_e² per entry, and is `d` slots old; see the module docs for the
/// estimate of the composed channel, whose error has power σ_e²/(K+1) per entry.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Csi {
    /// The estimation-error variance σ_e² per entry of the white scattered process `X`, in
    /// `[0, 1)`.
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

    /// Writes the leader's estimate `Ĥ` of slot `slot`'s channel into `estimate` (the module
    /// docs' `Ĥ_k`): `model` drawn at slot `slot` with `X̂` in place of its white process, `ξ`
    /// from the CSI-error stream of the slot. Without an error it is the channel of slot
    /// `slot`: `channel`, the true one, when there is no delay either.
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
        if self.error > 0.0 {
            let keep = 1.0 - self.error;
            let scale = (self.error * keep / 2.0).sqrt();
            let mut rng = streams.at(Purpose::CsiError, slot);
            model.draw_perturbed(slot, streams, estimate, |white| {
                for entry in white.iter_mut() {
                    let re: f64 = StandardNormal.sample(&mut rng);
                    let im: f64 = StandardNormal.sample(&mut rng);
                    *entry = *entry * keep + C64::new(scale * re, scale * im);
                }
            });
        } else if self.delay > 0 {
            model.draw(slot, streams, estimate);
        } else {
            estimate.copy_from(channel);
        }
    }
}
