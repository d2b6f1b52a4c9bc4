//! Pose from a known camera (PnP): `cam_from_world` of a camera of any model seeing world
//! points at given pixels. Start: the pixels become rays through the camera's own inverse, the
//! rays in front of the image plane normalised coordinates, then a homography (coplanar points,
//! at least 4) or a DLT (non-coplanar, at least 6) gives [R | t] up to scale; Levenberg-Marquardt on the pixel
//! reprojection error (the camera's projection and Jacobians) finishes. The robust variant runs
//! the generic loop of [`crate::ransac`] over minimal samples (4 coplanar / 6 general).

use super::camera_jacobian::{Layout, PoseVector};
use super::dlt::{centroid_scatter, coplanar};
use super::refine::{self, FreeIntrinsics, View};
use crate::camera::Camera;
use crate::error::{check_finite_points, Error, Result};
use crate::optim::LmOptions;
use crate::pose::Rigid3;
use crate::ransac::{ransac, Estimator, RansacOptions};
use crate::rotation::{matrix_from_rvec, nearest_rotation, rvec_from_matrix};
use nalgebra::{Matrix3, Matrix6, Vector3};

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

/// Linear pose from normalised (undistorted) image points: None if the sample is degenerate.
fn linear_pose(world: &[[f64; 3]], normalized: &[[f64; 2]]) -> Option<Rigid3> {
    if coplanar(world) {
        // Plane frame: origin at the centroid, axes the scatter's eigenvectors (normal last).
        let (c, s) = centroid_scatter(world);
        let eig = s.symmetric_eigen();
        let mut idx = [0, 1, 2];
        idx.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]));
        let mut basis =
            Matrix3::from_columns(&[eig.eigenvectors.column(idx[0]), eig.eigenvectors.column(idx[1]), eig.eigenvectors.column(idx[2])]);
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

fn check(world: &[[f64; 3]], pixels: &[[f64; 2]]) -> Result<()> {
    if world.len() != pixels.len() {
        return Err(Error::invalid("image_points", format!("expected {} points (as world_points), got {}", world.len(), pixels.len())));
    }
    check_finite_points("world_points", world)?;
    check_finite_points("image_points", pixels)?;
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

/// Rays in front of the image plane further than this from it (z of the unit ray) enter the
/// linear start as normalised points; the others (a fisheye's rays near or beyond 90 degrees)
/// only the refinement.
const MIN_Z: f64 = 0.05;

/// The normalised points (X/Z, Y/Z) of the pixels' rays, NaN for rays too close to or behind the
/// image plane; a pixel the camera has no ray for is an error.
fn normalize_all(camera: &Camera, pixels: &[[f64; 2]]) -> Result<Vec<[f64; 2]>> {
    let (rays, ok) = camera.ray_from_pixel(pixels, "image_points")?;
    if let Some(i) = ok.iter().position(|o| !*o) {
        return Err(Error::invalid(
            "image_points",
            format!("row {i} {:?} has no ray through this camera (outside its image or past its fold)", pixels[i]),
        ));
    }
    Ok(rays.iter().map(|r| if r[2] > MIN_Z { [r[0] / r[2], r[1] / r[2]] } else { [f64::NAN; 2] }).collect())
}

/// The points of a sample with a normalised point (the linear start's input).
fn usable(world: &[[f64; 3]], normalized: &[[f64; 2]], idx: impl Iterator<Item = usize>) -> (Vec<[f64; 3]>, Vec<[f64; 2]>) {
    idx.filter(|&i| normalized[i][0].is_finite()).map(|i| (world[i], normalized[i])).unzip()
}

/// One pose refinement with the camera held: Levenberg-Marquardt on the reprojection error.
fn refine_pose(camera: &Camera, world: &[[f64; 3]], pixels: &[[f64; 2]], start: &Rigid3, lm: &LmOptions) -> Result<refine::Fit> {
    let layout = Layout::new(camera.model())?;
    let views = [View { world, pixels }];
    let free = FreeIntrinsics { directions: Vec::new() };
    refine::refine(&views, &layout, &free, layout.vector(camera), vec![pose_vector(start)], false, lm, None)
}

/// Refine `start` on the points `world`/`pixels` and report on every input point.
fn finish(
    camera: &Camera,
    world: &[[f64; 3]],
    pixels: &[[f64; 2]],
    inliers: Vec<bool>,
    start: &Rigid3,
    lm: &LmOptions,
    trials: usize,
) -> Result<Pnp> {
    let (w, p): (Vec<[f64; 3]>, Vec<[f64; 2]>) =
        world.iter().zip(pixels).zip(&inliers).filter(|(_, &k)| k).map(|((w, p), _)| (*w, *p)).unzip();
    let fit = refine_pose(camera, &w, &p, start, lm)?;
    let pose = fit.poses[0];
    let sse = fit.sse;
    let dof = 2 * w.len() - 6;
    let s2 = if dof > 0 { sse / dof as f64 } else { 0.0 };
    let cov: Matrix6<f64> = fit.pose_cov[0] * s2;
    let all = refine::residuals(camera, &[View { world, pixels }], &[pose]).remove(0);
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
/// top-left pixel) seen by `camera` (any model; its own pose is not used). Needs >= 4 coplanar
/// or >= 6 non-coplanar points (in front of the image plane, for the linear start).
pub fn solve_pnp(world: &[[f64; 3]], pixels: &[[f64; 2]], camera: &Camera, lm: &LmOptions) -> Result<Pnp> {
    check(world, pixels)?;
    let normalized = normalize_all(camera, pixels)?;
    let (w, q) = usable(world, &normalized, 0..world.len());
    let start = linear_pose(&w, &q)
        .ok_or_else(|| Error::degenerate("the points do not determine a pose (collinear, or too few in front of the image plane)"))?;
    finish(camera, world, pixels, vec![true; world.len()], &start, lm, 0)
}

/// PnP for [`crate::ransac`]: minimal and inlier fits are the linear start, residuals the pixel
/// reprojection errors, the final refinement Levenberg-Marquardt. `S` is the minimal sample: 4
/// when all points are coplanar, else 6.
struct PnpEstimator<'a, const S: usize> {
    world: &'a [[f64; 3]],
    pixels: &'a [[f64; 2]],
    normalized: &'a [[f64; 2]],
    camera: &'a Camera,
    lm: &'a LmOptions,
}

impl<const S: usize> PnpEstimator<'_, S> {
    fn linear(&self, idx: &[usize]) -> Option<Rigid3> {
        let (w, q) = usable(self.world, self.normalized, idx.iter().copied());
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
        self.camera.pixel_of(&pose.apply(&p)).map_or(f64::INFINITY, |u| (u[0] - q[0]).powi(2) + (u[1] - q[1]).powi(2))
    }

    fn fit_inliers(&self, inliers: &[usize]) -> Option<Rigid3> {
        self.linear(inliers)
    }

    fn refine(&self, pose: &Rigid3, inliers: &[usize]) -> Option<Rigid3> {
        let (w, p): (Vec<[f64; 3]>, Vec<[f64; 2]>) = inliers.iter().map(|&i| (self.world[i], self.pixels[i])).unzip();
        let fit = refine_pose(self.camera, &w, &p, pose, self.lm).ok()?;
        let q = fit.poses[0];
        Some(Rigid3::new(matrix_from_rvec(&[q[0], q[1], q[2]]), Vector3::new(q[3], q[4], q[5])))
    }
}

