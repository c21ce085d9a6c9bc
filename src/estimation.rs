//! Estimation: the follower's Kalman filter with intermittent observations (Sinopoli et al.
//! 2004; the paper's Sec. II-C, SPEC 5).
//!
//! ```text
//! predict (every slot):   x̂⁻ = A x̂,   Σ⁻ = A Σ Aᵀ + W_L + B Q_u Bᵀ
//! update (on reception):  Σ⁺ = (Σ⁻⁻¹ + J)⁻¹,   x̂⁺ = x̂⁻ + Σ⁺ (i − J x̂⁻)
//! ```
//!
//! The update takes the observation in information form — `J = HᵀR⁻¹H` and `i = HᵀR⁻¹y` of
//! a real linear-Gaussian measurement `y = Hx + v` — so the filter knows nothing about the
//! complex channel; [`crate::link::observation_information`] turns a complex reception
//! into `(J, i)` (SPEC 4). `J` may come with its structure: diagonal in the prior's
//! eigenbasis (the proposed precoder, whose streams are the prior's eigenvectors) or in the
//! state components (the baseline, stream i carrying state i); each structure has an exact
//! update that skips work the general one does.
//!
//! Without observations the covariance of the integrator chains grows like k⁷ and reaches
//! 10¹⁰ and more, so `Σ⁻⁻¹` is never formed. The update works on a square root of the prior,
//! `Σ⁻ = W Wᵀ`, and returns one of the posterior, `Σ⁺ = T Tᵀ`, so the result is symmetric
//! positive semidefinite by construction:
//!
//! ```text
//! J = S D Sᵀ in the prior's eigenbasis (Σ⁻ = S Λ Sᵀ):  T = S diag(√(λᵢ/(1 + λᵢdᵢ)))
//! J = Σ hᵢhᵢᵀ otherwise: one Potter step per scalar measurement hᵢ (unit noise)
//! ```
//!
//! Both equal `(Σ⁻⁻¹ + J)⁻¹` when `Σ⁻` is invertible and its limit when not. Forming
//! `I + WᵀJW` instead fails after long gaps: its entries reach 10²² and rounding swamps its
//! unit eigenvalues.

use crate::linalg::{
    DiagonalBlocks, SparseMatrix, all_finite, symmetric_part, symmetric_tridiagonal,
    tridiagonal_eigen, tridiagonal_eigen_pair,
};
use crate::plant::{STATE_DIM, StateMatrix, StateVector};
use nalgebra::SMatrix;
use thiserror::Error;

/// Iteration limit for nalgebra's symmetric eigensolver where the setup uses it (checking
/// weights, noise roots): a non-finite input then fails instead of hanging.
pub const EIGEN_MAX_ITERATIONS: usize = 1000;

/// A failure of the filter.
#[derive(Debug, Error, Clone, Copy, PartialEq)]
pub enum EstimationError {
    /// The prior covariance or the information has a non-finite entry.
    #[error("the Kalman filter received a non-finite covariance or observation")]
    NonFinite,
    /// The eigendecomposition of the prior covariance did not converge.
    #[error("the eigendecomposition of the prior covariance did not converge")]
    NoConvergence,
}

/// The Fisher information `J = HᵀR⁻¹H` of an observation, with its structure when known.
#[derive(Debug, Clone, Copy, PartialEq)]
// Boxing the dense variant would allocate in the slot loop; the enum lives on the stack.
#[allow(clippy::large_enum_variant)]
pub enum InformationMatrix {
    /// `J = S diag(d) Sᵀ` with `S` the eigenvectors of the prior covariance, strongest first
    /// (as in [`PriorModes`]): what the proposed precoder delivers (eq. F_opt).
    PriorEigenbasis([f64; STATE_DIM]),
    /// `J = diag(d)`: state component i observed alone (the baseline's `F = VΓ`).
    Diagonal([f64; STATE_DIM]),
    /// Any symmetric positive semidefinite `J`.
    Full(StateMatrix),
}

impl InformationMatrix {
    /// `J x` by the structure of `J`: `S(D(Sᵀx))`, `d ∘ x` or the dense product.
    pub fn times(&self, prior: &Prior, x: &StateVector) -> Result<StateVector, EstimationError> {
        Ok(match self {
            InformationMatrix::PriorEigenbasis(d) => {
                let modes = prior.modes()?;
                let mut y = modes.vectors.tr_mul(x);
                y.iter_mut().zip(d).for_each(|(y, d)| *y *= d);
                modes.vectors * y
            }
            InformationMatrix::Diagonal(d) => StateVector::from_fn(|i, _| d[i] * x[i]),
            InformationMatrix::Full(j) => j * x,
        })
    }

    /// `J` as a dense matrix (the prior's eigenvectors resolve [`Self::PriorEigenbasis`]).
    pub fn dense(&self, prior: &Prior) -> Result<StateMatrix, EstimationError> {
        Ok(match self {
            InformationMatrix::PriorEigenbasis(d) => {
                let modes = prior.modes()?;
                let mut scaled = modes.vectors;
                for (mut column, &di) in scaled.column_iter_mut().zip(d.iter()) {
                    column *= di;
                }
                scaled * modes.vectors.transpose()
            }
            InformationMatrix::Diagonal(d) => StateMatrix::from_diagonal(&StateVector::from(*d)),
            InformationMatrix::Full(j) => *j,
        })
    }
}

/// The a-priori covariance of a transmission slot, with the decompositions that the precoder
/// and the update need computed on demand and at most once: the proposed precoder asks for
/// the eigenmodes, the baseline for nothing, and the update for a square root.
#[derive(Debug, Clone)]
pub struct Prior {
    covariance: StateMatrix,
    modes: std::cell::OnceCell<PriorModes>,
}

