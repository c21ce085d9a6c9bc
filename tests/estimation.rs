//! Consistency of the Kalman filter with intermittent observations (SPEC 5) by the standard
//! tests of Bar-Shalom, Li & Kirubarajan (2001, Sec. 5.4): the average normalised
//! estimation error squared (NEES) and normalised innovation squared (NIS) over Monte Carlo
//! runs against χ² bounds, in the setting where the filter's model is true — the leader's
//! input is white with covariance `Q_u`, observations arrive through the MIMO link with the
//! proposed precoder, noise `σ_z²/2` per real dimension.
//!
//! ```text
//! NEES_k = (x_k − x̂_k)ᵀ Σ_k⁻¹ (x_k − x̂_k),   Σ over N runs ~ χ²(N·n)
//! NIS_k  = ν_kᵀ S_k⁻¹ ν_k,  ν = z − H̃x̂⁻,  S = H̃Σ⁻H̃ᵀ + σ_z²/2·I,   Σ over runs and updates ~ χ²(N·K·2N_F)
//! ```
//!
//! Innovations of a consistent filter are white, so NIS sums over updates too; errors are
//! correlated in time, so NEES is tested at two single times: right after the last update
//! and at the end of a 11-slot gap. Each test is two-sided at level α = 10⁻³ (three tests:
//! family-wise level below 3·10⁻³). The power is computed, not hoped for: the same system
//! with a filter that omits the leader's plant noise `W_L` (a plausible bug) has an exactly
//! computable error covariance, and the test asserts that its expected NEES lies so far
//! outside the bounds that it is rejected with probability above 1 − 10⁻⁶ (it computes
//! 1 − 10⁻⁹ and better) — and that it is rejected in this run.
//!
//! A second test runs the same NEES test through the simulation's own slot loop
//! ([`eventmimo::simulation::simulate`] with the model-matched leader), so that the wiring
//! from the link to the filter — the noise `σ_z²/2` handed to the precoders, the scale of
//! the information vector, the information of a reception through an imperfectly known
//! channel, a lost packet's skipped update — is covered for both precoders and both
//! triggers, on the paper's link and on SPEC 10's models.

use eventmimo::estimation::{Information, KalmanFilter};
use eventmimo::link::{self, C64, ChannelMatrix, PrecoderMatrix, Received};
use eventmimo::model::Model;
use eventmimo::plant::{STATE_DIM, StateMatrix, StateVector};
use eventmimo::precoding::{LyapunovDrift, Precoder};
use nalgebra::{SMatrix, SVector, U8};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use statrs::distribution::{ChiSquared, ContinuousCDF, Normal};

fn gaussian<const N: usize>(rng: &mut ChaCha8Rng) -> SVector<f64, N> {
    SVector::from_fn(|_, _| StandardNormal.sample(rng))
}

/// The stacked real observation matrix `H̃ = [Re G; Im G]` of `G = HF` (SPEC 4).
type Stacked = SMatrix<f64, 16, STATE_DIM>;

/// 20 dB (the paper's sweep has 18.2 and 22.2 dB): the posterior is tight enough that one
/// slot of `W_L` is a visible part of the error, so the test has power against its omission
/// (at 10 dB the same test has power 0.82 after the gap, at 20 dB 1 − 10⁻¹⁰).
const SNR_DB: f64 = 20.0;
const SLOTS: usize = 60;
const REALIZATIONS: usize = 10_000;
/// Transmissions every 4 slots up to slot 48, then a gap of 11 slots without one.
fn sent(k: usize) -> bool {
    k.is_multiple_of(4) && k < 50
}
const LAST_UPDATE: usize = 48;

/// The Monte Carlo sums of one filter, and what it did at each update (the same in every
/// run: Σ and the precoders depend on the channels only).
struct Run {
    nees_after_update: f64,
    nees_after_gap: f64,
    nis: f64,
    updates: usize,
    /// Per update: the information `J = H̃ᵀR⁻¹H̃` and `H̃`.
    observations: Vec<(StateMatrix, Stacked)>,
}

