//! Spatial correlation, Kronecker model with exponential correlation (SPEC 10): closely
//! spaced antennas see correlated fading.
//!
//! ```text
//! H = R_F^{1/2} H_w R_L^{1/2},   [R]_ij = ρ^{|i−j|},   E[vec H vec Hᴴ] = R_Lᵀ ⊗ R_F
//! ```
//!
//! `H_w` is any white model (i.i.d. Rayleigh, or Gauss–Markov in time); the roots are the
//! symmetric ones, computed once. ρ = 0 on a side is the identity there, and both sides 0
//! leave the white channel untouched, bit for bit.

use super::{C64, ChannelMatrix, ChannelModel};
use crate::streams::Streams;
use nalgebra::allocator::Allocator;
use nalgebra::{DMatrix, DefaultAllocator, Dim, OMatrix};

/// The exponential correlation matrix `[R]_ij = ρ^{|i−j|}` of an `n`-antenna array.
pub fn exponential_correlation(rho: f64, n: usize) -> DMatrix<f64> {
    DMatrix::from_fn(n, n, |i, j| rho.powi((i as i32 - j as i32).abs()))
}

/// The symmetric square root `R^{1/2}` of a symmetric positive semidefinite matrix.
fn symmetric_root(r: DMatrix<f64>) -> DMatrix<f64> {
    let eigen = r.symmetric_eigen();
    let roots = eigen.eigenvalues.map(|l| l.max(0.0).sqrt());
    &eigen.eigenvectors * DMatrix::from_diagonal(&roots) * eigen.eigenvectors.transpose()
}

/// A white channel model `C` seen through correlated arrays: `R_F^{1/2} H_w R_L^{1/2}`.
#[derive(Debug, Clone)]
pub struct Kronecker<C, NF: Dim, NL: Dim>
where
    DefaultAllocator: Allocator<NF, NF> + Allocator<NL, NL> + Allocator<NF, NL>,
{
    white: C,
    follower_root: Option<OMatrix<f64, NF, NF>>,
    leader_root: Option<OMatrix<f64, NL, NL>>,
    scratch: ChannelMatrix<NF, NL>,
}

impl<C, NF: Dim, NL: Dim> Kronecker<C, NF, NL>
where
    DefaultAllocator: Allocator<NF, NF> + Allocator<NL, NL> + Allocator<NF, NL>,
{
    /// `white` seen through arrays with correlation `rho_f` (follower, `nf` antennas) and
    /// `rho_l` (leader, `nl` antennas), each in `[0, 1)`.
    pub fn new(white: C, rho_f: f64, rho_l: f64, nf: NF, nl: NL) -> Self {
        let root = |rho: f64, n: usize| {
            (rho != 0.0).then(|| symmetric_root(exponential_correlation(rho, n)))
        };
        let follower_root = root(rho_f, nf.value())
            .map(|r| OMatrix::<f64, NF, NF>::from_fn_generic(nf, nf, |i, j| r[(i, j)]));
        let leader_root = root(rho_l, nl.value())
            .map(|r| OMatrix::<f64, NL, NL>::from_fn_generic(nl, nl, |i, j| r[(i, j)]));
        Self {
            white,
            follower_root,
            leader_root,
            scratch: ChannelMatrix::<NF, NL>::from_element_generic(nf, nl, C64::new(0.0, 0.0)),
        }
    }
}

impl<C, NF: Dim, NL: Dim> ChannelModel<NF, NL> for Kronecker<C, NF, NL>
where
    C: ChannelModel<NF, NL>,
    DefaultAllocator: Allocator<NF, NF> + Allocator<NL, NL> + Allocator<NF, NL>,
{
    fn start(&mut self, streams: &Streams) {
        self.white.start(streams);
    }

    fn draw(&mut self, slot: u64, streams: &Streams, h: &mut ChannelMatrix<NF, NL>) {
        self.white.draw(slot, streams, h);
        self.correlate(h);
    }

    /// The white model's perturbed draw seen through the arrays: the correlations are
    /// long-term knowledge, so the perturbation acts on the white process alone.
    fn draw_perturbed(
        &mut self,
        slot: u64,
        streams: &Streams,
        h: &mut ChannelMatrix<NF, NL>,
        perturb: impl FnMut(&mut ChannelMatrix<NF, NL>),
    ) {
        self.white.draw_perturbed(slot, streams, h, perturb);
        self.correlate(h);
    }
}

impl<C, NF: Dim, NL: Dim> Kronecker<C, NF, NL>
where
    DefaultAllocator: Allocator<NF, NF> + Allocator<NL, NL> + Allocator<NF, NL>,
{
    /// `H = R_F^{1/2} H_w R_L^{1/2}` in place, `h` holding `H_w`; a side of ρ = 0 is skipped.
    fn correlate(&mut self, h: &mut ChannelMatrix<NF, NL>) {
        let (rows, cols) = h.shape();
        if let Some(rf) = &self.follower_root {
            // scratch = R_F^{1/2} H.
            for j in 0..cols {
                for i in 0..rows {
                    let mut sum = C64::new(0.0, 0.0);
                    for k in 0..rows {
                        sum += h[(k, j)] * rf[(i, k)];
                    }
                    self.scratch[(i, j)] = sum;
                }
            }
            h.copy_from(&self.scratch);
        }
        if let Some(rl) = &self.leader_root {
            // scratch = H R_L^{1/2}.
            for j in 0..cols {
                for i in 0..rows {
                    let mut sum = C64::new(0.0, 0.0);
                    for k in 0..cols {
                        sum += h[(i, k)] * rl[(k, j)];
                    }
                    self.scratch[(i, j)] = sum;
                }
            }
            h.copy_from(&self.scratch);
        }
    }
}