impl Prior {
    /// The prior with covariance `covariance` (symmetric positive semidefinite).
    pub fn new(covariance: StateMatrix) -> Self {
        Self {
            covariance,
            modes: std::cell::OnceCell::new(),
        }
    }

    /// The covariance `Σ`.
    pub fn covariance(&self) -> &StateMatrix {
        &self.covariance
    }

    /// The eigendecomposition of `Σ` ([`PriorModes`]), computed on first use.
    pub fn modes(&self) -> Result<&PriorModes, EstimationError> {
        if let Some(modes) = self.modes.get() {
            return Ok(modes);
        }
        let modes = PriorModes::new(&self.covariance)?;
        Ok(self.modes.get_or_init(|| modes))
    }

    /// A square root `W` with `W Wᵀ = Σ`: `S Λ^{1/2}` if the eigenmodes are already known,
    /// otherwise the Cholesky factor, which is far cheaper; when `Σ` is not numerically
    /// positive definite the eigenmodes serve after all.
    pub fn root(&self) -> Result<StateMatrix, EstimationError> {
        if let Some(modes) = self.modes.get() {
            return Ok(modes.root());
        }
        if !all_finite(self.covariance.as_slice()) {
            return Err(EstimationError::NonFinite);
        }
        match self.covariance.cholesky() {
            Some(chol) => Ok(chol.unpack()),
            None => Ok(self.modes()?.root()),
        }
    }
}

/// One observation in information form: `J = HᵀR⁻¹H` and `i = HᵀR⁻¹y`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Information {
    /// The Fisher information `J` of the observation (symmetric PSD).
    pub matrix: InformationMatrix,
    /// The information vector `i = HᵀR⁻¹y`.
    pub vector: StateVector,
}

impl Information {
    /// An observation with a general (dense) information matrix.
    pub fn full(matrix: StateMatrix, vector: StateVector) -> Self {
        Self {
            matrix: InformationMatrix::Full(matrix),
            vector,
        }
    }

    /// No information: what a slot without transmission contributes.
    pub fn zero() -> Self {
        Self::full(StateMatrix::zeros(), StateVector::zeros())
    }
}

/// The eigendecomposition `Σ = S Λ Sᵀ` of a covariance, eigenvalues descending (rounding
/// below zero clamped to zero): the square root the update needs and the basis the proposed
/// precoder transmits in, computed once per transmission and shared by both.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PriorModes {
    /// `λ₁ ≥ λ₂ ≥ … ≥ 0`.
    pub values: [f64; STATE_DIM],
    /// Column i is the eigenvector of `λᵢ`.
    pub vectors: StateMatrix,
}

impl PriorModes {
    /// Decomposes `covariance` (symmetric PSD), checking the trace identity `Σλᵢ = tr(Σ)` so
    /// that a decomposition that converged to wrong values is an error.
    ///
    /// A covariance whose states split into groups with exactly zero cross-covariance (the
    /// two axes of the UAV, which nothing couples) is decomposed group by group: each block
    /// is smaller, so cheaper, and its eigenvectors stay inside it, so the groups stay
    /// uncoupled after an update in this basis.
    pub fn new(covariance: &StateMatrix) -> Result<Self, EstimationError> {
        if !all_finite(covariance.as_slice()) {
            return Err(EstimationError::NonFinite);
        }
        let mut values = [0.0; STATE_DIM];
        let mut vectors = StateMatrix::zeros();
        let mut filled = 0;
        let groups = uncoupled_groups(covariance);
        // Two blocks of half the states each (the UAV's two axes) are decomposed side by
        // side, so that their latency-bound QL iterations overlap (issue 14).
        const HALF: usize = STATE_DIM / 2;
        if groups[0].len == HALF && groups[1].len == HALF {
            block_pair_modes::<HALF>(covariance, &groups, &mut values, &mut vectors)?;
            filled = STATE_DIM;
        }
        let rest = if filled == STATE_DIM {
            &groups[..0]
        } else {
            &groups[..]
        };
        for group in rest.iter().take_while(|g| g.len > 0) {
            let states = &group.states[..group.len];
            // Each block size is its own fixed-size (stack) decomposition.
            macro_rules! by_size {
                ($($size:literal),*) => {
                    match states.len() {
                        1 => {
                            values[filled] = covariance[(states[0], states[0])];
                            vectors[(states[0], filled)] = 1.0;
                        }
                        $($size => block_modes::<$size>(covariance, states, &mut values[filled..], &mut vectors, filled)?,)*
                        _ => block_modes::<STATE_DIM>(covariance, states, &mut values[filled..], &mut vectors, filled)?,
                    }
                };
            }
            by_size!(2, 3, 4, 5, 6, 7);
            filled += states.len();
        }
        let trace = covariance.trace();
        if (values.iter().sum::<f64>() - trace).abs() > 1e-10 * trace.abs().max(f64::MIN_POSITIVE) {
            return Err(EstimationError::NoConvergence);
        }
        let mut order: [usize; STATE_DIM] = core::array::from_fn(|i| i);
        // Insertion sort, descending and stable: n = 8, no allocation.
        for i in 1..STATE_DIM {
            let mut j = i;
            while j > 0 && values[order[j - 1]] < values[order[j]] {
                order.swap(j - 1, j);
                j -= 1;
            }
        }
        let mut sorted = Self {
            values: [0.0; STATE_DIM],
            vectors: StateMatrix::zeros(),
        };
        for (i, &k) in order.iter().enumerate() {
            sorted.values[i] = values[k].max(0.0);
            sorted.vectors.set_column(i, &vectors.column(k));
        }
        Ok(sorted)
    }

