//! Spectral sampling is equal in law to the dense channel, tested rather than
//! assumed: the squared singular values have the known moments of a complex Wishart matrix
//! and the dense path's law (two-sample Kolmogorov–Smirnov on the extremes); the precoders on
//! `diag(Π)` deliver what they deliver on any `UΠVᴴ`; the closed loop agrees with the dense
//! one (a slow test, `--ignored`); and spectral sampling is refused where its argument fails.

use eventmimo::estimation::{KalmanFilter, Prior};
use eventmimo::link::{
    C64, ChannelMatrix, ChannelParams, PrecoderMatrix, RayleighFading, Sampling, fill_rayleigh,
    squared_singular_values,
};
use eventmimo::model::Model;
use eventmimo::plant::{STATE_DIM, StateMatrix, StateVector};
use eventmimo::precoding::{Precoder, channel_modes, information_of};
use eventmimo::simulation::{
    ConfigError, LinkParams, PrecoderKind, RealizationSeed, Scheme, SimConfig, SimError, simulate,
    simulate_custom, simulate_with,
};
use nalgebra::{DMatrix, Dyn};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// Draws per shape for the law tests.
const DRAWS: usize = 100_000;

/// The two-sample Kolmogorov–Smirnov statistic `sup |F₁ − F₂|`.
fn ks_distance(a: &mut [f64], b: &mut [f64]) -> f64 {
    a.sort_by(f64::total_cmp);
    b.sort_by(f64::total_cmp);
    let (mut i, mut j, mut worst) = (0, 0, 0.0f64);
    while i < a.len() && j < b.len() {
        let x = a[i].min(b[j]);
        while i < a.len() && a[i] <= x {
            i += 1;
        }
        while j < b.len() && b[j] <= x {
            j += 1;
        }
        worst = worst.max((i as f64 / a.len() as f64 - j as f64 / b.len() as f64).abs());
    }
    worst
}

/// The KS critical distance at level α for samples of sizes n and m (the asymptotic
/// Kolmogorov law): `√(−ln(α/2)/2) · √((n + m)/(nm))`.
fn ks_critical(alpha: f64, n: usize, m: usize) -> f64 {
    (-(alpha / 2.0).ln() / 2.0).sqrt() * ((n + m) as f64 / (n * m) as f64).sqrt()
}

/// The z-score of a sample mean against its expectation, with the sample's standard error.
fn z_score(sample: &[f64], expected: f64) -> f64 {
    let n = sample.len() as f64;
    let mean = sample.iter().sum::<f64>() / n;
    let var = sample.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean - expected) / (var / n).sqrt()
}

/// `DRAWS` spectra of an `nf × nl` channel: the spectral draws, or the dense path's (i.i.d.
/// `CN(0, 1)` entries through the simulator's eigenmodes), each as its `min(nf, nl)` squared
/// singular values, descending.
fn spectra(nf: usize, nl: usize, spectral: bool, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let n = nf.min(nl);
    let mut h = ChannelMatrix::<Dyn, Dyn>::zeros(nf, nl);
    let (mut values, mut scratch) = (vec![0.0; n], vec![0.0; n]);
    (0..DRAWS)
        .map(|_| {
            if spectral {
                squared_singular_values(&mut rng, nf, nl, &mut values, &mut scratch).unwrap();
                values.clone()
            } else {
                fill_rayleigh(&mut rng, &mut h);
                channel_modes(&h).unwrap().squared_gains[..n].to_vec()
            }
        })
        .collect()
}

