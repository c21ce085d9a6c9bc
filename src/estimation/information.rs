//! An observation in information form, `J = HᵀR⁻¹H` and `i = HᵀR⁻¹y`, with the structure of
//! `J` when it is known: what the filter's update takes, whatever the channel was.

use super::EstimationError;
use super::prior::Prior;
use crate::plant::{STATE_DIM, StateMatrix, StateVector};

/// The Fisher information `J = HᵀR⁻¹H` of an observation, with its structure when known.
#[derive(Debug, Clone, Copy, PartialEq)]
// Boxing the dense variant would allocate in the slot loop; the enum lives on the stack.
#[allow(clippy::large_enum_variant)]
pub enum InformationMatrix {
    /// `J = S diag(d) Sᵀ` with `S` the eigenvectors of the prior covariance, strongest first
    /// (as in [`PriorModes`](super::PriorModes)): what the proposed precoder delivers (eq. F_opt).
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
