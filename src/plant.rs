//! Plant: the linearised UAV of the paper's Sec. II-D and its exact discretisation (SPEC 1).
//!
//! ```text
//! ẋ = Ã x + B̃ u,   x = [s_x, ṡ_x, ϑ, ϑ̇, s_y, ṡ_y, φ, φ̇],   u ∈ ℝ²
//! A = e^{Ã T_s},   B = ∫₀^{T_s} e^{Ãα} dα · B̃        (zero-order hold)
//! ```
//!
//! Both blocks come from one exponential of the augmented matrix `[[Ã, B̃], [0, 0]]·T_s`,
//! whose upper blocks are exactly `A` and `B` (Van Loan's identity), so no quadrature is
//! needed and `A` and `B` are consistent to rounding.

use nalgebra::{DMatrix, SMatrix, SVector};
use thiserror::Error;

/// States per horizontal axis: position, velocity, tilt angle, tilt rate.
pub const AXIS_STATES: usize = 4;
/// Horizontal axes of the planar model (s_x and s_y; height is neglected).
pub const AXES: usize = 2;
/// State dimension n of the paper's model (n = 8).
pub const STATE_DIM: usize = AXES * AXIS_STATES;
/// Input dimension m of the paper's model (one torque-like input per axis, m = 2).
pub const INPUT_DIM: usize = AXES;

/// A state vector `x ∈ ℝⁿ`.
pub type StateVector = SVector<f64, STATE_DIM>;
/// An n×n matrix: dynamics, covariances, weights.
pub type StateMatrix = SMatrix<f64, STATE_DIM, STATE_DIM>;
/// An input vector `u ∈ ℝᵐ`.
pub type InputVector = SVector<f64, INPUT_DIM>;
/// The n×m input matrix `B`.
pub type InputMatrix = SMatrix<f64, STATE_DIM, INPUT_DIM>;
/// The m×n feedback gain `K`.
pub type GainMatrix = SMatrix<f64, INPUT_DIM, STATE_DIM>;
/// An m×m matrix: input weight `R`, input covariance `Q_u`.
pub type InputSquare = SMatrix<f64, INPUT_DIM, INPUT_DIM>;

/// Positions of the named states in `x` (the paper's ordering, Sec. II-D).
pub mod index {
    /// Position along the flight direction.
    pub const S_X: usize = 0;
    /// Velocity along the flight direction.
    pub const V_X: usize = 1;
    /// Pitch-like tilt ϑ that accelerates along s_x.
    pub const THETA: usize = 2;
    /// Tilt rate ϑ̇.
    pub const THETA_RATE: usize = 3;
    /// Lateral position.
    pub const S_Y: usize = 4;
    /// Lateral velocity.
    pub const V_Y: usize = 5;
    /// Roll-like tilt φ that accelerates along s_y.
    pub const PHI: usize = 6;
    /// Tilt rate φ̇.
    pub const PHI_RATE: usize = 7;
}

/// Errors of the discretisation.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PlantError {
    /// `A` is not square or `B` has a different number of rows.
    #[error("plant matrices do not fit: A is {a_rows}×{a_cols}, B is {b_rows}×{b_cols}")]
    Dimensions {
        /// Rows of A.
        a_rows: usize,
        /// Columns of A.
        a_cols: usize,
        /// Rows of B.
        b_rows: usize,
        /// Columns of B.
        b_cols: usize,
    },
    /// The sample time is not a positive finite number.
    #[error("sample time must be positive and finite, got {0}")]
    SampleTime(f64),
    /// A matrix entry, or the discretised plant, is NaN or infinite.
    #[error("plant matrices or their discretisation contain a non-finite entry")]
    NonFinite,
}

/// The continuous-time UAV model `(Ã, B̃)` of Sec. II-D: two decoupled chains
/// `ṡ → s̈ = g·angle → angle rate → input`, one per horizontal axis.
pub fn uav_continuous(gravity: f64) -> (StateMatrix, InputMatrix) {
    let mut a = StateMatrix::zeros();
    let mut b = InputMatrix::zeros();
    for axis in 0..AXES {
        let o = axis * AXIS_STATES;
        a[(o, o + 1)] = 1.0;
        a[(o + 1, o + 2)] = gravity;
        a[(o + 2, o + 3)] = 1.0;
        b[(o + 3, axis)] = 1.0;
    }
    (a, b)
}

