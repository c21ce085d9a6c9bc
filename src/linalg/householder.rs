//! The Householder reductions to tridiagonal form: Hermitian for the channel's Gram matrix,
//! real symmetric for the covariance blocks — the first half of every eigendecomposition
//! here.
//!
//! ```text
//! A = Q T Qᴴ,   A Hermitian (or real symmetric), T real symmetric tridiagonal, Q Householder
//! ```

use super::C64;
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector, SMatrix, U1};

/// The unitary `Q` of a Hermitian tridiagonalisation `A = Q T Qᴴ`, kept as its Householder
/// reflections `Hₖ = I − τₖvₖvₖᴴ` and a final phase, `Q = H₀H₁⋯H_{n−3}·diag(1, …, 1, φ)`
/// (LAPACK's compact form): applying `Q` to the few vectors that need it costs less than
/// forming it.
#[derive(Debug, Clone)]
pub struct HouseholderQ<D: Dim>
where
    DefaultAllocator: Allocator<D, D>,
{
    /// Column k below its sub-diagonal holds `vₖ` without its leading 1; `(k, k+1)` holds `τₖ`.
    reflectors: OMatrix<C64, D, D>,
    phase: C64,
}

impl<D: Dim> HouseholderQ<D>
where
    DefaultAllocator: Allocator<D, D>,
{
    /// `Q = I`, the reduction of a matrix that is diagonal already (no reflection, phase 1).
    pub fn identity(dim: D) -> Self {
        Self {
            reflectors: OMatrix::from_element_generic(dim, dim, C64::new(0.0, 0.0)),
            phase: C64::new(1.0, 0.0),
        }
    }

    /// `X ← Q X` for the columns of `x`, stored one after another (`n` entries each).
    pub fn apply(&self, x: &mut [C64]) {
        let n = self.reflectors.nrows();
        if n == 0 {
            return;
        }
        assert!(x.len().is_multiple_of(n), "columns must have n entries");
        let data = self.reflectors.as_slice();
        for column in x.chunks_exact_mut(n) {
            column[n - 1] *= self.phase;
        }
        // Innermost reflection first: Q x = H₀(H₁(⋯(H_{n−3} D x))). The columns are
        // independent, so each reflection visits all of them before the next one.
        for k in (0..n.saturating_sub(2)).rev() {
            let tau = data[(k + 1) * n + k];
            if tau == C64::new(0.0, 0.0) {
                continue;
            }
            let m0 = k + 1;
            let tail = &data[k * n + m0 + 1..(k + 1) * n];
            for column in x.chunks_exact_mut(n) {
                // s = τ vᴴx, then x ← x − s v, with v = (1, tail).
                let (head, rest) = column[m0..].split_first_mut().expect("m0 < n");
                let mut dot = *head;
                for (vi, xi) in tail.iter().zip(rest.iter()) {
                    dot += vi.conj() * xi;
                }
                let s = tau * dot;
                *head -= s;
                for (vi, xi) in tail.iter().zip(rest.iter_mut()) {
                    *xi -= s * vi;
                }
            }
        }
    }

    /// `Q` itself (for tests and diagnostics; the slot loop only applies it).
    pub fn matrix(&self) -> OMatrix<C64, D, D> {
        let (dim, _) = self.reflectors.shape_generic();
        let mut q = OMatrix::<C64, D, D>::identity_generic(dim, dim);
        self.apply(q.as_mut_slice());
        q
    }
}

