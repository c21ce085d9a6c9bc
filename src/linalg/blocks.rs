//! The diagonal blocks of the states — the UAV's two axes, which nothing couples — and the
//! products that skip the exact zeros between them.

use crate::plant::{STATE_DIM, StateMatrix};

/// A partition of the states into contiguous diagonal blocks with no coupling between them:
/// the two axes of the UAV, which neither the dynamics, the noise nor the paper's updates
/// couple. Products that respect the blocks skip the zeros between them.
#[derive(Clone, PartialEq, Eq)]
pub struct DiagonalBlocks {
    /// `(start, end)` of the block holding state i.
    ranges: [(usize, usize); STATE_DIM],
    /// For each entry of a column-major matrix, all bits but the sign if it lies outside the
    /// blocks, none inside: [`respected_by`](Self::respected_by) is then one AND and one OR
    /// per entry, which vectorises on any x86-64 (it runs twice in every update).
    outside: [u64; STATE_DIM * STATE_DIM],
}

impl std::fmt::Debug for DiagonalBlocks {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DiagonalBlocks")
            .field("ranges", &self.ranges)
            .finish()
    }
}

impl DiagonalBlocks {
    /// One block of all states: the partition every matrix respects.
    pub fn whole() -> Self {
        Self::from_ranges([(0, STATE_DIM); STATE_DIM])
    }

    /// The partition with `ranges[i]` the block of state i, and its mask.
    pub(super) fn from_ranges(ranges: [(usize, usize); STATE_DIM]) -> Self {
        let outside = core::array::from_fn(|k| {
            let (i, j) = (k % STATE_DIM, k / STATE_DIM);
            let (lo, hi) = ranges[j];
            if i < lo || i >= hi { !0 >> 1 } else { 0 }
        });
        Self { ranges, outside }
    }

    /// The finest contiguous partition that every matrix in `matrices` respects: a cut
    /// between states c − 1 and c where no matrix has a non-zero entry linking `..c` to
    /// `c..`.
    pub fn of(matrices: &[&StateMatrix]) -> Self {
        let separates = |c: usize| {
            matrices.iter().all(|m| {
                (0..c).all(|i| (c..STATE_DIM).all(|j| m[(i, j)] == 0.0 && m[(j, i)] == 0.0))
            })
        };
        let mut ranges = [(0, STATE_DIM); STATE_DIM];
        let mut start = 0;
        for c in 1..=STATE_DIM {
            if c == STATE_DIM || separates(c) {
                for range in &mut ranges[start..c] {
                    *range = (start, c);
                }
                start = c;
            }
        }
        Self::from_ranges(ranges)
    }

    /// `(start, end)` of the block holding state i.
    #[inline(always)]
    pub fn range(&self, i: usize) -> (usize, usize) {
        self.ranges[i]
    }

    /// The common size of the blocks, if they all have one.
    pub fn uniform_size(&self) -> Option<usize> {
        let (lo, hi) = self.ranges[0];
        let size = hi - lo;
        self.ranges
            .iter()
            .all(|&(lo, hi)| hi - lo == size)
            .then_some(size)
    }

    /// The number of blocks.
    pub fn count(&self) -> usize {
        (0..STATE_DIM).filter(|&i| self.ranges[i].0 == i).count()
    }

    /// Whether every entry of `m` outside the blocks is exactly zero.
    pub fn respected_by(&self, m: &StateMatrix) -> bool {
        // x ≠ 0 (NaN included, −0 not) exactly when its bits but the sign are not all zero;
        // every entry is looked at, without an early exit, so that the test vectorises.
        let outside = m
            .as_slice()
            .iter()
            .zip(&self.outside)
            .fold(0, |any, (x, mask)| any | (x.to_bits() & mask));
        outside == 0
    }

    /// `m` with its entries outside the blocks set to zero, when every one of them is below
    /// [`ROUNDING_ACROSS_BLOCKS`] of its largest entry: a matrix that respects the blocks in
    /// exact arithmetic but was computed in floating point (the information `Re(GᴴG)/σ²` of
    /// a precoder that couples no axes). `None` when one carries more than rounding.
    pub fn project_rounding(&self, m: &StateMatrix) -> Option<StateMatrix> {
        let scale = m.amax();
        let mut out = *m;
        for j in 0..STATE_DIM {
            let (lo, hi) = self.ranges[j];
            for i in (0..lo).chain(hi..STATE_DIM) {
                if m[(i, j)].abs() > ROUNDING_ACROSS_BLOCKS * scale {
                    return None;
                }
                out[(i, j)] = 0.0;
            }
        }
        Some(out)
    }
}

