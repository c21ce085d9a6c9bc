//! Spectral sampling of the i.i.d. Rayleigh link (`link.sampling = "spectral"`): the channel of a slot drawn as
//! its singular values alone, `H ≐ diag(Π)`, without forming `H`.
//!
//! ```text
//! H = U Π Vᴴ,  every built-in precoder F = V·M(Π, Σ)  ⇒  Uᴴy = Π M x + Uᴴz,  Uᴴz ~ CN(0, σ²I)
//! m = max(N_F, N_L), n = min(N_F, N_L):  B upper bidiagonal n×n,
//! B_ii² ~ Gamma(m − i + 1, 1),  B_{i,i+1}² ~ Gamma(n − i, 1)       (i = 1…n; Dumitriu & Edelman 2002, β = 2)
//! Π² = eig(BᵀB),  BᵀB = tridiag(√(qᵢεᵢ), qᵢ + εᵢ₋₁, √(qᵢεᵢ)),  qᵢ = B_ii², εᵢ = B_{i,i+1}²
//! ```
//!
//! Why it is exact in law: the follower's posterior given `y` is its posterior given `Uᴴy`
//! (`U` is unitary and known with `G`), `Uᴴz` has the law of `z`, and a precoder of the form
//! `F = V·M` makes `UᴴHF = ΠM`, with `M` a function of `Π` and the prior only. So the closed
//! loop of such a precoder over a channel with i.i.d. `CN(0, 1)` entries has the law it has
//! over `diag(Π)` with `Π` distributed as `H`'s singular values, which the bidiagonal gives
//! (the `β = 2` Laguerre model of Dumitriu & Edelman, "Matrix models for beta ensembles",
//! J. Math. Phys. 43, 2002; χ²₂ₖ/2 = Gamma(k, 1) for unit-variance complex entries).
//!
//! It costs `2n − 1` Gamma variates and one tridiagonal eigenvalue problem,
//! [`crate::linalg::spectrum_eigenvalues`] (for `2 ≤ n ≤ 8` every eigenvalue at once by the
//! Aberth iteration, certified by Sturm counts; otherwise, or if the certificate fails, the
//! root-free QL of [`crate::linalg::tridiagonal_eigenvalues`]), instead of `2N_FN_L`
//! normals, a Gram matrix, its Householder reduction and a QL iteration with vectors; and
//! `diag(Π)` makes the
//! precoders' channel modes trivial ([`crate::precoding::channel_modes`] notices a diagonal
//! channel). It holds only where the argument does — i.i.d. Rayleigh fading, perfect CSI at
//! the leader, one follower, a precoder that uses `H` only through its SVD — which
//! [`Sampling::check`] and the slot loop enforce.

use super::{ChannelMatrix, ChannelModel, ChannelParams};
use crate::linalg::{NoConvergence, spectrum_eigenvalues};
use crate::streams::{Purpose, Streams};
use nalgebra::allocator::Allocator;
use nalgebra::{Complex, DefaultAllocator, Dim, OVector, U1};
use rand::Rng;
use rand_distr::{Distribution, Exp1, Open01, StandardNormal};
use serde::{Deserialize, Serialize};

/// How a transmitting slot's channel is drawn (`link.sampling`): `dense`, the `N_F×N_L` matrix of
/// i.i.d. `CN(0, 1)` entries (SPEC 4, the default), or `spectral`, its singular values alone
/// (module docs), equal in law for every built-in precoder and far cheaper.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sampling {
    /// The full channel matrix (SPEC 4): the paper's numbers, bit for bit.
    #[default]
    Dense,
    /// `diag(Π)` with `Π` drawn by the Dumitriu–Edelman bidiagonal model.
    Spectral,
}

impl Sampling {
    /// Whether this is the default, dense sampling (which a written-out configuration omits).
    pub fn is_dense(&self) -> bool {
        *self == Sampling::Dense
    }

