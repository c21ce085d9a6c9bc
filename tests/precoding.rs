//! Property tests of the paper's two precoders over random channels (square, non-square,
//! rank-deficient) and random prior covariances: the power constraint, the KKT conditions of
//! the convex problem (opt4), the realised information structure, and optimality of the
//! proposed precoder for the objective of (opt2) against random and perturbed feasible
//! precoders. The ablations of SPEC 11 are tested in `precoding_ablations.rs`.

use eventmimo::estimation::{InformationMatrix, Prior};
use eventmimo::link::{C64, ChannelMatrix, PrecoderMatrix};
use eventmimo::plant::{STATE_DIM, StateMatrix};
use eventmimo::precoding::{LyapunovDrift, Precoder, WaterFilling, information_of};
use eventmimo::simulation::PrecoderKind;
use nalgebra::{Const, DMatrix, Dyn, OMatrix, U8};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

fn cn(rng: &mut ChaCha8Rng) -> C64 {
    let re: f64 = StandardNormal.sample(rng);
    let im: f64 = StandardNormal.sample(rng);
    C64::new(re, im) * std::f64::consts::FRAC_1_SQRT_2
}

/// A random `nf × nl` channel of rank at most `rank` (product of CN(0,1) factors).
fn channel(rng: &mut ChaCha8Rng, nf: usize, nl: usize, rank: usize) -> ChannelMatrix<Dyn, Dyn> {
    let left = DMatrix::from_fn(nf, rank, |_, _| cn(rng));
    let right = DMatrix::from_fn(rank, nl, |_, _| cn(rng));
    left * right
}

/// A random SPD covariance with eigenvalues spread over `decades` orders of magnitude.
fn covariance(rng: &mut ChaCha8Rng, decades: f64) -> StateMatrix {
    let q = StateMatrix::from_fn(|_, _| StandardNormal.sample(rng))
        .qr()
        .q();
    let d = StateMatrix::from_diagonal(&nalgebra::SVector::<f64, STATE_DIM>::from_fn(|i, _| {
        10f64.powf(-decades * i as f64 / (STATE_DIM - 1) as f64)
    }));
    let s = q * d * q.transpose();
    (s + s.transpose()) * 0.5
}

/// The objective of (opt2), `tr((Σ⁻¹ + FᴴHᴴHF/σ²)⁻¹)`, in complex arithmetic with explicit
/// inverses: independent of the precoder's eigen/SVD construction.
fn opt2_objective(h: &DMatrix<C64>, f: &DMatrix<C64>, prior: &StateMatrix, sigma2: f64) -> f64 {
    let prior_inv = prior.try_inverse().unwrap().map(|v| C64::new(v, 0.0));
    let g = h * f;
    let information = g.adjoint() * &g / C64::new(sigma2, 0.0);
    let normal = DMatrix::from_fn(STATE_DIM, STATE_DIM, |i, j| {
        prior_inv[(i, j)] + information[(i, j)]
    });
    normal.try_inverse().unwrap().trace().re
}

fn power(f: &DMatrix<C64>) -> f64 {
    f.iter().map(|z| z.norm_sqr()).sum()
}

fn to_dynamic(f: &PrecoderMatrix<Dyn>) -> DMatrix<C64> {
    DMatrix::from_fn(f.nrows(), f.ncols(), |i, j| f[(i, j)])
}

struct Case {
    h: ChannelMatrix<Dyn, Dyn>,
    prior: StateMatrix,
    sigma2: f64,
    budget: f64,
}

fn case(seed: u64, nf: usize, nl: usize, rank: usize, snr_db: f64, decades: f64) -> Case {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    Case {
        h: channel(&mut rng, nf, nl, rank.min(nf).min(nl)),
        prior: covariance(&mut rng, decades),
        sigma2: 10f64.powf(-snr_db / 10.0),
        budget: 1.0 / 3.0,
    }
}

