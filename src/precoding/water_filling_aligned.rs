//! The baseline's capacity powers on F*'s pairing (SPEC 11): what the pairing of channel and
//! prior modes earns without the control-aware water level.
//!
//! ```text
//! F = Σ_{i≤r} √pᵢ vᵢ sᵢᵀ,   pᵢ = [w − σ²/πᵢ²]⁺,   Σ pᵢ = P
//! ```
//!
//! Stream i carries the prior's i-th eigen-direction `sᵢ` (as in F*), not state component i
//! (as in the baseline); the powers are the baseline's.

use super::{
    Allocation, Precoder, PrecodingError, allocation, capacity_powers, channel_modes, check_inputs,
    stream_information, write_aligned,
};
use crate::estimation::{InformationMatrix, Prior};
use crate::link::{ChannelMatrix, LinkAllocator, PrecoderMatrix};
use nalgebra::{DefaultAllocator, Dim, DimSub, U1};

/// Capacity water-filling powers on the pairing of F*: channel mode i carries the prior's
/// i-th eigen-direction (SPEC 11).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WaterFillingAligned;

impl<NF: Dim, NL: Dim> Precoder<NF, NL> for WaterFillingAligned
where
    NL: DimSub<U1>,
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
        check_inputs(h, noise_variance, power)?;
        let modes_of_prior = prior.modes()?;
        let modes = channel_modes(h)?;
        let (level, powers) = capacity_powers(&modes, noise_variance, power);
        write_aligned(&modes, &modes_of_prior.vectors, &powers, f);
        let information = stream_information(&modes, &powers, noise_variance);
        Ok(allocation(
            level,
            powers,
            InformationMatrix::PriorEigenbasis(information),
        ))
    }

    /// `F = V·M(Π, Σ)` (module docs): spectral sampling stands for the channel.
    fn singular_value_form(&self) -> bool {
        true
    }
}
