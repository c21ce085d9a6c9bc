//! The multicast objective, one follower's term: the a-posteriori trace and its gradient.
//!
//! ```text
//! J = Re(GᴴG)/σ²,  G = HF;   Σ = SΛSᵀ,   K = I + Λ^{1/2} SᵀJS Λ^{1/2}
//! tr Σ⁺ = tr((Σ⁻¹ + J)⁻¹) = Σ_j λ_j (K⁻¹)_jj
//! ∂ tr Σ⁺ / ∂F = −(2/σ²) Hᴴ G (Σ⁺)²,   Σ⁺ = S Λ^{1/2} K⁻¹ Λ^{1/2} Sᵀ
//! ```
//!
//! The gradient is the one of the real inner product `Re tr(DᴴdF)` on complex `F` (the
//! state is real, SPEC 4). The square-root form needs no `Σ⁻¹`, so a singular prior (a
//! state known exactly) is fine, and `K ≥ I` makes its Cholesky factor exist always.

use crate::estimation::Prior;
use crate::link::{C64, ChannelMatrix, LinkAllocator, PrecoderMatrix};
use crate::plant::{STATE_DIM, StateMatrix};
use crate::precoding::PrecodingError;
use nalgebra::{DefaultAllocator, Dim, DimSub, U1};

/// `(K⁻¹, the prior's modes)` of the module docs for precoder `f`.
fn inverse_gain<NF: Dim, NL>(
    h: &ChannelMatrix<NF, NL>,
    f: &PrecoderMatrix<NL>,
    prior: &Prior,
    noise_variance: f64,
) -> Result<(StateMatrix, crate::link::EffectiveMatrix<NF>), PrecodingError>
where
    NL: DimSub<U1>,
    DefaultAllocator: LinkAllocator<NF, NL>,
{
    let modes = prior.modes()?;
    let g = h * f;
    let gram = g.ad_mul(&g);
    let j = StateMatrix::from_fn(|r, c| gram[(r, c)].re / noise_variance);
    let rotated = modes.vectors.tr_mul(&(j * modes.vectors));
    let roots: [f64; STATE_DIM] = core::array::from_fn(|i| modes.values[i].sqrt());
    let k = StateMatrix::from_fn(|r, c| {
        let identity = if r == c { 1.0 } else { 0.0 };
        identity + roots[r] * rotated[(r, c)] * roots[c]
    });
    let k = StateMatrix::from_fn(|r, c| 0.5 * (k[(r, c)] + k[(c, r)]));
    let chol = k
        .cholesky()
        .ok_or(PrecodingError::NoConvergence("posterior gain"))?;
    Ok((chol.inverse(), g))
}

/// `tr Σ_{k|k}` after a reception through `G = HF` with noise `σ²` per real dimension
/// (module docs): one follower's term of `sum_trace`'s objective (SPEC 12).
pub fn posterior_trace<NF: Dim, NL>(
    h: &ChannelMatrix<NF, NL>,
    f: &PrecoderMatrix<NL>,
    prior: &Prior,
    noise_variance: f64,
) -> Result<f64, PrecodingError>
where
    NL: DimSub<U1>,
    DefaultAllocator: LinkAllocator<NF, NL>,
{
    let (inverse, _) = inverse_gain(h, f, prior, noise_variance)?;
    let values = &prior.modes()?.values;
    Ok((0..STATE_DIM).map(|i| values[i] * inverse[(i, i)]).sum())
}