    /// The square root `W = S Λ^{1/2}` with `W Wᵀ = Σ`.
    pub fn root(&self) -> StateMatrix {
        let mut root = self.vectors;
        for (mut column, &lambda) in root.column_iter_mut().zip(self.values.iter()) {
            column *= lambda.sqrt();
        }
        root
    }
}

/// The Kalman filter of Sec. II-C with intermittent observations (Sinopoli et al. 2004).
#[derive(Debug, Clone)]
pub struct KalmanFilter {
    dynamics: SparseMatrix,
    /// Blocks that `A`, the process noise and the covariance respect (the two axes), so
    /// that the prediction skips the zeros between them; one block once an update couples
    /// them.
    blocks: DiagonalBlocks,
    process_noise: StateMatrix,
    estimate: StateVector,
    covariance: StateMatrix,
}

impl KalmanFilter {
    /// A filter for `x_{k+1} = A x_k + noise(process_noise)` starting from the estimate
    /// `x0` with covariance `sigma0`.
    pub fn new(
        dynamics: StateMatrix,
        process_noise: StateMatrix,
        x0: StateVector,
        sigma0: StateMatrix,
    ) -> Self {
        Self {
            dynamics: SparseMatrix::new(&dynamics),
            blocks: DiagonalBlocks::of(&[&dynamics, &process_noise, &sigma0]),
            // The prediction adds the noise's lower triangle on both sides.
            process_noise: symmetric_part(&process_noise),
            estimate: x0,
            covariance: sigma0,
        }
    }

    /// The current estimate `x̂` (a priori after [`predict`](Self::predict), a posteriori
    /// after [`update`](Self::update)).
    pub fn estimate(&self) -> &StateVector {
        &self.estimate
    }

    /// The current error covariance `Σ`.
    pub fn covariance(&self) -> &StateMatrix {
        &self.covariance
    }

    /// The time update `x̂ ← A x̂`, `Σ ← A Σ Aᵀ + W` (eq. sigma_apri), kept exactly symmetric.
    pub fn predict(&mut self) {
        self.estimate = self.dynamics.mul_vector(&self.estimate);
        self.dynamics.symmetric_congruence_in_place(
            &mut self.covariance,
            &self.process_noise,
            &self.blocks,
        );
    }

    /// The current covariance as the prior of a transmission ([`Prior`]), for
    /// [`update`](Self::update).
    pub fn prior(&self) -> Prior {
        Prior::new(self.covariance)
    }

    /// The measurement update with one observation in information form (eqs. sigma_apost
    /// and kalman_gain), given the current covariance as `prior` (from
    /// [`prior`](Self::prior), whose decompositions are computed only as needed): the closed
    /// form for information in the prior's eigenbasis, Potter steps otherwise (module docs).
    pub fn update(
        &mut self,
        observation: &Information,
        prior: &Prior,
    ) -> Result<(), EstimationError> {
        let finite = all_finite(observation.vector.as_slice())
            && match &observation.matrix {
                InformationMatrix::PriorEigenbasis(d) | InformationMatrix::Diagonal(d) => {
                    all_finite(d)
                }
                InformationMatrix::Full(j) => all_finite(j.as_slice()),
            };
        if !finite {
            return Err(EstimationError::NonFinite);
        }
        // Information that respects the filter's blocks but for rounding — an `F` of the
        // caller's that couples no axes — keeps them, as the structured forms do; so a
        // precoder written outside the crate follows the built-in one to rounding (SPEC 14).
        let respects = self.blocks.respected_by(prior.covariance());
        let projected = match &observation.matrix {
            InformationMatrix::Full(j) if respects => {
                self.blocks.project_rounding(j).map(InformationMatrix::Full)
            }
            _ => None,
        };
        let matrix = projected.as_ref().unwrap_or(&observation.matrix);
        let posterior_root = match matrix {
            InformationMatrix::PriorEigenbasis(d) => {
                // M = I + Λ^{1/2} D Λ^{1/2} is diagonal: T = S diag(√(λᵢ/(1 + λᵢdᵢ))).
                let modes = prior.modes()?;
                let mut root = modes.vectors;
                for ((mut column, &lambda), &di) in root
                    .column_iter_mut()
                    .zip(modes.values.iter())
                    .zip(d.iter())
                {
                    column *= (lambda / (1.0 + lambda * di)).sqrt();
                }
                root
            }
            InformationMatrix::Diagonal(d) => {
                // Each state component is a scalar measurement √dᵢ·xᵢ with unit noise.
                let mut root = prior.root()?;
                for (i, &di) in d.iter().enumerate().filter(|(_, di)| **di > 0.0) {
                    // a = Wᵀh for h = √dᵢ·eᵢ is row i of W, scaled.
                    let a = root.row(i).transpose() * di.sqrt();
                    potter_step(&mut root, &a);
                }
                root
            }
            InformationMatrix::Full(full) => {
                // J = Σ μᵢ uᵢuᵢᵀ: scalar measurements √μᵢ·uᵢᵀx with unit noise.
                let modes = PriorModes::new(full)?;
                let mut root = prior.root()?;
                for (k, &mu) in modes.values.iter().enumerate().filter(|(_, mu)| **mu > 0.0) {
                    potter_update(&mut root, &(modes.vectors.column(k) * mu.sqrt()));
                }
                root
            }
        };
        let innovation = observation.vector - matrix.times(prior, &self.estimate)?;
        self.estimate += posterior_root * posterior_root.tr_mul(&innovation);
        // Each column of a structured update's root stays inside one block of a prior that
        // respects the blocks (eigenvectors of a block, a block-diagonal Cholesky factor,
        // Potter steps along one state or along an eigenvector of one block of a projected
        // J), so T Tᵀ has no entry between blocks.
        let structured = respects
            && (!matches!(observation.matrix, InformationMatrix::Full(_)) || projected.is_some());
        if structured {
            // Zero between the blocks by construction: they still hold.
            self.covariance = root_product(&posterior_root, &self.blocks);
        } else {
            self.covariance = root_product(&posterior_root, &DiagonalBlocks::whole());
            if !self.blocks.respected_by(&self.covariance) {
                self.blocks = DiagonalBlocks::whole();
            }
        }
        Ok(())
    }
}

