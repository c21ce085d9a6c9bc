//! Precoding: the proposed Lyapunov-drift precoder (Sec. III-A, eq. F_opt; SPEC 6) and the
//! capacity-maximising water-filling baseline (Sec. IV; SPEC 8), behind one interface.
//!
//! ```text
//! H = U Π Vᴴ (π₁ ≥ π₂ ≥ …),   Σ_{k|k−1} = S Λ Sᵀ (λ₁ ≥ λ₂ ≥ …),   r = min(N_L, N_F, n)
//! proposed:  F* = Σ_{i≤r} √pᵢ vᵢ sᵢᵀ,   pᵢ = yᵢ/πᵢ² = [ν/πᵢ − σ²/(λᵢπᵢ²)]⁺
//! baseline:  F  = Σ_{i≤r} √pᵢ vᵢ eᵢᵀ,   pᵢ = [w − σ²/πᵢ²]⁺
//! both:      Σ pᵢ = tr(FᴴF) = P_max/q
//! ```
//!
//! The proposed `yᵢ = [νπᵢ − σ²/λᵢ]⁺` solves the convex problem (opt4) of Cai & Lau (2016) for
//! `tr((Λ⁻¹ + Y/σ²)⁻¹)`: its KKT conditions give `1/λᵢ + yᵢ/σ² = πᵢ/(σ√μ)`, so `ν = σ/√μ`
//! (the paper's `√(λ_max(M)σ²/μ)`; `λ_max(M)` only rescales μ). The baseline is the textbook
//! water-filling of Cover & Thomas (ch. 9) with stream i carrying state component i.
//! Both water levels are found exactly by [`water_fill`], not by bisection.
//!
//! `σ²` is the effective noise per real dimension, `σ_z²/2`, the one the filter sees (SPEC 4).
//!
//! `V` and `Π` come from the Hermitian eigenproblem `HᴴH = V Π² Vᴴ` rather than from an SVD of
//! `H`: the two are the same decomposition, but nalgebra's SVD with singular vectors returns
//! wrong singular values for some inputs (dimforge/nalgebra#1172; 130 of 20 000 random
//! rank-deficient channels here), while its Hermitian eigensolver passed 200 000 such cases
//! with reconstruction error below 10⁻¹⁴. The Hermitian problem is solved the same way —
//! Householder tridiagonalisation, then the eigenvalue iteration on the real tridiagonal —
//! by [`crate::linalg`], with the iteration's rotations applied to a real matrix and
//! `vᵢ = Q zᵢ` formed only for the streams a precoder powers, at about a third of nalgebra's
//! cost. Every decomposition is also checked at run time against the trace identity
//! `Σλᵢ = tr(M)`, so a silent failure becomes an error.

use crate::channel::{C64, ChannelMatrix, LinkAllocator, PrecoderMatrix};
use crate::estimation::{EstimationError, InformationMatrix, Prior};
use crate::linalg::{HouseholderQ, all_finite_complex, hermitian_tridiagonal, tridiagonal_eigen};
use crate::plant::{STATE_DIM, StateMatrix};
use nalgebra::{DefaultAllocator, Dim, DimSub, OMatrix, OVector, U1};
use thiserror::Error;

