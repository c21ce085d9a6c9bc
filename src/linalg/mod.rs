//! Linear algebra the slot loop needs and no crate does cheaply enough: the Householder
//! reductions to tridiagonal form (Hermitian for the channel, real for the covariance
//! blocks), the eigenproblem of a real symmetric tridiagonal matrix, the second half of
//! every eigendecomposition here, its eigenvalues alone without square roots
//! ([`tridiagonal_eigenvalues`]; for spectral sampling's small orders all at once,
//! [`spectrum_eigenvalues`]), and products with the model's
//! sparse, block-diagonal matrices.
//!
//! ```text
//! A = Q T Qᴴ,   A Hermitian (or real symmetric), T real symmetric tridiagonal, Q Householder
//! T = Z Λ Zᵀ,   T = tridiag(e, d, e),   Z orthogonal (accumulated rotations)
//! A x,  A Σ Aᵀ + W,  ⟨W, Σ⟩ = Σᵢⱼ Wᵢⱼ Σᵢⱼ   with A, W stored as their non-zero entries
//! ```
//!
//! Matrices this small are bound by latency and memory traffic, not arithmetic: each loop
//! here sums in registers rather than through memory, skips the exact zeros between the
//! UAV's two axis blocks, and keeps chains of dependent operations short.
//!
//! The implicit QL iteration with Wilkinson shifts (EISPACK `tql2`; Numerical Recipes
//! `tqli`): each sweep chases a bulge from the bottom of the unreduced block to its top with
//! plane rotations, applied to columns of `Z`, which nalgebra stores contiguously. The
//! dense solvers would first re-reduce `T` (already tridiagonal) and rotate rows.

mod aberth;
mod complex;
mod root_free;
mod side_by_side;

pub use aberth::spectrum_eigenvalues;
pub use complex::C64;
pub use root_free::tridiagonal_eigenvalues;
pub use side_by_side::tridiagonal_eigen_pair;

use crate::plant::{STATE_DIM, StateMatrix, StateVector};
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector, SMatrix, U1};

/// Sweeps per eigenvalue before giving up (a handful suffice: convergence is cubic).
const MAX_SWEEPS: usize = 60;

/// The tridiagonal iteration did not converge (a non-finite input, for instance).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NoConvergence;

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

/// Diagonalises the symmetric tridiagonal matrix with diagonal `d` and off-diagonal `e`
/// (`e[i]` couples `i` and `i + 1`; `e.len() == d.len()`, its last entry is scratch) in
/// place: on return `d` holds the eigenvalues (unsorted) and `z`, which must enter as the
/// identity or as an orthogonal basis to rotate, holds the eigenvectors in its columns.
///
/// The iteration is latency-bound: each rotation waits on the previous one. It is made to
/// take fewer rotations — a matrix graded large-to-small is reversed first, and 2×2 blocks
/// are finished in closed form, as in LAPACK `dsteqr` (82 → 72 rotations on the channel's
/// 8×8 tridiagonals, 17 → 12 on the covariance blocks) — and each rotation's chain is
/// shortened: its updates are ratios over `x = f² + g²`, so that the next rotation waits on
/// one division rather than on a square root, a division and four products (the square root
/// that forms `c` and `s` runs beside it; 1.61 → 1.27 µs for the 8×8 ones).
pub fn tridiagonal_eigen<R: Dim, C: Dim>(
    d: &mut [f64],
    e: &mut [f64],
    z: &mut OMatrix<f64, R, C>,
) -> Result<(), NoConvergence>
where
    DefaultAllocator: Allocator<R, C>,
{
    ql_iteration(d, e, z).map(|_| ())
}

/// [`tridiagonal_eigen`], returning the number of QL sweeps it took (the closed-form 2×2
/// steps included): the measure of the shift's convergence that its tests check.
#[inline(always)]
pub(crate) fn ql_iteration<R: Dim, C: Dim>(
    d: &mut [f64],
    e: &mut [f64],
    z: &mut OMatrix<f64, R, C>,
) -> Result<usize, NoConvergence>
where
    DefaultAllocator: Allocator<R, C>,
{
    let mut lane = QlLane::new(d, e, z);
    while lane.next_sweep()? {
        while lane.rotate() {}
    }
    Ok(lane.total)
}

/// The implicit QL iteration of [`tridiagonal_eigen`] as a state machine: [`Self::next_sweep`]
/// deflates, finishes 2×2 blocks in closed form and sets up the next sweep's shift;
/// [`Self::rotate`] makes one rotation of it. One lane is the classic loop; two lanes
/// stepped in turn are [`tridiagonal_eigen_pair`].
struct QlLane<'a, R: Dim, C: Dim>
where
    DefaultAllocator: Allocator<R, C>,
{
    d: &'a mut [f64],
    e: &'a mut [f64],
    z: &'a mut OMatrix<f64, R, C>,
    /// The eigenvalue being found, and the sweeps spent on it.
    l: usize,
    sweeps: usize,
    total: usize,
    /// The sweep in progress: the block `l..=m`, the next rotation's index plus one, and
    /// the iteration's running quantities.
    m: usize,
    i: usize,
    s: f64,
    c: f64,
    p: f64,
    g: f64,
}

