//! Link: the MIMO block-fading channel of Sec. II-B, its models (SPEC 10), and the
//! real-valued information a reception carries about the real leader state (SPEC 4).
//!
//! ```text
//! y = H F x_L + z,   H ∈ ℂ^{N_F×N_L} with i.i.d. CN(0,1) entries,   z ~ CN(0, σ_z² I)
//! stacked real model: [Re y; Im y] = [Re G; Im G] x_L + v,   G = HF,   v ~ N(0, σ_z²/2 · I)
//! J = (2/σ_z²) Re(GᴴG),   i = (2/σ_z²) Re(Gᴴ y)
//! ```
//!
//! The state is real and the observation complex, so the information is `Re(GᴴG)` with the
//! per-real-entry noise `σ_z²/2`, not `GᴴG/σ_z²`: the precoders are derived with the same
//! effective noise `σ_z²/2` so that they and the filter agree (SPEC 4).
//!
//! The antenna counts are type-level dimensions: `U8 × U8` (the paper's arrays) runs with
//! stack-allocated matrices, `Dyn × Dyn` serves every other size.
//!
//! The models of SPEC 10 — Rician line of sight ([`Rician`]), Kronecker spatial correlation
//! ([`Kronecker`]), Gauss–Markov time correlation ([`GaussMarkov`]), imperfect and outdated
//! channel knowledge ([`Csi`]) and erasures ([`Erasures`]) — compose; [`ChannelParams`] is
//! the experiment file's `[channel]` section and builds the composed [`Fading`] model. Each
//! draws from a stream of its own and is neutral by default. [`Sampling::Spectral`] draws the
//! i.i.d. Rayleigh channel as its singular values alone ([`SpectralRayleigh`]),
//! equal in law for every built-in precoder. A [`ChannelTrace`] read from a file of channel
//! matrices (ray tracing, measurements) plays its realizations back ([`TracePlayer`]).

pub mod bridge;
mod csi;
mod erasure;
mod gauss_markov;
mod kronecker;
mod params;
mod rician;
mod spectral;
pub mod trace;

pub use csi::Csi;
pub use erasure::{Erasures, GilbertElliott};
pub use gauss_markov::{GaussMarkov, GaussMarkovLaw, doppler_correlation};
pub use kronecker::{Kronecker, exponential_correlation};
pub use params::{ChannelError, ChannelParams, Fading, FadingAllocator, Scattered, TRACE};
pub use rician::{Rician, steering};
pub use spectral::{Sampling, SpectralRayleigh, squared_singular_values};
pub use trace::{ChannelTrace, MAX_TRACE_BYTES, TraceError, TracePlayer};

pub use crate::linalg::C64;

use crate::estimation::Information;
use crate::plant::{STATE_DIM, StateMatrix, StateVector};
use crate::streams::{Purpose, Streams};
use nalgebra::allocator::Allocator;
use nalgebra::{Const, DefaultAllocator, Dim, DimDiff, DimSub, OMatrix, OVector, U1};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// The state dimension as a type-level dimension.
pub type StateDim = Const<STATE_DIM>;
/// A channel matrix `H ∈ ℂ^{N_F×N_L}`.
pub type ChannelMatrix<NF, NL> = OMatrix<C64, NF, NL>;
/// A precoding matrix `F ∈ ℂ^{N_L×n}`.
pub type PrecoderMatrix<NL> = OMatrix<C64, NL, StateDim>;
/// The effective observation matrix `G = HF ∈ ℂ^{N_F×n}`.
pub type EffectiveMatrix<NF> = OMatrix<C64, NF, StateDim>;
/// A received vector `y ∈ ℂ^{N_F}`.
pub type Received<NF> = OVector<C64, NF>;

/// Every storage the link needs for `N_F × N_L` antennas, bundled so that generic code
/// states one bound (`DefaultAllocator: LinkAllocator<NF, NL>`) instead of eight.
pub trait LinkAllocator<NF: Dim, NL: Dim>:
    Allocator<NF, NL>
    + Allocator<NL, NL>
    + Allocator<NL, StateDim>
    + Allocator<NF, StateDim>
    + Allocator<NF>
    + Allocator<NL>
    + Allocator<DimDiff<NL, U1>>
where
    NL: DimSub<U1>,
{
}