/// The law of the spectral draws: for 8×8, 4×8 and 8×3, over 10⁵ draws each,
/// `E Σπᵢ² = N_F N_L` and `E Σπᵢ⁴ = N_F N_L (N_F + N_L)` (the first two moments of a complex
/// Wishart matrix, `E tr W` and `E tr W²`) hold within 4 standard errors for both paths, and
/// the largest and smallest singular values pass a two-sample KS test against the dense
/// path's at level α = 10⁻³. The test has power: a spectral draw for one antenna fewer
/// (8×7 against 8×8) is rejected.
#[test]
fn spectral_singular_values_have_the_dense_law() {
    let alpha = 1e-3;
    let critical = ks_critical(alpha, DRAWS, DRAWS);
    for (nf, nl) in [(8, 8), (4, 8), (8, 3)] {
        let (m1, m2) = ((nf * nl) as f64, (nf * nl * (nf + nl)) as f64);
        let spectral = spectra(nf, nl, true, 1);
        let dense = spectra(nf, nl, false, 2);
        for (name, sample) in [("spectral", &spectral), ("dense", &dense)] {
            let first: Vec<f64> = sample.iter().map(|s| s.iter().sum()).collect();
            let second: Vec<f64> = sample
                .iter()
                .map(|s| s.iter().map(|x| x * x).sum())
                .collect();
            let (z1, z2) = (z_score(&first, m1), z_score(&second, m2));
            println!("{nf}×{nl} {name}: z(Σπ²) = {z1:.2}, z(Σπ⁴) = {z2:.2}");
            assert!(
                z1.abs() < 4.0 && z2.abs() < 4.0,
                "{nf}×{nl} {name}: {z1}, {z2}"
            );
        }
        let n = nf.min(nl);
        for (which, index) in [("largest", 0), ("smallest", n - 1)] {
            let mut a: Vec<f64> = spectral.iter().map(|s| s[index].sqrt()).collect();
            let mut b: Vec<f64> = dense.iter().map(|s| s[index].sqrt()).collect();
            let d = ks_distance(&mut a, &mut b);
            println!("{nf}×{nl} {which}: KS D = {d:.5} (critical {critical:.5})");
            assert!(d < critical, "{nf}×{nl} {which}: D = {d}");
        }
    }
    // Power: one antenna fewer is a different law, and the test sees it.
    let mut fewer: Vec<f64> = spectra(8, 7, true, 3).iter().map(|s| s[0]).collect();
    let mut dense: Vec<f64> = spectra(8, 8, false, 4).iter().map(|s| s[0]).collect();
    let d = ks_distance(&mut fewer, &mut dense);
    assert!(d > 10.0 * critical, "8×7 against 8×8: D = {d}");
}

/// A random unitary `n × n` matrix (the Q of a complex Gaussian matrix).
fn unitary(n: usize, rng: &mut Xoshiro256PlusPlus) -> DMatrix<C64> {
    let mut g = ChannelMatrix::<Dyn, Dyn>::zeros(n, n);
    fill_rayleigh(rng, &mut g);
    g.qr().q()
}

/// On a diagonal channel `diag(Π)` — the form spectral sampling writes, which the precoders
/// handle without an eigenproblem — every built-in precoder spends the same powers and
/// delivers the same information `Re(GᴴG)/σ²` as on `UΠVᴴ` for random unitary U and V (the
/// law argument, per transmission), and its declared information is the delivered one.
#[test]
fn precoders_on_the_diagonal_channel_match_any_rotation_of_it() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
    let model = Model::paper();
    let mut filter = KalmanFilter::new(
        model.a,
        model.filter_process_noise,
        StateVector::zeros(),
        StateMatrix::identity() * 1e-3,
    );
    for _ in 0..6 {
        filter.predict();
    }
    let kinds = [
        PrecoderKind::LyapunovDrift,
        PrecoderKind::WaterFilling,
        PrecoderKind::WidelyLinear,
        PrecoderKind::EqualPower,
        PrecoderKind::WaterFillingAligned,
    ];
    for case in 0..40 {
        let (nf, nl) = [(8, 8), (4, 8), (8, 3), (2, 2)][case % 4];
        let n = nf.min(nl);
        let mut values = vec![0.0; n];
        let mut scratch = vec![0.0; n];
        squared_singular_values(&mut rng, nf, nl, &mut values, &mut scratch).unwrap();
        let diagonal = ChannelMatrix::<Dyn, Dyn>::from_fn(nf, nl, |i, j| {
            C64::new(if i == j { values[i].sqrt() } else { 0.0 }, 0.0)
        });
        let rotated = unitary(nf, &mut rng) * &diagonal * unitary(nl, &mut rng).adjoint();
        let prior = Prior::new(*filter.covariance());
        let (sigma2, budget) = (0.05, 1.0 / 3.0);
        for kind in kinds {
            let mut precoder = kind;
            let mut f = PrecoderMatrix::<Dyn>::zeros(nl);
            let mut g = PrecoderMatrix::<Dyn>::zeros(nl);
            let a = precoder
                .precode(&diagonal, &prior, sigma2, budget, &mut f)
                .unwrap();
            let b = precoder
                .precode(&rotated, &prior, sigma2, budget, &mut g)
                .unwrap();
            let power = |f: &PrecoderMatrix<Dyn>| f.iter().map(|z| z.norm_sqr()).sum::<f64>();
            assert!((power(&f) - budget).abs() < 1e-12, "{kind:?} case {case}");
            assert!((power(&g) - budget).abs() < 1e-12, "{kind:?} case {case}");
            for i in 0..STATE_DIM {
                assert!(
                    (a.powers[i] - b.powers[i]).abs() < 1e-9 * budget,
                    "{kind:?} {case}"
                );
            }
            let delivered = information_of(&diagonal, &f, sigma2);
            let reference = information_of(&rotated, &g, sigma2);
            let scale = reference.norm();
            assert!(
                (delivered - reference).norm() < 1e-9 * scale,
                "{kind:?} case {case}: {}",
                (delivered - reference).norm() / scale
            );
            let declared = a.information.dense(&prior).unwrap();
            assert!(
                (declared - delivered).norm() < 1e-9 * scale,
                "{kind:?} {case}"
            );
        }
    }
}

