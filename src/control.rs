//! Control: the discrete algebraic Riccati equation, the LQR gain and the two feedback laws
//! of Sec. II-A (SPEC 2).
//!
//! ```text
//! AᵀSA − S − AᵀSB(BᵀSB + R)⁻¹BᵀSA + Q = 0,     K = (BᵀSB + R)⁻¹ BᵀSA
//! follower: u_F = −K ê,      leader: u_L = −K (x_L − x_ref)
//! ```
//!
//! The paper prints `K = (BᵀSB + R)⁻¹BᵀSAᵀ`; the transpose is a typo (SPEC 2). The solver is the
//! structure-preserving doubling algorithm (Chu, Fan, Lin & Wang 2004): each step doubles the
//! horizon of the underlying finite-horizon problem, so it converges quadratically, and its
//! result is then verified (residual and closed-loop spectral radius) before it is returned.

use crate::plant::{GainMatrix, InputVector, StateVector};
use nalgebra::DMatrix;
use thiserror::Error;

/// Why no stabilising Riccati solution was returned.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DareError {
    /// The matrices do not fit together, are not finite, or `R`/`Q` are not (semi)definite.
    #[error("invalid Riccati data: {0}")]
    InvalidInput(String),
    /// The cost grew without bound: some unstable or marginal mode cannot be reached by the
    /// input, so `(A, B)` is not stabilisable.
    #[error("(A, B) is not stabilisable: the Riccati iteration diverged")]
    NotStabilisable,
    /// The iteration converged to a solution whose closed loop is not stable: an unstable mode
    /// is invisible to the state weight (`(A, Q)` not detectable) or unreachable by the input.
    #[error(
        "the Riccati solution is not stabilising (closed-loop spectral radius {spectral_radius:.6}): \
         (A, Q) is not detectable or (A, B) not stabilisable"
    )]
    NotStabilising {
        /// Spectral radius of `A − BK` at the returned solution.
        spectral_radius: f64,
    },
    /// The iteration neither converged nor diverged within the iteration limit.
    #[error("the Riccati iteration did not converge in {iterations} iterations")]
    NoConvergence {
        /// Iterations performed.
        iterations: usize,
    },
}

/// The stabilising solution of the DARE and the LQR gain it induces.
#[derive(Debug, Clone)]
pub struct RiccatiSolution {
    /// The stabilising solution `S` (symmetric positive semidefinite).
    pub solution: DMatrix<f64>,
    /// The LQR gain `K = (BᵀSB + R)⁻¹BᵀSA`.
    pub gain: DMatrix<f64>,
    /// Doubling iterations used.
    pub iterations: usize,
    /// Relative Riccati residual of `solution`, see [`riccati_residual`].
    pub residual: f64,
    /// Spectral radius of the closed loop `A − BK` (below 1).
    pub spectral_radius: f64,
}

/// Doubling steps before giving up; convergence is quadratic, so a well-posed problem needs
/// a handful and a marginal one a few dozen.
const MAX_ITERATIONS: usize = 200;
/// Relative change of the iterate that counts as converged.
const TOLERANCE: f64 = 1e-14;
/// Growth of the iterate beyond this multiple of its start means divergence.
const DIVERGENCE: f64 = 1e14;

