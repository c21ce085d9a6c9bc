//! Stress: long gaps, degenerate arrays, extreme SNR and thresholds all finish with finite
//! metrics and symmetric positive semidefinite covariances.

use eventmimo::model::Model;
use eventmimo::plant::{STATE_DIM, StateMatrix};
use eventmimo::scenario::Scenario;
use eventmimo::simulation::{LinkParams, RunResult, Scheme, SimConfig, simulate};

fn config(
    snr_db: f64,
    leader_antennas: usize,
    follower_antennas: usize,
    horizon: f64,
) -> SimConfig {
    SimConfig::new(
        Model::paper(),
        LinkParams {
            snr_db,
            leader_antennas,
            follower_antennas,
            ..LinkParams::default()
        },
        Scenario {
            horizon,
            ..Scenario::default()
        },
    )
    .unwrap()
}

/// Finite metrics; Σ exactly symmetric with no eigenvalue below −n·ε·λ_max (the
/// eigensolver's own rounding).
fn assert_sound(what: &str, run: &RunResult) {
    let m = &run.metrics;
    assert!(
        m.mean_deviation.is_finite() && m.mean_input_power.is_finite() && m.energy.is_finite(),
        "{what}: {m:?}"
    );
    let sigma: &StateMatrix = &run.final_covariance;
    assert_eq!(*sigma, sigma.transpose(), "{what}: Σ not symmetric");
    let eig = sigma.symmetric_eigenvalues();
    assert!(eig.iter().all(|v| v.is_finite()), "{what}: {eig}");
    assert!(
        eig.min() >= -(STATE_DIM as f64) * f64::EPSILON * eig.max(),
        "{what}: Σ not PSD: {eig}"
    );
}

#[test]
fn a_hundred_thousand_slots_without_transmission() {
    let c = config(10.0, 8, 8, 10_000.0);
    // L_max = 10³⁰⁰: E[L] grows like k⁷ over a gap and passes any realistic threshold.
    for scheme in [Scheme::proposed(1e300), Scheme::baseline(f64::INFINITY)] {
        let run = simulate(&c, &scheme, 1).unwrap();
        assert_eq!((run.metrics.slots, run.metrics.transmissions), (100_000, 0));
        assert!(
            run.final_covariance.max() > 1e20,
            "the unobserved covariance grows like k⁷"
        );
        assert_sound("long gap", &run);
    }
}

#[test]
fn rank_one_and_non_square_channels() {
    for (nl, nf) in [(8, 1), (1, 8), (1, 1), (2, 5), (5, 2), (3, 8), (12, 4)] {
        let c = config(10.0, nl, nf, 50.0);
        for scheme in [Scheme::proposed(1.0), Scheme::baseline(4.0)] {
            let run = simulate(&c, &scheme, 2).unwrap();
            assert!(run.metrics.transmissions > 0);
            assert_sound(&format!("{nl}×{nf}"), &run);
        }
    }
}

#[test]
fn snr_from_minus_30_to_60_db() {
    for snr_db in [-30.0, -10.0, 0.0, 30.0, 45.0, 60.0] {
        let c = config(snr_db, 8, 8, 50.0);
        for scheme in [Scheme::proposed(1.0), Scheme::baseline(3.0)] {
            assert_sound(&format!("{snr_db} dB"), &simulate(&c, &scheme, 3).unwrap());
        }
    }
}

#[test]
fn thresholds_from_always_to_never_sending() {
    let c = config(10.0, 8, 8, 50.0);
    let always = simulate(&c, &Scheme::proposed(1e-6), 4).unwrap();
    // Sends whenever the drift is not negative: most slots.
    assert!(
        always.metrics.transmissions * 2 > always.metrics.slots,
        "{:?}",
        always.metrics
    );
    assert_sound("L_max 1e-6", &always);
    // The unobserved position variance grows like k⁷, so even 10⁶ is reached: rarely.
    let rarely = simulate(&c, &Scheme::proposed(1e6), 4).unwrap();
    assert!(
        rarely.metrics.transmissions * 50 < rarely.metrics.slots,
        "{:?}",
        rarely.metrics
    );
    assert_sound("L_max 1e6", &rarely);
    let never = simulate(&c, &Scheme::proposed(1e300), 4).unwrap();
    assert_eq!(never.metrics.transmissions, 0);
    assert_sound("L_max 1e300", &never);
    let every_slot = simulate(&c, &Scheme::baseline(1.0), 4).unwrap();
    assert_eq!(every_slot.metrics.transmissions, every_slot.metrics.slots);
    assert_sound("every slot", &every_slot);
}