impl<NF: Dim, NL: Dim> LinkAllocator<NF, NL> for DefaultAllocator
where
    NL: DimSub<U1>,
    DefaultAllocator: Allocator<NF, NL>
        + Allocator<NL, NL>
        + Allocator<NL, StateDim>
        + Allocator<NF, StateDim>
        + Allocator<NF>
        + Allocator<NL>
        + Allocator<DimDiff<NL, U1>>,
{
}

/// A fading process (SPEC 4, 10): the channel of any slot of one realization. A model
/// draws from the realization's keyed [`Streams`] — a purpose of its own for each kind of
/// draw — so that the channel of a slot is the same whichever slots were asked for before:
/// two schemes of a realization see the same channel wherever both transmit, and switching
/// a model on changes no other draw. Block fading: the channel is constant within a slot.
pub trait ChannelModel<NF: Dim, NL: Dim>
where
    DefaultAllocator: Allocator<NF, NL>,
{
    /// Prepares a realization: draws what is fixed for a whole realization (line-of-sight
    /// angles, say) and forgets the last realization's state. Called before the first slot.
    fn start(&mut self, _streams: &Streams) {}

    /// Writes the channel of slot `slot` into `h`.
    fn draw(&mut self, slot: u64, streams: &Streams, h: &mut ChannelMatrix<NF, NL>);

    /// Writes into `h` the channel of slot `slot` composed from `perturb(X_slot)` instead of
    /// the white scattered process `X_slot` (SPEC 10): each layer over the white process
    /// ([`Rician`], [`Kronecker`]) delegates inward and then applies itself to what comes
    /// back. The leader's estimate ([`Csi`]) is the model applied to its estimate of `X`,
    /// since the layers are long-term knowledge. By default a model is its own white process:
    /// its whole draw, perturbed; a model that wraps another forwards this to it.
    fn draw_perturbed(
        &mut self,
        slot: u64,
        streams: &Streams,
        h: &mut ChannelMatrix<NF, NL>,
        mut perturb: impl FnMut(&mut ChannelMatrix<NF, NL>),
    ) where
        Self: Sized,
    {
        self.draw(slot, streams, h);
        perturb(h);
    }
}

/// The paper's Rayleigh fading: i.i.d. `CN(0, 1)` entries, independent across slots, each
/// slot's from the channel stream at that slot.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RayleighFading;

impl<NF: Dim, NL: Dim> ChannelModel<NF, NL> for RayleighFading
where
    DefaultAllocator: Allocator<NF, NL>,
{
    fn draw(&mut self, slot: u64, streams: &Streams, h: &mut ChannelMatrix<NF, NL>) {
        fill_rayleigh(&mut streams.at(Purpose::Channel, slot), h);
    }
}

/// Fills `h` with i.i.d. `CN(0, 1)` entries (real and imaginary parts `N(0, 1/2)`), in
/// column-major order.
pub fn fill_rayleigh<NF: Dim, NL: Dim, R: Rng + ?Sized>(rng: &mut R, h: &mut ChannelMatrix<NF, NL>)
where
    DefaultAllocator: Allocator<NF, NL>,
{
    let scale = std::f64::consts::FRAC_1_SQRT_2;
    for entry in h.as_mut_slice() {
        let re: f64 = StandardNormal.sample(rng);
        let im: f64 = StandardNormal.sample(rng);
        *entry = C64::new(scale * re, scale * im);
    }
}

/// One `CN(0, variance)` sample: real and imaginary parts independent with `variance/2` each.
pub fn complex_gaussian<R: Rng + ?Sized>(rng: &mut R, variance: f64) -> C64 {
    let scale = (variance / 2.0).sqrt();
    let re: f64 = StandardNormal.sample(rng);
    let im: f64 = StandardNormal.sample(rng);
    C64::new(scale * re, scale * im)
}

/// The receiver noise variance `σ_z² = P_max / 10^{SNR/10}` (SPEC 4: SNR = P_max/σ_z²).
pub fn noise_variance(snr_db: f64, max_power: f64) -> f64 {
    max_power / 10f64.powf(snr_db / 10.0)
}

