//! Erasures (SPEC 10): a transmission is lost with probability p (Bernoulli), or in bursts
//! by a two-state Gilbert–Elliott chain. The follower knows a packet was lost and does not
//! update; the energy is spent anyway; the trigger decides again next slot — the arrival
//! process of Sinopoli et al. (2004).
//!
//! ```text
//! Bernoulli:        lost_k ~ Bernoulli(p)
//! Gilbert–Elliott:  S_k ∈ {good, bad} Markov, P(good→bad) = g, P(bad→good) = b;  lost_k ~ Bernoulli(p_{S_k})
//! stationary:       π_bad = g/(g + b),  loss rate π_good·p_good + π_bad·p_bad
//! ```
//!
//! The chain is sampled only at transmission slots, from a keyed dyadic tree
//! ([`super::bridge`]): two schemes of a realization see the same chain, and idle slots draw
//! nothing. Each slot's loss draw has a stream of its own.

use super::bridge::{KeyedMarkov, MarkovLaw};
use crate::streams::{Purpose, Streams};
use rand::RngExt;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

/// The Gilbert–Elliott chain's parameters (SPEC 10).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GilbertElliott {
    /// `P(good → bad)` per slot, in `[0, 1]`.
    pub good_to_bad: f64,
    /// `P(bad → good)` per slot, in `[0, 1]`.
    pub bad_to_good: f64,
    /// The loss probability in the good state (default 0).
    #[serde(default)]
    pub loss_good: f64,
    /// The loss probability in the bad state (default 1).
    #[serde(default = "one")]
    pub loss_bad: f64,
}

fn one() -> f64 {
    1.0
}

impl GilbertElliott {
    /// The stationary probability of the bad state, `g/(g + b)`.
    pub fn bad_fraction(&self) -> f64 {
        self.good_to_bad / (self.good_to_bad + self.bad_to_good)
    }

    /// The stationary loss rate.
    pub fn loss_rate(&self) -> f64 {
        let bad = self.bad_fraction();
        (1.0 - bad) * self.loss_good + bad * self.loss_bad
    }

    /// `P(S_{a+n} = bad | S_a = from_bad)`: with `λ = 1 − g − b`, `π + (1 − π)λⁿ` from bad and
    /// `π(1 − λⁿ)` from good.
    fn bad_after(&self, from_bad: bool, n: u64) -> f64 {
        let pi = self.bad_fraction();
        let lambda =
            (1.0 - self.good_to_bad - self.bad_to_good).powi(n.min(i32::MAX as u64) as i32);
        if from_bad {
            pi + (1.0 - pi) * lambda
        } else {
            pi * (1.0 - lambda)
        }
    }

    fn transition(&self, from_bad: bool, to_bad: bool, n: u64) -> f64 {
        let bad = self.bad_after(from_bad, n);
        if to_bad { bad } else { 1.0 - bad }
    }
}

impl MarkovLaw for GilbertElliott {
    /// Whether the chain is in the bad state.
    type Value = bool;

    fn stationary(&self, rng: &mut Xoshiro256PlusPlus, out: &mut bool) {
        *out = rng.random::<f64>() < self.bad_fraction();
    }

    fn forward(&self, from: &bool, gap: u64, rng: &mut Xoshiro256PlusPlus, out: &mut bool) {
        *out = rng.random::<f64>() < self.bad_after(*from, gap);
    }

    fn bridge(
        &self,
        before: &bool,
        after: &bool,
        left: u64,
        right: u64,
        rng: &mut Xoshiro256PlusPlus,
        out: &mut bool,
    ) {
        let weight =
            |bad: bool| self.transition(*before, bad, left) * self.transition(bad, *after, right);
        let (bad, good) = (weight(true), weight(false));
        *out = rng.random::<f64>() * (bad + good) < bad;
    }
}

/// Which transmissions are lost.
#[derive(Debug, Clone)]
// Boxing the chain would allocate per realization; the enum lives on the stack of a run.
#[allow(clippy::large_enum_variant)]
pub enum Erasures {
    /// None (the paper's link).
    None,
    /// Each independently with this probability.
    Bernoulli(f64),
    /// By a Gilbert–Elliott chain.
    GilbertElliott(KeyedMarkov<GilbertElliott>),
}

impl Erasures {
    /// The chain over slots `0..=horizon`.
    pub fn gilbert_elliott(chain: GilbertElliott, horizon: u64) -> Self {
        Erasures::GilbertElliott(KeyedMarkov::new(
            chain,
            Purpose::ErasureProcess,
            horizon,
            false,
        ))
    }

    /// Forgets the last realization's chain.
    pub fn start(&mut self) {
        if let Erasures::GilbertElliott(chain) = self {
            chain.reset();
        }
    }

    /// Whether slot `slot`'s transmission is lost.
    pub fn lost(&mut self, slot: u64, streams: &Streams) -> bool {
        let p = match self {
            Erasures::None => return false,
            Erasures::Bernoulli(p) => *p,
            Erasures::GilbertElliott(chain) => {
                let law = *chain.law();
                if *chain.value(slot, streams) {
                    law.loss_bad
                } else {
                    law.loss_good
                }
            }
        };
        streams.at(Purpose::Erasure, slot).random::<f64>() < p
    }
}