/// Why no precoder was produced.
#[derive(Debug, Error, Clone, Copy, PartialEq)]
pub enum PrecodingError {
    /// The channel, noise or power is not finite, or the noise not positive.
    #[error("the precoder received a non-finite or non-positive input")]
    InvalidInput,
    /// The eigendecomposition of `HᴴH` did not converge.
    #[error("the eigendecomposition of the {0} did not converge")]
    NoConvergence(&'static str),
    /// The prior covariance could not be decomposed.
    #[error("the prior covariance: {0}")]
    Prior(#[from] EstimationError),
    /// An eigendecomposition converged but violates the trace identity `Σλᵢ = tr(M)`.
    #[error("the eigendecomposition of the {0} is inaccurate (trace identity violated)")]
    Inaccurate(&'static str),
}

/// What a precoder did: the streams it powered, its water level, and the information its
/// `F` delivers to the filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocation {
    /// Streams with positive power.
    pub active_streams: usize,
    /// The water level (`ν` for the proposed precoder, `w` for the baseline).
    pub water_level: f64,
    /// Power per stream `pᵢ`, for the first `r` streams (`tr(FᴴF) = Σ pᵢ`).
    pub powers: [f64; STATE_DIM],
    /// `J = Re(FᴴHᴴHF)/σ²` with its structure: stream i carries `pᵢπᵢ²/σ²` of information
    /// along its state direction, because the vᵢ are orthonormal eigenvectors of `HᴴH`.
    pub information: InformationMatrix,
}

/// A precoder maps this slot's channel and the a-priori covariance to a precoding matrix
/// that meets the power budget (SPEC 6, 8).
pub trait Precoder<NF: Dim, NL: Dim>
where
    NL: DimSub<U1>,
    DefaultAllocator: LinkAllocator<NF, NL>,
{
    /// Writes `F` into `f` for channel `h`, the a-priori covariance `prior` (whose
    /// decompositions a precoder computes only if it needs them), effective noise variance
    /// per real dimension `noise_variance` and power budget `power = P_max/q`.
    fn precode(
        &mut self,
        h: &ChannelMatrix<NF, NL>,
        prior: &Prior,
        noise_variance: f64,
        power: f64,
        f: &mut PrecoderMatrix<NL>,
    ) -> Result<Allocation, PrecodingError>;
}

/// The paper's control-aware precoder `F*` (eq. F_opt): minimises the expected Lyapunov drift
/// through the trace of the a-posteriori covariance (problems opt2–opt4).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LyapunovDrift;

/// The baseline's capacity-maximising water-filling `F = VΓ` (Sec. IV, SPEC 8), independent
/// of the control state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WaterFilling;

impl<NF: Dim, NL: Dim> Precoder<NF, NL> for LyapunovDrift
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
        let (eigenvalues, eigenvectors) = (&modes_of_prior.values, &modes_of_prior.vectors);
        let modes = channel_modes(h)?;
        let streams = modes.streams;
        let mut gains = [0.0; STATE_DIM];
        let mut floors = [f64::INFINITY; STATE_DIM];
        for i in 0..streams {
            let (pi2, lambda) = (modes.squared_gains[i], eigenvalues[i]);
            if modes.usable(i) && lambda > 0.0 {
                gains[i] = 1.0 / pi2.sqrt();
                floors[i] = noise_variance / (lambda * pi2);
            }
        }
        let mut powers = [0.0; STATE_DIM];
        let level = water_fill(
            &gains[..streams],
            &floors[..streams],
            power,
            &mut powers[..streams],
        );
        let mut vectors = f.clone_owned();
        modes.write_vectors(|i| powers[i] > 0.0, &mut vectors);
        f.fill(C64::new(0.0, 0.0));
        for (i, &p) in powers[..streams].iter().enumerate() {
            if p > 0.0 {
                // F += √pᵢ vᵢ sᵢᵀ.
                let v = vectors.column(i);
                let s = eigenvectors.column(i);
                for col in 0..STATE_DIM {
                    let weight = C64::new(p.sqrt() * s[col], 0.0);
                    f.column_mut(col).axpy(weight, &v, C64::new(1.0, 0.0));
                }
            }
        }
        let information =
            core::array::from_fn(|i| powers[i] * modes.squared_gains[i] / noise_variance);
        Ok(allocation(
            level,
            powers,
            InformationMatrix::PriorEigenbasis(information),
        ))
    }
}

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
        let streams = modes.streams;
        let gains = [1.0; STATE_DIM];
        let mut floors = [f64::INFINITY; STATE_DIM];
        for (i, floor) in floors.iter_mut().enumerate().take(streams) {
            if modes.usable(i) {
                *floor = noise_variance / modes.squared_gains[i];
            }
        }
        let mut powers = [0.0; STATE_DIM];
        let level = water_fill(
            &gains[..streams],
            &floors[..streams],
            power,
            &mut powers[..streams],
        );
        // Stream i carries state component i: column i of F is √pᵢ vᵢ.
        modes.write_vectors(|i| powers[i] > 0.0, f);
        for (i, &p) in powers[..streams].iter().enumerate() {
            if p > 0.0 {
                f.column_mut(i).scale_mut(p.sqrt());
            }
        }
        let information =
            core::array::from_fn(|i| powers[i] * modes.squared_gains[i] / noise_variance);
        Ok(allocation(
            level,
            powers,
            InformationMatrix::Diagonal(information),
        ))
    }
}

