//! Calibration: the intrinsic and extrinsic parameters from image-world point pairs.
//!
//! - [`calibrate_planar`]: views of a planar board (Z = 0 in the board frame): Zhang's closed
//!   form ([`zhang`]), then Levenberg-Marquardt over the intrinsics, the Brown-Conrady distortion
//!   (OpenCV order k1, k2, p1, p2, k3) and every pose ([`refine`], Schur complement on the
//!   intrinsic block), with the standard deviation of every parameter ([`uncertainty`]).
//! - [`dlt::calibrate_dlt`]: >= 6 non-coplanar image-world pairs: normalised DLT, the chapter's
//!   ten parameters, Levenberg-Marquardt refinement and standard deviations.
//! - [`pnp::solve_pnp`], [`pnp::solve_pnp_ransac`]: the pose from known intrinsics.
//!
//! Model: pixel = (fx x_d + skew y_d + cx, fy y_d + cy), (x_d, y_d) the distorted normalised
//! coordinates of P_cam = R P_world + T (`cam_from_world`), pixel (0, 0) the centre of the
//! top-left pixel; poses as rotation vectors (OpenCV's rvec) and translations in the board's units.

// Checks are written `!(x > 0.0)` on purpose: a NaN must fail them.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod dlt;
pub mod pnp;
pub mod projection_jacobian;
pub mod refine;
pub mod uncertainty;
pub mod zhang;

pub use projection_jacobian::{INTRINSIC_NAMES, POSE_NAMES};
pub use uncertainty::FitQuality;

use crate::error::{check_finite_points, Error, Result};
use crate::intrinsics::Intrinsics;
use crate::pose::Rigid3;
use nalgebra::{Matrix3, SMatrix, Vector3};
use projection_jacobian::{IntrinsicVector, PoseVector, N_INTRINSIC};
use refine::{FreeIntrinsics, LmOptions, View};

/// What planar calibration estimates and what it holds fixed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarOptions {
    /// Hold fx = fy (square pixels).
    pub fix_aspect_ratio: bool,
    /// Hold the principal point at the image centre ((w - 1) / 2, (h - 1) / 2).
    pub fix_principal_point: bool,
    /// Hold the skew at 0.
    pub fix_skew: bool,
    /// Hold k3 at 0 (the default, as Bouguet's toolbox: k3 is rarely determined by a board).
    pub fix_k3: bool,
    /// Hold p1 = p2 = 0.
    pub fix_tangential: bool,
    /// Levenberg-Marquardt iterations before giving up with `NotConverged`.
    pub max_iterations: usize,
    /// A corner is an outlier when its residual is longer than this many robust standard
    /// deviations (for Gaussian errors, P(|r| > 5 sigma) = exp(-12.5) = 4e-6 per corner).
    pub corner_outlier_sigmas: f64,
    /// A view is an outlier when its RMS is more than this times the median per-view RMS.
    pub view_outlier_ratio: f64,
}

impl Default for PlanarOptions {
    fn default() -> Self {
        PlanarOptions {
            fix_aspect_ratio: false,
            fix_principal_point: false,
            fix_skew: true,
            fix_k3: true,
            fix_tangential: false,
            max_iterations: 100,
            corner_outlier_sigmas: 5.0,
            view_outlier_ratio: 2.0,
        }
    }
}

/// A calibration: parameters, their standard deviations and the quality of the fit.
#[derive(Debug, Clone)]
pub struct Calibration {
    pub intrinsics: Intrinsics,
    /// Brown-Conrady coefficients (k1, k2, p1, p2, k3), OpenCV's order.
    pub distortion: [f64; 5],
    /// One `cam_from_board` (`cam_from_world`) pose per view.
    pub cam_from_board: Vec<Rigid3>,
    /// The same poses as rotation vectors (radians)...
    pub rvecs: Vec<[f64; 3]>,
    /// ... and translations (board units).
    pub tvecs: Vec<[f64; 3]>,
    /// One standard deviation of each intrinsic parameter, in the order of [`INTRINSIC_NAMES`]
    /// (0 for a fixed parameter; fy's equals fx's when the aspect ratio is fixed).
    pub intrinsic_std: [f64; N_INTRINSIC],
    /// One standard deviation of each pose parameter, in the order of [`POSE_NAMES`].
    pub pose_std: Vec<[f64; 6]>,
    /// Covariance sigma^2 (J^T J)^-1 of the intrinsic parameters (order of [`INTRINSIC_NAMES`]).
    pub intrinsic_covariance: SMatrix<f64, N_INTRINSIC, N_INTRINSIC>,
    /// observed - predicted pixels, per view and corner.
    pub residuals: Vec<Vec<[f64; 2]>>,
    pub quality: FitQuality,
    /// Levenberg-Marquardt iterations used.
    pub iterations: usize,
}

