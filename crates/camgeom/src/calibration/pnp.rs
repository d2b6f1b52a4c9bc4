//! Pose from known intrinsics and distortion (PnP): `cam_from_world` of a camera seeing world
//! points at given pixels. Start: the pixels are undistorted to normalised coordinates (Newton),
//! then a homography (coplanar points, >= 4) or a DLT (non-coplanar, >= 6) gives [R | t] up to
//! scale; Levenberg-Marquardt on the pixel reprojection error finishes. The robust variant runs
//! the generic loop of [`crate::ransac`] over minimal samples (4 coplanar / 6 general).

use super::dlt::{centroid_scatter, coplanar};
use super::projection_jacobian::{pixel_from_cam, undistort_normalized, IntrinsicVector, PoseVector};
use super::refine::{self, FreeIntrinsics, LmOptions, View};
use crate::error::{check_finite_points, Error, Result};
use crate::intrinsics::Intrinsics;
use crate::pose::Rigid3;
use crate::rotation::{matrix_from_rvec, nearest_rotation, rvec_from_matrix};
use nalgebra::{Matrix3, Matrix6, Vector3};
use crate::ransac::{ransac, Estimator};

/// A PnP solution.
#[derive(Debug, Clone)]
pub struct Pnp {
    pub cam_from_world: Rigid3,
    pub rvec: [f64; 3],
    pub tvec: [f64; 3],
    /// One standard deviation of (rx, ry, rz, tx, ty, tz) from the residuals (0 when the points
    /// give no redundancy).
    pub pose_std: [f64; 6],
    /// RMS length of the residual vectors (pixels) over the points used.
    pub rms: f64,
    /// observed - predicted pixels for every input point (NaN behind the camera).
    pub residuals: Vec<[f64; 2]>,
    /// Points used in the final fit (all of them for [`solve_pnp`]).
    pub inliers: Vec<bool>,
    /// RANSAC trials made (0 for [`solve_pnp`]).
    pub trials: usize,
}

fn intrinsic_vector(k: &Intrinsics, dist: &[f64; 5]) -> IntrinsicVector {
    [k.fx, k.fy, k.cx, k.cy, k.skew, dist[0], dist[1], dist[2], dist[3], dist[4]]
}

/// Linear pose from normalised (undistorted) image points: None if the sample is degenerate.
fn linear_pose(world: &[[f64; 3]], normalized: &[[f64; 2]]) -> Option<Rigid3> {
    if coplanar(world) {
        // Plane frame: origin at the centroid, axes the scatter's eigenvectors (normal last).
        let (c, s) = centroid_scatter(world);
        let eig = s.symmetric_eigen();
        let mut idx = [0, 1, 2];
        idx.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]));
        let mut basis = Matrix3::from_columns(&[eig.eigenvectors.column(idx[0]), eig.eigenvectors.column(idx[1]), eig.eigenvectors.column(idx[2])]);
        if basis.determinant() < 0.0 {
            basis.column_mut(2).neg_mut();
        }
        // world = c + basis * plane, plane z = 0.
        let plane: Vec<[f64; 2]> = world
            .iter()
            .map(|p| {
                let q = basis.transpose() * (Vector3::new(p[0], p[1], p[2]) - c);
                [q.x, q.y]
            })
            .collect();
        let h = crate::homography::fit_homography(&plane, normalized).ok()?.dst_from_src;
        let (r, t) = super::zhang::pose_from_homography(&Matrix3::identity(), &h).ok()?;
        // cam_from_plane composed with plane_from_world = (basis^T, -basis^T c).
        let r_w = r * basis.transpose();
        Some(Rigid3::new(r_w, t - r_w * c))
    } else {
        if world.len() < 6 {
            return None;
        }
        let m = super::dlt::dlt_projection_matrix(world, normalized).ok()?;
        let a: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
        let scale = a.determinant().cbrt();
        if !(scale.abs() > 0.0) {
            return None;
        }
        let r = nearest_rotation("pose", &(a / scale)).ok()?;
        Some(Rigid3::new(r, m.column(3).into_owned() / scale))
    }
}

