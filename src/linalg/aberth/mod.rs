//! The eigenvalues of a small symmetric tridiagonal (2 ≤ n ≤ 8) all at once, one per lane:
//! the Aberth–Ehrlich iteration on the characteristic polynomial, evaluated at every lane in
//! lockstep by the three-term recurrence, then certified by Sturm counts of the same
//! recurrence: a spectral draw's eigenvalues ([`crate::link::Sampling::Spectral`]), which the
//! root-free QL finds one after another, each step waiting on the last.
//!
//! ```text
//! p₀ = 1, p₁ = d₀ − x, p_k = (d_{k−1} − x) p_{k−1} − e²_{k−2} p_{k−2}         p_n = det(T − x)
//! Aberth:  x_j ← x_j − p/(p′ − p S_j),  S_j = Σ_{k≠j} 1/(x_j − x_k)
//! certificate:  #{λ < x_j − τ} = j,  #{λ < x_j + τ} = j + 1,  x_{j+1} − x_j > 2τ
//! ```
//!
//! The lanes are independent until the sum `S_j`, so a round costs about one root-free sweep
//! step's latency per entry while it works on all eigenvalues; convergence is cubic, so the
//! rounds are mostly those that bring every lane near its own eigenvalue, and the start
//! ([`start`]: for the paper's 8×8 fitted guesses, 3.6 rounds a draw; otherwise the arcsine
//! law's quantiles) decides the cost. Neither the start nor the stopping test (a prediction
//! of the next step's error) is trusted; the certificate, not they, makes the result:
//! the counts put `λ_j` (ascending) at or above `x_j − τ` and below `x_j + τ`, so
//! `|λ_j − x_j| ≤ τ` (`τ` a few `εG`, `G` the Gershgorin bound; the disjointness, which
//! also refuses lanes out of order, is a margin the bound does not need), up to the Sturm
//! count's own rounding, which
//! is backward stable (the count of a matrix within a few `εG` of `T`). Anything else — a
//! rejected certificate, no convergence within [`MAX_ROUNDS`], a coupling at deflation
//! level, a non-finite or extreme input, or `n` outside `2..=8` — is left to the root-free
//! QL ([`tridiagonal_eigenvalues`]), whose result (and error) it then is.

use super::{NoConvergence, tridiagonal_eigenvalues};

mod guess8;
mod start;

/// Lanes: the largest order iterated here.
const LANES: usize = 8;
/// Rounds before the iteration gives up and the root-free QL takes over.
const MAX_ROUNDS: u32 = 16;
/// The certificate's half-width `τ`, in units of `εG`.
const TAU: f64 = 8.0;
/// A lane has converged when its predicted error is below `τ/TARGET`.
const TARGET: f64 = 8.0;
/// Gershgorin bounds outside which the input goes to the root-free QL.
const EXTREME: (f64, f64) = (1e-290, 1e290);

/// The eigenvalues (unsorted, into `d`) of the symmetric tridiagonal with diagonal `d` and
/// squared off-diagonal `e2`, as [`tridiagonal_eigenvalues`] takes them (`e2` is scratch):
/// a spectral draw's eigenvalues ([`crate::link::Sampling::Spectral`]). For `2 ≤ n ≤ 8` all at once, one per lane, by
/// the Aberth–Ehrlich iteration on `det(T − x)` (the three-term recurrence and its
/// derivative), then certified by Sturm counts: each value is returned only if exactly the
/// right number of eigenvalues lies below `x_j − τ` and below `x_j + τ`, `τ = 8εG` (`G`
/// Gershgorin's bound on ‖T‖), so `|λ_j − x_j| ≤ 8εG` whatever the start and the stopping
/// test did. Other orders, inputs the lanes refuse (non-finite, extreme, couplings at
/// deflation level) and rejected certificates get the root-free QL, whose result (and
/// error) it then is.
///
/// Run on its own, not stepped beside the prior's eigenproblems as the root-free QL was
/// before it: a round is eight lanes' independent work, which leaves the core little idle
/// time to lend, and beside the prior (a round per rotation of its pair, or four) the two
/// measured the same as one after the other.
pub fn spectrum_eigenvalues(d: &mut [f64], e2: &mut [f64]) -> Result<(), NoConvergence> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has AVX2, the only feature the function enables.
        return unsafe { wide::spectrum_eigenvalues(d, e2) };
    }
    lanes_or_ql(d, e2)
}

/// [`spectrum_eigenvalues`] compiled for AVX2, which holds four lanes in a register where
/// the x86-64 baseline holds two: 27% fewer instructions, a draw 450 → 365 ns here. It
/// enables no FMA, so every operation is the same IEEE one as in the baseline build and
/// the values are the same bit for bit (tested), whichever build a machine runs.
#[cfg(target_arch = "x86_64")]
mod wide {
    use super::{NoConvergence, lanes_or_ql};

