//! The channel's eigenmodes `HᴴH = V Π² Vᴴ` (SPEC 6): the gains every precoder allocates over,
//! and the right singular vectors it transmits along, formed only where power goes.

use super::PrecodingError;
use crate::linalg::{HouseholderQ, hermitian_tridiagonal, tridiagonal_eigen};
use crate::link::{C64, ChannelMatrix, LinkAllocator, PrecoderMatrix, is_diagonal};
use crate::plant::STATE_DIM;
use nalgebra::{DefaultAllocator, Dim, DimSub, OMatrix, OVector, U1};

/// The channel's strongest `r` eigenmodes: `HᴴH = V Π² Vᴴ` with `π₁² ≥ π₂² ≥ …` (module docs).
/// The gains are explicit; the vectors `vᵢ = Q zₖ` are formed on request, and only for the
/// streams a precoder powers (3.4 of 8 on average for the proposed precoder in the paper's
/// sweeps, 5.9 for water-filling).
#[derive(Debug, Clone)]
pub struct ChannelModes<NL: Dim>
where
    DefaultAllocator: nalgebra::allocator::Allocator<NL, NL>,
{
    /// `πᵢ²` for the first `streams` modes, descending (zero beyond).
    pub squared_gains: [f64; STATE_DIM],
    /// `r = min(N_L, N_F, n)`: the streams a precoder can use.
    pub streams: usize,
    /// Eigenvectors of the tridiagonal `T = QᴴHᴴHQ`, column `order[i]` for mode i.
    basis: OMatrix<f64, NL, NL>,
    order: [usize; STATE_DIM],
    q: HouseholderQ<NL>,
    /// Whether the channel was diagonal, so that `vᵢ = e_{order[i]}` (no rotation at all).
    axes: bool,
}

impl<NL: Dim> ChannelModes<NL>
where
    DefaultAllocator: nalgebra::allocator::Allocator<NL, NL>,
{
    /// Whether mode i carries signal: `πᵢ²` above the eigensolver's rounding level
    /// `N_L·ε·π₁²`, so that a rank-deficient channel's null modes get no power.
    pub fn usable(&self, i: usize) -> bool {
        let n = self.basis.nrows() as f64;
        let pi2 = self.squared_gains[i];
        pi2 > 0.0 && pi2 > n * f64::EPSILON * self.squared_gains[0]
    }

    /// For a diagonal channel (a spectrally sampled one), the axis `k` with `vᵢ = e_k` for
    /// each mode i: a precoder then writes rows of `F` instead of rank-one updates. `None`
    /// for a general channel.
    pub fn axes(&self) -> Option<&[usize]> {
        self.axes.then_some(&self.order[..self.streams])
    }

    /// Writes the right singular vector `vᵢ` into column i of `out` for every mode i < r
    /// with `wanted(i)`, and zeros into the other columns. The wanted columns are gathered
    /// first so that the reflections of `Q` run over them alone.
    pub fn write_vectors(&self, wanted: impl Fn(usize) -> bool, out: &mut PrecoderMatrix<NL>)
    where
        DefaultAllocator: nalgebra::allocator::Allocator<NL, crate::link::StateDim>,
    {
        out.as_mut_slice().fill(C64::new(0.0, 0.0));
        let mut target = [0usize; STATE_DIM];
        let mut count = 0;
        for i in (0..self.streams).filter(|&i| wanted(i)) {
            for (v, &z) in out
                .column_mut(count)
                .iter_mut()
                .zip(self.basis.column(self.order[i]).iter())
            {
                *v = C64::new(z, 0.0);
            }
            target[count] = i;
            count += 1;
        }
        let rows = out.nrows();
        self.q.apply(&mut out.as_mut_slice()[..count * rows]);
        // target[c] ≥ c increases strictly, so moving the last column first only ever
        // swaps into a column that is still zero.
        for c in (0..count).rev() {
            if target[c] != c {
                out.swap_columns(c, target[c]);
            }
        }
    }

    /// Every `vᵢ`, `i < r` (column i; zero beyond).
    pub fn vectors(&self) -> PrecoderMatrix<NL>
    where
        DefaultAllocator: nalgebra::allocator::Allocator<NL, crate::link::StateDim>,
    {
        let (dim, _) = self.basis.shape_generic();
        let mut out =
            PrecoderMatrix::<NL>::from_element_generic(dim, nalgebra::Const, C64::new(0.0, 0.0));
        self.write_vectors(|_| true, &mut out);
        out
    }
}

