//! A stationary Markov process over slots that can be sampled at any slot, in any order,
//! with the same values: the random numbers are keyed by the points of a dyadic tree, not
//! by the order of the queries (SPEC 10's time correlation and bursty losses).
//!
//! ```text
//! slots 0 … T, T = 2^m:  X_0 ~ stationary,  X_T | X_0 ~ T-step transition      (the root)
//! node c = (a+b)/2 of [a, b]:  X_c | X_a, X_b ~ the bridge law                   (each node keyed by c)
//! X_t: descend from [0, T] to the node t, drawing only the nodes not yet known
//! ```
//!
//! The joint law of the values at any set of slots is the process's own (the bridge is the
//! exact conditional law of a Markov chain between two known values), so idle slots draw
//! nothing, a transmission after a gap of d slots costs O(log d) bridge draws with the last
//! path cached, and two schemes of one realization that ask for different slots still see
//! one sample path: a value is a deterministic function of the realization's streams.

use crate::streams::{Purpose, Streams};
use rand_xoshiro::Xoshiro256PlusPlus;

/// The deepest tree: slots up to 2²⁶ (the horizon of [`crate::simulation::MAX_SLOTS`] plus
/// a delay).
pub const MAX_DEPTH: usize = 26;

/// A stationary Markov law that the tree samples from.
pub trait MarkovLaw {
    /// The process's value at one slot.
    type Value;
    /// Writes a draw from the stationary law.
    fn stationary(&self, rng: &mut Xoshiro256PlusPlus, out: &mut Self::Value);
    /// Writes a draw of `X_{a+gap}` given `X_a = from`.
    fn forward(
        &self,
        from: &Self::Value,
        gap: u64,
        rng: &mut Xoshiro256PlusPlus,
        out: &mut Self::Value,
    );
    /// Writes a draw of `X_{a+left}` given `X_a = before` and `X_{a+left+right} = after`.
    fn bridge(
        &self,
        before: &Self::Value,
        after: &Self::Value,
        left: u64,
        right: u64,
        rng: &mut Xoshiro256PlusPlus,
        out: &mut Self::Value,
    );
}

/// One known point of the tree: its slot (`u64::MAX` for none yet) and value.
#[derive(Debug, Clone)]
struct Node<V> {
    slot: u64,
    value: V,
}

/// The process of one realization, with the values along the last query's path cached.
#[derive(Debug, Clone)]
pub struct KeyedMarkov<L: MarkovLaw> {
    law: L,
    purpose: Purpose,
    horizon: u64,
    /// Index 0 holds `X_0`, index 1 `X_T`, index ℓ + 1 the node of depth ℓ on the last path:
    /// a fixed array, so that a process on the paper's fixed-size matrices allocates nothing.
    nodes: [Node<L::Value>; MAX_DEPTH + 2],
}