/// The relative size below which an entry between blocks is taken for rounding
/// ([`DiagonalBlocks::project_rounding`]): about 4500 ulps, far above the error of a Gram
/// matrix of a thousand antennas' products, far below any coupling that matters.
pub const ROUNDING_ACROSS_BLOCKS: f64 = 1e-12;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::SparseMatrix;
    use crate::linalg::test_matrices::lcg;

    /// The axes of the paper's model form two blocks; a product that respects them equals
    /// the whole one bit for bit, and one coupling entry anywhere merges the blocks.
    #[test]
    fn diagonal_blocks_skip_only_exact_zeros() {
        let mut next = lcg(29);
        let model = crate::model::Model::paper();
        let w = model.filter_process_noise;
        let blocks = DiagonalBlocks::of(&[&model.a, &w]);
        assert_eq!(blocks.count(), 2);
        assert_eq!(blocks.uniform_size(), Some(4));
        assert_eq!(blocks.range(5), (4, 8));
        assert_eq!(DiagonalBlocks::whole().count(), 1);
        let sparse = SparseMatrix::new(&model.a);
        for case in 0..200 {
            // A random covariance of the blocks' pattern.
            let l = StateMatrix::from_fn(|i, j| {
                if blocks.range(i) == blocks.range(j) {
                    next()
                } else {
                    0.0
                }
            });
            let s = l * l.transpose() * 10f64.powi(case % 12);
            assert!(blocks.respected_by(&s));
            let blocked = sparse.symmetric_congruence(&s, &w, &blocks);
            let whole = sparse.symmetric_congruence(&s, &w, &DiagonalBlocks::whole());
            assert_eq!(blocked, whole, "case {case}");
            assert!(blocks.respected_by(&blocked));
            // One coupling entry, in either triangle, is seen and merges the partition.
            let (i, j) = (case as usize % 4, 4 + case as usize % 4);
            let mut coupled = s;
            coupled[if case % 2 == 0 { (i, j) } else { (j, i) }] = 1e-300;
            assert!(!blocks.respected_by(&coupled));
            assert_eq!(DiagonalBlocks::of(&[&model.a, &coupled]).count(), 1);
        }
        // Unequal blocks (3 + 5) are found and take the whole-matrix passes.
        let mut m = StateMatrix::identity();
        m[(0, 2)] = 1.0;
        m[(3, 7)] = 1.0;
        let uneven = DiagonalBlocks::of(&[&m]);
        assert_eq!((uneven.count(), uneven.uniform_size()), (2, None));
        let s = m * m.transpose();
        let sparse_m = SparseMatrix::new(&m);
        assert_eq!(
            sparse_m.symmetric_congruence(&s, &s, &uneven),
            sparse_m.symmetric_congruence(&s, &s, &DiagonalBlocks::whole())
        );
    }

    /// `respected_by` is "every entry outside the blocks is `== 0.0`", entry by entry: one
    /// value at each position, of every kind (−0, the smallest subnormal, −1, 2, ∞, NaN), on the
    /// paper's two blocks, an uneven partition and the whole.
    #[test]
    fn respected_by_looks_at_every_entry_outside_the_blocks() {
        let mut m = StateMatrix::identity();
        m[(0, 2)] = 1.0;
        m[(3, 7)] = 1.0;
        let model = crate::model::Model::paper();
        let partitions = [
            DiagonalBlocks::of(&[&model.a]),
            DiagonalBlocks::of(&[&m]),
            DiagonalBlocks::whole(),
        ];
        let kinds = [-0.0, f64::from_bits(1), -1.0, 2.0, f64::INFINITY, f64::NAN];
        for blocks in &partitions {
            // Inside values of every kind never matter.
            let inside = StateMatrix::from_fn(|i, j| {
                if blocks.range(i) == blocks.range(j) {
                    kinds[(i + j) % kinds.len()]
                } else {
                    0.0
                }
            });
            assert!(blocks.respected_by(&inside), "{blocks:?}");
            for (i, j) in (0..STATE_DIM).flat_map(|i| (0..STATE_DIM).map(move |j| (i, j))) {
                for &x in &kinds {
                    let mut probe = inside;
                    probe[(i, j)] = x;
                    let within = blocks.range(i) == blocks.range(j);
                    let expected = within || x == 0.0;
                    assert_eq!(
                        blocks.respected_by(&probe),
                        expected,
                        "{blocks:?} ({i},{j}) = {x}"
                    );
                }
            }
        }
    }
}