impl<'a, R: Dim, C: Dim> QlLane<'a, R, C>
where
    DefaultAllocator: Allocator<R, C>,
{
    #[inline(always)]
    fn new(d: &'a mut [f64], e: &'a mut [f64], z: &'a mut OMatrix<f64, R, C>) -> Self {
        let n = d.len();
        assert!(
            e.len() == n && z.ncols() == n,
            "dimensions of d, e and z must agree"
        );
        if n > 0 {
            e[n - 1] = 0.0;
            // QL deflates from the top and converges fastest, and most accurately, when the
            // large entries are at the bottom (LAPACK `dsteqr` picks QL or QR for this
            // reason): a matrix graded the other way, as the covariances and the channel's
            // tridiagonals mostly are, is reversed, `T = P T′ P`, with the basis reversed
            // along, `Q T Qᵀ = (QP) T′ (QP)ᵀ`.
            if d[n - 1].abs() < d[0].abs() {
                d.reverse();
                e[..n - 1].reverse();
                for i in 0..n / 2 {
                    z.swap_columns(i, n - 1 - i);
                }
            }
        }
        Self {
            d,
            e,
            z,
            l: 0,
            sweeps: 0,
            total: 0,
            m: 0,
            i: 0,
            s: 0.0,
            c: 0.0,
            p: 0.0,
            g: 0.0,
        }
    }

    /// Deflates what has converged and sets up the next sweep: `Ok(true)` with a sweep to
    /// rotate, `Ok(false)` once every eigenvalue is found.
    #[inline(always)]
    fn next_sweep(&mut self) -> Result<bool, NoConvergence> {
        let (d, e) = (&mut *self.d, &mut *self.e);
        let n = d.len();
        while self.l < n {
            let l = self.l;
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
                self.l += 1;
                self.sweeps = 0;
                continue;
            }
            self.sweeps += 1;
            self.total += 1;
            if self.sweeps > MAX_SWEEPS || !d[l].is_finite() || !e[l].is_finite() {
                return Err(NoConvergence);
            }
            if m == l + 1 {
                // A 2×2 block is diagonalised in closed form, one rotation instead of sweeps.
                let (big, small, c, s) = symmetric_2x2(d[l], e[l], d[l + 1]);
                d[l] = big;
                d[l + 1] = small;
                e[l] = 0.0;
                rotate_columns(self.z, l, c, -s);
                continue;
            }
            // Wilkinson shift from the leading 2×2 of the block: with δ = (d₁ − d₀)/2 the
            // eigenvalue of [[d₀, e], [e, d₁]] nearer d₀ is d₀ − e²/(δ + sign(δ)√(δ² + e²)),
            // one division on the way (the textbook g = δ/e, e/(g ± √(g² + 1)) has two).
            let delta = 0.5 * (d[l + 1] - d[l]);
            let scale = delta.abs().max(e[l].abs());
            self.g = if scale > 1e-150 && scale < 1e150 {
                let r = (delta * delta + e[l] * e[l]).sqrt();
                d[m] - d[l] + e[l] * e[l] / (delta + r.copysign(delta))
            } else {
                let g = delta / e[l];
                let r = g.hypot(1.0);
                d[m] - d[l] + e[l] / (g + r.copysign(g))
            };
            (self.s, self.c, self.p) = (1.0, 1.0, 0.0);
            self.m = m;
            self.i = m;
            return Ok(true);
        }
        Ok(false)
    }

    /// One rotation of the sweep in progress (from the bottom of the block up); `false` once
    /// the sweep is done.
    #[inline(always)]
    fn rotate(&mut self) -> bool {
        let (d, e) = (&mut *self.d, &mut *self.e);
        let (l, m) = (self.l, self.m);
        self.i -= 1;
        let i = self.i;
        let (s, c, p, g) = (self.s, self.c, self.p, self.g);
        let f = s * e[i];
        let b = c * e[i];
        let scale = f.abs().max(g.abs());
        // The ratios below form products of three entries (f²·(dᵢ − h)): in this window of
        // the rotation's scale they can neither overflow nor underflow, as f² alone could
        // in a wider one (matrices of norm 10⁻¹⁵⁰ came out wrong with 10^±150 here).
        if scale > 1e-90 && scale < 1e90 {
            // x = f² + g² cannot overflow or underflow here. The updates of d and g are the
            // textbook ones, p = s·r′ and g = c·r′ − b with r′ = (dᵢ − h)s + 2cb, rewritten
            // with s = f/√x and c = g/√x as ratios over x, so that the next rotation waits on
            // one division instead of a square root, a division and four dependent products.
            let (ff, gg, fg) = (f * f, g * g, f * g);
            let x = ff + gg;
            let (root, inverse) = (x.sqrt(), 1.0 / x);
            e[i + 1] = root;
            // 1/√x = √x/x: the square root and the one division run side by side.
            let unit = root * inverse;
            self.s = f * unit;
            self.c = g * unit;
            let h = d[i + 1] - p;
            let dh = d[i] - h;
            self.p = (ff * dh + 2.0 * fg * b) * inverse;
            d[i + 1] = h + self.p;
            self.g = (fg * dh + b * (gg - ff)) * inverse;
            rotate_columns(self.z, i, self.c, self.s);
        } else {
            let r = f.hypot(g);
            e[i + 1] = r;
            if r == 0.0 {
                // Underflow split the block: restart with the smaller one.
                d[i + 1] -= p;
                e[m] = 0.0;
                return false;
            }
            // Two divisions, not one reciprocal: 1/r overflows for subnormal r.
            self.s = f / r;
            self.c = g / r;
            let g = d[i + 1] - p;
            let r = (d[i] - g) * self.s + 2.0 * self.c * b;
            self.p = self.s * r;
            d[i + 1] = g + self.p;
            self.g = self.c * r - b;
            rotate_columns(self.z, i, self.c, self.s);
        }
        if i > l {
            return true;
        }
        d[l] -= self.p;
        e[l] = self.g;
        e[m] = 0.0;
        false
    }
}

