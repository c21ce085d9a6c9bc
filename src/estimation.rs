//! Estimation: the follower's Kalman filter with intermittent observations (Sinopoli et al.
//! 2004; the paper's Sec. II-C, SPEC 5).
//!
//! ```text
//! predict (every slot):   x̂⁻ = A x̂,   Σ⁻ = A Σ Aᵀ + W_L + B Q_u Bᵀ
//! update (on reception):  Σ⁺ = (Σ⁻⁻¹ + J)⁻¹,   x̂⁺ = x̂⁻ + Σ⁺ (i − J x̂⁻)
//! ```
//!
//! The update takes the observation in information form — `J = HᵀR⁻¹H` and `i = HᵀR⁻¹y` of
//! a real linear-Gaussian measurement `y = Hx + v` — so the filter knows nothing about the
//! complex channel; [`crate::channel::observation_information`] turns a complex reception
//! into `(J, i)` (SPEC 4).
//!
//! Without observations the covariance of the integrator chains grows like k⁷ and reaches
//! 10¹⁰ and more, so `Σ⁻⁻¹` is never formed. The update is computed from a square root of the
//! prior, `Σ⁻ = W Wᵀ` with `W = S Λ^{1/2}` from its eigendecomposition:
//!
//! ```text
//! M = I + Wᵀ J W = L Lᵀ (Cholesky; M ⪰ I always factors),   T = W L⁻ᵀ,   Σ⁺ = T Tᵀ
//! ```
//!
//! which equals `(Σ⁻⁻¹ + J)⁻¹` when `Σ⁻` is invertible, is its limit when not, and is
//! symmetric positive semidefinite by construction.

use crate::plant::{STATE_DIM, StateMatrix, StateVector};
use thiserror::Error;

/// Iteration limit for the symmetric eigensolver: a non-finite input then fails instead of
/// hanging.
pub const EIGEN_MAX_ITERATIONS: usize = 1000;

/// A failure of the filter.
#[derive(Debug, Error, Clone, Copy, PartialEq)]
pub enum EstimationError {
    /// The prior covariance or the information has a non-finite entry.
    #[error("the Kalman filter received a non-finite covariance or observation")]
    NonFinite,
    /// The eigendecomposition of the prior covariance did not converge.
    #[error("the eigendecomposition of the prior covariance did not converge")]
    NoConvergence,
}

/// One observation in information form: `matrix = HᵀR⁻¹H`, `vector = HᵀR⁻¹y`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Information {
    /// The Fisher information `J = HᵀR⁻¹H` of the observation (symmetric PSD).
    pub matrix: StateMatrix,
    /// The information vector `i = HᵀR⁻¹y`.
    pub vector: StateVector,
}

impl Information {
    /// No information: what a slot without transmission contributes.
    pub fn zero() -> Self {
        Self {
            matrix: StateMatrix::zeros(),
            vector: StateVector::zeros(),
        }
    }
}

/// The Kalman filter of Sec. II-C with intermittent observations (Sinopoli et al. 2004).
#[derive(Debug, Clone)]
pub struct KalmanFilter {
    dynamics: StateMatrix,
    process_noise: StateMatrix,
    estimate: StateVector,
    covariance: StateMatrix,
}

impl KalmanFilter {
    /// A filter for `x_{k+1} = A x_k + noise(process_noise)` starting from the estimate
    /// `x0` with covariance `sigma0`.
    pub fn new(
        dynamics: StateMatrix,
        process_noise: StateMatrix,
        x0: StateVector,
        sigma0: StateMatrix,
    ) -> Self {
        Self {
            dynamics,
            process_noise,
            estimate: x0,
            covariance: sigma0,
        }
    }

    /// The current estimate `x̂` (a priori after [`predict`](Self::predict), a posteriori
    /// after [`update`](Self::update)).
    pub fn estimate(&self) -> &StateVector {
        &self.estimate
    }

    /// The current error covariance `Σ`.
    pub fn covariance(&self) -> &StateMatrix {
        &self.covariance
    }

