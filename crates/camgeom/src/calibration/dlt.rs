//! Calibration from >= 6 non-coplanar image-world pairs (the chapter's section 5.2): the direct
//! linear transform for M = K [R | T] with Hartley normalisation, its decomposition
//! ([`crate::projection::decompose_projection_matrix`]) into the chapter's ten parameters, then Levenberg-Marquardt on the reprojection error (optionally with
//! distortion) and each parameter's standard deviation.
//!
//! The chapter's parameters: its camera is the standard one with R_ch = D R, T_ch = D T,
//! D = diag(-1, -1, 1) (image plane at Z = -f, pixel axes flipped: M_int = [[-f_x, 0, o_x],
//! [0, -f_y, o_y], [0, 0, 1]]); (alpha, beta, gamma) are the angles of R_ch = R_alpha R_beta
//! R_gamma (Eq. 16). Both cameras give the same pixels for every world point.

use super::camera_jacobian::{Layout, PoseVector};
use super::refine::{self, FreeIntrinsics, View};
use super::uncertainty::{self, FitQuality};
use crate::camera::CameraModel;
use crate::error::{check_finite_points, Error, Result};
use crate::homography::normalize::Similarity;
use crate::intrinsics::Intrinsics;
use crate::optim::LmOptions;
use crate::pose::Rigid3;
use crate::projection::decompose_projection_matrix;
use crate::rotation::{chapter_angles_from_matrix, matrix_from_rvec, rvec_from_matrix};
use nalgebra::{DMatrix, Matrix3, Matrix3x4, Matrix4, Matrix6, Vector3};

/// Names of the chapter's ten parameters, in the order of [`DltCalibration::chapter`].
pub const CHAPTER_NAMES: [&str; 10] = ["f_x", "f_y", "o_x", "o_y", "alpha", "beta", "gamma", "T_x", "T_y", "T_z"];

/// Centroid and scatter matrix sum (p - c)(p - c)^T of 3-D points.
pub(crate) fn centroid_scatter(points: &[[f64; 3]]) -> (Vector3<f64>, Matrix3<f64>) {
    let n = points.len() as f64;
    let c = points.iter().fold(Vector3::zeros(), |a, p| a + Vector3::new(p[0], p[1], p[2]) / n);
    let mut s = Matrix3::zeros();
    for p in points {
        let d = Vector3::new(p[0], p[1], p[2]) - c;
        s += d * d.transpose();
    }
    (c, s)
}

/// True when 3-D points lie on one plane (or line), to 1e-12 of their spread.
pub(crate) fn coplanar(points: &[[f64; 3]]) -> bool {
    let e = centroid_scatter(points).1.symmetric_eigenvalues();
    !(e.min() > 1e-12 * e.max())
}

fn normalising_transform_3d(points: &[[f64; 3]]) -> Result<Matrix4<f64>> {
    let n = points.len() as f64;
    let mut c = Vector3::zeros();
    for p in points {
        c += Vector3::new(p[0], p[1], p[2]) / n;
    }
    let d = points.iter().map(|p| (Vector3::new(p[0], p[1], p[2]) - c).norm()).sum::<f64>() / n;
    if !(d > 0.0) {
        return Err(Error::degenerate("all world points coincide"));
    }
    let s = 3f64.sqrt() / d;
    Ok(Matrix4::new(s, 0.0, 0.0, -s * c.x, 0.0, s, 0.0, -s * c.y, 0.0, 0.0, s, -s * c.z, 0.0, 0.0, 0.0, 1.0))
}