/// Whether every entry of `h` off its diagonal is zero: the form of a spectrally sampled
/// channel, `diag(Π)` ([`SpectralRayleigh`]), whose products take `min(N_F, N_L)` entries.
/// A dense draw has `h₁₀ ≠ 0`, so the test costs it one comparison.
pub fn is_diagonal<NF: Dim, NL: Dim>(h: &ChannelMatrix<NF, NL>) -> bool
where
    DefaultAllocator: Allocator<NF, NL>,
{
    let (rows, entries) = (h.nrows(), h.as_slice());
    // A part is ≠ 0 (NaN included, −0 not) exactly when its bits but the sign are not all
    // zero: one OR per part, which vectorises.
    let nonzero = |entries: &[C64]| {
        entries
            .iter()
            .fold(0u64, |any, z| any | z.re.to_bits() | z.im.to_bits())
            << 1
            != 0
    };
    // In column-major order the entries off the diagonal are the runs between consecutive
    // diagonal entries, `rows` long each (8 for the paper's arrays, a constant the compiler
    // unrolls), and the tail after the last; a dense draw stops after the first run.
    let mut start = 0;
    for j in 0..rows.min(h.ncols()) {
        let diagonal = j * (rows + 1);
        if nonzero(&entries[start..diagonal]) {
            return false;
        }
        start = diagonal + 1;
    }
    !nonzero(&entries[start..])
}

/// Transmits the real state `x` through precoder `F` and channel `H`: writes `Fx` into
/// `precoded` and the reception `y = H(Fx) + z`, `z ~ CN(0, σ_z² I)`, into `received` (the
/// communication model of Sec. II-B). Matrix-vector products only: `G = HF` is never formed;
/// a diagonal `H` ([`is_diagonal`]) multiplies entry by entry.
#[allow(clippy::too_many_arguments)]
pub fn transmit<NF, NL, R>(
    h: &ChannelMatrix<NF, NL>,
    f: &PrecoderMatrix<NL>,
    state: &StateVector,
    noise_variance: f64,
    rng: &mut R,
    precoded: &mut OVector<C64, NL>,
    received: &mut Received<NF>,
) where
    NF: Dim,
    NL: Dim,
    R: Rng + ?Sized,
    DefaultAllocator: Allocator<NF, NL> + Allocator<NL, StateDim> + Allocator<NL> + Allocator<NF>,
{
    for (p, row) in precoded.iter_mut().zip(f.row_iter()) {
        *p = row.iter().zip(state.iter()).map(|(fi, x)| fi * *x).sum();
    }
    if is_diagonal(h) {
        received.as_mut_slice().fill(C64::new(0.0, 0.0));
        for i in 0..h.nrows().min(h.ncols()) {
            received[i] = h[(i, i)] * precoded[i];
        }
    } else {
        h.mul_to(precoded, received);
    }
    let scale = (noise_variance / 2.0).sqrt();
    #[inline(always)]
    fn add_noise<R: Rng + ?Sized>(r: &mut C64, scale: f64, rng: &mut R) {
        let re: f64 = StandardNormal.sample(rng);
        let im: f64 = StandardNormal.sample(rng);
        *r += C64::new(scale * re, scale * im);
    }
    // Four entries written out per step: each copy of the ziggurat keeps its fast path
    // straight (see the plant noise of `simulation`); the draws are in the same order.
    let mut quads = received.as_mut_slice().chunks_exact_mut(4);
    for quad in &mut quads {
        for r in quad {
            add_noise(r, scale, rng);
        }
    }
    for r in quads.into_remainder() {
        add_noise(r, scale, rng);
    }
}

/// The information vector `i = (2/σ_z²) Re(Fᴴ Hᴴ y)` of a reception `y` (see
/// [`observation_information`]), from two matrix-vector products (the first entry by entry
/// for a diagonal `H`); `back` is scratch for `Hᴴy`.
pub fn information_vector<NF, NL>(
    h: &ChannelMatrix<NF, NL>,
    f: &PrecoderMatrix<NL>,
    received: &Received<NF>,
    noise_variance: f64,
    back: &mut OVector<C64, NL>,
) -> StateVector
where
    NF: Dim,
    NL: Dim,
    DefaultAllocator: Allocator<NF, NL> + Allocator<NL, StateDim> + Allocator<NL> + Allocator<NF>,
{
    if is_diagonal(h) {
        back.as_mut_slice().fill(C64::new(0.0, 0.0));
        for i in 0..h.nrows().min(h.ncols()) {
            back[i] = h[(i, i)].conj() * received[i];
        }
    } else {
        h.ad_mul_to(received, back);
    }
    let scale = 2.0 / noise_variance;
    StateVector::from_fn(|k, _| {
        scale
            * f.column(k)
                .iter()
                .zip(back.iter())
                .map(|(fk, b)| (fk.conj() * b).re)
                .sum::<f64>()
    })
}

