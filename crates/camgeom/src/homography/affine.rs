//! Robust 2-d affine (6 degrees of freedom) and similarity (4: rotation, uniform scale,
//! translation) fits, the models of OpenCV's `estimateAffine2D` and `estimateAffinePartial2D`,
//! as homographies with last row (0, 0, 1): `dst = A src + t` in pixels.
//!
//! The same robust loop as the homography's ([`crate::ransac`]: MAGSAC++ scoring by default,
//! local optimisation, the significance test), with minimal samples of 3 (affine) or 2
//! (similarity) pairs. Least squares minimises the forward transfer error
//! `sum ||dst_i - A src_i - t||^2`, which for these models is linear: solved in closed form on
//! centred coordinates (weighted for MAGSAC's local optimisation).

// Negated comparisons are how this file refuses NaN along with out-of-range values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::robust::repairing_chance_rate;
use super::HomographyFit;
use crate::error::check_finite_points;
use crate::ransac::{ransac, Estimator, RansacOptions};
use crate::{Error, Result};
use nalgebra::Matrix3;

/// Which linear model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AffineModel {
    /// `[[a, b, tx], [c, d, ty]]`: 6 degrees of freedom, 3 pairs not collinear.
    Affine,
    /// `[[s cos r, -s sin r, tx], [s sin r, s cos r, ty]]`: 4 degrees of freedom, 2 distinct pairs.
    Similarity,
}

impl AffineModel {
    fn min_pairs(self) -> usize {
        match self {
            AffineModel::Affine => 3,
            AffineModel::Similarity => 2,
        }
    }
    fn name(self) -> &'static str {
        match self {
            AffineModel::Affine => "an affine map (6 degrees of freedom, 2 equations per pair)",
            AffineModel::Similarity => "a similarity (4 degrees of freedom, 2 equations per pair)",
        }
    }
}

/// A matrix this close to singular (relative to the spread of the points, squared) means the
/// points do not determine the model: collinear for an affine map, coincident for a similarity.
const SINGULAR: f64 = 1e-10;

/// Weighted least-squares fit of `model` to the pairs `idx` (weights `w`, all 1 when `None`).
fn fit(model: AffineModel, src: &[[f64; 2]], dst: &[[f64; 2]], idx: &[usize], w: Option<&[f64]>) -> Option<Matrix3<f64>> {
    let weight = |k: usize| w.map_or(1.0, |w| w[k]);
    let (mut sw, mut cs, mut cd) = (0.0, [0.0; 2], [0.0; 2]);
    for (k, &i) in idx.iter().enumerate() {
        let wk = weight(k);
        sw += wk;
        for j in 0..2 {
            cs[j] += wk * src[i][j];
            cd[j] += wk * dst[i][j];
        }
    }
    if !(sw > 0.0) {
        return None;
    }
    let (cs, cd) = (cs.map(|v| v / sw), cd.map(|v| v / sw));
    // Second moments of the centred coordinates.
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    let (mut sux, mut suy, mut svx, mut svy) = (0.0, 0.0, 0.0, 0.0);
    for (k, &i) in idx.iter().enumerate() {
        let wk = weight(k);
        let (x, y) = (src[i][0] - cs[0], src[i][1] - cs[1]);
        let (u, v) = (dst[i][0] - cd[0], dst[i][1] - cd[1]);
        sxx += wk * x * x;
        sxy += wk * x * y;
        syy += wk * y * y;
        sux += wk * u * x;
        suy += wk * u * y;
        svx += wk * v * x;
        svy += wk * v * y;
    }
    let spread = sxx + syy;
    let a = match model {
        AffineModel::Affine => {
            let det = sxx * syy - sxy * sxy;
            if !(det > SINGULAR * spread * spread) {
                return None;
            }
            // [a b; c d] = [sux suy; svx svy] [sxx sxy; sxy syy]^-1.
            let (i00, i01, i11) = (syy / det, -sxy / det, sxx / det);
            [[sux * i00 + suy * i01, sux * i01 + suy * i11], [svx * i00 + svy * i01, svx * i01 + svy * i11]]
        }
        AffineModel::Similarity => {
            if !(spread > 0.0) {
                return None;
            }
            let (p, q) = ((sux + svy) / spread, (svx - suy) / spread);
            [[p, -q], [q, p]]
        }
    };
    let t = [cd[0] - a[0][0] * cs[0] - a[0][1] * cs[1], cd[1] - a[1][0] * cs[0] - a[1][1] * cs[1]];
    let m = Matrix3::new(a[0][0], a[0][1], t[0], a[1][0], a[1][1], t[1], 0.0, 0.0, 1.0);
    m.iter().all(|v| v.is_finite()).then_some(m)
}

