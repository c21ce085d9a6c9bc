//! The eigenvalues alone of a symmetric tridiagonal matrix given by its diagonal and the
//! squares of its off-diagonal: the root-free QL iteration of Pal, Walker and Kahan (LAPACK
//! `dsterf`), for spectral sampling ([`crate::link::Sampling::Spectral`]), which needs a channel's squared singular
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
//! `p = x²/(r·p′) = γ·(x/p′)` with `x = p′(dᵢ − σ) − e²ᵢγ′`, so that `x` and `1/p′` are formed
//! while `1/r` is, and each step waits on one addition, one division and one product
//! (dsterf's has two divisions and four products in its chain).

use super::ql::{MAX_SWEEPS, NoConvergence, symmetric_2x2};

/// The eigenvalues (unsorted, into `d`) of the symmetric tridiagonal matrix with diagonal `d`
/// and squared off-diagonal `e2` (`e2[i] = eᵢ²` couples `i` and `i + 1`, all `≥ 0`;
/// `e2.len() == d.len()`, its last entry is scratch), by the root-free QL iteration with
/// Wilkinson shifts (module docs). `e2` is overwritten.
///
/// The deflation test is [`super::tridiagonal_eigen`]'s, squared, so both take the same
/// sweeps and reach the same absolute accuracy, `O(ε‖T‖)`. The iteration squares what it is
/// given (`p = γ²`, `x = p(dᵢ − σ)`, of the order of ‖T‖³), so a matrix whose norm is far
/// from 1 (beyond 10^±50; a channel's squared singular values are of the order of `N_F N_L`) is first
/// scaled by a power of two, exactly, as LAPACK's `dsterf` does. A negative or non-finite
/// input is [`NoConvergence`].
pub fn tridiagonal_eigenvalues(d: &mut [f64], e2: &mut [f64]) -> Result<(), NoConvergence> {
    root_free_ql(d, e2).map(|_| ())
}

/// Squared norms inside which the iteration runs on the matrix as given.
const UNSCALED: (f64, f64) = (1e-100, 1e100);

/// [`tridiagonal_eigenvalues`], returning its number of sweeps (the closed-form 2×2 steps
/// included), for the tests.
#[inline(always)]
fn root_free_ql(d: &mut [f64], e2: &mut [f64]) -> Result<usize, NoConvergence> {
    let Some(factor) = into_range(d, e2)? else {
        return Ok(0);
    };
    let mut lane = RootFreeLane::new(d, e2);
    let mut sweeping = lane.next_sweep()?;
    while sweeping {
        while lane.step() {}
        sweeping = lane.next_sweep()?;
    }
    let total = lane.total;
    out_of_range(d, factor);
    Ok(total)
}

/// Checks the input and brings a matrix whose norm is far from 1 near it by an exact power of
/// two (see [`tridiagonal_eigenvalues`]): `Some(factor)` applied, 1 if none, or `None` when
/// there is nothing to iterate (an empty or a zero matrix, whose eigenvalues are `d`).
#[inline(always)]
fn into_range(d: &mut [f64], e2: &mut [f64]) -> Result<Option<f64>, NoConvergence> {
    let n = d.len();
    assert!(e2.len() == n, "d and e2 must have the same length");
    if n == 0 {
        return Ok(None);
    }
    if !(e2[..n - 1].iter().all(|&x| x >= 0.0 && x.is_finite()) && super::all_finite(d)) {
        return Err(NoConvergence);
    }
    let norm2 = d
        .iter()
        .map(|x| x * x)
        .chain(e2[..n - 1].iter().copied())
        .fold(0.0, f64::max);
    if norm2 == 0.0 {
        return Ok(None);
    }
    if (UNSCALED.0..=UNSCALED.1).contains(&norm2) {
        return Ok(Some(1.0));
    }
    // ‖T‖ → about 1 by 2ᵏ: exact, and undone on the eigenvalues.
    let norm = d
        .iter()
        .map(|x| x.abs())
        .chain(e2[..n - 1].iter().map(|x| x.sqrt()))
        .fold(0.0, f64::max);
    let k = -(norm.log2().round() as i32);
    let factor = 2f64.powi(k);
    d.iter_mut().for_each(|x| *x *= factor);
    e2.iter_mut().for_each(|x| *x = *x * factor * factor);
    Ok(Some(factor))
}

