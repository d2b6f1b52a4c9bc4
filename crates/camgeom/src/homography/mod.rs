//! Homographies between two images of a plane: `dst_from_src`, mapping source pixels to
//! destination pixels, `x_dst ~ H x_src` in homogeneous pixel coordinates ((0, 0) = centre of the
//! top-left pixel, x right, y down).
//!
//! # How many correspondences (the chapter's question)
//! H is a 3x3 matrix defined up to scale: 8 degrees of freedom. Each correspondence gives 2
//! equations, so 4 correspondences determine H, provided no three of the 4 points are collinear
//! (in either image); collinear triples, repeated points and fewer than 4 pairs are refused with
//! typed errors. With more than 4, H is fitted by least squares.
//!
//! # Normalisation of the returned matrix
//! Returned matrices are scaled so that H[2,2] = 1 (as OpenCV and the Oxford dataset files write
//! them), unless |H[2,2]| <= 1e-12 ||H||_F (pixel (0, 0) maps to infinity), in which case
//! ||H||_F = 1 with the largest-magnitude entry positive.
//!
//! # Estimators
//! - [`homography_from_4_points`]: exact, by projective bases (two 3x3 solves after Hartley
//!   normalisation): the 4 points are mapped to within ~1e-12 px.
//! - [`fit_homography`]: least squares on all correspondences: Hartley-normalised DLT (SVD), then
//!   Levenberg-Marquardt ([`crate::optim`]) on the symmetric transfer error
//!   `sum ||x' - proj(H x)||^2 + ||x - proj(H^-1 x')||^2` (pixels^2).
//! - [`find_homography_ransac`]: robust, with the generic loop of [`crate::ransac`] (MSAC scoring
//!   with the forward transfer error, LO-RANSAC, adaptive stopping, seeded sampling), sample
//!   checks (collinear triples, orientation), and the symmetric-transfer refinement on the final
//!   inliers.
//! - [`fit_affine`], [`find_affine_ransac`]: the affine and similarity special cases (last row
//!   (0, 0, 1)), least squares and robust.

mod affine;
pub(crate) mod dlt;
mod minimal;
pub(crate) mod normalize;
mod refine;
mod robust;

use crate::error::check_finite_points;
use crate::optim::LmOptions;
use crate::ransac::{ransac, RansacOptions};
use crate::{Error, Result};
pub use affine::{find_affine_ransac, fit_affine, AffineModel};
use minimal::Refusal;
use nalgebra::Matrix3;

/// A fitted homography and how well it fits.
#[derive(Debug, Clone, PartialEq)]
pub struct HomographyFit {
    /// `dst_from_src`, normalised as the module documentation says.
    pub dst_from_src: Matrix3<f64>,
    /// `inliers[i]`: pair i is an inlier (all `true` for a least-squares fit).
    pub inliers: Vec<bool>,
    /// Number of inliers.
    pub num_inliers: usize,
    /// Root mean square forward transfer error ||x_dst - proj(H x_src)|| over the inliers, in
    /// destination pixels.
    pub rms_error: f64,
    /// RANSAC samples drawn (0 for a least-squares fit).
    pub iterations: usize,
    /// RANSAC local optimisations run (0 for a least-squares fit).
    pub local_optimizations: usize,
    /// Inlier threshold used, in destination pixels (`None` for a least-squares fit).
    pub threshold: Option<f64>,
}

/// Scale `h` as the module documentation says (H[2,2] = 1 where possible).
pub fn normalized(h: &Matrix3<f64>) -> Matrix3<f64> {
    let norm = h.norm();
    if h[(2, 2)].abs() > 1e-12 * norm {
        h / h[(2, 2)]
    } else {
        let big = h.iter().copied().max_by(|a, b| a.abs().total_cmp(&b.abs())).unwrap_or(1.0);
        h / (norm * big.signum())
    }
}