/// The information `(J, i) = ((2/σ_z²) Re(GᴴG), (2/σ_z²) Re(Gᴴy))` that the complex reception
/// `y = G x + z` carries about the real state `x` (SPEC 4; see the module docs).
pub fn observation_information<NF>(
    effective: &EffectiveMatrix<NF>,
    received: &Received<NF>,
    noise_variance: f64,
) -> Information
where
    NF: Dim,
    DefaultAllocator: Allocator<NF, StateDim> + Allocator<NF>,
{
    let scale = 2.0 / noise_variance;
    let gram = effective.ad_mul(effective);
    let projected = effective.ad_mul(received);
    Information::full(
        StateMatrix::from_fn(|i, j| scale * gram[(i, j)].re),
        StateVector::from_fn(|i, _| scale * projected[i].re),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::InformationMatrix;
    use nalgebra::{DMatrix, Dyn, SMatrix, U8};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// The complex-to-real reduction against the explicit stacked real model
    /// `[Re G; Im G]` with noise `σ²/2` per entry.
    #[test]
    fn information_equals_the_stacked_real_model() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let g: EffectiveMatrix<Dyn> =
            OMatrix::from_fn_generic(Dyn(5), Const, |_, _| complex_gaussian(&mut rng, 1.0));
        let y: Received<Dyn> =
            OVector::from_fn_generic(Dyn(5), U1, |_, _| complex_gaussian(&mut rng, 1.0));
        let sigma2 = 0.7;
        let info = observation_information(&g, &y, sigma2);
        let stacked = DMatrix::from_fn(10, STATE_DIM, |r, c| {
            if r < 5 {
                g[(r, c)].re
            } else {
                g[(r - 5, c)].im
            }
        });
        let y_stacked =
            nalgebra::DVector::from_fn(10, |r, _| if r < 5 { y[r].re } else { y[r - 5].im });
        let j = stacked.transpose() * &stacked / (sigma2 / 2.0);
        let i = stacked.transpose() * y_stacked / (sigma2 / 2.0);
        let InformationMatrix::Full(matrix) = info.matrix else {
            panic!("a general observation")
        };
        for r in 0..STATE_DIM {
            assert!((info.vector[r] - i[r]).abs() < 1e-12);
            for c in 0..STATE_DIM {
                assert!((matrix[(r, c)] - j[(r, c)]).abs() < 1e-12);
            }
        }
    }

    /// Monte Carlo check of the channel statistics: E|h|² = 1, E[h] = 0, E[h²] = 0 (circular).
    #[test]
    fn rayleigh_entries_are_circular_unit_variance() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut h = SMatrix::<C64, 8, 8>::zeros();
        let (mut power, mut mean, mut pseudo) = (0.0, C64::new(0.0, 0.0), C64::new(0.0, 0.0));
        let draws = 4000;
        for _ in 0..draws {
            fill_rayleigh(&mut rng, &mut h);
            for z in h.iter() {
                power += z.norm_sqr();
                mean += z;
                pseudo += z * z;
            }
        }
        let count = (draws * 64) as f64;
        // Standard errors: 1/√count for the power (|h|² ~ Exp(1)), √(1/(2·count)) per part.
        let se = 1.0 / count.sqrt();
        assert!((power / count - 1.0).abs() < 5.0 * se);
        assert!((mean / count).norm() < 5.0 * se);
        assert!((pseudo / count).norm() < 5.0 * se);
    }

    /// `is_diagonal` is "every entry off the diagonal is `== 0` in both parts", entry by
    /// entry: one value of every kind (−0, the smallest subnormal, 2, ∞, NaN) in either part at
    /// each position, square, tall and wide, with any diagonal.
    #[test]
    fn is_diagonal_looks_at_every_entry_off_the_diagonal() {
        let kinds = [-0.0, f64::from_bits(1), 2.0, f64::INFINITY, f64::NAN];
        for (nf, nl) in [(8, 8), (5, 3), (3, 5), (1, 4)] {
            let base: ChannelMatrix<Dyn, Dyn> =
                OMatrix::from_fn_generic(Dyn(nf), Dyn(nl), |r, c| {
                    C64::new(if r == c { f64::NAN } else { 0.0 }, -0.0)
                });
            assert!(is_diagonal(&base), "{nf}×{nl}");
            for (r, c) in (0..nf).flat_map(|r| (0..nl).map(move |c| (r, c))) {
                for &x in &kinds {
                    // Equal parts too: a test that combined the two by XOR would cancel them.
                    for z in [C64::new(x, 0.0), C64::new(0.0, x), C64::new(x, x)] {
                        let mut h = base.clone();
                        h[(r, c)] = z;
                        let expected = r == c || x == 0.0;
                        assert_eq!(is_diagonal(&h), expected, "{nf}×{nl} ({r},{c}) = {z}");
                    }
                }
            }
            // Two equal entries in one column, off the diagonal, are two non-zeros.
            if nf >= 3 {
                let mut h = base.clone();
                h[(1, 0)] = C64::new(2.0, 0.0);
                h[(2, 0)] = C64::new(2.0, 0.0);
                assert!(!is_diagonal(&h), "{nf}×{nl}: a pair of equal entries");
            }
        }
        // The paper's fixed 8×8 arrays, whose runs have a constant length, take their own
        // unrolled code.
        let base =
            ChannelMatrix::<U8, U8>::from_fn(|r, c| C64::new(if r == c { 2.0 } else { -0.0 }, 0.0));
        assert!(is_diagonal(&base));
        for (r, c) in (0..8).flat_map(|r| (0..8).map(move |c| (r, c))) {
            for z in [C64::new(f64::from_bits(1), 0.0), C64::new(0.0, f64::NAN)] {
                let mut h = base;
                h[(r, c)] = z;
                assert_eq!(is_diagonal(&h), r == c, "8×8 ({r},{c}) = {z}");
            }
        }
    }

    /// The matrix-vector path (`y = H(Fx) + z`, `i = Re(FᴴHᴴy)`) equals the reference through
    /// `G = HF` on the same noise, for dense channels and for diagonal ones (the entry-by-entry
    /// path of a spectral draw), tall and wide.
    #[test]
    fn matrix_vector_reception_equals_the_reference() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for (nf, nl, diagonal) in [(5, 3, false), (5, 3, true), (3, 5, true), (4, 4, true)] {
            let h: ChannelMatrix<Dyn, Dyn> = OMatrix::from_fn_generic(Dyn(nf), Dyn(nl), |r, c| {
                let z = complex_gaussian(&mut rng, 1.0);
                if diagonal && r != c {
                    C64::new(0.0, 0.0)
                } else {
                    z
                }
            });
            assert_eq!(is_diagonal(&h), diagonal);
            let f: PrecoderMatrix<Dyn> =
                OMatrix::from_fn_generic(Dyn(nl), Const, |_, _| complex_gaussian(&mut rng, 1.0));
            let x = StateVector::from_fn(|i, _| i as f64 - 3.5);
            let sigma2 = 0.3;
            let mut precoded = OVector::<C64, Dyn>::zeros(nl);
            let mut y = Received::<Dyn>::zeros(nf);
            let mut noise_rng = ChaCha8Rng::seed_from_u64(4);
            transmit(&h, &f, &x, sigma2, &mut noise_rng, &mut precoded, &mut y);
            let g = &h * &f;
            let mut noise_rng = ChaCha8Rng::seed_from_u64(4);
            let reference: Vec<C64> = (0..nf)
                .map(|r| {
                    (0..STATE_DIM).map(|c| g[(r, c)] * x[c]).sum::<C64>()
                        + complex_gaussian(&mut noise_rng, sigma2)
                })
                .collect();
            for (a, b) in y.iter().zip(&reference) {
                assert!((a - b).norm() < 1e-12, "{nf}×{nl}");
            }
            let mut back = OVector::<C64, Dyn>::zeros(nl);
            let i = information_vector(&h, &f, &y, sigma2, &mut back);
            let expected = observation_information(&g, &y, sigma2).vector;
            assert!((i - expected).norm() < 1e-12 * expected.norm(), "{nf}×{nl}");
        }
    }

    #[test]
    fn noise_variance_follows_the_snr_definition() {
        assert!((noise_variance(10.0, 1.0) - 0.1).abs() < 1e-15);
        assert!((noise_variance(10.0 * (1.0f64 / 3.0).log10(), 1.0) - 3.0).abs() < 1e-12);
        assert!((noise_variance(0.0, 2.0) - 2.0).abs() < 1e-15);
    }
}
