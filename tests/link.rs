//! The link models of SPEC 10 against their closed forms, by Monte Carlo within stated
//! standard errors: Rician mean and power, Kronecker covariance, Gauss–Markov autocorrelation
//! and its exact d-slot step, the leader's channel estimate against the MMSE law (on Rician,
//! correlated and time-correlated links), Gilbert–Elliott loss rate and burst length; and the
//! properties the simulation relies on: each model keeps to its own stream, both schemes of a
//! realization see one channel process, the paper's link keeps its bits.

use eventmimo::link::{
    C64, ChannelMatrix, ChannelModel, ChannelParams, Csi, Erasures, GaussMarkovLaw, GilbertElliott,
    RayleighFading, Rician, bridge::MarkovLaw, doppler_correlation, exponential_correlation,
    steering,
};
use eventmimo::streams::{Purpose, RealizationSeed, Streams};
use nalgebra::{DMatrix, Dyn, U8};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

fn streams(realization: u64) -> Streams {
    Streams::new(RealizationSeed {
        seed: 17,
        point: 0,
        realization,
    })
}

/// A channel model built from `[channel]` parameters for 8×8 arrays over 64 slots.
fn model(params: ChannelParams) -> impl ChannelModel<U8, U8> {
    params.validate(0.1).unwrap();
    params.fading(0.1, 64, U8, U8)
}

fn zero() -> ChannelMatrix<U8, U8> {
    ChannelMatrix::<U8, U8>::zeros()
}

/// The half-wavelength ULA response `a(θ)_m = e^{jπ m sin θ}` at angles where it is known:
/// broadside (θ = 0) is 1 on every element; at 30° the phase steps by π/2 an element
/// (1, j, −1, −j, 1); at −90° by −π; to 1e-15 a phase of a few π (the rounding of `sin` and
/// of `π m sin θ`).
#[test]
fn steering_is_the_half_wavelength_array_response() {
    let i = C64::new(0.0, 1.0);
    let close = |a: C64, b: C64| (a - b).norm() < 1e-15 * 8.0;
    for m in 0..8 {
        assert_eq!(
            steering(0.0, m),
            C64::new(1.0, 0.0),
            "broadside, element {m}"
        );
    }
    let thirty = 30f64.to_radians();
    for (m, expected) in [
        (0, 1.0.into()),
        (1, i),
        (2, -C64::from(1.0)),
        (3, -i),
        (4, 1.0.into()),
    ] {
        assert!(
            close(steering(thirty, m), expected),
            "30°, element {m}: {}",
            steering(thirty, m)
        );
    }
    let endfire = (-90f64).to_radians();
    for (m, expected) in [(1, -C64::from(1.0)), (2, 1.0.into()), (3, -C64::from(1.0))] {
        assert!(close(steering(endfire, m), expected), "−90°, element {m}");
    }
}

/// Rician with fixed angles: the mean is the line-of-sight term √(K/(K+1)) a_F a_Lᴴ and
/// E|h|² = 1, per entry, over 20 000 realizations (standard errors: √((1/(K+1))/(2N)) per
/// part of the mean, and the sample power's, from |h|²'s own spread).
#[test]
fn rician_mean_is_the_line_of_sight_and_power_is_one() {
    let k = 3.0;
    let (leader, follower) = (20.0f64, -35.0f64);
    let params = ChannelParams {
        rician_k: Some(k),
        leader_angle_deg: Some(leader),
        follower_angle_deg: Some(follower),
        ..ChannelParams::default()
    };
    let mut m = model(params);
    let n = 20_000;
    let mut mean = DMatrix::<C64>::zeros(8, 8);
    let (mut power, mut power2) = (0.0, 0.0);
    let mut h = zero();
    for r in 0..n {
        let s = streams(r);
        m.start(&s);
        m.draw(5, &s, &mut h);
        for i in 0..8 {
            for j in 0..8 {
                mean[(i, j)] += h[(i, j)] / n as f64;
                let p = h[(i, j)].norm_sqr();
                power += p / (64 * n) as f64;
                power2 += p * p / (64 * n) as f64;
            }
        }
    }
    let se_part = (1.0 / (k + 1.0) / (2.0 * n as f64)).sqrt();
    let los = (k / (k + 1.0)).sqrt();
    for i in 0..8 {
        for j in 0..8 {
            let expected =
                steering(follower.to_radians(), i) * steering(leader.to_radians(), j).conj() * los;
            let d = mean[(i, j)] - expected;
            assert!(
                d.re.abs() < 5.0 * se_part && d.im.abs() < 5.0 * se_part,
                "({i},{j}): {d}"
            );
        }
    }
    let se_power = ((power2 - power * power) / (64 * n) as f64).sqrt();
    assert!(
        (power - 1.0).abs() < 5.0 * se_power,
        "E|h|² = {power} ± {se_power}"
    );
}

/// `E[e^{jπ m sin θ}]` for θ uniform in [−π/2, π/2): the sine part is odd and vanishes, and
/// the cosine part is `(1/2π)∮ cos(π m sin θ) dθ` over a whole period (sin θ takes the same
/// values on the other half), which the trapezoidal rule on 4096 points gives to rounding
/// (it converges geometrically for a smooth periodic integrand). This is `J₀(π m)`.
fn mean_steering_phase(m: usize) -> f64 {
    let points = 4096;
    (0..points)
        .map(|k| {
            let theta = 2.0 * std::f64::consts::PI * k as f64 / points as f64;
            (std::f64::consts::PI * m as f64 * theta.sin()).cos()
        })
        .sum::<f64>()
        / points as f64
}