/// The squared singular values of `h`, strongest first, and the means to form its right
/// singular vectors, from the Hermitian eigenproblem of `HᴴH` (module docs);
/// `r = min(N_L, N_F, n)` modes are kept.
pub fn channel_modes<NF: Dim, NL: DimSub<U1>>(
    h: &ChannelMatrix<NF, NL>,
) -> Result<ChannelModes<NL>, PrecodingError>
where
    DefaultAllocator: LinkAllocator<NF, NL>,
{
    const WHAT: &str = "channel Gram matrix HᴴH";
    if let Some(modes) = diagonal_modes(h) {
        return Ok(modes);
    }
    let gram = lower_gram(h);
    let trace = gram.trace().re;
    if !trace.is_finite() {
        return Err(PrecodingError::InvalidInput);
    }
    // HᴴH = Q T Qᴴ with T real tridiagonal (complex Householder reflections, phases folded
    // into Q), then T = Z Λ Zᵀ by the real solver and vᵢ = Q zₖ: the rotations of the
    // eigenvalue iteration act on a real matrix, which is cheaper than on a complex one, and
    // the reflections only on the vectors a precoder uses.
    let (dim, _) = gram.shape_generic();
    let mut values = OVector::<f64, NL>::zeros_generic(dim, U1);
    let mut coupling = OVector::<f64, NL>::zeros_generic(dim, U1);
    let q = hermitian_tridiagonal(gram, values.as_mut_slice(), coupling.as_mut_slice());
    let mut basis = OMatrix::<f64, NL, NL>::identity_generic(dim, dim);
    tridiagonal_eigen(values.as_mut_slice(), coupling.as_mut_slice(), &mut basis)
        .map_err(|_| PrecodingError::NoConvergence(WHAT))?;
    check_trace(values.iter().sum(), trace, WHAT)?;
    let streams = h.nrows().min(h.ncols()).min(STATE_DIM);
    let order = largest(values.as_slice(), streams);
    let mut squared_gains = [0.0; STATE_DIM];
    for (gain, &k) in squared_gains.iter_mut().zip(&order[..streams]) {
        *gain = values[k].max(0.0);
    }
    Ok(ChannelModes {
        squared_gains,
        streams,
        basis,
        order,
        q,
        axes: false,
    })
}

/// The modes of a diagonal channel, `HᴴH = diag(|hᵢᵢ|²)` with `vᵢ = eᵢ`, read off without
/// an eigenproblem; `None` if `h` has a non-zero entry off its diagonal. A spectrally sampled
/// channel is `diag(Π)` ([`crate::link::SpectralRayleigh`]); a dense draw has a non-zero
/// `h₁₀`, so the test costs it one comparison.
fn diagonal_modes<NF: Dim, NL: DimSub<U1>>(h: &ChannelMatrix<NF, NL>) -> Option<ChannelModes<NL>>
where
    DefaultAllocator: LinkAllocator<NF, NL>,
{
    // Off the diagonal every entry is ±0 once `is_diagonal` holds: only the diagonal can be
    // non-finite, so it alone is checked (8 entries of 64).
    if !is_diagonal(h) || !(0..h.nrows().min(h.ncols())).all(|i| h[(i, i)].is_finite()) {
        return None;
    }
    let (_, dim) = h.shape_generic();
    let values = OVector::<f64, NL>::from_fn_generic(dim, U1, |j, _| {
        if j < h.nrows() {
            h[(j, j)].norm_sqr()
        } else {
            0.0
        }
    });
    let streams = h.nrows().min(h.ncols()).min(STATE_DIM);
    // A spectral draw is descending already: then the order is the identity, no selection.
    let descending = values.as_slice().windows(2).all(|w| w[0] >= w[1]);
    let order = if descending {
        core::array::from_fn(|i| i)
    } else {
        largest(values.as_slice(), streams)
    };
    let mut squared_gains = [0.0; STATE_DIM];
    for (gain, &k) in squared_gains.iter_mut().zip(&order[..streams]) {
        *gain = values[k];
    }
    Some(ChannelModes {
        squared_gains,
        streams,
        basis: OMatrix::<f64, NL, NL>::identity_generic(dim, dim),
        order,
        q: HouseholderQ::identity(dim),
        axes: true,
    })
}

