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

use crate::channel::{C64, ChannelMatrix, LinkAllocator, PrecoderMatrix};
use crate::estimation::EIGEN_MAX_ITERATIONS;
use crate::plant::{STATE_DIM, StateMatrix};
use nalgebra::{DefaultAllocator, Dim, DimMin, DimMinimum, DimSub, U1};
use thiserror::Error;

/// Iteration limit of the channel SVD: nalgebra's unbounded SVD never returns on a NaN input.
pub const SVD_MAX_ITERATIONS: usize = 1000;

/// Why no precoder was produced.
#[derive(Debug, Error, Clone, Copy, PartialEq)]
pub enum PrecodingError {
    /// The channel, covariance, noise or power is not finite, or noise/power not positive.
    #[error("the precoder received a non-finite or non-positive input")]
    InvalidInput,
    /// The SVD of the channel did not converge within its iteration limit.
    #[error("the channel SVD did not converge")]
    SvdNoConvergence,
    /// The eigendecomposition of the prior covariance did not converge.
    #[error("the eigendecomposition of the prior covariance did not converge")]
    EigenNoConvergence,
}

/// What a precoder did: the streams it powered and its water level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocation {
    /// Streams with positive power.
    pub active_streams: usize,
    /// The water level (`ν` for the proposed precoder, `w` for the baseline).
    pub water_level: f64,
    /// Power per stream `pᵢ`, for the first `r` streams (`tr(FᴴF) = Σ pᵢ`).
    pub powers: [f64; STATE_DIM],
}