/// The exact solution of the weighted water-filling problem
/// `pᵢ = [ν aᵢ − bᵢ]⁺, Σ pᵢ = P` for gains `aᵢ > 0` and floors `bᵢ ≥ 0`; writes `pᵢ` into
/// `powers` and returns the level `ν`.
///
/// Stream i is active iff `ν > tᵢ = bᵢ/aᵢ`. For the active set `{j : tⱼ ≤ tᵢ}` the level is
/// `ν = (P + Σ bⱼ)/Σ aⱼ`, valid iff it lies in `(tᵢ, next threshold]`; exactly one set
/// qualifies because `Σ pᵢ(ν)` is strictly increasing above the lowest threshold. Trying
/// each of the K candidate sets is O(K²) for K ≤ n = 8 streams, needs no sorting buffer and
/// leaves no tolerance. Streams with `aᵢ ≤ 0` or a non-finite floor are unusable and get
/// zero power; with no usable stream or `P = 0` every power is zero and the level is 0.
///
/// With `aᵢ = 1` and `bᵢ = σ²/πᵢ²` this is the classic water-filling of Cover & Thomas.
/// The powers are finally rescaled so that `Σ pᵢ = P` holds to rounding even when the floors
/// are many times the budget and `ν aᵢ − bᵢ` cancels.
pub fn water_fill(gains: &[f64], floors: &[f64], power: f64, powers: &mut [f64]) -> f64 {
    assert!(gains.len() == floors.len() && powers.len() == gains.len());
    let usable = |i: usize| gains[i] > 0.0 && gains[i].is_finite() && floors[i].is_finite();
    let threshold = |i: usize| floors[i] / gains[i];
    powers.fill(0.0);
    if power.is_nan() || power <= 0.0 {
        return 0.0;
    }
    let mut level = None;
    for i in (0..gains.len()).filter(|&i| usable(i)) {
        let t = threshold(i);
        let (mut sum_a, mut sum_b, mut next) = (0.0, 0.0, f64::INFINITY);
        for j in (0..gains.len()).filter(|&j| usable(j)) {
            let tj = threshold(j);
            if tj <= t {
                sum_a += gains[j];
                sum_b += floors[j];
            } else {
                next = next.min(tj);
            }
        }
        let nu = (power + sum_b) / sum_a;
        if nu > t && nu <= next {
            level = Some(nu);
            break;
        }
    }
    let Some(nu) = level else { return 0.0 };
    for (i, p) in powers.iter_mut().enumerate() {
        if usable(i) {
            *p = (nu * gains[i] - floors[i]).max(0.0);
        }
    }
    // `ν·a − b` cancels when the floors dwarf the budget (relative error ε·b/P); rescaling
    // the active powers restores Σ pᵢ = P to rounding, as the power constraint demands.
    let total: f64 = powers.iter().sum();
    if total > 0.0 {
        let correction = power / total;
        powers.iter_mut().for_each(|p| *p *= correction);
    }
    nu
}

/// The channel's strongest `r` eigenmodes: `HᴴH = V Π² Vᴴ` with `π₁² ≥ π₂² ≥ …` (module docs).
/// The gains are explicit; the vectors `vᵢ = Q zₖ` are formed on request, and only for the
/// streams a precoder powers (3.4 of 8 on average for the proposed precoder in the paper's
/// sweeps, 5.9 for water-filling).
#[derive(Debug, Clone)]
pub struct ChannelModes<NL: Dim>
where
    DefaultAllocator: nalgebra::allocator::Allocator<NL, NL>,
{
    /// `πᵢ²` for the first `streams` modes, descending (zero beyond).
    pub squared_gains: [f64; STATE_DIM],
    /// `r = min(N_L, N_F, n)`: the streams a precoder can use.
    pub streams: usize,
    /// Eigenvectors of the tridiagonal `T = QᴴHᴴHQ`, column `order[i]` for mode i.
    basis: OMatrix<f64, NL, NL>,
    order: [usize; STATE_DIM],
    q: HouseholderQ<NL>,
}