/// Random angles per realization: the power is still one, and the mean is the line of
/// sight averaged over the angles. It does not vanish: element 0 of both arrays has phase 0
/// at every angle, so `E[h_00] = √(K/(K+1))`; with independent uniform angles
/// `E[h_ij] = √(K/(K+1)) E[e^{jπ i sin θ_F}] E[e^{−jπ j sin θ_L}] = √(K/(K+1)) J₀(πi) J₀(πj)`,
/// real. Each entry's sample mean is checked per part within 5 of its standard errors, taken
/// from that part's own sample spread over the N independent realizations (128 checks: a
/// union bound of 128 · 5.7·10⁻⁷ < 10⁻⁴ on a false alarm).
#[test]
fn rician_with_random_angles_keeps_unit_power_and_the_angle_averaged_mean() {
    let k = 10f64.powf(10.0 / 10.0);
    let mut m = model(ChannelParams {
        rician_k_db: Some(10.0),
        ..ChannelParams::default()
    });
    let n = 20_000;
    let (mut power, mut h) = (0.0, zero());
    let mut sum = [[C64::new(0.0, 0.0); 8]; 8];
    let mut sum_sq = [[(0.0, 0.0); 8]; 8];
    for r in 0..n {
        let s = streams(r);
        m.start(&s);
        m.draw(1, &s, &mut h);
        power += h.norm_squared() / (64 * n) as f64;
        for i in 0..8 {
            for j in 0..8 {
                let z = h[(i, j)];
                sum[i][j] += z;
                sum_sq[i][j].0 += z.re * z.re;
                sum_sq[i][j].1 += z.im * z.im;
            }
        }
    }
    assert!((power - 1.0).abs() < 0.02, "{power}");
    // The quadrature is J₀(π m): J₀(π) = −0.3042421776 (as in doppler_correlation_is_bessel_j0).
    assert!((mean_steering_phase(1) + 0.30424217764409).abs() < 1e-12);
    assert_eq!(mean_steering_phase(0), 1.0);
    let los = (k / (k + 1.0)).sqrt();
    let nf = n as f64;
    for i in 0..8 {
        for j in 0..8 {
            let mean = sum[i][j] / nf;
            let se = |sq: f64, m: f64| ((sq / nf - m * m) / nf).sqrt();
            let (se_re, se_im) = (se(sum_sq[i][j].0, mean.re), se(sum_sq[i][j].1, mean.im));
            let expected = los * mean_steering_phase(i) * mean_steering_phase(j);
            assert!(
                (mean.re - expected).abs() < 5.0 * se_re && mean.im.abs() < 5.0 * se_im,
                "E[h_{i}{j}] = {mean} ± ({se_re}, {se_im}), expected {expected}"
            );
        }
    }
}

/// Kronecker: `[R]_ij = ρ^{|i−j|}` (SPEC 10), written here as a product of |i−j| factors ρ,
/// and `E[vec H vec Hᴴ] = R_Lᵀ ⊗ R_F`, whose entry at (i + 8j, k + 8l) (vec stacks the
/// columns; row = follower antenna, column = leader antenna) is `ρ_L^{|j−l|} ρ_F^{|i−k|}`.
/// The sample covariance of N independent channels is checked against it entry by entry,
/// per part, and its diagonal (`E|h_ij|² = 1` at every ρ) on its own.
#[test]
fn kronecker_covariance_is_the_kronecker_product() {
    let power = |rho: f64, d: usize| (0..d).fold(1.0, |acc, _| acc * rho);
    for rho in [0.0, 0.3, 0.7, 0.95] {
        let r = exponential_correlation(rho, 8);
        for i in 0..8usize {
            for j in 0..8 {
                // powi's repeated squaring and the plain product differ by a few ulps.
                let expected = power(rho, i.abs_diff(j));
                assert!(
                    (r[(i, j)] - expected).abs() <= 4.0 * f64::EPSILON,
                    "ρ = {rho}, ({i},{j}): {} vs {expected}",
                    r[(i, j)]
                );
            }
        }
    }
    let (rho_l, rho_f) = (0.7, 0.4);
    let mut m = model(ChannelParams {
        leader_correlation: rho_l,
        follower_correlation: rho_f,
        ..ChannelParams::default()
    });
    let n = 20_000;
    let mut cov = DMatrix::<C64>::zeros(64, 64);
    let mut h = zero();
    for r in 0..n {
        let s = streams(r);
        m.start(&s);
        m.draw(3, &s, &mut h);
        let v = DMatrix::from_column_slice(64, 1, h.as_slice());
        cov += &v * v.adjoint() / C64::new(n as f64, 0.0);
    }
    let nf = n as f64;
    for a in 0..64usize {
        for b in 0..64usize {
            let (i, j, k, l) = (a % 8, a / 8, b % 8, b / 8);
            let c = power(rho_l, j.abs_diff(l)) * power(rho_f, i.abs_diff(k));
            // X = h_a h_b^* of circular Gaussians with unit variances and real covariance c:
            // E|X|² = 1 + c² and E[X²] = 2c² (Isserlis), so Var Re X = (1 + c²)/2 and
            // Var Im X = (1 − c²)/2. Six standard errors over 2·4096 checks: a union bound of
            // 2·4096·2·10⁻⁹ < 2·10⁻⁵ on a false alarm.
            let (se_re, se_im) = (
                ((1.0 + c * c) / (2.0 * nf)).sqrt(),
                ((1.0 - c * c) / (2.0 * nf)).sqrt(),
            );
            let d = cov[(a, b)] - C64::new(c, 0.0);
            assert!(
                d.re.abs() < 6.0 * se_re && d.im.abs() <= 6.0 * se_im,
                "({a},{b}): {} vs {c}",
                cov[(a, b)]
            );
        }
        // The unit diagonal: |h_a|² is exponential with mean 1 and variance 1 (standard
        // error 1/√N), and the diagonal of a sample covariance has no imaginary part.
        let p = cov[(a, a)];
        assert!(
            (p.re - 1.0).abs() < 6.0 / nf.sqrt() && p.im.abs() <= 1e-12,
            "E|h|² at {a}: {p}"
        );
    }
}