fn pose_vector(p: &Rigid3) -> PoseVector {
    let rv = rvec_from_matrix(&p.r);
    [rv[0], rv[1], rv[2], p.t.x, p.t.y, p.t.z]
}

fn check(world: &[[f64; 3]], pixels: &[[f64; 2]], dist: &[f64; 5]) -> Result<()> {
    if world.len() != pixels.len() {
        return Err(Error::invalid("image_points", format!("expected {} points (as world_points), got {}", world.len(), pixels.len())));
    }
    check_finite_points("world_points", world)?;
    check_finite_points("image_points", pixels)?;
    if let Some(v) = dist.iter().find(|v| !v.is_finite()) {
        return Err(Error::invalid("dist", format!("expected finite coefficients, found {v}")));
    }
    let needed = if coplanar(world) { 4 } else { 6 };
    if world.len() < needed {
        return Err(Error::not_enough(
            if needed == 4 { "PnP with coplanar points" } else { "PnP with non-coplanar points (linear start)" },
            needed,
            world.len(),
        ));
    }
    Ok(())
}

fn normalize_all(k: &Intrinsics, dist: &[f64; 5], pixels: &[[f64; 2]]) -> Result<Vec<[f64; 2]>> {
    pixels
        .iter()
        .enumerate()
        .map(|(i, q)| {
            let d = k.normalized_from_pixel(q[0], q[1]);
            undistort_normalized(dist, d).ok_or_else(|| {
                Error::invalid("image_points", format!("row {i} {q:?} cannot be undistorted with these coefficients"))
            })
        })
        .collect()
}

/// Refine `start` on the points `world`/`pixels` and report on every input point.
fn finish(
    a: &IntrinsicVector,
    world: &[[f64; 3]],
    pixels: &[[f64; 2]],
    inliers: Vec<bool>,
    start: &Rigid3,
    max_iterations: usize,
    trials: usize,
) -> Result<Pnp> {
    let (w, p): (Vec<[f64; 3]>, Vec<[f64; 2]>) =
        world.iter().zip(pixels).zip(&inliers).filter(|(_, &k)| k).map(|((w, p), _)| (*w, *p)).unzip();
    let views = [View { world: &w, pixels: &p }];
    let free = FreeIntrinsics { directions: Vec::new() };
    let fit = refine::refine(&views, &free, *a, vec![pose_vector(start)], LmOptions { max_iterations }, None)?;
    let pose = fit.poses[0];
    let sse = fit.sse;
    let dof = 2 * w.len() - 6;
    let s2 = if dof > 0 { sse / dof as f64 } else { 0.0 };
    let cov: Matrix6<f64> = fit.pose_cov[0] * s2;
    let all = refine::residuals(&[View { world, pixels }], a, &[pose]).remove(0);
    Ok(Pnp {
        cam_from_world: Rigid3::new(matrix_from_rvec(&[pose[0], pose[1], pose[2]]), Vector3::new(pose[3], pose[4], pose[5])),
        rvec: [pose[0], pose[1], pose[2]],
        tvec: [pose[3], pose[4], pose[5]],
        pose_std: std::array::from_fn(|i| cov[(i, i)].max(0.0).sqrt()),
        rms: (sse / w.len() as f64).sqrt(),
        residuals: all,
        inliers,
        trials,
    })
}

/// `cam_from_world` from world points (any unit) and their pixels ((0, 0) = centre of the
/// top-left pixel) seen by a camera of known intrinsics and distortion (k1, k2, p1, p2, k3).
/// Needs >= 4 coplanar or >= 6 non-coplanar points.
pub fn solve_pnp(world: &[[f64; 3]], pixels: &[[f64; 2]], k: &Intrinsics, dist: &[f64; 5], max_iterations: usize) -> Result<Pnp> {
    check(world, pixels, dist)?;
    let normalized = normalize_all(k, dist, pixels)?;
    let start = linear_pose(world, &normalized).ok_or_else(|| Error::degenerate("the points do not determine a pose (collinear?)"))?;
    finish(&intrinsic_vector(k, dist), world, pixels, vec![true; world.len()], &start, max_iterations, 0)
}

