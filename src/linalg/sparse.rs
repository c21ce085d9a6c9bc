//! Products with the model's sparse matrices, stored as their non-zero entries.
//!
//! ```text
//! A x,  A Σ Aᵀ + W,  ⟨W, Σ⟩ = Σᵢⱼ Wᵢⱼ Σᵢⱼ   with A, W stored as their non-zero entries
//! ```

use super::DiagonalBlocks;
use crate::plant::{STATE_DIM, StateMatrix, StateVector};

/// An n×n matrix as its non-zero entries, for the model's matrices: the UAV's dynamics have
/// 20 non-zeros of 64, its Lyapunov and noise weights are diagonal, so products with them
/// cost a fraction of the dense ones. Exact for any matrix: a dense one simply has 64
/// entries.
///
/// The entries are kept twice: column by column for the reductions, and row by row so that
/// each output of a product accumulates in registers rather than through memory (a chain
/// of loads and stores that costs more than the arithmetic). Both orders add the terms of
/// one output in increasing column order, so either gives the same bits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SparseMatrix {
    entries: [(u8, u8, f64); STATE_DIM * STATE_DIM],
    len: usize,
    /// Row i's non-zeros `(column, value)` are `by_row[row_start[i]..row_start[i + 1]]`.
    by_row: [(u8, f64); STATE_DIM * STATE_DIM],
    row_start: [u8; STATE_DIM + 1],
    /// The matrix itself, for products where the dense loop is faster than the sparse one.
    dense: StateMatrix,
    /// Whether every non-zero is on the diagonal (the noise roots, the formation selector):
    /// the product is then one multiplication per state.
    diagonal: bool,
    /// The diagonal, contiguous, so that a diagonal product runs two states an instruction.
    diagonal_entries: [f64; STATE_DIM],
    /// Whether every non-zero is on or above the diagonal (the UAV's `A`, a chain of
    /// integrators per axis): the two-block congruence of every prediction then skips the
    /// terms below it, a third of its products.
    upper: bool,
    /// Whether, in addition, no non-zero couples the first half of the states with the
    /// second (the UAV's two axes): `A x` is then two 4×4 triangles, 20 products of 64.
    upper_halves: bool,
}

impl SparseMatrix {
    /// The non-zero entries of `m`.
    pub fn new(m: &StateMatrix) -> Self {
        let mut entries = [(0, 0, 0.0); STATE_DIM * STATE_DIM];
        let mut len = 0;
        for j in 0..STATE_DIM {
            for i in 0..STATE_DIM {
                if m[(i, j)] != 0.0 {
                    entries[len] = (i as u8, j as u8, m[(i, j)]);
                    len += 1;
                }
            }
        }
        let mut by_row = [(0, 0.0); STATE_DIM * STATE_DIM];
        let mut row_start = [0u8; STATE_DIM + 1];
        let mut next = 0;
        for i in 0..STATE_DIM {
            row_start[i] = next as u8;
            for j in 0..STATE_DIM {
                if m[(i, j)] != 0.0 {
                    by_row[next] = (j as u8, m[(i, j)]);
                    next += 1;
                }
            }
        }
        row_start[STATE_DIM] = next as u8;
        Self {
            entries,
            len,
            by_row,
            row_start,
            dense: *m,
            diagonal: entries[..len].iter().all(|&(i, j, _)| i == j),
            diagonal_entries: std::array::from_fn(|i| m[(i, i)]),
            upper: entries[..len].iter().all(|&(i, j, _)| i <= j),
            upper_halves: entries[..len].iter().all(|&(i, j, _)| {
                let half = STATE_DIM / 2;
                i <= j && (usize::from(i) < half) == (usize::from(j) < half)
            }),
        }
    }