/// Reduces the Hermitian matrix `a`, of which only the lower triangle is read, to real
/// symmetric tridiagonal form `A = Q T Qᴴ` by Householder reflections (LAPACK `zhetd2`,
/// lower), writing the diagonal of `T` into `d`, its off-diagonal into `e[..n−1]`, and
/// returning `Q` in compact form.
///
/// Each reflection `H = I − τvvᴴ` makes a column's sub-diagonal entry real (`β`) and zeroes
/// the entries below it; `A₂₂ ← HᴴA₂₂H` is the Hermitian rank-2 update `A₂₂ − uvᴴ − vuᴴ`
/// with `u = τA₂₂v − ½|τ|²(vᴴA₂₂v)v`, done on the lower triangle only, which halves it. The
/// last sub-diagonal entry is made real by a phase on the last column of `Q`.
pub fn hermitian_tridiagonal<D: Dim>(
    mut a: OMatrix<C64, D, D>,
    d: &mut [f64],
    e: &mut [f64],
) -> HouseholderQ<D>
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
    let mut v = OVector::<C64, D>::from_element_generic(dim, U1, zero);
    let mut u = OVector::<C64, D>::from_element_generic(dim, U1, zero);
    let (v, u) = (v.as_mut_slice(), u.as_mut_slice());
    let data = a.as_mut_slice();
    for k in 0..n.saturating_sub(2) {
        let m0 = k + 1;
        let alpha = data[k * n + m0];
        let below = &data[k * n + m0 + 1..(k + 1) * n];
        let sigma: f64 = below.iter().map(|x| x.norm_sqr()).sum();
        if sigma == 0.0 && alpha.im == 0.0 {
            // Already reduced: H = I, recorded as τ = 0.
            e[k] = alpha.re;
            data[(k + 1) * n + k] = zero;
            continue;
        }
        let norm = (alpha.norm_sqr() + sigma).sqrt();
        let beta = if alpha.re >= 0.0 { -norm } else { norm };
        let tau = (C64::new(beta, 0.0) - alpha) / beta;
        let scale = C64::new(1.0, 0.0) / (alpha - beta);
        v[m0] = C64::new(1.0, 0.0);
        for (vi, x) in v[m0 + 1..]
            .iter_mut()
            .zip(&mut data[k * n + m0 + 1..(k + 1) * n])
        {
            *vi = *x * scale;
            // The reflection is kept where the zeroed entries were.
            *x = *vi;
        }
        data[(k + 1) * n + k] = tau;
        // u = A₂₂ v from the lower triangle, entry by entry so that each sums in a register:
        // uᵢ = Σ_{j<i} Aᵢⱼvⱼ (row i, left of the diagonal) + Aᵢᵢvᵢ + Σ_{j>i} conj(Aⱼᵢ)vⱼ
        // (column i, below it).
        for i in m0..n {
            let mut sum = v[i] * data[i * n + i].re;
            for j in m0..i {
                sum += data[j * n + i] * v[j];
            }
            for (aji, vj) in data[i * n + i + 1..(i + 1) * n].iter().zip(&v[i + 1..]) {
                sum += aji.conj() * vj;
            }
            u[i] = sum;
        }
        let vav: f64 = (m0..n).map(|i| (v[i].conj() * u[i]).re).sum();
        let shift = 0.5 * tau.norm_sqr() * vav;
        for i in m0..n {
            u[i] = tau * u[i] - v[i] * shift;
        }
        for j in m0..n {
            let (uj, vj) = (u[j].conj(), v[j].conj());
            let column = &mut data[j * n + j..(j + 1) * n];
            for ((aij, ui), vi) in column.iter_mut().zip(&u[j..]).zip(&v[j..]) {
                *aij -= ui * vj + vi * uj;
            }
        }
        e[k] = beta;
    }
    let mut phase = C64::new(1.0, 0.0);
    if n >= 2 {
        // A unit phase on the last basis vector makes the last sub-diagonal entry real.
        let last = data[(n - 2) * n + n - 1];
        let modulus = last.norm();
        if modulus > 0.0 {
            phase = last / modulus;
        }
        e[n - 2] = modulus;
    }
    for (i, di) in d.iter_mut().enumerate() {
        *di = data[i * n + i].re;
    }
    HouseholderQ {
        reflectors: a,
        phase,
    }
}