/// The conditions the proposed precoder's output must meet (SPEC 6): `tr(FᴴF) = P`;
/// `FᴴHᴴHF = S Y Sᵀ` (the streams it claims, in the prior's eigenbasis); and the KKT
/// conditions of (opt4): for active streams `μ = πᵢ²/(σ²(1/λᵢ + yᵢ/σ²)²)` is one common
/// value, for inactive ones `πᵢ²λᵢ²/σ² ≤ μ`. Singular values and eigenvectors come from
/// nalgebra, not from the precoder's own decompositions.
fn assert_kkt(
    c: &Case,
    alloc: &eventmimo::precoding::Allocation,
    f: &OMatrix<C64, Dyn, Const<STATE_DIM>>,
) -> Result<(), String> {
    let (nf, nl) = c.h.shape();
    let fd = to_dynamic(f);
    let fail = |what: String| Err(what);
    if (power(&fd) - c.budget).abs() > 1e-12 * c.budget {
        return fail(format!("power {} against {}", power(&fd), c.budget));
    }
    let h = DMatrix::from_fn(nf, nl, |i, j| c.h[(i, j)]);
    let pis = h.clone().svd(false, false).singular_values;
    let eig = c.prior.symmetric_eigen();
    let mut order: Vec<usize> = (0..STATE_DIM).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let streams = nf.min(nl).min(STATE_DIM);

    // Realised information structure: GᴴG = Σᵢ yᵢ sᵢsᵢᵀ with yᵢ = πᵢ² pᵢ.
    let g = h * &fd;
    let gram = g.adjoint() * &g;
    let mut expected = StateMatrix::zeros();
    for i in 0..streams {
        let s = eig.eigenvectors.column(order[i]);
        expected += s * s.transpose() * (pis[i] * pis[i] * alloc.powers[i]);
    }
    let scale = gram
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max)
        .max(1e-300);
    for i in 0..STATE_DIM {
        for j in 0..STATE_DIM {
            if (gram[(i, j)] - C64::new(expected[(i, j)], 0.0)).norm() > 1e-9 * scale {
                return fail(format!("information structure at ({i}, {j})"));
            }
        }
    }

    let tiny = STATE_DIM as f64 * f64::EPSILON * pis[0];
    let mut mu: Option<f64> = None;
    for i in 0..streams {
        let (pi, lambda) = (pis[i], eig.eigenvalues[order[i]]);
        let y = pi * pi * alloc.powers[i];
        if alloc.powers[i] > 0.0 {
            let m = pi * pi / (c.sigma2 * (1.0 / lambda + y / c.sigma2).powi(2));
            if let Some(mu) = mu
                && (m - mu).abs() > 1e-8 * mu
            {
                return fail(format!("stationarity of stream {i}: {m} vs {mu}"));
            }
            mu = Some(m);
        }
    }
    let Some(mu) = mu else {
        return fail("a positive budget activates no stream".into());
    };
    for i in 0..streams {
        let (pi, lambda) = (pis[i], eig.eigenvalues[order[i]]);
        if alloc.powers[i] == 0.0
            && pi > tiny
            && pi * pi * lambda * lambda / c.sigma2 > mu * (1.0 + 1e-9)
        {
            return fail(format!("dual feasibility of stream {i}"));
        }
    }
    Ok(())
}