    /// Why spectral sampling cannot stand for the link `channel` describes, naming the
    /// offending `[channel]` field; `None` where the law argument holds (module docs): i.i.d.
    /// Rayleigh fading with perfect CSI at the leader. Erasures are compatible: whether a
    /// packet is lost does not depend on `H`.
    pub fn conflict(&self, channel: &ChannelParams, sample_time: f64) -> Option<String> {
        if self.is_dense() {
            return None;
        }
        let reason = if channel.model.is_some() {
            "channel.model: a channel from a file or of one's own is not known to be i.i.d. Rayleigh"
        } else if channel.k_factor() > 0.0 {
            "channel.rician_k: a line-of-sight component makes H's law depend on more than its singular values"
        } else if channel.leader_correlation > 0.0 {
            "channel.leader_correlation: correlated antennas make H's law depend on more than its singular values"
        } else if channel.follower_correlation > 0.0 {
            "channel.follower_correlation: correlated antennas make H's law depend on more than its singular values"
        } else if channel.time_correlation(sample_time).is_some() {
            "channel.time_correlation: a channel correlated in time must be drawn whole, slot after slot"
        } else if channel.csi_error > 0.0 {
            "channel.csi_error: with imperfect CSI the precoder's modes are not the channel's"
        } else {
            return None;
        };
        Some(format!(
            "spectral sampling needs an i.i.d. Rayleigh link with perfect CSI; {reason}"
        ))
    }
}

/// Draws the squared singular values of an `nf × nl` matrix of i.i.d. `CN(0, 1)` entries
/// into `values[..min(nf, nl)]`, in descending order, from the Dumitriu–Edelman bidiagonal
/// (module docs); `scratch` needs `min(nf, nl)` entries. Square-root free from the Gamma
/// variates to the spectrum.
pub fn squared_singular_values<R: Rng + ?Sized>(
    rng: &mut R,
    nf: usize,
    nl: usize,
    values: &mut [f64],
    scratch: &mut [f64],
) -> Result<(), NoConvergence> {
    let n = bidiagonal_gram(rng, &GammaShapes::new(), nf, nl, values, scratch);
    spectrum_eigenvalues(&mut values[..n], &mut scratch[..n])?;
    descending(&mut values[..n]);
    Ok(())
}

/// The Gamma variates of the bidiagonal (module docs) as the tridiagonal `BᵀB`: its
/// diagonal into `d` and squared off-diagonal into `e2`, the first `n = min(nf, nl)` entries
/// of each; returns `n`.
fn bidiagonal_gram<R: Rng + ?Sized>(
    rng: &mut R,
    gammas: &GammaShapes,
    nf: usize,
    nl: usize,
    d: &mut [f64],
    e2: &mut [f64],
) -> usize {
    let (m, n) = (nf.max(nl), nf.min(nl));
    let mut previous = 0.0;
    for i in 0..n {
        // B_ii² ~ Gamma(m − i), B_{i,i+1}² ~ Gamma(n − 1 − i) (0-based i).
        let q = gammas.sample(rng, m - i);
        let epsilon = if i + 1 < n {
            gammas.sample(rng, n - 1 - i)
        } else {
            0.0
        };
        d[i] = q + previous;
        e2[i] = q * epsilon;
        previous = epsilon;
    }
    n
}

/// The eigenvalues as squared singular values: descending, rounding below zero clamped.
fn descending(values: &mut [f64]) {
    // Insertion sort under the total order: a handful of values, nearly in order already,
    // where the library sort's set-up costs more than the sorting.
    for i in 1..values.len() {
        let mut j = i;
        while j > 0 && values[j - 1].total_cmp(&values[j]).is_lt() {
            values.swap(j - 1, j);
            j -= 1;
        }
    }
    for v in values.iter_mut() {
        *v = v.max(0.0);
    }
}

/// The shapes up to which [`GammaShapes`] keeps its distributions: all that the paper's 8×8
/// arrays need.
const TABULATED_SHAPES: usize = 8;

/// `Gamma(k, 1)` for `k = 1…TABULATED_SHAPES`, each built once: Marsaglia–Tsang's constants
/// (`d = k − 1/3`, `c = 1/√(9d)`) cost a square root and a division on the variate's
/// dependency chain, and a slot draws `2n − 1` variates (the table saves an 8×8 draw about
/// 300 of its 2 600 instructions). A larger shape is built where it is drawn.
#[derive(Debug, Clone)]
struct GammaShapes([GammaShape; TABULATED_SHAPES]);

impl GammaShapes {
    fn new() -> Self {
        Self(core::array::from_fn(|k| GammaShape::new(k + 1)))
    }