impl<NL: Dim> ChannelModes<NL>
where
    DefaultAllocator: nalgebra::allocator::Allocator<NL, NL>,
{
    /// Whether mode i carries signal: `πᵢ²` above the eigensolver's rounding level
    /// `N_L·ε·π₁²`, so that a rank-deficient channel's null modes get no power.
    pub fn usable(&self, i: usize) -> bool {
        let n = self.basis.nrows() as f64;
        let pi2 = self.squared_gains[i];
        pi2 > 0.0 && pi2 > n * f64::EPSILON * self.squared_gains[0]
    }

    /// Writes the right singular vector `vᵢ` into column i of `out` for every mode i < r
    /// with `wanted(i)`, and zeros into the other columns. The wanted columns are gathered
    /// first so that the reflections of `Q` run over them alone.
    pub fn write_vectors(&self, wanted: impl Fn(usize) -> bool, out: &mut PrecoderMatrix<NL>)
    where
        DefaultAllocator: nalgebra::allocator::Allocator<NL, crate::channel::StateDim>,
    {
        out.fill(C64::new(0.0, 0.0));
        let mut target = [0usize; STATE_DIM];
        let mut count = 0;
        for i in (0..self.streams).filter(|&i| wanted(i)) {
            for (v, &z) in out
                .column_mut(count)
                .iter_mut()
                .zip(self.basis.column(self.order[i]).iter())
            {
                *v = C64::new(z, 0.0);
            }
            target[count] = i;
            count += 1;
        }
        let rows = out.nrows();
        self.q.apply(&mut out.as_mut_slice()[..count * rows]);
        // target[c] ≥ c increases strictly, so moving the last column first only ever
        // swaps into a column that is still zero.
        for c in (0..count).rev() {
            if target[c] != c {
                out.swap_columns(c, target[c]);
            }
        }
    }

    /// Every `vᵢ`, `i < r` (column i; zero beyond).
    pub fn vectors(&self) -> PrecoderMatrix<NL>
    where
        DefaultAllocator: nalgebra::allocator::Allocator<NL, crate::channel::StateDim>,
    {
        let (dim, _) = self.basis.shape_generic();
        let mut out =
            PrecoderMatrix::<NL>::from_element_generic(dim, nalgebra::Const, C64::new(0.0, 0.0));
        self.write_vectors(|_| true, &mut out);
        out
    }
}

/// The squared singular values of `h`, strongest first, and the means to form its right
/// singular vectors, from the Hermitian eigenproblem of `HᴴH` (module docs);
/// `r = min(N_L, N_F, n)` modes are kept.
pub fn channel_modes<NF: Dim, NL: DimSub<U1>>(
    h: &ChannelMatrix<NF, NL>,
) -> Result<ChannelModes<NL>, PrecodingError>
where
    DefaultAllocator: LinkAllocator<NF, NL>,
{
    const WHAT: &str = "channel Gram matrix HᴴH";
    let gram = lower_gram(h);
    let trace = gram.trace().re;
    if !trace.is_finite() {
        return Err(PrecodingError::InvalidInput);
    }
    // HᴴH = Q T Qᴴ with T real tridiagonal (complex Householder reflections, phases folded
    // into Q), then T = Z Λ Zᵀ by the real solver and vᵢ = Q zₖ: the rotations of the
    // eigenvalue iteration act on a real matrix, which is cheaper than on a complex one, and
    // the reflections only on the vectors a precoder uses.
    let (dim, _) = gram.shape_generic();
    let mut values = OVector::<f64, NL>::zeros_generic(dim, U1);
    let mut coupling = OVector::<f64, NL>::zeros_generic(dim, U1);
    let q = hermitian_tridiagonal(gram, values.as_mut_slice(), coupling.as_mut_slice());
    let mut basis = OMatrix::<f64, NL, NL>::identity_generic(dim, dim);
    tridiagonal_eigen(values.as_mut_slice(), coupling.as_mut_slice(), &mut basis)
        .map_err(|_| PrecodingError::NoConvergence(WHAT))?;
    check_trace(values.iter().sum(), trace, WHAT)?;
    let streams = h.nrows().min(h.ncols()).min(STATE_DIM);
    let order = largest(values.as_slice(), streams);
    let mut squared_gains = [0.0; STATE_DIM];
    for (gain, &k) in squared_gains.iter_mut().zip(&order[..streams]) {
        *gain = values[k].max(0.0);
    }
    Ok(ChannelModes {
        squared_gains,
        streams,
        basis,
        order,
        q,
    })
}

