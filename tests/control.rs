//! The LQR design of the paper's model (SPEC 2) against its defining properties and an
//! independent tool: the gain is the formula `K = (BᵀSB + R)⁻¹BᵀSA` of the Riccati solution,
//! it is optimal (the closed-loop cost from x₀ is `x₀ᵀSx₀`, and any other gain costs more),
//! and A, B, S and K equal SciPy's (`tests/fixtures/lqr_paper.py` made the fixture).

use eventmimo::model::Model;
use eventmimo::plant::{GainMatrix, INPUT_DIM, InputMatrix, STATE_DIM, StateMatrix, StateVector};
use nalgebra::SMatrix;

/// The infinite-horizon cost `Σₖ xₖᵀQxₖ + uₖᵀRuₖ` of `u = −Kx` from `x0`, summed until the
/// state has decayed below 10⁻¹⁵ of its start (the closed loop of the paper's gain has
/// spectral radius 0.905, so a few hundred steps).
fn closed_loop_cost(model: &Model, gain: &GainMatrix, x0: &StateVector) -> f64 {
    let p = model.params();
    let (q, r) = (&p.state_weight, &p.input_weight);
    let mut x = *x0;
    let mut cost = 0.0;
    for _ in 0..100_000 {
        let u = -(gain * x);
        cost += (x.transpose() * q * x)[0] + (u.transpose() * r * u)[0];
        x = model.a * x + model.b * u;
        if x.norm() < 1e-15 * x0.norm() {
            return cost;
        }
    }
    panic!("the closed loop did not decay");
}

/// The model's `K` is `(BᵀSB + R)⁻¹BᵀSA` of its `S`, with an explicit inverse: a gain built
/// with another weight (`2R`, say) or another product (`BᵀSAᵀ`, the paper's typo) differs.
#[test]
fn paper_gain_is_the_formula_of_its_riccati_solution() {
    let model = Model::paper();
    let (a, b, s) = (&model.a, &model.b, &model.riccati);
    let r = &model.params().input_weight;
    let inner = (b.transpose() * s * b + r).try_inverse().unwrap();
    let expected: GainMatrix = inner * b.transpose() * s * a;
    // The 2×2 inverse and the products lose a few ulps of ‖K‖ ≈ 25.
    let error = (model.gain - expected).norm() / expected.norm();
    assert!(error < 1e-12, "relative error {error}");
    let typo: GainMatrix = inner * b.transpose() * s * a.transpose();
    assert!((model.gain - typo).norm() > 1e-3 * expected.norm());
}

/// Optimality: from several initial states the simulated cost of `u = −Kx` equals `x₀ᵀSx₀`,
/// and perturbing K in any of a few directions, or designing it with `2R`, costs more.
#[test]
fn paper_gain_attains_the_optimal_cost_and_others_do_not() {
    let model = Model::paper();
    let s = &model.riccati;
    let mut seed = 17u64;
    let mut next = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let double_r: GainMatrix = {
        let (a, b) = (&model.a, &model.b);
        let r2 = model.params().input_weight * 2.0;
        (b.transpose() * s * b + r2).try_inverse().unwrap() * b.transpose() * s * a
    };
    for _ in 0..5 {
        let x0 = StateVector::from_fn(|_, _| next());
        let optimal = (x0.transpose() * s * x0)[0];
        let cost = closed_loop_cost(&model, &model.gain, &x0);
        // Summing a few hundred terms of a convergent series: rounding of order 10⁻¹³.
        assert!(
            (cost - optimal).abs() < 1e-10 * optimal,
            "cost {cost} against x₀ᵀSx₀ = {optimal}"
        );
        // The cost is quadratic in δK around the optimum: a perturbation of 10⁻³‖K‖
        // raises it by about 10⁻⁶ relative, far above the 10⁻¹⁰ of rounding.
        for _ in 0..3 {
            let delta = GainMatrix::from_fn(|_, _| next()) * (1e-3 * model.gain.norm());
            let worse = closed_loop_cost(&model, &(model.gain + delta), &x0);
            assert!(worse > optimal * (1.0 + 1e-9), "{worse} ≤ {optimal}");
        }
        assert!(closed_loop_cost(&model, &double_r, &x0) > optimal * (1.0 + 1e-6));
    }
}

/// SciPy's `solve_discrete_are` on its own exact discretisation gives the same A, B, S and K
/// (the fixture holds them at full precision).
#[test]
fn paper_design_equals_scipys() {
    let text = include_str!("fixtures/lqr_paper.json");
    let fixture: serde_json::Value = serde_json::from_str(text).unwrap();
    let matrix = |key: &str, rows: usize, cols: usize| -> Vec<f64> {
        let m = fixture[key].as_array().unwrap();
        assert_eq!(m.len(), rows, "{key}");
        (0..cols)
            .flat_map(|j| m.iter().map(move |row| row[j].as_f64().unwrap()))
            .collect()
    };
    let model = Model::paper();
    let p = model.params();
    assert_eq!(fixture["gravity"].as_f64(), Some(p.gravity));
    assert_eq!(fixture["sample_time"].as_f64(), Some(p.sample_time));
    assert_eq!(p.state_weight, StateMatrix::identity() * 10.0);
    let a = StateMatrix::from_column_slice(&matrix("a", STATE_DIM, STATE_DIM));
    let b = InputMatrix::from_column_slice(&matrix("b", STATE_DIM, INPUT_DIM));
    let s = StateMatrix::from_column_slice(&matrix("riccati", STATE_DIM, STATE_DIM));
    let k = SMatrix::<f64, INPUT_DIM, STATE_DIM>::from_column_slice(&matrix(
        "gain", INPUT_DIM, STATE_DIM,
    ));
    // Relative to each matrix's norm: the off-axis entries are exact zeros here and
    // rounding noise of 10⁻¹⁵ in SciPy's S and K. The DARE's condition number for this
    // model is modest (S is 26 to 1.2·10³ in its eigenvalues), so two correct solvers agree
    // to about 10⁻¹².
    let close = |what: &str, ours: &[f64], theirs: &[f64], tol: f64| {
        let norm = theirs.iter().map(|v| v * v).sum::<f64>().sqrt();
        let diff = ours
            .iter()
            .zip(theirs)
            .map(|(x, y)| (x - y).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(
            diff <= tol * norm,
            "{what}: ‖ours − SciPy‖/‖SciPy‖ = {}",
            diff / norm
        );
    };
    close("A", model.a.as_slice(), a.as_slice(), 1e-14);
    close("B", model.b.as_slice(), b.as_slice(), 1e-14);
    close("S", model.riccati.as_slice(), s.as_slice(), 1e-11);
    close("K", model.gain.as_slice(), k.as_slice(), 1e-11);
    let rho = fixture["closed_loop_spectral_radius"].as_f64().unwrap();
    assert!(rho < 1.0);
}
