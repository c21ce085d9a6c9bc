//! Multicast precoders: one `F` broadcast to every follower of a formation (SPEC 12).
//!
//! ```text
//! follower i hears y_i = H_i F x_L + z_i and updates with G_i = H_i F
//! objective:  Σ_i tr Σ_{i,k|k},   Σ_{i,k|k} = (Σ_i⁻¹ + Re(G_iᴴG_i)/σ_i²)⁻¹,   tr(FᴴF) ≤ P
//! neediest:               F* (SPEC 6) of the firing follower with the largest E[L_i]
//! sum_trace:              a local minimum of the objective from the best single-follower F*
//! stacked water-filling:  the baseline's F = VΓ on [H_1/σ_1; …; H_N/σ_N] (noise 1)
//! ```
//!
//! The objective is not convex in `F` (a sum of traces of inverses of quadratics), so
//! `sum_trace` is a local method, monotone from its start: never worse than the best F*,
//! hence never worse than `neediest`. With one follower, `neediest` is F* and the stacked
//! water-filling is the baseline's, exactly.

mod neediest;
mod objective;
mod stacked;
mod sum_trace;

pub use neediest::Neediest;
pub use objective::{posterior_trace, posterior_trace_gradient};
pub use stacked::StackedWaterFilling;
pub use sum_trace::{SumTrace, objective};

use super::PrecodingError;
use crate::estimation::Prior;
use crate::link::{ChannelMatrix, LinkAllocator, PrecoderMatrix};
use nalgebra::{DefaultAllocator, Dim, DimSub, U1};

/// What the leader knows of its followers in a transmitting slot, one entry per follower in
/// every slice: the channel it precodes for, the follower's prior, its noise per real
/// dimension `σ_i²` (SPEC 4), its `E[L_i]` (SPEC 7) and whether its trigger fired.
#[derive(Debug, Clone, Copy)]
pub struct Audience<'a, NF: Dim, NL: Dim>
where
    DefaultAllocator: nalgebra::allocator::Allocator<NF, NL>,
{
    /// `H_i` (or the leader's estimate of it, SPEC 10).
    pub channels: &'a [ChannelMatrix<NF, NL>],
    /// `Σ_{i,k|k−1}` with its decompositions.
    pub priors: &'a [Prior],
    /// `σ_i²` per real dimension.
    pub noise: &'a [f64],
    /// `E[L_i] = ê_iᵀPê_i + tr(CᵀPC Σ_i)`.
    pub needs: &'a [f64],
    /// Whether follower i's trigger asked for this transmission.
    pub fired: &'a [bool],
}

impl<NF: Dim, NL: Dim> Audience<'_, NF, NL>
where
    DefaultAllocator: nalgebra::allocator::Allocator<NF, NL>,
{
    /// The number of followers.
    pub fn len(&self) -> usize {
        self.channels.len()
    }

    /// Whether there is no follower (never, in a run).
    pub fn is_empty(&self) -> bool {
        self.channels.is_empty()
    }

    /// The firing follower with the largest `E[L_i]` (the first of equals); every follower
    /// counts as firing when none did (a schedule that sends to all).
    pub fn neediest(&self) -> usize {
        let any = self.fired.iter().any(|&f| f);
        let mut best: Option<usize> = None;
        for i in 0..self.len() {
            if (self.fired[i] || !any) && best.is_none_or(|b| self.needs[i] > self.needs[b]) {
                best = Some(i);
            }
        }
        best.unwrap_or(0)
    }
}

/// What a multicast precoder did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Broadcast {
    /// The follower whose F* was sent, if one was served alone (`neediest`, and the start
    /// `sum_trace` kept).
    pub served: Option<usize>,
    /// Accepted steps of a local method (0 for the closed forms).
    pub iterations: u32,
}

/// A precoder for a formation: one `F` for all followers (SPEC 12), meeting `tr(FᴴF) ≤ P`.
pub trait MulticastPrecoder<NF: Dim, NL: Dim>
where
    NL: DimSub<U1>,
    DefaultAllocator: LinkAllocator<NF, NL>,
{
    /// Writes `F` into `f` for `audience` and the power budget `power = P_max/q`.
    fn precode(
        &mut self,
        audience: &Audience<'_, NF, NL>,
        power: f64,
        f: &mut PrecoderMatrix<NL>,
    ) -> Result<Broadcast, PrecodingError>;
}