/// Solves the DARE `AᵀSA − S − AᵀSB(BᵀSB+R)⁻¹BᵀSA + Q = 0` for its stabilising solution by the
/// structure-preserving doubling algorithm and returns it with the LQR gain (SPEC 2).
///
/// Requires `Q = Qᵀ ⪰ 0` and `R = Rᵀ ≻ 0`. Runs once per model, so it works on dynamic
/// matrices of any size.
pub fn solve_dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<RiccatiSolution, DareError> {
    let n = a.nrows();
    check_dimensions(a, b, q, r)?;
    let r_chol = r
        .clone()
        .cholesky()
        .ok_or_else(|| DareError::InvalidInput("R is not positive definite".into()))?;
    let identity = DMatrix::<f64>::identity(n, n);

    // A₀ = A, G₀ = B R⁻¹ Bᵀ, H₀ = Q; Hₖ → S.
    let mut ak = a.clone();
    let mut gk = b * r_chol.solve(&b.transpose());
    symmetrize(&mut gk);
    let mut hk = q.clone();
    let scale = 1.0 + hk.norm() + gk.norm();
    let mut iterations = 0;
    loop {
        iterations += 1;
        let w = (&identity + &gk * &hk).lu();
        let (Some(w_inv_a), Some(w_inv_g)) = (w.solve(&ak), w.solve(&gk)) else {
            return Err(DareError::NotStabilisable);
        };
        let h_next = &hk + ak.transpose() * &hk * &w_inv_a;
        let mut g_next = &gk + &ak * &w_inv_g * ak.transpose();
        ak = &ak * &w_inv_a;
        symmetrize(&mut g_next);
        let mut h_next = h_next;
        symmetrize(&mut h_next);
        let change = (&h_next - &hk).norm();
        let size = h_next.norm();
        hk = h_next;
        gk = g_next;
        if !size.is_finite() || size > DIVERGENCE * scale {
            return Err(DareError::NotStabilisable);
        }
        if change <= TOLERANCE * size.max(f64::MIN_POSITIVE) {
            break;
        }
        if iterations >= MAX_ITERATIONS {
            return Err(DareError::NoConvergence { iterations });
        }
    }

    let solution = hk;
    let gain = lqr_gain_from(a, b, r, &solution)?;
    let closed_loop = a - b * &gain;
    let spectral_radius = spectral_radius(&closed_loop)?;
    if spectral_radius >= 1.0 {
        return Err(DareError::NotStabilising { spectral_radius });
    }
    let residual = riccati_residual(a, b, q, r, &solution);
    Ok(RiccatiSolution {
        solution,
        gain,
        iterations,
        residual,
        spectral_radius,
    })
}

/// The LQR gain `K = (BᵀSB + R)⁻¹BᵀSA` for a given Riccati solution `S` (Sec. II-A, SPEC 2).
pub fn lqr_gain_from(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: &DMatrix<f64>,
) -> Result<DMatrix<f64>, DareError> {
    let bt_s = b.transpose() * s;
    let chol = (&bt_s * b + r)
        .cholesky()
        .ok_or_else(|| DareError::InvalidInput("BᵀSB + R is not positive definite".into()))?;
    Ok(chol.solve(&(bt_s * a)))
}

/// The relative Riccati residual `‖AᵀXA − X − AᵀXB(BᵀXB+R)⁻¹BᵀXA + Q‖_F / ‖X‖_F`: an
/// independent check that `x` solves the DARE, used by the solver and its tests.
pub fn riccati_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> f64 {
    let at_x = a.transpose() * x;
    let bt_x_a = b.transpose() * x * a;
    let inner = b.transpose() * x * b + r;
    let correction = match inner.clone().lu().solve(&bt_x_a) {
        Some(k) => bt_x_a.transpose() * k,
        None => return f64::INFINITY,
    };
    let residual = &at_x * a - x - correction + q;
    residual.norm() / x.norm().max(f64::MIN_POSITIVE)
}

/// The spectral radius `max |λᵢ(M)|` of a real square matrix, from its real Schur form
/// (with an iteration limit, so a non-finite input is an error rather than a hang).
pub fn spectral_radius(m: &DMatrix<f64>) -> Result<f64, DareError> {
    if m.iter().any(|v| !v.is_finite()) {
        return Err(DareError::InvalidInput("matrix is not finite".into()));
    }
    let schur = m
        .clone()
        .try_schur(f64::EPSILON, 10_000)
        .ok_or(DareError::NoConvergence { iterations: 10_000 })?;
    Ok(schur
        .complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max))
}

/// The follower's formation control law `u_F = −K ê` (the paper's eq. u_form).
pub fn formation_input(gain: &GainMatrix, deviation_estimate: &StateVector) -> InputVector {
    -(gain * deviation_estimate)
}

/// The leader's tracking law `u_L = −K (x_L − x_ref)`: the paper leaves the leader's
/// controller open; SPEC 2 takes an LQR tracking a reference state of the scenario.
pub fn tracking_input(
    gain: &GainMatrix,
    state: &StateVector,
    reference: &StateVector,
) -> InputVector {
    -(gain * (state - reference))
}