fn check_pairs(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Result<()> {
    if src.len() != dst.len() {
        return Err(Error::invalid("dst", format!("expected as many points as src ({}), got {}", src.len(), dst.len())));
    }
    check_finite_points("src", src)?;
    check_finite_points("dst", dst)?;
    if src.len() < 4 {
        return Err(Error::not_enough("a homography (8 degrees of freedom, 2 equations per pair)", 4, src.len()));
    }
    Ok(())
}

/// Refuse a (numerically) singular H: it would map the plane onto a line or a point.
fn check_invertible(h: &Matrix3<f64>) -> Result<()> {
    let sv = h.singular_values();
    if sv.min() > 1e-12 * sv.max() && sv.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Error::degenerate("the correspondences give a singular homography (points collinear in one image?)"))
    }
}

/// Forward transfer errors ||dst_i - proj(H src_i)|| (destination pixels); infinite where
/// src_i maps to infinity.
fn transfer_errors(h: &Matrix3<f64>, src: &[[f64; 2]], dst: &[[f64; 2]]) -> Vec<f64> {
    let (mapped, ok) = apply(h, src);
    mapped.iter().zip(&ok).zip(dst).map(|((m, &ok), d)| if ok { (m[0] - d[0]).hypot(m[1] - d[1]) } else { f64::INFINITY }).collect()
}

