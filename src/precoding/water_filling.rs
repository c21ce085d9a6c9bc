//! The baseline's capacity-maximising water-filling `F = VΓ` (Sec. IV; SPEC 8).
//!
//! ```text
//! F = Σ_{i≤r} √pᵢ vᵢ eᵢᵀ,   pᵢ = [w − σ²/πᵢ²]⁺,   Σ pᵢ = P
//! ```
//!
//! Stream i carries state component i, whatever the filter knows: the textbook water-filling
//! of Cover & Thomas (ch. 9), blind to the control state.

use super::{
    Allocation, Precoder, PrecodingError, allocation, capacity_powers, channel_modes, check_inputs,
    stream_information,
};
use crate::estimation::{InformationMatrix, Prior};
use crate::link::{ChannelMatrix, LinkAllocator, PrecoderMatrix};
use nalgebra::{DefaultAllocator, Dim, DimSub, U1};

/// The baseline's capacity-maximising water-filling `F = VΓ` (Sec. IV, SPEC 8), independent
/// of the control state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WaterFilling;

impl<NF: Dim, NL: Dim> Precoder<NF, NL> for WaterFilling
where
    NL: DimSub<U1>,
    DefaultAllocator: LinkAllocator<NF, NL>,
{
    fn precode(
        &mut self,
        h: &ChannelMatrix<NF, NL>,
        _prior: &Prior,
        noise_variance: f64,
        power: f64,
        f: &mut PrecoderMatrix<NL>,
    ) -> Result<Allocation, PrecodingError> {
        check_inputs(h, noise_variance, power)?;
        let modes = channel_modes(h)?;
        let (level, powers) = capacity_powers(&modes, noise_variance, power);
        // Stream i carries state component i: column i of F is √pᵢ vᵢ.
        modes.write_vectors(|i| powers[i] > 0.0, f);
        for (i, &p) in powers[..modes.streams].iter().enumerate() {
            if p > 0.0 {
                f.column_mut(i).scale_mut(p.sqrt());
            }
        }
        let information = stream_information(&modes, &powers, noise_variance);
        Ok(allocation(
            level,
            powers,
            InformationMatrix::Diagonal(information),
        ))
    }

    /// `F = V·M(Π, Σ)` (module docs): spectral sampling stands for the channel.
    fn singular_value_form(&self) -> bool {
        true
    }
}