    #[target_feature(enable = "avx2")]
    pub(super) fn spectrum_eigenvalues(d: &mut [f64], e2: &mut [f64]) -> Result<(), NoConvergence> {
        lanes_or_ql(d, e2)
    }
}

/// The lanes, or the root-free QL where they refuse (module docs); inlined into each build
/// of [`spectrum_eigenvalues`].
#[inline(always)]
fn lanes_or_ql(d: &mut [f64], e2: &mut [f64]) -> Result<(), NoConvergence> {
    match Lanes::new(d, e2) {
        Ok(mut lanes) => {
            let outcome = lanes.run();
            lanes.conclude(outcome)
        }
        Err((d, e2)) => tridiagonal_eigenvalues(d, e2),
    }
}

/// What a step of the lanes did.
#[derive(Debug, PartialEq)]
enum Advance {
    Going,
    Certified,
    Rejected,
}

/// The Aberth lanes on `T` scaled by a power of two to `G ∈ [1, 2)` (exact, so counts and
/// values scale back exactly); `d` and `e2` stay untouched until the certificate, so that
/// the root-free QL can start from them.
struct Lanes<'a> {
    d: &'a mut [f64],
    e2: &'a mut [f64],
    scaled_d: [f64; LANES],
    scaled_e2: [f64; LANES],
    x: [f64; LANES],
    /// The Gershgorin interval, `τ`, and `2ᵏ` of the scaling (all scaled).
    bounds: (f64, f64),
    tau: f64,
    scale: f64,
    rounds: u32,
    converged: bool,
}

type Refused<'a> = (&'a mut [f64], &'a mut [f64]);

impl<'a> Lanes<'a> {
    /// The lanes, or the input back for the root-free QL (module docs).
    #[inline(always)]
    fn new(d: &'a mut [f64], e2: &'a mut [f64]) -> Result<Self, Refused<'a>> {
        let n = d.len();
        assert!(e2.len() == n, "d and e2 must have the same length");
        if !(2..=LANES).contains(&n) {
            return Err((d, e2));
        }
        // Into fixed lanes first, zero beyond the order, so that the square roots and the
        // scaling below are a few vector instructions; e2[n − 1] (scratch) is never read.
        let (mut dd, mut ee2) = ([0.0; LANES], [0.0; LANES]);
        dd[..n].copy_from_slice(d);
        ee2[..n - 1].copy_from_slice(&e2[..n - 1]);
        let e = ee2.map(f64::sqrt);
        let (mut lo, mut hi, mut g) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
        let mut bad = false;
        for i in 0..n {
            // NaN (from d or a negative e²) makes the radius NaN; min and max would skip it.
            let radius = e[i] + if i > 0 { e[i - 1] } else { 0.0 };
            lo = lo.min(dd[i] - radius);
            hi = hi.max(dd[i] + radius);
            g = g.max(dd[i].abs() + radius);
            bad |= radius.is_nan() | dd[i].is_nan();
        }
        let min_e2 = ee2[..n - 1].iter().fold(f64::INFINITY, |m, &v| m.min(v));
        if bad {
            return Err((d, e2));
        }
        if !(EXTREME.0..=EXTREME.1).contains(&g) {
            return Err((d, e2));
        }
        // 2^−⌊log₂G⌋, exact: the recurrence's |p_k| ≤ (2G)^k then stays far from overflow.
        let scale = f64::from_bits(((1023 - ((g.to_bits() >> 52) as i64 - 1023)) as u64) << 52);
        // A coupling at deflation level (or zero): the decoupled blocks' eigenvalues may
        // coincide, which the lanes cannot separate; QL deflates. Compared after scaling, where
        // (εG)² cannot underflow.
        if min_e2 * scale * scale <= (f64::EPSILON * g * scale).powi(2) {
            return Err((d, e2));
        }
        // Exact: a power of two, and √(e² 4ᵏ) = 2ᵏ √e² (the scaled e² are normal numbers).
        let scaled_d = dd.map(|v| v * scale);
        let scaled_e2 = ee2.map(|v| v * scale * scale);
        let scaled_e = e.map(|v| v * scale);
        let (lo, hi, g) = (lo * scale, hi * scale, g * scale);
        let x = start::starting_points(n, &scaled_d, &scaled_e2, &scaled_e, (lo, hi));
        Ok(Self {
            d,
            e2,
            scaled_d,
            scaled_e2,
            x,
            bounds: (lo, hi),
            tau: TAU * f64::EPSILON * g,
            scale,
            rounds: 0,
            converged: false,
        })
    }

    /// Rounds, then the certificate, until the lanes are certified or rejected.
    #[inline(always)]
    fn run(&mut self) -> Advance {
        loop {
            match self.advance() {
                Advance::Going => {}
                outcome => return outcome,
            }
        }
    }

    /// The result after [`Self::run`]'s `outcome`: the certified values are already in `d`;
    /// after a rejection the root-free QL's, on `d` and `e2` as they were given.
    fn conclude(self, outcome: Advance) -> Result<(), NoConvergence> {
        match outcome {
            Advance::Certified => Ok(()),
            _ => tridiagonal_eigenvalues(self.d, self.e2),
        }
    }

    /// One round, or the certificate once the rounds have converged.
    #[inline(always)]
    fn advance(&mut self) -> Advance {
        match self.d.len() {
            2 => self.advance_n::<2>(),
            3 => self.advance_n::<3>(),
            4 => self.advance_n::<4>(),
            5 => self.advance_n::<5>(),
            6 => self.advance_n::<6>(),
            7 => self.advance_n::<7>(),
            8 => self.advance_n::<8>(),
            _ => unreachable!("Lanes::new takes 2 ≤ n ≤ 8"),
        }
    }

    #[inline(always)]
    fn advance_n<const N: usize>(&mut self) -> Advance {
        let d: &[f64; N] = self.scaled_d.first_chunk().expect("N ≤ LANES");
        let e2: &[f64; N] = self.scaled_e2.first_chunk().expect("N ≤ LANES");
        let x: [f64; N] = *self.x.first_chunk().expect("N ≤ LANES");
        if self.converged {
            if !certify(d, e2, x, self.tau) {
                return Advance::Rejected;
            }
            for (out, value) in self.d.iter_mut().zip(x) {
                *out = value / self.scale;
            }
            return Advance::Certified;
        }
        self.rounds += 1;
        let Some((mut y, converged)) = aberth_round(d, e2, x, self.tau / TARGET) else {
            return Advance::Rejected;
        };
        // Real lanes can cycle about a pair of roots they share; they keep their order and the
        // interval while they cannot.
        let (lo, hi) = self.bounds;
        let ordered = y.windows(2).fold(true, |ok, w| ok & (w[0] < w[1]));
        if !(ordered & y.iter().fold(true, |ok, &v| ok & (v > lo) & (v < hi))) {
            y = redistribute(d, e2, y, self.bounds);
        }
        self.x[..N].copy_from_slice(&y);
        self.converged = converged;
        if !converged && self.rounds >= MAX_ROUNDS {
            return Advance::Rejected;
        }
        Advance::Going
    }
}