/// Options of [`solve_pnp_ransac`].
#[derive(Debug, Clone, Copy)]
pub struct RansacOptions {
    /// Inlier threshold on the reprojection error (pixels).
    pub threshold: f64,
    /// Probability of drawing at least one all-inlier sample, for the adaptive trial count.
    pub confidence: f64,
    pub max_trials: usize,
    pub seed: u64,
    pub max_iterations: usize,
}

/// PnP for [`crate::ransac`]: minimal and inlier fits are the linear start, residuals the pixel
/// reprojection errors, the final refinement Levenberg-Marquardt. `S` is the minimal sample: 4
/// when all points are coplanar, else 6.
struct PnpEstimator<'a, const S: usize> {
    world: &'a [[f64; 3]],
    pixels: &'a [[f64; 2]],
    normalized: &'a [[f64; 2]],
    a: IntrinsicVector,
    max_iterations: usize,
}

impl<const S: usize> PnpEstimator<'_, S> {
    fn linear(&self, idx: &[usize]) -> Option<Rigid3> {
        let (w, q): (Vec<[f64; 3]>, Vec<[f64; 2]>) = idx.iter().map(|&i| (self.world[i], self.normalized[i])).unzip();
        linear_pose(&w, &q)
    }
}

impl<const S: usize> Estimator for PnpEstimator<'_, S> {
    type Model = Rigid3;
    const SAMPLE_SIZE: usize = S;

    fn num_data(&self) -> usize {
        self.world.len()
    }

    fn fit_minimal(&self, sample: &[usize], models: &mut Vec<Rigid3>) {
        models.extend(self.linear(sample));
    }

    fn residual_sq(&self, pose: &Rigid3, i: usize) -> f64 {
        let (p, q) = (self.world[i], self.pixels[i]);
        let pc = pose.r * Vector3::new(p[0], p[1], p[2]) + pose.t;
        pixel_from_cam(&self.a, &pc).map_or(f64::INFINITY, |u| (u[0] - q[0]).powi(2) + (u[1] - q[1]).powi(2))
    }

    fn fit_inliers(&self, inliers: &[usize]) -> Option<Rigid3> {
        self.linear(inliers)
    }

    fn refine(&self, pose: &Rigid3, inliers: &[usize]) -> Option<Rigid3> {
        let (w, p): (Vec<[f64; 3]>, Vec<[f64; 2]>) = inliers.iter().map(|&i| (self.world[i], self.pixels[i])).unzip();
        let views = [View { world: &w, pixels: &p }];
        let free = FreeIntrinsics { directions: Vec::new() };
        let fit = refine::refine(&views, &free, self.a, vec![pose_vector(pose)], LmOptions { max_iterations: self.max_iterations }, None).ok()?;
        let q = fit.poses[0];
        Some(Rigid3::new(matrix_from_rvec(&[q[0], q[1], q[2]]), Vector3::new(q[3], q[4], q[5])))
    }
}