/// The lower triangle of `HᴴH` (the upper one left zero): all that the tridiagonalisation
/// reads, at a little over half the cost of the full product.
fn lower_gram<NF: Dim, NL: Dim>(h: &ChannelMatrix<NF, NL>) -> OMatrix<C64, NL, NL>
where
    DefaultAllocator:
        nalgebra::allocator::Allocator<NF, NL> + nalgebra::allocator::Allocator<NL, NL>,
{
    let (_, dim) = h.shape_generic();
    let mut gram = OMatrix::<C64, NL, NL>::from_element_generic(dim, dim, C64::new(0.0, 0.0));
    for j in 0..h.ncols() {
        let hj = h.column(j);
        for i in j..h.ncols() {
            let hi = h.column(i);
            // (HᴴH)ᵢⱼ = hᵢᴴhⱼ.
            let mut sum = C64::new(0.0, 0.0);
            for (a, b) in hi.iter().zip(hj.iter()) {
                sum += a.conj() * b;
            }
            gram[(i, j)] = sum;
        }
    }
    gram
}

/// `Σλᵢ = tr(M)` up to rounding of the `n` eigenvalues of a PSD matrix: the cheap check that
/// catches a decomposition that converged to wrong values.
fn check_trace(eigen_sum: f64, trace: f64, what: &'static str) -> Result<(), PrecodingError> {
    if (eigen_sum - trace).abs() <= 1e-10 * trace.abs().max(f64::MIN_POSITIVE) {
        Ok(())
    } else {
        Err(PrecodingError::Inaccurate(what))
    }
}