struct AffineEstimator<'a, const SIMILARITY: bool> {
    src: &'a [[f64; 2]],
    dst: &'a [[f64; 2]],
}

impl<const SIMILARITY: bool> AffineEstimator<'_, SIMILARITY> {
    const MODEL: AffineModel = if SIMILARITY { AffineModel::Similarity } else { AffineModel::Affine };
}

impl<const SIMILARITY: bool> Estimator for AffineEstimator<'_, SIMILARITY> {
    type Model = Matrix3<f64>;
    const SAMPLE_SIZE: usize = if SIMILARITY { 2 } else { 3 };

    fn num_data(&self) -> usize {
        self.src.len()
    }

    fn fit_minimal(&self, sample: &[usize], models: &mut Vec<Matrix3<f64>>) {
        if let Some(m) = fit(Self::MODEL, self.src, self.dst, sample, None) {
            models.push(m);
        }
    }

    /// Squared forward transfer error in destination pixels^2.
    #[inline]
    fn residual_sq(&self, m: &Matrix3<f64>, i: usize) -> f64 {
        let [x, y] = self.src[i];
        let dx = m[(0, 0)] * x + m[(0, 1)] * y + m[(0, 2)] - self.dst[i][0];
        let dy = m[(1, 0)] * x + m[(1, 1)] * y + m[(1, 2)] - self.dst[i][1];
        dx * dx + dy * dy
    }

    fn fit_inliers(&self, idx: &[usize]) -> Option<Matrix3<f64>> {
        fit(Self::MODEL, self.src, self.dst, idx, None)
    }

    fn fit_weighted(&self, idx: &[usize], weights: &[f64]) -> Option<Matrix3<f64>> {
        fit(Self::MODEL, self.src, self.dst, idx, Some(weights))
    }

    fn chance_rate(&self, m: &Matrix3<f64>, threshold: f64) -> Option<f64> {
        repairing_chance_rate(self.src, self.dst, threshold, |[x, y]| {
            Some([m[(0, 0)] * x + m[(0, 1)] * y + m[(0, 2)], m[(1, 0)] * x + m[(1, 1)] * y + m[(1, 2)]])
        })
    }
}

fn check(model: AffineModel, src: &[[f64; 2]], dst: &[[f64; 2]]) -> Result<()> {
    if src.len() != dst.len() {
        return Err(Error::invalid("dst", format!("expected as many points as src ({}), got {}", src.len(), dst.len())));
    }
    check_finite_points("src", src)?;
    check_finite_points("dst", dst)?;
    if src.len() < model.min_pairs() {
        return Err(Error::not_enough(model.name(), model.min_pairs(), src.len()));
    }
    Ok(())
}

fn rms(m: &Matrix3<f64>, src: &[[f64; 2]], dst: &[[f64; 2]], inliers: &[bool]) -> f64 {
    let est = AffineEstimator::<false> { src, dst };
    let (sum, n) = inliers.iter().enumerate().filter(|(_, &k)| k).fold((0.0, 0usize), |(s, n), (i, _)| (s + est.residual_sq(m, i), n + 1));
    if n > 0 {
        (sum / n as f64).sqrt()
    } else {
        0.0
    }
}

