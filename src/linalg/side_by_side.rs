//! Independent latency-bound iterations run side by side (issue 14): the QL iteration and
//! its root-free form wait, step after step, on one division or square root, so a core
//! that steps two or three of them in turn finishes them in little more than the time of
//! the longest. A transmitting slot has three such problems: the prior covariance's two
//! axis blocks, and with spectral sampling the channel's eigenvalues.
//!
//! ```text
//! loop { rotate(first); rotate(second); companion.step() }      each result bit for bit alone's
//! ```

use super::{NoConvergence, QlLane};
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix};

/// Companion steps per rotation of the pair.
const COMPANION_STEPS: usize = 4;

/// An iteration that runs beside another one a step at a time, and keeps its own outcome
/// (so that its failure is its own, not the other's): the root-free QL's eigenvalues
/// ([`super::RootFreeIteration`]) beside the prior's eigenproblems.
pub trait Companion {
    /// Makes one step; `false` once there is nothing left to do.
    fn step(&mut self) -> bool;
}

/// No companion: the pair alone.
impl Companion for () {
    fn step(&mut self) -> bool {
        false
    }
}

/// Two independent tridiagonal eigenproblems, [`super::tridiagonal_eigen`] on each, solved
/// side by side: each step of the loop makes one rotation of each, so that the two chains of
/// dependent rotations (the iteration's cost: it is latency-bound) overlap instead of
/// following one another. Each result is [`super::tridiagonal_eigen`]'s, bit for bit. The
/// covariance's two axis blocks are such a pair (issue 14).
pub fn tridiagonal_eigen_pair<R1: Dim, C1: Dim, R2: Dim, C2: Dim>(
    first: (&mut [f64], &mut [f64], &mut OMatrix<f64, R1, C1>),
    second: (&mut [f64], &mut [f64], &mut OMatrix<f64, R2, C2>),
) -> Result<(), NoConvergence>
where
    DefaultAllocator: Allocator<R1, C1> + Allocator<R2, C2>,
{
    tridiagonal_eigen_pair_beside(first, second, &mut ())
}