    fn entries(&self) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
        self.entries[..self.len]
            .iter()
            .map(|&(i, j, v)| (i as usize, j as usize, v))
    }

    /// Row i's non-zeros as `(column, value)`, in increasing column order.
    #[inline(always)]
    fn row(&self, i: usize) -> &[(u8, f64)] {
        &self.by_row[self.row_start[i] as usize..self.row_start[i + 1] as usize]
    }

    /// Number of non-zero entries.
    pub fn non_zeros(&self) -> usize {
        self.len
    }

    /// `M x`. Beyond two non-zeros per row the dense product, which vectorises, is faster
    /// (8 against 15 ns for the UAV's 20 non-zeros); it adds each row's terms in the same
    /// increasing column order, the zeros changing nothing, so both give the same values.
    /// The UAV's `A` (two upper triangles, one per axis) takes the same loop over its
    /// triangles only: 20 products instead of 64, the same values again (for a finite `x`:
    /// the dense loop's `0·∞` would be NaN where this one skips the term).
    pub fn mul_vector(&self, x: &StateVector) -> StateVector {
        if self.upper_halves && self.len > 2 * STATE_DIM {
            // The same column order restricted to the two triangles: the terms skipped are
            // exact zeros, added first to sums that start at +0.
            // Fixed trip counts with a condition, so that the loops unroll whole.
            let (m, mut y) = (self.dense.as_slice(), [0.0; STATE_DIM]);
            const HALF: usize = STATE_DIM / 2;
            for j in 0..STATE_DIM {
                for i in 0..STATE_DIM {
                    if i <= j && i / HALF == j / HALF {
                        y[i] += m[j * STATE_DIM + i] * x[j];
                    }
                }
            }
            return StateVector::from(y);
        }
        if self.len > 2 * STATE_DIM {
            // Column by column as nalgebra's product, unrolled over fixed arrays.
            let mut y = [0.0; STATE_DIM];
            for (column, &xj) in self.dense.as_slice().chunks_exact(STATE_DIM).zip(x.iter()) {
                for (yi, &m) in y.iter_mut().zip(column) {
                    *yi += m * xj;
                }
            }
            return StateVector::from(y);
        }
        if self.diagonal {
            // The sparse sum of a row's one term, 0 + mᵢᵢxᵢ, and 0 for an empty row.
            let mut y = [0.0; STATE_DIM];
            for ((yi, &m), &xi) in y.iter_mut().zip(&self.diagonal_entries).zip(x.iter()) {
                *yi = if m == 0.0 { 0.0 } else { 0.0 + m * xi };
            }
            return StateVector::from(y);
        }
        StateVector::from_fn(|i, _| {
            let mut sum = 0.0;
            for &(j, v) in self.row(i) {
                sum += v * x[j as usize];
            }
            sum
        })
    }

    /// `out[lo..lo + L, j] = Σₖ Mⱼₖ src[lo..lo + L, k]` for every j, with `lo` the start of
    /// j's block, all of size `L`, or with `TRANSPOSED` the same values into row j,
    /// `out[j, lo..lo + L]`; entries outside the blocks are left alone. Each output is summed
    /// in registers and stored once.
    #[inline(always)]
    fn combine_columns<const L: usize, const TRANSPOSED: bool>(
        &self,
        src: &StateMatrix,
        blocks: &DiagonalBlocks,
        out: &mut StateMatrix,
    ) {
        let n = STATE_DIM;
        let (src, dst) = (src.as_slice(), out.as_mut_slice());
        for j in 0..n {
            let (lo, _) = blocks.range(j);
            let mut acc = [0.0; L];
            for &(k, v) in self.row(j) {
                let column: &[f64; L] = src[k as usize * n + lo..][..L]
                    .try_into()
                    .expect("a block of L rows");
                for (a, s) in acc.iter_mut().zip(column) {
                    *a += v * s;
                }
            }
            if TRANSPOSED {
                for (r, a) in acc.iter().enumerate() {
                    dst[(lo + r) * n + j] = *a;
                }
            } else {
                dst[j * n + lo..][..L].copy_from_slice(&acc);
            }
        }
    }

    /// `xᵀ M x`.
    pub fn quadratic_form(&self, x: &StateVector) -> f64 {
        self.entries().map(|(i, j, v)| x[i] * v * x[j]).sum()
    }

    /// `⟨M, S⟩ = Σᵢⱼ Mᵢⱼ Sᵢⱼ = tr(MᵀS)`.
    pub fn frobenius_dot(&self, s: &StateMatrix) -> f64 {
        self.entries().map(|(i, j, v)| v * s[(i, j)]).sum()
    }

    /// `M S Mᵀ + N` for symmetric `S` and `N`, exactly symmetric, where `M`, `S` and `N`
    /// have no entry outside the diagonal `blocks`: `U = S Mᵀ` column by column
    /// (`U[:, j] = Σₖ Mⱼₖ S[:, k]`, over the rows of j's block only, stored as rows of
    /// `Uᵀ`), then `M U = Uᵀ Mᵀ` the same way on `Uᵀ`, whose lower triangle plus `N`'s is
    /// mirrored to the upper one. The blocks (the two axes of the UAV) halve both passes;
    /// the skipped terms are exact zeros, so the result is the same, bit for bit, as with
    /// [`DiagonalBlocks::whole`]. `N` must be exactly symmetric (only its lower triangle is
    /// read); [`symmetric_part`] makes a computed one so.
    pub fn symmetric_congruence(
        &self,
        s: &StateMatrix,
        n_add: &StateMatrix,
        blocks: &DiagonalBlocks,
    ) -> StateMatrix {
        let mut out = *s;
        self.symmetric_congruence_in_place(&mut out, n_add, blocks);
        out
    }

    /// [`symmetric_congruence`](Self::symmetric_congruence) in place, `S ← M S Mᵀ + N`, as
    /// the filter's prediction needs it: the second pass writes every entry of the blocks
    /// and those between them are zero before and after, so nothing is copied or cleared.
    pub fn symmetric_congruence_in_place(
        &self,
        s: &mut StateMatrix,
        n_add: &StateMatrix,
        blocks: &DiagonalBlocks,
    ) {
        let whole;
        // Each block size is its own unrolled loop; blocks of unequal sizes take the whole.
        macro_rules! passes {
            ($size:literal, $blocks:expr) => {{
                let mut ut = StateMatrix::zeros();
                self.combine_columns::<$size, true>(s, $blocks, &mut ut);
                self.combine_columns::<$size, false>(&ut, $blocks, s);
            }};
        }
        let blocks = match blocks.uniform_size() {
            Some(4) if STATE_DIM == 8 => {
                if self.upper {
                    self.congruence_of_two_blocks::<true>(s, n_add);
                } else {
                    self.congruence_of_two_blocks::<false>(s, n_add);
                }
                return;
            }
            Some(4) => {
                passes!(4, blocks);
                blocks
            }
            Some(2) => {
                passes!(2, blocks);
                blocks
            }
            _ => {
                whole = DiagonalBlocks::whole();
                passes!(8, &whole);
                &whole
            }
        };
        let (out, noise) = (s.as_mut_slice(), n_add.as_slice());
        for j in 0..STATE_DIM {
            let (_, hi) = blocks.range(j);
            for r in j..hi {
                let value = out[j * STATE_DIM + r] + noise[j * STATE_DIM + r];
                out[j * STATE_DIM + r] = value;
                out[r * STATE_DIM + j] = value;
            }
        }
    }
}

