//! The exact weighted water level: `pᵢ = [ν aᵢ − bᵢ]⁺` with `Σ pᵢ = P`, which every
//! precoder's power allocation is an instance of (SPEC 6, 8).

/// The exact solution of the weighted water-filling problem
/// `pᵢ = [ν aᵢ − bᵢ]⁺, Σ pᵢ = P` for gains `aᵢ > 0` and floors `bᵢ ≥ 0`; writes `pᵢ` into
/// `powers` and returns the level `ν`.
///
/// Stream i is active iff `ν > tᵢ = bᵢ/aᵢ`. For the active set `{j : tⱼ ≤ tᵢ}` the level is
/// `ν = (P + Σ bⱼ)/Σ aⱼ`, valid iff it lies in `(tᵢ, next threshold]`; exactly one set
/// qualifies because `Σ pᵢ(ν)` is strictly increasing above the lowest threshold. Trying
/// each of the K candidate sets is O(K²) for K ≤ n = 8 streams, needs no sorting buffer and
/// leaves no tolerance. Streams with `aᵢ ≤ 0` or a non-finite floor are unusable and get
/// zero power; with no usable stream or `P = 0` every power is zero and the level is 0.
///
/// With `aᵢ = 1` and `bᵢ = σ²/πᵢ²` this is the classic water-filling of Cover & Thomas.
/// The powers are finally rescaled so that `Σ pᵢ = P` holds to rounding even when the floors
/// are many times the budget and `ν aᵢ − bᵢ` cancels.
pub fn water_fill(gains: &[f64], floors: &[f64], power: f64, powers: &mut [f64]) -> f64 {
    assert!(gains.len() == floors.len() && powers.len() == gains.len());
    let usable = |i: usize| gains[i] > 0.0 && gains[i].is_finite() && floors[i].is_finite();
    powers.fill(0.0);
    if power.is_nan() || power <= 0.0 {
        return 0.0;
    }
    // Each threshold tᵢ = bᵢ/aᵢ, NaN marking an unusable stream, is divided out once for up
    // to `CACHED` streams (every single-follower precoder's), and the candidate sets are
    // summed without branches (an inactive stream adds an exact zero; `min` passes over a
    // NaN): the same sums in the same order as summing the active streams alone.
    const CACHED: usize = 64;
    let n = gains.len();
    let divided = |i: usize| {
        if usable(i) {
            floors[i] / gains[i]
        } else {
            f64::NAN
        }
    };
    let mut cached = [f64::NAN; CACHED];
    if n <= CACHED {
        for (i, t) in cached.iter_mut().enumerate().take(n) {
            *t = divided(i);
        }
    }
    let threshold = |i: usize| if n <= CACHED { cached[i] } else { divided(i) };
    let level = (0..n).find_map(|i| {
        let t = threshold(i);
        if t.is_nan() {
            return None;
        }
        let (mut sum_a, mut sum_b, mut next) = (0.0, 0.0, f64::INFINITY);
        for j in 0..n {
            let tj = threshold(j);
            let active = tj <= t;
            sum_a += if active { gains[j] } else { 0.0 };
            sum_b += if active { floors[j] } else { 0.0 };
            next = next.min(if active { f64::INFINITY } else { tj });
        }
        let nu = (power + sum_b) / sum_a;
        (nu > t && nu <= next).then_some(nu)
    });
    let Some(nu) = level else { return 0.0 };
    // A usable stream is one whose threshold is a number (a finite floor over a finite
    // positive gain is never NaN).
    let usable = |i: usize| {
        if n <= CACHED {
            !cached[i].is_nan()
        } else {
            usable(i)
        }
    };
    for (i, p) in powers.iter_mut().enumerate() {
        if usable(i) {
            *p = (nu * gains[i] - floors[i]).max(0.0);
        }
    }
    // `ν·a − b` cancels when the floors dwarf the budget (relative error ε·b/P); rescaling
    // the active powers restores Σ pᵢ = P to rounding, as the power constraint demands.
    let total: f64 = powers.iter().sum();
    if total > 0.0 {
        let correction = power / total;
        powers.iter_mut().for_each(|p| *p *= correction);
    }
    nu
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
    }

    /// Textbook water-filling examples (noise levels, total power → powers).
    #[test]
    fn water_filling_textbook_examples() {
        let cases: [(&[f64], f64, &[f64]); 3] = [
            (&[1.0, 4.0, 6.0, 3.0], 10.0, &[5.0, 2.0, 0.0, 3.0]),
            (&[5.0, 4.0, 3.0, 6.0], 10.0, &[2.0, 3.0, 4.0, 1.0]),
            (
                &[5.0, 4.0, 3.0, 6.0],
                5.0,
                &[2.0 / 3.0, 5.0 / 3.0, 8.0 / 3.0, 0.0],
            ),
        ];
        for (noise, total, expected) in cases {
            let mut p = vec![0.0; noise.len()];
            water_fill(&vec![1.0; noise.len()], noise, total, &mut p);
            assert!(
                close(&p, expected, 1e-12),
                "{noise:?} {total}: {p:?} vs {expected:?}"
            );
        }
    }

    /// A stream whose gain is negative, −0 or infinite is unusable (documented): it gets no
    /// power, and the level is the one stream's `ν = (P + b)/a`, on either side of the
    /// 64-stream cache.
    #[test]
    fn streams_with_unusable_gains_get_nothing() {
        for pad in [0, 70] {
            for (bad, floor, level) in [
                (-1.0, 0.5, 1.5),
                (f64::INFINITY, 1.0, 2.0),
                (-0.0, 1.0, 2.0),
            ] {
                let mut gains = vec![bad, 1.0];
                let mut floors = vec![floor, floor];
                gains.extend(std::iter::repeat_n(0.0, pad));
                floors.extend(std::iter::repeat_n(1.0, pad));
                let mut p = vec![0.0; gains.len()];
                let nu = water_fill(&gains, &floors, 1.0, &mut p);
                assert_eq!(
                    (nu, p[0], p[1]),
                    (level, 0.0, 1.0),
                    "gain {bad}, {pad} padded"
                );
                assert!(p[2..].iter().all(|&x| x == 0.0));
            }
        }
    }

    /// The KKT conditions (`pᵢ = [νaᵢ − bᵢ]⁺`, `Σpᵢ = P`) on random problems of sizes on
    /// both sides of the cached thresholds, and a problem's level does not depend on which
    /// side it is solved on (the same streams padded with unusable ones beyond 64).
    #[test]
    fn water_filling_meets_its_kkt_conditions_at_every_size() {
        let mut next = crate::test_support::uniform(0x9e37_79b9_7f4a_7c15);
        for n in [1, 5, 8, 64, 65, 200] {
            for _ in 0..20 {
                let gains: Vec<f64> = (0..n).map(|_| 0.1 + next()).collect();
                let floors: Vec<f64> = (0..n).map(|_| 3.0 * next()).collect();
                let power = 0.1 + 5.0 * next();
                let mut p = vec![0.0; n];
                let nu = water_fill(&gains, &floors, power, &mut p);
                let total: f64 = p.iter().sum();
                assert!((total - power).abs() <= 1e-12 * power, "n = {n}");
                for i in 0..n {
                    let kkt = (nu * gains[i] - floors[i]).max(0.0);
                    assert!((p[i] - kkt).abs() <= 1e-12 * power, "n = {n}, stream {i}");
                }
                if n <= 8 {
                    let mut padded_gains = gains.clone();
                    let mut padded_floors = floors.clone();
                    padded_gains.resize(100, 0.0);
                    padded_floors.resize(100, 1.0);
                    let mut q = vec![0.0; 100];
                    assert_eq!(water_fill(&padded_gains, &padded_floors, power, &mut q), nu);
                    assert_eq!(&q[..n], &p[..]);
                }
            }
        }
    }

    #[test]
    fn water_filling_degenerate_cases() {
        let mut p = [0.0; 3];
        assert_eq!(
            water_fill(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0], 0.0, &mut p),
            0.0
        );
        assert_eq!(p, [0.0; 3]);
        // Unusable streams (zero gain, infinite floor) get nothing; the rest takes all.
        water_fill(&[0.0, 1.0, 1.0], &[1.0, f64::INFINITY, 2.0], 3.0, &mut p);
        assert_eq!(p, [0.0, 0.0, 3.0]);
        // Ties: two streams with equal floors share equally.
        water_fill(&[1.0, 1.0, 1.0], &[1.0, 1.0, 9.0], 4.0, &mut p);
        assert!(close(&p, &[2.0, 2.0, 0.0], 1e-15));
    }
}