/// J₀ at known values (Abramowitz & Stegun, Table 9.1): J₀(0) = 1, J₀(1) = 0.7651976866,
/// J₀(2.404825557695773) = 0 (its first zero), J₀(5) = −0.1775967713; and ρ = J₀(2π f_D T_s).
#[test]
fn doppler_correlation_is_bessel_j0() {
    let j0 = |x: f64| doppler_correlation(x / (2.0 * std::f64::consts::PI), 1.0);
    assert_eq!(j0(0.0), 1.0);
    assert!((j0(1.0) - 0.7651976865579666).abs() < 1e-12);
    assert!(j0(2.404825557695773).abs() < 1e-12);
    assert!((j0(5.0) + 0.1775967713143383).abs() < 1e-12);
    // 5 Hz at T_s = 0.1 s is 1/(2T_s): ρ = J₀(π) = −0.3042.
    assert!((doppler_correlation(5.0, 0.1) + 0.30424217764409).abs() < 1e-10);
}

/// Gauss–Markov through the fading model: the autocorrelation at lags 1…5 is ρ^d within 5
/// standard errors, whatever slots were asked for before (queries in a shuffled order give
/// the same channels).
#[test]
fn gauss_markov_autocorrelation_is_rho_to_the_lag() {
    let rho = 0.8;
    let mut m = model(ChannelParams {
        time_correlation: Some(rho),
        ..ChannelParams::default()
    });
    let n = 4000;
    let mut sums = [C64::new(0.0, 0.0); 6];
    let (mut h0, mut hd) = (zero(), zero());
    for r in 0..n {
        let s = streams(r);
        m.start(&s);
        m.draw(21, &s, &mut h0);
        for (d, sum) in sums.iter_mut().enumerate() {
            m.draw(21 + d as u64, &s, &mut hd);
            for (a, b) in hd.iter().zip(h0.iter()) {
                *sum += a * b.conj() / (64 * n) as f64;
            }
        }
    }
    for (d, sum) in sums.iter().enumerate() {
        let c = rho.powi(d as i32);
        // 64 entries per realization, independent: standard error √((1 + c²)/(2·64N)) per part.
        let se = ((1.0 + c * c) / (2.0 * 64.0 * n as f64)).sqrt();
        assert!(
            (sum.re - c).abs() < 5.0 * se && sum.im.abs() < 5.0 * se,
            "lag {d}: {sum} vs {c}"
        );
    }
    // Order of queries does not matter.
    let s = streams(3);
    let (mut a, mut b) = (zero(), zero());
    m.start(&s);
    m.draw(40, &s, &mut a);
    m.start(&s);
    for slot in [7, 63, 2, 40] {
        m.draw(slot, &s, &mut b);
    }
    assert_eq!(a, b);
}

/// The exact d-slot step equals d single steps in distribution: both give X_d with
/// E[X_d X̄_0] = ρ^d and unit variance, over 40 000 draws of one entry each.
#[test]
fn the_exact_step_equals_repeated_single_steps() {
    let rho: f64 = 0.9;
    let d = 7u64;
    let law = GaussMarkovLaw::<Dyn, Dyn>::new(rho);
    let n = 40_000;
    let (mut direct, mut stepped) = ([0.0f64; 3], [0.0f64; 3]);
    for r in 0..n {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(r);
        let mut x0 = ChannelMatrix::<Dyn, Dyn>::zeros(1, 1);
        law.stationary(&mut rng, &mut x0);
        let mut out = x0.clone();
        law.forward(&x0, d, &mut rng, &mut out);
        let mut walk = x0.clone();
        let mut next = x0.clone();
        for _ in 0..d {
            law.forward(&walk, 1, &mut rng, &mut next);
            std::mem::swap(&mut walk, &mut next);
        }
        for (acc, x) in [(&mut direct, out[0]), (&mut stepped, walk[0])] {
            acc[0] += (x * x0[0].conj()).re / n as f64;
            acc[1] += x.norm_sqr() / n as f64;
            acc[2] += (x * x0[0].conj()).im / n as f64;
        }
    }
    let c = rho.powi(d as i32);
    let se = ((1.0 + c * c) / (2.0 * n as f64)).sqrt();
    for acc in [direct, stepped] {
        assert!(
            (acc[0] - c).abs() < 5.0 * se,
            "covariance {} vs {c}",
            acc[0]
        );
        assert!(
            (acc[1] - 1.0).abs() < 5.0 / (n as f64).sqrt(),
            "variance {}",
            acc[1]
        );
        assert!(acc[2].abs() < 5.0 * se);
    }
}

/// CSI error: H − Ĥ has covariance σ_e² I, Ĥ has variance 1 − σ_e², and the two are
/// uncorrelated (the MMSE model), over 20 000 slots of an i.i.d. channel.
#[test]
fn csi_error_has_the_stated_covariance() {
    let sigma_e2 = 0.3;
    let csi = Csi {
        error: sigma_e2,
        delay: 0,
    };
    let mut m = model(ChannelParams::default());
    let n = 20_000;
    let (mut h, mut hat) = (zero(), zero());
    let mut error_cov = DMatrix::<C64>::zeros(64, 64);
    let (mut hat_power, mut cross) = (0.0, C64::new(0.0, 0.0));
    for r in 0..n {
        let s = streams(r);
        m.start(&s);
        m.draw(9, &s, &mut h);
        csi.estimate(9, &mut m, &s, &h, &mut hat);
        let e = DMatrix::from_column_slice(64, 1, (h - hat).as_slice());
        error_cov += &e * e.adjoint() / C64::new(n as f64, 0.0);
        hat_power += hat.norm_squared() / (64 * n) as f64;
        cross += hat
            .iter()
            .zip(e.iter())
            .map(|(a, b)| a * b.conj())
            .sum::<C64>()
            / (64 * n) as f64;
    }
    let se = 1.0 / (n as f64).sqrt();
    for i in 0..64 {
        for j in 0..64 {
            let expected = if i == j { sigma_e2 } else { 0.0 };
            assert!(
                (error_cov[(i, j)] - C64::new(expected, 0.0)).norm() < 5.0 * se * sigma_e2 * 2.0,
                "({i},{j}) {}",
                error_cov[(i, j)]
            );
        }
    }
    assert!((hat_power - (1.0 - sigma_e2)).abs() < 5.0 / (64.0 * n as f64).sqrt());
    assert!(cross.norm() < 5.0 / (64.0 * n as f64).sqrt(), "{cross}");
}