fn spectral_config(snr_db: f64) -> SimConfig {
    let mut config = SimConfig::paper(snr_db);
    config.link.sampling = Sampling::Spectral;
    config.validate().unwrap();
    config
}

/// Spectral sampling is refused, naming `link.sampling` and the reason, for every link model
/// whose law is not i.i.d. Rayleigh with perfect CSI; erasures are compatible.
#[test]
fn spectral_sampling_is_refused_where_the_law_argument_fails() {
    let models = [
        (
            "rician_k",
            ChannelParams {
                rician_k: Some(2.0),
                ..ChannelParams::default()
            },
        ),
        (
            "rician_k",
            ChannelParams {
                rician_k_db: Some(3.0),
                ..ChannelParams::default()
            },
        ),
        (
            "leader_correlation",
            ChannelParams {
                leader_correlation: 0.3,
                ..ChannelParams::default()
            },
        ),
        (
            "follower_correlation",
            ChannelParams {
                follower_correlation: 0.3,
                ..ChannelParams::default()
            },
        ),
        (
            "time_correlation",
            ChannelParams {
                time_correlation: Some(0.9),
                ..ChannelParams::default()
            },
        ),
        (
            "time_correlation",
            ChannelParams {
                doppler_hz: Some(1.0),
                ..ChannelParams::default()
            },
        ),
        (
            "csi_error",
            ChannelParams {
                csi_error: 0.1,
                ..ChannelParams::default()
            },
        ),
    ];
    for (field, channel) in models {
        let error = spectral_config(10.0)
            .with_channel(channel.clone())
            .unwrap_err();
        let ConfigError::Link { field: named, .. } = &error else {
            panic!("{field}: {error}")
        };
        assert_eq!(*named, "sampling");
        assert!(error.to_string().contains(field), "{field}: {error}");
        assert!(error.to_string().starts_with("link.sampling:"), "{error}");
        // The same models with dense sampling are fine.
        assert!(SimConfig::paper(10.0).with_channel(channel).is_ok());
    }
    let lossy = ChannelParams {
        erasure_probability: 0.3,
        ..ChannelParams::default()
    };
    let config = spectral_config(10.0).with_channel(lossy).unwrap();
    let run = simulate(&config, &Scheme::proposed(1.0), 3).unwrap();
    assert!(run.metrics.lost > 0 && run.metrics.lost < run.metrics.transmissions);
}

