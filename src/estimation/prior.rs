//! The a-priori covariance of a transmission slot and its eigendecomposition
//! `Σ⁻ = S Λ Sᵀ`, computed block by block where the states split into groups that nothing
//! couples (the UAV's two axes): the basis the proposed precoder transmits in and the square
//! root the update starts from.

use super::EstimationError;
use crate::linalg::{all_finite, symmetric_tridiagonal, tridiagonal_eigen, tridiagonal_eigen_pair};
use crate::plant::{STATE_DIM, StateMatrix};
use nalgebra::SMatrix;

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
        // side, so that their latency-bound QL iterations overlap (`linalg::tridiagonal_eigen_pair`).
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
    use crate::estimation::test_covariances::{lcg, random_spd};
    use crate::plant::StateVector;
    use approx::assert_relative_eq;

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