/// The slot of the estimates below.
const CSI_SLOT: u64 = 9;

/// Which channel the leader's estimate is held against.
#[derive(Clone, Copy)]
enum Truth {
    /// The channel the transmission goes through, `H_k` (of the process's slot k + d).
    Sent,
    /// The channel of the slot the leader estimated, k, whatever the delay.
    Estimated,
}

/// Monte Carlo moments of the leader's estimate `Ĥ` of slot [`CSI_SLOT`] and of its error
/// `E = H − Ĥ`, one draw per realization: per entry of the 8×8 channel (in column-major
/// order, entry `(r, c)` at `r + 8c`, as `vec`), and the 64×64 second moments of `vec`.
struct EstimateMoments {
    /// The number of realizations.
    n: f64,
    /// `E[E_ij]`.
    error_mean: Vec<C64>,
    /// `E|E_ij|²`.
    error_power: Vec<f64>,
    /// `E[Ĥ_ij]`.
    estimate_mean: Vec<C64>,
    /// `E[Ĥ_ij conj(E_ij)]`.
    cross: Vec<C64>,
    /// `E[m_ij conj(E_ij)]`, `m = √(K/(K+1)) a_F a_Lᴴ` the realization's line of sight.
    line_of_sight_cross: Vec<C64>,
    /// `E[vec E vec Eᴴ]`.
    error_covariance: DMatrix<C64>,
    /// `E[vec Ĥ vec Eᴴ]`.
    cross_covariance: DMatrix<C64>,
}

impl EstimateMoments {
    /// `Cov(Ĥ_ij, E_ij) = E[Ĥ_ij conj(E_ij)] − E[Ĥ_ij] conj(E[E_ij])`, entry `a` of `vec`.
    fn covariance(&self, a: usize) -> C64 {
        self.cross[a] - self.estimate_mean[a] * self.error_mean[a].conj()
    }
}

/// The moments of the estimate over `n` realizations of the `[channel]` model `params`,
/// the error taken against the channel `truth` says.
fn estimate_moments(params: ChannelParams, truth: Truth, n: u64) -> EstimateMoments {
    let csi = params.csi();
    let mut m = model(params);
    // The line of sight of each realization: a Rician layer over anything draws the same
    // angles from the same streams as the composed model's.
    let angles = params
        .leader_angle_deg
        .zip(params.follower_angle_deg)
        .map(|(l, f)| (l.to_radians(), f.to_radians()));
    let k = params.k_factor();
    let mut los = Rician::new(RayleighFading, k, angles, U8, U8);
    let los_scale = (k / (k + 1.0)).sqrt();
    let zero64 = || vec![C64::new(0.0, 0.0); 64];
    let mut moments = EstimateMoments {
        n: n as f64,
        error_mean: zero64(),
        error_power: vec![0.0; 64],
        estimate_mean: zero64(),
        cross: zero64(),
        line_of_sight_cross: zero64(),
        error_covariance: DMatrix::zeros(64, 64),
        cross_covariance: DMatrix::zeros(64, 64),
    };
    let (mut sent, mut estimated, mut hat) = (zero(), zero(), zero());
    let weight = 1.0 / n as f64;
    for r in 0..n {
        let s = streams(r);
        m.start(&s);
        ChannelModel::<U8, U8>::start(&mut los, &s);
        m.draw(csi.true_slot(CSI_SLOT), &s, &mut sent);
        csi.estimate(CSI_SLOT, &mut m, &s, &sent, &mut hat);
        let h = match truth {
            Truth::Sent => &sent,
            Truth::Estimated => {
                m.draw(CSI_SLOT, &s, &mut estimated);
                &estimated
            }
        };
        let error = h - hat;
        let (e, hat_vec, l) = (
            error.as_slice(),
            hat.as_slice(),
            los.line_of_sight().as_slice(),
        );
        for a in 0..64 {
            moments.error_mean[a] += e[a] * weight;
            moments.error_power[a] += e[a].norm_sqr() * weight;
            moments.estimate_mean[a] += hat_vec[a] * weight;
            moments.cross[a] += hat_vec[a] * e[a].conj() * weight;
            moments.line_of_sight_cross[a] += l[a] * los_scale * e[a].conj() * weight;
            for b in 0..64 {
                moments.error_covariance[(a, b)] += e[a] * e[b].conj() * weight;
                moments.cross_covariance[(a, b)] += hat_vec[a] * e[b].conj() * weight;
            }
        }
    }
    moments
}

