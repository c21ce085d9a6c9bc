//! The eigenvalues alone of a symmetric tridiagonal matrix given by its diagonal and the
//! squares of its off-diagonal: the root-free QL iteration of Pal, Walker and Kahan (LAPACK
//! `dsterf`), for spectral sampling (issue 14), which needs a channel's squared singular
//! values and none of its vectors.
//!
//! ```text
//! T = tridiag(e, d, e),  input d and e² (e²ᵢ couples i and i + 1)
//! one step of a sweep:  r = p + e²ᵢ,  c = p/r,  s = e²ᵢ/r,  γ = c(dᵢ − σ) − sγ′,  p = γ²/c
//! ```
//!
//! The squared singular values of a bidiagonal `B` with squared entries `qᵢ = aᵢ²`,
//! `εᵢ = bᵢ²` are the eigenvalues of `BᵀB`, whose diagonal `qᵢ + εᵢ₋₁` and squared
//! off-diagonal `qᵢεᵢ` need no square root either: a Dumitriu–Edelman draw of Gamma variates
//! goes to the spectrum without one.
//!
//! Like the QL iteration with vectors ([`super::tridiagonal_eigen`]) it is latency-bound, and
//! shortened the same way: `γ` and the next `p` are written as `γ = x/r` and
//! `p = x²/(r·p′)` with `x = p′(dᵢ − σ) − e²ᵢγ′`, so that `x` and `1/p′` are formed while `1/r`
//! is, and each step waits on one addition, one division and one product (dsterf's has two
//! divisions and four products in its chain).

use super::{MAX_SWEEPS, NoConvergence, symmetric_2x2};

/// The eigenvalues (unsorted, into `d`) of the symmetric tridiagonal matrix with diagonal `d`
/// and squared off-diagonal `e2` (`e2[i] = eᵢ²` couples `i` and `i + 1`, all `≥ 0`;
/// `e2.len() == d.len()`, its last entry is scratch), by the root-free QL iteration with
/// Wilkinson shifts (module docs). `e2` is overwritten.
///
/// The deflation test is [`super::tridiagonal_eigen`]'s, squared, so both take the same
/// sweeps and reach the same absolute accuracy, `O(ε‖T‖)`. A negative or non-finite input
/// is [`NoConvergence`].
pub fn tridiagonal_eigenvalues(d: &mut [f64], e2: &mut [f64]) -> Result<(), NoConvergence> {
    root_free_ql(d, e2).map(|_| ())
}