/// [`tridiagonal_eigen_pair`] with a third, independent iteration stepped along, once per
/// rotation of the pair, until the pair is done: whatever of it is left, the caller
/// finishes. The pair's results are bit for bit [`tridiagonal_eigen_pair`]'s, and the
/// companion's its own, whatever the pair's outcome.
pub fn tridiagonal_eigen_pair_beside<R1: Dim, C1: Dim, R2: Dim, C2: Dim, T: Companion>(
    first: (&mut [f64], &mut [f64], &mut OMatrix<f64, R1, C1>),
    second: (&mut [f64], &mut [f64], &mut OMatrix<f64, R2, C2>),
    companion: &mut T,
) -> Result<(), NoConvergence>
where
    DefaultAllocator: Allocator<R1, C1> + Allocator<R2, C2>,
{
    let mut a = QlLane::new(first.0, first.1, first.2);
    let mut b = QlLane::new(second.0, second.1, second.2);
    let (mut in_a, mut in_b) = (a.next_sweep()?, b.next_sweep()?);
    let mut in_c = true;
    while in_a || in_b {
        if in_a && !a.rotate() {
            in_a = a.next_sweep()?;
        }
        if in_b && !b.rotate() {
            in_b = b.next_sweep()?;
        }
        // A root-free step is about a fifth of a pair of rotations with their vectors.
        for _ in 0..COMPANION_STEPS {
            in_c = in_c && companion.step();
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::{RootFreeIteration, tridiagonal_eigen, tridiagonal_eigenvalues};
    use super::*;
    use nalgebra::SMatrix;

    use crate::test_support::uniform;

    /// Side by side, each of the three problems gets what it gets alone, bit for bit: the
    /// pair's eigenpairs, and the companion's eigenvalues, whether the companion is the
    /// longer problem or the shorter, scaled or not; a companion the pair leaves unfinished
    /// is finished by its caller.
    #[test]
    fn each_problem_gets_its_own_result_bit_for_bit() {
        let mut next = uniform(5);
        for case in 0..400 {
            let (n, scale) = (1 + case % 9, [1.0, 1e-120, 1e130][case % 3]);
            let pair: Vec<([f64; 4], [f64; 4])> = (0..2)
                .map(|_| {
                    (
                        std::array::from_fn(|_| next() * 4.0),
                        std::array::from_fn(|_| next() - 0.5),
                    )
                })
                .collect();
            let d: Vec<f64> = (0..n).map(|_| scale * next() * 10.0).collect();
            let e2: Vec<f64> = (0..n).map(|_| scale * scale * next() * 3.0).collect();

            let alone_pair: Vec<_> = pair
                .iter()
                .map(|&(mut d, mut e)| {
                    let mut z = SMatrix::<f64, 4, 4>::identity();
                    tridiagonal_eigen(&mut d, &mut e, &mut z).unwrap();
                    (d, z)
                })
                .collect();
            let (mut d_alone, mut e2_alone) = (d.clone(), e2.clone());
            tridiagonal_eigenvalues(&mut d_alone, &mut e2_alone).unwrap();

            let ([mut d1, mut d2], [mut e1, mut e2p]) =
                ([pair[0].0, pair[1].0], [pair[0].1, pair[1].1]);
            let (mut z1, mut z2) = (
                SMatrix::<f64, 4, 4>::identity(),
                SMatrix::<f64, 4, 4>::identity(),
            );
            let (mut dc, mut e2c) = (d.clone(), e2.clone());
            let mut companion = RootFreeIteration::new(&mut dc, &mut e2c);
            tridiagonal_eigen_pair_beside(
                (&mut d1, &mut e1, &mut z1),
                (&mut d2, &mut e2p, &mut z2),
                &mut companion,
            )
            .unwrap();
            companion.finish().unwrap();
            assert_eq!((d1, z1), alone_pair[0], "case {case}");
            assert_eq!((d2, z2), alone_pair[1], "case {case}");
            assert_eq!(dc, d_alone, "case {case}");
        }
    }

    /// A pair that fails (a non-finite entry) leaves its companion to finish on its own, with
    /// its own result; a companion that fails keeps its failure and does not touch the pair.
    #[test]
    fn failures_stay_with_their_problem() {
        let d0 = [3.0, 1.0, 4.0, 1.5, 5.0, 9.0];
        let e0 = [0.5, 0.2, 0.7, 0.1, 0.3, 0.0];
        let (mut d_alone, mut e_alone) = (d0, e0);
        tridiagonal_eigenvalues(&mut d_alone, &mut e_alone).unwrap();

        let (mut d, mut e) = (d0, e0);
        let mut companion = RootFreeIteration::new(&mut d, &mut e);
        let (mut bad_d, mut bad_e) = ([1.0, f64::NAN, 2.0, 3.0], [0.5; 4]);
        let (mut good_d, mut good_e) = ([1.0, 2.0, 3.0, 4.0], [0.5; 4]);
        let (mut z1, mut z2) = (
            SMatrix::<f64, 4, 4>::identity(),
            SMatrix::<f64, 4, 4>::identity(),
        );
        assert!(
            tridiagonal_eigen_pair_beside(
                (&mut bad_d, &mut bad_e, &mut z1),
                (&mut good_d, &mut good_e, &mut z2),
                &mut companion,
            )
            .is_err()
        );
        companion.finish().unwrap();
        assert_eq!(d, d_alone);

        let (mut d, mut e) = (d0, [0.5, -1.0, 0.7, 0.1, 0.3, 0.0]);
        let mut failing = RootFreeIteration::new(&mut d, &mut e);
        let (mut pair_d, mut pair_e) = ([1.0, 2.0, 3.0, 4.0], [0.5; 4]);
        let mut z = SMatrix::<f64, 4, 4>::identity();
        let (mut other_d, mut other_e) = (pair_d, pair_e);
        let mut other_z = z;
        tridiagonal_eigen_pair_beside(
            (&mut pair_d, &mut pair_e, &mut z),
            (&mut other_d, &mut other_e, &mut other_z),
            &mut failing,
        )
        .unwrap();
        assert!(failing.finish().is_err());
        let (mut alone_d, mut alone_e) = ([1.0, 2.0, 3.0, 4.0], [0.5; 4]);
        let mut alone_z = SMatrix::<f64, 4, 4>::identity();
        tridiagonal_eigen(&mut alone_d, &mut alone_e, &mut alone_z).unwrap();
        assert_eq!((pair_d, z), (alone_d, alone_z));
    }
}
