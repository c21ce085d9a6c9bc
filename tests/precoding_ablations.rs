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
