//! The precoders of SPEC 11 against independent truths, on random channels of the shapes
//! 8×8, 4×8, 8×3 and 2×2 and random SPD priors:
//!
//! - `widely_linear` meets the budget, its a-posteriori trace is never above F*'s (F* is a
//!   real-linear precoder), and a numerical optimiser — argmin's L-BFGS over every real-linear
//!   precoder of the budget, from random starts and from F* — never beats it by more than
//!   10⁻⁹ relative (it is the optimum, not a local one);
//! - `equal_power` meets the budget with equal powers on its streams and is never better than
//!   F*, which is optimal among precoders of F*'s pairing; so is `water_filling_aligned`, whose
//!   powers are the baseline's.
//!
//! The objective is computed here from the real embedding of the channel, with explicit
//! inverses, sharing nothing with the precoders' eigen-constructions.

use argmin::core::{CostFunction, Error, Executor, Gradient};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;
use eventmimo::estimation::Prior;
use eventmimo::link::C64;
use eventmimo::plant::{STATE_DIM, StateMatrix};
use eventmimo::precoding::{
    EqualPower, LyapunovDrift, Precoder, WaterFilling, WaterFillingAligned, WidelyLinear,
};
use nalgebra::{Const, DMatrix, Dyn, OMatrix};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

type Precoding = OMatrix<C64, Dyn, Const<STATE_DIM>>;

const SHAPES: [(usize, usize); 4] = [(8, 8), (4, 8), (8, 3), (2, 2)];

struct Case {
    h: DMatrix<C64>,
    prior: StateMatrix,
    sigma2: f64,
    budget: f64,
}

fn case(seed: u64, nf: usize, nl: usize) -> Case {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
    let h = DMatrix::from_fn(nf, nl, |_, _| {
        C64::new(normal(), normal()) * std::f64::consts::FRAC_1_SQRT_2
    });
    // Eigenvalues over three decades, random eigenvectors.
    let q = StateMatrix::from_fn(|_, _| normal()).qr().q();
    let d = StateMatrix::from_diagonal(&nalgebra::SVector::<f64, STATE_DIM>::from_fn(|i, _| {
        10f64.powf(-3.0 * i as f64 / (STATE_DIM - 1) as f64)
    }));
    let prior = q * d * q.transpose();
    let snr_db = -5.0 + 35.0 * (seed % 7) as f64 / 6.0;
    Case {
        h,
        prior: (prior + prior.transpose()) * 0.5,
        sigma2: 10f64.powf(-snr_db / 10.0) / 2.0,
        budget: 1.0 / 3.0,
    }
}

/// `H̃ = [[Re H, −Im H], [Im H, Re H]]`: the real channel from `F̃ = [Re F; Im F]` to
/// `[Re y; Im y]` (SPEC 11).
fn real_channel(h: &DMatrix<C64>) -> DMatrix<f64> {
    let (nf, nl) = h.shape();
    DMatrix::from_fn(2 * nf, 2 * nl, |i, j| {
        let z = h[(i % nf, j % nl)];
        match (i < nf, j < nl) {
            (true, true) | (false, false) => z.re,
            (true, false) => -z.im,
            (false, true) => z.im,
        }
    })
}

fn embed(f: &Precoding) -> DMatrix<f64> {
    let nl = f.nrows();
    DMatrix::from_fn(2 * nl, STATE_DIM, |i, j| {
        if i < nl {
            f[(i, j)].re
        } else {
            f[(i - nl, j)].im
        }
    })
}

/// The posterior trace `tr((Σ⁻¹ + F̃ᵀH̃ᵀH̃F̃/σ²)⁻¹)` of (opt2) with the exact real information.
struct Objective {
    gram: DMatrix<f64>,
    prior_inverse: DMatrix<f64>,
    sigma2: f64,
    budget: f64,
    rows: usize,
}

impl Objective {
    fn new(c: &Case) -> Self {
        let ht = real_channel(&c.h);
        let prior_inverse = c.prior.try_inverse().unwrap();
        Self {
            gram: ht.transpose() * &ht,
            prior_inverse: DMatrix::from_column_slice(
                STATE_DIM,
                STATE_DIM,
                prior_inverse.as_slice(),
            ),
            sigma2: c.sigma2,
            budget: c.budget,
            rows: 2 * c.h.ncols(),
        }
    }

    fn normal_matrix(&self, f: &DMatrix<f64>) -> DMatrix<f64> {
        &self.prior_inverse + f.transpose() * &self.gram * f / self.sigma2
    }