/// Reduces the real symmetric `N×N` matrix `a`, of which only the lower triangle is read,
/// to tridiagonal form `A = Q T Qᵀ` by Householder reflections (LAPACK `dsytd2`, lower,
/// with `dorgtr`), returning `Q` explicitly (the eigenvalue iteration rotates it into the
/// eigenvectors) and writing `T`'s diagonal into `d` and off-diagonal into `e[..N−1]`: the
/// real counterpart of [`hermitian_tridiagonal`], for the covariance blocks, fixed-size so
/// that a 4×4 block's two reflections unroll.
pub fn symmetric_tridiagonal<const N: usize>(
    mut a: SMatrix<f64, N, N>,
    d: &mut [f64],
    e: &mut [f64],
) -> SMatrix<f64, N, N> {
    assert!(
        d.len() == N && e.len() >= N.saturating_sub(1),
        "dimensions of a, d and e must agree"
    );
    let mut taus = [0.0; N];
    let mut v = [0.0; N];
    let mut u = [0.0; N];
    for k in 0..N.saturating_sub(2) {
        let m0 = k + 1;
        let alpha = a[(m0, k)];
        let sigma: f64 = (m0 + 1..N).map(|i| a[(i, k)] * a[(i, k)]).sum();
        if sigma == 0.0 {
            // Already reduced: H = I, recorded as τ = 0.
            e[k] = alpha;
            continue;
        }
        let norm = (alpha * alpha + sigma).sqrt();
        let beta = if alpha >= 0.0 { -norm } else { norm };
        let tau = (beta - alpha) / beta;
        let scale = 1.0 / (alpha - beta);
        v[m0] = 1.0;
        for i in m0 + 1..N {
            v[i] = a[(i, k)] * scale;
            // The reflection is kept where the zeroed entries were.
            a[(i, k)] = v[i];
        }
        taus[k] = tau;
        // u = A₂₂ v from the lower triangle, then u ← τu − ½τ²(vᵀA₂₂v)v.
        u[m0..].fill(0.0);
        for j in m0..N {
            let mut dot = a[(j, j)] * v[j];
            for i in j + 1..N {
                u[i] += a[(i, j)] * v[j];
                dot += a[(i, j)] * v[i];
            }
            u[j] += dot;
        }
        let vav: f64 = (m0..N).map(|i| v[i] * u[i]).sum();
        let shift = 0.5 * tau * tau * vav;
        for i in m0..N {
            u[i] = tau * u[i] - shift * v[i];
        }
        // A₂₂ ← A₂₂ − uvᵀ − vuᵀ on the lower triangle.
        for j in m0..N {
            for i in j..N {
                a[(i, j)] -= u[i] * v[j] + v[i] * u[j];
            }
        }
        e[k] = beta;
    }
    if N >= 2 {
        e[N - 2] = a[(N - 1, N - 2)];
    }
    for (i, di) in d.iter_mut().enumerate() {
        *di = a[(i, i)];
    }
    // Q = H₀H₁⋯H_{N−3}, accumulated from the innermost reflection outwards; H_k acts on
    // rows and columns k+1.. only, so each step touches the trailing block alone.
    let mut q = SMatrix::<f64, N, N>::identity();
    for k in (0..N.saturating_sub(2)).rev() {
        let tau = taus[k];
        if tau == 0.0 {
            continue;
        }
        let m0 = k + 1;
        for c in m0..N {
            let mut dot = q[(m0, c)];
            for i in m0 + 1..N {
                dot += a[(i, k)] * q[(i, c)];
            }
            let s = tau * dot;
            q[(m0, c)] -= s;
            for i in m0 + 1..N {
                q[(i, c)] -= s * a[(i, k)];
            }
        }
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::test_matrices::{dense, lcg};
    use nalgebra::DMatrix;

    /// `A = Q T Qᵀ` with `Q` orthogonal and `T` tridiagonal for the real reduction, on
    /// random, graded (covariance-like), rank-deficient and already-tridiagonal symmetric
    /// matrices of sizes 1–8; the upper triangle is never read.
    #[test]
    fn symmetric_tridiagonalisation_reconstructs() {
        fn check<const N: usize>(next: &mut impl FnMut() -> f64, case: usize) {
            let rank = 1 + case % N;
            let b = SMatrix::<f64, N, N>::from_fn(|i, j| {
                if j < rank {
                    next()
                        * 10f64.powi(if case.is_multiple_of(3) {
                            -(i as i32)
                        } else {
                            0
                        })
                } else {
                    0.0
                }
            });
            let mut a = b * b.transpose();
            if case.is_multiple_of(7) {
                a = SMatrix::from_fn(|i, j| if i.abs_diff(j) <= 1 { a[(i, j)] } else { 0.0 });
            }
            let mut garbage = a;
            for j in 1..N {
                for i in 0..j {
                    garbage[(i, j)] = f64::NAN;
                }
            }
            let (mut d, mut e) = ([0.0; N], [0.0; N]);
            let q = symmetric_tridiagonal(garbage, &mut d, &mut e);
            let t = SMatrix::<f64, N, N>::from_column_slice(
                dense(&d, &e[..N.saturating_sub(1)]).as_slice(),
            );
            let scale = a.norm().max(1e-300);
            assert!(
                (q * t * q.transpose() - a).norm() <= 1e-14 * scale * N as f64,
                "case {case}"
            );
            assert!(
                (q.transpose() * q - SMatrix::<f64, N, N>::identity()).norm() <= 1e-14 * N as f64
            );
        }
        let mut next = lcg(37);
        for case in 0..200 {
            check::<1>(&mut next, case);
            check::<2>(&mut next, case);
            check::<3>(&mut next, case);
            check::<4>(&mut next, case);
            check::<5>(&mut next, case);
            check::<6>(&mut next, case);
            check::<7>(&mut next, case);
            check::<8>(&mut next, case);
        }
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
            // Only the lower triangle may be read: garbage above it changes nothing.
            let mut upper_garbage = a.clone();
            for j in 1..n {
                for i in 0..j {
                    upper_garbage[(i, j)] = C64::new(next() * 1e6, f64::NAN);
                }
            }
            let compact = hermitian_tridiagonal(upper_garbage, &mut d, &mut e);
            let q = compact.matrix();
            // Applying Q to a few columns is the product with the formed Q.
            let x = DMatrix::from_fn(n, 1 + case % 3, |_, _| C64::new(next(), next()));
            let mut applied = x.clone();
            compact.apply(applied.as_mut_slice());
            assert!((applied - &q * &x).norm() <= 1e-14 * x.norm() * n as f64);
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