/// The projection matrix M (`image_from_world`, pixels ~ M [X, Y, Z, 1]) of >= 6 non-coplanar
/// pairs by the normalised DLT, scaled so that its third row's first three entries have unit norm
/// and points in front of the camera have positive depth.
pub fn dlt_projection_matrix(world: &[[f64; 3]], pixels: &[[f64; 2]]) -> Result<Matrix3x4<f64>> {
    if world.len() != pixels.len() {
        return Err(Error::invalid("image_points", format!("expected {} points (as world_points), got {}", world.len(), pixels.len())));
    }
    if world.len() < 6 {
        return Err(Error::not_enough("the DLT (11 unknowns, 2 equations per pair)", 6, world.len()));
    }
    check_finite_points("world_points", world)?;
    check_finite_points("image_points", pixels)?;
    if coplanar(world) {
        return Err(Error::degenerate(
            "the world points are coplanar: the DLT needs non-coplanar points (a plane only determines a homography; use calibrate_planar)",
        ));
    }
    let tw = normalising_transform_3d(world)?;
    let ti = Similarity::fit(pixels.iter()).ok_or_else(|| Error::degenerate("all image points coincide"))?;
    let mut a = DMatrix::zeros(2 * world.len(), 12);
    for (k, (p, q)) in world.iter().zip(pixels).enumerate() {
        let x = tw * nalgebra::Vector4::new(p[0], p[1], p[2], 1.0);
        let u = ti.apply(q);
        for c in 0..4 {
            a[(2 * k, c)] = x[c];
            a[(2 * k, 8 + c)] = -u[0] * x[c];
            a[(2 * k + 1, 4 + c)] = x[c];
            a[(2 * k + 1, 8 + c)] = -u[1] * x[c];
        }
    }
    let undetermined = || Error::degenerate("the pairs do not determine a projection matrix (collinear or coincident image points?)");
    let (m, gap) = super::zhang::null_space(&a).ok_or_else(undetermined)?;
    // A second null direction (at rounding level of the normalised system): a family of
    // matrices fits, e.g. when the image points are collinear.
    if !(gap > 1e-10) {
        return Err(undetermined());
    }
    let mn = Matrix3x4::from_row_slice(&m);
    let mut mm = ti.inverse_matrix() * mn * tw;
    let scale = mm.fixed_view::<1, 3>(2, 0).norm();
    if !(scale > 0.0) || !mm.iter().all(|v| v.is_finite()) {
        return Err(undetermined());
    }
    // A camera maps onto the whole image: a singular left 3x3 block (rank-deficient P, the image
    // of every point on one line) is no camera. The normalised block has unit-order entries.
    let block = (ti.inverse_matrix() * mn * tw).fixed_view::<3, 3>(0, 0).into_owned();
    let bn = block / block.norm();
    if !(bn.determinant().abs() > 1e-12) {
        return Err(undetermined());
    }
    mm /= scale;
    // Depth of the first point: positive for a point in front of the camera.
    let p = world[0];
    if mm.fixed_view::<1, 3>(2, 0).dot(&Vector3::new(p[0], p[1], p[2]).transpose()) + mm[(2, 3)] < 0.0 {
        mm = -mm;
    }
    Ok(mm)
}

/// Options of [`calibrate_dlt`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DltOptions {
    /// How many Brown-Conrady coefficients the refinement estimates: 0, 2 (k1, k2), 4 (k1, k2,
    /// p1, p2) or 5 (k1, k2, p1, p2, k3).
    pub distortion_terms: usize,
    pub max_iterations: usize,
}

impl Default for DltOptions {
    fn default() -> Self {
        DltOptions { distortion_terms: 0, max_iterations: 100 }
    }
}

/// A camera calibrated from image-world pairs.
#[derive(Debug, Clone)]
pub struct DltCalibration {
    /// The linear (DLT) projection matrix, before refinement.
    pub projection_dlt: Matrix3x4<f64>,
    /// Refined intrinsics (skew 0, as the chapter's model).
    pub intrinsics: Intrinsics,
    /// Refined (k1, k2, p1, p2, k3); zeros beyond `distortion_terms`.
    pub distortion: [f64; 5],
    pub cam_from_world: Rigid3,
    /// The chapter's ten parameters, in the order of [`CHAPTER_NAMES`] (angles in radians).
    pub chapter: [f64; 10],
    /// One standard deviation of each chapter parameter.
    pub chapter_std: [f64; 10],
    /// One standard deviation of each intrinsic parameter (order of `INTRINSIC_NAMES`).
    pub intrinsic_std: [f64; 10],
    /// One standard deviation of (rx, ry, rz, tx, ty, tz).
    pub pose_std: [f64; 6],
    pub residuals: Vec<[f64; 2]>,
    pub quality: FitQuality,
    pub iterations: usize,
}

/// The chapter's ten parameters of a standard camera (intrinsics, cam_from_world rvec and T).
fn chapter_parameters(a: &[f64], pose: &PoseVector) -> [f64; 10] {
    let d = Matrix3::from_diagonal(&Vector3::new(-1.0, -1.0, 1.0));
    let ang = chapter_angles_from_matrix(&(d * matrix_from_rvec(&[pose[0], pose[1], pose[2]])));
    [a[0], a[1], a[2], a[3], ang[0], ang[1], ang[2], -pose[3], -pose[4], pose[5]]
}