impl<L: MarkovLaw> KeyedMarkov<L>
where
    L::Value: Clone,
{
    /// The process over slots `0..=horizon` (rounded up to a power of two), keyed by
    /// `purpose`; `blank` is any value, to allocate the node storage once.
    pub fn new(law: L, purpose: Purpose, horizon: u64, blank: L::Value) -> Self {
        let horizon = horizon.max(1).next_power_of_two();
        assert!(
            horizon.trailing_zeros() as usize <= MAX_DEPTH,
            "a horizon of {horizon} slots is too long"
        );
        Self {
            law,
            purpose,
            horizon,
            nodes: core::array::from_fn(|_| Node {
                slot: u64::MAX,
                value: blank.clone(),
            }),
        }
    }

    /// The law.
    pub fn law(&self) -> &L {
        &self.law
    }

    /// Forgets the cached values: the next query belongs to a new realization.
    pub fn reset(&mut self) {
        for node in &mut self.nodes {
            node.slot = u64::MAX;
        }
    }

    /// The value at `slot` (at most the horizon), from `streams`' keyed numbers.
    pub fn value(&mut self, slot: u64, streams: &Streams) -> &L::Value {
        assert!(
            slot <= self.horizon,
            "slot {slot} beyond the horizon {}",
            self.horizon
        );
        if self.nodes[0].slot != 0 {
            let (first, rest) = self.nodes.split_at_mut(1);
            self.law
                .stationary(&mut streams.at(self.purpose, 0), &mut first[0].value);
            first[0].slot = 0;
            let mut rng = streams.at(self.purpose, self.horizon);
            self.law
                .forward(&first[0].value, self.horizon, &mut rng, &mut rest[0].value);
            rest[0].slot = self.horizon;
        }
        let (mut a, mut b, mut ia, mut ib) = (0, self.horizon, 0, 1);
        let mut index = 2;
        loop {
            if slot == a {
                return &self.nodes[ia].value;
            }
            if slot == b {
                return &self.nodes[ib].value;
            }
            let c = a + (b - a) / 2;
            if self.nodes[index].slot != c {
                // Both ends sit at smaller indices (earlier depths), so they can be read
                // while this node is written.
                let (known, rest) = self.nodes.split_at_mut(index);
                let mut rng = streams.at(self.purpose, c);
                self.law.bridge(
                    &known[ia].value,
                    &known[ib].value,
                    c - a,
                    b - c,
                    &mut rng,
                    &mut rest[0].value,
                );
                rest[0].slot = c;
            }
            if slot < c {
                (b, ib) = (c, index);
            } else {
                (a, ia) = (c, index);
            }
            index += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::streams::RealizationSeed;
    use rand::RngExt;

    /// A Gaussian AR(1) with ρ = 0.8: the simplest law with a closed-form covariance.
    struct Ar1(f64);

    impl MarkovLaw for Ar1 {
        type Value = f64;
        fn stationary(&self, rng: &mut Xoshiro256PlusPlus, out: &mut f64) {
            *out = normal(rng);
        }
        fn forward(&self, from: &f64, gap: u64, rng: &mut Xoshiro256PlusPlus, out: &mut f64) {
            let a = self.0.powi(gap as i32);
            *out = a * from + (1.0 - a * a).sqrt() * normal(rng);
        }
        fn bridge(
            &self,
            x: &f64,
            y: &f64,
            l: u64,
            r: u64,
            rng: &mut Xoshiro256PlusPlus,
            out: &mut f64,
        ) {
            let (a, b) = (self.0.powi(l as i32), self.0.powi(r as i32));
            let g = a * b;
            let mean = (a * (1.0 - b * b) * x + b * (1.0 - a * a) * y) / (1.0 - g * g);
            let var = (1.0 - a * a) * (1.0 - b * b) / (1.0 - g * g);
            *out = mean + var.sqrt() * normal(rng);
        }
    }

    fn normal(rng: &mut Xoshiro256PlusPlus) -> f64 {
        // Box–Muller, enough for a test.
        let (u, v): (f64, f64) = (rng.random(), rng.random());
        (-2.0 * (1.0 - u).ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }

    /// Any order of queries gives the same values; a fresh process (reset) too.
    #[test]
    fn values_do_not_depend_on_the_order_of_queries() {
        let streams = Streams::new(RealizationSeed::from(9));
        let mut forward = KeyedMarkov::new(Ar1(0.8), Purpose::Custom(1), 100, 0.0);
        let ascending: Vec<f64> = (0..=128).map(|t| *forward.value(t, &streams)).collect();
        let mut shuffled = KeyedMarkov::new(Ar1(0.8), Purpose::Custom(1), 100, 0.0);
        for t in [77u64, 3, 128, 0, 64, 65, 5, 99, 100, 12] {
            assert_eq!(
                *shuffled.value(t, &streams),
                ascending[t as usize],
                "slot {t}"
            );
        }
        shuffled.reset();
        assert_eq!(*shuffled.value(31, &streams), ascending[31]);
        // Another realization (after a reset, as every realization starts) has other values.
        shuffled.reset();
        let other = Streams::new(RealizationSeed::from(10));
        assert_ne!(*shuffled.value(31, &other), ascending[31]);
    }

    /// The sampled process has the AR(1) autocovariance ρ^d at lags 1…5, and unit variance,
    /// within 5 standard errors over 4000 realizations (each lag's sample covariance of unit
    /// normals with correlation c has standard error √((1 + c²)/N)).
    #[test]
    fn the_sampled_process_has_the_markov_covariance() {
        let rho = 0.8;
        let n = 4000;
        let mut sums = [0.0; 6];
        let mut process = KeyedMarkov::new(Ar1(rho), Purpose::Custom(1), 60, 0.0);
        for r in 0..n {
            let streams = Streams::new(RealizationSeed {
                seed: 1,
                point: 0,
                realization: r,
            });
            process.reset();
            let x0 = *process.value(37, &streams);
            for (d, sum) in sums.iter_mut().enumerate() {
                *sum += x0 * *process.value(37 + d as u64, &streams);
            }
        }
        for (d, sum) in sums.iter().enumerate() {
            let c = rho.powi(d as i32);
            let se = ((1.0 + c * c) / n as f64).sqrt();
            let estimate = sum / n as f64;
            assert!(
                (estimate - c).abs() < 5.0 * se,
                "lag {d}: {estimate} vs {c} ± {se}"
            );
        }
    }
}
