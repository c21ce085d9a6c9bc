//! The formation's periodic baseline: capacity water-filling (SPEC 8) on the stacked,
//! noise-whitened channel `[H_1/σ_1; …; H_N/σ_N]` with unit noise (SPEC 12).

use super::{Audience, Broadcast, MulticastPrecoder};
use crate::link::{C64, LinkAllocator, PrecoderMatrix};
use crate::precoding::{Precoder, PrecodingError, WaterFilling};
use nalgebra::{DefaultAllocator, Dim, DimSub, Dyn, OMatrix, U1};

/// Water-filling on the stacked channel: the broadcast's capacity to the whole formation
/// as one receiver, blind to the control state as the paper's baseline is. The stacked
/// matrix is kept between slots, so a transmission allocates nothing.
#[derive(Debug, Clone)]
pub struct StackedWaterFilling<NL: Dim>
where
    DefaultAllocator: nalgebra::allocator::Allocator<Dyn, NL>,
{
    stacked: OMatrix<C64, Dyn, NL>,
}

impl<NL: Dim> StackedWaterFilling<NL>
where
    DefaultAllocator: nalgebra::allocator::Allocator<Dyn, NL>,
{
    /// Room for `rows = Σ N_{F,i}` receive antennas and `nl` transmit antennas.
    pub fn new(rows: usize, nl: NL) -> Self {
        Self {
            stacked: OMatrix::from_element_generic(Dyn(rows), nl, C64::new(0.0, 0.0)),
        }
    }
}

impl<NF: Dim, NL: Dim> MulticastPrecoder<NF, NL> for StackedWaterFilling<NL>
where
    NL: DimSub<U1>,
    DefaultAllocator: LinkAllocator<NF, NL> + LinkAllocator<Dyn, NL>,
{
    fn precode(
        &mut self,
        audience: &Audience<'_, NF, NL>,
        power: f64,
        f: &mut PrecoderMatrix<NL>,
    ) -> Result<Broadcast, PrecodingError> {
        let rows: usize = audience.channels.iter().map(|h| h.nrows()).sum();
        if rows != self.stacked.nrows() {
            return Err(PrecodingError::InvalidInput);
        }
        let mut top = 0;
        for (h, &noise) in audience.channels.iter().zip(audience.noise) {
            if !(noise > 0.0 && noise.is_finite()) {
                return Err(PrecodingError::InvalidInput);
            }
            let scale = 1.0 / noise.sqrt();
            for r in 0..h.nrows() {
                for c in 0..h.ncols() {
                    self.stacked[(top + r, c)] = h[(r, c)] * scale;
                }
            }
            top += h.nrows();
        }
        WaterFilling.precode(&self.stacked, &audience.priors[0], 1.0, power, f)?;
        Ok(Broadcast {
            served: None,
            iterations: 0,
        })
    }
}
