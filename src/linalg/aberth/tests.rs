use super::*;
use crate::linalg::tridiagonal_eigenvalues;
use rand::SeedableRng;
use rand_distr::{Distribution, Gamma};
use rand_xoshiro::Xoshiro256PlusPlus;

/// The agreement bound with the root-free QL, in units of `εG`: the certificate's `τ`
/// (8) plus the QL's own `O(εG)` error and the Sturm count's rounding.
const AGREEMENT: f64 = 16.0;

/// The Dumitriu–Edelman tridiagonal of an `m × n` Wishart matrix (`m ≥ n`), from its
/// bidiagonal's squares `q` (diagonal) and `ε` (superdiagonal), `d = q + ε₋₁`, `e² = qε`.
fn wishart(rng: &mut Xoshiro256PlusPlus, m: usize, n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut gamma = |k: usize| Gamma::new(k as f64, 1.0).unwrap().sample(rng);
    let q: Vec<f64> = (0..n).map(|i| gamma(m - i)).collect();
    let eps: Vec<f64> = (0..n)
        .map(|i| if i + 1 < n { gamma(n - 1 - i) } else { 0.0 })
        .collect();
    bidiagonal_gram(&q, &eps)
}

fn bidiagonal_gram(q: &[f64], eps: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let d = (0..q.len()).map(|i| q[i] + if i > 0 { eps[i - 1] } else { 0.0 });
    (d.collect(), q.iter().zip(eps).map(|(a, b)| a * b).collect())
}

/// Gershgorin's bound on ‖T‖.
fn gershgorin(d: &[f64], e2: &[f64]) -> f64 {
    let e = |i: usize| if i < d.len() - 1 { e2[i].sqrt() } else { 0.0 };
    (0..d.len())
        .map(|i| d[i].abs() + e(i) + if i > 0 { e(i - 1) } else { 0.0 })
        .fold(0.0, f64::max)
}

fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

/// [`spectrum_eigenvalues`]: its result, its eigenvalues sorted, and whether the lanes'
/// certificate (not the root-free QL) gave them.
fn solve(d: &[f64], e2: &[f64]) -> (Result<(), NoConvergence>, Vec<f64>, bool) {
    let (mut d, mut e2) = (d.to_vec(), e2.to_vec());
    let certified = match Lanes::new(&mut d.clone(), &mut e2.clone()) {
        Ok(mut lanes) => lanes.run() == Advance::Certified,
        Err(_) => false,
    };
    (spectrum_eigenvalues(&mut d, &mut e2), sorted(d), certified)
}

/// [`solve`] against the root-free QL: the same result, and eigenvalues within
/// `AGREEMENT·εG`; returns whether the lanes were certified.
fn agrees(d: &[f64], e2: &[f64], what: &str) -> bool {
    agreement(d, e2, what).0
}

/// [`agrees`], and the largest difference from the root-free QL in units of `εG`.
fn agreement(d: &[f64], e2: &[f64], what: &str) -> (bool, f64) {
    let (result, values, certified) = solve(d, e2);
    let (mut reference, mut scratch) = (d.to_vec(), e2.to_vec());
    assert_eq!(
        result,
        tridiagonal_eigenvalues(&mut reference, &mut scratch),
        "{what}"
    );
    let unit = f64::EPSILON * gershgorin(d, e2);
    let mut worst = 0.0f64;
    for (a, b) in values
        .iter()
        .zip(&sorted(reference))
        .filter(|_| result.is_ok())
    {
        assert!((a - b).abs() <= AGREEMENT * unit, "{what}: {a:e} vs {b:e}");
        worst = worst.max((a - b).abs() / unit);
    }
    (certified, worst)
}

/// Wishart draws of every order 1..=8 and the shapes `m` of a spectral draw's bidiagonal
/// (`m = max(N_F, N_L) ≥ n`): the root-free QL's eigenvalues to `16εG` and the trace
/// identity, nearly always certified (order 1 is the root-free QL's own).
#[test]
fn wishart_draws_agree_with_the_root_free_ql() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(14);
    let (mut draws, mut certified, mut worst) = (0, 0, 0.0f64);
    for n in 1..=8 {
        for m in [n, n + 1, 8, 12, 64] {
            for case in 0..1000 {
                let (d, e2) = wishart(&mut rng, m, n);
                let (lanes, error) = agreement(&d, &e2, &format!("{m}×{n} #{case}"));
                worst = worst.max(error);
                if n > 1 {
                    certified += usize::from(lanes);
                    draws += 1;
                }
                let (_, values, _) = solve(&d, &e2);
                let trace: f64 = d.iter().sum();
                let bound = 2.0 * AGREEMENT * f64::EPSILON * gershgorin(&d, &e2) * n as f64;
                assert!((values.iter().sum::<f64>() - trace).abs() <= bound);
            }
        }
    }
    println!("certified {certified} of {draws} Wishart draws (n ≥ 2), worst {worst:.2} εG");
    assert!(certified * 1000 >= draws * 999, "{certified} of {draws}");
}