/// Asserts the docs' MMSE law of the estimate (guide/src/experiment-file.md, `csi_error`):
/// `E = H − Ĥ = √(1/(K+1)) R_F^{1/2} (X − X̂) R_L^{1/2}` with `X − X̂ ~ CN(0, σ_e²)` i.i.d.
/// and independent of `X̂`, so `E` has zero mean, `E[vec E vec Eᴴ] = v · R_Lᵀ ⊗ R_F` with
/// `v = σ_e²/(K+1)` its power per entry, and `E` is uncorrelated with `Ĥ` and with the line
/// of sight `m`: `E[vec Ĥ vec Eᴴ] = 0`. Every bound is 5 standard errors of the law itself
/// (so that the same bound serves before and after a change), stated where it is set;
/// `E|Ĥ_ij|² = 1 − v` since `E|h_ij|² = 1` and `Ĥ ⊥ E`. Each criterion reports its worst
/// entry, and every criterion that fails is named in one panic.
fn assert_mmse_law(moments: &EstimateMoments, k: f64, v: f64, correlation: &DMatrix<f64>) {
    let n = moments.n;
    // E_ij ~ CN(0, v): its sample mean has standard error √(v/n) (√(v/(2n)) a part).
    let se_mean = (v / n).sqrt();
    // |E_ij|² ~ v·Exp(1): standard deviation v.
    let se_power = v / n.sqrt();
    // Ĥ_a conj(E_b), E independent of Ĥ and zero-mean: variance E|Ĥ_a|² v = (1 − v) v.
    // Subtracting the sample means moves the covariance by O(1/n) only.
    let se_cross = ((1.0 - v) * v / n).sqrt();
    // m_ij conj(E_ij): variance |m_ij|² v = K/(K+1) · v.
    let se_los = (k / (k + 1.0) * v / n).sqrt();
    // E_a conj(E_b) of jointly circular Gaussians: variance C_aa C_bb + |C_ab|² − |C_ab|² = v².
    let se_covariance = v / n.sqrt();
    let entry = |a: usize| format!("({}, {})", a % 8, a / 8);
    let pair = |(a, b): (usize, usize)| format!("{} × {}", entry(a), entry(b));
    // (criterion, worst |got − expected|, where, got, expected, standard error)
    let mut worst: Vec<(&str, f64, String, C64, f64, f64)> = Vec::new();
    let mut check = |name, items: &mut dyn Iterator<Item = (String, C64, f64)>, se: f64| {
        let (at, got, expected) = items
            .max_by(|x, y| (x.1 - x.2).norm().total_cmp(&(y.1 - y.2).norm()))
            .expect("64 entries");
        worst.push((name, (got - expected).norm(), at, got, expected, se));
    };
    let entries = || 0..64usize;
    let pairs = || (0..64usize).flat_map(|a| (0..64usize).map(move |b| (a, b)));
    check(
        "E[E_ij] = 0",
        &mut entries().map(|a| (entry(a), moments.error_mean[a], 0.0)),
        se_mean,
    );
    check(
        "E|E_ij|² = σ_e²/(K+1)",
        &mut entries().map(|a| (entry(a), C64::new(moments.error_power[a], 0.0), v)),
        se_power,
    );
    check(
        "E[Ĥ_ij conj(E_ij)] = 0",
        &mut entries().map(|a| (entry(a), moments.cross[a], 0.0)),
        se_cross,
    );
    check(
        "Cov(Ĥ_ij, E_ij) = 0",
        &mut entries().map(|a| (entry(a), moments.covariance(a), 0.0)),
        se_cross,
    );
    check(
        "E[m_ij conj(E_ij)] = 0",
        &mut entries().map(|a| (entry(a), moments.line_of_sight_cross[a], 0.0)),
        se_los,
    );
    check(
        "E[vec E vec Eᴴ] = σ_e²/(K+1) R_Lᵀ⊗R_F",
        &mut pairs().map(|p| (pair(p), moments.error_covariance[p], v * correlation[p])),
        se_covariance,
    );
    check(
        "E[vec Ĥ vec Eᴴ] = 0",
        &mut pairs().map(|p| (pair(p), moments.cross_covariance[p], 0.0)),
        se_cross,
    );
    let mean_power = moments.error_power.iter().sum::<f64>() / 64.0;
    println!("E|E_ij|² averaged over the entries: {mean_power:.4} (σ_e²/(K+1) = {v:.4})");
    let mut failures = Vec::new();
    for (name, deviation, at, got, expected, se) in worst {
        let spread = if se > 0.0 {
            format!("{:.1} standard errors of {se:.1e}", deviation / se)
        } else {
            "exactly, without a line of sight".into()
        };
        let line = format!("{name}: worst at {at}, {got:.4} vs {expected:.4} ({spread})");
        println!("{line}");
        // A zero standard error (no line of sight) asks for an exact zero.
        if deviation > 5.0 * se || (se == 0.0 && deviation != 0.0) {
            failures.push(line);
        }
    }
    assert!(
        failures.is_empty(),
        "not the MMSE law:\n{}",
        failures.join("\n")
    );
}

/// `R_Lᵀ ⊗ R_F` of the exponential model, the covariance of `vec H` (SPEC 10).
fn kronecker_correlation(rho_l: f64, rho_f: f64) -> DMatrix<f64> {
    exponential_correlation(rho_l, 8)
        .transpose()
        .kronecker(&exponential_correlation(rho_f, 8))
}

/// Imperfect CSI on a Rician link, K = 3 at fixed angles: the leader knows the line of sight
/// (long-term), so its estimate is the MMSE one of the scattered part alone, and the error has
/// zero mean, power σ_e²/(K+1) = 0.075 per entry, white, and is uncorrelated with the
/// estimate, over 20 000 realizations.
#[test]
fn csi_estimate_of_a_rician_link_is_the_mmse_one() {
    let (k, sigma_e2) = (3.0, 0.3);
    let params = ChannelParams {
        rician_k: Some(k),
        leader_angle_deg: Some(20.0),
        follower_angle_deg: Some(-35.0),
        csi_error: sigma_e2,
        ..ChannelParams::default()
    };
    let moments = estimate_moments(params, Truth::Sent, 20_000);
    assert_mmse_law(
        &moments,
        k,
        sigma_e2 / (k + 1.0),
        &kronecker_correlation(0.0, 0.0),
    );
}

/// As [`csi_estimate_of_a_rician_link_is_the_mmse_one`], with the angles drawn per
/// realization: the law holds given the angles, so pooled too, and the error is
/// uncorrelated with each realization's line of sight.
#[test]
fn csi_estimate_of_a_rician_link_with_random_angles_is_the_mmse_one() {
    let (k, sigma_e2) = (3.0, 0.3);
    let params = ChannelParams {
        rician_k: Some(k),
        csi_error: sigma_e2,
        ..ChannelParams::default()
    };
    let moments = estimate_moments(params, Truth::Sent, 20_000);
    assert_mmse_law(
        &moments,
        k,
        sigma_e2 / (k + 1.0),
        &kronecker_correlation(0.0, 0.0),
    );
}

