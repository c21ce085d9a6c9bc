//! `neediest`: F* (SPEC 6) for the firing follower with the largest `E[L_i]`; the others
//! overhear the broadcast and update with their own `G_i = H_i F` (SPEC 12).

use super::{Audience, Broadcast, MulticastPrecoder};
use crate::link::{LinkAllocator, PrecoderMatrix};
use crate::precoding::{LyapunovDrift, Precoder, PrecodingError};
use nalgebra::{DefaultAllocator, Dim, DimSub, U1};

/// F* of the neediest firing follower ([`Audience::neediest`]): the paper's precoder for
/// whoever asks most, with no regard for the rest.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Neediest;

impl<NF: Dim, NL: Dim> MulticastPrecoder<NF, NL> for Neediest
where
    NL: DimSub<U1>,
    DefaultAllocator: LinkAllocator<NF, NL>,
{
    fn precode(
        &mut self,
        audience: &Audience<'_, NF, NL>,
        power: f64,
        f: &mut PrecoderMatrix<NL>,
    ) -> Result<Broadcast, PrecodingError> {
        let i = audience.neediest();
        LyapunovDrift.precode(
            &audience.channels[i],
            &audience.priors[i],
            audience.noise[i],
            power,
            f,
        )?;
        Ok(Broadcast {
            served: Some(i),
            iterations: 0,
        })
    }
}