    /// One `Gamma(shape, 1)` variate, shape a positive integer.
    #[inline(always)]
    fn sample<R: Rng + ?Sized>(&self, rng: &mut R, shape: usize) -> f64 {
        match self.0.get(shape.wrapping_sub(1)) {
            Some(gamma) => gamma.sample(rng),
            None => GammaShape::new(shape).sample(rng),
        }
    }
}

/// `Gamma(k, 1)` for a positive integer `k`, drawn as rand_distr 0.6's `Gamma::new(k, 1)`
/// draws it, operation for operation: Marsaglia & Tsang's squeeze and rejection for `k ≥ 2`
/// ("A simple method for generating gamma variables", ACM TOMS 26, 2000), `Exp1` for `k = 1`
/// (its scale 1 multiplies exactly). The same variates bit for bit (tested against the
/// crate over every shape to 24 and 10⁴ draws each, rejections included); the crate's
/// sampler is not inlined, so the generator's state went through memory for every draw,
/// where inlined it stays in registers across the `2n − 1` variates of a slot.
#[derive(Debug, Clone, Copy)]
struct GammaShape {
    /// `k − 1/3`; `None` for `k = 1`, the exponential.
    d: Option<f64>,
    /// `1/√(9d)`.
    c: f64,
}

impl GammaShape {
    fn new(shape: usize) -> Self {
        if shape == 1 {
            return Self { d: None, c: 0.0 };
        }
        let d = shape as f64 - 1.0 / 3.0;
        Self {
            d: Some(d),
            c: 1.0 / (9.0 * d).sqrt(),
        }
    }

    #[inline(always)]
    fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        let Some(d) = self.d else {
            return Exp1.sample(rng);
        };
        loop {
            let x: f64 = StandardNormal.sample(rng);
            let v_cbrt = 1.0 + self.c * x;
            if v_cbrt <= 0.0 {
                continue;
            }
            let v = v_cbrt * v_cbrt * v_cbrt;
            let u: f64 = Open01.sample(rng);
            let x_sqr = x * x;
            if u < 1.0 - 0.0331 * x_sqr * x_sqr || u.ln() < 0.5 * x_sqr + d * (1.0 - v + v.ln()) {
                return v * d;
            }
        }
    }
}

/// The spectrally sampled i.i.d. Rayleigh channel (module docs): `H = diag(π₁, …, π_r)`,
/// `r = min(N_F, N_L)`, descending, zeros elsewhere, from the stream of purpose
/// [`Purpose::ChannelSpectrum`] at the slot — a stream of its own, so that both schemes of a
/// realization see the same `Π` in a slot where both transmit.
#[derive(Debug, Clone)]
pub struct SpectralRayleigh<NL: Dim>
where
    DefaultAllocator: Allocator<NL>,
{
    values: OVector<f64, NL>,
    scratch: OVector<f64, NL>,
    gammas: GammaShapes,
}

impl<NL: Dim> SpectralRayleigh<NL>
where
    DefaultAllocator: Allocator<NL>,
{
    /// The model for `nl` transmit antennas (its scratch is sized once, here).
    pub fn new(nl: NL) -> Self {
        Self {
            values: OVector::zeros_generic(nl, U1),
            scratch: OVector::zeros_generic(nl, U1),
            gammas: GammaShapes::new(),
        }
    }
}