/// Least-squares `dst_from_src` of `model` on all pairs (pixels; last row (0, 0, 1)).
///
/// Errors: `NotEnoughPoints` (fewer than 3 pairs for an affine map, 2 for a similarity),
/// `InvalidArgument` (unequal lengths, non-finite), `Degenerate` (source points collinear for
/// an affine map, all coincident for a similarity).
pub fn fit_affine(src: &[[f64; 2]], dst: &[[f64; 2]], model: AffineModel) -> Result<HomographyFit> {
    check(model, src, dst)?;
    let idx: Vec<usize> = (0..src.len()).collect();
    let m = fit(model, src, dst, &idx, None).ok_or_else(|| {
        Error::degenerate(match model {
            AffineModel::Affine => "the src points are collinear: an affine map needs 3 points not on a line",
            AffineModel::Similarity => "the src points coincide: a similarity needs 2 distinct points",
        })
    })?;
    let inliers = vec![true; src.len()];
    Ok(HomographyFit {
        dst_from_src: m,
        rms_error: rms(&m, src, dst, &inliers),
        num_inliers: src.len(),
        inliers,
        iterations: 0,
        local_optimizations: 0,
        threshold: None,
    })
}

/// Robust `dst_from_src` of `model` (pixels; last row (0, 0, 1)) from pairs with outliers:
/// the loop of [`crate::ransac`] with `options` as for [`super::find_homography_ransac`].
///
/// Errors: those of [`fit_affine`] for the pairs, `InvalidArgument` for options out of range,
/// `NoConsensus` when no model is supported by more pairs than its sample and than chance.
pub fn find_affine_ransac(src: &[[f64; 2]], dst: &[[f64; 2]], model: AffineModel, options: &RansacOptions) -> Result<HomographyFit> {
    check(model, src, dst)?;
    options.check()?;
    let r = match model {
        AffineModel::Affine => ransac(&AffineEstimator::<false> { src, dst }, options)?,
        AffineModel::Similarity => ransac(&AffineEstimator::<true> { src, dst }, options)?,
    };
    Ok(HomographyFit {
        dst_from_src: r.model,
        inliers: r.inliers,
        num_inliers: r.num_inliers,
        rms_error: r.rms_error,
        iterations: r.iterations,
        local_optimizations: r.local_optimizations,
        threshold: Some(options.threshold),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn apply(m: &Matrix3<f64>, p: [f64; 2]) -> [f64; 2] {
        [m[(0, 0)] * p[0] + m[(0, 1)] * p[1] + m[(0, 2)], m[(1, 0)] * p[0] + m[(1, 1)] * p[1] + m[(1, 2)]]
    }

    fn truth(model: AffineModel) -> Matrix3<f64> {
        match model {
            AffineModel::Affine => Matrix3::new(0.9, 0.2, 30.0, -0.15, 1.1, 12.0, 0.0, 0.0, 1.0),
            AffineModel::Similarity => {
                let (s, r) = (1.2f64, 0.4f64);
                Matrix3::new(s * r.cos(), -s * r.sin(), -20.0, s * r.sin(), s * r.cos(), 45.0, 0.0, 0.0, 1.0)
            }
        }
    }

    #[test]
    fn exact_data_and_minimal_samples_give_the_model() {
        for model in [AffineModel::Affine, AffineModel::Similarity] {
            let src = [[0.0, 0.0], [640.0, 10.0], [300.0, 480.0], [50.0, 400.0]];
            let dst: Vec<[f64; 2]> = src.iter().map(|&p| apply(&truth(model), p)).collect();
            let k = model.min_pairs();
            for n in [k, 4] {
                let f = fit_affine(&src[..n], &dst[..n], model).unwrap();
                // Closed-form solve on centred coordinates: rounding error only.
                assert!((f.dst_from_src - truth(model)).norm() < 1e-9, "{model:?} {n}: {}", f.dst_from_src);
                assert!(f.rms_error < 1e-9);
            }
        }
    }

    #[test]
    fn robust_fit_ignores_outliers_and_matches_least_squares_on_the_inliers() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for model in [AffineModel::Affine, AffineModel::Similarity] {
            let n = 600;
            let src: Vec<[f64; 2]> = (0..n).map(|_| [rng.random_range(0.0..800.0), rng.random_range(0.0..600.0)]).collect();
            let mut dst: Vec<[f64; 2]> = src.iter().map(|&p| apply(&truth(model), p)).collect();
            let mut inlier = vec![true; n];
            for (i, d) in dst.iter_mut().enumerate() {
                if i % 5 < 2 {
                    // 40% outliers anywhere in the image.
                    *d = [rng.random_range(0.0..800.0), rng.random_range(0.0..600.0)];
                    inlier[i] = false;
                } else {
                    d[0] += rng.random_range(-0.5..0.5);
                    d[1] += rng.random_range(-0.5..0.5);
                }
            }
            let f = find_affine_ransac(&src, &dst, model, &RansacOptions::default()).unwrap();
            let (si, di): (Vec<_>, Vec<_>) = src.iter().zip(&dst).zip(&inlier).filter(|(_, &k)| k).map(|((s, d), _)| (*s, *d)).unzip();
            let ls = fit_affine(&si, &di, model).unwrap();
            let err = |m: &Matrix3<f64>| {
                si.iter()
                    .map(|&p| {
                        let (a, b) = (apply(m, p), apply(&truth(model), p));
                        (a[0] - b[0]).hypot(a[1] - b[1])
                    })
                    .sum::<f64>()
                    / si.len() as f64
            };
            // Uniform noise of +-0.5 px: least squares on 360 inliers is ~0.03 px from the truth;
            // the robust fit may drop a few inliers at the edge of its radius (within 20%).
            assert!(
                err(&f.dst_from_src) < 1.2 * err(&ls.dst_from_src) + 1e-3,
                "{model:?}: {} vs {}",
                err(&f.dst_from_src),
                err(&ls.dst_from_src)
            );
            let wrong = f.inliers.iter().zip(&inlier).filter(|(a, b)| a != b).count();
            // An outlier lands within 3 px by chance with probability ~28/480000 per pair.
            assert!(wrong <= 3, "{model:?}: {wrong} misclassified");
            assert_eq!(f.dst_from_src.row(2), Matrix3::<f64>::identity().row(2));
        }
    }

    #[test]
    fn degenerate_and_short_inputs_are_typed_errors() {
        let line = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0]];
        assert!(matches!(fit_affine(&line, &line, AffineModel::Affine), Err(Error::Degenerate(_))));
        // A similarity is determined by points on a line.
        assert!(fit_affine(&line, &line, AffineModel::Similarity).is_ok());
        let same = [[5.0, 5.0]; 3];
        assert!(matches!(fit_affine(&same, &same, AffineModel::Similarity), Err(Error::Degenerate(_))));
        assert!(matches!(fit_affine(&line[..2], &line[..2], AffineModel::Affine), Err(Error::NotEnoughPoints { .. })));
        assert!(matches!(fit_affine(&line[..1], &line[..1], AffineModel::Similarity), Err(Error::NotEnoughPoints { .. })));
        assert!(matches!(fit_affine(&line, &line[..3], AffineModel::Affine), Err(Error::InvalidArgument { .. })));
        // Unrelated points: no consensus beyond chance.
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let a: Vec<[f64; 2]> = (0..200).map(|_| [rng.random_range(0.0..800.0), rng.random_range(0.0..600.0)]).collect();
        let b: Vec<[f64; 2]> = (0..200).map(|_| [rng.random_range(0.0..800.0), rng.random_range(0.0..600.0)]).collect();
        assert!(matches!(find_affine_ransac(&a, &b, AffineModel::Affine, &RansacOptions::default()), Err(Error::NoConsensus(_))));
    }
}