fn dims() -> impl Strategy<Value = (usize, usize, usize)> {
    (1usize..=10, 1usize..=10).prop_flat_map(|(nf, nl)| (Just(nf), Just(nl), 1..=nf.min(nl)))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// The conditions of [`assert_kkt`] on random channels of every rank (rank-deficient
    /// ones included, which the stratified test below does not draw) and random priors;
    /// most of these cases have few active streams, which `kkt_holds_at_every_active_set_size`
    /// makes up for.
    #[test]
    fn proposed_meets_power_and_kkt(seed in any::<u64>(), (nf, nl, rank) in dims(), snr_db in -10.0f64..40.0, decades in 0.0f64..6.0) {
        let c = case(seed, nf, nl, rank, snr_db, decades);
        let mut f = OMatrix::<C64, Dyn, Const<STATE_DIM>>::zeros(nl);
        let alloc = LyapunovDrift.precode(&c.h, &Prior::new(c.prior), c.sigma2, c.budget, &mut f).unwrap();
        let verdict = assert_kkt(&c, &alloc, &f);
        prop_assert!(verdict.is_ok(), "{:?}", verdict);
    }

    /// The proposed precoder's value of (opt2) is no larger than that of random feasible
    /// precoders of the same power, nor of small feasible perturbations of itself
    /// (local optimality), nor of the baseline.
    #[test]
    fn proposed_minimises_the_opt2_objective(seed in any::<u64>(), (nf, nl, rank) in dims(), snr_db in -10.0f64..30.0) {
        let c = case(seed, nf, nl, rank, snr_db, 2.0);
        let mut f = OMatrix::<C64, Dyn, Const<STATE_DIM>>::zeros(nl);
        LyapunovDrift.precode(&c.h, &Prior::new(c.prior), c.sigma2, c.budget, &mut f).unwrap();
        let h = DMatrix::from_fn(nf, nl, |i, j| c.h[(i, j)]);
        let best = opt2_objective(&h, &to_dynamic(&f), &c.prior, c.sigma2);
        let tolerance = 1e-10 * best;

        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xabcdef);
        let normalise = |m: DMatrix<C64>| { let p = power(&m); m * C64::new((c.budget / p).sqrt(), 0.0) };
        for _ in 0..20 {
            let random = normalise(DMatrix::from_fn(nl, STATE_DIM, |_, _| cn(&mut rng)));
            prop_assert!(best <= opt2_objective(&h, &random, &c.prior, c.sigma2) + tolerance);
            let direction = DMatrix::from_fn(nl, STATE_DIM, |_, _| cn(&mut rng));
            let perturbed = normalise(to_dynamic(&f) + direction * C64::new(1e-3, 0.0));
            prop_assert!(best <= opt2_objective(&h, &perturbed, &c.prior, c.sigma2) + tolerance);
        }
        let mut baseline = OMatrix::<C64, Dyn, Const<STATE_DIM>>::zeros(nl);
        WaterFilling.precode(&c.h, &Prior::new(c.prior), c.sigma2, c.budget, &mut baseline).unwrap();
        prop_assert!(best <= opt2_objective(&h, &to_dynamic(&baseline), &c.prior, c.sigma2) + tolerance);
    }

    /// The baseline meets the budget, uses stream i (the i-th channel mode) for state
    /// component i, and satisfies the water-filling optimality conditions of capacity:
    /// pᵢ + σ²/πᵢ² = w when active, σ²/πᵢ² ≥ w when not.
    #[test]
    fn baseline_is_capacity_water_filling(seed in any::<u64>(), (nf, nl, rank) in dims(), snr_db in -10.0f64..40.0) {
        let c = case(seed, nf, nl, rank, snr_db, 1.0);
        let mut f = OMatrix::<C64, Dyn, Const<STATE_DIM>>::zeros(nl);
        let alloc = WaterFilling.precode(&c.h, &Prior::new(c.prior), c.sigma2, c.budget, &mut f).unwrap();
        let fd = to_dynamic(&f);
        prop_assert!((power(&fd) - c.budget).abs() <= 1e-12 * c.budget);
        let pis = DMatrix::from_fn(nf, nl, |i, j| c.h[(i, j)]).svd(false, false).singular_values;
        let w = alloc.water_level;
        let streams = nf.min(nl).min(STATE_DIM);
        for i in 0..streams {
            let floor = c.sigma2 / (pis[i] * pis[i]);
            let column_power: f64 = fd.column(i).iter().map(|z| z.norm_sqr()).sum();
            prop_assert!((column_power - alloc.powers[i]).abs() <= 1e-12);
            if alloc.powers[i] > 0.0 {
                prop_assert!((alloc.powers[i] + floor - w).abs() <= 1e-10 * w);
            } else if pis[i] > STATE_DIM as f64 * f64::EPSILON * pis[0] {
                prop_assert!(floor >= w * (1.0 - 1e-12));
            }
        }
        for j in streams..STATE_DIM {
            prop_assert!(fd.column(j).iter().all(|z| z.norm() == 0.0));
        }
        // Stream i carries state i alone along the i-th channel mode: the received columns
        // HFeᵢ are orthogonal, with ‖HFeᵢ‖² = πᵢ²pᵢ.
        let g = DMatrix::from_fn(nf, nl, |i, j| c.h[(i, j)]) * &fd;
        let scale = (pis[0] * pis[0] * c.budget).max(1e-300);
        for i in 0..streams {
            let gi = g.column(i);
            prop_assert!((gi.norm_squared() - pis[i] * pis[i] * alloc.powers[i]).abs() <= 1e-10 * scale);
            for j in 0..i {
                prop_assert!(g.column(j).dotc(&gi).norm() <= 1e-10 * scale, "columns {j} and {i}");
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// What each of the five precoders declares about its information — diagonal in the
    /// prior's eigenbasis (all but the baseline) or in the state components (the baseline)
    /// — equals `Re(FᴴHᴴHF)/σ²` computed directly from the `F` it wrote, and each meets the
    /// budget exactly.
    #[test]
    fn declared_information_is_the_real_one(seed in any::<u64>(), (nf, nl, rank) in dims(), snr_db in -10.0f64..40.0) {
        let c = case(seed, nf, nl, rank, snr_db, 3.0);
        let modes = Prior::new(c.prior);
        let mut f = OMatrix::<C64, Dyn, Const<STATE_DIM>>::zeros(nl);
        for mut kind in [
            PrecoderKind::LyapunovDrift,
            PrecoderKind::WaterFilling,
            PrecoderKind::WidelyLinear,
            PrecoderKind::EqualPower,
            PrecoderKind::WaterFillingAligned,
        ] {
            let alloc = kind.precode(&c.h, &modes, c.sigma2, c.budget, &mut f).unwrap();
            let baseline = kind == PrecoderKind::WaterFilling;
            prop_assert!(matches!(
                (baseline, alloc.information),
                (false, InformationMatrix::PriorEigenbasis(_)) | (true, InformationMatrix::Diagonal(_))
            ));
            prop_assert!((power(&to_dynamic(&f)) - c.budget).abs() <= 1e-12 * c.budget, "{kind:?}: power");
            let declared = alloc.information.dense(&modes).unwrap();
            let actual = information_of(&c.h, &f, c.sigma2);
            let scale = actual.norm().max(1e-300);
            prop_assert!((declared - actual).norm() <= 1e-9 * scale, "declared {declared} actual {actual}");
        }
    }
}

/// The fixed-size 8×8 path gives the same precoder as the dynamic path, for each precoder
/// in turn (and the two precoders differ, so the comparison is not of one with itself).
#[test]
fn fixed_and_dynamic_paths_agree() {
    let c = case(42, 8, 8, 8, 10.0, 3.0);
    let h8 = ChannelMatrix::<U8, U8>::from_fn(|i, j| c.h[(i, j)]);
    let prior = Prior::new(c.prior);
    let mut outputs = Vec::new();
    for proposed in [true, false] {
        let mut f8 = PrecoderMatrix::<U8>::zeros();
        let mut fd = OMatrix::<C64, Dyn, Const<STATE_DIM>>::zeros(8);
        let (fixed, dynamic) = if proposed {
            (
                LyapunovDrift.precode(&h8, &prior, c.sigma2, c.budget, &mut f8),
                LyapunovDrift.precode(&c.h, &prior, c.sigma2, c.budget, &mut fd),
            )
        } else {
            (
                WaterFilling.precode(&h8, &prior, c.sigma2, c.budget, &mut f8),
                WaterFilling.precode(&c.h, &prior, c.sigma2, c.budget, &mut fd),
            )
        };
        let (fixed, dynamic) = (fixed.unwrap(), dynamic.unwrap());
        assert_eq!(fixed.active_streams, dynamic.active_streams);
        for (a, b) in fixed.powers.iter().zip(&dynamic.powers) {
            assert!((a - b).abs() <= 1e-14, "powers {a} vs {b}");
        }
        for (a, b) in f8.iter().zip(fd.iter()) {
            assert!((a - b).norm() < 1e-12, "{a} vs {b}");
        }
        assert!((f8.norm_squared() - c.budget).abs() < 1e-12);
        outputs.push(f8);
    }
    assert!(
        (outputs[0] - outputs[1]).norm() > 0.1,
        "the two precoders gave one F"
    );
}

/// The KKT conditions of (opt4) at every size of the active set: the generator is
/// stratified by it. For a random channel and prior, the thresholds `tᵢ = σ²/(λᵢπᵢ)` of the
/// paired modes (from nalgebra's SVD and eigendecomposition, not the precoder's) increase
/// with i, and exactly the first k streams are active when the water level ν lies in
/// `(t_k, t_{k+1}]`; so a level is drawn there and the budget set to the power it implies.
/// The precoder must then activate exactly k streams, give `pᵢ = ν/πᵢ − σ²/(λᵢπᵢ²)` and meet
/// stationarity and dual feasibility. Every k from 1 to r is covered for every shape.
#[test]
fn kkt_holds_at_every_active_set_size() {
    let mut coverage = std::collections::BTreeMap::<(usize, usize, usize), usize>::new();
    let mut seed = 0u64;
    for (nf, nl) in [(8, 8), (4, 8), (8, 3), (2, 2), (10, 9), (1, 6)] {
        let r = nf.min(nl).min(STATE_DIM);
        for k in 1..=r {
            for _ in 0..6 {
                seed += 1;
                let c = case(seed, nf, nl, r, 10.0 + (seed % 5) as f64 * 6.0, 3.0);
                let h = DMatrix::from_fn(nf, nl, |i, j| c.h[(i, j)]);
                let pis = h.svd(false, false).singular_values;
                let eig = c.prior.symmetric_eigen();
                let mut lambdas: Vec<f64> = eig.eigenvalues.iter().copied().collect();
                lambdas.sort_by(|a, b| b.total_cmp(a));
                let threshold = |i: usize| c.sigma2 / (lambdas[i] * pis[i]);
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let u: f64 = 0.05 + 0.9 * rand::RngExt::random::<f64>(&mut rng);
                let level = if k < r {
                    threshold(k - 1) + u * (threshold(k) - threshold(k - 1))
                } else {
                    threshold(k - 1) * (1.0 + 4.0 * u)
                };
                let expected: Vec<f64> = (0..r)
                    .map(|i| {
                        if i < k {
                            level / pis[i] - c.sigma2 / (lambdas[i] * pis[i] * pis[i])
                        } else {
                            0.0
                        }
                    })
                    .collect();
                let budget: f64 = expected.iter().sum();
                let mut f = OMatrix::<C64, Dyn, Const<STATE_DIM>>::zeros(nl);
                let alloc = LyapunovDrift
                    .precode(&c.h, &Prior::new(c.prior), c.sigma2, budget, &mut f)
                    .unwrap();
                assert_eq!(alloc.active_streams, k, "{nf}×{nl}, seed {seed}");
                for (i, (got, want)) in alloc.powers.iter().zip(&expected).enumerate() {
                    assert!(
                        (got - want).abs() <= 1e-9 * budget,
                        "{nf}×{nl} seed {seed} stream {i}: {got} vs {want}"
                    );
                }
                assert!((alloc.water_level - level).abs() <= 1e-9 * level);
                let check = Case { budget, ..c };
                assert_kkt(&check, &alloc, &f).unwrap();
                *coverage.entry((nf, nl, k)).or_default() += 1;
            }
        }
        for k in 1..=r {
            assert_eq!(coverage.get(&(nf, nl, k)), Some(&6), "{nf}×{nl}: k = {k}");
        }
    }
}

/// A channel with NaN entries is an error, not a hang (nalgebra's unbounded SVD never
/// returns on NaN).
#[test]
fn non_finite_channel_is_an_error() {
    let mut c = case(1, 8, 8, 8, 10.0, 1.0);
    c.h[(3, 2)] = C64::new(f64::NAN, 0.0);
    let mut f = OMatrix::<C64, Dyn, Const<STATE_DIM>>::zeros(8);
    assert!(
        LyapunovDrift
            .precode(&c.h, &Prior::new(c.prior), c.sigma2, c.budget, &mut f)
            .is_err()
    );
    assert!(
        WaterFilling
            .precode(&c.h, &Prior::new(c.prior), c.sigma2, c.budget, &mut f)
            .is_err()
    );
}

/// Every precoder refuses what no link can hand it: a non-finite channel entry, a noise
/// variance that is not positive and finite, a negative or non-finite power, each named
/// `InvalidInput` rather than turned into a NaN precoder; the valid edge `P = 0` is accepted.
#[test]
fn every_precoder_refuses_invalid_inputs() {
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let good = channel(&mut rng, 8, 8, 8);
    let h = ChannelMatrix::<U8, U8>::from_fn(|i, j| good[(i, j)]);
    let prior = Prior::new(covariance(&mut rng, 3.0));
    let mut nan_h = h;
    nan_h[(3, 5)].im = f64::NAN;
    for kind in [
        PrecoderKind::LyapunovDrift,
        PrecoderKind::WaterFilling,
        PrecoderKind::WidelyLinear,
        PrecoderKind::EqualPower,
        PrecoderKind::WaterFillingAligned,
    ] {
        let mut precoder = kind;
        let mut f = PrecoderMatrix::<U8>::zeros();
        let mut run = |h: &ChannelMatrix<U8, U8>, noise: f64, power: f64| {
            Precoder::<U8, U8>::precode(&mut precoder, h, &prior, noise, power, &mut f)
        };
        assert!(run(&h, 0.1, 1.0).is_ok(), "{kind:?}");
        assert!(run(&h, 0.1, 0.0).is_ok(), "{kind:?} at zero power");
        for (what, h, noise, power) in [
            ("NaN in H", &nan_h, 0.1, 1.0),
            ("zero noise", &h, 0.0, 1.0),
            ("negative noise", &h, -0.1, 1.0),
            ("infinite noise", &h, f64::INFINITY, 1.0),
            ("negative power", &h, 0.1, -1.0),
            ("NaN power", &h, 0.1, f64::NAN),
            ("infinite power", &h, 0.1, f64::INFINITY),
        ] {
            assert!(
                matches!(
                    run(h, noise, power),
                    Err(eventmimo::precoding::PrecodingError::InvalidInput)
                ),
                "{kind:?} accepted {what}"
            );
        }
    }
}