/// Potter's square-root update for one scalar measurement `y = hᵀx + v`, `v ~ N(0, 1)`:
/// with `a = Wᵀh`, `b = 1/(aᵀa + 1)` and `γ = 1/(1 + √b)`, `W ← W − γb(Wa)aᵀ` gives
/// `WWᵀ = Σ − Σh(hᵀΣh + 1)⁻¹hᵀΣ` (Potter 1963; Bierman 1977, ch. V). The root is rotated,
/// never a difference of covariances formed, so the result stays positive semidefinite
/// however large `hᵀΣh` is.
fn potter_update(root: &mut StateMatrix, h: &StateVector) {
    potter_step(root, &root.tr_mul(h));
}

/// [`potter_update`] given `a = Wᵀh`.
fn potter_step(root: &mut StateMatrix, a: &StateVector) {
    let b = 1.0 / (a.norm_squared() + 1.0);
    let gamma = 1.0 / (1.0 + b.sqrt());
    let wa = *root * a;
    root.ger(-gamma * b, &wa, a, 1.0);
}

/// `T Tᵀ`, exactly symmetric, computed on the diagonal `blocks` only: the caller knows that
/// every column of `T` lies inside one block, so the entries between blocks are zero.
/// Rows of `T` are columns of `Tᵀ`, so each entry is one contiguous dot product.
fn root_product(t: &StateMatrix, blocks: &DiagonalBlocks) -> StateMatrix {
    let rows = t.transpose();
    let mut out = StateMatrix::zeros();
    for j in 0..STATE_DIM {
        let (_, hi) = blocks.range(j);
        for r in j..hi {
            let value = rows.column(r).dot(&rows.column(j));
            out[(r, j)] = value;
            out[(j, r)] = value;
        }
    }
    out
}

/// A set of states whose covariance with every other state is exactly zero.
#[derive(Debug, Clone, Copy)]
struct Group {
    states: [usize; STATE_DIM],
    len: usize,
}

/// The connected components of the graph "state i and j covary" (`Σᵢⱼ ≠ 0`), each listed
/// in increasing state order, in order of their first state; unused entries have `len = 0`.
fn uncoupled_groups(covariance: &StateMatrix) -> [Group; STATE_DIM] {
    two_full_halves(covariance).unwrap_or_else(|| closure_groups(covariance))
}

/// [`uncoupled_groups`] where the covariance has the UAV's form, two axes that do not
/// covary: every entry within each half of the states non-zero and every one between them
/// zero. Each half is then one component (its states all covary) and the two do not touch,
/// which 64 comparisons without a branch tell, at a fraction of the closure's cost (740
/// instructions a proposed transmission). `None` for any other pattern, which takes the
/// closure.
fn two_full_halves(covariance: &StateMatrix) -> Option<[Group; STATE_DIM]> {
    const HALF: usize = STATE_DIM / 2;
    let entries = covariance.as_slice();
    let mut holds = true;
    for j in 0..STATE_DIM {
        for i in 0..STATE_DIM {
            holds &= (entries[j * STATE_DIM + i] != 0.0) == ((i < HALF) == (j < HALF));
        }
    }
    holds.then(|| {
        let mut groups = [Group {
            states: [0; STATE_DIM],
            len: 0,
        }; STATE_DIM];
        for (half, group) in groups.iter_mut().take(2).enumerate() {
            for k in 0..HALF {
                group.states[k] = half * HALF + k;
            }
            group.len = HALF;
        }
        groups
    })
}

/// [`uncoupled_groups`] for any pattern.
fn closure_groups(covariance: &StateMatrix) -> [Group; STATE_DIM] {
    // Row i's neighbours (and i itself) as bits, then Warshall's transitive closure on bit
    // rows: after step k, i reaches j through states < k + 1; the graph is symmetric, so
    // each row ends as its whole component. Branch-free: it runs in every transmitting slot.
    const _: () = assert!(STATE_DIM <= 8);
    let entries = covariance.as_slice();
    let mut reach: [u8; STATE_DIM] = core::array::from_fn(|i| 1 << i);
    for j in 0..STATE_DIM {
        for i in j + 1..STATE_DIM {
            let covary = (entries[j * STATE_DIM + i] != 0.0) | (entries[i * STATE_DIM + j] != 0.0);
            reach[i] |= u8::from(covary) << j;
            reach[j] |= u8::from(covary) << i;
        }
    }
    for k in 0..STATE_DIM {
        let via = reach[k];
        for bits in reach.iter_mut() {
            *bits |= via & 0u8.wrapping_sub((*bits >> k) & 1);
        }
    }
    let mut groups = [Group {
        states: [0; STATE_DIM],
        len: 0,
    }; STATE_DIM];
    let mut count = 0;
    for (i, &members) in reach.iter().enumerate() {
        // A component is listed once, at its first state.
        if members.trailing_zeros() as usize == i {
            let group = &mut groups[count];
            for state in (0..STATE_DIM).filter(|&j| members >> j & 1 == 1) {
                group.states[group.len] = state;
                group.len += 1;
            }
            count += 1;
        }
    }
    groups
}