/// Inputs that break the lanes' assumptions (tiny couplings, grading, clusters, a zero
/// entry of the bidiagonal, extreme scales) still give the root-free QL's eigenvalues,
/// by the certificate or by the fallback; invalid ones give its error.
#[test]
fn adversarial_inputs_agree_with_the_root_free_ql() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let (d, e2) = wishart(&mut rng, 8, 8);
    for c in [1e-30, 1e-20, 1e-15, 1e-12, 1e-8] {
        let tiny: Vec<f64> = e2
            .iter()
            .enumerate()
            .map(|(i, x)| if i % 2 == 0 { x * c * c } else { *x })
            .collect();
        agrees(&d, &tiny, &format!("alternate couplings ×{c:e}"));
        let mut one = e2.clone();
        one[3] = c * c;
        agrees(&d, &one, &format!("one coupling {c:e}"));
    }
    let (q, eps): (Vec<f64>, Vec<f64>) = (0..8)
        .map(|i| {
            (
                Gamma::new(8.0 - i as f64, 1.0).unwrap().sample(&mut rng),
                Gamma::new(7.5 - i as f64, 1.0).unwrap().sample(&mut rng),
            )
        })
        .unzip();
    let mut eps = eps;
    eps[7] = 0.0;
    for g in [0.5f64, 0.1, 0.01, 1e-4] {
        let graded_q: Vec<f64> = (0..8).map(|i| q[i] * g.powi(2 * i as i32)).collect();
        let graded_e: Vec<f64> = (0..8).map(|i| eps[i] * g.powi(2 * i as i32 + 1)).collect();
        let (d, e2) = bidiagonal_gram(&graded_q, &graded_e);
        agrees(&d, &e2, &format!("graded {g}"));
        let (mut dr, mut er) = (d.clone(), e2[..7].to_vec());
        dr.reverse();
        er.reverse();
        er.push(0.0);
        agrees(&dr, &er, &format!("graded {g}, reversed"));
    }
    for at in [0, 3, 7] {
        let mut zero_q = q.clone();
        zero_q[at] = 0.0;
        let (d, e2) = bidiagonal_gram(&zero_q, &eps);
        agrees(&d, &e2, &format!("q_{at} = 0"));
        let mut zero_eps = eps.clone();
        zero_eps[at.min(6)] = 0.0;
        let (d, e2) = bidiagonal_gram(&q, &zero_eps);
        agrees(&d, &e2, &format!("ε_{at} = 0"));
    }
    for e in [1e-2, 1e-6, 1e-10, 1e-13, 1e-16, 1e-30] {
        agrees(
            &[1.0; 8],
            &[e * e; 8],
            &format!("tridiag(e, 1, e), e = {e:e}"),
        );
    }
    for c in [1e-4, 1e-8, 1e-12] {
        let d = [3.0, 1.0, 4.0, 1.5, 3.0, 1.0, 4.0, 1.5];
        let e2 = [1.0, 0.5, 2.0, c * c, 1.0, 0.5, 2.0, 0.0];
        agrees(&d, &e2, &format!("two equal blocks coupled by {c:e}"));
    }
    let wilkinson: Vec<f64> = (0..8).map(|i| (i as f64 - 3.5).abs()).collect();
    assert!(agrees(&wilkinson, &[1.0; 8], "Wilkinson-like"));
    for s in [1e-150, 1e-100, 1e-30, 1e30, 1e100, 1e150] {
        let (ds, es): (Vec<f64>, Vec<f64>) =
            d.iter().zip(&e2).map(|(a, b)| (a * s, b * s * s)).unzip();
        agrees(&ds, &es, &format!("scaled by {s:e}"));
    }
    agrees(&[0.0; 8], &[0.0; 8], "zero");
    for (i, junk) in [(2, f64::NAN), (1, -1.0), (4, f64::INFINITY)] {
        let mut bad = e2.clone();
        bad[i] = junk;
        assert!(solve(&d, &bad).0.is_err(), "{junk}");
        agrees(&d, &bad, &format!("e² = {junk}"));
        let mut bad = d.clone();
        bad[i] = junk;
        agrees(&bad, &e2, &format!("d = {junk}"));
    }
    // The scratch entry e2[n − 1] is never read.
    let mut scratch = e2.clone();
    scratch[7] = f64::NAN;
    assert_eq!(solve(&d, &scratch), solve(&d, &e2));
    // tridiag(1, 2, 1): 2 + 2cos(kπ/9), a closed form.
    let (_, values, certified) = solve(&[2.0; 8], &[1.0; 8]);
    assert!(certified);
    for (k, v) in values.iter().rev().enumerate() {
        let exact = 2.0 + 2.0 * ((k + 1) as f64 * std::f64::consts::PI / 9.0).cos();
        assert!(
            (v - exact).abs() <= TAU * f64::EPSILON * 4.0,
            "{v} vs {exact}"
        );
    }
}

