//! The complex scalar of the channel and the precoder: `C64 = ℂ` in double precision.
//!
//! It sits below both [`crate::linalg`] (the Hermitian reductions of the channel's Gram
//! matrix) and [`crate::link`] (the channel and precoding matrices), which both name it, and
//! imports nothing of the crate.

use nalgebra::Complex;

/// A complex number in double precision.
pub type C64 = Complex<f64>;
