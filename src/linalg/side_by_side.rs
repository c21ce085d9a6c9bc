//! Independent latency-bound iterations run side by side: the QL iteration waits,
//! step after step, on one division or square root, so a core that steps two of them in
//! turn finishes them in little more than the time of the longer. A transmitting slot of the
//! proposed precoder has such a pair: the prior covariance's two axis blocks.
//!
//! ```text
//! loop { rotate(first); rotate(second) }      each result bit for bit alone's
//! ```

use super::ql::{NoConvergence, QlLane};
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix};

/// Two independent tridiagonal eigenproblems, [`super::tridiagonal_eigen`] on each, solved
/// side by side: each step of the loop makes one rotation of each, so that the two chains of
/// dependent rotations (the iteration's cost: it is latency-bound) overlap instead of
/// following one another. Each result is [`super::tridiagonal_eigen`]'s, bit for bit. The
/// covariance's two axis blocks are such a pair ([`crate::estimation::PriorModes`]). Tested in
/// `ql.rs` against each problem alone (`a_pair_side_by_side_is_each_alone`).
pub fn tridiagonal_eigen_pair<R1: Dim, C1: Dim, R2: Dim, C2: Dim>(
    first: (&mut [f64], &mut [f64], &mut OMatrix<f64, R1, C1>),
    second: (&mut [f64], &mut [f64], &mut OMatrix<f64, R2, C2>),
) -> Result<(), NoConvergence>
where
    DefaultAllocator: Allocator<R1, C1> + Allocator<R2, C2>,
{
    let mut a = QlLane::new(first.0, first.1, first.2);
    let mut b = QlLane::new(second.0, second.1, second.2);
    let (mut in_a, mut in_b) = (a.next_sweep()?, b.next_sweep()?);
    while in_a || in_b {
        if in_a && !a.rotate() {
            in_a = a.next_sweep()?;
        }
        if in_b && !b.rotate() {
            in_b = b.next_sweep()?;
        }
    }
    Ok(())
}