/// The exact `dst_from_src` of 4 correspondences (pixels): `H src[i] ~ dst[i]` for i = 0..3, to
/// rounding error (~1e-12 px for image-sized coordinates).
///
/// Errors: `NotEnoughPoints` for fewer than 4 pairs, `InvalidArgument` for more than 4, unequal
/// lengths or non-finite coordinates; `Degenerate` when three of the 4 points of either image are
/// collinear or two coincide.
pub fn homography_from_4_points(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Result<Matrix3<f64>> {
    check_pairs(src, dst)?;
    if src.len() != 4 {
        return Err(Error::invalid("src", format!("expected exactly 4 points, got {}", src.len())));
    }
    let s = [src[0], src[1], src[2], src[3]];
    let d = [dst[0], dst[1], dst[2], dst[3]];
    // 1e-9 of the normalised spread: a triangle that flat is collinear up to the precision of
    // measured pixel coordinates, and the homography through it is meaningless.
    let h = minimal::four_point(&s, &d, 1e-9, false).map_err(|r| match r {
        Refusal::Collinear { in_dst } => Error::degenerate(format!(
            "three of the 4 {} points are collinear or two coincide: a homography needs 4 points, no three collinear",
            if in_dst { "dst" } else { "src" }
        )),
        Refusal::Orientation => Error::degenerate("orientation check failed"),
    })?;
    check_invertible(&h)?;
    Ok(normalized(&h))
}

fn least_squares_fit(h: Matrix3<f64>, src: &[[f64; 2]], dst: &[[f64; 2]]) -> Result<HomographyFit> {
    check_invertible(&h)?;
    let h = normalized(&h);
    let errors = transfer_errors(&h, src, dst);
    let rms_error = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    Ok(HomographyFit {
        dst_from_src: h,
        inliers: vec![true; src.len()],
        num_inliers: src.len(),
        rms_error,
        iterations: 0,
        local_optimizations: 0,
        threshold: None,
    })
}

/// Least-squares `dst_from_src` of all pairs (pixels): exact for 4 pairs; for more, the
/// Hartley-normalised DLT refined by Levenberg-Marquardt on the symmetric transfer error.
///
/// Errors: `NotEnoughPoints` (< 4 pairs), `InvalidArgument` (unequal lengths, non-finite),
/// `Degenerate` (the pairs do not determine H: 4 pairs with three collinear, all points on a line,
/// fewer than 4 distinct points...).
pub fn fit_homography(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Result<HomographyFit> {
    check_pairs(src, dst)?;
    if src.len() == 4 {
        let h = homography_from_4_points(src, dst)?;
        return least_squares_fit(h, src, dst);
    }
    let h = dlt::dlt_svd(src, dst)
        .ok_or_else(|| Error::degenerate("the pairs do not determine a homography (fewer than 4 points in general position)"))?;
    check_invertible(&h)?;
    let h = match refine::refine(&h, src, dst, None, &LmOptions::default()) {
        Some((refined, _)) => refined,
        None => h,
    };
    least_squares_fit(h, src, dst)
}

/// Robust `dst_from_src` (pixels) from pairs containing outliers: RANSAC with MSAC scoring of the
/// forward transfer error against `options.threshold` (destination pixels), LO-RANSAC, adaptive
/// stopping at `options.confidence`, sampling seeded by `options.seed` (the same seed and data give
/// the same answer), then the symmetric-transfer refinement on the pairs within
/// `options.refit_factor` (default 1.5) times the threshold, which avoids the bias of refitting
/// only on the points that already agree with the model (see [`crate::ransac`]). The returned
/// mask and RMS use the threshold itself.
///
/// Errors: those of [`fit_homography`] for the pairs themselves, `InvalidArgument` for options out
/// of range, `NoConsensus` when no model is supported by more than its own 4 sample pairs.
pub fn find_homography_ransac(src: &[[f64; 2]], dst: &[[f64; 2]], options: &RansacOptions) -> Result<HomographyFit> {
    check_pairs(src, dst)?;
    options.check()?;
    // A relative cost decrease of 1e-7 leaves the model ~1e-3 of its statistical error (about
    // 8 sigma^2 over a cost of ~N sigma^2) from the optimum: further iterations buy nothing.
    let refine_options = LmOptions { max_iterations: 30, cost_tolerance: 1e-7, ..LmOptions::default() };
    let est = robust::HomographyEstimator::new(src, dst, refine_options);
    let r = ransac(&est, options)?;
    check_invertible(&r.model).map_err(|_| Error::NoConsensus("the best model is a singular homography".into()))?;
    Ok(HomographyFit {
        dst_from_src: normalized(&r.model),
        inliers: r.inliers,
        num_inliers: r.num_inliers,
        rms_error: r.rms_error,
        iterations: r.iterations,
        local_optimizations: r.local_optimizations,
        threshold: Some(options.threshold),
    })
}

/// `proj(H (x, y, 1))` for every point through the one point loop: NaN and false at infinity,
/// for a non-finite point, or where the image overflows.
fn apply(h: &Matrix3<f64>, points: &[[f64; 2]]) -> (Vec<[f64; 2]>, Vec<bool>) {
    crate::batch::map_points("points", points, |&[x, y]| {
        let w = h[(2, 0)] * x + h[(2, 1)] * y + h[(2, 2)];
        (w != 0.0).then(|| [(h[(0, 0)] * x + h[(0, 1)] * y + h[(0, 2)]) / w, (h[(1, 0)] * x + h[(1, 1)] * y + h[(1, 2)]) / w])
    })
    .expect("map_points fails only on caller buffers of the wrong size, and it makes its own")
}

/// Map source pixels to destination pixels: `proj(H (x, y, 1))`. A point mapped to infinity
/// (on the line w = 0) is NaN with `valid[i] = false`; points beyond that line (w < 0) are mapped
/// like any other, as projective geometry does.
///
/// A non-finite point, or one whose image overflows, is NaN with `valid[i] = false` too.
///
/// Errors: `InvalidArgument` for a non-finite or zero matrix.
pub fn apply_homography(dst_from_src: &Matrix3<f64>, points: &[[f64; 2]]) -> Result<(Vec<[f64; 2]>, Vec<bool>)> {
    if dst_from_src.iter().any(|v| !v.is_finite()) || dst_from_src.iter().all(|&v| v == 0.0) {
        return Err(Error::invalid("dst_from_src", "expected a finite, non-zero 3x3 matrix"));
    }
    Ok(apply(dst_from_src, points))
}

#[cfg(test)]
mod tests;