/// Imperfect CSI on correlated arrays, ρ_L = 0.7, ρ_F = 0.5: the leader knows `R_L`, `R_F`
/// (long-term), so the error is `R_F^{1/2}(X − X̂)R_L^{1/2}`, of covariance
/// `σ_e² R_Lᵀ ⊗ R_F` (its diagonal σ_e², the exponential model's unit diagonal), and every
/// entry of the estimate is uncorrelated with every entry of the error, over 20 000
/// realizations.
#[test]
fn csi_estimate_of_a_correlated_link_is_the_mmse_one() {
    let (rho_l, rho_f, sigma_e2) = (0.7, 0.5, 0.3);
    let params = ChannelParams {
        leader_correlation: rho_l,
        follower_correlation: rho_f,
        csi_error: sigma_e2,
        ..ChannelParams::default()
    };
    let moments = estimate_moments(params, Truth::Sent, 20_000);
    assert_mmse_law(
        &moments,
        0.0,
        sigma_e2,
        &kronecker_correlation(rho_l, rho_f),
    );
    // Closed form: Cov(E_{r,c}, E_{r',c'}) = σ_e² ρ_F^{|r−r'|} ρ_L^{|c−c'|}, entry (r, c) at
    // r + 8c of vec. One standard error is σ_e²/√n (see `assert_mmse_law`).
    let se = sigma_e2 / moments.n.sqrt();
    let at = |r: usize, c: usize| r + 8 * c;
    for ((r, c), (r2, c2), expected) in [
        ((0, 0), (0, 0), sigma_e2),
        ((5, 6), (5, 6), sigma_e2),
        ((0, 0), (1, 0), sigma_e2 * rho_f),
        ((0, 0), (0, 1), sigma_e2 * rho_l),
        ((2, 1), (0, 4), sigma_e2 * rho_f * rho_f * rho_l.powi(3)),
    ] {
        let got = moments.error_covariance[(at(r, c), at(r2, c2))];
        assert!(
            (got - C64::new(expected, 0.0)).norm() < 5.0 * se,
            "Cov(E_{r}{c}, E_{r2}{c2}) = {got:.4}, not {expected:.4} (± {se:.1e})"
        );
    }
}

/// Both: K = 3 at fixed angles over ρ_L = 0.7, ρ_F = 0.5: the error covariance is
/// `σ_e²/(K+1) · R_Lᵀ ⊗ R_F`, the rest of the MMSE law as above, over 20 000 realizations.
#[test]
fn csi_estimate_of_a_rician_correlated_link_is_the_mmse_one() {
    let (k, rho_l, rho_f, sigma_e2) = (3.0, 0.7, 0.5, 0.3);
    let params = ChannelParams {
        rician_k: Some(k),
        leader_angle_deg: Some(20.0),
        follower_angle_deg: Some(-35.0),
        leader_correlation: rho_l,
        follower_correlation: rho_f,
        csi_error: sigma_e2,
        ..ChannelParams::default()
    };
    let moments = estimate_moments(params, Truth::Sent, 20_000);
    let v = sigma_e2 / (k + 1.0);
    assert_mmse_law(&moments, k, v, &kronecker_correlation(rho_l, rho_f));
    // Closed form, as in the correlated test, scaled by 1/(K+1).
    let se = v / moments.n.sqrt();
    let got = moments.error_covariance[(0, 1 + 8)];
    let expected = v * rho_f * rho_l;
    assert!(
        (got - C64::new(expected, 0.0)).norm() < 5.0 * se,
        "Cov(E_00, E_11) = {got:.4}, not σ_e²/(K+1)·ρ_Fρ_L = {expected:.4} (± {se:.1e})"
    );
}

/// Outdated CSI, K = 3 at fixed angles, Gauss–Markov ρ = 0.9, d = 3 slots: the estimate is
/// the MMSE one of the channel of slot k (the MMSE law holds against it), while the
/// transmission goes through the process's slot k + d: against that one the error per entry
/// is `√(1/(K+1))(X_{k+d} − X̂_k)`, of power `(2 − σ_e² − 2ρ^d(1 − σ_e²))/(K+1)`
/// (`E[X_{k+d} conj(X̂_k)] = ρ^d(1 − σ_e²)`), over 20 000 realizations.
#[test]
fn outdated_csi_estimates_the_channel_d_slots_before() {
    let (k, rho, delay, sigma_e2) = (3.0, 0.9f64, 3, 0.3);
    let params = ChannelParams {
        rician_k: Some(k),
        leader_angle_deg: Some(20.0),
        follower_angle_deg: Some(-35.0),
        time_correlation: Some(rho),
        csi_error: sigma_e2,
        csi_delay: delay,
        ..ChannelParams::default()
    };
    let estimated = estimate_moments(params, Truth::Estimated, 20_000);
    assert_mmse_law(
        &estimated,
        k,
        sigma_e2 / (k + 1.0),
        &kronecker_correlation(0.0, 0.0),
    );
    let sent = estimate_moments(params, Truth::Sent, 20_000);
    let expected = (2.0 - sigma_e2 - 2.0 * rho.powi(delay as i32) * (1.0 - sigma_e2)) / (k + 1.0);
    // |E_ij|² ~ expected · Exp(1): standard error expected/√n.
    let se = expected / sent.n.sqrt();
    let mean_power = sent.error_power.iter().sum::<f64>() / 64.0;
    println!("against the sent channel, E|E_ij|² averaged: {mean_power:.4} ({expected:.4})");
    for (a, power) in sent.error_power.iter().enumerate() {
        assert!(
            (power - expected).abs() < 5.0 * se,
            "E|E|² at {a} = {power:.4}, not {expected:.4} (± {se:.1e})"
        );
    }
}