/// The eigendecomposition of `[[a, b], [b, c]]` (LAPACK `dlaev2`): the eigenvalue of larger
/// modulus, the other one, and the unit eigenvector `(cs, sn)` of the first (`(−sn, cs)`
/// belongs to the second). The smaller eigenvalue comes from the determinant rather than
/// from a difference, so it keeps its relative accuracy when the two differ greatly in size.
fn symmetric_2x2(a: f64, b: f64, c: f64) -> (f64, f64, f64, f64) {
    let (sm, df) = (a + c, a - c);
    let (adf, tb) = (df.abs(), b + b);
    let ab = tb.abs();
    let (acmx, acmn) = if a.abs() > c.abs() { (a, c) } else { (c, a) };
    let rt = if adf > ab {
        adf * (1.0 + (ab / adf).powi(2)).sqrt()
    } else if adf < ab {
        ab * (1.0 + (adf / ab).powi(2)).sqrt()
    } else {
        ab * std::f64::consts::SQRT_2
    };
    let (rt1, rt2, sgn1) = if sm < 0.0 {
        let rt1 = 0.5 * (sm - rt);
        (rt1, (acmx / rt1) * acmn - (b / rt1) * b, -1.0)
    } else if sm > 0.0 {
        let rt1 = 0.5 * (sm + rt);
        (rt1, (acmx / rt1) * acmn - (b / rt1) * b, 1.0)
    } else {
        (0.5 * rt, -0.5 * rt, 1.0)
    };
    let (cs, sgn2) = if df >= 0.0 {
        (df + rt, 1.0)
    } else {
        (df - rt, -1.0)
    };
    let (mut cs1, mut sn1) = if cs.abs() > ab {
        let ct = -tb / cs;
        let sn1 = 1.0 / (1.0 + ct * ct).sqrt();
        (ct * sn1, sn1)
    } else if ab == 0.0 {
        (1.0, 0.0)
    } else {
        let tn = -cs / tb;
        let cs1 = 1.0 / (1.0 + tn * tn).sqrt();
        (cs1, tn * cs1)
    };
    if sgn1 == sgn2 {
        (cs1, sn1) = (-sn1, cs1);
    }
    (rt1, rt2, cs1, sn1)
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

/// Whether every entry is finite: an OR over the whole slice, without the early exit that
/// keeps a short-circuiting `all` from vectorising (the slot loop checks every matrix it
/// receives).
#[inline]
pub fn all_finite(values: &[f64]) -> bool {
    !values.iter().fold(false, |bad, v| bad | !v.is_finite())
}

/// [`all_finite`] for complex entries.
#[inline]
pub fn all_finite_complex(values: &[C64]) -> bool {
    !values
        .iter()
        .fold(false, |bad, z| bad | !z.re.is_finite() | !z.im.is_finite())
}

/// An n×n matrix as its non-zero entries, for the model's matrices: the UAV's dynamics have
/// 20 non-zeros of 64, its Lyapunov and noise weights are diagonal, so products with them
/// cost a fraction of the dense ones. Exact for any matrix: a dense one simply has 64
/// entries.
///
/// The entries are kept twice: column by column for the reductions, and row by row so that
/// each output of a product accumulates in registers rather than through memory (a chain
/// of loads and stores that costs more than the arithmetic). Both orders add the terms of
/// one output in increasing column order, so either gives the same bits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SparseMatrix {
    entries: [(u8, u8, f64); STATE_DIM * STATE_DIM],
    len: usize,
    /// Row i's non-zeros `(column, value)` are `by_row[row_start[i]..row_start[i + 1]]`.
    by_row: [(u8, f64); STATE_DIM * STATE_DIM],
    row_start: [u8; STATE_DIM + 1],
    /// The matrix itself, for products where the dense loop is faster than the sparse one.
    dense: StateMatrix,
    /// Whether every non-zero is on the diagonal (the noise roots, the formation selector):
    /// the product is then one multiplication per state.
    diagonal: bool,
    /// The diagonal, contiguous, so that a diagonal product runs two states an instruction.
    diagonal_entries: [f64; STATE_DIM],
    /// Whether every non-zero is on or above the diagonal (the UAV's `A`, a chain of
    /// integrators per axis): the two-block congruence of every prediction then skips the
    /// terms below it, a third of its products.
    upper: bool,
    /// Whether, in addition, no non-zero couples the first half of the states with the
    /// second (the UAV's two axes): `A x` is then two 4×4 triangles, 20 products of 64.
    upper_halves: bool,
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
        let mut by_row = [(0, 0.0); STATE_DIM * STATE_DIM];
        let mut row_start = [0u8; STATE_DIM + 1];
        let mut next = 0;
        for i in 0..STATE_DIM {
            row_start[i] = next as u8;
            for j in 0..STATE_DIM {
                if m[(i, j)] != 0.0 {
                    by_row[next] = (j as u8, m[(i, j)]);
                    next += 1;
                }
            }
        }
        row_start[STATE_DIM] = next as u8;
        Self {
            entries,
            len,
            by_row,
            row_start,
            dense: *m,
            diagonal: entries[..len].iter().all(|&(i, j, _)| i == j),
            diagonal_entries: std::array::from_fn(|i| m[(i, i)]),
            upper: entries[..len].iter().all(|&(i, j, _)| i <= j),
            upper_halves: entries[..len].iter().all(|&(i, j, _)| {
                let half = STATE_DIM / 2;
                i <= j && (usize::from(i) < half) == (usize::from(j) < half)
            }),
        }
    }

    fn entries(&self) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
        self.entries[..self.len]
            .iter()
            .map(|&(i, j, v)| (i as usize, j as usize, v))
    }

    /// Row i's non-zeros as `(column, value)`, in increasing column order.
    #[inline(always)]
    fn row(&self, i: usize) -> &[(u8, f64)] {
        &self.by_row[self.row_start[i] as usize..self.row_start[i + 1] as usize]
    }

    /// Number of non-zero entries.
    pub fn non_zeros(&self) -> usize {
        self.len
    }

    /// `M x`. Beyond two non-zeros per row the dense product, which vectorises, is faster
    /// (8 against 15 ns for the UAV's 20 non-zeros); it adds each row's terms in the same
    /// increasing column order, the zeros changing nothing, so both give the same values.
    /// The UAV's `A` (two upper triangles, one per axis) takes the same loop over its
    /// triangles only: 20 products instead of 64, the same values again (for a finite `x`:
    /// the dense loop's `0·∞` would be NaN where this one skips the term).
    pub fn mul_vector(&self, x: &StateVector) -> StateVector {
        if self.upper_halves && self.len > 2 * STATE_DIM {
            // The same column order restricted to the two triangles: the terms skipped are
            // exact zeros, added first to sums that start at +0.
            // Fixed trip counts with a condition, so that the loops unroll whole.
            let (m, mut y) = (self.dense.as_slice(), [0.0; STATE_DIM]);
            const HALF: usize = STATE_DIM / 2;
            for j in 0..STATE_DIM {
                for i in 0..STATE_DIM {
                    if i <= j && i / HALF == j / HALF {
                        y[i] += m[j * STATE_DIM + i] * x[j];
                    }
                }
            }
            return StateVector::from(y);
        }
        if self.len > 2 * STATE_DIM {
            // Column by column as nalgebra's product, unrolled over fixed arrays.
            let mut y = [0.0; STATE_DIM];
            for (column, &xj) in self.dense.as_slice().chunks_exact(STATE_DIM).zip(x.iter()) {
                for (yi, &m) in y.iter_mut().zip(column) {
                    *yi += m * xj;
                }
            }
            return StateVector::from(y);
        }
        if self.diagonal {
            // The sparse sum of a row's one term, 0 + mᵢᵢxᵢ, and 0 for an empty row.
            let mut y = [0.0; STATE_DIM];
            for ((yi, &m), &xi) in y.iter_mut().zip(&self.diagonal_entries).zip(x.iter()) {
                *yi = if m == 0.0 { 0.0 } else { 0.0 + m * xi };
            }
            return StateVector::from(y);
        }
        StateVector::from_fn(|i, _| {
            let mut sum = 0.0;
            for &(j, v) in self.row(i) {
                sum += v * x[j as usize];
            }
            sum
        })
    }

    /// `out[lo..lo + L, j] = Σₖ Mⱼₖ src[lo..lo + L, k]` for every j, with `lo` the start of
    /// j's block, all of size `L`, or with `TRANSPOSED` the same values into row j,
    /// `out[j, lo..lo + L]`; entries outside the blocks are left alone. Each output is summed
    /// in registers and stored once.
    #[inline(always)]
    fn combine_columns<const L: usize, const TRANSPOSED: bool>(
        &self,
        src: &StateMatrix,
        blocks: &DiagonalBlocks,
        out: &mut StateMatrix,
    ) {
        let n = STATE_DIM;
        let (src, dst) = (src.as_slice(), out.as_mut_slice());
        for j in 0..n {
            let (lo, _) = blocks.range(j);
            let mut acc = [0.0; L];
            for &(k, v) in self.row(j) {
                let column: &[f64; L] = src[k as usize * n + lo..][..L]
                    .try_into()
                    .expect("a block of L rows");
                for (a, s) in acc.iter_mut().zip(column) {
                    *a += v * s;
                }
            }
            if TRANSPOSED {
                for (r, a) in acc.iter().enumerate() {
                    dst[(lo + r) * n + j] = *a;
                }
            } else {
                dst[j * n + lo..][..L].copy_from_slice(&acc);
            }
        }
    }

    /// `xᵀ M x`.
    pub fn quadratic_form(&self, x: &StateVector) -> f64 {
        self.entries().map(|(i, j, v)| x[i] * v * x[j]).sum()
    }

    /// `⟨M, S⟩ = Σᵢⱼ Mᵢⱼ Sᵢⱼ = tr(MᵀS)`.
    pub fn frobenius_dot(&self, s: &StateMatrix) -> f64 {
        self.entries().map(|(i, j, v)| v * s[(i, j)]).sum()
    }

    /// `M S Mᵀ + N` for symmetric `S` and `N`, exactly symmetric, where `M`, `S` and `N`
    /// have no entry outside the diagonal `blocks`: `U = S Mᵀ` column by column
    /// (`U[:, j] = Σₖ Mⱼₖ S[:, k]`, over the rows of j's block only, stored as rows of
    /// `Uᵀ`), then `M U = Uᵀ Mᵀ` the same way on `Uᵀ`, whose lower triangle plus `N`'s is
    /// mirrored to the upper one. The blocks (the two axes of the UAV) halve both passes;
    /// the skipped terms are exact zeros, so the result is the same, bit for bit, as with
    /// [`DiagonalBlocks::whole`]. `N` must be exactly symmetric (only its lower triangle is
    /// read); [`symmetric_part`] makes a computed one so.
    pub fn symmetric_congruence(
        &self,
        s: &StateMatrix,
        n_add: &StateMatrix,
        blocks: &DiagonalBlocks,
    ) -> StateMatrix {
        let mut out = *s;
        self.symmetric_congruence_in_place(&mut out, n_add, blocks);
        out
    }

    /// [`symmetric_congruence`](Self::symmetric_congruence) in place, `S ← M S Mᵀ + N`, as
    /// the filter's prediction needs it: the second pass writes every entry of the blocks
    /// and those between them are zero before and after, so nothing is copied or cleared.
    pub fn symmetric_congruence_in_place(
        &self,
        s: &mut StateMatrix,
        n_add: &StateMatrix,
        blocks: &DiagonalBlocks,
    ) {
        let whole;
        // Each block size is its own unrolled loop; blocks of unequal sizes take the whole.
        macro_rules! passes {
            ($size:literal, $blocks:expr) => {{
                let mut ut = StateMatrix::zeros();
                self.combine_columns::<$size, true>(s, $blocks, &mut ut);
                self.combine_columns::<$size, false>(&ut, $blocks, s);
            }};
        }
        let blocks = match blocks.uniform_size() {
            Some(4) if STATE_DIM == 8 => {
                if self.upper {
                    self.congruence_of_two_blocks::<true>(s, n_add);
                } else {
                    self.congruence_of_two_blocks::<false>(s, n_add);
                }
                return;
            }
            Some(4) => {
                passes!(4, blocks);
                blocks
            }
            Some(2) => {
                passes!(2, blocks);
                blocks
            }
            _ => {
                whole = DiagonalBlocks::whole();
                passes!(8, &whole);
                &whole
            }
        };
        let (out, noise) = (s.as_mut_slice(), n_add.as_slice());
        for j in 0..STATE_DIM {
            let (_, hi) = blocks.range(j);
            for r in j..hi {
                let value = out[j * STATE_DIM + r] + noise[j * STATE_DIM + r];
                out[j * STATE_DIM + r] = value;
                out[r * STATE_DIM + j] = value;
            }
        }
    }
}