/// Calibrate from >= 6 non-coplanar pairs: world points (any unit) and their pixels ((0, 0) =
/// centre of the top-left pixel). Linear DLT, decomposition, then Levenberg-Marquardt over
/// (f_x, f_y, o_x, o_y), the pose and `distortion_terms` distortion coefficients.
///
/// Errors: `NotEnoughPoints` below 6 pairs, `Degenerate` for coplanar world points,
/// `InvalidArgument` for mismatched or non-finite input, `NotConverged`.
pub fn calibrate_dlt(world: &[[f64; 3]], pixels: &[[f64; 2]], opts: &DltOptions) -> Result<DltCalibration> {
    let n_dist = opts.distortion_terms;
    if ![0, 2, 4, 5].contains(&n_dist) {
        return Err(Error::invalid("distortion", format!("expected 0, 2, 4 or 5 coefficients, got {n_dist}")));
    }
    let m = dlt_projection_matrix(world, pixels)?;
    let d = decompose_projection_matrix(&m)?;
    let (k, pose) = (d.intrinsics, d.cam_from_world);
    let rv = rvec_from_matrix(&pose.r);
    // OpenCV's 5-coefficient model (fx, fy, cx, cy, skew, k1, k2, p1, p2, k3), skew held at 0 as
    // the chapter has none, the coefficients beyond `distortion_terms` held at 0
    let layout = Layout::new(CameraModel::OpenCv5)?;
    let a0 = vec![k.fx, k.fy, k.cx, k.cy, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let p0: PoseVector = [rv[0], rv[1], rv[2], pose.t.x, pose.t.y, pose.t.z];
    let unit = |i: usize| -> Vec<f64> { (0..10).map(|k| if k == i { 1.0 } else { 0.0 }).collect() };
    let mut dirs: Vec<Vec<f64>> = vec![unit(0), unit(1), unit(2), unit(3)];
    dirs.extend((0..n_dist).map(|i| unit(5 + i)));
    let views = [View { world, pixels }];
    let lm = LmOptions { max_iterations: opts.max_iterations, ..LmOptions::default() };
    let fit = refine::refine(&views, &layout, &FreeIntrinsics { directions: dirs }, a0, vec![p0], false, &lm, None)?;
    let quality = uncertainty::fit_quality(&fit.residuals, fit.n_params, 5.0, 2.0);
    let (a, p) = (fit.intrinsics.clone(), fit.poses[0]);
    let sigma = quality.sigma;
    let intrinsic_std: [f64; 10] = std::array::from_fn(|i| sigma * fit.intrinsic_cov[(i, i)].max(0.0).sqrt());
    let pose_cov: Matrix6<f64> = fit.pose_cov[0] * (sigma * sigma);
    let pose_std = std::array::from_fn(|i| pose_cov[(i, i)].max(0.0).sqrt());
    // Angle std by the delta method: (d angles / d rvec) Cov(rvec) (d angles / d rvec)^T, the
    // derivative by central differences (the angles are smooth away from gimbal lock).
    let chapter = chapter_parameters(&a, &p);
    let h = 1e-7;
    let mut jac = Matrix3::zeros();
    for c in 0..3 {
        let (mut pp, mut pm) = (p, p);
        pp[c] += h;
        pm[c] -= h;
        let (cp, cm) = (chapter_parameters(&a, &pp), chapter_parameters(&a, &pm));
        for r in 0..3 {
            let mut diff = cp[4 + r] - cm[4 + r];
            // Angles wrap at +-pi.
            diff = (diff + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
            jac[(r, c)] = diff / (2.0 * h);
        }
    }
    let cov_r = pose_cov.fixed_view::<3, 3>(0, 0).into_owned();
    let cov_ang = jac * cov_r * jac.transpose();
    let chapter_std = [
        intrinsic_std[0],
        intrinsic_std[1],
        intrinsic_std[2],
        intrinsic_std[3],
        cov_ang[(0, 0)].max(0.0).sqrt(),
        cov_ang[(1, 1)].max(0.0).sqrt(),
        cov_ang[(2, 2)].max(0.0).sqrt(),
        pose_std[3],
        pose_std[4],
        pose_std[5],
    ];
    Ok(DltCalibration {
        projection_dlt: m,
        intrinsics: Intrinsics::new(a[0], a[1], a[2], a[3], 0.0)
            .map_err(|_| Error::degenerate("the refinement reached a non-positive focal length"))?,
        distortion: [a[5], a[6], a[7], a[8], a[9]],
        cam_from_world: Rigid3::new(matrix_from_rvec(&[p[0], p[1], p[2]]), Vector3::new(p[3], p[4], p[5])),
        chapter,
        chapter_std,
        intrinsic_std,
        pose_std,
        residuals: fit.residuals.into_iter().next().expect("one view"),
        quality,
        iterations: fit.iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> (Matrix3<f64>, Rigid3, Vec<[f64; 3]>, Vec<[f64; 2]>) {
        let k = Matrix3::new(900.0, 0.0, 330.0, 0.0, 870.0, 250.0, 0.0, 0.0, 1.0);
        let pose = Rigid3::new(matrix_from_rvec(&[0.2, -0.4, 0.1]), Vector3::new(0.1, -0.3, 5.0));
        let world: Vec<[f64; 3]> = (0..40)
            .map(|i| {
                let f = i as f64;
                [(f * 0.37).sin() * 1.5, (f * 0.73).cos() * 1.2, (f * 1.31).sin()]
            })
            .collect();
        let px = world
            .iter()
            .map(|p| {
                let q = k * Vector3::from(pose.apply(p));
                [q.x / q.z, q.y / q.z]
            })
            .collect();
        (k, pose, world, px)
    }

    #[test]
    fn exact_pairs_recover_k_r_t() {
        let (k, pose, world, px) = scene();
        let m = dlt_projection_matrix(&world, &px).unwrap();
        for scale in [1.0, -2.0, 1e-3] {
            let d = decompose_projection_matrix(&(m * scale)).unwrap();
            let (ke, pe) = (d.intrinsics.k(), d.cam_from_world);
            // Exact data: DLT + RQ are exact up to rounding (~1e-12 relative).
            assert!((ke - k).abs().max() < 1e-8 * 900.0, "{ke}");
            assert!((pe.r - pose.r).abs().max() < 1e-10);
            assert!((pe.t - pose.t).abs().max() < 1e-10);
        }
        let c = calibrate_dlt(&world, &px, &DltOptions::default()).unwrap();
        assert!((c.intrinsics.fx - 900.0).abs() < 1e-8 && (c.intrinsics.fy - 870.0).abs() < 1e-8);
        assert!((c.cam_from_world.t - pose.t).abs().max() < 1e-10);
        // The chapter's T is D T and its f_x the standard one.
        assert!((c.chapter[7] + pose.t.x).abs() < 1e-10 && (c.chapter[9] - pose.t.z).abs() < 1e-10);
    }

    #[test]
    fn chapter_camera_gives_the_same_pixels() {
        let (_, _, world, px) = scene();
        let c = calibrate_dlt(&world, &px, &DltOptions::default()).unwrap();
        let ch = c.chapter;
        let r = crate::rotation::matrix_from_chapter_angles(ch[4], ch[5], ch[6]);
        let t = Vector3::new(ch[7], ch[8], ch[9]);
        let kch = Matrix3::new(-ch[0], 0.0, ch[2], 0.0, -ch[1], ch[3], 0.0, 0.0, 1.0);
        for (p, q) in world.iter().zip(&px) {
            let v = kch * (r * Vector3::new(p[0], p[1], p[2]) + t);
            assert!((v.x / v.z - q[0]).abs() < 1e-8 && (v.y / v.z - q[1]).abs() < 1e-8);
        }
    }

    #[test]
    fn coplanar_or_too_few_points_are_refused() {
        let (_, _, world, px) = scene();
        assert!(matches!(calibrate_dlt(&world[..5], &px[..5], &DltOptions::default()), Err(Error::NotEnoughPoints { .. })));
        let flat: Vec<[f64; 3]> = world.iter().map(|p| [p[0], p[1], 2.0 * p[0] - p[1]]).collect();
        assert!(matches!(calibrate_dlt(&flat, &px, &DltOptions::default()), Err(Error::Degenerate(_))));
    }

    proptest::proptest! {
        #[test]
        fn exact_pairs_any_pose(rx in -3.0f64..3.0, ry in -1.5f64..1.5, rz in -3.0f64..3.0, tz in 3.0f64..20.0, f in 200.0f64..3000.0) {
            let k = Matrix3::new(f, 0.0, 320.0, 0.0, 1.02 * f, 240.0, 0.0, 0.0, 1.0);
            let pose = Rigid3::new(matrix_from_rvec(&[rx, ry, rz]), Vector3::new(0.3, -0.2, tz));
            // World points placed in front of the camera whatever the pose.
            let inv = pose.inverse();
            let world: Vec<[f64; 3]> = (0..20)
                .map(|i| {
                    let g = i as f64;
                    inv.apply(&[(g * 0.37).sin(), (g * 0.73).cos(), tz + (g * 1.31).sin()])
                })
                .collect();
            let px: Vec<[f64; 2]> = world
                .iter()
                .map(|p| {
                    let q = k * Vector3::from(pose.apply(p));
                    [q.x / q.z, q.y / q.z]
                })
                .collect();
            let m = dlt_projection_matrix(&world, &px).unwrap();
            let d = decompose_projection_matrix(&m).unwrap();
            let (ke, pe) = (d.intrinsics.k(), d.cam_from_world);
            // Exact data: rounding only, amplified by the depth range (~1e-10 relative).
            proptest::prop_assert!((ke - k).abs().max() < 1e-7 * f, "{}", ke);
            proptest::prop_assert!((pe.r - pose.r).abs().max() < 1e-8);
            proptest::prop_assert!((pe.t - pose.t).abs().max() < 1e-7 * tz);
        }
    }
}
