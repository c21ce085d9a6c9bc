//! Linear algebra the slot loop needs and no crate does cheaply enough: the eigenproblem of a
//! real symmetric tridiagonal matrix, the second half of every eigendecomposition here, and
//! products with the model's sparse matrices.
//!
//! ```text
//! A = Q T Qᴴ,   A Hermitian, T real symmetric tridiagonal, Q unitary (Householder)
//! T = Z Λ Zᵀ,   T = tridiag(e, d, e),   Z orthogonal (accumulated rotations)
//! A x,  A Σ Aᵀ + Q,  ⟨W, Σ⟩ = Σᵢⱼ Wᵢⱼ Σᵢⱼ   with A, W stored as their non-zero entries
//! ```
//!
//! The implicit QL iteration with Wilkinson shifts (EISPACK `tql2`; Numerical Recipes
//! `tqli`): each sweep chases a bulge from the bottom of the unreduced block to its top with
//! plane rotations, applied to columns of `Z`, which nalgebra stores contiguously. The
//! dense solvers would first re-reduce `T` (already tridiagonal) and rotate rows.

use crate::channel::C64;
use crate::plant::{STATE_DIM, StateMatrix, StateVector};
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector, U1};

/// Sweeps per eigenvalue before giving up (a handful suffice: convergence is cubic).
const MAX_SWEEPS: usize = 60;

/// The tridiagonal iteration did not converge (a non-finite input, for instance).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NoConvergence;

/// Reduces the Hermitian matrix `a` to real symmetric tridiagonal form `A = Q T Qᴴ` by
/// Householder reflections (LAPACK `zhetd2` with `zungtr`), writing the diagonal of `T`
/// into `d`, its off-diagonal into `e[..n−1]`, and returning `Q`.
///
/// Each reflection `H = I − τvvᴴ` makes a column's sub-diagonal entry real (`β`) and zeroes
/// the entries below it; `A₂₂ ← HᴴA₂₂H` is the Hermitian rank-2 update `A₂₂ − uvᴴ − vuᴴ`
/// with `u = τA₂₂v − ½|τ|²(vᴴA₂₂v)v`. The last sub-diagonal entry is made real by a phase
/// on the last column of `Q`.
pub fn hermitian_tridiagonal<D: Dim>(
    mut a: OMatrix<C64, D, D>,
    d: &mut [f64],
    e: &mut [f64],
) -> OMatrix<C64, D, D>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let (dim, _) = a.shape_generic();
    let n = dim.value();
    assert!(
        d.len() == n && e.len() >= n.saturating_sub(1),
        "dimensions of a, d and e must agree"
    );
    let zero = C64::new(0.0, 0.0);
    let mut q = OMatrix::<C64, D, D>::identity_generic(dim, dim);
    let mut v = OVector::<C64, D>::from_element_generic(dim, U1, zero);
    let mut u = OVector::<C64, D>::from_element_generic(dim, U1, zero);
    for k in 0..n.saturating_sub(2) {
        let m0 = k + 1;
        let alpha = a[(m0, k)];
        let sigma: f64 = (m0 + 1..n).map(|i| a[(i, k)].norm_sqr()).sum();
        if sigma == 0.0 && alpha.im == 0.0 {
            e[k] = alpha.re;
            continue;
        }
        let norm = (alpha.norm_sqr() + sigma).sqrt();
        let beta = if alpha.re >= 0.0 { -norm } else { norm };
        let tau = (C64::new(beta, 0.0) - alpha) / beta;
        let scale = C64::new(1.0, 0.0) / (alpha - beta);
        v[m0] = C64::new(1.0, 0.0);
        for i in m0 + 1..n {
            v[i] = a[(i, k)] * scale;
        }
        // u = A₂₂ v, then u ← τu − ½|τ|²(vᴴA₂₂v) v.
        for i in m0..n {
            u[i] = (m0..n).map(|j| a[(i, j)] * v[j]).sum();
        }
        let vav: f64 = (m0..n).map(|i| (v[i].conj() * u[i]).re).sum();
        let shift = 0.5 * tau.norm_sqr() * vav;
        for i in m0..n {
            u[i] = tau * u[i] - v[i] * shift;
        }
        for j in m0..n {
            let (uj, vj) = (u[j].conj(), v[j].conj());
            for i in m0..n {
                a[(i, j)] -= u[i] * vj + v[i] * uj;
            }
        }
        e[k] = beta;
        // Q ← Q H.
        for r in 0..n {
            let s: C64 = (m0..n).map(|j| q[(r, j)] * v[j]).sum::<C64>() * tau;
            for j in m0..n {
                q[(r, j)] -= s * v[j].conj();
            }
        }
    }
    if n >= 2 {
        // A unit phase on the last basis vector makes the last sub-diagonal entry real.
        let last = a[(n - 1, n - 2)];
        let modulus = last.norm();
        if modulus > 0.0 {
            let phase = last / modulus;
            for r in 0..n {
                q[(r, n - 1)] *= phase;
            }
        }
        e[n - 2] = modulus;
    }
    for (i, di) in d.iter_mut().enumerate() {
        *di = a[(i, i)].re;
    }
    q
}