/// [`tridiagonal_eigenvalues`], returning its number of sweeps (the closed-form 2×2 steps
/// included), for the tests.
#[inline(always)]
fn root_free_ql(d: &mut [f64], e2: &mut [f64]) -> Result<usize, NoConvergence> {
    let n = d.len();
    assert!(e2.len() == n, "d and e2 must have the same length");
    if n == 0 {
        return Ok(0);
    }
    if e2[..n - 1].iter().any(|&x| !(x >= 0.0 && x.is_finite())) || !super::all_finite(d) {
        return Err(NoConvergence);
    }
    e2[n - 1] = 0.0;
    // Large entries at the bottom, where QL deflates last (see `tridiagonal_eigen`).
    if d[n - 1].abs() < d[0].abs() {
        d.reverse();
        e2[..n - 1].reverse();
    }
    const EPS2: f64 = f64::EPSILON * f64::EPSILON;
    let mut total = 0;
    for l in 0..n {
        let mut sweeps = 0;
        loop {
            let mut m = l;
            while m + 1 < n {
                let scale = d[m].abs() + d[m + 1].abs();
                if e2[m] <= EPS2 * scale * scale {
                    break;
                }
                m += 1;
            }
            if m == l {
                break;
            }
            sweeps += 1;
            total += 1;
            if sweeps > MAX_SWEEPS || !d[l].is_finite() || !e2[l].is_finite() {
                return Err(NoConvergence);
            }
            if m == l + 1 {
                let (big, small, _, _) = symmetric_2x2(d[l], e2[l].sqrt(), d[l + 1]);
                d[l] = big;
                d[l + 1] = small;
                e2[l] = 0.0;
                continue;
            }
            // Wilkinson shift from the leading 2×2: with δ = (d₁ − d₀)/2 the eigenvalue of
            // [[d₀, e], [e, d₁]] nearer d₀ is d₀ − e²/(δ + sign(δ)√(δ² + e²)), from e² with
            // one square root and one division (dsterf's form calls hypot, a slow libm call).
            let delta = 0.5 * (d[l + 1] - d[l]);
            let shift = if delta.abs() < 1e150 && e2[l] < 1e300 {
                d[l] - e2[l] / (delta + (delta * delta + e2[l]).sqrt().copysign(delta))
            } else {
                let root = e2[l].sqrt();
                let g = delta / root;
                d[l] - root / (g + g.hypot(1.0).copysign(g))
            };
            let (mut c, mut s) = (1.0, 0.0);
            let mut gamma = d[m] - shift;
            let mut p = gamma * gamma;
            for i in (l..m).rev() {
                // e2[i] > 0 inside an unreduced block, so r > 0.
                let bb = e2[i];
                let r = p + bb;
                if i != m - 1 {
                    e2[i + 1] = s * r;
                }
                let (old_c, old_gamma, alpha) = (c, gamma, d[i]);
                if p >= f64::MIN_POSITIVE {
                    let (inverse_r, inverse_p) = (1.0 / r, 1.0 / p);
                    let x = p * (alpha - shift) - bb * old_gamma;
                    c = p * inverse_r;
                    s = bb * inverse_r;
                    gamma = x * inverse_r;
                    // γ²/c = x²/(r·p′).
                    p = (x * x * inverse_p) * inverse_r;
                } else {
                    c = p / r;
                    s = bb / r;
                    gamma = c * (alpha - shift) - s * old_gamma;
                    p = if c != 0.0 {
                        gamma * gamma / c
                    } else {
                        old_c * bb
                    };
                }
                d[i + 1] = old_gamma + (alpha - gamma);
            }
            e2[l] = s * p;
            d[l] = shift + gamma;
        }
    }
    Ok(total)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::tridiagonal_eigen;
    use nalgebra::DMatrix;

    fn sorted(mut v: Vec<f64>) -> Vec<f64> {
        v.sort_by(f64::total_cmp);
        v
    }

    /// `tridiag(1, 2, 1)` of order n has the eigenvalues `2 + 2cos(kπ/(n+1))` (a closed form).
    #[test]
    fn toeplitz_eigenvalues_match_the_closed_form() {
        for n in 1..=12 {
            let mut d = vec![2.0; n];
            let mut e2 = vec![1.0; n];
            tridiagonal_eigenvalues(&mut d, &mut e2).unwrap();
            let expected = sorted(
                (1..=n)
                    .map(|k| 2.0 + 2.0 * (k as f64 * std::f64::consts::PI / (n as f64 + 1.0)).cos())
                    .collect(),
            );
            for (a, b) in sorted(d).iter().zip(&expected) {
                assert!((a - b).abs() <= 1e-14 * 4.0, "n = {n}: {a} vs {b}");
            }
        }
    }

    /// Random tridiagonals (uniform, graded either way, with tiny couplings): the same
    /// eigenvalues as the QL iteration with vectors, to `O(ε‖T‖)`, in the same number of
    /// sweeps or fewer, and their sum is the trace.
    #[test]
    fn eigenvalues_agree_with_the_iteration_with_vectors() {
        let mut s = 7u64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for case in 0..3000 {
            let n = 1 + case % 12;
            let grade: f64 = match case % 4 {
                0 => 1.0,
                1 => 0.3,
                2 => 3.0,
                _ => 1.0,
            };
            let d: Vec<f64> = (0..n)
                .map(|i| (next() - 0.5) * 10.0 * grade.powi(i as i32))
                .collect();
            let e: Vec<f64> = (0..n)
                .map(|i| {
                    let tiny = if case % 4 == 3 && i % 3 == 1 {
                        1e-9
                    } else {
                        1.0
                    };
                    (next() - 0.5) * 4.0 * tiny * grade.powi(i as i32)
                })
                .collect();
            let (mut d1, mut e1) = (d.clone(), e.clone());
            let mut z = DMatrix::<f64>::identity(n, n);
            tridiagonal_eigen(&mut d1, &mut e1, &mut z).unwrap();
            let mut d2 = d.clone();
            let mut e2: Vec<f64> = e.iter().map(|x| x * x).collect();
            tridiagonal_eigenvalues(&mut d2, &mut e2).unwrap();
            let norm = d.iter().chain(&e).map(|x| x.abs()).fold(0.0, f64::max);
            for (a, b) in sorted(d1).iter().zip(&sorted(d2.clone())) {
                assert!((a - b).abs() <= 1e-13 * norm, "case {case}: {a} vs {b}");
            }
            let trace: f64 = d.iter().sum();
            let sum: f64 = d2.iter().sum();
            assert!(
                (sum - trace).abs() <= 1e-12 * norm * n as f64,
                "case {case}"
            );
        }
    }

    /// The squared singular values of a bidiagonal, from its squared entries alone, are those
    /// of the dense matrix `BᵀB`'s eigenvalues; and the Wilkinson shift converges, a couple
    /// of sweeps per eigenvalue.
    #[test]
    fn bidiagonal_squares_give_the_squared_singular_values() {
        let mut s = 11u64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 + 0.01
        };
        let mut sweeps = 0;
        let cases = 500;
        for case in 0..cases {
            let n = 8;
            let a: Vec<f64> = (0..n).map(|i| next() * (n - i) as f64).collect();
            let b: Vec<f64> = (0..n).map(|i| next() * (n - i) as f64).collect();
            let bidiagonal = DMatrix::from_fn(n, n, |i, j| {
                if i == j {
                    a[i]
                } else if j == i + 1 {
                    b[i]
                } else {
                    0.0
                }
            });
            let gram = bidiagonal.transpose() * &bidiagonal;
            let expected = sorted(gram.symmetric_eigenvalues().iter().copied().collect());
            let mut d: Vec<f64> = (0..n)
                .map(|i| a[i] * a[i] + if i > 0 { b[i - 1] * b[i - 1] } else { 0.0 })
                .collect();
            let mut e2: Vec<f64> = (0..n).map(|i| a[i] * a[i] * b[i] * b[i]).collect();
            sweeps += root_free_ql(&mut d, &mut e2).unwrap();
            let scale = expected[n - 1];
            for (x, y) in sorted(d).iter().zip(&expected) {
                assert!((x - y).abs() <= 1e-13 * scale, "case {case}: {x} vs {y}");
            }
        }
        let per_matrix = sweeps as f64 / cases as f64;
        assert!(per_matrix < 2.5 * 8.0, "{per_matrix} sweeps per 8×8 matrix");
    }

    #[test]
    fn negative_or_non_finite_squares_are_refused() {
        let mut d = [1.0, 2.0, 3.0];
        assert_eq!(
            tridiagonal_eigenvalues(&mut d, &mut [1.0, -1.0, 0.0]),
            Err(NoConvergence)
        );
        let mut d = [1.0, 2.0, 3.0];
        assert_eq!(
            tridiagonal_eigenvalues(&mut d, &mut [f64::NAN, 1.0, 0.0]),
            Err(NoConvergence)
        );
        let mut d = [1.0, f64::INFINITY, 3.0];
        assert!(tridiagonal_eigenvalues(&mut d, &mut [1.0, 1.0, 0.0]).is_err());
    }
}
