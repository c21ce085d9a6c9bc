//! What the unit tests share.

/// Uniform numbers in [0, 1) from a xorshift generator seeded with `seed` (non-zero): cheap,
/// reproducible test inputs, independent of the crate's keyed streams.
pub(crate) fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}