impl SparseMatrix {
    /// [`symmetric_congruence_in_place`](Self::symmetric_congruence_in_place) for the UAV's
    /// two axes, blocks of four states: each block of `M` dense in registers, `U = S Mᵀ` whole
    /// and `M U` only on and below the diagonal. The prediction of every slot is this
    /// product, and the general passes spend most of their time indexing the non-zeros.
    /// Each sum runs over the block's columns in increasing order, as the sparse passes' do;
    /// the zeros they skip add exact zeros here, so the values are the same bit for bit
    /// (tested against the whole-matrix passes).
    ///
    /// With `UPPER` (`M` has nothing below its diagonal: the UAV's `A`, a chain of integrators
    /// per axis) the sums start at the first column that can be non-zero: `U[k, r]` at
    /// `j = r`, `(M U)[j, r]` at `k = j`. What they skip are exact zeros, added first to a sum
    /// that starts at +0, so the bits are the same again. Each block start is a constant and
    /// each loop has a fixed trip count with a condition in place of a variable bound, so the
    /// compiler unrolls them whole and pairs the outputs in SSE2 registers (586 → 462
    /// instructions a prediction).
    #[inline(always)]
    fn congruence_of_two_blocks<const UPPER: bool>(
        &self,
        s: &mut StateMatrix,
        n_add: &StateMatrix,
    ) {
        self.congruence_of_block::<0, UPPER>(s, n_add);
        self.congruence_of_block::<4, UPPER>(s, n_add);
    }