/// Runs `REALIZATIONS` of the model-matched leader observed by a filter with process noise
/// `filter_noise` (the right one: `W_L + BQ_uBᵀ`), all over the same channels.
fn monte_carlo(
    model: &Model,
    channels: &[ChannelMatrix<U8, U8>],
    filter_noise: StateMatrix,
) -> Run {
    let params = model.params();
    let complex_noise = link::noise_variance(SNR_DB, 1.0);
    let real_noise = complex_noise / 2.0;
    let budget = 1.0 / 3.0;
    let sigma0 = StateMatrix::identity() * 1e-3;
    let input_root = params.leader_input_covariance.cholesky().unwrap().l();
    let noise_root = params.leader_noise.cholesky().unwrap().l();
    let mut run = Run {
        nees_after_update: 0.0,
        nees_after_gap: 0.0,
        nis: 0.0,
        updates: 0,
        observations: Vec::new(),
    };
    let nees =
        |e: StateVector, sigma: &StateMatrix| (e.transpose() * sigma.try_inverse().unwrap() * e)[0];
    for r in 0..REALIZATIONS {
        let mut rng = ChaCha8Rng::seed_from_u64(1_000_000 + r as u64);
        let mut x: StateVector = sigma0.cholesky().unwrap().l() * gaussian::<STATE_DIM>(&mut rng);
        let mut filter = KalmanFilter::new(model.a, filter_noise, StateVector::zeros(), sigma0);
        let mut f = PrecoderMatrix::<U8>::zeros();
        let mut precoded = SVector::<C64, 8>::zeros();
        let mut back = SVector::<C64, 8>::zeros();
        let mut y = Received::<U8>::zeros();
        for (k, h) in channels.iter().enumerate() {
            if sent(k) {
                let prior = filter.prior();
                let alloc = LyapunovDrift
                    .precode(h, &prior, real_noise, budget, &mut f)
                    .unwrap();
                link::transmit(h, &f, &x, complex_noise, &mut rng, &mut precoded, &mut y);
                // The innovation of the stacked real model, from the filter's prior.
                let g = h * f;
                let stacked = Stacked::from_fn(|i, j| {
                    if i < 8 {
                        g[(i, j)].re
                    } else {
                        g[(i - 8, j)].im
                    }
                });
                let z =
                    SVector::<f64, 16>::from_fn(|i, _| if i < 8 { y[i].re } else { y[i - 8].im });
                let innovation = z - stacked * filter.estimate();
                let s = stacked * filter.covariance() * stacked.transpose()
                    + SMatrix::<f64, 16, 16>::identity() * real_noise;
                run.nis += (innovation.transpose() * s.try_inverse().unwrap() * innovation)[0];
                run.updates += 1;
                if r == 0 {
                    run.observations
                        .push((stacked.transpose() * stacked / real_noise, stacked));
                }
                let vector = link::information_vector(h, &f, &y, complex_noise, &mut back);
                filter
                    .update(
                        &Information {
                            matrix: alloc.information,
                            vector,
                        },
                        &prior,
                    )
                    .unwrap();
                if k == LAST_UPDATE {
                    run.nees_after_update += nees(x - filter.estimate(), filter.covariance());
                }
            }
            if k + 1 < SLOTS {
                x = model.a * x
                    + model.b * (input_root * gaussian::<2>(&mut rng))
                    + noise_root * gaussian::<STATE_DIM>(&mut rng);
                filter.predict();
            }
        }
        run.nees_after_gap += nees(x - filter.estimate(), filter.covariance());
    }
    run
}

/// The two-sided level-α acceptance region of a χ²(dof) sum.
fn bounds(dof: f64, alpha: f64) -> (f64, f64) {
    let chi2 = ChiSquared::new(dof).unwrap();
    (
        chi2.inverse_cdf(alpha / 2.0),
        chi2.inverse_cdf(1.0 - alpha / 2.0),
    )
}

