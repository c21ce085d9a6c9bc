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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::Prior;
    use crate::link::{ChannelMatrix, fill_rayleigh};
    use crate::plant::StateMatrix;
    use nalgebra::U8;
    use rand::SeedableRng;

    /// The stacked precoder is the baseline's water-filling on the explicitly stacked,
    /// whitened matrix built here (rows of follower i scaled by 1/σ_i), and with one follower
    /// the baseline on `H` with its own noise, to rounding.
    #[test]
    fn is_the_baselines_water_filling_on_the_whitened_stack() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(3);
        let channels: Vec<ChannelMatrix<U8, U8>> = (0..3)
            .map(|_| {
                let mut h = ChannelMatrix::<U8, U8>::zeros();
                fill_rayleigh(&mut rng, &mut h);
                h
            })
            .collect();
        let priors = vec![Prior::new(StateMatrix::identity()); 3];
        let noise = [0.1, 0.4, 0.9];
        let (needs, fired) = ([0.0; 3], [true; 3]);
        let audience = Audience {
            channels: &channels,
            priors: &priors,
            noise: &noise,
            needs: &needs,
            fired: &fired,
        };
        let mut f = PrecoderMatrix::<U8>::zeros();
        StackedWaterFilling::new(24, U8)
            .precode(&audience, 1.0, &mut f)
            .unwrap();
        let stacked = OMatrix::<C64, Dyn, U8>::from_fn(24, |r, c| {
            channels[r / 8][(r % 8, c)] / noise[r / 8].sqrt()
        });
        let mut reference = PrecoderMatrix::<U8>::zeros();
        WaterFilling
            .precode(&stacked, &priors[0], 1.0, 1.0, &mut reference)
            .unwrap();
        // Columns are determined up to a phase: compare F Fᴴ.
        let gram = |m: &PrecoderMatrix<U8>| m * m.adjoint();
        assert!((gram(&f) - gram(&reference)).norm() < 1e-10);
        // A noise that is not positive and finite is refused.
        for bad in [0.0, -1.0, f64::INFINITY, f64::NAN] {
            let noisy = [bad, 0.4, 0.9];
            let a = Audience {
                noise: &noisy,
                ..audience
            };
            assert!(
                StackedWaterFilling::new(24, U8)
                    .precode(&a, 1.0, &mut f)
                    .is_err(),
                "{bad}"
            );
        }
        // A stack of the wrong height is refused.
        assert_eq!(
            StackedWaterFilling::new(16, U8)
                .precode(&audience, 1.0, &mut f)
                .unwrap_err(),
            PrecodingError::InvalidInput
        );
        // One follower: the baseline itself.
        let one = Audience {
            channels: &channels[..1],
            priors: &priors[..1],
            noise: &noise[..1],
            needs: &needs[..1],
            fired: &fired[..1],
        };
        StackedWaterFilling::new(8, U8)
            .precode(&one, 1.0, &mut f)
            .unwrap();
        WaterFilling
            .precode(&channels[0], &priors[0], noise[0], 1.0, &mut reference)
            .unwrap();
        assert!((gram(&f) - gram(&reference)).norm() < 1e-10);
    }
}