/// [`solve_pnp`] robust to outliers, by [`crate::ransac::ransac`]: seeded minimal samples (4 if
/// all points are coplanar, else 6), MSAC scoring of the reprojection error against `threshold`,
/// local optimisation, adaptive stopping at `confidence` within `max_trials`, then the best pose
/// refined on its inliers (within the threshold itself), the inliers re-selected with the refined
/// pose until they settle. `NoConsensus` if no pose is supported by more than its own sample.
pub fn solve_pnp_ransac(world: &[[f64; 3]], pixels: &[[f64; 2]], k: &Intrinsics, dist: &[f64; 5], opts: &RansacOptions) -> Result<Pnp> {
    check(world, pixels, dist)?;
    if !(opts.threshold > 0.0 && opts.threshold.is_finite()) {
        return Err(Error::invalid("threshold", format!("expected a positive number of pixels, got {}", opts.threshold)));
    }
    if !(opts.confidence > 0.0 && opts.confidence < 1.0) {
        return Err(Error::invalid("confidence", format!("expected 0 < confidence < 1, got {}", opts.confidence)));
    }
    if opts.max_trials == 0 {
        return Err(Error::NoConsensus("no trial allowed (max_trials = 0)".into()));
    }
    let a = intrinsic_vector(k, dist);
    let normalized = normalize_all(k, dist, pixels)?;
    let generic = crate::ransac::RansacOptions {
        threshold: opts.threshold,
        confidence: opts.confidence,
        max_iterations: opts.max_trials,
        local_optimization: true,
        seed: opts.seed,
        // The final refit keeps to the threshold's inliers, as solve_pnp_ransac always has.
        refit_factor: 1.0,
        scoring: crate::ransac::Scoring::Msac,
        ..Default::default()
    };
    let (pose, mask, trials) = if coplanar(world) {
        let est = PnpEstimator::<4> { world, pixels, normalized: &normalized, a, max_iterations: opts.max_iterations };
        let r = ransac(&est, &generic)?;
        (r.model, r.inliers, r.iterations)
    } else {
        let est = PnpEstimator::<6> { world, pixels, normalized: &normalized, a, max_iterations: opts.max_iterations };
        let r = ransac(&est, &generic)?;
        (r.model, r.inliers, r.iterations)
    };
    finish(&a, world, pixels, mask, &pose, opts.max_iterations, trials)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(planar: bool) -> (Intrinsics, [f64; 5], Rigid3, Vec<[f64; 3]>, Vec<[f64; 2]>) {
        let k = Intrinsics::new(700.0, 690.0, 320.0, 240.0, 0.0).unwrap();
        let dist = [-0.2, 0.05, 0.001, -0.001, 0.0];
        let pose = Rigid3::new(matrix_from_rvec(&[0.3, -0.2, 0.15]), Vector3::new(-0.2, 0.1, 4.0));
        let world: Vec<[f64; 3]> = (0..30)
            .map(|i| {
                let f = i as f64;
                let (x, y) = ((f * 0.37).sin(), (f * 0.71).cos());
                [x, y, if planar { 0.3 * x - 0.2 * y + 1.0 } else { (f * 1.3).sin() }]
            })
            .collect();
        let a = intrinsic_vector(&k, &dist);
        let px = world.iter().map(|p| pixel_from_cam(&a, &Vector3::from(pose.apply(p))).unwrap()).collect();
        (k, dist, pose, world, px)
    }

    #[test]
    fn exact_pose_for_planar_and_general_points() {
        for planar in [true, false] {
            let (k, dist, pose, world, px) = scene(planar);
            let r = solve_pnp(&world, &px, &k, &dist, 50).unwrap();
            // Exact data: LM reaches the true pose to rounding.
            assert!((r.cam_from_world.r - pose.r).abs().max() < 1e-9, "planar {planar}");
            assert!((r.cam_from_world.t - pose.t).abs().max() < 1e-9);
        }
    }

    #[test]
    fn ransac_ignores_outliers() {
        let (k, dist, pose, world, mut px) = scene(false);
        for i in (0..30).step_by(4) {
            px[i][0] += 40.0 + i as f64;
        }
        let opts = RansacOptions { threshold: 1.0, confidence: 0.999, max_trials: 2000, seed: 3, max_iterations: 50 };
        let r = solve_pnp_ransac(&world, &px, &k, &dist, &opts).unwrap();
        assert!((r.cam_from_world.t - pose.t).abs().max() < 1e-9);
        assert_eq!(r.inliers.iter().filter(|&&b| !b).count(), 8);
    }
}