/// K = 0 without spatial correlation, the estimate is the one the paper's link always had,
/// bit for bit: the channel the leader estimated (`H` itself without delay, the process's
/// slot k with one), times `1 − σ_e²`, plus `√(σ_e²(1 − σ_e²)) ξ` from the CSI-error stream
/// of slot k, entry by entry in column-major order; for i.i.d. and time-correlated fading,
/// without and with a delay, and with a delay alone.
#[test]
fn csi_estimate_of_the_paper_link_keeps_its_bits() {
    use rand_distr::{Distribution, StandardNormal};
    let gauss_markov = |csi_error, csi_delay| ChannelParams {
        time_correlation: Some(0.9),
        csi_error,
        csi_delay,
        ..ChannelParams::default()
    };
    for params in [
        ChannelParams {
            csi_error: 0.3,
            ..ChannelParams::default()
        },
        gauss_markov(0.3, 0),
        gauss_markov(0.3, 2),
        gauss_markov(0.0, 2),
    ] {
        let csi = params.csi();
        let mut m = model(params);
        let (mut h, mut hat, mut old) = (zero(), zero(), zero());
        for r in 0..50 {
            let s = streams(r);
            m.start(&s);
            for slot in [0, 9, 40, 41] {
                m.draw(csi.true_slot(slot), &s, &mut h);
                csi.estimate(slot, &mut m, &s, &h, &mut hat);
                if csi.delay > 0 {
                    m.draw(slot, &s, &mut old);
                } else {
                    old.copy_from(&h);
                }
                if csi.error > 0.0 {
                    let keep = 1.0 - csi.error;
                    let scale = (csi.error * keep / 2.0).sqrt();
                    let mut rng = s.at(Purpose::CsiError, slot);
                    for entry in old.iter_mut() {
                        let re: f64 = StandardNormal.sample(&mut rng);
                        let im: f64 = StandardNormal.sample(&mut rng);
                        *entry = *entry * keep + C64::new(scale * re, scale * im);
                    }
                }
                for (a, (new, old)) in hat.iter().zip(old.iter()).enumerate() {
                    assert!(
                        new.re.to_bits() == old.re.to_bits()
                            && new.im.to_bits() == old.im.to_bits(),
                        "{params:?}, realization {r}, slot {slot}, entry {a}: {new} vs {old}"
                    );
                }
            }
        }
    }
}

/// The layers compose the white process as SPEC 10 writes them, entry by entry: the channel
/// is `√(K/(K+1)) a_F a_Lᴴ + √(1/(K+1)) R_F^{1/2} X R_L^{1/2}` of the white draw `X` (the
/// model at K = 0 and ρ = 0 on the same streams), and the leader's estimate is the same of
/// the white estimate `X̂` (that model's estimate, the former formula bit for bit, tested
/// above), with the roots from their own eigendecomposition here; to 1e-12, the rounding of
/// two 8-term sums of unit-size terms. With a delay too: the estimate is of the white draw of
/// slot k.
#[test]
fn the_layers_compose_the_white_draw_and_the_white_estimate() {
    let root = |rho: f64| {
        let eigen = exponential_correlation(rho, 8).symmetric_eigen();
        let roots = eigen.eigenvalues.map(|l| l.max(0.0).sqrt());
        (&eigen.eigenvectors * DMatrix::from_diagonal(&roots) * eigen.eigenvectors.transpose())
            .map(|x| C64::new(x, 0.0))
    };
    let (k, rho_l, rho_f): (f64, f64, f64) = (3.0, 0.7, 0.5);
    let (leader, follower) = (20f64.to_radians(), (-35f64).to_radians());
    let (root_l, root_f) = (root(rho_l), root(rho_f));
    let los = DMatrix::from_fn(8, 8, |i, j| {
        steering(follower, i) * steering(leader, j).conj() * (k / (k + 1.0)).sqrt()
    });
    let compose = |white: &ChannelMatrix<U8, U8>| {
        let white = DMatrix::from_column_slice(8, 8, white.as_slice());
        &los + &root_f * white * &root_l * C64::new((1.0 / (k + 1.0)).sqrt(), 0.0)
    };
    for (time_correlation, csi_delay) in [(None, 0), (Some(0.9), 2)] {
        let white_params = ChannelParams {
            time_correlation,
            csi_error: 0.3,
            csi_delay,
            ..ChannelParams::default()
        };
        let params = ChannelParams {
            rician_k: Some(k),
            leader_angle_deg: Some(20.0),
            follower_angle_deg: Some(-35.0),
            leader_correlation: rho_l,
            follower_correlation: rho_f,
            ..white_params
        };
        let csi = params.csi();
        let (mut white, mut composed) = (model(white_params), model(params));
        let (mut x, mut x_hat, mut h, mut h_hat) = (zero(), zero(), zero(), zero());
        for r in 0..20 {
            let s = streams(r);
            white.start(&s);
            composed.start(&s);
            for slot in [0, 9, 40] {
                white.draw(csi.true_slot(slot), &s, &mut x);
                csi.estimate(slot, &mut white, &s, &x, &mut x_hat);
                composed.draw(csi.true_slot(slot), &s, &mut h);
                csi.estimate(slot, &mut composed, &s, &h, &mut h_hat);
                for (got, white, what) in [(&h, &x, "H"), (&h_hat, &x_hat, "Ĥ")] {
                    let expected = compose(white);
                    for (a, (g, e)) in got.iter().zip(expected.iter()).enumerate() {
                        assert!(
                            (g - e).norm() < 1e-12,
                            "{what}, {time_correlation:?}, realization {r}, slot {slot}, \
                             entry {a}: {g} vs {e}"
                        );
                    }
                }
            }
        }
    }
}

