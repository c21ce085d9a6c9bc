//! The eigenproblem of a real symmetric tridiagonal matrix, with its eigenvectors: the
//! second half of every eigendecomposition here.
//!
//! ```text
//! T = Z Λ Zᵀ,   T = tridiag(e, d, e),   Z orthogonal (accumulated rotations)
//! ```
//!
//! The implicit QL iteration with Wilkinson shifts (EISPACK `tql2`; Numerical Recipes
//! `tqli`): each sweep chases a bulge from the bottom of the unreduced block to its top with
//! plane rotations, applied to columns of `Z`, which nalgebra stores contiguously. The
//! dense solvers would first re-reduce `T` (already tridiagonal) and rotate rows.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix};

/// Sweeps per eigenvalue before giving up (a handful suffice: convergence is cubic).
pub(super) const MAX_SWEEPS: usize = 60;

/// The tridiagonal iteration did not converge (a non-finite input, for instance).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NoConvergence;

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
pub(super) struct QlLane<'a, R: Dim, C: Dim>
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
    pub(super) fn new(d: &'a mut [f64], e: &'a mut [f64], z: &'a mut OMatrix<f64, R, C>) -> Self {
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
    pub(super) fn next_sweep(&mut self) -> Result<bool, NoConvergence> {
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
    pub(super) fn rotate(&mut self) -> bool {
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
pub(super) fn symmetric_2x2(a: f64, b: f64, c: f64) -> (f64, f64, f64, f64) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::test_matrices::{dense, lcg};
    use crate::linalg::tridiagonal_eigen_pair;
    use nalgebra::DMatrix;
    use proptest::prelude::*;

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
}