/// One Aberth round from `x`: the new values and whether every lane's predicted error is
/// below `target`; `None` if a step is not finite.
#[inline(always)]
fn aberth_round<const N: usize>(
    d: &[f64; N],
    e2: &[f64; N],
    x: [f64; N],
    target: f64,
) -> Option<([f64; N], bool)> {
    let (p, dp) = characteristic(d, e2, &x);
    // Δ = p/(p′ − p S) = p f/(p′ f − p f′), f = ∏_{k≠j}(x_j − x_k), f′ = f S: one division
    // a lane. f and f′ by forward-mode differentiation of the product, factor by factor.
    let (mut f, mut df) = ([1.0; N], [0.0; N]);
    for k in 0..N {
        let a: [f64; N] = std::array::from_fn(|j| if j == k { 1.0 } else { x[j] - x[k] });
        df = std::array::from_fn(|j| df[j] * a[j] + if j == k { 0.0 } else { f[j] });
        f = std::array::from_fn(|j| f[j] * a[j]);
    }
    let delta: [f64; N] = std::array::from_fn(|j| p[j] * f[j] / (dp[j] * f[j] - p[j] * df[j]));
    if !delta.iter().fold(true, |ok, v| ok & v.is_finite()) {
        return None;
    }
    let largest = delta.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    // The error after the step is about Δ_j² Σ_k Δ_k/(x_j − x_k)², at most
    // Δ_j² max|Δ| (N − 1)/gap_j², gap_j the distance from x_j to the nearest other lane.
    // Lane by lane with an early exit: in all but the last rounds the first lane already
    // fails, and the gaps are not computed.
    let converged = (0..N).all(|j| {
        let gap2 = (0..N)
            .filter(|&k| k != j)
            .map(|k| (x[j] - x[k]).powi(2))
            .fold(f64::INFINITY, f64::min);
        let predicted = delta[j] * delta[j] * largest * (N - 1) as f64;
        delta[j].abs() <= target || predicted <= target * gap2
    });
    Some((std::array::from_fn(|j| x[j] - delta[j]), converged))
}