/// [`posterior_trace`], with its gradient in `F` added to `gradient` (module docs).
pub fn posterior_trace_gradient<NF: Dim, NL>(
    h: &ChannelMatrix<NF, NL>,
    f: &PrecoderMatrix<NL>,
    prior: &Prior,
    noise_variance: f64,
    gradient: &mut PrecoderMatrix<NL>,
) -> Result<f64, PrecodingError>
where
    NL: DimSub<U1>,
    DefaultAllocator: LinkAllocator<NF, NL>,
{
    let (inverse, g) = inverse_gain(h, f, prior, noise_variance)?;
    let modes = prior.modes()?;
    let values = &modes.values;
    let trace = (0..STATE_DIM).map(|i| values[i] * inverse[(i, i)]).sum();
    // Σ⁺ = W K⁻¹ Wᵀ with W = S Λ^{1/2}.
    let root = modes.root();
    let posterior = root * inverse * root.transpose();
    let squared = posterior * posterior;
    let weight = squared.map(|v| C64::new(-2.0 * v / noise_variance, 0.0));
    let gs = g * weight;
    *gradient += h.ad_mul(&gs);
    Ok(trace)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::fill_rayleigh;
    use nalgebra::U8;
    use rand::SeedableRng;

    fn random_prior(rng: &mut rand_xoshiro::Xoshiro256PlusPlus) -> Prior {
        let a = StateMatrix::from_fn(|_, _| {
            rand_distr::Distribution::sample(&rand_distr::StandardNormal, rng)
        });
        Prior::new(a * a.transpose() * 0.3 + StateMatrix::identity() * 1e-3)
    }

    /// The square-root form agrees with the textbook `(Σ⁻¹ + J)⁻¹`, and the gradient with
    /// central differences of it along random complex directions.
    #[test]
    fn trace_and_gradient_match_the_definitions() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(5);
        for _ in 0..20 {
            let mut h = ChannelMatrix::<U8, U8>::zeros();
            fill_rayleigh(&mut rng, &mut h);
            let mut f = PrecoderMatrix::<U8>::zeros();
            fill_rayleigh(&mut rng, &mut f);
            f *= C64::new(0.1, 0.0);
            let prior = random_prior(&mut rng);
            let sigma2 = 0.3;
            let direct = {
                let g = h * f;
                let j = g.ad_mul(&g).map(|z| z.re / sigma2);
                (prior.covariance().try_inverse().unwrap() + j)
                    .try_inverse()
                    .unwrap()
                    .trace()
            };
            let value = posterior_trace(&h, &f, &prior, sigma2).unwrap();
            assert!(
                (value - direct).abs() <= 1e-9 * direct,
                "{value} vs {direct}"
            );
            let mut grad = PrecoderMatrix::<U8>::zeros();
            let again = posterior_trace_gradient(&h, &f, &prior, sigma2, &mut grad).unwrap();
            assert_eq!(again, value);
            let mut d = PrecoderMatrix::<U8>::zeros();
            fill_rayleigh(&mut rng, &mut d);
            let eps = 1e-6;
            let at =
                |t: f64| posterior_trace(&h, &(f + d * C64::new(t, 0.0)), &prior, sigma2).unwrap();
            let numeric = (at(eps) - at(-eps)) / (2.0 * eps);
            let analytic: f64 = grad
                .iter()
                .zip(d.iter())
                .map(|(g, d)| (g.conj() * d).re)
                .sum();
            assert!(
                (numeric - analytic).abs() <= 1e-5 * analytic.abs().max(1e-3),
                "{numeric} vs {analytic}"
            );
        }
    }

    /// Without a transmission nothing is learnt; a singular prior works (no Σ⁻¹).
    #[test]
    fn zero_precoder_and_singular_prior() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(6);
        let mut h = ChannelMatrix::<U8, U8>::zeros();
        fill_rayleigh(&mut rng, &mut h);
        let prior = random_prior(&mut rng);
        let zero = PrecoderMatrix::<U8>::zeros();
        let t = posterior_trace(&h, &zero, &prior, 0.5).unwrap();
        assert!((t - prior.covariance().trace()).abs() < 1e-12 * t);
        let mut singular = StateMatrix::identity();
        singular[(3, 3)] = 0.0;
        let mut f = PrecoderMatrix::<U8>::zeros();
        fill_rayleigh(&mut rng, &mut f);
        let t = posterior_trace(&h, &f, &Prior::new(singular), 0.5).unwrap();
        assert!(t.is_finite() && t < 7.0 && t > 0.0);
    }
}
