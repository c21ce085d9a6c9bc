//! Time correlation (SPEC 10): each entry of the scattered channel a Gauss–Markov process,
//! sampled only where asked for (a transmission), with the exact multi-slot law.
//!
//! ```text
//! H_k = ρ H_{k−1} + √(1−ρ²) W_k       (per entry; W_k i.i.d. CN(0, 1))
//! H_{j+d} | H_j ~ CN(ρ^d H_j, 1 − ρ^{2d})                         (the exact d-slot step)
//! H_c | H_a, H_b ~ CN((α(1−β²)H_a + β(1−α²)H_b)/(1−α²β²), (1−α²)(1−β²)/(1−α²β²)),   α = ρ^{c−a}, β = ρ^{b−c}
//! ρ = J₀(2π f_D T_s) from a Doppler frequency (Clarke)
//! ```
//!
//! The values come from a keyed dyadic tree ([`super::bridge`]): a slot's channel is the same
//! whichever slots were asked for before, so two schemes of a realization share one sample
//! path, and idle slots draw nothing. ρ = 1 is a static channel, one draw per realization;
//! negative ρ (a Doppler beyond J₀'s first zero) alternates in sign, as J₀ does.

use super::bridge::{KeyedMarkov, MarkovLaw};
use super::{C64, ChannelMatrix, ChannelModel, fill_rayleigh};
use crate::streams::{Purpose, Streams};
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim};
use rand_distr::{Distribution, StandardNormal};
use rand_xoshiro::Xoshiro256PlusPlus;
use std::marker::PhantomData;

/// The correlation of successive slots from a Doppler frequency: `ρ = J₀(2π f_D T_s)`, the
/// lag-one autocorrelation of Clarke's model.
pub fn doppler_correlation(doppler_hz: f64, sample_time: f64) -> f64 {
    libm::j0(2.0 * std::f64::consts::PI * doppler_hz * sample_time)
}

/// The Gauss–Markov law of an `N_F × N_L` matrix of independent unit-variance entries.
#[derive(Debug, Clone)]
pub struct GaussMarkovLaw<NF, NL> {
    rho: f64,
    dims: PhantomData<(NF, NL)>,
}

impl<NF, NL> GaussMarkovLaw<NF, NL> {
    /// The law with lag-one correlation `rho` (`|ρ| ≤ 1`).
    pub fn new(rho: f64) -> Self {
        Self {
            rho,
            dims: PhantomData,
        }
    }
}

fn add_noise<NF: Dim, NL: Dim>(
    out: &mut ChannelMatrix<NF, NL>,
    std: f64,
    rng: &mut Xoshiro256PlusPlus,
) where
    DefaultAllocator: Allocator<NF, NL>,
{
    let scale = std * std::f64::consts::FRAC_1_SQRT_2;
    for entry in out.as_mut_slice() {
        let re: f64 = StandardNormal.sample(rng);
        let im: f64 = StandardNormal.sample(rng);
        *entry += C64::new(scale * re, scale * im);
    }
}

impl<NF: Dim, NL: Dim> MarkovLaw for GaussMarkovLaw<NF, NL>
where
    DefaultAllocator: Allocator<NF, NL>,
{
    type Value = ChannelMatrix<NF, NL>;

    fn stationary(&self, rng: &mut Xoshiro256PlusPlus, out: &mut Self::Value) {
        fill_rayleigh(rng, out);
    }

    fn forward(
        &self,
        from: &Self::Value,
        gap: u64,
        rng: &mut Xoshiro256PlusPlus,
        out: &mut Self::Value,
    ) {
        let a = self.rho.powi(gap.min(i32::MAX as u64) as i32);
        out.zip_apply(from, |o, x| *o = x * a);
        add_noise(out, (1.0 - a * a).max(0.0).sqrt(), rng);
    }

    fn bridge(
        &self,
        before: &Self::Value,
        after: &Self::Value,
        left: u64,
        right: u64,
        rng: &mut Xoshiro256PlusPlus,
        out: &mut Self::Value,
    ) {
        let alpha = self.rho.powi(left as i32);
        let beta = self.rho.powi(right as i32);
        let denominator = 1.0 - alpha * alpha * beta * beta;
        if denominator <= 0.0 {
            // ρ = ±1: no innovation at all, the value at a is the value everywhere (up to
            // the sign of ρ^left).
            out.zip_apply(before, |o, x| *o = x * alpha);
            return;
        }
        let (wa, wb) = (
            alpha * (1.0 - beta * beta) / denominator,
            beta * (1.0 - alpha * alpha) / denominator,
        );
        for ((o, x), y) in out.iter_mut().zip(before.iter()).zip(after.iter()) {
            *o = x * wa + y * wb;
        }
        let variance = (1.0 - alpha * alpha) * (1.0 - beta * beta) / denominator;
        add_noise(out, variance.max(0.0).sqrt(), rng);
    }
}

/// A channel whose entries are independent stationary Gauss–Markov processes with
/// correlation `ρ` between successive slots (SPEC 10).
#[derive(Debug, Clone)]
pub struct GaussMarkov<NF: Dim, NL: Dim>
where
    DefaultAllocator: Allocator<NF, NL>,
{
    process: KeyedMarkov<GaussMarkovLaw<NF, NL>>,
}

impl<NF: Dim, NL: Dim> GaussMarkov<NF, NL>
where
    DefaultAllocator: Allocator<NF, NL>,
{
    /// The process with lag-one correlation `rho` (`|ρ| ≤ 1`) over slots `0..=horizon`, for
    /// `nf × nl` antennas.
    pub fn new(rho: f64, horizon: u64, nf: NF, nl: NL) -> Self {
        let blank = ChannelMatrix::<NF, NL>::from_element_generic(nf, nl, C64::new(0.0, 0.0));
        let law = GaussMarkovLaw::new(rho);
        Self {
            process: KeyedMarkov::new(law, Purpose::ChannelProcess, horizon, blank),
        }
    }

    /// The lag-one correlation ρ.
    pub fn correlation(&self) -> f64 {
        self.process.law().rho
    }
}

impl<NF: Dim, NL: Dim> ChannelModel<NF, NL> for GaussMarkov<NF, NL>
where
    DefaultAllocator: Allocator<NF, NL>,
{
    fn start(&mut self, _streams: &Streams) {
        self.process.reset();
    }

    fn draw(&mut self, slot: u64, streams: &Streams, h: &mut ChannelMatrix<NF, NL>) {
        h.copy_from(self.process.value(slot, streams));
    }
}
