//! F*'s pairing with equal power per stream (SPEC 11): what the control-aware water level
//! earns over spreading the budget evenly.
//!
//! ```text
//! F = Σ_{i≤r} √pᵢ vᵢ sᵢᵀ,   pᵢ = P/r'   (r' usable modes: πᵢ > 0, λᵢ > 0)
//! ```

use super::{
    Allocation, Precoder, PrecodingError, allocation, channel_modes, check_inputs,
    stream_information, write_aligned,
};
use crate::estimation::{InformationMatrix, Prior};
use crate::link::{ChannelMatrix, LinkAllocator, PrecoderMatrix};
use crate::plant::STATE_DIM;
use nalgebra::{DefaultAllocator, Dim, DimSub, U1};

/// Equal power on each of F*'s paired streams that can carry information: a channel mode
/// with signal and a prior direction with uncertainty (SPEC 11).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EqualPower;

impl<NF: Dim, NL: Dim> Precoder<NF, NL> for EqualPower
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
        let carries = |i: usize| modes.usable(i) && modes_of_prior.values[i] > 0.0;
        let count = (0..modes.streams).filter(|&i| carries(i)).count();
        let mut powers = [0.0; STATE_DIM];
        if count > 0 {
            for (i, p) in powers.iter_mut().enumerate().take(modes.streams) {
                if carries(i) {
                    *p = power / count as f64;
                }
            }
        }
        write_aligned(&modes, &modes_of_prior.vectors, &powers, f);
        let information = stream_information(&modes, &powers, noise_variance);
        // No water level: report the common power per stream.
        let level = if count > 0 { power / count as f64 } else { 0.0 };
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