/// [`solve_pnp`] robust to outliers, by [`crate::ransac::ransac`] with `ransac_options`
/// (threshold on the reprojection error in pixels): seeded minimal samples (4 if all points are
/// coplanar, else 6), MSAC scoring, local optimisation, adaptive stopping, then the best pose
/// refined on the points within `refit_factor` times the threshold, re-selected with the refined
/// pose until they settle; the final fit on the threshold's inliers. `NoConsensus` if no pose is
/// supported by more than its own sample.
pub fn solve_pnp_ransac(
    world: &[[f64; 3]],
    pixels: &[[f64; 2]],
    camera: &Camera,
    ransac_options: &RansacOptions,
    lm: &LmOptions,
) -> Result<Pnp> {
    check(world, pixels)?;
    ransac_options.check()?;
    let normalized = normalize_all(camera, pixels)?;
    let (pose, mask, trials) = if coplanar(world) {
        let est = PnpEstimator::<4> { world, pixels, normalized: &normalized, camera, lm };
        let r = ransac(&est, ransac_options)?;
        (r.model, r.inliers, r.iterations)
    } else {
        let est = PnpEstimator::<6> { world, pixels, normalized: &normalized, camera, lm };
        let r = ransac(&est, ransac_options)?;
        (r.model, r.inliers, r.iterations)
    };
    finish(camera, world, pixels, mask, &pose, lm, trials)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::CameraModel;

    fn scene(planar: bool, camera: &Camera) -> (Rigid3, Vec<[f64; 3]>, Vec<[f64; 2]>) {
        let pose = Rigid3::new(matrix_from_rvec(&[0.3, -0.2, 0.15]), Vector3::new(-0.2, 0.1, 4.0));
        let world: Vec<[f64; 3]> = (0..30)
            .map(|i| {
                let f = i as f64;
                let (x, y) = ((f * 0.37).sin(), (f * 0.71).cos());
                [x, y, if planar { 0.3 * x - 0.2 * y + 1.0 } else { (f * 1.3).sin() }]
            })
            .collect();
        let px = world.iter().map(|p| camera.pixel_of(&pose.apply(p)).unwrap()).collect();
        (pose, world, px)
    }

    fn cameras() -> Vec<Camera> {
        vec![
            Camera::new(CameraModel::OpenCv5, &[700.0, 690.0, 320.0, 240.0, -0.2, 0.05, 0.001, -0.001, 0.0]).unwrap(),
            Camera::new(CameraModel::OpenCvFisheye, &[300.0, 300.0, 320.0, 240.0, -0.01, 0.002, 0.0, 0.0]).unwrap(),
            Camera::new(CameraModel::DoubleSphere, &[250.0, 250.0, 320.0, 240.0, -0.2, 0.59]).unwrap(),
        ]
    }

    #[test]
    fn exact_pose_for_planar_and_general_points_any_camera() {
        for cam in cameras() {
            for planar in [true, false] {
                let (pose, world, px) = scene(planar, &cam);
                let r = solve_pnp(&world, &px, &cam, &LmOptions::default()).unwrap();
                // Exact data: LM reaches the true pose to rounding.
                assert!((r.cam_from_world.r - pose.r).abs().max() < 1e-9, "{:?} planar {planar}", cam.model());
                assert!((r.cam_from_world.t - pose.t).abs().max() < 1e-9);
            }
        }
    }

    #[test]
    fn ransac_ignores_outliers() {
        let cam = &cameras()[0];
        let (pose, world, mut px) = scene(false, cam);
        for i in (0..30).step_by(4) {
            px[i][0] += 40.0 + i as f64;
        }
        let opts = RansacOptions { threshold: 1.0, confidence: 0.999, max_iterations: 2000, seed: 3, ..Default::default() };
        let r = solve_pnp_ransac(&world, &px, cam, &opts, &LmOptions::default()).unwrap();
        assert!((r.cam_from_world.t - pose.t).abs().max() < 1e-9);
        assert_eq!(r.inliers.iter().filter(|&&b| !b).count(), 8);
    }
}