/// [`block_modes`] for the two `N`×`N` blocks of `groups`, their QL iterations side by side
/// ([`tridiagonal_eigen_pair`]): the same numbers, bit for bit, in less time.
fn block_pair_modes<const N: usize>(
    covariance: &StateMatrix,
    groups: &[Group; STATE_DIM],
    values: &mut [f64; STATE_DIM],
    vectors: &mut StateMatrix,
) -> Result<(), EstimationError> {
    let reduce = |states: &[usize], d: &mut [f64], e: &mut [f64]| {
        let block = SMatrix::<f64, N, N>::from_fn(|i, j| covariance[(states[i], states[j])]);
        symmetric_tridiagonal(block, d, e)
    };
    let (first, second) = (&groups[0].states[..N], &groups[1].states[..N]);
    let (mut d, mut e) = ([0.0; STATE_DIM], [0.0; STATE_DIM]);
    let (d1, d2) = d.split_at_mut(N);
    let (e1, e2) = e.split_at_mut(N);
    let mut z1 = reduce(first, d1, e1);
    let mut z2 = reduce(second, &mut d2[..N], &mut e2[..N]);
    tridiagonal_eigen_pair((d1, e1, &mut z1), (&mut d2[..N], &mut e2[..N], &mut z2))
        .map_err(|_| EstimationError::NoConvergence)?;
    for (block, (states, z)) in [(first, &z1), (second, &z2)].into_iter().enumerate() {
        for k in 0..N {
            values[block * N + k] = d[block * N + k];
            for (i, &state) in states.iter().enumerate() {
                vectors[(state, block * N + k)] = z[(i, k)];
            }
        }
    }
    Ok(())
}