/// The lower triangle of `HᴴH` (the upper one left zero): all that the tridiagonalisation
/// reads, at a little over half the cost of the full product.
fn lower_gram<NF: Dim, NL: Dim>(h: &ChannelMatrix<NF, NL>) -> OMatrix<C64, NL, NL>
where
    DefaultAllocator:
        nalgebra::allocator::Allocator<NF, NL> + nalgebra::allocator::Allocator<NL, NL>,
{
    let (_, dim) = h.shape_generic();
    let mut gram = OMatrix::<C64, NL, NL>::from_element_generic(dim, dim, C64::new(0.0, 0.0));
    for j in 0..h.ncols() {
        let hj = h.column(j);
        for i in j..h.ncols() {
            let hi = h.column(i);
            // (HᴴH)ᵢⱼ = hᵢᴴhⱼ.
            let mut sum = C64::new(0.0, 0.0);
            for (a, b) in hi.iter().zip(hj.iter()) {
                sum += a.conj() * b;
            }
            gram[(i, j)] = sum;
        }
    }
    gram
}

/// `Σλᵢ = tr(M)` up to rounding of the `n` eigenvalues of a PSD matrix: the cheap check that
/// catches a decomposition that converged to wrong values.
fn check_trace(eigen_sum: f64, trace: f64, what: &'static str) -> Result<(), PrecodingError> {
    if (eigen_sum - trace).abs() <= 1e-10 * trace.abs().max(f64::MIN_POSITIVE) {
        Ok(())
    } else {
        Err(PrecodingError::Inaccurate(what))
    }
}

/// Indices of the `count` largest of `values` (at most n), largest first, by repeated
/// selection: no sorting buffer, O(count·len).
fn largest(values: &[f64], count: usize) -> [usize; STATE_DIM] {
    let mut order = [0usize; STATE_DIM];
    for i in 0..count.min(STATE_DIM) {
        let mut best = None;
        for (k, &v) in values.iter().enumerate() {
            if order[..i].contains(&k) {
                continue;
            }
            if best.is_none_or(|b: usize| v > values[b]) {
                best = Some(k);
            }
        }
        order[i] = best.expect("count ≤ len");
    }
    order
}

/// The information `J = Re(FᴴHᴴHF)/σ²` that precoder `F` delivers through channel `H` with
/// noise `σ²` per real dimension, computed directly: the reference against which a
/// precoder's declared [`Allocation::information`] is checked, and what a precoder without
/// structure can return as [`InformationMatrix::Full`].
pub fn information_of<NF: Dim, NL: Dim>(
    h: &ChannelMatrix<NF, NL>,
    f: &PrecoderMatrix<NL>,
    noise_variance: f64,
) -> StateMatrix
where
    DefaultAllocator: nalgebra::allocator::Allocator<NF, NL>
        + nalgebra::allocator::Allocator<NL, crate::channel::StateDim>
        + nalgebra::allocator::Allocator<NF, crate::channel::StateDim>,
{
    let g = h * f;
    let gram = g.ad_mul(&g);
    StateMatrix::from_fn(|i, j| gram[(i, j)].re / noise_variance)
}

fn check_inputs<NF: Dim, NL: Dim>(
    h: &ChannelMatrix<NF, NL>,
    noise_variance: f64,
    power: f64,
) -> Result<(), PrecodingError>
where
    DefaultAllocator: nalgebra::allocator::Allocator<NF, NL>,
{
    let finite = all_finite_complex(h.as_slice());
    if finite
        && noise_variance > 0.0
        && noise_variance.is_finite()
        && power >= 0.0
        && power.is_finite()
    {
        Ok(())
    } else {
        Err(PrecodingError::InvalidInput)
    }
}

