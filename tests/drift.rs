//! Monte Carlo checks of the expected Lyapunov function and drift of SPEC 7: one slot of the
//! true closed loop, sampled over the follower's uncertainty about the leader and the model's
//! own noise, against the closed forms.

use eventmimo::control::formation_input;
use eventmimo::model::Model;
use eventmimo::plant::{INPUT_DIM, STATE_DIM, StateMatrix, StateVector};
use eventmimo::trigger::{expected_drift, expected_drift_paper, expected_lyapunov};
use nalgebra::SVector;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

fn gaussian<const N: usize>(rng: &mut ChaCha8Rng) -> SVector<f64, N> {
    SVector::from_fn(|_, _| StandardNormal.sample(rng))
}

struct Sample {
    mean_lyapunov: f64,
    mean_drift: f64,
    drift_se: f64,
    lyapunov_se: f64,
}

/// Samples `x_L ~ N(x̂, Σ)`, builds the follower so that its deviation estimate is `ê`,
/// applies `u_F = −Kê`, a leader input `u_L ~ N(0, Q_u)` and plant noise, and averages
/// `L(e_k)` and `L(e_{k+1}) − L(e_k)`.
fn monte_carlo(
    model: &Model,
    e_hat: &StateVector,
    x_hat: &StateVector,
    sigma: &StateMatrix,
    n: usize,
) -> Sample {
    let p = model.params();
    let (c, s_bar) = (&p.formation_selector, &p.formation_offset);
    // A root that also exists for Σ = 0 (no uncertainty about the leader).
    let sigma_root = {
        let eigen = sigma.symmetric_eigen();
        eigen.eigenvectors
            * StateMatrix::from_diagonal(&eigen.eigenvalues.map(|l| l.max(0.0).sqrt()))
    };
    let input_root = p.leader_input_covariance.cholesky().unwrap().l();
    let wl_root = p.leader_noise.cholesky().unwrap().l();
    let wf_root = p.follower_noise.cholesky().unwrap().l();
    let follower = e_hat + c * x_hat + s_bar;
    let u_f = formation_input(&model.gain, e_hat);
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let (mut sum_l, mut sum_l2, mut sum_d, mut sum_d2) = (0.0, 0.0, 0.0, 0.0);
    for _ in 0..n {
        let leader = x_hat + sigma_root * gaussian::<STATE_DIM>(&mut rng);
        let l_now = model.lyapunov(&model.deviation(&follower, &leader));
        let u_l = input_root * gaussian::<INPUT_DIM>(&mut rng);
        let leader_next =
            model.a * leader + model.b * u_l + wl_root * gaussian::<STATE_DIM>(&mut rng);
        let follower_next =
            model.a * follower + model.b * u_f + wf_root * gaussian::<STATE_DIM>(&mut rng);
        let drift = model.lyapunov(&model.deviation(&follower_next, &leader_next)) - l_now;
        sum_l += l_now;
        sum_l2 += l_now * l_now;
        sum_d += drift;
        sum_d2 += drift * drift;
    }
    let nf = n as f64;
    let se = |sum: f64, sum2: f64| ((sum2 / nf - (sum / nf).powi(2)) / nf).sqrt();
    Sample {
        mean_lyapunov: sum_l / nf,
        mean_drift: sum_d / nf,
        drift_se: se(sum_d, sum_d2),
        lyapunov_se: se(sum_l, sum_l2),
    }
}

/// `tr(P(W_L − CW_LCᵀ))`: where the paper's plant-noise term and the exact one differ.
fn noise_gap(model: &Model) -> f64 {
    let p = model.params();
    (p.lyapunov_weight
        * (p.leader_noise
            - p.formation_selector * p.leader_noise * p.formation_selector.transpose()))
    .trace()
}

/// A prior covariance the filter actually produces: 6 slots of prediction from 10⁻³·I.
fn typical_prior(model: &Model) -> StateMatrix {
    let mut sigma = StateMatrix::identity() * 1e-3;
    for _ in 0..6 {
        sigma = model.a * sigma * model.a.transpose() + model.filter_process_noise;
    }
    (sigma + sigma.transpose()) * 0.5
}

/// With a leader estimate whose tilt and lateral velocity are non-zero, the commutator
/// term `(AC − CA)x̂_L` matters: the exact form agrees with the Monte Carlo mean within 5
/// standard errors and the paper's eq. (drift) does not.
#[test]
fn exact_drift_matches_monte_carlo_and_the_papers_form_does_not() {
    let model = Model::paper();
    let x_hat = StateVector::from([0.3, -0.2, 0.05, 0.01, 0.4, 0.5, 0.02, -0.01]);
    let e_hat = StateVector::from([0.2, 0.1, -0.02, 0.0, -0.3, 0.05, 0.01, 0.0]);
    let sigma = typical_prior(&model);
    let mc = monte_carlo(&model, &e_hat, &x_hat, &sigma, 400_000);
    let exact = expected_drift(&model, &e_hat, &x_hat, &sigma);
    let paper = expected_drift_paper(&model, &e_hat, &sigma);
    assert!(
        (mc.mean_drift - exact).abs() < 5.0 * mc.drift_se,
        "exact {exact} vs Monte Carlo {} ± {}",
        mc.mean_drift,
        mc.drift_se
    );
    assert!(
        (mc.mean_drift - paper).abs() > 5.0 * mc.drift_se,
        "the paper's form {paper} should differ from Monte Carlo {} ± {}",
        mc.mean_drift,
        mc.drift_se
    );
    let lyapunov = expected_lyapunov(&model, &e_hat, &sigma);
    assert!((mc.mean_lyapunov - lyapunov).abs() < 5.0 * mc.lyapunov_se);
}

