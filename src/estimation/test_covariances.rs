//! Test inputs of the filter's unit tests: a deterministic stream of uniform numbers in
//! [−1, 1) and random well-conditioned covariances.

use crate::plant::StateMatrix;

pub(super) fn lcg(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed.wrapping_mul(0x9E3779B97F4A7C15) | 1;
    move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

pub(super) fn random_spd(next: &mut impl FnMut() -> f64, scale: f64) -> StateMatrix {
    let l = StateMatrix::from_fn(|_, _| next());
    (l * l.transpose() + StateMatrix::identity() * 0.1) * scale
}