    fn posterior_trace(&self, f: &DMatrix<f64>) -> f64 {
        self.normal_matrix(f).try_inverse().unwrap().trace()
    }

    /// `F̃ = √P·X/‖X‖`: every X is a precoder that spends the whole budget.
    fn scaled(&self, x: &[f64]) -> (DMatrix<f64>, f64) {
        let x = DMatrix::from_column_slice(self.rows, STATE_DIM, x);
        let norm = x.norm();
        ((x / norm) * self.budget.sqrt(), norm)
    }
}

impl CostFunction for Objective {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, x: &Vec<f64>) -> Result<f64, Error> {
        Ok(self.posterior_trace(&self.scaled(x).0))
    }
}

impl Gradient for Objective {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;
    /// `∇_F̃ tr(M⁻¹) = −(2/σ²) G F̃ M⁻²`, then through the normalisation:
    /// `∇_X = (√P/‖X‖)(∇_F̃ − X̂⟨X̂, ∇_F̃⟩)`, `X̂ = X/‖X‖`.
    fn gradient(&self, x: &Vec<f64>) -> Result<Vec<f64>, Error> {
        let (f, norm) = self.scaled(x);
        let inverse = self.normal_matrix(&f).try_inverse().unwrap();
        let grad_f = -(&self.gram * &f * &inverse * &inverse) * (2.0 / self.sigma2);
        let unit = &f / self.budget.sqrt();
        let radial = unit.dot(&grad_f);
        let grad_x = (grad_f - unit * radial) * (self.budget.sqrt() / norm);
        Ok(grad_x.as_slice().to_vec())
    }
}

/// The best posterior trace L-BFGS finds from `start`.
fn optimise(objective: Objective, start: Vec<f64>) -> f64 {
    let solver = LBFGS::new(MoreThuenteLineSearch::new(), 12)
        .with_tolerance_grad(1e-14)
        .unwrap()
        .with_tolerance_cost(1e-16)
        .unwrap();
    let result = Executor::new(objective, solver)
        .configure(|state| state.param(start).max_iters(500))
        .run()
        .unwrap();
    result.state.get_best_cost()
}

fn precode(p: &mut impl Precoder<Dyn, Dyn>, c: &Case) -> Precoding {
    let mut f = Precoding::zeros(c.h.ncols());
    p.precode(&c.h, &Prior::new(c.prior), c.sigma2, c.budget, &mut f)
        .unwrap();
    f
}

fn power(f: &Precoding) -> f64 {
    f.iter().map(|z| z.norm_sqr()).sum()
}

#[test]
fn widely_linear_is_the_optimum_over_real_linear_precoders() {
    let (mut reached, mut cases) = (0, 0);
    for (nf, nl) in SHAPES {
        for seed in 0..4u64 {
            let c = case(1000 * nf as u64 + 10 * nl as u64 + seed, nf, nl);
            let objective = Objective::new(&c);
            let wl = precode(&mut WidelyLinear, &c);
            let fstar = precode(&mut LyapunovDrift, &c);
            assert!(
                (power(&wl) - c.budget).abs() <= 1e-12 * c.budget,
                "{nf}×{nl}"
            );
            let best = objective.posterior_trace(&embed(&wl));
            let fstar_trace = objective.posterior_trace(&embed(&fstar));
            // F* is one real-linear precoder: never better (rounding of a few 10⁻¹⁴).
            assert!(
                best <= fstar_trace * (1.0 + 1e-12),
                "{nf}×{nl}: {best} > {fstar_trace}"
            );
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut starts: Vec<Vec<f64>> = (0..3)
                .map(|_| {
                    (0..2 * nl * STATE_DIM)
                        .map(|_| StandardNormal.sample(&mut rng))
                        .collect()
                })
                .collect();
            // F* itself is a stationary point of the real-linear problem (a saddle: L-BFGS
            // started exactly there stays), so start just beside it.
            let beside: Vec<f64> = embed(&fstar)
                .iter()
                .map(|v| {
                    let noise: f64 = StandardNormal.sample(&mut rng);
                    v + 1e-4 * noise
                })
                .collect();
            starts.push(beside);
            let mut closest = f64::INFINITY;
            for start in starts {
                let found = optimise(Objective::new(&c), start);
                // The optimiser never finds a better precoder than the closed form.
                assert!(
                    found >= best * (1.0 - 1e-9),
                    "{nf}×{nl} seed {seed}: L-BFGS found {found} below {best}"
                );
                closest = closest.min((found - best) / best);
            }
            cases += 1;
            // And it is a competent oracle: it reaches the optimum (to 10⁻⁶) from some start.
            if closest < 1e-6 {
                reached += 1;
            }
        }
    }
    assert_eq!(
        reached, cases,
        "L-BFGS reached the optimum in {reached} of {cases}"
    );
}

