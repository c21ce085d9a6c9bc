//! A precoder whose `F` is computed outside this crate — a Python callable, a file, another
//! program — checked before the link uses it (SPEC 14): the rules every built-in precoder
//! meets by construction, and the [`Allocation`] of an `F` with no known structure.
//!
//! ```text
//! finite:        every entry of F finite
//! power budget:  tr(FᴴF) ≤ P_max/q · (1 + 10⁻⁹)     (rounding of an exact water-fill)
//! information:   J = Re(FᴴHᴴHF)/σ²  (InformationMatrix::Full), pᵢ = ‖F eᵢ‖²
//! ```

use super::{Allocation, PrecodingError, information_of};
use crate::estimation::InformationMatrix;
use crate::linalg::all_finite_complex;
use crate::link::{ChannelMatrix, PrecoderMatrix};
use crate::plant::STATE_DIM;
use nalgebra::{DefaultAllocator, Dim};

/// The relative slack of the power budget: an `F` built in floating point to spend exactly
/// `P_max/q` lands within a few ulps of it, one that overspends by more is wrong.
pub const BUDGET_TOLERANCE: f64 = 1e-9;

/// Checks an externally computed `F` against the power budget `power = P_max/q` and for
/// finiteness; returns `tr(FᴴF)`. The error names the rule broken.
pub fn check_output<NL: Dim>(f: &PrecoderMatrix<NL>, power: f64) -> Result<f64, PrecodingError>
where
    DefaultAllocator: nalgebra::allocator::Allocator<NL, crate::link::StateDim>,
{
    if !all_finite_complex(f.as_slice()) {
        return Err(PrecodingError::Rejected(
            "finite: F has an entry that is NaN or infinite",
        ));
    }
    let spent = f.norm_squared();
    if spent > power * (1.0 + BUDGET_TOLERANCE) {
        return Err(PrecodingError::Rejected(
            "power budget: tr(FᴴF) exceeds P_max/q",
        ));
    }
    Ok(spent)
}

/// The [`Allocation`] of an `F` of unknown structure: its information `Re(FᴴHᴴHF)/σ²` in full,
/// the power of each column (state component) as the streams, and no water level (0).
pub fn unstructured<NF: Dim, NL: Dim>(
    h: &ChannelMatrix<NF, NL>,
    f: &PrecoderMatrix<NL>,
    noise_variance: f64,
) -> Allocation
where
    DefaultAllocator: nalgebra::allocator::Allocator<NF, NL>
        + nalgebra::allocator::Allocator<NL, crate::link::StateDim>
        + nalgebra::allocator::Allocator<NF, crate::link::StateDim>,
{
    let mut powers = [0.0; STATE_DIM];
    for (i, p) in powers.iter_mut().enumerate() {
        *p = f.column(i).norm_squared();
    }
    Allocation {
        active_streams: powers.iter().filter(|&&p| p > 0.0).count(),
        water_level: 0.0,
        powers,
        information: InformationMatrix::Full(information_of(h, f, noise_variance)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::C64;
    use nalgebra::{U8, dmatrix};

    #[test]
    fn the_budget_and_finiteness_are_enforced_and_named() {
        let mut f = PrecoderMatrix::<U8>::zeros();
        f[(0, 0)] = C64::new(0.6, 0.0);
        f[(1, 3)] = C64::new(0.0, 0.8);
        // tr(FᴴF) = 0.36 + 0.64 = 1.
        assert_eq!(check_output(&f, 1.0), Ok(1.0));
        assert_eq!(
            check_output(&f, 1.0 - 1e-12),
            Ok(1.0),
            "rounding is allowed"
        );
        let over = check_output(&f, 1.0 - 1e-6).unwrap_err().to_string();
        assert!(over.contains("power budget"), "{over}");
        f[(2, 2)] = C64::new(f64::NAN, 0.0);
        let nan = check_output(&f, 10.0).unwrap_err().to_string();
        assert!(nan.contains("finite"), "{nan}");
    }

    #[test]
    fn the_unstructured_allocation_is_the_information_of_f() {
        let h = dmatrix![C64::new(1.0, 0.5), C64::new(0.0, -1.0); C64::new(2.0, 0.0), C64::new(0.3, 0.3)];
        let mut f = PrecoderMatrix::<nalgebra::Dyn>::zeros(2);
        f[(0, 0)] = C64::new(0.5, 0.0);
        f[(1, 0)] = C64::new(0.0, 0.5);
        f[(1, 4)] = C64::new(0.2, -0.1);
        let a = unstructured(&h, &f, 0.5);
        assert_eq!(a.active_streams, 2);
        assert!((a.powers[0] - 0.5).abs() < 1e-15 && (a.powers[4] - 0.05).abs() < 1e-15);
        let InformationMatrix::Full(j) = a.information else {
            panic!("full information expected");
        };
        // J = Re(GᴴG)/σ², G = HF, entry by entry.
        let g = &h * &f;
        for r in 0..STATE_DIM {
            for c in 0..STATE_DIM {
                let direct: f64 = (0..2).map(|k| (g[(k, r)].conj() * g[(k, c)]).re).sum();
                assert!((j[(r, c)] - direct / 0.5).abs() < 1e-14);
            }
        }
    }
}
