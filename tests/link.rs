//! The link models of SPEC 10 against their closed forms, by Monte Carlo within stated
//! standard errors: Rician mean and power, Kronecker covariance, Gauss–Markov autocorrelation
//! and its exact d-slot step, Gilbert–Elliott loss rate and burst length (the leader's channel
//! estimate is in `tests/csi.rs`); and the
//! properties the simulation relies on: each model keeps to its own stream, both schemes of a
//! realization see one channel process, the paper's link keeps its bits.

use eventmimo::link::{
    C64, ChannelMatrix, ChannelModel, ChannelParams, Erasures, GaussMarkovLaw, GilbertElliott,
    bridge::MarkovLaw, doppler_correlation, exponential_correlation, steering,
};
use eventmimo::streams::{Purpose, Streams};
use nalgebra::{DMatrix, Dyn, U8};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

mod common;
use common::{model, streams, zero};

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
    let config = SimConfig::paper(5.0).with_channel(params.clone()).unwrap();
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