    /// The block of states `LO..LO + 4` of
    /// [`congruence_of_two_blocks`](Self::congruence_of_two_blocks).
    #[inline(always)]
    fn congruence_of_block<const LO: usize, const UPPER: bool>(
        &self,
        s: &mut StateMatrix,
        n_add: &StateMatrix,
    ) {
        const N: usize = STATE_DIM;
        let lo = LO;
        // mc[j][r] = M[r, j] and sc[j][k] = S[k, j], the block's columns.
        let (mut mc, mut sc) = ([[0.0; 4]; 4], [[0.0; 4]; 4]);
        let (m_all, s_all) = (self.dense.as_slice(), s.as_slice());
        for j in 0..4 {
            for r in 0..4 {
                mc[j][r] = m_all[(lo + j) * N + lo + r];
                sc[j][r] = s_all[(lo + j) * N + lo + r];
            }
        }
        // u[r][k] = (S Mᵀ)[k, r] = Σⱼ M[r, j] S[k, j].
        let mut u = [[0.0; 4]; 4];
        for (r, ur) in u.iter_mut().enumerate() {
            for j in 0..4 {
                if !UPPER || j >= r {
                    for k in 0..4 {
                        ur[k] += mc[j][r] * sc[j][k];
                    }
                }
            }
        }
        // Column r of M U: (M U)[j, r] = Σₖ M[j, k] U[k, r] for j ≤ r, plus N.
        let (out, noise) = (s.as_mut_slice(), n_add.as_slice());
        for (r, ur) in u.iter().enumerate() {
            let mut acc = [0.0; 4];
            for k in 0..4 {
                for j in 0..4 {
                    if (!UPPER || j <= k) && j <= r {
                        acc[j] += mc[k][j] * ur[k];
                    }
                }
            }
            for j in 0..4 {
                if j <= r {
                    let value = acc[j] + noise[(lo + j) * N + lo + r];
                    out[(lo + j) * N + lo + r] = value;
                    out[(lo + r) * N + lo + j] = value;
                }
            }
        }
    }
}

/// `(M + Mᵀ)/2`, exactly symmetric: a computed covariance such as `W + B Q Bᵀ` can differ from
/// its transpose in the last bit.
pub fn symmetric_part(m: &StateMatrix) -> StateMatrix {
    StateMatrix::from_fn(|i, j| 0.5 * (m[(i, j)] + m[(j, i)]))
}

/// A partition of the states into contiguous diagonal blocks with no coupling between them:
/// the two axes of the UAV, which neither the dynamics, the noise nor the paper's updates
/// couple. Products that respect the blocks skip the zeros between them.
#[derive(Clone, PartialEq, Eq)]
pub struct DiagonalBlocks {
    /// `(start, end)` of the block holding state i.
    ranges: [(usize, usize); STATE_DIM],
    /// For each entry of a column-major matrix, all bits but the sign if it lies outside the
    /// blocks, none inside: [`respected_by`](Self::respected_by) is then one AND and one OR
    /// per entry, which vectorises on any x86-64 (it runs twice in every update).
    outside: [u64; STATE_DIM * STATE_DIM],
}

impl std::fmt::Debug for DiagonalBlocks {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DiagonalBlocks")
            .field("ranges", &self.ranges)
            .finish()
    }
}

impl DiagonalBlocks {
    /// One block of all states: the partition every matrix respects.
    pub fn whole() -> Self {
        Self::from_ranges([(0, STATE_DIM); STATE_DIM])
    }

    /// The partition with `ranges[i]` the block of state i, and its mask.
    fn from_ranges(ranges: [(usize, usize); STATE_DIM]) -> Self {
        let outside = core::array::from_fn(|k| {
            let (i, j) = (k % STATE_DIM, k / STATE_DIM);
            let (lo, hi) = ranges[j];
            if i < lo || i >= hi { !0 >> 1 } else { 0 }
        });
        Self { ranges, outside }
    }

    /// The finest contiguous partition that every matrix in `matrices` respects: a cut
    /// between states c − 1 and c where no matrix has a non-zero entry linking `..c` to
    /// `c..`.
    pub fn of(matrices: &[&StateMatrix]) -> Self {
        let separates = |c: usize| {
            matrices.iter().all(|m| {
                (0..c).all(|i| (c..STATE_DIM).all(|j| m[(i, j)] == 0.0 && m[(j, i)] == 0.0))
            })
        };
        let mut ranges = [(0, STATE_DIM); STATE_DIM];
        let mut start = 0;
        for c in 1..=STATE_DIM {
            if c == STATE_DIM || separates(c) {
                for range in &mut ranges[start..c] {
                    *range = (start, c);
                }
                start = c;
            }
        }
        Self::from_ranges(ranges)
    }

    /// `(start, end)` of the block holding state i.
    #[inline(always)]
    pub fn range(&self, i: usize) -> (usize, usize) {
        self.ranges[i]
    }

    /// The common size of the blocks, if they all have one.
    pub fn uniform_size(&self) -> Option<usize> {
        let (lo, hi) = self.ranges[0];
        let size = hi - lo;
        self.ranges
            .iter()
            .all(|&(lo, hi)| hi - lo == size)
            .then_some(size)
    }

    /// The number of blocks.
    pub fn count(&self) -> usize {
        (0..STATE_DIM).filter(|&i| self.ranges[i].0 == i).count()
    }

    /// Whether every entry of `m` outside the blocks is exactly zero.
    pub fn respected_by(&self, m: &StateMatrix) -> bool {
        // x ≠ 0 (NaN included, −0 not) exactly when its bits but the sign are not all zero;
        // every entry is looked at, without an early exit, so that the test vectorises.
        let outside = m
            .as_slice()
            .iter()
            .zip(&self.outside)
            .fold(0, |any, (x, mask)| any | (x.to_bits() & mask));
        outside == 0
    }

    /// `m` with its entries outside the blocks set to zero, when every one of them is below
    /// [`ROUNDING_ACROSS_BLOCKS`] of its largest entry: a matrix that respects the blocks in
    /// exact arithmetic but was computed in floating point (the information `Re(GᴴG)/σ²` of
    /// a precoder that couples no axes). `None` when one carries more than rounding.
    pub fn project_rounding(&self, m: &StateMatrix) -> Option<StateMatrix> {
        let scale = m.amax();
        let mut out = *m;
        for j in 0..STATE_DIM {
            let (lo, hi) = self.ranges[j];
            for i in (0..lo).chain(hi..STATE_DIM) {
                if m[(i, j)].abs() > ROUNDING_ACROSS_BLOCKS * scale {
                    return None;
                }
                out[(i, j)] = 0.0;
            }
        }
        Some(out)
    }
}