/// The discrete pair `(A, B)` of an exact zero-order hold with step `dt` (SPEC 1), for
/// matrices of any size; returns `(e^{A dt}, ∫₀^{dt} e^{Aα}dα B)`.
///
/// Runs once per model, so it works on dynamic matrices and may allocate.
pub fn zoh_discretize(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    dt: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), PlantError> {
    let (n, m) = (a.nrows(), b.ncols());
    if a.ncols() != n || b.nrows() != n {
        return Err(PlantError::Dimensions {
            a_rows: a.nrows(),
            a_cols: a.ncols(),
            b_rows: b.nrows(),
            b_cols: b.ncols(),
        });
    }
    if !(dt.is_finite() && dt > 0.0) {
        return Err(PlantError::SampleTime(dt));
    }
    if a.iter().chain(b.iter()).any(|v| !v.is_finite()) {
        return Err(PlantError::NonFinite);
    }
    let mut augmented = DMatrix::zeros(n + m, n + m);
    augmented.view_mut((0, 0), (n, n)).copy_from(&(a * dt));
    augmented.view_mut((0, n), (n, m)).copy_from(&(b * dt));
    let exp = augmented.exp();
    if exp.iter().any(|v| !v.is_finite()) {
        // e^{Ã Ts} overflowed: the plant is too fast for the sample time.
        return Err(PlantError::NonFinite);
    }
    Ok((
        exp.view((0, 0), (n, n)).into_owned(),
        exp.view((0, n), (n, m)).into_owned(),
    ))
}

/// The paper's UAV discretised with sample time `ts` (Sec. II-D with SPEC 1).
pub fn uav_discrete(gravity: f64, ts: f64) -> Result<(StateMatrix, InputMatrix), PlantError> {
    let (ac, bc) = uav_continuous(gravity);
    discretize_fixed(&ac, &bc, ts)
}

/// [`zoh_discretize`] for the fixed-size state and input dimensions of the model.
pub fn discretize_fixed(
    ac: &StateMatrix,
    bc: &InputMatrix,
    ts: f64,
) -> Result<(StateMatrix, InputMatrix), PlantError> {
    let (ad, bd) = zoh_discretize(
        &DMatrix::from_column_slice(STATE_DIM, STATE_DIM, ac.as_slice()),
        &DMatrix::from_column_slice(STATE_DIM, INPUT_DIM, bc.as_slice()),
        ts,
    )?;
    Ok((
        StateMatrix::from_column_slice(ad.as_slice()),
        InputMatrix::from_column_slice(bd.as_slice()),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// SciPy's `cont2discrete((I, 0.5·1, ...), 0.5, method='zoh')` reference values.
    #[test]
    fn zoh_matches_scipy_reference() {
        let a = DMatrix::<f64>::identity(2, 2);
        let b = DMatrix::from_element(2, 1, 0.5);
        let (ad, bd) = zoh_discretize(&a, &b, 0.5).unwrap();
        assert_relative_eq!(
            ad,
            DMatrix::identity(2, 2) * 1.648721270700128,
            epsilon = 1e-14
        );
        assert_relative_eq!(
            bd,
            DMatrix::from_element(2, 1, 0.324360635350064),
            epsilon = 1e-14
        );
    }

    /// The UAV axis is a nilpotent chain, so e^{ÃTs} is its finite Taylor series:
    /// entries Ts, g·Ts²/2, g·Ts³/6 and B = [g·Ts⁴/24, g·Ts³/6, Ts²/2, Ts].
    #[test]
    fn uav_discretisation_is_the_integrator_chain_closed_form() {
        let (g, ts) = (9.81, 0.1);
        let (a, b) = uav_discrete(g, ts).unwrap();
        let axis_a = SMatrix::<f64, 4, 4>::new(
            1.0,
            ts,
            g * ts * ts / 2.0,
            g * ts.powi(3) / 6.0,
            0.0,
            1.0,
            g * ts,
            g * ts * ts / 2.0,
            0.0,
            0.0,
            1.0,
            ts,
            0.0,
            0.0,
            0.0,
            1.0,
        );
        let axis_b = SVector::<f64, 4>::new(
            g * ts.powi(4) / 24.0,
            g * ts.powi(3) / 6.0,
            ts * ts / 2.0,
            ts,
        );
        let mut expected_a = StateMatrix::zeros();
        let mut expected_b = InputMatrix::zeros();
        for axis in 0..AXES {
            let o = axis * AXIS_STATES;
            expected_a.fixed_view_mut::<4, 4>(o, o).copy_from(&axis_a);
            expected_b
                .fixed_view_mut::<4, 1>(o, axis)
                .copy_from(&axis_b);
        }
        assert_relative_eq!(a, expected_a, epsilon = 1e-14);
        assert_relative_eq!(b, expected_b, epsilon = 1e-15);
    }

    #[test]
    fn rejects_bad_input() {
        let a = DMatrix::<f64>::identity(2, 2);
        assert!(matches!(
            zoh_discretize(&a, &DMatrix::zeros(3, 1), 0.1),
            Err(PlantError::Dimensions { .. })
        ));
        assert_eq!(
            zoh_discretize(&a, &DMatrix::zeros(2, 1), 0.0),
            Err(PlantError::SampleTime(0.0))
        );
        let mut bad = a.clone();
        bad[(0, 1)] = f64::NAN;
        assert_eq!(
            zoh_discretize(&bad, &DMatrix::zeros(2, 1), 0.1),
            Err(PlantError::NonFinite)
        );
    }
}