/// Diagonalises the symmetric tridiagonal matrix with diagonal `d` and off-diagonal `e`
/// (`e[i]` couples `i` and `i + 1`; `e.len() == d.len()`, its last entry is scratch) in
/// place: on return `d` holds the eigenvalues (unsorted) and `z`, which must enter as the
/// identity or as an orthogonal basis to rotate, holds the eigenvectors in its columns.
pub fn tridiagonal_eigen<R: Dim, C: Dim>(
    d: &mut [f64],
    e: &mut [f64],
    z: &mut OMatrix<f64, R, C>,
) -> Result<(), NoConvergence>
where
    DefaultAllocator: Allocator<R, C>,
{
    let n = d.len();
    assert!(
        e.len() == n && z.ncols() == n,
        "dimensions of d, e and z must agree"
    );
    if n == 0 {
        return Ok(());
    }
    e[n - 1] = 0.0;
    for l in 0..n {
        let mut sweeps = 0;
        loop {
            // The first negligible off-diagonal at or below l splits off the block l..=m.
            let mut m = l;
            while m + 1 < n {
                let scale = d[m].abs() + d[m + 1].abs();
                if e[m].abs() <= f64::EPSILON * scale {
                    break;
                }
                m += 1;
            }
            if m == l {
                break;
            }
            sweeps += 1;
            if sweeps > MAX_SWEEPS || !d[l].is_finite() || !e[l].is_finite() {
                return Err(NoConvergence);
            }
            // Wilkinson shift from the leading 2×2 of the block.
            let mut g = (d[l + 1] - d[l]) / (2.0 * e[l]);
            let mut r = hypot(g, 1.0);
            g = d[m] - d[l] + e[l] / (g + r.copysign(g));
            let (mut s, mut c, mut p) = (1.0, 1.0, 0.0);
            let mut deflated = false;
            for i in (l..m).rev() {
                let f = s * e[i];
                let b = c * e[i];
                r = hypot(f, g);
                e[i + 1] = r;
                if r == 0.0 {
                    // Underflow split the block: restart with the smaller one.
                    d[i + 1] -= p;
                    e[m] = 0.0;
                    deflated = true;
                    break;
                }
                // Two divisions, not one reciprocal: 1/r overflows for subnormal r.
                s = f / r;
                c = g / r;
                g = d[i + 1] - p;
                r = (d[i] - g) * s + 2.0 * c * b;
                p = s * r;
                d[i + 1] = g + p;
                g = c * r - b;
                rotate_columns(z, i, c, s);
            }
            if deflated {
                continue;
            }
            d[l] -= p;
            e[l] = g;
            e[m] = 0.0;
        }
    }
    Ok(())
}