/// The relative size below which an entry between blocks is taken for rounding
/// ([`DiagonalBlocks::project_rounding`]): about 4500 ulps, far above the error of a Gram
/// matrix of a thousand antennas' products, far below any coupling that matters.
pub const ROUNDING_ACROSS_BLOCKS: f64 = 1e-12;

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
        // The largest entry, not the Frobenius norm, whose squares underflow at 1e-200.
        let norm = t.amax().max(f64::MIN_POSITIVE) * n as f64;
        let (mut d, mut e) = (d0.to_vec(), e0.to_vec());
        e.push(0.0);
        let mut z = DMatrix::identity(n, n);
        tridiagonal_eigen(&mut d, &mut e, &mut z)
            .map_err(|_| TestCaseError::fail("no convergence"))?;
        let reconstructed =
            &z * DMatrix::from_diagonal(&nalgebra::DVector::from_vec(d.clone())) * z.transpose();
        prop_assert!((reconstructed - &t).amax() <= 1e-13 * norm);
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
        fn graded_split_and_degenerate(n in 1usize..17, seed in any::<u64>(), kind in 0u8..6) {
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
                3 => (vec![0.0; n], vec![0.0; n.saturating_sub(1)]),
                // Near the ends of the exponent range, where squares overflow or underflow
                // and the rotations take the guarded path.
                k => {
                    let scale = if k == 4 { 1e200 } else { 1e-200 };
                    ((0..n).map(|_| next() * scale).collect(), (0..n.saturating_sub(1)).map(|_| next() * scale).collect())
                }
            };
            check(&d, &e)?;
        }
    }

    /// Two problems solved side by side give each one's solution alone, bit for bit: sizes
    /// 1–12 either side, graded, split, degenerate, zero and near-overflow matrices (the
    /// guarded rotations and the underflow restart included).
    #[test]
    fn a_pair_side_by_side_is_each_alone() {
        let mut s = 99u64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut problem = |n: usize, kind: usize| -> (Vec<f64>, Vec<f64>) {
            let scale = match kind {
                4 => 1e200,
                5 => 1e-200,
                _ => 1.0,
            };
            let d = (0..n)
                .map(|i| match kind {
                    0 => 10f64.powi(10 - (20 * i / n) as i32) * (1.0 + next()),
                    2 => (i % 2) as f64,
                    3 => 0.0,
                    _ => next() * scale,
                })
                .collect();
            let e = (0..n)
                .map(|i| match kind {
                    0 => 10f64.powi(9 - (20 * i / n) as i32) * next(),
                    1 if i % 3 == 1 => 0.0,
                    2 => {
                        if i % 2 == 0 {
                            0.0
                        } else {
                            1e-9
                        }
                    }
                    3 => 0.0,
                    _ => next() * scale,
                })
                .collect();
            (d, e)
        };
        for case in 0..3000 {
            let (n1, n2) = (1 + case % 12, 1 + (case / 12) % 12);
            let (a, b) = (problem(n1, case % 6), problem(n2, (case / 6) % 6));
            let alone = |(d, e): &(Vec<f64>, Vec<f64>)| {
                let (mut d, mut e) = (d.clone(), e.clone());
                let mut z = nalgebra::DMatrix::<f64>::identity(d.len(), d.len());
                tridiagonal_eigen(&mut d, &mut e, &mut z).map(|()| (d, z))
            };
            let (ra, rb) = (alone(&a), alone(&b));
            let (mut d1, mut e1, mut d2, mut e2) =
                (a.0.clone(), a.1.clone(), b.0.clone(), b.1.clone());
            let mut z1 = nalgebra::DMatrix::<f64>::identity(n1, n1);
            let mut z2 = nalgebra::DMatrix::<f64>::identity(n2, n2);
            let pair =
                tridiagonal_eigen_pair((&mut d1, &mut e1, &mut z1), (&mut d2, &mut e2, &mut z2));
            match (ra, rb) {
                (Ok((da, za)), Ok((db, zb))) => {
                    assert!(pair.is_ok(), "case {case}");
                    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&d1), bits(&da), "case {case}");
                    assert_eq!(bits(&d2), bits(&db), "case {case}");
                    assert_eq!(bits(z1.as_slice()), bits(za.as_slice()), "case {case}");
                    assert_eq!(bits(z2.as_slice()), bits(zb.as_slice()), "case {case}");
                }
                _ => assert!(pair.is_err(), "case {case}"),
            }
        }
    }

    /// The `k`-th smallest eigenvalue of a tridiagonal by Sturm bisection on `T − xI = LDLᵀ`,
    /// which keeps relative accuracy on graded (scaled diagonally dominant) matrices
    /// (Barlow & Demmel 1990): an independent reference for their small eigenvalues.
    fn sturm_eigenvalue(d: &[f64], e: &[f64], k: usize) -> f64 {
        let below = |x: f64| {
            let mut q = 1.0;
            let mut count = 0;
            for i in 0..d.len() {
                let coupling = if i == 0 { 0.0 } else { e[i - 1] * e[i - 1] / q };
                q = d[i] - x - coupling;
                if q == 0.0 {
                    q = -f64::MIN_POSITIVE;
                }
                count += usize::from(q < 0.0);
            }
            count
        };
        let bound = d.iter().chain(e).map(|v| v.abs()).sum::<f64>() * 2.0;
        let (mut lo, mut hi) = (-bound, bound);
        for _ in 0..2000 {
            let mid = 0.5 * (lo + hi);
            if mid == lo || mid == hi {
                break;
            }
            if below(mid) > k {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// On matrices of sizes 4–8 graded over 40 orders of magnitude (at most 13 per step),
    /// either way up, every eigenvalue, the smallest included, comes out to a relative 1e-12
    /// of the Sturm reference, far beyond the normwise accuracy `ε‖T‖` the other tests ask.
    /// (At 20 orders per step, a 3×3 over 40, the smallest one is only normwise accurate:
    /// the deflation test is LAPACK's older `|e| ≤ ε(|dₘ| + |dₘ₊₁|)`.)
    #[test]
    fn graded_matrices_keep_relative_accuracy() {
        let mut next = lcg(5);
        for case in 0..40 {
            let n = 4 + case % 5;
            let grade = |i: usize| 10f64.powf(-40.0 * i as f64 / (n - 1) as f64);
            let mut d: Vec<f64> = (0..n).map(|i| grade(i) * (2.0 + next())).collect();
            let mut e: Vec<f64> = (0..n - 1)
                .map(|i| (grade(i) * grade(i + 1)).sqrt() * 0.3 * next())
                .collect();
            if case % 2 == 1 {
                d.reverse();
                e.reverse();
            }
            let (mut dd, mut ee) = (d.clone(), e.clone());
            ee.push(0.0);
            let mut z = DMatrix::identity(n, n);
            tridiagonal_eigen(&mut dd, &mut ee, &mut z).unwrap();
            dd.sort_by(f64::total_cmp);
            for (k, &ours) in dd.iter().enumerate() {
                let reference = sturm_eigenvalue(&d, &e, k);
                assert!(
                    (ours - reference).abs() <= 1e-12 * reference.abs(),
                    "case {case}, eigenvalue {k}: {ours:e} vs {reference:e}"
                );
            }
        }
    }

    /// Wilkinson's shift makes QL converge cubically (Parlett, *The Symmetric Eigenvalue
    /// Problem*, ch. 8): about two sweeps per eigenvalue, the closed-form 2×2 steps counted
    /// as sweeps; the transmitting slot's cost rests on it. Counted, not timed, on 400
    /// random matrices of sizes 2–16 at three scales (the extreme ones take the guarded
    /// formulas): 2.17 at each. A shift that is off by one term still converges, but takes
    /// 2.46–2.61; the bound 2.3 tells them apart.
    #[test]
    fn the_shift_converges_in_about_two_sweeps_per_eigenvalue() {
        for scale in [1.0, 1e-200, 1e200] {
            let mut next = lcg(11);
            let (mut sweeps, mut eigenvalues) = (0, 0);
            for case in 0..400 {
                let n = 2 + case % 15;
                let mut d: Vec<f64> = (0..n).map(|_| 10.0 * scale * next()).collect();
                let mut e: Vec<f64> = (0..n).map(|_| 10.0 * scale * next()).collect();
                let mut z = DMatrix::identity(n, n);
                sweeps += ql_iteration(&mut d, &mut e, &mut z).unwrap();
                eigenvalues += n;
            }
            let per_eigenvalue = sweeps as f64 / eigenvalues as f64;
            assert!(
                per_eigenvalue < 2.3,
                "{per_eigenvalue} sweeps per eigenvalue at {scale}"
            );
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

    /// One non-finite entry anywhere, real or imaginary, is found; finite extremes are not
    /// mistaken for it.
    #[test]
    fn finiteness_checks_find_any_bad_entry() {
        assert!(all_finite(&[]) && all_finite_complex(&[]));
        let good = [0.0, -0.0, f64::MAX, f64::MIN, f64::MIN_POSITIVE, 1e-310];
        assert!(all_finite(&good));
        // Two bad entries must not cancel (an exclusive or would).
        assert!(!all_finite(&[f64::NAN, 1.0, f64::INFINITY]));
        assert!(!all_finite_complex(&[C64::new(f64::NAN, f64::NAN)]));
        assert!(!all_finite_complex(&[
            C64::new(f64::NAN, 0.0),
            C64::new(f64::NAN, 0.0)
        ]));
        assert!(!all_finite_complex(&[
            C64::new(f64::NAN, 0.0),
            C64::new(0.0, f64::NAN)
        ]));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for at in 0..17 {
                let mut v = vec![1.0; 17];
                v[at] = bad;
                assert!(!all_finite(&v));
                let mut z = vec![C64::new(1.0, -1.0); 17];
                if at % 2 == 0 {
                    z[at].re = bad;
                } else {
                    z[at].im = bad;
                }
                assert!(!all_finite_complex(&z));
            }
        }
    }

    /// The closed-form 2×2 eigenpairs satisfy `A x = λ x` with unit `x`, order the
    /// eigenvalues by modulus, and keep the small one's relative accuracy through the
    /// determinant `λ₁λ₂ = ac − b²`, on graded, diagonal, equal and indefinite matrices.
    #[test]
    fn symmetric_2x2_closed_form() {
        let mut next = lcg(31);
        let mut cases = vec![
            (1.0, 0.0, 2.0),
            (2.0, 0.0, 1.0),
            (1.0, 1.0, 1.0),
            (0.0, 0.0, 0.0),
            (-3.0, 1e-9, -3.0),
            (1e10, 1e2, 1e-6),
            (1e-6, 1e2, 1e10),
            (0.0, 1.0, 0.0),
            // |a − c| = |2b| exactly: the branch that takes √2.
            (1.0, 0.5, 0.0),
            (-2.0, -1.5, 1.0),
        ];
        for _ in 0..500 {
            let scale = 10f64.powi((next() * 20.0) as i32);
            cases.push((next() * scale, next(), next() / scale));
        }
        for (a, b, c) in cases {
            let (big, small, cs, sn) = symmetric_2x2(a, b, c);
            let norm = a.abs().max(b.abs()).max(c.abs()).max(f64::MIN_POSITIVE);
            assert!(((cs * cs + sn * sn) - 1.0).abs() < 1e-15);
            for (lambda, x, y) in [(big, cs, sn), (small, -sn, cs)] {
                let residual = ((a * x + b * y - lambda * x).powi(2)
                    + (b * x + c * y - lambda * y).powi(2))
                .sqrt();
                assert!(residual <= 4.0 * f64::EPSILON * norm, "({a}, {b}, {c})");
            }
            assert!(big.abs() >= small.abs());
            let det = a * c - b * b;
            if det.abs() > 1e-300 && (a * c).abs() > 2.0 * b * b {
                assert!(
                    (big * small - det).abs() <= 1e-14 * det.abs(),
                    "({a}, {b}, {c})"
                );
            }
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
            // Either path adds each row's terms in nalgebra's order: the same values.
            assert_eq!(sparse.mul_vector(&x), m * x);
            assert!(
                (sparse.quadratic_form(&x) - x.dot(&(m * x))).abs() <= 1e-13 * (1.0 + m.norm())
            );
            assert!(
                (sparse.frobenius_dot(&s) - m.component_mul(&s).sum()).abs()
                    <= 1e-13 * (1.0 + m.norm() * s.norm())
            );
            let expected = m * s * m.transpose();
            let q = l.transpose() * l;
            let q = symmetric_part(&q);
            let symmetric = sparse.symmetric_congruence(&s, &q, &DiagonalBlocks::whole());
            assert_eq!(symmetric, symmetric.transpose());
            assert!(
                (symmetric - (expected + q)).norm() <= 1e-13 * (1.0 + expected.norm() + q.norm())
            );
        }
        assert_eq!(SparseMatrix::new(&model.a).non_zeros(), 20);
        // A diagonal with zeros (the formation selector's form): the dense product's values,
        // and an exact zero for an empty row whatever the state holds there.
        let selector = model.sparse.formation_selector;
        let d = StateMatrix::from_diagonal(&StateVector::from_fn(|i, _| {
            if i % 3 == 1 { 0.0 } else { next() - 0.5 }
        }));
        for _ in 0..50 {
            let x = StateVector::from_fn(|_, _| next() - 0.5);
            assert_eq!(SparseMatrix::new(&d).mul_vector(&x), d * x);
            let mut wild = x;
            wild[1] = f64::INFINITY;
            wild[4] = f64::NAN;
            let y = SparseMatrix::new(&d).mul_vector(&wild);
            assert_eq!((y[1], y[4]), (0.0, 0.0));
            assert_eq!(y[0], d[(0, 0)] * wild[0]);
            assert_eq!(
                selector.mul_vector(&x),
                model.params().formation_selector * x
            );
        }
        // The sparse path itself (a diagonal and a bidiagonal) against the dense product.
        for m in [
            model.observed_weight,
            StateMatrix::from_fn(|i, j| if j == i || j == i + 1 { next() } else { 0.0 }),
        ] {
            let sparse = SparseMatrix::new(&m);
            assert!(sparse.non_zeros() <= 2 * STATE_DIM);
            let x = StateVector::from_fn(|_, _| next());
            assert_eq!(sparse.mul_vector(&x), m * x);
        }
    }

    /// The triangular shortcuts (two upper triangles in `mul_vector`, the upper blocks in the
    /// congruence) give the dense product's and the whole passes' bits, and only matrices of
    /// their shape take them: one entry below the diagonal, or one coupling the halves
    /// above it, and the full product is back (which a shortcut taken anyway would miss).
    #[test]
    fn triangular_shortcuts_are_exact_and_taken_only_when_they_hold() {
        let mut next = lcg(41);
        let blocks =
            DiagonalBlocks::from_ranges(std::array::from_fn(
                |i| {
                    if i < 4 { (0, 4) } else { (4, 8) }
                },
            ));
        for case in 0..300 {
            let same_half = |i: usize, j: usize| (i < 4) == (j < 4);
            let mut m = StateMatrix::from_fn(|i, j| {
                // Some triangle entries are zero too, as in a model with fewer couplings.
                if i <= j && same_half(i, j) && case % 5 != i % 5 {
                    next()
                } else {
                    0.0
                }
            });
            match case % 3 {
                // Below the diagonal inside a block: the blocks hold, the triangles do not.
                1 => {
                    let (lo, row) = (4 * (case / 3 % 2), case % 4 + 1);
                    m[(lo + row.min(3), lo + case / 7 % row.min(3))] = 0.5 + next();
                }
                // Above the diagonal, coupling the halves.
                2 => m[(case % 4, 4 + case / 4 % 4)] = 0.5 + next(),
                _ => {}
            }
            let sparse = SparseMatrix::new(&m);
            let x = StateVector::from_fn(|_, _| 10.0 * next());
            assert_eq!(sparse.mul_vector(&x), m * x, "case {case}");
            if case % 3 != 2 {
                let l = StateMatrix::from_fn(|r, c| if same_half(r, c) { next() } else { 0.0 });
                let s = l * l.transpose();
                let w = symmetric_part(&StateMatrix::from_fn(|r, c| {
                    if same_half(r, c) { next() } else { 0.0 }
                }));
                let blocked = sparse.symmetric_congruence(&s, &w, &blocks);
                let whole = sparse.symmetric_congruence(&s, &w, &DiagonalBlocks::whole());
                assert_eq!(blocked, whole, "case {case}");
                let expected = m * s * m.transpose() + w;
                assert!((blocked - expected).norm() <= 1e-13 * (1.0 + expected.norm()));
            }
        }
    }

    /// The axes of the paper's model form two blocks; a product that respects them equals
    /// the whole one bit for bit, and one coupling entry anywhere merges the blocks.
    #[test]
    fn diagonal_blocks_skip_only_exact_zeros() {
        let mut next = lcg(29);
        let model = crate::model::Model::paper();
        let w = model.filter_process_noise;
        let blocks = DiagonalBlocks::of(&[&model.a, &w]);
        assert_eq!(blocks.count(), 2);
        assert_eq!(blocks.uniform_size(), Some(4));
        assert_eq!(blocks.range(5), (4, 8));
        assert_eq!(DiagonalBlocks::whole().count(), 1);
        let sparse = SparseMatrix::new(&model.a);
        for case in 0..200 {
            // A random covariance of the blocks' pattern.
            let l = StateMatrix::from_fn(|i, j| {
                if blocks.range(i) == blocks.range(j) {
                    next()
                } else {
                    0.0
                }
            });
            let s = l * l.transpose() * 10f64.powi(case % 12);
            assert!(blocks.respected_by(&s));
            let blocked = sparse.symmetric_congruence(&s, &w, &blocks);
            let whole = sparse.symmetric_congruence(&s, &w, &DiagonalBlocks::whole());
            assert_eq!(blocked, whole, "case {case}");
            assert!(blocks.respected_by(&blocked));
            // One coupling entry, in either triangle, is seen and merges the partition.
            let (i, j) = (case as usize % 4, 4 + case as usize % 4);
            let mut coupled = s;
            coupled[if case % 2 == 0 { (i, j) } else { (j, i) }] = 1e-300;
            assert!(!blocks.respected_by(&coupled));
            assert_eq!(DiagonalBlocks::of(&[&model.a, &coupled]).count(), 1);
        }
        // Unequal blocks (3 + 5) are found and take the whole-matrix passes.
        let mut m = StateMatrix::identity();
        m[(0, 2)] = 1.0;
        m[(3, 7)] = 1.0;
        let uneven = DiagonalBlocks::of(&[&m]);
        assert_eq!((uneven.count(), uneven.uniform_size()), (2, None));
        let s = m * m.transpose();
        let sparse_m = SparseMatrix::new(&m);
        assert_eq!(
            sparse_m.symmetric_congruence(&s, &s, &uneven),
            sparse_m.symmetric_congruence(&s, &s, &DiagonalBlocks::whole())
        );
    }

    /// `respected_by` is "every entry outside the blocks is `== 0.0`", entry by entry: one
    /// value at each position, of every kind (−0, the smallest subnormal, −1, 2, ∞, NaN), on the
    /// paper's two blocks, an uneven partition and the whole.
    #[test]
    fn respected_by_looks_at_every_entry_outside_the_blocks() {
        let mut m = StateMatrix::identity();
        m[(0, 2)] = 1.0;
        m[(3, 7)] = 1.0;
        let model = crate::model::Model::paper();
        let partitions = [
            DiagonalBlocks::of(&[&model.a]),
            DiagonalBlocks::of(&[&m]),
            DiagonalBlocks::whole(),
        ];
        let kinds = [-0.0, f64::from_bits(1), -1.0, 2.0, f64::INFINITY, f64::NAN];
        for blocks in &partitions {
            // Inside values of every kind never matter.
            let inside = StateMatrix::from_fn(|i, j| {
                if blocks.range(i) == blocks.range(j) {
                    kinds[(i + j) % kinds.len()]
                } else {
                    0.0
                }
            });
            assert!(blocks.respected_by(&inside), "{blocks:?}");
            for (i, j) in (0..STATE_DIM).flat_map(|i| (0..STATE_DIM).map(move |j| (i, j))) {
                for &x in &kinds {
                    let mut probe = inside;
                    probe[(i, j)] = x;
                    let within = blocks.range(i) == blocks.range(j);
                    let expected = within || x == 0.0;
                    assert_eq!(
                        blocks.respected_by(&probe),
                        expected,
                        "{blocks:?} ({i},{j}) = {x}"
                    );
                }
            }
        }
    }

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
