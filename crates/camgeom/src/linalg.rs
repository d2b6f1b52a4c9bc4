//! Linear algebra guarded against the input that makes it misbehave.
//!
//! nalgebra's SVD iterates until convergence: on a matrix with an infinite or NaN entry (a user's
//! 1e308 pixel squared in a design matrix) it never converges and never returns. Every SVD of the
//! crate goes through [`svd`], which refuses such matrices and bounds the iterations.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, DimDiff, DimMin, DimMinimum, DimSub, OMatrix, SVD, U1};

/// Iteration bound of the SVD: the implicit-shift QR iteration converges in a few sweeps per
/// singular value, so this is orders of magnitude above what any finite matrix needs.
const MAX_SVD_ITERATIONS: usize = 10_000;

/// The SVD of `m`, or `None` when `m` has a non-finite entry or the iteration does not converge.
pub(crate) fn svd<R: DimMin<C>, C: Dim>(m: OMatrix<f64, R, C>, compute_u: bool, compute_v: bool) -> Option<SVD<f64, R, C>>
where
    DimMinimum<R, C>: DimSub<U1>,
    DefaultAllocator: Allocator<R, C>
        + Allocator<C>
        + Allocator<R>
        + Allocator<DimDiff<DimMinimum<R, C>, U1>>
        + Allocator<DimMinimum<R, C>, C>
        + Allocator<R, DimMinimum<R, C>>
        + Allocator<DimMinimum<R, C>>,
{
    if !m.iter().all(|v| v.is_finite()) {
        return None;
    }
    let svd = m.try_svd(compute_u, compute_v, f64::EPSILON, MAX_SVD_ITERATIONS)?;
    svd.singular_values.iter().all(|s| s.is_finite()).then_some(svd)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, Matrix3};

    #[test]
    fn refuses_non_finite_matrices_instead_of_spinning() {
        let mut m = Matrix3::<f64>::identity();
        m[(0, 1)] = f64::INFINITY;
        assert!(svd(m, true, true).is_none());
        m[(0, 1)] = f64::NAN;
        assert!(svd(m, true, true).is_none());
        // 1e308 squared overflows: the design matrix of such a pixel is what reaches an SVD
        let big = DMatrix::from_row_slice(2, 3, &[1e308 * 1e308, 1.0, 0.0, 0.0, 1.0, 0.0]);
        assert!(svd(big, false, true).is_none());
    }

    #[test]
    fn agrees_with_nalgebra_on_finite_matrices() {
        let m = Matrix3::new(2.0, -1.0, 0.5, 0.3, 4.0, 1.0, -2.0, 0.0, 1.5);
        let a = svd(m, true, true).unwrap();
        let b = m.svd(true, true);
        assert_eq!(a.singular_values, b.singular_values);
    }
}
