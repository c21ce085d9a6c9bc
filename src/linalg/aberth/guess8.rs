//! The coefficients of the 8×8 starting guesses ([`super::start`]): a linear regression of
//! each ascending eigenvalue of the Dumitriu–Edelman `β = 2` Laguerre tridiagonal of an 8×8
//! complex Gaussian matrix (the paper's arrays) on eighteen features of the matrix, all
//! homogeneous of degree one, so that the guesses scale with `T`:
//!
//! ```text
//! λ_j ≈ Σᵢ G[i][j] dᵢ  +  Σᵢ G[8+i][j] eᵢ  +  G[15][j] c₂/μ + G[16][j] c₃/μ² + G[17][j] c₄/μ³
//! ```
//!
//! (`eᵢ = √e²ᵢ`, `μ = tr T/8` and `c_k` the spectrum's central moments, from `tr Tᵏ`).
//! Fitted by weighted least squares (weight `1/(gap_j + s/10)`, `gap_j` the distance from
//! `λ_j` to its nearest neighbour and `s` the spectrum's standard deviation, so that lanes
//! are placed well where they are hard to separate) on 2·10⁵ draws with the root-free QL's
//! eigenvalues as targets (the eig_lanes prototype's `examples/calib3.rs`, seed 5). Only a
//! start: a guess a few tenths of a gap off makes the iteration take a round more, and one
//! that is unusable (not ordered, outside the Gershgorin interval) is replaced by the
//! arcsine start; the certificate judges the result either way.

/// The regression's coefficients, feature by row (`d₀…d₇`, `e₀…e₆`, `c₂/μ`, `c₃/μ²`, `c₄/μ³`),
/// eigenvalue by column (ascending).
#[rustfmt::skip]
pub(super) const GUESS8: [[f64; 8]; 18] = [
    [0.03108137, 0.06952177, 0.09672020, 0.12107709, 0.13131168, 0.13097212, 0.10742352, 0.24783214],
    [0.03895588, 0.07161602, 0.08648446, 0.10564461, 0.11797181, 0.12562420, 0.06501956, 0.33522961],
    [0.04460967, 0.06866541, 0.06336553, 0.09226982, 0.15273217, 0.16650647, -0.01762169, 0.35115700],
    [0.04165672, 0.03798149, 0.06417389, 0.18285054, 0.14093343, 0.01762775, 0.19061122, 0.25823288],
    [0.03829117, 0.02040550, 0.12983636, 0.13954404, 0.06641269, 0.13177839, 0.22140847, 0.20581844],
    [0.03247524, 0.02995692, 0.13929706, 0.07736968, 0.14440024, 0.25057407, 0.10816569, 0.19485004],
    [0.02049753, 0.06870186, 0.04076696, 0.20030238, 0.27618928, 0.11787002, 0.08431499, 0.18684273],
    [-0.00472878, 0.11818876, 0.23680175, 0.17272609, 0.10312316, 0.10609031, 0.19122999, 0.12865651],
    [-0.02895739, -0.04821038, 0.00053786, 0.03855879, 0.02854957, -0.04637192, -0.09475395, 0.16503087],
    [-0.05148885, -0.06863963, 0.01484088, 0.09877742, 0.09087653, -0.06917242, -0.18829331, 0.24746421],
    [-0.04784672, -0.01156400, 0.08765120, 0.00306955, -0.10388725, 0.03292048, -0.06052713, 0.14408195],
    [-0.04020111, 0.05520975, 0.01936049, -0.11040911, 0.11394533, -0.16562047, 0.23085520, 0.03507447],
    [-0.03343887, 0.07828940, -0.09335669, 0.08641529, -0.16612529, 0.21307785, 0.08232649, 0.01162602],
    [-0.03214984, 0.00519617, -0.00017899, -0.10780561, 0.22601706, 0.12942117, -0.08163106, 0.03800930],
    [-0.03716286, -0.18370915, 0.01430490, 0.32945135, 0.15508913, -0.11423385, -0.08082359, 0.05746159],
    [-0.18129894, -0.43287460, -0.76173098, -0.81314786, -0.26418335, 0.78356594, 1.86897475, -0.25246992],
    [0.13427321, 0.39200720, 0.52382252, 0.17814545, -0.70712189, -1.31314432, -0.07704301, 0.68710626],
    [-0.02677557, -0.08443003, -0.09918034, 0.00076034, 0.20690143, 0.28705936, -0.17967750, -0.02027263],
];