/// The eigenpairs of the `N`×`N` block of `covariance` on `states`, written as values into
/// `values[..N]` and as embedded eigenvectors into columns `first..first + N` of `vectors`.
fn block_modes<const N: usize>(
    covariance: &StateMatrix,
    states: &[usize],
    values: &mut [f64],
    vectors: &mut StateMatrix,
    first: usize,
) -> Result<(), EstimationError> {
    let block = SMatrix::<f64, N, N>::from_fn(|i, j| covariance[(states[i], states[j])]);
    // Block = Q T Qᵀ (Householder), then the QL iteration on T rotates Q into the eigenvectors.
    let mut d = [0.0; STATE_DIM];
    let mut e = [0.0; STATE_DIM];
    let mut z = symmetric_tridiagonal(block, &mut d[..N], &mut e[..N]);
    tridiagonal_eigen(&mut d[..N], &mut e[..N], &mut z)
        .map_err(|_| EstimationError::NoConvergence)?;
    for k in 0..N {
        values[k] = d[k];
        for (i, &state) in states.iter().enumerate() {
            vectors[(state, first + k)] = z[(i, k)];
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Model;
    use approx::assert_relative_eq;
    use nalgebra::{DMatrix, SMatrix};

    /// Uncoupled groups of 1, 4 and 3 states (the second, not the first, of half the
    /// states): the modes are still the covariance's, against nalgebra's dense symmetric
    /// eigensolver and the reconstruction `S Λ Sᵀ = Σ`; only two blocks of four take the
    /// side-by-side path.
    #[test]
    fn groups_of_one_four_and_three_are_decomposed() {
        let mut next = lcg(21);
        let full = random_spd(&mut next, 1.0);
        let group = |i: usize| match i {
            0 => 0,
            1..=4 => 1,
            _ => 2,
        };
        let sigma = StateMatrix::from_fn(|i, j| {
            if group(i) == group(j) {
                full[(i, j)]
            } else {
                0.0
            }
        });
        let groups = uncoupled_groups(&sigma);
        assert_eq!((groups[0].len, groups[1].len, groups[2].len), (1, 4, 3));
        let modes = PriorModes::new(&sigma).unwrap();
        let mut truth: Vec<f64> = sigma
            .symmetric_eigen()
            .eigenvalues
            .iter()
            .copied()
            .collect();
        truth.sort_by(|a, b| b.total_cmp(a));
        for (value, expected) in modes.values.iter().zip(&truth) {
            assert_relative_eq!(*value, *expected, epsilon = 1e-13, max_relative = 1e-12);
        }
        assert_relative_eq!(
            modes.root() * modes.root().transpose(),
            sigma,
            epsilon = 1e-13,
            max_relative = 1e-12
        );
    }

    /// The groups are the connected components of "Σᵢⱼ ≠ 0 or Σⱼᵢ ≠ 0", as a depth-first
    /// search finds them: random sparsity patterns (interleaved groups, one-sided entries,
    /// NaN, −0), a chain that needs seven hops, and the extremes (diagonal, full).
    #[test]
    fn uncoupled_groups_are_the_connected_components() {
        let components = |m: &StateMatrix| {
            let mut seen = [false; STATE_DIM];
            let mut out: Vec<Vec<usize>> = Vec::new();
            for first in 0..STATE_DIM {
                if seen[first] {
                    continue;
                }
                let (mut stack, mut members) = (vec![first], Vec::new());
                seen[first] = true;
                while let Some(i) = stack.pop() {
                    members.push(i);
                    for j in 0..STATE_DIM {
                        let linked = m[(i, j)] != 0.0 || m[(j, i)] != 0.0;
                        if linked && !seen[j] {
                            seen[j] = true;
                            stack.push(j);
                        }
                    }
                }
                members.sort();
                out.push(members);
            }
            out
        };
        let listed = |m: &StateMatrix| {
            uncoupled_groups(m)
                .iter()
                .take_while(|g| g.len > 0)
                .map(|g| g.states[..g.len].to_vec())
                .collect::<Vec<_>>()
        };
        let mut next = crate::test_support::uniform(17);
        let mut cases = vec![
            StateMatrix::identity(),
            StateMatrix::from_element(1.0),
            StateMatrix::zeros(),
        ];
        // 0 – 7 – 1 – 6 – 2 – 5 – 3 – 4, each link on one side of the diagonal only.
        let mut chain = StateMatrix::identity();
        let path = [0, 7, 1, 6, 2, 5, 3, 4];
        for w in path.windows(2) {
            chain[(w[0], w[1])] = 0.5;
        }
        cases.push(chain);
        // The UAV's two full axes, which take the shortcut, and its near misses, which do
        // not: one zero inside a half, on its diagonal, one non-zero or NaN between them.
        let halves = StateMatrix::from_fn(|i, j| {
            if (i < 4) == (j < 4) {
                1.0 + (i + j) as f64
            } else {
                0.0
            }
        });
        assert!(two_full_halves(&halves).is_some());
        cases.push(halves);
        for (i, j, value) in [
            (1, 2, 0.0),
            (6, 6, 0.0),
            (5, 4, -0.0),
            (2, 6, 0.5),
            (7, 0, f64::NAN),
            (4, 3, -0.0),
        ] {
            let mut near = halves;
            near[(i, j)] = value;
            assert_eq!(
                two_full_halves(&near).is_some(),
                value == 0.0 && (i < 4) != (j < 4),
                "({i}, {j}) = {value}"
            );
            cases.push(near);
        }
        for _ in 0..400 {
            let density = next() * 0.3;
            cases.push(StateMatrix::from_fn(|i, j| {
                let u = next();
                if i == j {
                    1.0
                } else if u < density * 0.1 {
                    f64::NAN
                } else if u < density {
                    u - 0.5
                } else if u < density + 0.05 {
                    -0.0
                } else {
                    0.0
                }
            }));
        }
        for (k, m) in cases.iter().enumerate() {
            assert_eq!(listed(m), components(m), "case {k}: {m}");
        }
        assert_eq!(listed(&cases[3]), vec![(0..STATE_DIM).collect::<Vec<_>>()]);
    }

    fn lcg(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed.wrapping_mul(0x9E3779B97F4A7C15) | 1;
        move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    fn update(filter: &mut KalmanFilter, info: &Information) -> Result<(), EstimationError> {
        let prior = filter.prior();
        filter.update(info, &prior)
    }

    fn random_spd(next: &mut impl FnMut() -> f64, scale: f64) -> StateMatrix {
        let l = StateMatrix::from_fn(|_, _| next());
        (l * l.transpose() + StateMatrix::identity() * 0.1) * scale
    }

    /// The update against the batch weighted least-squares solution of the stacked problem
    /// `[x̂⁻; y] = [I; H] x + noise(blkdiag(Σ⁻, R))`, computed with explicit inverses.
    #[test]
    fn update_equals_batch_least_squares() {
        let mut next = lcg(7);
        for rows in [1usize, 3, 8, 12] {
            let prior = random_spd(&mut next, 1.0);
            let x_prior = StateVector::from_fn(|_, _| next());
            let h = DMatrix::from_fn(rows, STATE_DIM, |_, _| next());
            let r_diag: Vec<f64> = (0..rows).map(|_| 0.5 + next().abs()).collect();
            let y = nalgebra::DVector::from_fn(rows, |_, _| next());
            let r_inv = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
                rows,
                r_diag.iter().map(|r| 1.0 / r),
            ));
            let j = h.transpose() * &r_inv * &h;
            let i = h.transpose() * &r_inv * &y;
            let info = Information::full(
                StateMatrix::from_column_slice(j.as_slice()),
                StateVector::from_column_slice(i.as_slice()),
            );
            let mut filter = KalmanFilter::new(
                StateMatrix::identity(),
                StateMatrix::zeros(),
                x_prior,
                prior,
            );
            update(&mut filter, &info).unwrap();

            let prior_inv = prior.try_inverse().unwrap();
            let normal = prior_inv + StateMatrix::from_column_slice(j.as_slice());
            let expected_cov = normal.try_inverse().unwrap();
            let expected_x = expected_cov * (prior_inv * x_prior + info.vector);
            assert_relative_eq!(
                *filter.covariance(),
                expected_cov,
                epsilon = 1e-11,
                max_relative = 1e-9
            );
            assert_relative_eq!(
                *filter.estimate(),
                expected_x,
                epsilon = 1e-10,
                max_relative = 1e-9
            );
        }
    }

    /// Over 10⁴ slots without observations Σ grows to ~10¹⁹ (position variance ∝ k⁷); it stays exactly symmetric and
    /// positive semidefinite to rounding: its smallest eigenvalue is no more negative than
    /// the eigensolver's own error, n·ε·λ_max.
    #[test]
    fn covariance_stays_psd_over_a_long_gap_and_rank_deficient_updates() {
        let model = Model::paper();
        let mut filter = KalmanFilter::new(
            model.a,
            model.filter_process_noise,
            StateVector::zeros(),
            StateMatrix::identity() * 1e-3,
        );
        let check = |sigma: &StateMatrix| {
            assert_eq!(*sigma, sigma.transpose());
            let eig = sigma.symmetric_eigenvalues();
            let max = eig.max();
            assert!(
                eig.min() >= -(STATE_DIM as f64) * f64::EPSILON * max,
                "eigenvalues {eig}"
            );
        };
        for _ in 0..10_000 {
            filter.predict();
        }
        check(filter.covariance());
        assert!(filter.covariance().max() > 1e18);
        // Rank-1 and rank-3 observations of a few directions, as through a rank-deficient channel.
        let mut next = lcg(3);
        for rank in [1usize, 3, 1, 3] {
            let h =
                SMatrix::<f64, 3, STATE_DIM>::from_fn(|i, _| if i < rank { next() } else { 0.0 });
            let info = Information::full(
                h.transpose() * h * 1e3,
                h.transpose() * SMatrix::<f64, 3, 1>::from_fn(|_, _| next()),
            );
            update(&mut filter, &info).unwrap();
            check(filter.covariance());
            for _ in 0..500 {
                filter.predict();
            }
            check(filter.covariance());
        }
        // The baseline's structure: positions alone observed, the rest unobserved.
        for _ in 0..5_000 {
            filter.predict();
        }
        let mut d = [0.0; STATE_DIM];
        d[0] = 1e3;
        d[4] = 1e3;
        let info = Information {
            matrix: InformationMatrix::Diagonal(d),
            vector: StateVector::repeat(0.5),
        };
        update(&mut filter, &info).unwrap();
        check(filter.covariance());
        // Σ⁺ᵢᵢ = Σᵢᵢ/(1 + dΣᵢᵢ) = 1/d to within 1/(d²Σᵢᵢ) ≈ 10⁻¹⁷ here; rounding in a
        // covariance of norm ~10¹¹ leaves a few parts in 10⁶.
        for i in [0, 4] {
            let posterior = filter.covariance()[(i, i)];
            assert!(
                (posterior * 1e3 - 1.0).abs() < 1e-4,
                "an observed state's variance falls to 1/d: {posterior}"
            );
        }
        assert!(filter.estimate().iter().all(|v| v.is_finite()));
    }

    /// The prediction and the updates by axis blocks equal the dense `A Σ Aᵀ + W` and
    /// `(Σ⁻¹ + J)⁻¹` while the axes stay uncoupled, and still do after an observation
    /// couples them (the filter then works on the whole matrix).
    #[test]
    fn prediction_and_updates_by_blocks_equal_the_dense_ones() {
        let model = Model::paper();
        let (a, w) = (model.a, model.filter_process_noise);
        let mut filter =
            KalmanFilter::new(a, w, StateVector::zeros(), StateMatrix::identity() * 1e-3);
        assert_eq!(filter.blocks.count(), 2);
        let close = |got: &StateMatrix, want: &StateMatrix| {
            assert!(
                (got - want).norm() <= 1e-13 * want.norm(),
                "{got} vs {want}"
            );
        };
        for _ in 0..50 {
            let before = *filter.covariance();
            filter.predict();
            close(filter.covariance(), &(a * before * a.transpose() + w));
        }
        // The baseline's diagonal information keeps the axes apart.
        let mut d = [0.0; STATE_DIM];
        d[1] = 10.0;
        d[6] = 3.0;
        let diagonal = Information {
            matrix: InformationMatrix::Diagonal(d),
            vector: StateVector::repeat(0.1),
        };
        // Updates computed by blocks equal the dense information form (Σ⁻¹ + J)⁻¹, for the
        // baseline's diagonal J and the proposed precoder's J in the prior's eigenbasis.
        let mut eigen_d = [0.0; STATE_DIM];
        eigen_d[0] = 2.0;
        eigen_d[3] = 0.5;
        let in_eigenbasis = Information {
            matrix: InformationMatrix::PriorEigenbasis(eigen_d),
            vector: StateVector::repeat(-0.2),
        };
        for info in [&diagonal, &in_eigenbasis, &diagonal] {
            let prior = *filter.covariance();
            let x = *filter.estimate();
            let j = info.matrix.dense(&Prior::new(prior)).unwrap();
            let expected = (prior.try_inverse().unwrap() + j).try_inverse().unwrap();
            let expected_x = expected * (prior.try_inverse().unwrap() * x + info.vector);
            update(&mut filter, info).unwrap();
            assert_eq!(filter.blocks.count(), 2);
            close(filter.covariance(), &expected);
            assert!((filter.estimate() - expected_x).norm() <= 1e-9 * expected_x.norm());
            assert_eq!(*filter.covariance(), filter.covariance().transpose());
            for _ in 0..5 {
                filter.predict();
            }
        }
        // A measurement of s_x + s_y couples them.
        let mut h = StateVector::zeros();
        h[0] = 1.0;
        h[4] = 1.0;
        let prior = *filter.covariance();
        let expected = (prior.try_inverse().unwrap() + h * h.transpose())
            .try_inverse()
            .unwrap();
        update(&mut filter, &Information::full(h * h.transpose(), h)).unwrap();
        close(filter.covariance(), &expected);
        assert_eq!(filter.blocks.count(), 1);
        assert!(filter.covariance()[(0, 4)] != 0.0);
        for _ in 0..50 {
            let before = *filter.covariance();
            filter.predict();
            close(filter.covariance(), &(a * before * a.transpose() + w));
        }
    }

    #[test]
    fn non_finite_input_is_an_error() {
        let mut filter = KalmanFilter::new(
            StateMatrix::identity(),
            StateMatrix::zeros(),
            StateVector::zeros(),
            StateMatrix::identity(),
        );
        let mut j = StateMatrix::zeros();
        j[(0, 0)] = f64::NAN;
        let info = Information::full(j, StateVector::zeros());
        assert_eq!(update(&mut filter, &info), Err(EstimationError::NonFinite));
        assert_eq!(*filter.covariance(), StateMatrix::identity());
        // A bad vector with a good matrix is refused too, and the estimate is untouched.
        let mut vector = StateVector::zeros();
        vector[3] = f64::INFINITY;
        let info = Information::full(StateMatrix::identity(), vector);
        assert_eq!(update(&mut filter, &info), Err(EstimationError::NonFinite));
        assert_eq!(*filter.estimate(), StateVector::zeros());
    }

    #[test]
    fn zero_information_leaves_the_posterior_at_the_prior() {
        let mut next = lcg(11);
        let prior = random_spd(&mut next, 3.0);
        let x = StateVector::from_fn(|_, _| next());
        let mut filter = KalmanFilter::new(StateMatrix::identity(), StateMatrix::zeros(), x, prior);
        update(&mut filter, &Information::zero()).unwrap();
        assert_relative_eq!(
            *filter.covariance(),
            prior,
            max_relative = 1e-12,
            epsilon = 1e-14
        );
        assert_relative_eq!(*filter.estimate(), x, epsilon = 1e-15);
    }

    /// The three structures of J give the same update as the dense one and as the explicit
    /// information-form inverse, for the same J.
    #[test]
    fn structured_updates_agree_with_the_general_one() {
        let mut next = lcg(21);
        for _ in 0..20 {
            let prior = random_spd(&mut next, 2.0);
            let x = StateVector::from_fn(|_, _| next());
            let i = StateVector::from_fn(|_, _| next());
            let d: [f64; STATE_DIM] =
                core::array::from_fn(|k| if k % 3 == 2 { 0.0 } else { 5.0 * next().abs() });
            for structured in [
                InformationMatrix::PriorEigenbasis(d),
                InformationMatrix::Diagonal(d),
            ] {
                let dense = structured.dense(&Prior::new(prior)).unwrap();
                let run = |matrix| {
                    let mut f =
                        KalmanFilter::new(StateMatrix::identity(), StateMatrix::zeros(), x, prior);
                    // A fresh prior each run: the Cholesky and the eigen roots both get used.
                    f.update(&Information { matrix, vector: i }, &Prior::new(prior))
                        .unwrap();
                    (*f.estimate(), *f.covariance())
                };
                let (xs, ps) = run(structured);
                let (xd, pd) = run(InformationMatrix::Full(dense));
                let prior_inv = prior.try_inverse().unwrap();
                let expected = (prior_inv + dense).try_inverse().unwrap();
                let expected_x = expected * (prior_inv * x + i);
                assert_relative_eq!(ps, pd, epsilon = 1e-12, max_relative = 1e-9);
                assert_relative_eq!(ps, expected, epsilon = 1e-12, max_relative = 1e-9);
                assert_relative_eq!(xs, xd, epsilon = 1e-11, max_relative = 1e-9);
                assert_relative_eq!(xs, expected_x, epsilon = 1e-11, max_relative = 1e-9);
            }
        }
    }

    #[test]
    fn prior_modes_reconstruct_the_covariance() {
        let mut next = lcg(5);
        let sigma = random_spd(&mut next, 1.0);
        let modes = PriorModes::new(&sigma).unwrap();
        assert!(modes.values.windows(2).all(|w| w[0] >= w[1]));
        assert_relative_eq!(
            modes.root() * modes.root().transpose(),
            sigma,
            epsilon = 1e-13,
            max_relative = 1e-12
        );
        assert_relative_eq!(
            modes.vectors.transpose() * modes.vectors,
            StateMatrix::identity(),
            epsilon = 1e-14
        );
        let mut bad = sigma;
        bad[(2, 2)] = f64::INFINITY;
        assert_eq!(PriorModes::new(&bad), Err(EstimationError::NonFinite));
    }

    /// A covariance of two uncoupled axes is decomposed per axis: the eigenvectors have no
    /// cross-axis entries, and the result reconstructs Σ like the full decomposition.
    #[test]
    fn uncoupled_axes_are_decomposed_per_axis() {
        let mut next = lcg(9);
        let full = random_spd(&mut next, 1.0);
        let mut sigma = StateMatrix::zeros();
        for (i, j) in (0..STATE_DIM).flat_map(|i| (0..STATE_DIM).map(move |j| (i, j))) {
            if (i < 4) == (j < 4) {
                sigma[(i, j)] = full[(i, j)];
            }
        }
        let groups = uncoupled_groups(&sigma);
        assert_eq!((groups[0].len, groups[1].len, groups[2].len), (4, 4, 0));
        let modes = PriorModes::new(&sigma).unwrap();
        for k in 0..STATE_DIM {
            let v = modes.vectors.column(k);
            let x_part = v.rows(0, 4).norm();
            assert!(
                x_part == 0.0 || x_part == 1.0 || (x_part - 1.0).abs() < 1e-15,
                "mode {k} mixes the axes"
            );
            assert!(x_part.min(v.rows(4, 4).norm()) == 0.0);
        }
        assert_relative_eq!(
            modes.root() * modes.root().transpose(),
            sigma,
            epsilon = 1e-13,
            max_relative = 1e-12
        );
        assert!(modes.values.windows(2).all(|w| w[0] >= w[1]));
        // A diagonal covariance: eight groups of one.
        let diagonal = StateMatrix::from_diagonal(&StateVector::from([
            3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0,
        ]));
        let modes = PriorModes::new(&diagonal).unwrap();
        assert_eq!(modes.values, [9.0, 6.0, 5.0, 4.0, 3.0, 2.0, 1.0, 1.0]);
    }
}