/// A precoder or channel model of one's own may use `H` in any way: spectral sampling is
/// refused for it with the field named, not silently applied.
#[test]
fn spectral_sampling_is_refused_for_parts_of_ones_own() {
    use eventmimo::estimation::InformationMatrix;
    use eventmimo::link::LinkAllocator;
    use eventmimo::precoding::{Allocation, PrecodingError};
    use eventmimo::trigger::{DriftForm, EventTrigger};
    use nalgebra::{DefaultAllocator, Dim, DimSub, U1};

    /// The built-in F*, wrapped: the same F, but not declared of the form V·M.
    struct Wrapped;
    impl<NF: Dim, NL: DimSub<U1>> Precoder<NF, NL> for Wrapped
    where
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
            let mut a = PrecoderKind::LyapunovDrift.precode(h, prior, noise_variance, power, f)?;
            a.information = InformationMatrix::Full(information_of(h, f, noise_variance));
            Ok(a)
        }
    }
    let config = spectral_config(10.0);
    let trigger = || EventTrigger {
        l_max: 1.0,
        drift: DriftForm::Exact,
    };
    let refused = |result: Result<_, SimError>| match result {
        Err(SimError::Config(ConfigError::Link { field, message })) => {
            assert_eq!(field, "sampling");
            assert!(message.contains("dense"), "{message}");
        }
        other => panic!("{other:?}"),
    };
    refused(simulate_custom(
        &config,
        &mut Wrapped,
        &mut trigger(),
        1,
        false,
    ));
    let mut builtin = PrecoderKind::LyapunovDrift;
    refused(simulate_with(
        &config,
        &mut builtin,
        &mut trigger(),
        &mut RayleighFading,
        1,
        false,
    ));
    // The wrapped precoder is F* itself: on dense sampling it gives the built-in numbers.
    let dense = SimConfig::paper(10.0);
    let own = simulate_custom(&dense, &mut Wrapped, &mut trigger(), 1, false).unwrap();
    let builtin = simulate(&dense, &Scheme::proposed(1.0), 1).unwrap();
    assert_eq!(own.metrics.transmissions, builtin.metrics.transmissions);
    // And the built-in parts run on spectral sampling.
    assert!(
        simulate_custom(
            &config,
            &mut PrecoderKind::LyapunovDrift,
            &mut trigger(),
            1,
            false
        )
        .is_ok(),
        "a built-in precoder through simulate_custom"
    );
}

/// Spectral sampling changes no other draw: a scheme that never transmits gives the same
/// realization bit for bit, and a dense file that names `sampling = "dense"` is the default.
#[test]
fn spectral_sampling_draws_from_a_stream_of_its_own() {
    let never = Scheme {
        trigger: eventmimo::simulation::TriggerPolicy::Periodic {
            interval: f64::INFINITY,
        },
        precoder: PrecoderKind::WaterFilling,
        plant: eventmimo::airframe::PlantKind::Linear,
    };
    let seed = RealizationSeed {
        seed: 5,
        point: 1,
        realization: 2,
    };
    let dense = simulate(&SimConfig::paper(10.0), &never, seed).unwrap();
    let spectral = simulate(&spectral_config(10.0), &never, seed).unwrap();
    assert_eq!(dense, spectral);
    let link: LinkParams = toml::from_str("sampling = \"dense\"").unwrap();
    assert_eq!(link, LinkParams::default());
    let link: LinkParams = toml::from_str("sampling = \"spectral\"").unwrap();
    assert_eq!(link.sampling, Sampling::Spectral);
    assert!(toml::from_str::<LinkParams>("sampling = \"fast\"").is_err());
}

/// The paired closed-loop comparison of the slow test: the mean over realizations of
/// `metric(dense) − metric(spectral)` in units of its standard error.
fn paired_z(pairs: &[(f64, f64)]) -> f64 {
    let d: Vec<f64> = pairs.iter().map(|(a, b)| a - b).collect();
    z_score(&d, 0.0)
}