/// `(zᵢ, zᵢ₊₁) ← (c·zᵢ − s·zᵢ₊₁, s·zᵢ + c·zᵢ₊₁)` on columns i and i + 1.
#[inline(always)]
fn rotate_columns<R: Dim, C: Dim>(z: &mut OMatrix<f64, R, C>, i: usize, c: f64, s: f64)
where
    DefaultAllocator: Allocator<R, C>,
{
    let rows = z.nrows();
    let data = z.as_mut_slice();
    let (left, right) = data.split_at_mut((i + 1) * rows);
    let zi = &mut left[i * rows..];
    let zj = &mut right[..rows];
    for (a, b) in zi.iter_mut().zip(zj.iter_mut()) {
        let f = *b;
        *b = s * *a + c * f;
        *a = c * *a - s * f;
    }
}

/// `√(a² + b²)` without the cost of libm's `hypot` when no overflow or underflow threatens.
#[inline(always)]
fn hypot(a: f64, b: f64) -> f64 {
    let m = a.abs().max(b.abs());
    if m < 1e150 && m > 1e-150 {
        (a * a + b * b).sqrt()
    } else {
        a.hypot(b)
    }
}

/// An n×n matrix as its non-zero entries (column by column), for the model's matrices: the
/// UAV's dynamics have 20 non-zeros of 64, its Lyapunov and noise weights are diagonal, so
/// products with them cost a fraction of the dense ones. Exact for any matrix: a dense one
/// simply has 64 entries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SparseMatrix {
    entries: [(u8, u8, f64); STATE_DIM * STATE_DIM],
    len: usize,
}

impl SparseMatrix {
    /// The non-zero entries of `m`.
    pub fn new(m: &StateMatrix) -> Self {
        let mut entries = [(0, 0, 0.0); STATE_DIM * STATE_DIM];
        let mut len = 0;
        for j in 0..STATE_DIM {
            for i in 0..STATE_DIM {
                if m[(i, j)] != 0.0 {
                    entries[len] = (i as u8, j as u8, m[(i, j)]);
                    len += 1;
                }
            }
        }
        Self { entries, len }
    }