    /// The time update `x̂ ← A x̂`, `Σ ← A Σ Aᵀ + W` (eq. sigma_apri), kept exactly symmetric.
    pub fn predict(&mut self) {
        self.estimate = self.dynamics * self.estimate;
        let mut next = self.dynamics * self.covariance * self.dynamics.transpose();
        next += self.process_noise;
        self.covariance = symmetric_part(&next);
    }

    /// The measurement update with one observation in information form, in the
    /// square-root form of the module docs (eqs. sigma_apost and kalman_gain).
    pub fn update(&mut self, observation: &Information) -> Result<(), EstimationError> {
        let posterior_root = posterior_root(&self.covariance, &observation.matrix)?;
        if !observation.vector.iter().all(|v| v.is_finite()) {
            return Err(EstimationError::NonFinite);
        }
        let innovation = observation.vector - observation.matrix * self.estimate;
        self.estimate += posterior_root * (posterior_root.tr_mul(&innovation));
        self.covariance = symmetric_part(&(posterior_root * posterior_root.transpose()));
        Ok(())
    }
}

/// The factor `T` with `T Tᵀ = (Σ⁻¹ + J)⁻¹`, computed without inverting `Σ` (module docs).
fn posterior_root(
    prior: &StateMatrix,
    information: &StateMatrix,
) -> Result<StateMatrix, EstimationError> {
    if !prior
        .iter()
        .chain(information.iter())
        .all(|v| v.is_finite())
    {
        return Err(EstimationError::NonFinite);
    }
    let eigen = prior
        .try_symmetric_eigen(f64::EPSILON, EIGEN_MAX_ITERATIONS)
        .ok_or(EstimationError::NoConvergence)?;
    let mut root = eigen.eigenvectors;
    for (mut column, &lambda) in root.column_iter_mut().zip(eigen.eigenvalues.iter()) {
        // Rounding can push a zero eigenvalue slightly negative; it is zero.
        column *= lambda.max(0.0).sqrt();
    }
    let mut m = root.tr_mul(&(information * root));
    for i in 0..STATE_DIM {
        m[(i, i)] += 1.0;
    }
    let m = symmetric_part(&m);
    let chol = m.cholesky().ok_or(EstimationError::NonFinite)?;
    // T = W L⁻ᵀ  ⇔  L Tᵀ = Wᵀ.
    let t_transposed = chol
        .l_dirty()
        .solve_lower_triangular(&root.transpose())
        .ok_or(EstimationError::NonFinite)?;
    Ok(t_transposed.transpose())
}

