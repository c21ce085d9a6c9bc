//! Linear algebra the slot loop needs and no crate does cheaply enough: the Householder
//! reductions to tridiagonal form (Hermitian for the channel, real for the covariance
//! blocks), the eigenproblem of a real symmetric tridiagonal matrix, the second half of
//! every eigendecomposition here, its eigenvalues alone without square roots
//! ([`tridiagonal_eigenvalues`]; for spectral sampling's small orders all at once,
//! [`spectrum_eigenvalues`]), and products with the model's
//! sparse, block-diagonal matrices.
//!
//! ```text
//! A = Q T Qᴴ,   A Hermitian (or real symmetric), T real symmetric tridiagonal, Q Householder
//! T = Z Λ Zᵀ,   T = tridiag(e, d, e),   Z orthogonal (accumulated rotations)
//! A x,  A Σ Aᵀ + W,  ⟨W, Σ⟩ = Σᵢⱼ Wᵢⱼ Σᵢⱼ   with A, W stored as their non-zero entries
//! ```
//!
//! Matrices this small are bound by latency and memory traffic, not arithmetic: each loop
//! here sums in registers rather than through memory, skips the exact zeros between the
//! UAV's two axis blocks, and keeps chains of dependent operations short.
//!
//! The implicit QL iteration with Wilkinson shifts (EISPACK `tql2`; Numerical Recipes
//! `tqli`): each sweep chases a bulge from the bottom of the unreduced block to its top with
//! plane rotations, applied to columns of `Z`, which nalgebra stores contiguously. The
//! dense solvers would first re-reduce `T` (already tridiagonal) and rotate rows.
//!
//! One file per operation: the reductions ([`hermitian_tridiagonal`],
//! [`symmetric_tridiagonal`]), the tridiagonal eigenproblem ([`tridiagonal_eigen`]), the
//! sparse products ([`SparseMatrix`]) and the diagonal blocks ([`DiagonalBlocks`]).

mod aberth;
mod blocks;
mod complex;
mod finite;
mod householder;
mod ql;
mod root_free;
mod side_by_side;
mod sparse;
#[cfg(test)]
mod test_matrices;

pub use aberth::spectrum_eigenvalues;
pub use blocks::{DiagonalBlocks, ROUNDING_ACROSS_BLOCKS};
pub use complex::C64;
pub use finite::{all_finite, all_finite_complex};
pub use householder::{HouseholderQ, hermitian_tridiagonal, symmetric_tridiagonal};
#[cfg(test)]
pub(crate) use ql::ql_iteration;
pub use ql::{NoConvergence, tridiagonal_eigen};
pub use root_free::tridiagonal_eigenvalues;
pub use side_by_side::tridiagonal_eigen_pair;
pub use sparse::{SparseMatrix, symmetric_part};