    fn entries(&self) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
        self.entries[..self.len]
            .iter()
            .map(|&(i, j, v)| (i as usize, j as usize, v))
    }

    /// Number of non-zero entries.
    pub fn non_zeros(&self) -> usize {
        self.len
    }

    /// `M x`.
    pub fn mul_vector(&self, x: &StateVector) -> StateVector {
        let mut y = StateVector::zeros();
        for (i, j, v) in self.entries() {
            y[i] += v * x[j];
        }
        y
    }

    /// `xᵀ M x`.
    pub fn quadratic_form(&self, x: &StateVector) -> f64 {
        self.entries().map(|(i, j, v)| x[i] * v * x[j]).sum()
    }

    /// `⟨M, S⟩ = Σᵢⱼ Mᵢⱼ Sᵢⱼ = tr(MᵀS)`.
    pub fn frobenius_dot(&self, s: &StateMatrix) -> f64 {
        self.entries().map(|(i, j, v)| v * s[(i, j)]).sum()
    }

    /// `M S Mᵀ + N` for symmetric `S` and `N`, exactly symmetric: `U = S Mᵀ` column by
    /// column (each non-zero `Mⱼₖ` adds `Mⱼₖ·S[:, k]` to `U[:, j]`), then the lower triangle of
    /// `M U = Uᵀ Mᵀ` the same way on `Uᵀ`, mirrored to the upper one. Both passes move
    /// contiguous columns, and the symmetry halves the second.
    pub fn symmetric_congruence(&self, s: &StateMatrix, n_add: &StateMatrix) -> StateMatrix {
        let n = STATE_DIM;
        let mut u = StateMatrix::zeros();
        {
            let (src, dst) = (s.as_slice(), u.as_mut_slice());
            for (j, k, v) in self.entries() {
                for r in 0..n {
                    dst[j * n + r] += v * src[k * n + r];
                }
            }
        }
        let ut = u.transpose();
        let mut out = StateMatrix::zeros();
        {
            let (src, dst) = (ut.as_slice(), out.as_mut_slice());
            for (j, k, v) in self.entries() {
                // Rows j..n of column j: the lower triangle.
                for r in j..n {
                    dst[j * n + r] += v * src[k * n + r];
                }
            }
        }
        for j in 0..n {
            for r in j..n {
                let value = out[(r, j)] + 0.5 * (n_add[(r, j)] + n_add[(j, r)]);
                out[(r, j)] = value;
                out[(j, r)] = value;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;
    use proptest::prelude::*;

    fn dense(d: &[f64], e: &[f64]) -> DMatrix<f64> {
        let n = d.len();
        DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                d[i]
            } else if i + 1 == j {
                e[i]
            } else if j + 1 == i {
                e[j]
            } else {
                0.0
            }
        })
    }

    /// Against nalgebra's dense solver and the defining identities: `Z Λ Zᵀ = T`, `ZᵀZ = I`,
    /// the same eigenvalues, on random, graded, split and degenerate tridiagonals.
    fn check(d0: &[f64], e0: &[f64]) -> Result<(), TestCaseError> {
        let n = d0.len();
        let t = dense(d0, e0);
        let norm = t.norm().max(f64::MIN_POSITIVE);
        let (mut d, mut e) = (d0.to_vec(), e0.to_vec());
        e.push(0.0);
        let mut z = DMatrix::identity(n, n);
        tridiagonal_eigen(&mut d, &mut e, &mut z)
            .map_err(|_| TestCaseError::fail("no convergence"))?;
        let reconstructed =
            &z * DMatrix::from_diagonal(&nalgebra::DVector::from_vec(d.clone())) * z.transpose();
        prop_assert!((reconstructed - &t).norm() <= 1e-13 * norm * n as f64);
        prop_assert!((z.transpose() * &z - DMatrix::identity(n, n)).norm() <= 1e-13 * n as f64);
        let mut ours = d.clone();
        ours.sort_by(f64::total_cmp);
        let mut reference: Vec<f64> = t.clone().symmetric_eigenvalues().iter().copied().collect();
        reference.sort_by(f64::total_cmp);
        for (a, b) in ours.iter().zip(&reference) {
            prop_assert!((a - b).abs() <= 1e-12 * norm, "{a} vs {b}");
        }
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        #[test]
        fn random_tridiagonals(d in prop::collection::vec(-10.0f64..10.0, 1..17), e in prop::collection::vec(-10.0f64..10.0, 16)) {
            let n = d.len();
            check(&d, &e[..n - 1])?;
        }

        #[test]
        fn graded_split_and_degenerate(n in 1usize..17, seed in any::<u64>(), kind in 0u8..4) {
            let mut s = seed | 1;
            let mut next = || { s ^= s << 13; s ^= s >> 7; s ^= s << 17; (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5 };
            let (d, e): (Vec<f64>, Vec<f64>) = match kind {
                // Graded: entries spanning 20 orders of magnitude, as covariances do.
                0 => ((0..n).map(|i| 10f64.powi(10 - (20 * i / n.max(1)) as i32) * (1.0 + next())).collect(),
                      (0..n.saturating_sub(1)).map(|i| 10f64.powi(9 - (20 * i / n.max(1)) as i32) * next()).collect()),
                // Split: some off-diagonal entries exactly zero.
                1 => ((0..n).map(|_| next()).collect(), (0..n.saturating_sub(1)).map(|i| if i % 3 == 1 { 0.0 } else { next() }).collect()),
                // Degenerate: equal diagonal, zero coupling between two copies.
                2 => ((0..n).map(|i| (i % 2) as f64).collect(), (0..n.saturating_sub(1)).map(|i| if i % 2 == 0 { 0.0 } else { 1e-9 }).collect()),
                // All zero.
                _ => (vec![0.0; n], vec![0.0; n.saturating_sub(1)]),
            };
            check(&d, &e)?;
        }
    }

    #[test]
    fn known_spectrum() {
        // The path graph's Laplacian-like tridiag(1, 2, 1) of size n has eigenvalues
        // 2 + 2cos(kπ/(n+1)), k = 1..n.
        let n = 8;
        let (mut d, mut e) = (vec![2.0; n], vec![1.0; n]);
        let mut z = DMatrix::identity(n, n);
        tridiagonal_eigen(&mut d, &mut e, &mut z).unwrap();
        d.sort_by(f64::total_cmp);
        let mut expected: Vec<f64> = (1..=n)
            .map(|k| 2.0 + 2.0 * (k as f64 * std::f64::consts::PI / (n + 1) as f64).cos())
            .collect();
        expected.sort_by(f64::total_cmp);
        for (a, b) in d.iter().zip(&expected) {
            assert!((a - b).abs() < 1e-14);
        }
    }

    #[test]
    fn non_finite_input_is_an_error() {
        let (mut d, mut e) = (vec![1.0, f64::NAN, 2.0], vec![1.0, 1.0, 0.0]);
        let mut z = DMatrix::identity(3, 3);
        assert_eq!(
            tridiagonal_eigen(&mut d, &mut e, &mut z),
            Err(NoConvergence)
        );
    }

    fn lcg(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed | 1;
        move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    /// Sparse products equal the dense ones, for sparse and for dense matrices.
    #[test]
    fn sparse_products_equal_dense_ones() {
        let mut next = lcg(17);
        let model = crate::model::Model::paper();
        let dense_random = StateMatrix::from_fn(|_, _| next());
        for m in [
            model.a,
            model.closed_loop,
            model.observed_weight,
            dense_random,
            StateMatrix::zeros(),
        ] {
            let sparse = SparseMatrix::new(&m);
            let x = StateVector::from_fn(|_, _| next());
            let l = StateMatrix::from_fn(|_, _| next());
            let s = l * l.transpose();
            assert!((sparse.mul_vector(&x) - m * x).norm() <= 1e-14 * (1.0 + (m * x).norm()));
            assert!(
                (sparse.quadratic_form(&x) - x.dot(&(m * x))).abs() <= 1e-13 * (1.0 + m.norm())
            );
            assert!(
                (sparse.frobenius_dot(&s) - m.component_mul(&s).sum()).abs()
                    <= 1e-13 * (1.0 + m.norm() * s.norm())
            );
            let expected = m * s * m.transpose();
            let q = l.transpose() * l;
            let symmetric = sparse.symmetric_congruence(&s, &q);
            assert_eq!(symmetric, symmetric.transpose());
            assert!(
                (symmetric - (expected + q)).norm() <= 1e-13 * (1.0 + expected.norm() + q.norm())
            );
        }
        assert_eq!(SparseMatrix::new(&model.a).non_zeros(), 20);
    }

    /// `A = Q T Qᴴ` with `Q` unitary and `T` the returned real tridiagonal, for random
    /// Hermitian matrices of every size up to 12, rank-deficient Gram matrices, and
    /// matrices that are already real or already tridiagonal.
    #[test]
    fn hermitian_tridiagonalisation_reconstructs() {
        let mut next = lcg(23);
        for case in 0..600 {
            let n = 1 + case % 12;
            let rank = 1 + (case / 12) % n;
            let b = DMatrix::from_fn(rank, n, |_, _| {
                C64::new(next(), if case % 5 == 0 { 0.0 } else { next() })
            });
            let mut a = b.adjoint() * &b;
            if case % 7 == 0 {
                a = DMatrix::from_fn(n, n, |i, j| {
                    if i.abs_diff(j) <= 1 {
                        a[(i, j)]
                    } else {
                        C64::new(0.0, 0.0)
                    }
                });
            }
            let (mut d, mut e) = (vec![0.0; n], vec![0.0; n]);
            let q = hermitian_tridiagonal(a.clone(), &mut d, &mut e);
            let t = dense(&d, &e[..n - 1]).map(|x| C64::new(x, 0.0));
            let scale = a.norm().max(1e-300);
            assert!(
                (&q * t * q.adjoint() - &a).norm() <= 1e-13 * scale * n as f64,
                "case {case}"
            );
            assert!(
                (q.adjoint() * &q - DMatrix::identity(n, n)).norm() <= 1e-13 * n as f64,
                "case {case}"
            );
        }
    }
}