/// `(M + Mᵀ)/2`: removes the asymmetry rounding leaves in a covariance product.
pub fn symmetric_part(m: &StateMatrix) -> StateMatrix {
    (m + m.transpose()) * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Model;
    use approx::assert_relative_eq;
    use nalgebra::{DMatrix, SMatrix};

    fn lcg(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed.wrapping_mul(0x9E3779B97F4A7C15) | 1;
        move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    fn random_spd(next: &mut impl FnMut() -> f64, scale: f64) -> StateMatrix {
        let l = StateMatrix::from_fn(|_, _| next());
        (l * l.transpose() + StateMatrix::identity() * 0.1) * scale
    }

    /// The update against the batch weighted least-squares solution of the stacked problem
    /// `[x̂⁻; y] = [I; H] x + noise(blkdiag(Σ⁻, R))`, computed with explicit inverses.
    #[test]
    fn update_equals_batch_least_squares() {
        let mut next = lcg(7);
        for rows in [1usize, 3, 8, 12] {
            let prior = random_spd(&mut next, 1.0);
            let x_prior = StateVector::from_fn(|_, _| next());
            let h = DMatrix::from_fn(rows, STATE_DIM, |_, _| next());
            let r_diag: Vec<f64> = (0..rows).map(|_| 0.5 + next().abs()).collect();
            let y = nalgebra::DVector::from_fn(rows, |_, _| next());
            let r_inv = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
                rows,
                r_diag.iter().map(|r| 1.0 / r),
            ));
            let j = h.transpose() * &r_inv * &h;
            let i = h.transpose() * &r_inv * &y;
            let info = Information {
                matrix: StateMatrix::from_column_slice(j.as_slice()),
                vector: StateVector::from_column_slice(i.as_slice()),
            };
            let mut filter = KalmanFilter::new(
                StateMatrix::identity(),
                StateMatrix::zeros(),
                x_prior,
                prior,
            );
            filter.update(&info).unwrap();

            let prior_inv = prior.try_inverse().unwrap();
            let normal = prior_inv + info.matrix;
            let expected_cov = normal.try_inverse().unwrap();
            let expected_x = expected_cov * (prior_inv * x_prior + info.vector);
            assert_relative_eq!(
                *filter.covariance(),
                expected_cov,
                epsilon = 1e-11,
                max_relative = 1e-9
            );
            assert_relative_eq!(
                *filter.estimate(),
                expected_x,
                epsilon = 1e-10,
                max_relative = 1e-9
            );
        }
    }

    /// Over 10⁴ slots without observations Σ grows to ~10¹⁹ (position variance ∝ k⁷); it stays exactly symmetric and
    /// positive semidefinite to rounding: its smallest eigenvalue is no more negative than
    /// the eigensolver's own error, n·ε·λ_max.
    #[test]
    fn covariance_stays_psd_over_a_long_gap_and_rank_deficient_updates() {
        let model = Model::paper();
        let mut filter = KalmanFilter::new(
            model.a,
            model.filter_process_noise,
            StateVector::zeros(),
            StateMatrix::identity() * 1e-3,
        );
        let check = |sigma: &StateMatrix| {
            assert_eq!(*sigma, sigma.transpose());
            let eig = sigma.symmetric_eigenvalues();
            let max = eig.max();
            assert!(
                eig.min() >= -(STATE_DIM as f64) * f64::EPSILON * max,
                "eigenvalues {eig}"
            );
        };
        for _ in 0..10_000 {
            filter.predict();
        }
        check(filter.covariance());
        assert!(filter.covariance().max() > 1e18);
        // Rank-1 and rank-3 observations of a few directions, as through a rank-deficient channel.
        let mut next = lcg(3);
        for rank in [1usize, 3, 1, 3] {
            let h =
                SMatrix::<f64, 3, STATE_DIM>::from_fn(|i, _| if i < rank { next() } else { 0.0 });
            let info = Information {
                matrix: h.transpose() * h * 1e3,
                vector: h.transpose() * SMatrix::<f64, 3, 1>::from_fn(|_, _| next()),
            };
            filter.update(&info).unwrap();
            check(filter.covariance());
            for _ in 0..500 {
                filter.predict();
            }
            check(filter.covariance());
        }
        assert!(filter.estimate().iter().all(|v| v.is_finite()));
    }

    #[test]
    fn non_finite_input_is_an_error() {
        let mut filter = KalmanFilter::new(
            StateMatrix::identity(),
            StateMatrix::zeros(),
            StateVector::zeros(),
            StateMatrix::identity(),
        );
        let mut info = Information::zero();
        info.matrix[(0, 0)] = f64::NAN;
        assert_eq!(filter.update(&info), Err(EstimationError::NonFinite));
        assert_eq!(*filter.covariance(), StateMatrix::identity());
    }

    #[test]
    fn zero_information_leaves_the_posterior_at_the_prior() {
        let mut next = lcg(11);
        let prior = random_spd(&mut next, 3.0);
        let x = StateVector::from_fn(|_, _| next());
        let mut filter = KalmanFilter::new(StateMatrix::identity(), StateMatrix::zeros(), x, prior);
        filter.update(&Information::zero()).unwrap();
        assert_relative_eq!(
            *filter.covariance(),
            prior,
            max_relative = 1e-12,
            epsilon = 1e-14
        );
        assert_relative_eq!(*filter.estimate(), x, epsilon = 1e-15);
    }
}