/// The free intrinsic parameters (directions in the ten-parameter space) for `opts`.
fn free_intrinsics(opts: &PlanarOptions) -> FreeIntrinsics {
    let unit = |i: usize| -> IntrinsicVector { std::array::from_fn(|k| if k == i { 1.0 } else { 0.0 }) };
    let mut directions = Vec::new();
    if opts.fix_aspect_ratio {
        directions.push(std::array::from_fn(|k| if k < 2 { 1.0 } else { 0.0 }));
    } else {
        directions.extend([unit(0), unit(1)]);
    }
    if !opts.fix_principal_point {
        directions.extend([unit(2), unit(3)]);
    }
    if !opts.fix_skew {
        directions.push(unit(4));
    }
    directions.extend([unit(5), unit(6)]);
    if !opts.fix_tangential {
        directions.extend([unit(7), unit(8)]);
    }
    if !opts.fix_k3 {
        directions.push(unit(9));
    }
    FreeIntrinsics { directions }
}

/// Check the view lists: same count, same length per view, finite values.
pub(crate) fn check_views(world: &[&[[f64; 3]]], pixels: &[&[[f64; 2]]], min_points: usize) -> Result<()> {
    if world.len() != pixels.len() {
        return Err(Error::invalid(
            "image_points_per_view",
            format!("expected one array per view of object_points_per_view ({}), got {}", world.len(), pixels.len()),
        ));
    }
    if world.is_empty() {
        return Err(Error::invalid("object_points_per_view", "expected at least one view, got none"));
    }
    for (v, (w, p)) in world.iter().zip(pixels).enumerate() {
        if w.len() != p.len() {
            return Err(Error::invalid(
                "image_points_per_view",
                format!("expected {} points in view {v} (as its object points), got {}", w.len(), p.len()),
            ));
        }
        if w.len() < min_points {
            return Err(Error::not_enough(format!("view {v}"), min_points, w.len()));
        }
        check_finite_points(&format!("object_points_per_view[{v}]"), w)?;
        check_finite_points(&format!("image_points_per_view[{v}]"), p)?;
    }
    Ok(())
}

