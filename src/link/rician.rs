//! Rician fading (SPEC 10): a line-of-sight path between half-wavelength uniform linear
//! arrays beside the scattered part.
//!
//! ```text
//! H = √(K/(K+1)) a_F(θ_F) a_L(θ_L)ᴴ + √(1/(K+1)) H_s,   a(θ)_m = e^{jπ m sin θ},   E|h_ij|² = 1
//! ```
//!
//! `H_s` is any scattered model (white, correlated, time-correlated). The angles are fixed,
//! or drawn uniformly in [−90°, 90°) once per realization from a stream of their own. K = 0
//! is the scattered model alone, bit for bit.

use super::{C64, ChannelMatrix, ChannelModel};
use crate::streams::{Purpose, Streams};
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim};
use rand::RngExt;

/// The array response `a(θ)_m = e^{jπ m sin θ}` of a half-wavelength ULA, element m.
pub fn steering(angle: f64, m: usize) -> C64 {
    let phase = std::f64::consts::PI * m as f64 * angle.sin();
    C64::new(phase.cos(), phase.sin())
}

/// A scattered model `C` with a line-of-sight path of Rician factor K.
#[derive(Debug, Clone)]
pub struct Rician<C, NF: Dim, NL: Dim>
where
    DefaultAllocator: Allocator<NF, NL>,
{
    scattered: C,
    k: f64,
    /// `(θ_L, θ_F)` in radians if fixed; drawn per realization otherwise.
    angles: Option<(f64, f64)>,
    line_of_sight: ChannelMatrix<NF, NL>,
}

impl<C, NF: Dim, NL: Dim> Rician<C, NF, NL>
where
    DefaultAllocator: Allocator<NF, NL>,
{
    /// `scattered` with a line of sight of factor `k ≥ 0` (linear) at the leader and follower
    /// angles `angles = (θ_L, θ_F)` in radians, or random ones with `None`.
    pub fn new(scattered: C, k: f64, angles: Option<(f64, f64)>, nf: NF, nl: NL) -> Self {
        Self {
            scattered,
            k,
            angles,
            line_of_sight: ChannelMatrix::<NF, NL>::from_element_generic(
                nf,
                nl,
                C64::new(0.0, 0.0),
            ),
        }
    }

    /// The line-of-sight matrix `a_F a_Lᴴ` of the current realization.
    pub fn line_of_sight(&self) -> &ChannelMatrix<NF, NL> {
        &self.line_of_sight
    }
}

impl<C, NF: Dim, NL: Dim> ChannelModel<NF, NL> for Rician<C, NF, NL>
where
    C: ChannelModel<NF, NL>,
    DefaultAllocator: Allocator<NF, NL>,
{
    fn start(&mut self, streams: &Streams) {
        self.scattered.start(streams);
        if self.k == 0.0 {
            return;
        }
        let (leader, follower) = self.angles.unwrap_or_else(|| {
            let mut rng = streams.sequential(Purpose::LosAngles);
            let half = std::f64::consts::FRAC_PI_2;
            let mut draw = || -half + 2.0 * half * rng.random::<f64>();
            (draw(), draw())
        });
        let (rows, cols) = self.line_of_sight.shape();
        for j in 0..cols {
            for i in 0..rows {
                self.line_of_sight[(i, j)] = steering(follower, i) * steering(leader, j).conj();
            }
        }
    }

    fn draw(&mut self, slot: u64, streams: &Streams, h: &mut ChannelMatrix<NF, NL>) {
        self.scattered.draw(slot, streams, h);
        self.add_line_of_sight(h);
    }

    /// The scattered model's perturbed draw with this realization's line of sight: the
    /// angles are long-term knowledge, so a perturbation of the white process leaves it be.
    fn draw_perturbed(
        &mut self,
        slot: u64,
        streams: &Streams,
        h: &mut ChannelMatrix<NF, NL>,
        perturb: impl FnMut(&mut ChannelMatrix<NF, NL>),
    ) {
        self.scattered.draw_perturbed(slot, streams, h, perturb);
        self.add_line_of_sight(h);
    }
}

impl<C, NF: Dim, NL: Dim> Rician<C, NF, NL>
where
    DefaultAllocator: Allocator<NF, NL>,
{
    /// `H = √(K/(K+1)) a_F a_Lᴴ + √(1/(K+1)) H_s` in place, `h` holding `H_s`; K = 0 leaves
    /// it untouched.
    fn add_line_of_sight(&self, h: &mut ChannelMatrix<NF, NL>) {
        if self.k == 0.0 {
            return;
        }
        let los = (self.k / (self.k + 1.0)).sqrt();
        let scattered = (1.0 / (self.k + 1.0)).sqrt();
        for (entry, l) in h.iter_mut().zip(self.line_of_sight.iter()) {
            *entry = *entry * scattered + l * los;
        }
    }
}