#[test]
fn equal_power_and_aligned_water_filling_are_never_better_than_fstar() {
    for (nf, nl) in SHAPES {
        for seed in 0..25u64 {
            let c = case(7 + 100 * seed + nf as u64, nf, nl);
            let objective = Objective::new(&c);
            let fstar = objective.posterior_trace(&embed(&precode(&mut LyapunovDrift, &c)));

            let prior = Prior::new(c.prior);
            let mut f = Precoding::zeros(nl);
            let alloc = EqualPower
                .precode(&c.h, &prior, c.sigma2, c.budget, &mut f)
                .unwrap();
            assert!((power(&f) - c.budget).abs() <= 1e-12 * c.budget);
            let streams = nf.min(nl).min(STATE_DIM);
            // Random channels have full rank and SPD priors no zero eigenvalue: every stream.
            assert_eq!(alloc.active_streams, streams);
            let share = c.budget / streams as f64;
            for p in &alloc.powers[..streams] {
                assert!((p - share).abs() <= 1e-15, "{p} vs {share}");
            }
            // Stream i's power is the squared norm of F's component along sᵢ.
            let s = prior.modes().unwrap().vectors;
            for i in 0..streams {
                let column = &f * s.column(i).map(|v| C64::new(v, 0.0));
                assert!((column.norm_squared() - share).abs() <= 1e-12);
            }
            let equal = objective.posterior_trace(&embed(&f));
            assert!(
                equal >= fstar * (1.0 - 1e-12),
                "{nf}×{nl}: equal power {equal} < F* {fstar}"
            );

            let aligned = precode(&mut WaterFillingAligned, &c);
            let mut baseline = Precoding::zeros(nl);
            let base = WaterFilling
                .precode(&c.h, &prior, c.sigma2, c.budget, &mut baseline)
                .unwrap();
            let aligned_alloc = WaterFillingAligned
                .precode(&c.h, &prior, c.sigma2, c.budget, &mut Precoding::zeros(nl))
                .unwrap();
            assert_eq!(aligned_alloc.powers, base.powers);
            assert!((power(&aligned) - c.budget).abs() <= 1e-12 * c.budget);
            let trace = objective.posterior_trace(&embed(&aligned));
            assert!(trace >= fstar * (1.0 - 1e-12));
        }
    }
}