/// Gilbert–Elliott: over 2·10⁵ slots the loss rate is the chain's stationary one and the
/// mean burst of consecutive losses (p_good = 0, p_bad = 1) is 1/b, within 5 standard errors
/// of a Markov chain's (batch means over 40 batches).
#[test]
fn gilbert_elliott_loss_rate_and_burst_length() {
    let chain = GilbertElliott {
        good_to_bad: 0.05,
        bad_to_good: 0.25,
        loss_good: 0.0,
        loss_bad: 1.0,
    };
    let slots = 200_000u64;
    let mut erasures = Erasures::gilbert_elliott(chain, slots);
    erasures.start();
    let s = streams(1);
    let lost: Vec<bool> = (0..slots).map(|k| erasures.lost(k, &s)).collect();
    let batch = (slots / 40) as usize;
    let rates: Vec<f64> = lost
        .chunks(batch)
        .map(|c| c.iter().filter(|&&l| l).count() as f64 / c.len() as f64)
        .collect();
    let mean = rates.iter().sum::<f64>() / rates.len() as f64;
    let sd =
        (rates.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (rates.len() - 1) as f64).sqrt();
    let se = sd / (rates.len() as f64).sqrt();
    assert!(
        (mean - chain.loss_rate()).abs() < 5.0 * se,
        "loss rate {mean} vs {} ± {se}",
        chain.loss_rate()
    );
    assert!((chain.loss_rate() - 1.0 / 6.0).abs() < 1e-15);
    // Bursts: runs of consecutive losses; geometric with mean 1/b = 4.
    let mut bursts = Vec::new();
    let mut run = 0u64;
    for &l in &lost {
        if l {
            run += 1;
        } else if run > 0 {
            bursts.push(run as f64);
            run = 0;
        }
    }
    let mean_burst = bursts.iter().sum::<f64>() / bursts.len() as f64;
    let var = bursts.iter().map(|b| (b - mean_burst).powi(2)).sum::<f64>() / bursts.len() as f64;
    let se_burst = (var / bursts.len() as f64).sqrt();
    assert!(
        (mean_burst - 4.0).abs() < 5.0 * se_burst,
        "burst {mean_burst} ± {se_burst}"
    );
    // Sampled only at every 7th slot (as transmissions would), the chain is the same chain.
    let mut sparse = Erasures::gilbert_elliott(chain, slots);
    sparse.start();
    for k in (0..slots).step_by(7).take(3000) {
        assert_eq!(sparse.lost(k, &s), lost[k as usize], "slot {k}");
    }
    // Bernoulli: the rate is p.
    let mut bernoulli = Erasures::Bernoulli(0.3);
    let count = (0..slots).filter(|&k| bernoulli.lost(k, &s)).count() as f64 / slots as f64;
    assert!((count - 0.3).abs() < 5.0 * (0.21 / slots as f64).sqrt());
}

/// Each model keeps to its own stream: a Rician channel is the same scattered draw as the
/// plain one, scaled, plus the line of sight; and the streams of other purposes at a slot are
/// untouched by any model.
#[test]
fn models_draw_from_their_own_streams() {
    let s = streams(5);
    let (mut plain, mut rician) = (zero(), zero());
    let mut m0 = model(ChannelParams::default());
    m0.start(&s);
    m0.draw(12, &s, &mut plain);
    let k = 4.0;
    let params = ChannelParams {
        rician_k: Some(k),
        leader_angle_deg: Some(10.0),
        follower_angle_deg: Some(50.0),
        ..ChannelParams::default()
    };
    let mut m1 = model(params);
    m1.start(&s);
    m1.draw(12, &s, &mut rician);
    for i in 0..8 {
        for j in 0..8 {
            let los = steering(50f64.to_radians(), i) * steering(10f64.to_radians(), j).conj();
            let expected = plain[(i, j)] * (1.0 / (k + 1.0)).sqrt() + los * (k / (k + 1.0)).sqrt();
            assert!((rician[(i, j)] - expected).norm() < 1e-15);
        }
    }
    // A purpose's numbers do not depend on what other purposes drew.
    use rand::RngExt;
    let before: u64 = s.at(Purpose::ReceiverNoise, 12).random();
    let mut m2 = model(ChannelParams {
        time_correlation: Some(0.5),
        leader_correlation: 0.3,
        ..ChannelParams::default()
    });
    m2.start(&s);
    m2.draw(12, &s, &mut rician);
    assert_eq!(s.at(Purpose::ReceiverNoise, 12).random::<u64>(), before);
}

/// Both schemes of a realization see one channel process under time correlation: wherever
/// both transmit, the channel is the same, although each asks for other slots in between.
#[test]
fn both_schemes_see_one_time_correlated_channel() {
    use eventmimo::simulation::PrecoderKind;
    use eventmimo::simulation::{SimConfig, simulate_with};
    use eventmimo::trigger::{DriftForm, EventTrigger, PeriodicSchedule};
    /// Records every channel the loop asks for.
    struct Recording<C> {
        inner: C,
        seen: Vec<(u64, Vec<C64>)>,
    }
    impl<C: ChannelModel<U8, U8>> ChannelModel<U8, U8> for Recording<C> {
        fn start(&mut self, s: &Streams) {
            self.inner.start(s);
        }
        fn draw(&mut self, slot: u64, s: &Streams, h: &mut ChannelMatrix<U8, U8>) {
            self.inner.draw(slot, s, h);
            self.seen.push((slot, h.as_slice().to_vec()));
        }
    }
    impl<C> ChannelModel<Dyn, Dyn> for Recording<C> {
        fn draw(&mut self, _: u64, _: &Streams, _: &mut ChannelMatrix<Dyn, Dyn>) {
            unreachable!("8×8 arrays")
        }
    }
    let params = ChannelParams {
        time_correlation: Some(0.95),
        ..ChannelParams::default()
    };
    let config = SimConfig::paper(5.0).with_channel(params).unwrap();
    let fading = || Recording {
        inner: params.fading(0.1, 500, U8, U8),
        seen: Vec::new(),
    };
    let (mut a, mut b) = (fading(), fading());
    let mut event = EventTrigger {
        l_max: 1.0,
        drift: DriftForm::Exact,
    };
    let mut periodic = PeriodicSchedule::new(3.0).unwrap();
    simulate_with(
        &config,
        &mut PrecoderKind::LyapunovDrift,
        &mut event,
        &mut a,
        8,
        false,
    )
    .unwrap();
    simulate_with(
        &config,
        &mut PrecoderKind::WaterFilling,
        &mut periodic,
        &mut b,
        8,
        false,
    )
    .unwrap();
    let mut common = 0;
    for (slot, h) in &a.seen {
        if let Some((_, other)) = b.seen.iter().find(|(s, _)| s == slot) {
            assert_eq!(h, other, "slot {slot}");
            common += 1;
        }
    }
    assert!(
        common > 10 && common < a.seen.len(),
        "{common} common slots of {}",
        a.seen.len()
    );
}