impl<NF: Dim, NL: Dim> ChannelModel<NF, NL> for SpectralRayleigh<NL>
where
    DefaultAllocator: Allocator<NF, NL> + Allocator<NL>,
{
    /// Writes `diag(Π)`; if the eigenvalue iteration fails (it cannot on positive finite
    /// variates), a NaN channel, which every precoder refuses: an error, not a silent draw.
    fn draw(&mut self, slot: u64, streams: &Streams, h: &mut ChannelMatrix<NF, NL>) {
        let (nf, nl) = h.shape();
        let zero = Complex::new(0.0, 0.0);
        h.as_mut_slice().fill(zero);
        let mut rng = streams.at(Purpose::ChannelSpectrum, slot);
        let (values, scratch) = (self.values.as_mut_slice(), self.scratch.as_mut_slice());
        let n = bidiagonal_gram(&mut rng, &self.gammas, nf, nl, values, scratch);
        let drawn = spectrum_eigenvalues(&mut values[..n], &mut scratch[..n]);
        descending(&mut values[..n]);
        for i in 0..n {
            h[(i, i)] = match drawn {
                Ok(()) => Complex::new(values[i].sqrt(), 0.0),
                Err(NoConvergence) => Complex::new(f64::NAN, 0.0),
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::streams::RealizationSeed;
    use nalgebra::{DMatrix, Dyn, U8};

    /// A slot's channel is `diag(√Π)` of that slot's keyed spectrum, whatever was drawn
    /// before, with zeros off the diagonal, for the paper's arrays and for tall and wide ones.
    /// The kept distributions are rand_distr's `Gamma(k, 1)`: the same variates bit for bit
    /// as one built for the draw, for every tabulated shape and beyond the table, where the
    /// draw builds its own; and the sort is descending under the total order, rounding below
    /// zero clamped.
    #[test]
    fn kept_gamma_shapes_draw_what_fresh_ones_do() {
        use rand::SeedableRng;
        let shapes = GammaShapes::new();
        for shape in 1..=3 * TABULATED_SHAPES {
            let mut kept = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(shape as u64);
            let mut fresh = kept.clone();
            let expected = rand_distr::Gamma::new(shape as f64, 1.0).unwrap();
            // Enough draws that both rejection tests and the logarithm's branch are taken.
            for _ in 0..10_000 {
                let value = shapes.sample(&mut kept, shape);
                assert_eq!(
                    value.to_bits(),
                    expected.sample(&mut fresh).to_bits(),
                    "{shape}"
                );
            }
        }
        let mut values = [0.5, -1e-17, 3.0, 0.5, 7.0, -0.0, 2.0];
        descending(&mut values);
        assert_eq!(values, [7.0, 3.0, 2.0, 0.5, 0.5, 0.0, 0.0]);
    }

    #[test]
    fn a_slot_draws_the_keyed_spectrum_on_the_diagonal() {
        let streams = Streams::new(RealizationSeed {
            seed: 3,
            point: 1,
            realization: 4,
        });
        let expected = |nf: usize, nl: usize, slot: u64| {
            let n = nf.min(nl);
            let (mut values, mut scratch) = (vec![0.0; n], vec![0.0; n]);
            let mut rng = streams.at(Purpose::ChannelSpectrum, slot);
            squared_singular_values(&mut rng, nf, nl, &mut values, &mut scratch).unwrap();
            DMatrix::from_fn(nf, nl, |i, j| {
                Complex::new(if i == j { values[i].sqrt() } else { 0.0 }, 0.0)
            })
        };
        let mut fixed = SpectralRayleigh::new(U8);
        let mut h = ChannelMatrix::<U8, U8>::from_element(Complex::new(7.0, 1.0));
        for slot in [9, 2, 9] {
            fixed.draw(slot, &streams, &mut h);
            assert_eq!(h.as_slice(), expected(8, 8, slot).as_slice(), "slot {slot}");
        }
        for (nf, nl) in [(4, 8), (8, 3), (1, 5)] {
            let mut model = SpectralRayleigh::new(Dyn(nl));
            let mut h = ChannelMatrix::<Dyn, Dyn>::from_element(nf, nl, Complex::new(1.0, 1.0));
            model.draw(5, &streams, &mut h);
            assert_eq!(h, expected(nf, nl, 5), "{nf}×{nl}");
            assert!(h[(0, 0)].re > 0.0);
        }
    }

    /// The refusals name the conflicting field; the neutral link and erasures are accepted.
    #[test]
    fn conflicts_name_the_field() {
        let spectral = Sampling::Spectral;
        assert_eq!(spectral.conflict(&ChannelParams::default(), 0.1), None);
        assert_eq!(
            Sampling::Dense.conflict(
                &ChannelParams {
                    csi_error: 0.5,
                    ..ChannelParams::default()
                },
                0.1
            ),
            None
        );
        let lossy = ChannelParams {
            erasure_probability: 0.5,
            ..ChannelParams::default()
        };
        assert_eq!(spectral.conflict(&lossy, 0.1), None);
        let static_doppler = ChannelParams {
            doppler_hz: Some(0.0),
            ..ChannelParams::default()
        };
        assert!(
            spectral
                .conflict(&static_doppler, 0.1)
                .unwrap()
                .contains("time_correlation")
        );
    }
}
