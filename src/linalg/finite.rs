//! Whether a slice's entries are all finite, real or complex: the check the slot loop makes
//! of every matrix it receives.

use super::C64;

/// Whether every entry is finite: an OR over the whole slice, without the early exit that
/// keeps a short-circuiting `all` from vectorising (the slot loop checks every matrix it
/// receives).
#[inline]
pub fn all_finite(values: &[f64]) -> bool {
    !values.iter().fold(false, |bad, v| bad | !v.is_finite())
}

/// [`all_finite`] for complex entries.
#[inline]
pub fn all_finite_complex(values: &[C64]) -> bool {
    !values
        .iter()
        .fold(false, |bad, z| bad | !z.re.is_finite() | !z.im.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One non-finite entry anywhere, real or imaginary, is found; finite extremes are not
    /// mistaken for it.
    #[test]
    fn finiteness_checks_find_any_bad_entry() {
        assert!(all_finite(&[]) && all_finite_complex(&[]));
        let good = [0.0, -0.0, f64::MAX, f64::MIN, f64::MIN_POSITIVE, 1e-310];
        assert!(all_finite(&good));
        // Two bad entries must not cancel (an exclusive or would).
        assert!(!all_finite(&[f64::NAN, 1.0, f64::INFINITY]));
        assert!(!all_finite_complex(&[C64::new(f64::NAN, f64::NAN)]));
        assert!(!all_finite_complex(&[
            C64::new(f64::NAN, 0.0),
            C64::new(f64::NAN, 0.0)
        ]));
        assert!(!all_finite_complex(&[
            C64::new(f64::NAN, 0.0),
            C64::new(0.0, f64::NAN)
        ]));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for at in 0..17 {
                let mut v = vec![1.0; 17];
                v[at] = bad;
                assert!(!all_finite(&v));
                let mut z = vec![C64::new(1.0, -1.0); 17];
                if at % 2 == 0 {
                    z[at].re = bad;
                } else {
                    z[at].im = bad;
                }
                assert!(!all_finite_complex(&z));
            }
        }
    }
}