impl SparseMatrix {
    /// [`symmetric_congruence_in_place`](Self::symmetric_congruence_in_place) for the UAV's
    /// two axes, blocks of four states: each block of `M` dense in registers, `U = S Mᵀ` whole
    /// and `M U` only on and below the diagonal. The prediction of every slot is this
    /// product, and the general passes spend most of their time indexing the non-zeros.
    /// Each sum runs over the block's columns in increasing order, as the sparse passes' do;
    /// the zeros they skip add exact zeros here, so the values are the same bit for bit
    /// (tested against the whole-matrix passes).
    ///
    /// With `UPPER` (`M` has nothing below its diagonal: the UAV's `A`, a chain of integrators
    /// per axis) the sums start at the first column that can be non-zero: `U[k, r]` at
    /// `j = r`, `(M U)[j, r]` at `k = j`. What they skip are exact zeros, added first to a sum
    /// that starts at +0, so the bits are the same again. Each block start is a constant and
    /// each loop has a fixed trip count with a condition in place of a variable bound, so the
    /// compiler unrolls them whole and pairs the outputs in SSE2 registers (586 → 462
    /// instructions a prediction).
    #[inline(always)]
    fn congruence_of_two_blocks<const UPPER: bool>(
        &self,
        s: &mut StateMatrix,
        n_add: &StateMatrix,
    ) {
        self.congruence_of_block::<0, UPPER>(s, n_add);
        self.congruence_of_block::<4, UPPER>(s, n_add);
    }

