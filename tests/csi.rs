//! The leader's knowledge of the channel (SPEC 10) against the MMSE law, by Monte Carlo
//! within stated standard errors: the estimate of the white scattered process composed with
//! the line of sight and the correlations it knows long-term, on Rician (fixed and random
//! angles), correlated and time-correlated links, fresh and outdated; the paper's link keeps
//! its bits; and the layers compose the white draw and the white estimate entry by entry.

use eventmimo::link::{
    C64, ChannelMatrix, ChannelModel, ChannelParams, Csi, RayleighFading, Rician,
    exponential_correlation, steering,
};
use eventmimo::streams::Purpose;
use nalgebra::{DMatrix, U8};

mod common;
use common::{model, streams, zero};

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
    let mut m = model(params.clone());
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
    let moments = estimate_moments(params.clone(), Truth::Sent, 20_000);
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
    let moments = estimate_moments(params.clone(), Truth::Sent, 20_000);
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
    let moments = estimate_moments(params.clone(), Truth::Sent, 20_000);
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
    let moments = estimate_moments(params.clone(), Truth::Sent, 20_000);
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
    let estimated = estimate_moments(params.clone(), Truth::Estimated, 20_000);
    assert_mmse_law(
        &estimated,
        k,
        sigma_e2 / (k + 1.0),
        &kronecker_correlation(0.0, 0.0),
    );
    let sent = estimate_moments(params.clone(), Truth::Sent, 20_000);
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
        let mut m = model(params.clone());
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
            ..white_params.clone()
        };
        let csi = params.csi();
        let (mut white, mut composed) = (model(white_params), model(params.clone()));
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