/// Calibrate a camera from views of a planar board.
///
/// `board_points[v]` are the board points of view v in the board frame, with Z = 0 (any unit;
/// translations come out in it); `image_points[v]` their observed pixels ((0, 0) = centre of the
/// top-left pixel). `image_size` = (width, height) in pixels. `progress(iteration, rms)` is called
/// after each accepted Levenberg-Marquardt step and stops the calibration by returning false.
///
/// Errors: `InvalidArgument` for mismatched or non-finite input or a board with Z != 0,
/// `NotEnoughPoints` below 4 points per view or when parameters outnumber residuals,
/// `Degenerate` when the views cannot determine the parameters (collinear points, boards all
/// parallel to the sensor), `NotConverged` when `max_iterations` is reached.
pub fn calibrate_planar(
    board_points: &[&[[f64; 3]]],
    image_points: &[&[[f64; 2]]],
    image_size: [usize; 2],
    opts: &PlanarOptions,
    progress: Option<&mut dyn FnMut(usize, f64) -> bool>,
) -> Result<Calibration> {
    check_views(board_points, image_points, 4)?;
    if image_size[0] == 0 || image_size[1] == 0 {
        return Err(Error::invalid("image_size", format!("expected (width, height) > 0, got {image_size:?}")));
    }
    for (v, w) in board_points.iter().enumerate() {
        let extent = w.iter().map(|p| p[0].abs().max(p[1].abs())).fold(0.0, f64::max);
        if let Some(p) = w.iter().find(|p| p[2].abs() > 1e-9 * extent.max(1.0)) {
            return Err(Error::invalid(
                format!("object_points_per_view[{v}]"),
                format!("expected a planar board with Z = 0 in its frame, got a point {p:?}"),
            ));
        }
    }
    if !(opts.corner_outlier_sigmas > 0.0 && opts.view_outlier_ratio > 0.0) {
        return Err(Error::invalid("outlier thresholds", "expected positive values"));
    }
    // Each view's homography gives two constraints on (fx, fy, cx, cy, skew) (Zhang, section 3.1).
    let linear_unknowns = 2 - usize::from(opts.fix_aspect_ratio) + 2 * usize::from(!opts.fix_principal_point) + usize::from(!opts.fix_skew);
    let views_needed = linear_unknowns.div_ceil(2);
    if board_points.len() < views_needed {
        return Err(Error::invalid(
            "object_points_per_view",
            format!(
                "expected at least {views_needed} views for {linear_unknowns} free camera-matrix parameters (each view \
                 gives two constraints; fix the principal point or the aspect ratio for fewer views), got {}",
                board_points.len()
            ),
        ));
    }
    let centre = [(image_size[0] as f64 - 1.0) / 2.0, (image_size[1] as f64 - 1.0) / 2.0];
    let scale = image_size[0].max(image_size[1]) as f64 / 2.0;

    let hs: Vec<Matrix3<f64>> = board_points
        .iter()
        .zip(image_points)
        .enumerate()
        .map(|(v, (w, p))| {
            let plane: Vec<[f64; 2]> = w.iter().map(|q| [q[0], q[1]]).collect();
            zhang::view_homography(v, &plane, p)
        })
        .collect::<Result<_>>()?;
    let cf = zhang::ClosedFormOptions {
        fix_skew: opts.fix_skew,
        fix_aspect_ratio: opts.fix_aspect_ratio,
        principal_point: opts.fix_principal_point.then_some(centre),
    };
    let mut k = zhang::intrinsics_from_homographies(&hs, cf, centre, scale)?;
    if opts.fix_skew {
        k[(0, 1)] = 0.0;
    }
    if opts.fix_aspect_ratio {
        let f = 0.5 * (k[(0, 0)] + k[(1, 1)]);
        k[(0, 0)] = f;
        k[(1, 1)] = f;
    }
    if opts.fix_principal_point {
        k[(0, 2)] = centre[0];
        k[(1, 2)] = centre[1];
    }
    let poses0: Vec<PoseVector> = hs
        .iter()
        .map(|h| {
            let (r, t) = zhang::pose_from_homography(&k, h)?;
            let rv = crate::rotation::rvec_from_matrix(&r);
            Ok([rv[0], rv[1], rv[2], t.x, t.y, t.z])
        })
        .collect::<Result<_>>()?;
    let a0: IntrinsicVector = [k[(0, 0)], k[(1, 1)], k[(0, 2)], k[(1, 2)], k[(0, 1)], 0.0, 0.0, 0.0, 0.0, 0.0];

    let views: Vec<View> = board_points.iter().zip(image_points).map(|(w, p)| View { world: w, pixels: p }).collect();
    let free = free_intrinsics(opts);
    let fit = refine::refine(&views, &free, a0, poses0, LmOptions { max_iterations: opts.max_iterations }, progress)?;
    let quality = uncertainty::fit_quality(&fit.residuals, fit.n_params, opts.corner_outlier_sigmas, opts.view_outlier_ratio);
    let s2 = quality.sigma * quality.sigma;
    let a = fit.intrinsics;
    Ok(Calibration {
        intrinsics: Intrinsics::new(a[0], a[1], a[2], a[3], a[4])
            .map_err(|_| Error::degenerate("the refinement reached a non-positive focal length"))?,
        distortion: [a[5], a[6], a[7], a[8], a[9]],
        cam_from_board: fit
            .poses
            .iter()
            .map(|p| Rigid3::new(crate::rotation::matrix_from_rvec(&[p[0], p[1], p[2]]), Vector3::new(p[3], p[4], p[5])))
            .collect(),
        rvecs: fit.poses.iter().map(|p| [p[0], p[1], p[2]]).collect(),
        tvecs: fit.poses.iter().map(|p| [p[3], p[4], p[5]]).collect(),
        intrinsic_std: uncertainty::std_from_cov(fit.intrinsic_cov.diagonal().iter().copied(), quality.sigma),
        pose_std: fit.pose_cov.iter().map(|c| uncertainty::std_from_cov(c.diagonal().iter().copied(), quality.sigma)).collect(),
        intrinsic_covariance: fit.intrinsic_cov * s2,
        residuals: fit.residuals,
        quality,
        iterations: fit.iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::matrix_from_rvec;
    use rand::{Rng, SeedableRng};

    fn synthetic(noise: f64, seed: u64) -> (Vec<Vec<[f64; 3]>>, Vec<Vec<[f64; 2]>>, IntrinsicVector) {
        let a: IntrinsicVector = [660.0, 655.0, 310.0, 236.0, 0.0, -0.25, 0.12, 0.0008, -0.0004, 0.0];
        let board: Vec<[f64; 3]> = (0..9).flat_map(|i| (0..7).map(move |j| [i as f64 * 30.0, j as f64 * 30.0, 0.0])).collect();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let (mut ws, mut ps) = (Vec::new(), Vec::new());
        for v in 0..8 {
            let rv = [0.4 * ((v % 3) as f64 - 1.0) + 0.05, 0.35 * ((v % 4) as f64 - 1.5), 0.1 * v as f64];
            let r = matrix_from_rvec(&rv);
            let t = Vector3::new(-120.0, -90.0, 650.0 + 20.0 * v as f64);
            let px: Vec<[f64; 2]> = board
                .iter()
                .map(|p| {
                    let pc = r * Vector3::new(p[0], p[1], p[2]) + t;
                    let q = projection_jacobian::pixel_from_cam(&a, &pc).unwrap();
                    [q[0] + noise * rng.random_range(-1.0..1.0), q[1] + noise * rng.random_range(-1.0..1.0)]
                })
                .collect();
            ws.push(board.clone());
            ps.push(px);
        }
        (ws, ps, a)
    }

    fn run(ws: &[Vec<[f64; 3]>], ps: &[Vec<[f64; 2]>], opts: &PlanarOptions) -> Result<Calibration> {
        let w: Vec<&[[f64; 3]]> = ws.iter().map(|v| v.as_slice()).collect();
        let p: Vec<&[[f64; 2]]> = ps.iter().map(|v| v.as_slice()).collect();
        calibrate_planar(&w, &p, [640, 480], opts, None)
    }

    #[test]
    fn exact_views_recover_every_parameter() {
        let (ws, ps, a) = synthetic(0.0, 1);
        let c = run(&ws, &ps, &PlanarOptions::default()).unwrap();
        let i = c.intrinsics;
        // Exact data: the optimum is the truth; the stopping rule leaves ~1e-9 px of residual.
        assert!((i.fx - a[0]).abs() < 1e-6 && (i.fy - a[1]).abs() < 1e-6, "{i:?}");
        assert!((i.cx - a[2]).abs() < 1e-6 && (i.cy - a[3]).abs() < 1e-6);
        for k in 0..4 {
            assert!((c.distortion[k] - a[5 + k]).abs() < 1e-8, "{:?}", c.distortion);
        }
        assert!(c.quality.rms < 1e-6);
    }

    #[test]
    fn fixed_parameters_stay_fixed() {
        let (ws, ps, _) = synthetic(0.1, 2);
        let opts = PlanarOptions { fix_aspect_ratio: true, fix_principal_point: true, fix_tangential: true, ..Default::default() };
        let c = run(&ws, &ps, &opts).unwrap();
        assert_eq!(c.intrinsics.fx, c.intrinsics.fy);
        assert_eq!([c.intrinsics.cx, c.intrinsics.cy], [319.5, 239.5]);
        assert_eq!([c.distortion[2], c.distortion[3], c.distortion[4]], [0.0; 3]);
        assert_eq!(c.intrinsic_std[2], 0.0);
        assert_eq!(c.intrinsic_std[0], c.intrinsic_std[1]);
    }

    #[test]
    fn bad_input_is_named() {
        let (ws, mut ps, _) = synthetic(0.0, 3);
        ps[1].pop();
        assert!(matches!(run(&ws, &ps, &PlanarOptions::default()), Err(Error::InvalidArgument { .. })));
        let (mut ws, ps, _) = synthetic(0.0, 3);
        ws[0][3][2] = 1.0;
        assert!(matches!(run(&ws, &ps, &PlanarOptions::default()), Err(Error::InvalidArgument { .. })));
    }

    #[test]
    fn std_matches_spread_over_noise() {
        // 0.3 px uniform noise; the returned std of fx should match the spread over seeds.
        let mut fx = Vec::new();
        let mut std = 0.0;
        for seed in 0..30 {
            let (ws, ps, _) = synthetic(0.3, 100 + seed);
            let c = run(&ws, &ps, &PlanarOptions::default()).unwrap();
            fx.push(c.intrinsics.fx);
            std += c.intrinsic_std[0] / 30.0;
        }
        let m = fx.iter().sum::<f64>() / 30.0;
        let s = (fx.iter().map(|f| (f - m).powi(2)).sum::<f64>() / 29.0).sqrt();
        // Sample std over 30 seeds is within about +-35% of the true std at 95% (chi-square, 29 dof).
        assert!(s / std > 0.6 && s / std < 1.5, "spread {s} vs returned {std}");
    }
}