/// The exact error covariance of a filter that assumes process noise `assumed` (with its
/// own covariances `Σ` and updates) while the truth has `truth`, at the two NEES times:
/// `P⁺ = (I − Σ⁺J)P⁻(I − Σ⁺J)ᵀ + Σ⁺JΣ⁺`, `P⁻ = APAᵀ + W`. Returns `(Σ, P)` at each time.
fn mismatched_covariances(
    model: &Model,
    assumed: &StateMatrix,
    truth: &StateMatrix,
    observations: &[(StateMatrix, Stacked)],
) -> [(StateMatrix, StateMatrix); 2] {
    let mut sigma = StateMatrix::identity() * 1e-3;
    let mut p = sigma;
    let mut updates = observations.iter();
    let mut after_update = (sigma, p);
    for k in 0..SLOTS {
        if sent(k) {
            let (j, _) = updates.next().unwrap();
            let posterior = (sigma.try_inverse().unwrap() + j).try_inverse().unwrap();
            let l = StateMatrix::identity() - posterior * j;
            p = l * p * l.transpose() + posterior * j * posterior;
            sigma = posterior;
            if k == LAST_UPDATE {
                after_update = (sigma, p);
            }
        }
        if k + 1 < SLOTS {
            sigma = model.a * sigma * model.a.transpose() + assumed;
            p = model.a * p * model.a.transpose() + truth;
        }
    }
    [after_update, (sigma, p)]
}

#[test]
fn nees_and_nis_are_chi_squared_and_reject_a_filter_without_leader_noise() {
    let model = Model::paper();
    let params = model.params();
    let mut channel_rng = ChaCha8Rng::seed_from_u64(99);
    let channels: Vec<ChannelMatrix<U8, U8>> = (0..SLOTS)
        .map(|_| {
            let mut h = ChannelMatrix::<U8, U8>::zeros();
            link::fill_rayleigh(&mut channel_rng, &mut h);
            h
        })
        .collect();
    let alpha = 1e-3;
    let n = REALIZATIONS as f64;
    let nees_dof = n * STATE_DIM as f64;
    let (nees_lo, nees_hi) = bounds(nees_dof, alpha);

    let right = monte_carlo(&model, &channels, model.filter_process_noise);
    let nis_dof = right.updates as f64 * 16.0;
    let (nis_lo, nis_hi) = bounds(nis_dof, alpha);
    for (what, value, lo, hi) in [
        (
            "NEES after the last update",
            right.nees_after_update,
            nees_lo,
            nees_hi,
        ),
        ("NEES after the gap", right.nees_after_gap, nees_lo, nees_hi),
        ("NIS over all updates", right.nis, nis_lo, nis_hi),
    ] {
        assert!(
            (lo..=hi).contains(&value),
            "{what}: {value:.1} outside the χ² region [{lo:.1}, {hi:.1}]"
        );
    }

    // The power against the filter that forgets W_L: its NEES has mean N·tr(Σ⁻¹P) and
    // variance N·2tr((Σ⁻¹P)²) with P its true error covariance (a Gaussian quadratic form).
    let without_leader_noise = model.b * params.leader_input_covariance * model.b.transpose();
    let wrong = monte_carlo(&model, &channels, without_leader_noise);
    let exact = mismatched_covariances(
        &model,
        &without_leader_noise,
        &model.filter_process_noise,
        &wrong.observations,
    );
    let normal = Normal::new(0.0, 1.0).unwrap();
    for ((what, observed), (sigma, p)) in [
        ("after the last update", wrong.nees_after_update),
        ("after the gap", wrong.nees_after_gap),
    ]
    .into_iter()
    .zip(exact)
    {
        let m = sigma.try_inverse().unwrap() * p;
        let (mean, sd) = (n * m.trace(), (n * 2.0 * (m * m).trace()).sqrt());
        let power = normal.cdf((mean - nees_hi) / sd) + normal.cdf((nees_lo - mean) / sd);
        eprintln!(
            "NEES {what}, without W_L: expected {mean:.0} ± {sd:.0}, observed {observed:.0}; \
             region [{nees_lo:.0}, {nees_hi:.0}], power {power:.12}"
        );
        assert!(power > 1.0 - 1e-6, "NEES {what}: power {power}");
        assert!(
            !(nees_lo..=nees_hi).contains(&observed),
            "the filter without W_L passed the NEES test {what}: {observed}"
        );
        // The computed mean is the truth of the mismatched filter: its Monte Carlo agrees.
        assert!(
            (observed - mean).abs() < 5.0 * sd,
            "{observed} vs {mean} ± {sd}"
        );
    }
    eprintln!(
        "consistent filter: NEES {:.0} and {:.0} in [{nees_lo:.0}, {nees_hi:.0}] (dof {nees_dof}); \
         NIS {:.0} in [{nis_lo:.0}, {nis_hi:.0}] (dof {nis_dof}); without W_L NIS {:.0} (the \
         receiver noise dominates the innovations, so NIS barely sees W_L)",
        right.nees_after_update, right.nees_after_gap, right.nis, wrong.nis
    );
}