/// Undoes [`into_range`]'s scaling on the eigenvalues.
#[inline(always)]
fn out_of_range(d: &mut [f64], factor: f64) {
    if factor != 1.0 {
        d.iter_mut().for_each(|x| *x /= factor);
    }
}

/// The root-free QL iteration (module docs) as a state machine: [`Self::next_sweep`]
/// deflates, finishes 2×2 blocks in closed form and sets up the next sweep's Wilkinson
/// shift; [`Self::step`] makes one step of it, from the bottom of the block up.
struct RootFreeLane<'a> {
    d: &'a mut [f64],
    e2: &'a mut [f64],
    /// The eigenvalue being found, and the sweeps spent on it.
    l: usize,
    sweeps: usize,
    total: usize,
    /// The sweep in progress: the block `l..=m`, the next step's index plus one, and the
    /// iteration's running quantities.
    m: usize,
    i: usize,
    shift: f64,
    c: f64,
    s: f64,
    gamma: f64,
    p: f64,
}

impl<'a> RootFreeLane<'a> {
    /// The lane on an input [`into_range`] accepted.
    #[inline(always)]
    fn new(d: &'a mut [f64], e2: &'a mut [f64]) -> Self {
        let n = d.len();
        e2[n - 1] = 0.0;
        // Large entries at the bottom, where QL deflates last (see `tridiagonal_eigen`).
        if d[n - 1].abs() < d[0].abs() {
            d.reverse();
            e2[..n - 1].reverse();
        }
        Self {
            d,
            e2,
            l: 0,
            sweeps: 0,
            total: 0,
            m: 0,
            i: 0,
            shift: 0.0,
            c: 0.0,
            s: 0.0,
            gamma: 0.0,
            p: 0.0,
        }
    }