fn allocation(level: f64, powers: [f64; STATE_DIM], information: InformationMatrix) -> Allocation {
    Allocation {
        active_streams: powers.iter().filter(|&&p| p > 0.0).count(),
        water_level: level,
        powers,
        information,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
    }

    /// Textbook water-filling examples (noise levels, total power → powers).
    #[test]
    fn water_filling_textbook_examples() {
        let cases: [(&[f64], f64, &[f64]); 3] = [
            (&[1.0, 4.0, 6.0, 3.0], 10.0, &[5.0, 2.0, 0.0, 3.0]),
            (&[5.0, 4.0, 3.0, 6.0], 10.0, &[2.0, 3.0, 4.0, 1.0]),
            (
                &[5.0, 4.0, 3.0, 6.0],
                5.0,
                &[2.0 / 3.0, 5.0 / 3.0, 8.0 / 3.0, 0.0],
            ),
        ];
        for (noise, total, expected) in cases {
            let mut p = vec![0.0; noise.len()];
            water_fill(&vec![1.0; noise.len()], noise, total, &mut p);
            assert!(
                close(&p, expected, 1e-12),
                "{noise:?} {total}: {p:?} vs {expected:?}"
            );
        }
    }

    #[test]
    fn water_filling_degenerate_cases() {
        let mut p = [0.0; 3];
        assert_eq!(
            water_fill(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0], 0.0, &mut p),
            0.0
        );
        assert_eq!(p, [0.0; 3]);
        // Unusable streams (zero gain, infinite floor) get nothing; the rest takes all.
        water_fill(&[0.0, 1.0, 1.0], &[1.0, f64::INFINITY, 2.0], 3.0, &mut p);
        assert_eq!(p, [0.0, 0.0, 3.0]);
        // Ties: two streams with equal floors share equally.
        water_fill(&[1.0, 1.0, 1.0], &[1.0, 1.0, 9.0], 4.0, &mut p);
        assert!(close(&p, &[2.0, 2.0, 0.0], 1e-15));
    }

    /// `HᴴH vᵢ = πᵢ² vᵢ` with orthonormal `vᵢ` and descending `πᵢ²` that sum to `‖H‖²` (all
    /// modes kept), for square, wide, tall and rank-deficient channels; any subset written
    /// alone is the same columns, with zeros elsewhere.
    #[test]
    fn channel_modes_are_the_eigenpairs_and_subsets_match() {
        use nalgebra::{DMatrix, Dyn};
        let mut s = 41u64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for case in 0..300 {
            let (nf, nl) = (1 + case % 9, 1 + (case / 9) % 9);
            let rank = 1 + case % nf.min(nl);
            let b = DMatrix::from_fn(nf, rank, |_, _| C64::new(next(), next()));
            let c = DMatrix::from_fn(rank, nl, |_, _| C64::new(next(), next()));
            let h: ChannelMatrix<Dyn, Dyn> = b * c;
            let modes = channel_modes(&h).unwrap();
            let v = modes.vectors();
            let gram = h.ad_mul(&h);
            let scale = gram.norm();
            let r = modes.streams;
            assert_eq!(r, nf.min(nl).min(STATE_DIM));
            for i in 0..r {
                let vi = v.column(i).into_owned();
                let residual = &gram * &vi - &vi * C64::new(modes.squared_gains[i], 0.0);
                assert!(residual.norm() <= 1e-13 * scale, "case {case} mode {i}");
                for j in 0..r {
                    let dot = v.column(j).dotc(&v.column(i));
                    let expected = if i == j { 1.0 } else { 0.0 };
                    assert!(
                        (dot - C64::new(expected, 0.0)).norm() <= 1e-13,
                        "case {case}"
                    );
                }
                if i > 0 {
                    assert!(modes.squared_gains[i] <= modes.squared_gains[i - 1]);
                }
            }
            if nl <= STATE_DIM {
                let total: f64 = modes.squared_gains[..r].iter().sum();
                let expected = gram.trace().re;
                if r == nl {
                    assert!((total - expected).abs() <= 1e-12 * expected, "case {case}");
                }
            }
            let wanted = |i: usize| (case >> (i % 5)) % 2 == 1;
            let mut subset = v.clone();
            modes.write_vectors(wanted, &mut subset);
            for i in 0..STATE_DIM {
                if i < r && wanted(i) {
                    assert_eq!(subset.column(i), v.column(i), "case {case}");
                } else {
                    assert!(subset.column(i).iter().all(|z| *z == C64::new(0.0, 0.0)));
                }
            }
        }
    }

    #[test]
    fn largest_selects_in_descending_order() {
        let v = [3.0, -1.0, 7.0, 7.0, 0.0, 2.0, 9.0, 1.0, 8.0];
        let order = largest(&v, 8);
        let picked: Vec<f64> = order.iter().map(|&i| v[i]).collect();
        assert_eq!(picked, vec![9.0, 8.0, 7.0, 7.0, 3.0, 2.0, 1.0, 0.0]);
        assert_eq!(&largest(&v, 2)[..2], &[6, 8]);
    }
}