fn check_dimensions(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<(), DareError> {
    let (n, m) = (a.nrows(), b.ncols());
    let fits = a.ncols() == n
        && b.nrows() == n
        && q.shape() == (n, n)
        && r.shape() == (m, m)
        && n > 0
        && m > 0;
    if !fits {
        return Err(DareError::InvalidInput(format!(
            "A is {:?}, B {:?}, Q {:?}, R {:?}",
            a.shape(),
            b.shape(),
            q.shape(),
            r.shape()
        )));
    }
    if [a, b, q, r]
        .iter()
        .any(|x| x.iter().any(|v| !v.is_finite()))
    {
        return Err(DareError::InvalidInput("an entry is not finite".into()));
    }
    for (name, x) in [("Q", q), ("R", r)] {
        if (x - x.transpose()).norm() > 1e-12 * x.norm() {
            return Err(DareError::InvalidInput(format!("{name} is not symmetric")));
        }
    }
    let q_min = q
        .clone()
        .try_symmetric_eigen(f64::EPSILON, crate::estimation::EIGEN_MAX_ITERATIONS)
        .ok_or_else(|| DareError::InvalidInput("the eigenvalues of Q did not converge".into()))?
        .eigenvalues
        .min();
    if q_min < -1e-12 * q.norm() {
        return Err(DareError::InvalidInput(
            "Q is not positive semidefinite".into(),
        ));
    }
    Ok(())
}

fn symmetrize(x: &mut DMatrix<f64>) {
    let t = x.transpose();
    *x += t;
    *x *= 0.5;
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    fn m(rows: usize, cols: usize, data: &[f64]) -> DMatrix<f64> {
        DMatrix::from_row_slice(rows, cols, data)
    }

    /// DAREX example 1 (Benner, Laub & Mehrmann 1995): X = [[14.5623, 9.7082], [9.7082, 6.4721]].
    #[test]
    fn darex_1() {
        let a = m(2, 2, &[4.0, 3.0, -4.5, -3.5]);
        let b = m(2, 1, &[1.0, -1.0]);
        let q = m(2, 2, &[9.0, 6.0, 6.0, 4.0]);
        let r = m(1, 1, &[1.0]);
        let sol = solve_dare(&a, &b, &q, &r).unwrap();
        let expected = m(2, 2, &[14.5623, 9.7082, 9.7082, 6.4721]);
        assert_relative_eq!(sol.solution, expected, epsilon = 5e-5);
        assert!(sol.residual < 1e-10, "residual {}", sol.residual);
        assert!(sol.spectral_radius < 1.0);
    }

    /// The shift-matrix case of DAREX (upper shift A, B = e_n, Q = I, R = 1) has the exact
    /// solution X = diag(1, …, n) and K = 0.
    #[test]
    fn darex_shift_matrix_has_diagonal_solution() {
        for n in [2usize, 5, 10] {
            let a = DMatrix::from_fn(n, n, |i, j| if j == i + 1 { 1.0 } else { 0.0 });
            let b = DMatrix::from_fn(n, 1, |i, _| if i == n - 1 { 1.0 } else { 0.0 });
            let sol =
                solve_dare(&a, &b, &DMatrix::identity(n, n), &DMatrix::identity(1, 1)).unwrap();
            let expected =
                DMatrix::from_diagonal(&nalgebra::DVector::from_fn(n, |i, _| (i + 1) as f64));
            assert_relative_eq!(sol.solution, expected, epsilon = 1e-12);
            assert!(sol.gain.norm() < 1e-12);
        }
    }

    #[test]
    fn non_stabilisable_pair_is_an_error() {
        // The second state is unstable (|λ| = 2), weighted by Q and untouched by the input.
        let a = m(2, 2, &[0.5, 0.0, 0.0, 2.0]);
        let b = m(2, 1, &[1.0, 0.0]);
        let q = DMatrix::identity(2, 2);
        let r = DMatrix::identity(1, 1);
        assert_eq!(
            solve_dare(&a, &b, &q, &r).unwrap_err(),
            DareError::NotStabilisable
        );
        // A marginal (|λ| = 1) unreachable mode is not stabilisable either.
        let a = m(2, 2, &[0.5, 0.0, 0.0, 1.0]);
        assert_eq!(
            solve_dare(&a, &b, &q, &r).unwrap_err(),
            DareError::NotStabilisable
        );
    }

    #[test]
    fn undetectable_unstable_mode_is_an_error() {
        // Unstable, unreachable and invisible to Q: the cost stays finite but no gain stabilises.
        let a = m(2, 2, &[0.5, 0.0, 0.0, 2.0]);
        let b = m(2, 1, &[1.0, 0.0]);
        let q = m(2, 2, &[1.0, 0.0, 0.0, 0.0]);
        let err = solve_dare(&a, &b, &q, &DMatrix::identity(1, 1)).unwrap_err();
        assert!(
            matches!(err, DareError::NotStabilising { spectral_radius } if (spectral_radius - 2.0).abs() < 1e-12)
        );
    }

    #[test]
    fn invalid_weights_are_rejected() {
        let a = DMatrix::identity(2, 2);
        let b = DMatrix::identity(2, 1);
        let q = DMatrix::identity(2, 2);
        assert!(matches!(
            solve_dare(&a, &b, &q, &m(1, 1, &[0.0])),
            Err(DareError::InvalidInput(_))
        ));
        assert!(matches!(
            solve_dare(&a, &b, &(-&q), &m(1, 1, &[1.0])),
            Err(DareError::InvalidInput(_))
        ));
        assert!(matches!(
            solve_dare(&a, &b, &DMatrix::identity(3, 3), &m(1, 1, &[1.0])),
            Err(DareError::InvalidInput(_))
        ));
    }

    /// The relative residual is the DARE's left side over `‖X‖`: for a scalar system, by hand,
    /// `(a²x − x − (abx)²/(b²x + r) + q)/|x|`, at the solution and away from it.
    #[test]
    fn residual_is_the_dare_by_hand() {
        let (a, b, q, r) = (1.2, 0.7, 2.0, 0.5);
        let sol = solve_dare(
            &m(1, 1, &[a]),
            &m(1, 1, &[b]),
            &m(1, 1, &[q]),
            &m(1, 1, &[r]),
        )
        .unwrap();
        let s = sol.solution[(0, 0)];
        for x in [s, 1.1 * s, 0.5 * s, 3.0] {
            let by_hand = (a * a * x - x - (a * b * x).powi(2) / (b * b * x + r) + q).abs() / x;
            let ours = riccati_residual(
                &m(1, 1, &[a]),
                &m(1, 1, &[b]),
                &m(1, 1, &[q]),
                &m(1, 1, &[r]),
                &m(1, 1, &[x]),
            );
            assert!(
                (ours - by_hand).abs() <= 1e-14 * by_hand.max(1.0),
                "{ours} vs {by_hand}"
            );
        }
        assert!(
            riccati_residual(
                &m(1, 1, &[a]),
                &m(1, 1, &[b]),
                &m(1, 1, &[q]),
                &m(1, 1, &[r]),
                &m(1, 1, &[1.1 * s])
            ) > 1e-2
        );
    }

    /// The doubling converges quadratically (a handful of steps, counted from one) and its
    /// iterates are kept exactly symmetric, so `S` is too.
    #[test]
    fn doubling_is_quick_and_exactly_symmetric() {
        let a = m(2, 2, &[4.0, 3.0, -4.5, -3.5]);
        let b = m(2, 1, &[1.0, -1.0]);
        let q = m(2, 2, &[9.0, 6.0, 6.0, 4.0]);
        let sol = solve_dare(&a, &b, &q, &m(1, 1, &[1.0])).unwrap();
        assert!(
            (1..=12).contains(&sol.iterations),
            "{} iterations",
            sol.iterations
        );
        assert_eq!(sol.solution, sol.solution.transpose());
    }

    /// The DARE is homogeneous in its weights: `(αQ, αR)` gives `αS` and the same `K`, for α
    /// from 1e-10 to 1e10, on a slow mode that makes `S` large (so the divergence guard must
    /// scale with the problem, not sit at a fixed size).
    #[test]
    fn scaling_the_weights_scales_the_solution() {
        let a = m(2, 2, &[0.99999, 0.01, 0.0, 0.5]);
        let b = m(2, 1, &[0.0, 0.001]);
        let (q, r) = (DMatrix::identity(2, 2), m(1, 1, &[1.0]));
        let base = solve_dare(&a, &b, &q, &r).unwrap();
        assert!(base.solution.norm() > 1e4, "{}", base.solution.norm());
        for alpha in [1e-10, 1e-3, 1e3, 1e10] {
            let scaled = solve_dare(&a, &b, &(&q * alpha), &(&r * alpha)).unwrap();
            assert_relative_eq!(scaled.solution, &base.solution * alpha, max_relative = 1e-9);
            assert_relative_eq!(scaled.gain, base.gain, max_relative = 1e-9, epsilon = 1e-15);
        }
    }

    /// A zero weight (nothing to regulate), a rank-deficient `Q` with rounding in its null space
    /// at a large scale, and a symmetric `Q` of tiny scale are valid; an asymmetry of 1e-11 of
    /// `‖Q‖` is not, at any scale; nor is an empty system.
    #[test]
    fn weights_are_judged_relative_to_their_scale() {
        let a = m(2, 2, &[0.5, 0.1, 0.0, 0.9]);
        let b = m(2, 1, &[0.0, 1.0]);
        let r = m(1, 1, &[1.0]);
        let zero = solve_dare(&a, &b, &DMatrix::zeros(2, 2), &r).unwrap();
        assert_eq!(zero.solution.norm(), 0.0);
        // Rank 3 of 8 at 1e6: the computed eigenvalues of its null space are rounding of
        // either sign, far inside the bound −1e-12·‖Q‖.
        let mut state = 7u64;
        let mut next = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let eye = DMatrix::<f64>::identity(8, 8);
        for i in 0..5 {
            let plant = DMatrix::from_fn(8, 8, |_, _| 0.3 * next());
            let l = DMatrix::from_fn(8, 3, |_, _| next());
            let q = &l * l.transpose() * 1e6;
            let sol = solve_dare(&plant, &eye, &q, &eye);
            assert!(sol.is_ok(), "rank-deficient Q {i}: {sol:?}");
        }
        for scale in [1e-6, 1.0, 1e6] {
            let q = DMatrix::identity(2, 2) * scale;
            assert!(solve_dare(&a, &b, &q, &r).is_ok());
            let mut skew = q.clone();
            skew[(0, 1)] += 1e-11 * scale;
            assert!(
                matches!(
                    solve_dare(&a, &b, &skew, &r),
                    Err(DareError::InvalidInput(_))
                ),
                "asymmetry at scale {scale}"
            );
            let mut rounding = q.clone();
            rounding[(0, 1)] += 1e-14 * scale;
            assert!(
                solve_dare(&a, &b, &rounding, &r).is_ok(),
                "rounding at scale {scale}"
            );
        }
        let empty = DMatrix::<f64>::zeros(0, 0);
        assert!(matches!(
            solve_dare(&empty, &DMatrix::zeros(0, 1), &empty, &r),
            Err(DareError::InvalidInput(_))
        ));
        assert!(matches!(
            solve_dare(
                &a,
                &DMatrix::zeros(2, 0),
                &DMatrix::identity(2, 2),
                &DMatrix::zeros(0, 0)
            ),
            Err(DareError::InvalidInput(_))
        ));
    }

    proptest! {
        /// The scalar DARE `b²x² + (r(1−a²) − qb²)x − qr = 0` has the closed-form positive root.
        #[test]
        fn scalar_dare_matches_closed_form(a in -3.0f64..3.0, b in 0.1f64..3.0, q in 0.1f64..10.0, r in 0.1f64..10.0) {
            let sol = solve_dare(&m(1, 1, &[a]), &m(1, 1, &[b]), &m(1, 1, &[q]), &m(1, 1, &[r])).unwrap();
            let p = r * (1.0 - a * a) - q * b * b;
            let x = (-p + (p * p + 4.0 * b * b * q * r).sqrt()) / (2.0 * b * b);
            prop_assert!((sol.solution[(0, 0)] - x).abs() <= 1e-10 * x.max(1.0));
        }

        /// Random fully actuated systems: the residual is at rounding level, the solution is
        /// symmetric positive semidefinite and the closed loop is stable.
        #[test]
        fn random_systems_solve(seed in 0u64..1000, n in 1usize..7) {
            let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let mut next = move || {
                state ^= state << 13; state ^= state >> 7; state ^= state << 17;
                (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
            };
            let a = DMatrix::from_fn(n, n, |_, _| 1.5 * next());
            let b = DMatrix::from_fn(n, n, |i, j| if i == j { 1.0 } else { 0.2 * next() });
            let lq = DMatrix::from_fn(n, n, |_, _| next());
            let q = &lq * lq.transpose() + DMatrix::identity(n, n) * 0.1;
            let r = DMatrix::identity(n, n);
            let sol = solve_dare(&a, &b, &q, &r).unwrap();
            prop_assert!(sol.residual < 1e-10, "residual {}", sol.residual);
            prop_assert!(sol.spectral_radius < 1.0);
            // Exactly: every iterate is symmetrised, so rounding never tilts S.
            prop_assert!(sol.solution == sol.solution.transpose());
            prop_assert!(sol.solution.clone().symmetric_eigenvalues().min() >= -1e-10 * sol.solution.norm());
        }
    }
}