/// `water_filling_aligned` (SPEC 11) against a posterior worked out by hand. With a
/// diagonal channel `H = diag(dₖ)` (or `diag(dₖ)·Wᴴ`, W the unitary DFT, whose modes are
/// W's columns) and a diagonal prior `Σ = diag(λₖ)`, stream i is the i-th strongest channel
/// gain πᵢ = |d| sorted, carrying the state `kᵢ` of the i-th largest λ, with the baseline's
/// capacity powers `pᵢ = [w − σ²/πᵢ²]⁺`, `Σ pᵢ = P`. The observation is complex and the state
/// real (SPEC 4): per real dimension the noise is σ² = σ_z²/2, so the information is
/// `J = (2/σ_z²) Re(GᴴG)`, `G = HF`, here `J = diag(pᵢπᵢ²/σ²)` on the states `kᵢ`, and the
/// Kalman update is `Σ⁺ = diag(1/(1/λₖ + J_kk))`. The posterior the precoder's `F` gives
/// through that observation model, and the one the filter computes from the precoder's
/// declared information, must both be it. The gains and variances are in different,
/// non-monotone orders, so the baseline's pairing (stream i on state i), a reversed pairing,
/// or powers for σ_z² in place of σ_z²/2 each give another posterior.
#[test]
fn aligned_water_filling_gives_the_hand_computed_posterior() {
    use eventmimo::estimation::{Information, KalmanFilter};
    use eventmimo::plant::StateVector;
    let gains = [0.9, 1.7, 0.4, 1.2, 2.0, 0.15, 0.7, 1.05];
    let phases = [0.3, -1.2, 2.5, 0.0, 1.1, -2.9, 0.7, -0.4];
    let variances = [0.02, 0.5, 0.08, 3.0, 0.001, 1.1, 0.3, 0.15];
    // Read off the lists above: channel modes strongest first, prior modes largest first.
    let channel_order = [4, 1, 3, 7, 0, 6, 2, 5];
    let prior_order = [3, 5, 1, 6, 7, 2, 0, 4];
    assert!(channel_order.windows(2).all(|w| gains[w[0]] > gains[w[1]]));
    assert!(
        prior_order
            .windows(2)
            .all(|w| variances[w[0]] > variances[w[1]])
    );
    let complex_noise = 0.1; // SNR 10 dB at P_max = 1.
    let sigma2 = complex_noise / 2.0;
    let budget = 1.0 / 3.0;
    // Capacity water-filling by its active set: the k strongest modes are active iff the
    // level w = (P + Σ_{i<k} σ²/πᵢ²)/k lies above the k-th floor (and, for the largest such
    // k, at or below the next one).
    let floors: Vec<f64> = channel_order
        .iter()
        .map(|&m| sigma2 / (gains[m] * gains[m]))
        .collect();
    let (active, level) = (1..=8)
        .rev()
        .map(|k| (k, (budget + floors[..k].iter().sum::<f64>()) / k as f64))
        .find(|&(k, w)| w > floors[k - 1])
        .unwrap();
    // 5 of 8 streams: the level lies between the 5th and 6th floors, the water-filling is
    // not trivial.
    assert_eq!(active, 5);
    assert!(level <= floors[5]);
    let mut posterior = StateMatrix::from_diagonal(&StateVector::from(variances));
    for i in 0..active {
        let information = (level - floors[i]) * gains[channel_order[i]].powi(2) / sigma2;
        let k = prior_order[i];
        posterior[(k, k)] = 1.0 / (1.0 / variances[k] + information);
    }

    let prior_covariance = StateMatrix::from_diagonal(&StateVector::from(variances));
    let diagonal = DMatrix::from_fn(8, 8, |i, j| {
        if i == j {
            C64::from_polar(gains[i], phases[i])
        } else {
            C64::new(0.0, 0.0)
        }
    });
    let dft = DMatrix::from_fn(8, 8, |i, j| {
        C64::from_polar(
            1.0 / 8f64.sqrt(),
            -2.0 * std::f64::consts::PI * (i * j) as f64 / 8.0,
        )
    });
    for (name, h) in [
        ("diagonal", diagonal.clone()),
        ("rotated", &diagonal * dft.adjoint()),
    ] {
        let prior = Prior::new(prior_covariance);
        let mut f = Precoding::zeros(8);
        let allocation = WaterFillingAligned
            .precode(&h, &prior, sigma2, budget, &mut f)
            .unwrap();
        assert_eq!(allocation.active_streams, active, "{name}");
        // Σ⁺ = (Σ⁻¹ + (2/σ_z²) Re(GᴴG))⁻¹ from F alone, in dense products.
        let g = &h * &f;
        let gram = g.adjoint() * &g;
        let information = StateMatrix::from_fn(|i, j| 2.0 / complex_noise * gram[(i, j)].re);
        let through_f = (prior_covariance.try_inverse().unwrap() + information)
            .try_inverse()
            .unwrap();
        // Σ⁻¹ + J has condition number below 10⁴ here (entries from 1/3 to 1000), so its
        // inverse carries a relative error below 10⁴·ε·8 ≈ 2·10⁻¹¹; the posterior's entries
        // are at most 3.
        let scale = 3.0;
        assert!(
            (through_f - posterior).abs().max() <= 1e-10 * scale,
            "{name}: diag Σ⁺ through F {:.6?}, by hand {:.6?}",
            through_f.diagonal().as_slice(),
            posterior.diagonal().as_slice()
        );
        // The filter's update with the declared information.
        let mut filter = KalmanFilter::new(
            StateMatrix::identity(),
            StateMatrix::zeros(),
            StateVector::zeros(),
            prior_covariance,
        );
        let observation = Information {
            matrix: allocation.information,
            vector: StateVector::zeros(),
        };
        filter.update(&observation, &filter.prior()).unwrap();
        // A square-root update of a diagonal prior: a few ulps per entry.
        assert!(
            (filter.covariance() - posterior).abs().max() <= 1e-13 * scale,
            "{name}: diag Σ⁺ of the filter {:.6?}, by hand {:.6?}",
            filter.covariance().diagonal().as_slice(),
            posterior.diagonal().as_slice()
        );
    }
}