/// Lanes that went astray (out of order or out of the Gershgorin interval `(lo, hi)`)
/// reassigned by Sturm counts at their sorted values: lane `j` stays where it lies between
/// eigenvalues `j − 1` and `j + 1`, and otherwise moves into the interval between lanes that
/// holds eigenvalue `j`, at the fraction of it that the eigenvalue's rank there gives.
#[cold]
#[inline(never)]
fn redistribute<const N: usize>(
    d: &[f64; N],
    e2: &[f64; N],
    mut x: [f64; N],
    (lo, hi): (f64, f64),
) -> [f64; N] {
    for v in x.iter_mut() {
        *v = v.clamp(lo, hi);
    }
    x.sort_unstable_by(f64::total_cmp);
    let below = sturm_counts(d, e2, &x);
    let mut y = x;
    for (j, value) in y.iter_mut().enumerate() {
        let j = j as u64;
        if below[j as usize] == j || below[j as usize] == j + 1 {
            continue;
        }
        let m = below.iter().position(|&c| c > j).unwrap_or(N);
        let (a, from) = if m == 0 {
            (lo, 0)
        } else {
            (x[m - 1], below[m - 1])
        };
        let (b, to) = if m == N {
            (hi, N as u64)
        } else {
            (x[m], below[m])
        };
        let (roots, rank) = (to.saturating_sub(from).max(1), j.saturating_sub(from));
        *value = a + (b - a) * ((rank as f64 + 0.5) / roots as f64).min(1.0);
    }
    y
}

/// `p_N(x)` and `p_N′(x)` at every lane's `x` (module docs).
#[inline(always)]
fn characteristic<const N: usize>(
    d: &[f64; N],
    e2: &[f64; N],
    x: &[f64; N],
) -> ([f64; N], [f64; N]) {
    let (mut p0, mut dp0) = ([1.0; N], [0.0; N]);
    let (mut p1, mut dp1): ([f64; N], _) = (std::array::from_fn(|j| d[0] - x[j]), [-1.0; N]);
    for k in 1..N {
        let (dk, ek) = (d[k], e2[k - 1]);
        let t: [f64; N] = std::array::from_fn(|j| dk - x[j]);
        let p2 = std::array::from_fn(|j| t[j] * p1[j] - ek * p0[j]);
        let dp2 = std::array::from_fn(|j| t[j] * dp1[j] - (p1[j] + ek * dp0[j]));
        (p0, p1, dp0, dp1) = (p1, p2, dp1, dp2);
    }
    (p1, dp1)
}

/// The certificate (module docs): whether every `[x_j − τ, x_j + τ]` holds exactly one
/// eigenvalue of `T` and the intervals are disjoint and ascending (then the `j`-th holds
/// `λ_j`, so `|λ_j − x_j| ≤ τ`). No sort: lanes out of order are refused.
#[inline(always)]
fn certify<const N: usize>(d: &[f64; N], e2: &[f64; N], x: [f64; N], tau: f64) -> bool {
    let below = sturm_counts(d, e2, &x.map(|v| v - tau));
    let above = sturm_counts(d, e2, &x.map(|v| v + tau));
    let separated = x
        .windows(2)
        .fold(true, |ok, w| ok & (w[1] - w[0] > 2.0 * tau));
    let one_each = (0..N).fold(true, |ok, j| {
        ok & (below[j] == j as u64) & (above[j] == j as u64 + 1)
    });
    separated & one_each
}

/// The number of eigenvalues below each lane's `x`: the sign changes of the recurrence
/// `p₀, …, p_N` (couplings `e²` > 0). A zero `p_k` with `k < N` counts one change whatever
/// the sign of its zero, as `p_{k−1}` and `p_{k+1} = −e² p_{k−1}` have opposite signs.
#[inline(always)]
fn sturm_counts<const N: usize>(d: &[f64; N], e2: &[f64; N], x: &[f64; N]) -> [u64; N] {
    let (mut p0, mut p1): ([f64; N], [f64; N]) = ([1.0; N], std::array::from_fn(|j| d[0] - x[j]));
    let mut count = p1.map(|p| p.to_bits() >> 63);
    for k in 1..N {
        let (dk, ek) = (d[k], e2[k - 1]);
        let p2: [f64; N] = std::array::from_fn(|j| (dk - x[j]) * p1[j] - ek * p0[j]);
        count = std::array::from_fn(|j| count[j] + ((p2[j].to_bits() ^ p1[j].to_bits()) >> 63));
        (p0, p1) = (p1, p2);
    }
    count
}

#[cfg(test)]
mod tests;