/// NEES through [`simulate`]: the filter's final `Σ` against the final error `x_L − x̂` of
/// independent realizations of the model-matched setting (white leader input, initial state
/// drawn from the prior), for the proposed scheme and the periodic baseline, on the paper's
/// link and on the link models of SPEC 10 that touch what the follower receives: imperfect and
/// outdated CSI (the follower still knows G = HF), Bernoulli and bursty losses (it skips the
/// update), line of sight and correlation. An event trigger decides from what the follower
/// knows, so the error stays `N(0, Σ)` given its decisions, and `Σ NEES ~ χ²(N·n)`.
#[test]
fn nees_through_the_simulations_slot_loop() {
    use eventmimo::link::{ChannelParams, GilbertElliott};
    use eventmimo::scenario::{LeaderInput, Scenario};
    use eventmimo::simulation::{LinkParams, RealizationSeed, Scheme, SimConfig, simulate};
    use rayon::prelude::*;
    let scenario = Scenario {
        leader_input: LeaderInput::WhiteNoise,
        horizon: 6.0,
        ..Scenario::default()
    };
    let link = LinkParams {
        snr_db: SNR_DB,
        ..LinkParams::default()
    };
    let links = [
        ("the paper's link", ChannelParams::default()),
        (
            "CSI error 0.3",
            ChannelParams {
                csi_error: 0.3,
                ..ChannelParams::default()
            },
        ),
        (
            "CSI 2 slots old, ρ = 0.9",
            ChannelParams {
                time_correlation: Some(0.9),
                csi_delay: 2,
                ..ChannelParams::default()
            },
        ),
        (
            "erasures p = 0.3",
            ChannelParams {
                erasure_probability: 0.3,
                ..ChannelParams::default()
            },
        ),
        (
            "Gilbert–Elliott losses",
            ChannelParams {
                gilbert_elliott: Some(GilbertElliott {
                    good_to_bad: 0.1,
                    bad_to_good: 0.3,
                    loss_good: 0.05,
                    loss_bad: 0.9,
                }),
                ..ChannelParams::default()
            },
        ),
        (
            "Rician K = 5, correlated arrays",
            ChannelParams {
                rician_k: Some(5.0),
                leader_correlation: 0.6,
                follower_correlation: 0.6,
                ..ChannelParams::default()
            },
        ),
    ];
    let realizations = 2000u64;
    let (lo, hi) = bounds(realizations as f64 * STATE_DIM as f64, 1e-3);
    for (what, channel) in links {
        let config = SimConfig::new(Model::paper(), link, scenario)
            .unwrap()
            .with_channel(channel)
            .unwrap();
        for scheme in [Scheme::proposed(0.05), Scheme::baseline(3.5)] {
            let samples: Vec<(f64, u64)> = (0..realizations)
                .into_par_iter()
                .map(|realization| {
                    let seed = RealizationSeed {
                        seed: 5,
                        point: 0,
                        realization,
                    };
                    let run = simulate(&config, &scheme, seed).unwrap();
                    let e = run.final_leader - run.final_estimate;
                    let nees = (e.transpose() * run.final_covariance.try_inverse().unwrap() * e)[0];
                    (nees, run.metrics.transmissions - run.metrics.lost)
                })
                .collect();
            let nees: f64 = samples.iter().map(|s| s.0).sum();
            let received: u64 = samples.iter().map(|s| s.1).sum();
            assert!(
                (lo..=hi).contains(&nees),
                "{what}, {scheme:?}: NEES {nees:.0} outside [{lo:.0}, {hi:.0}]"
            );
            // Observations happened: the test is about updates, not only predictions.
            assert!(received > 5 * realizations, "{what}: {received}");
        }
    }
}