    /// Deflates what has converged and sets up the next sweep: `Ok(true)` with a sweep to
    /// step, `Ok(false)` once every eigenvalue is found.
    #[inline(always)]
    fn next_sweep(&mut self) -> Result<bool, NoConvergence> {
        const EPS2: f64 = f64::EPSILON * f64::EPSILON;
        let (d, e2) = (&mut *self.d, &mut *self.e2);
        let n = d.len();
        while self.l < n {
            let l = self.l;
            let mut m = l;
            while m + 1 < n {
                let scale = d[m].abs() + d[m + 1].abs();
                if e2[m] <= EPS2 * scale * scale {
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
            if self.sweeps > MAX_SWEEPS || !d[l].is_finite() || !e2[l].is_finite() {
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
            // one square root and one division (dsterf's form calls hypot, a slow libm call;
            // in range, δ² + e² cannot overflow).
            let delta = 0.5 * (d[l + 1] - d[l]);
            self.shift = d[l] - e2[l] / (delta + (delta * delta + e2[l]).sqrt().copysign(delta));
            (self.c, self.s) = (1.0, 0.0);
            self.gamma = d[m] - self.shift;
            self.p = self.gamma * self.gamma;
            self.m = m;
            self.i = m;
            return Ok(true);
        }
        Ok(false)
    }

    /// One step of the sweep in progress; `false` once the sweep is done.
    #[inline(always)]
    fn step(&mut self) -> bool {
        let (d, e2) = (&mut *self.d, &mut *self.e2);
        let (l, m, shift) = (self.l, self.m, self.shift);
        self.i -= 1;
        let i = self.i;
        // e2[i] > 0 inside an unreduced block, so r > 0.
        let (bb, p) = (e2[i], self.p);
        let r = p + bb;
        if i != m - 1 {
            e2[i + 1] = self.s * r;
        }
        let (old_c, old_gamma, alpha) = (self.c, self.gamma, d[i]);
        if p >= f64::MIN_POSITIVE {
            let (inverse_r, inverse_p) = (1.0 / r, 1.0 / p);
            let x = p * (alpha - shift) - bb * old_gamma;
            self.c = p * inverse_r;
            self.s = bb * inverse_r;
            self.gamma = x * inverse_r;
            // γ²/c = x²/(r·p′) = γ·(x/p′), formed without x², which would overflow.
            self.p = self.gamma * (x * inverse_p);
        } else {
            self.c = p / r;
            self.s = bb / r;
            self.gamma = self.c * (alpha - shift) - self.s * old_gamma;
            self.p = if self.c != 0.0 {
                self.gamma * self.gamma / self.c
            } else {
                old_c * bb
            };
        }
        d[i + 1] = old_gamma + (alpha - self.gamma);
        if i > l {
            return true;
        }
        e2[l] = self.s * self.p;
        d[l] = shift + self.gamma;
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::tridiagonal_eigen;
    use nalgebra::DMatrix;

    use crate::test_support::uniform;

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
        let mut next = uniform(7);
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
        let mut uniform = uniform(11);
        let mut next = || uniform() + 0.01;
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

    /// The Dumitriu–Edelman tridiagonals of 8×8 complex Gaussian matrices, `BᵀB` from
    /// `B_ii² ~ Gamma(8 − i)`, `B_{i,i+1}² ~ Gamma(7 − i)`: as `(d, e²)`.
    fn laguerre_tridiagonals(count: usize) -> Vec<(Vec<f64>, Vec<f64>)> {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Gamma};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(21);
        let mut gamma = |k: usize| Gamma::new(k as f64, 1.0).unwrap().sample(&mut rng);
        (0..count)
            .map(|_| {
                let q: Vec<f64> = (0..8).map(|i| gamma(8 - i)).collect();
                let eps: Vec<f64> = (0..8)
                    .map(|i| if i < 7 { gamma(7 - i) } else { 0.0 })
                    .collect();
                let d = (0..8)
                    .map(|i| q[i] + if i > 0 { eps[i - 1] } else { 0.0 })
                    .collect();
                let e2 = (0..8).map(|i| q[i] * eps[i]).collect();
                (d, e2)
            })
            .collect()
    }

    /// The root-free iteration takes the sweeps of the iteration with vectors on the same
    /// matrices — the same Wilkinson shift, deflation test and closed-form 2×2 blocks, so
    /// the same count but for rare rounding ties — and that count is about two sweeps per
    /// eigenvalue (cubic convergence). A slower shift, a missed deflation or a lost 2×2 step
    /// shows as more sweeps; a miscounted one as fewer.
    #[test]
    fn it_takes_the_sweeps_of_the_iteration_with_vectors() {
        let sample = laguerre_tridiagonals(2000);
        let (mut root_free, mut with_vectors) = (0, 0);
        for (d, e2) in &sample {
            let (mut d1, mut e1) = (d.clone(), e2.iter().map(|x| x.sqrt()).collect::<Vec<_>>());
            let mut z = DMatrix::<f64>::zeros(0, 8);
            with_vectors += crate::linalg::ql_iteration(&mut d1, &mut e1, &mut z).unwrap();
            let (mut d2, mut e22) = (d.clone(), e2.clone());
            root_free += root_free_ql(&mut d2, &mut e22).unwrap();
            for (a, b) in sorted(d1).iter().zip(&sorted(d2)) {
                assert!((a - b).abs() <= 1e-13 * 100.0);
            }
        }
        let per_matrix = root_free as f64 / sample.len() as f64;
        let difference = (root_free as f64 - with_vectors as f64).abs() / with_vectors as f64;
        assert!(
            difference < 0.005,
            "{root_free} sweeps against {with_vectors}"
        );
        assert!(
            (12.0..17.0).contains(&per_matrix),
            "{per_matrix} sweeps per 8×8 matrix"
        );
    }

    /// The last entry of `e2` is scratch: whatever it holds is ignored. A scaled matrix has
    /// the scaled eigenvalues, beyond 10^±90 through the exact scaling by a power of two (in
    /// the same sweeps), down to 10⁻¹⁵⁵, where the couplings' squares are subnormal, to the
    /// precision they keep.
    #[test]
    fn scratch_is_ignored_and_any_scale_is_solved() {
        let (d, e2) = laguerre_tridiagonals(1).remove(0);
        let (mut d0, mut e0) = (d.clone(), e2.clone());
        let sweeps = root_free_ql(&mut d0, &mut e0).unwrap();
        for junk in [f64::NAN, -1.0, f64::INFINITY] {
            let (mut d1, mut e1) = (d.clone(), e2.clone());
            e1[7] = junk;
            assert_eq!(root_free_ql(&mut d1, &mut e1), Ok(sweeps));
            assert_eq!(d1, d0);
            // On a matrix that is scaled first, too: the scaling reads no scratch either.
            let huge = 2f64.powi(400);
            let mut d2: Vec<f64> = d.iter().map(|x| x * huge).collect();
            let mut e22: Vec<f64> = e2.iter().map(|x| x * huge * huge).collect();
            e22[7] = junk;
            assert_eq!(root_free_ql(&mut d2, &mut e22), Ok(sweeps));
            assert!(d2.iter().zip(&d0).all(|(a, b)| a / huge == *b), "{junk}");
        }
        let scale = 1e98;
        let (mut d2, mut e22): (Vec<f64>, Vec<f64>) = (
            d.iter().map(|x| x * scale).collect(),
            e2.iter().map(|x| x * scale * scale).collect(),
        );
        assert_eq!(root_free_ql(&mut d2, &mut e22), Ok(sweeps));
        for (a, b) in sorted(d2).iter().zip(&sorted(d0.clone())) {
            assert!((a / scale - b).abs() <= 1e-12 * 100.0, "{a} vs {b}");
        }
        // Tiny entries make p = γ² subnormal: the steps take the guarded form, c = p/r.
        let tiny = 1e-155;
        let (mut d3, mut e3): (Vec<f64>, Vec<f64>) = (
            d.iter().map(|x| x * tiny).collect(),
            e2.iter().map(|x| x * tiny * tiny).collect(),
        );
        root_free_ql(&mut d3, &mut e3).unwrap();
        for (a, b) in sorted(d3).iter().zip(&sorted(d0.clone())) {
            assert!((a / tiny - b).abs() <= 1e-9 * 100.0, "{a} vs {b}");
        }
        // Beyond 10^±90 the matrix is scaled first: the same eigenvalues, scaled back.
        for scale in [1e120, 1e-150, 1e150] {
            let (mut d4, mut e4): (Vec<f64>, Vec<f64>) = (
                d.iter().map(|x| x * scale).collect(),
                e2.iter().map(|x| x * scale * scale).collect(),
            );
            root_free_ql(&mut d4, &mut e4).unwrap();
            for (a, b) in sorted(d4).iter().zip(&sorted(d0.clone())) {
                assert!(
                    (a / scale - b).abs() <= 1e-12 * 100.0,
                    "{scale}: {a} vs {b}"
                );
            }
        }
        let (mut zero, mut e5) = (vec![0.0; 4], vec![0.0; 4]);
        assert_eq!(root_free_ql(&mut zero, &mut e5), Ok(0));
        assert_eq!(zero, vec![0.0; 4]);
    }

    /// Random tridiagonals at every scale whose squared couplings are representable, from
    /// 10⁻¹⁵⁰ to 10¹⁵⁰ (the unscaled window and both sides of it), and small-integer ones,
    /// whose steps often take the guarded form (`p = 0`): the eigenvalues of nalgebra's dense
    /// solver, to `O(ε‖T‖)`, from this iteration and from the QL iteration with vectors.
    #[test]
    fn every_scale_and_integer_matrices_agree_with_the_iteration_with_vectors() {
        let mut uniform = uniform(5);
        let mut next = || uniform() - 0.5;
        let check = |d: Vec<f64>, e: Vec<f64>, what: &str| {
            let n = d.len();
            // nalgebra's dense symmetric solver: another algorithm, the independent truth.
            let dense = DMatrix::from_fn(n, n, |i, j| match (i, j) {
                _ if i == j => d[i],
                _ if j == i + 1 => e[i],
                _ if i == j + 1 => e[j],
                _ => 0.0,
            });
            let expected = sorted(dense.symmetric_eigenvalues().iter().copied().collect());
            let mut d1 = d.clone();
            let mut e1 = e.clone();
            let mut z = DMatrix::<f64>::zeros(0, n);
            crate::linalg::ql_iteration(&mut d1, &mut e1, &mut z).unwrap();
            let (mut d2, mut e2) = (d.clone(), e.iter().map(|x| x * x).collect::<Vec<_>>());
            tridiagonal_eigenvalues(&mut d2, &mut e2).unwrap();
            let norm = d.iter().chain(&e).map(|x| x.abs()).fold(0.0, f64::max);
            for ((a, b), c) in sorted(d1).iter().zip(&sorted(d2)).zip(&expected) {
                assert!(
                    (b - c).abs() <= 4e-13 * norm,
                    "{what}: root-free {b:e} vs {c:e}"
                );
                assert!(
                    (a - c).abs() <= 4e-13 * norm,
                    "{what}: with vectors {a:e} vs {c:e}"
                );
            }
        };
        for scale in [
            1e-150, 1e-100, 1e-55, 1e-50, 1e-20, 1.0, 1e20, 1e50, 1e100, 1e150,
        ] {
            for case in 0..200 {
                let n = 1 + case % 10;
                let d = (0..n).map(|_| next() * scale).collect();
                let e = (0..n).map(|_| next() * scale).collect();
                check(d, e, &format!("scale {scale} case {case}"));
            }
        }
        for case in 0..20_000 {
            let n = 3 + case % 6;
            let d = (0..n)
                .map(|_| ((next() + 0.5) * 5.0).floor() - 2.0)
                .collect();
            let e = (0..n).map(|_| ((next() + 0.5) * 3.0).floor()).collect();
            check(d, e, &format!("integer case {case}"));
        }
    }

    /// A step whose γ is exactly zero (the shift hits `dₘ`) takes the guarded form
    /// (`p = 0`, `c = 0`): still the eigenvalues of the matrix, against nalgebra's solver.
    #[test]
    fn a_zero_step_takes_the_guarded_form() {
        // [[0, 1], [1, 0]] gives the shift −1 = d₂.
        for extra in [vec![], vec![0.5], vec![0.5, 2.0]] {
            let mut d = vec![0.0, 0.0, -1.0];
            d.extend(&extra);
            let n = d.len();
            let off: Vec<f64> = (0..n).map(|i| if i + 1 < n { 1.0 } else { 0.0 }).collect();
            let dense = DMatrix::from_fn(n, n, |i, j| {
                if i == j {
                    d[i]
                } else if j == i + 1 {
                    off[i]
                } else if i == j + 1 {
                    off[j]
                } else {
                    0.0
                }
            });
            let expected = sorted(dense.symmetric_eigenvalues().iter().copied().collect());
            let (mut d1, mut e1) = (d.clone(), off.iter().map(|x| x * x).collect::<Vec<_>>());
            tridiagonal_eigenvalues(&mut d1, &mut e1).unwrap();
            for (a, b) in sorted(d1).iter().zip(&expected) {
                assert!((a - b).abs() <= 1e-14 * 4.0, "{n}: {a} vs {b}");
            }
        }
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