/// A value planted 160ε off its eigenvalue after the rounds converged (at least 10τ: the
/// lanes' matrix is scaled to `G < 2`; an absolute offset, so that a `τ` grown too large
/// shows) is rejected by the certificate, and the fallback gives the root-free QL's
/// eigenvalues, bit for bit.
#[test]
fn the_certificate_rejects_a_wrong_value_and_the_fallback_repairs_it() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
    for (n, lane) in [(2, 0), (5, 4), (8, 3), (8, 7)] {
        let (d, e2) = wishart(&mut rng, 8, n);
        let (mut dd, mut ee) = (d.clone(), e2.clone());
        let mut lanes = Lanes::new(&mut dd, &mut ee).expect("a Wishart draw");
        while !lanes.converged {
            assert_eq!(lanes.advance(), Advance::Going);
        }
        let converged: [f64; 8] = lanes.x;
        lanes.x[lane] += 160.0 * f64::EPSILON;
        if n == 8 {
            let (d, e2, tau) = (&lanes.scaled_d, &lanes.scaled_e2, lanes.tau);
            assert!(certify(d, e2, converged, tau));
            assert!(!certify(d, e2, lanes.x, tau));
        }
        let outcome = lanes.run();
        assert_eq!(outcome, Advance::Rejected, "n = {n}");
        lanes.conclude(outcome).unwrap();
        let (mut reference, mut scratch) = (d.clone(), e2.clone());
        tridiagonal_eigenvalues(&mut reference, &mut scratch).unwrap();
        assert_eq!(dd, reference, "n = {n}: the root-free QL's, bit for bit");
    }
}

/// The paper's case, 10⁵ draws of the 8×8 tridiagonal: the rounds a draw takes (each an
/// evaluation of `p` and `p′` at every lane) and how often the certificate is refused. Both
/// are speed, not correctness (the fallback's result is the root-free QL's), but a start
/// or a stopping test gone wrong shows here first.
#[test]
fn paper_draws_take_few_rounds_and_rarely_fall_back() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(8);
    let (draws, mut rounds, mut most, mut fallbacks) = (100_000, 0u64, 0, 0);
    let mut histogram = [0u32; MAX_ROUNDS as usize + 1];
    for _ in 0..draws {
        let (mut d, mut e2) = wishart(&mut rng, 8, 8);
        let mut lanes = Lanes::new(&mut d, &mut e2).expect("a Wishart draw");
        let outcome = lanes.run();
        let taken = lanes.rounds;
        fallbacks += usize::from(outcome != Advance::Certified);
        lanes.conclude(outcome).unwrap();
        rounds += u64::from(taken);
        most = most.max(taken);
        histogram[taken as usize] += 1;
    }
    let mean = rounds as f64 / draws as f64;
    println!(
        "8×8: {mean:.3} rounds a draw (at most {most}; {histogram:?}), {fallbacks} fallbacks in {draws}"
    );
    assert!(mean <= 4.0, "{mean} rounds");
    assert!(fallbacks * 10_000 <= draws, "{fallbacks} fallbacks");
}

/// The AVX2 build of the lanes gives the baseline build's values bit for bit (and the
/// same errors), on draws of every order and on inputs that take the fallback, so that a
/// seed's numbers do not depend on the machine. Where the processor has no AVX2 there is
/// nothing to compare, and the test says so.
#[test]
fn the_avx2_build_gives_the_baseline_bits() {
    #[cfg(target_arch = "x86_64")]
    {
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 here: the AVX2 build is not compared");
            return;
        }
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
        let mut inputs = Vec::new();
        for n in 2..=9 {
            for m in [n, n + 1, 8, 12, 64] {
                for _ in 0..300 {
                    inputs.push(wishart(&mut rng, m.max(n), n));
                }
            }
        }
        let (d, e2) = wishart(&mut rng, 8, 8);
        for (i, junk) in [(3, 1e-40), (2, f64::NAN), (1, -1.0), (4, f64::INFINITY)] {
            let mut bad = e2.clone();
            bad[i] = junk;
            inputs.push((d.clone(), bad));
        }
        inputs.push((d.iter().map(|v| v * 1e200).collect(), e2.clone()));
        let mut certified = 0;
        for (d, e2) in &inputs {
            let (mut d1, mut scratch1) = (d.clone(), e2.clone());
            let (mut d2, mut scratch2) = (d.clone(), e2.clone());
            let baseline = lanes_or_ql(&mut d1, &mut scratch1);
            // SAFETY: AVX2 was detected above.
            let wide = unsafe { wide::spectrum_eigenvalues(&mut d2, &mut scratch2) };
            assert_eq!(baseline, wide);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&d1), bits(&d2), "{d:?}");
            certified += usize::from(Lanes::new(&mut d.clone(), &mut e2.clone()).is_ok());
        }
        // Most inputs went through the lanes, not only the fallback.
        assert!(
            certified > inputs.len() * 3 / 4,
            "{certified} of {}",
            inputs.len()
        );
    }
}
