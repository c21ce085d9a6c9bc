//! Where the Aberth lanes start. The iteration converges cubically once every lane is
//! nearer its own eigenvalue than the others', so the rounds a draw takes are mostly the
//! ones that bring the lanes there: a start within a fraction of a gap saves most of them.
//!
//! ```text
//! n = 8:      x = Gᵀ·(d, e, c₂/μ, c₃/μ², c₄/μ³)             the fitted guesses (guess8.rs)
//! otherwise:  x_j = μ − √2·s·cos(π(j + ½)/n)                 the arcsine law's quantiles
//! ```
//!
//! Neither is trusted: a start that is not strictly increasing inside the Gershgorin
//! interval is replaced by the next one down (the arcsine points, then the interval's own
//! Chebyshev points), and whatever the start, only the Sturm certificate makes a result.

use super::LANES;
use super::guess8::GUESS8;

/// Starting points for the lanes of the (scaled) tridiagonal of order `n` with diagonal `d`,
/// squared couplings `e2` and couplings `e` (all zero from `n − 1` on): strictly increasing
/// inside the Gershgorin interval `(lo, hi)` (module docs); entries from `n` on are zero.
#[inline(always)]
pub(super) fn starting_points(
    n: usize,
    d: &[f64; LANES],
    e2: &[f64; LANES],
    e: &[f64; LANES],
    (lo, hi): (f64, f64),
) -> [f64; LANES] {
    let moments = Moments::of(n, d, e2);
    if n == LANES {
        let x = regression_guesses(d, e, &moments);
        if usable(&x, n, (lo, hi)) {
            return x;
        }
    }
    // The quantiles of the arcsine law with the spectrum's mean μ and variance s², which
    // place lanes near both ends, where the extreme eigenvalues are; or those of the
    // Gershgorin interval if they leave it.
    let half_width = (2.0 * moments.c2).max(0.0).sqrt();
    let (mut centre, mut half) = (moments.m1, half_width);
    if !(centre - half > lo && centre + half < hi) {
        (centre, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
    }
    std::array::from_fn(|j| {
        let t = (std::f64::consts::PI * (j as f64 + 0.5) / n as f64).cos();
        if j < n { centre - half * t } else { 0.0 }
    })
}

/// Whether the first `n` guesses are strictly increasing inside `(lo, hi)` (false on NaN).
fn usable(x: &[f64; LANES], n: usize, (lo, hi): (f64, f64)) -> bool {
    let ordered = x[..n].windows(2).fold(true, |ok, w| ok & (w[0] < w[1]));
    let inside = x[..n].iter().fold(true, |ok, &v| ok & (v > lo) & (v < hi));
    ordered && inside
}

/// The spectrum's mean and central moments, from `tr Tᵏ = Σ λᵏ`, `k ≤ 4`, which the
/// tridiagonal gives in closed form (each `(Tᵏ)ᵢᵢ` a short sum of products of neighbours).
struct Moments {
    m1: f64,
    c2: f64,
    c3: f64,
    c4: f64,
}

impl Moments {
    /// `tr T/n`, and the central moments from `tr T²`, `tr T³`, `tr T⁴` (`e2[n − 1] = 0`):
    ///
    /// ```text
    /// (T²)ᵢᵢ summed:  dᵢ² + 2e²ᵢ      (T³):  dᵢ³ + 3e²ᵢ(dᵢ + dᵢ₊₁)
    /// (T⁴):           dᵢ⁴ + e²ᵢ(4(dᵢ² + dᵢdᵢ₊₁ + dᵢ₊₁²) + 2e²ᵢ + 4e²ᵢ₊₁)
    /// ```
    #[inline(always)]
    fn of(n: usize, d: &[f64; LANES], e2: &[f64; LANES]) -> Self {
        let (mut s1, mut s2, mut s3, mut s4) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..LANES {
            // Entries from n on are zero, so the sums may run over all lanes.
            let (a, b, c, next) = (d[i], d[(i + 1) % LANES], e2[i], e2[(i + 1) % LANES]);
            let a2 = a * a;
            s1 += a;
            s2 += a2 + 2.0 * c;
            s3 += a2 * a + 3.0 * c * (a + b);
            s4 += a2 * a2 + c * (4.0 * (a2 + a * b + b * b) + 2.0 * c + 4.0 * next);
        }
        let inv_n = 1.0 / n as f64;
        let (m1, m2, m3, m4) = (s1 * inv_n, s2 * inv_n, s3 * inv_n, s4 * inv_n);
        Self {
            m1,
            c2: m2 - m1 * m1,
            c3: m3 - m1 * (3.0 * m2 - 2.0 * m1 * m1),
            c4: m4 - m1 * (4.0 * m3 - m1 * (6.0 * m2 - 3.0 * m1 * m1)),
        }
    }
}

/// The fitted 8×8 guesses ([`GUESS8`]), ascending; not finite if `μ = 0`, which
/// [`usable`] then refuses.
#[inline(always)]
fn regression_guesses(d: &[f64; LANES], e: &[f64; LANES], m: &Moments) -> [f64; LANES] {
    let inv_mu = 1.0 / m.m1;
    let features = [
        m.c2 * inv_mu,
        m.c3 * inv_mu * inv_mu,
        m.c4 * inv_mu * inv_mu * inv_mu,
    ];
    // Three partial sums, so that the diagonal's (ready first) need not wait for the square
    // roots of the couplings or for the moments.
    let (mut xd, mut xe, mut xm) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
    for i in 0..LANES {
        for j in 0..LANES {
            xd[j] += GUESS8[i][j] * d[i];
        }
    }
    for i in 0..LANES - 1 {
        for j in 0..LANES {
            xe[j] += GUESS8[LANES + i][j] * e[i];
        }
    }
    for (k, f) in features.iter().enumerate() {
        for j in 0..LANES {
            xm[j] += GUESS8[2 * LANES - 1 + k][j] * f;
        }
    }
    std::array::from_fn(|j| (xd[j] + xe[j]) + xm[j])
}