    /// The block of states `LO..LO + 4` of
    /// [`congruence_of_two_blocks`](Self::congruence_of_two_blocks).
    #[inline(always)]
    fn congruence_of_block<const LO: usize, const UPPER: bool>(
        &self,
        s: &mut StateMatrix,
        n_add: &StateMatrix,
    ) {
        const N: usize = STATE_DIM;
        let lo = LO;
        // mc[j][r] = M[r, j] and sc[j][k] = S[k, j], the block's columns.
        let (mut mc, mut sc) = ([[0.0; 4]; 4], [[0.0; 4]; 4]);
        let (m_all, s_all) = (self.dense.as_slice(), s.as_slice());
        for j in 0..4 {
            for r in 0..4 {
                mc[j][r] = m_all[(lo + j) * N + lo + r];
                sc[j][r] = s_all[(lo + j) * N + lo + r];
            }
        }
        // u[r][k] = (S Mᵀ)[k, r] = Σⱼ M[r, j] S[k, j].
        let mut u = [[0.0; 4]; 4];
        for (r, ur) in u.iter_mut().enumerate() {
            for j in 0..4 {
                if !UPPER || j >= r {
                    for k in 0..4 {
                        ur[k] += mc[j][r] * sc[j][k];
                    }
                }
            }
        }
        // Column r of M U: (M U)[j, r] = Σₖ M[j, k] U[k, r] for j ≤ r, plus N.
        let (out, noise) = (s.as_mut_slice(), n_add.as_slice());
        for (r, ur) in u.iter().enumerate() {
            let mut acc = [0.0; 4];
            for k in 0..4 {
                for j in 0..4 {
                    if (!UPPER || j <= k) && j <= r {
                        acc[j] += mc[k][j] * ur[k];
                    }
                }
            }
            for j in 0..4 {
                if j <= r {
                    let value = acc[j] + noise[(lo + j) * N + lo + r];
                    out[(lo + j) * N + lo + r] = value;
                    out[(lo + r) * N + lo + j] = value;
                }
            }
        }
    }
}