/// A precoder maps this slot's channel and the a-priori covariance to a precoding matrix
/// that meets the power budget (SPEC 6, 8).
pub trait Precoder<NF: Dim, NL: Dim>
where
    NF: DimMin<NL>,
    DimMinimum<NF, NL>: DimSub<U1>,
    DefaultAllocator: LinkAllocator<NF, NL>,
{
    /// Writes `F` into `f` for channel `h`, prior covariance `prior`, effective noise
    /// variance per real dimension `noise_variance` and power budget `power = P_max/q`.
    fn precode(
        &mut self,
        h: &ChannelMatrix<NF, NL>,
        prior: &StateMatrix,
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
    NF: DimMin<NL>,
    DimMinimum<NF, NL>: DimSub<U1>,
    DefaultAllocator: LinkAllocator<NF, NL>,
{
    fn precode(
        &mut self,
        h: &ChannelMatrix<NF, NL>,
        prior: &StateMatrix,
        noise_variance: f64,
        power: f64,
        f: &mut PrecoderMatrix<NL>,
    ) -> Result<Allocation, PrecodingError> {
        check_inputs(h, prior, noise_variance, power)?;
        let eigen = prior
            .try_symmetric_eigen(f64::EPSILON, EIGEN_MAX_ITERATIONS)
            .ok_or(PrecodingError::EigenNoConvergence)?;
        let order = descending_order(eigen.eigenvalues.as_slice());
        let (svd, streams) = channel_svd(h)?;
        let mut gains = [0.0; STATE_DIM];
        let mut floors = [f64::INFINITY; STATE_DIM];
        for i in 0..streams {
            let pi = svd.singular_values[i];
            let lambda = eigen.eigenvalues[order[i]];
            if usable(pi, svd.singular_values[0]) && lambda > 0.0 {
                gains[i] = 1.0 / pi;
                floors[i] = noise_variance / (lambda * pi * pi);
            }
        }
        let mut powers = [0.0; STATE_DIM];
        let level = water_fill(
            &gains[..streams],
            &floors[..streams],
            power,
            &mut powers[..streams],
        );
        let v_adjoint = svd.v_t.as_ref().expect("V was requested");
        f.fill(C64::new(0.0, 0.0));
        for (i, &p) in powers[..streams].iter().enumerate() {
            if p > 0.0 {
                let amplitude = p.sqrt();
                let s = eigen.eigenvectors.column(order[i]);
                // F += √pᵢ vᵢ sᵢᵀ, with vᵢ the conjugate of row i of Vᴴ.
                for (row, v) in v_adjoint.row(i).iter().enumerate() {
                    let v = v.conj() * amplitude;
                    for col in 0..STATE_DIM {
                        f[(row, col)] += v * s[col];
                    }
                }
            }
        }
        Ok(allocation(level, powers))
    }
}

impl<NF: Dim, NL: Dim> Precoder<NF, NL> for WaterFilling
where
    NF: DimMin<NL>,
    DimMinimum<NF, NL>: DimSub<U1>,
    DefaultAllocator: LinkAllocator<NF, NL>,
{
    fn precode(
        &mut self,
        h: &ChannelMatrix<NF, NL>,
        prior: &StateMatrix,
        noise_variance: f64,
        power: f64,
        f: &mut PrecoderMatrix<NL>,
    ) -> Result<Allocation, PrecodingError> {
        check_inputs(h, prior, noise_variance, power)?;
        let (svd, streams) = channel_svd(h)?;
        let gains = [1.0; STATE_DIM];
        let mut floors = [f64::INFINITY; STATE_DIM];
        for (i, floor) in floors.iter_mut().enumerate().take(streams) {
            let pi = svd.singular_values[i];
            if usable(pi, svd.singular_values[0]) {
                *floor = noise_variance / (pi * pi);
            }
        }
        let mut powers = [0.0; STATE_DIM];
        let level = water_fill(
            &gains[..streams],
            &floors[..streams],
            power,
            &mut powers[..streams],
        );
        let v_adjoint = svd.v_t.as_ref().expect("V was requested");
        f.fill(C64::new(0.0, 0.0));
        for (i, &p) in powers[..streams].iter().enumerate() {
            if p > 0.0 {
                let amplitude = p.sqrt();
                for (row, v) in v_adjoint.row(i).iter().enumerate() {
                    f[(row, i)] = v.conj() * amplitude;
                }
            }
        }
        Ok(allocation(level, powers))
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
    nu
}

type ChannelSvd<NF, NL> = nalgebra::SVD<C64, NF, NL>;

/// The SVD `H = UΠVᴴ` with descending singular values (only `Vᴴ` is formed) and the stream
/// count `r = min(N_L, N_F, n)`.
fn channel_svd<NF: DimMin<NL>, NL: Dim>(
    h: &ChannelMatrix<NF, NL>,
) -> Result<(ChannelSvd<NF, NL>, usize), PrecodingError>
where
    DimMinimum<NF, NL>: DimSub<U1>,
    DefaultAllocator: LinkAllocator<NF, NL>,
{
    let streams = h.nrows().min(h.ncols()).min(STATE_DIM);
    let svd = h
        .clone_owned()
        .try_svd(false, true, f64::EPSILON, SVD_MAX_ITERATIONS)
        .ok_or(PrecodingError::SvdNoConvergence)?;
    Ok((svd, streams))
}

/// A singular value counts as zero below `n·ε·π₁`, the SVD's own rounding level, so that a
/// rank-deficient channel's null directions get no power.
fn usable(pi: f64, largest: f64) -> bool {
    pi > (STATE_DIM as f64) * f64::EPSILON * largest && pi > 0.0
}

fn check_inputs<NF: Dim, NL: Dim>(
    h: &ChannelMatrix<NF, NL>,
    prior: &StateMatrix,
    noise_variance: f64,
    power: f64,
) -> Result<(), PrecodingError>
where
    DefaultAllocator: nalgebra::allocator::Allocator<NF, NL>,
{
    let finite = h.iter().all(|z| z.re.is_finite() && z.im.is_finite())
        && prior.iter().all(|v| v.is_finite());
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

/// Indices of `values` in descending order (insertion sort: n = 8, no allocation).
fn descending_order(values: &[f64]) -> [usize; STATE_DIM] {
    let mut order: [usize; STATE_DIM] = core::array::from_fn(|i| i);
    for i in 1..STATE_DIM {
        let mut j = i;
        while j > 0 && values[order[j - 1]] < values[order[j]] {
            order.swap(j - 1, j);
            j -= 1;
        }
    }
    order
}

fn allocation(level: f64, powers: [f64; STATE_DIM]) -> Allocation {
    Allocation {
        active_streams: powers.iter().filter(|&&p| p > 0.0).count(),
        water_level: level,
        powers,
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

    #[test]
    fn descending_order_sorts() {
        let v = [3.0, -1.0, 7.0, 7.0, 0.0, 2.0, 9.0, 1.0];
        let order = descending_order(&v);
        for w in order.windows(2) {
            assert!(v[w[0]] >= v[w[1]]);
        }
    }
}