/// A realization's metric, by name.
type Metric = (&'static str, fn(&eventmimo::simulation::RunMetrics) -> f64);

/// The closed-loop metrics the dense and spectral runs are compared in.
const METRICS: [Metric; 4] = [
    ("deviation", |m| m.mean_deviation),
    ("input power", |m| m.mean_input_power),
    ("transmissions", |m| m.transmissions as f64),
    ("energy", |m| m.energy),
];

/// The slow test's question in the fast suite: the proposed scheme at 10 dB over 300 paired
/// realizations has the same mean deviation, transmissions and energy with either sampling,
/// within 4 standard errors (a check that the spectral loop transmits through the channel
/// it should, not a test of the law, which the slow test makes).
#[test]
fn a_few_hundred_realizations_agree_between_dense_and_spectral() {
    let (dense, spectral) = (SimConfig::paper(10.0), spectral_config(10.0));
    let runs: Vec<_> = (0..300)
        .map(|r| {
            let seed = RealizationSeed {
                seed: 11,
                point: 0,
                realization: r,
            };
            let a = simulate(&dense, &Scheme::proposed(1.0), seed)
                .unwrap()
                .metrics;
            let b = simulate(&spectral, &Scheme::proposed(1.0), seed)
                .unwrap()
                .metrics;
            (a, b)
        })
        .collect();
    for (what, metric) in METRICS
        .into_iter()
        .filter(|(what, _)| *what != "input power")
    {
        let pairs: Vec<(f64, f64)> = runs.iter().map(|(a, b)| (metric(a), metric(b))).collect();
        let z = paired_z(&pairs);
        assert!(z.abs() < 4.0, "{what}: z = {z}");
    }
}

/// The closed loop of both paper schemes at 0 and 15 dB over 4000 realizations: the mean
/// deviation, input power, transmissions and energy agree between dense and spectral
/// sampling within 3 paired standard errors (the same realization keys: plant noise shared,
/// channels drawn independently by the two paths). Slow: `cargo test --release --test
/// spectral -- --ignored` (about 5 s on 2 threads); `scripts/test.sh` runs it once.
#[test]
#[ignore = "slow: run with --ignored (scripts/test.sh does)"]
fn closed_loop_metrics_agree_between_dense_and_spectral() {
    use rayon::prelude::*;
    let realizations = 4000u64;
    for snr in [0.0, 15.0] {
        for (name, scheme) in [
            ("proposed", Scheme::proposed(1.0)),
            ("baseline", Scheme::baseline(9.0)),
        ] {
            let (dense, spectral) = (SimConfig::paper(snr), spectral_config(snr));
            let runs: Vec<_> = (0..realizations)
                .into_par_iter()
                .map(|r| {
                    let seed = RealizationSeed {
                        seed: 20261215,
                        point: 0,
                        realization: r,
                    };
                    let a = simulate(&dense, &scheme, seed).unwrap().metrics;
                    let b = simulate(&spectral, &scheme, seed).unwrap().metrics;
                    (a, b)
                })
                .collect();
            for (what, metric) in METRICS {
                let pairs: Vec<(f64, f64)> =
                    runs.iter().map(|(a, b)| (metric(a), metric(b))).collect();
                let z = paired_z(&pairs);
                println!("{snr} dB {name} {what}: z = {z:.2}");
                if name == "baseline" && what == "transmissions" {
                    // A fixed schedule: the same count, exactly.
                    assert!(z.is_nan());
                    continue;
                }
                assert!(z.abs() < 3.0, "{snr} dB {name} {what}: z = {z}");
            }
        }
    }
}

/// The shipped `experiments/paper_spectral.toml` is the paper's file with `sampling =
/// "spectral"` (and its name): the comparison it offers is of the sampling alone.
#[test]
fn the_spectral_paper_file_is_the_paper_file_but_the_sampling() {
    use eventmimo::experiments::PAPER_EXPERIMENT;
    let body = |text: &str| -> Vec<String> {
        text.lines()
            .filter(|l| !l.starts_with('#'))
            .map(str::to_owned)
            .collect()
    };
    let mut expected = body(PAPER_EXPERIMENT);
    let name = expected
        .iter()
        .position(|l| l == "name = \"paper\"")
        .unwrap();
    expected[name] = "name = \"paper_spectral\"".into();
    let bound = expected
        .iter()
        .position(|l| l == "state_bound = 3.0")
        .unwrap();
    expected.insert(bound + 1, "sampling = \"spectral\"".into());
    assert_eq!(body(PAPER_SPECTRAL), expected);
}

const PAPER_SPECTRAL: &str = include_str!("../experiments/paper_spectral.toml");

/// The paper's experiment with spectral sampling gives bit-identical results on 1 and 2
/// threads (every spectrum is keyed by its realization and slot), and differs from the dense
/// run (it is drawn from another stream).
#[test]
fn spectral_results_do_not_depend_on_the_thread_count() {
    use eventmimo::experiments::{Experiment, NoStore, PAPER_EXPERIMENT, run_experiment};
    let mut spectral = Experiment::from_toml(PAPER_SPECTRAL).unwrap();
    let mut dense = Experiment::from_toml(PAPER_EXPERIMENT).unwrap();
    for e in [&mut spectral, &mut dense] {
        e.runs = 6;
    }
    let run = |e: &Experiment, threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run_experiment(e, &|_: u64| {}, &NoStore))
            .unwrap()
    };
    let one = run(&spectral, 1);
    assert_eq!(one, run(&spectral, 2));
    assert_ne!(one, run(&dense, 2));
}