/// Indices of the `count` largest of `values` (at most n), largest first, by repeated
/// selection: no sorting buffer, O(count·len).
fn largest(values: &[f64], count: usize) -> [usize; STATE_DIM] {
    let mut order = [0usize; STATE_DIM];
    for i in 0..count.min(STATE_DIM) {
        let mut best = None;
        for (k, &v) in values.iter().enumerate() {
            if order[..i].contains(&k) {
                continue;
            }
            if best.is_none_or(|b: usize| v > values[b]) {
                best = Some(k);
            }
        }
        order[i] = best.expect("count ≤ len");
    }
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `HᴴH vᵢ = πᵢ² vᵢ` with orthonormal `vᵢ` and descending `πᵢ²` that sum to `‖H‖²` (all
    /// modes kept), for square, wide, tall and rank-deficient channels; any subset written
    /// alone is the same columns, with zeros elsewhere.
    #[test]
    fn channel_modes_are_the_eigenpairs_and_subsets_match() {
        use nalgebra::{DMatrix, Dyn};
        let mut s = 41u64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for case in 0..300 {
            let (nf, nl) = (1 + case % 9, 1 + (case / 9) % 9);
            let rank = 1 + case % nf.min(nl);
            let b = DMatrix::from_fn(nf, rank, |_, _| C64::new(next(), next()));
            let c = DMatrix::from_fn(rank, nl, |_, _| C64::new(next(), next()));
            let h: ChannelMatrix<Dyn, Dyn> = b * c;
            let modes = channel_modes(&h).unwrap();
            let v = modes.vectors();
            let gram = h.ad_mul(&h);
            let scale = gram.norm();
            let r = modes.streams;
            assert_eq!(r, nf.min(nl).min(STATE_DIM));
            for i in 0..r {
                let vi = v.column(i).into_owned();
                let residual = &gram * &vi - &vi * C64::new(modes.squared_gains[i], 0.0);
                assert!(residual.norm() <= 1e-13 * scale, "case {case} mode {i}");
                for j in 0..r {
                    let dot = v.column(j).dotc(&v.column(i));
                    let expected = if i == j { 1.0 } else { 0.0 };
                    assert!(
                        (dot - C64::new(expected, 0.0)).norm() <= 1e-13,
                        "case {case}"
                    );
                }
                if i > 0 {
                    assert!(modes.squared_gains[i] <= modes.squared_gains[i - 1]);
                }
            }
            // With every non-zero mode kept (r = min(N_F, N_L), wide channels included), the
            // squared gains sum to ‖H‖² = tr(HᴴH).
            if r == nf.min(nl) {
                let total: f64 = modes.squared_gains[..r].iter().sum();
                let expected = gram.trace().re;
                assert!((total - expected).abs() <= 1e-12 * expected, "case {case}");
            }
            let wanted = |i: usize| (case >> (i % 5)) % 2 == 1;
            let mut subset = v.clone();
            modes.write_vectors(wanted, &mut subset);
            for i in 0..STATE_DIM {
                if i < r && wanted(i) {
                    assert_eq!(subset.column(i), v.column(i), "case {case}");
                } else {
                    assert!(subset.column(i).iter().all(|z| *z == C64::new(0.0, 0.0)));
                }
            }
        }
    }

    /// A diagonal channel (spectral sampling's form, complex entries and zeros allowed) gets
    /// its modes without an eigenproblem: `HᴴH vᵢ = πᵢ² vᵢ` with `vᵢ` the axes, descending;
    /// a channel with one entry off the diagonal takes the general path.
    #[test]
    fn diagonal_channels_have_axis_modes() {
        use nalgebra::{DMatrix, Dyn};
        for case in 0..60 {
            let (nf, nl) = (1 + case % 9, 1 + (case / 9) % 9);
            let h: ChannelMatrix<Dyn, Dyn> = DMatrix::from_fn(nf, nl, |i, j| {
                let x =
                    ((i * 7 + case * 3) % 11) as f64 * if (i + case) % 5 == 0 { 0.0 } else { 1.0 };
                if i == j {
                    C64::new(x, 0.5 * x - 1.0 * (i % 2) as f64)
                } else {
                    C64::new(0.0, 0.0)
                }
            });
            let modes = channel_modes(&h).unwrap();
            let axes = modes.axes().expect("a diagonal channel");
            let gram = h.ad_mul(&h);
            let v = modes.vectors();
            for i in 0..modes.streams {
                let vi = v.column(i).into_owned();
                let residual = &gram * &vi - &vi * C64::new(modes.squared_gains[i], 0.0);
                assert!(
                    residual.norm() <= 1e-13 * gram.norm().max(1.0),
                    "case {case}"
                );
                assert_eq!(vi[axes[i]], C64::new(1.0, 0.0));
                assert!((vi.norm() - 1.0).abs() < 1e-15);
                if i > 0 {
                    assert!(modes.squared_gains[i] <= modes.squared_gains[i - 1]);
                }
            }
            let mut off = h.clone();
            if nf > 1 {
                off[(1, 0)] = C64::new(1e-3, 0.0);
                assert!(channel_modes(&off).unwrap().axes().is_none(), "case {case}");
            }
            // A non-finite part on the diagonal (the last one, either part) is no channel:
            // the axis shortcut refuses it and the general path reports it.
            let last = nf.min(nl) - 1;
            for bad in [C64::new(f64::NAN, 1.0), C64::new(1.0, f64::INFINITY)] {
                let mut broken = h.clone();
                broken[(last, last)] = bad;
                assert!(diagonal_modes(&broken).is_none(), "case {case}");
                assert!(channel_modes(&broken).is_err(), "case {case}");
            }
        }
    }

    #[test]
    fn largest_selects_in_descending_order() {
        let v = [3.0, -1.0, 7.0, 7.0, 0.0, 2.0, 9.0, 1.0, 8.0];
        let order = largest(&v, 8);
        let picked: Vec<f64> = order.iter().map(|&i| v[i]).collect();
        assert_eq!(picked, vec![9.0, 8.0, 7.0, 7.0, 3.0, 2.0, 1.0, 0.0]);
        assert_eq!(&largest(&v, 2)[..2], &[6, 8]);
    }
}
