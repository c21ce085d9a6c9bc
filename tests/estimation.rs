//! Monte Carlo consistency of the Kalman filter with intermittent observations (SPEC 5), in
//! the setting where the filter's model is true: the leader's input is white with covariance
//! `Q_u`, observations arrive through the MIMO link with the proposed precoder.

use eventmimo::channel::{
    self, C64, ChannelMatrix, ChannelModel, PrecoderMatrix, RayleighFading, Received,
};
use eventmimo::estimation::{Information, KalmanFilter};
use eventmimo::model::Model;
use eventmimo::plant::{STATE_DIM, StateMatrix, StateVector};
use eventmimo::precoding::{LyapunovDrift, Precoder};
use nalgebra::{SVector, U8};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

fn gaussian<const N: usize>(rng: &mut ChaCha8Rng) -> SVector<f64, N> {
    SVector::from_fn(|_, _| StandardNormal.sample(rng))
}

/// The filter's Σ equals the empirical covariance of `x − x̂`: over many realizations the
/// whitened error `Λ^{-1/2}Sᵀ(x − x̂)` has mean 0 and covariance I. The channels (and so
/// the precoders and Σ, which do not depend on the data) are the same in every realization;
/// plant, input and receiver noise differ.
#[test]
fn filter_covariance_matches_the_empirical_error_covariance() {
    let model = Model::paper();
    let params = model.params();
    let snr_db = 10.0;
    let complex_noise = channel::noise_variance(snr_db, 1.0);
    let budget = 1.0 / 3.0;
    let slots = 60;
    let sent = |k: usize| k.is_multiple_of(4) && k < 50; // a final gap of 10 slots without observations
    let sigma0 = StateMatrix::identity() * 1e-3;

    // The fixed channel sequence.
    let mut channel_rng = ChaCha8Rng::seed_from_u64(99);
    let channels: Vec<ChannelMatrix<U8, U8>> = (0..slots)
        .map(|_| {
            let mut h = ChannelMatrix::<U8, U8>::zeros();
            RayleighFading.draw(&mut channel_rng, &mut h);
            h
        })
        .collect();

    let input_root = params.leader_input_covariance.cholesky().unwrap().l();
    let noise_root = params.leader_noise.cholesky().unwrap().l();
    let realizations = 10_000;
    let mut errors = Vec::with_capacity(realizations);
    let mut final_covariance = None;
    for r in 0..realizations {
        let mut rng = ChaCha8Rng::seed_from_u64(1_000_000 + r as u64);
        let mut x: StateVector = sigma0.cholesky().unwrap().l() * gaussian::<STATE_DIM>(&mut rng);
        let mut filter = KalmanFilter::new(
            model.a,
            model.filter_process_noise,
            StateVector::zeros(),
            sigma0,
        );
        let mut f = PrecoderMatrix::<U8>::zeros();
        let mut precoded = nalgebra::SVector::<C64, 8>::zeros();
        let mut back = nalgebra::SVector::<C64, 8>::zeros();
        let mut y = Received::<U8>::zeros();
        for (k, h) in channels.iter().enumerate() {
            if sent(k) {
                let prior = filter.prior();
                let alloc = LyapunovDrift
                    .precode(h, &prior, complex_noise / 2.0, budget, &mut f)
                    .unwrap();
                channel::transmit(h, &f, &x, complex_noise, &mut rng, &mut precoded, &mut y);
                let vector = channel::information_vector(h, &f, &y, complex_noise, &mut back);
                filter
                    .update(
                        &Information {
                            matrix: alloc.information,
                            vector,
                        },
                        &prior,
                    )
                    .unwrap();
            }
            if k + 1 < slots {
                x = model.a * x
                    + model.b * (input_root * gaussian::<2>(&mut rng))
                    + noise_root * gaussian::<STATE_DIM>(&mut rng);
                filter.predict();
            }
        }
        errors.push(x - filter.estimate());
        if let Some(previous) = final_covariance {
            assert_eq!(
                previous,
                *filter.covariance(),
                "Σ must not depend on the data"
            );
        }
        final_covariance = Some(*filter.covariance());
    }
    let sigma = final_covariance.unwrap();
    let eig = sigma.symmetric_eigen();
    let whitening = StateMatrix::from_diagonal(&eig.eigenvalues.map(|l| 1.0 / l.sqrt()))
        * eig.eigenvectors.transpose();
    let n = realizations as f64;
    let whitened: Vec<StateVector> = errors.iter().map(|e| whitening * e).collect();
    let mean = whitened.iter().sum::<StateVector>() / n;
    let covariance = whitened
        .iter()
        .map(|w| (w - mean) * (w - mean).transpose())
        .sum::<StateMatrix>()
        / (n - 1.0);
    // Standard errors of standard-normal sample moments: 1/√N for means and off-diagonal
    // covariances, √(2/N) for variances. Allow 5 standard errors per entry.
    for i in 0..STATE_DIM {
        assert!(
            mean[i].abs() < 5.0 / n.sqrt(),
            "mean of whitened error {i}: {}",
            mean[i]
        );
        for j in 0..STATE_DIM {
            let (expected, se) = if i == j {
                (1.0, (2.0 / n).sqrt())
            } else {
                (0.0, 1.0 / n.sqrt())
            };
            assert!(
                (covariance[(i, j)] - expected).abs() < 5.0 * se,
                "whitened covariance ({i},{j}) = {} (expected {expected} ± {se})",
                covariance[(i, j)]
            );
        }
    }
    // The check is not vacuous: the error is far from zero in the unwhitened coordinates.
    assert!(sigma.trace() > 1e-4);
}