/// `(M + Mᵀ)/2`, exactly symmetric: a computed covariance such as `W + B Q Bᵀ` can differ from
/// its transpose in the last bit.
pub fn symmetric_part(m: &StateMatrix) -> StateMatrix {
    StateMatrix::from_fn(|i, j| 0.5 * (m[(i, j)] + m[(j, i)]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::test_matrices::lcg;

    /// Sparse products equal the dense ones, for sparse and for dense matrices.
    #[test]
    fn sparse_products_equal_dense_ones() {
        let mut next = lcg(17);
        let model = crate::model::Model::paper();
        let dense_random = StateMatrix::from_fn(|_, _| next());
        for m in [
            model.a,
            model.closed_loop,
            model.observed_weight,
            dense_random,
            StateMatrix::zeros(),
        ] {
            let sparse = SparseMatrix::new(&m);
            let x = StateVector::from_fn(|_, _| next());
            let l = StateMatrix::from_fn(|_, _| next());
            let s = l * l.transpose();
            // Either path adds each row's terms in nalgebra's order: the same values.
            assert_eq!(sparse.mul_vector(&x), m * x);
            assert!(
                (sparse.quadratic_form(&x) - x.dot(&(m * x))).abs() <= 1e-13 * (1.0 + m.norm())
            );
            assert!(
                (sparse.frobenius_dot(&s) - m.component_mul(&s).sum()).abs()
                    <= 1e-13 * (1.0 + m.norm() * s.norm())
            );
            let expected = m * s * m.transpose();
            let q = l.transpose() * l;
            let q = symmetric_part(&q);
            let symmetric = sparse.symmetric_congruence(&s, &q, &DiagonalBlocks::whole());
            assert_eq!(symmetric, symmetric.transpose());
            assert!(
                (symmetric - (expected + q)).norm() <= 1e-13 * (1.0 + expected.norm() + q.norm())
            );
        }
        assert_eq!(SparseMatrix::new(&model.a).non_zeros(), 20);
        // A diagonal with zeros (the formation selector's form): the dense product's values,
        // and an exact zero for an empty row whatever the state holds there.
        let selector = model.sparse.formation_selector;
        let d = StateMatrix::from_diagonal(&StateVector::from_fn(|i, _| {
            if i % 3 == 1 { 0.0 } else { next() - 0.5 }
        }));
        for _ in 0..50 {
            let x = StateVector::from_fn(|_, _| next() - 0.5);
            assert_eq!(SparseMatrix::new(&d).mul_vector(&x), d * x);
            let mut wild = x;
            wild[1] = f64::INFINITY;
            wild[4] = f64::NAN;
            let y = SparseMatrix::new(&d).mul_vector(&wild);
            assert_eq!((y[1], y[4]), (0.0, 0.0));
            assert_eq!(y[0], d[(0, 0)] * wild[0]);
            assert_eq!(
                selector.mul_vector(&x),
                model.params().formation_selector * x
            );
        }
        // The sparse path itself (a diagonal and a bidiagonal) against the dense product.
        for m in [
            model.observed_weight,
            StateMatrix::from_fn(|i, j| if j == i || j == i + 1 { next() } else { 0.0 }),
        ] {
            let sparse = SparseMatrix::new(&m);
            assert!(sparse.non_zeros() <= 2 * STATE_DIM);
            let x = StateVector::from_fn(|_, _| next());
            assert_eq!(sparse.mul_vector(&x), m * x);
        }
    }

    /// The triangular shortcuts (two upper triangles in `mul_vector`, the upper blocks in the
    /// congruence) give the dense product's and the whole passes' bits, and only matrices of
    /// their shape take them: one entry below the diagonal, or one coupling the halves
    /// above it, and the full product is back (which a shortcut taken anyway would miss).
    #[test]
    fn triangular_shortcuts_are_exact_and_taken_only_when_they_hold() {
        let mut next = lcg(41);
        let blocks =
            DiagonalBlocks::from_ranges(std::array::from_fn(
                |i| {
                    if i < 4 { (0, 4) } else { (4, 8) }
                },
            ));
        for case in 0..300 {
            let same_half = |i: usize, j: usize| (i < 4) == (j < 4);
            let mut m = StateMatrix::from_fn(|i, j| {
                // Some triangle entries are zero too, as in a model with fewer couplings.
                if i <= j && same_half(i, j) && case % 5 != i % 5 {
                    next()
                } else {
                    0.0
                }
            });
            match case % 3 {
                // Below the diagonal inside a block: the blocks hold, the triangles do not.
                1 => {
                    let (lo, row) = (4 * (case / 3 % 2), case % 4 + 1);
                    m[(lo + row.min(3), lo + case / 7 % row.min(3))] = 0.5 + next();
                }
                // Above the diagonal, coupling the halves.
                2 => m[(case % 4, 4 + case / 4 % 4)] = 0.5 + next(),
                _ => {}
            }
            let sparse = SparseMatrix::new(&m);
            let x = StateVector::from_fn(|_, _| 10.0 * next());
            assert_eq!(sparse.mul_vector(&x), m * x, "case {case}");
            if case % 3 != 2 {
                let l = StateMatrix::from_fn(|r, c| if same_half(r, c) { next() } else { 0.0 });
                let s = l * l.transpose();
                let w = symmetric_part(&StateMatrix::from_fn(|r, c| {
                    if same_half(r, c) { next() } else { 0.0 }
                }));
                let blocked = sparse.symmetric_congruence(&s, &w, &blocks);
                let whole = sparse.symmetric_congruence(&s, &w, &DiagonalBlocks::whole());
                assert_eq!(blocked, whole, "case {case}");
                let expected = m * s * m.transpose() + w;
                assert!((blocked - expected).norm() <= 1e-13 * (1.0 + expected.norm()));
            }
        }
    }
}