/// For the nominal motion (x̂_L = 0, where the commutator term vanishes) both forms agree
/// with each other up to the W_L-versus-CW_LCᵀ term — which is exactly zero for the paper's
/// P and C (P weighs only states C selects), so here the two forms coincide — and the exact
/// one agrees with Monte Carlo.
#[test]
fn drift_at_the_nominal_motion() {
    let model = Model::paper();
    let x_hat = StateVector::zeros();
    let e_hat = StateVector::from([0.5, -0.1, 0.0, 0.0, 0.2, 0.0, 0.0, 0.0]);
    let sigma = typical_prior(&model);
    let mc = monte_carlo(&model, &e_hat, &x_hat, &sigma, 400_000);
    let exact = expected_drift(&model, &e_hat, &x_hat, &sigma);
    assert!(
        (mc.mean_drift - exact).abs() < 5.0 * mc.drift_se,
        "exact {exact} vs {} ± {}",
        mc.mean_drift,
        mc.drift_se
    );
    let noise_gap = noise_gap(&model);
    let paper = expected_drift_paper(&model, &e_hat, &sigma);
    assert!((paper - exact - noise_gap).abs() < 1e-12);
}

/// Where the plant-noise term `tr(P(CBQ_uBᵀCᵀ + W_F + CW_LCᵀ))` is everything: ê = 0, x̂ = 0,
/// Σ = 0, so `a = (A − I)s̄ = 0` and the exact drift *is* the noise term (4·10⁻⁵). Each
/// sample is a quadratic form of the noise alone, so 4·10⁵ samples resolve it to a few
/// parts in 10³; a drift without the term (0), or with any one of its three parts dropped,
/// misses by hundreds of standard errors. (`W_L` in place of `CW_LCᵀ` gives the same value
/// for the paper's P and C, so no test on this model can tell those two apart.)
#[test]
fn drift_noise_term_where_it_dominates() {
    let model = Model::paper();
    let zero = StateVector::zeros();
    let sigma = StateMatrix::zeros();
    assert_eq!(model.offset_drift, zero);
    let mc = monte_carlo(&model, &zero, &zero, &sigma, 400_000);
    let exact = expected_drift(&model, &zero, &zero, &sigma);
    assert!(exact > 0.0 && exact == model.drift_noise_term);
    assert!(
        (mc.mean_drift - exact).abs() < 5.0 * mc.drift_se,
        "exact {exact} vs Monte Carlo {} ± {}",
        mc.mean_drift,
        mc.drift_se
    );
    // The Monte Carlo resolves the term itself, not just a sum it hides in.
    assert!(
        exact > 100.0 * mc.drift_se,
        "{exact} against SE {}",
        mc.drift_se
    );
    assert_eq!(mc.mean_lyapunov, 0.0);
}

/// A formation offset with a velocity part (the follower flies 0.3 m/s faster along x and
/// 0.2 along y, a formation that opens) makes `(A − I)s̄` non-zero, a term the paper's
/// static offset hides: the exact drift still agrees with Monte Carlo, and the paper's form
/// still differs from it by exactly the noise gap at the nominal motion.
#[test]
fn drift_with_an_opening_formation() {
    let mut params = Model::paper().params().clone();
    params.formation_offset = StateVector::from([0.0, 0.3, 0.0, 0.0, 2.5, 0.2, 0.0, 0.0]);
    let model = Model::new(params).unwrap();
    assert!(model.offset_drift.norm() > 1e-3, "{}", model.offset_drift);
    let sigma = typical_prior(&model);
    let e_hat = StateVector::from([0.2, 0.1, -0.02, 0.0, -0.3, 0.05, 0.01, 0.0]);
    let x_hat = StateVector::from([0.3, -0.2, 0.05, 0.01, 0.4, 0.5, 0.02, -0.01]);
    let mc = monte_carlo(&model, &e_hat, &x_hat, &sigma, 400_000);
    let exact = expected_drift(&model, &e_hat, &x_hat, &sigma);
    assert!(
        (mc.mean_drift - exact).abs() < 5.0 * mc.drift_se,
        "exact {exact} vs Monte Carlo {} ± {}",
        mc.mean_drift,
        mc.drift_se
    );
    let noise_gap = noise_gap(&model);
    let zero = StateVector::zeros();
    let at_nominal = expected_drift(&model, &e_hat, &zero, &sigma);
    let paper = expected_drift_paper(&model, &e_hat, &sigma);
    assert!((paper - at_nominal - noise_gap).abs() < 1e-12);
}
