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

pub mod camera_jacobian;
pub mod dlt;
pub mod pnp;
pub mod refine;
pub mod uncertainty;
pub mod zhang;

pub use camera_jacobian::{Layout, POSE_NAMES};
pub use uncertainty::FitQuality;

use crate::camera::{Camera, CameraModel};
use crate::error::{check_finite_points, Error, Result};
use crate::optim::LmOptions;
use crate::pose::Rigid3;
use camera_jacobian::PoseVector;
use nalgebra::{DMatrix, Matrix3, Vector3};
use refine::{FreeIntrinsics, View};

/// What planar calibration estimates and what it holds fixed.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarOptions {
    /// The camera model to fit (OpenCV's 5-coefficient model, Bouguet's, by default).
    pub model: CameraModel,
    /// Hold fx = fy (square pixels; one-focal models always have it).
    pub fix_aspect_ratio: bool,
    /// Hold the principal point at the image centre ((w - 1) / 2, (h - 1) / 2).
    pub fix_principal_point: bool,
    /// Hold the skew at 0.
    pub fix_skew: bool,
    /// Lens coefficients held at their starting values, by the model's names; `None` for the
    /// model's default: k3 for OPENCV5 (as Bouguet's toolbox: k3 is rarely determined by a board),
    /// nothing for the others.
    pub fixed: Option<Vec<String>>,
    /// The Levenberg-Marquardt iterations and stopping rule.
    pub lm: LmOptions,
    /// A corner is an outlier when its residual is longer than this many robust standard
    /// deviations (for Gaussian errors, P(|r| > 5 sigma) = exp(-12.5) = 4e-6 per corner).
    pub corner_outlier_sigmas: f64,
    /// A view is an outlier when its RMS is more than this times the median per-view RMS.
    pub view_outlier_ratio: f64,
    /// Drop the outlier views and corners and refit, until none is flagged (at most
    /// `max_rejection_rounds` refits).
    pub reject_outliers: bool,
    /// Refits at most, with `reject_outliers`.
    pub max_rejection_rounds: usize,
}

impl Default for PlanarOptions {
    fn default() -> Self {
        PlanarOptions {
            model: CameraModel::OpenCv5,
            fix_aspect_ratio: false,
            fix_principal_point: false,
            fix_skew: true,
            fixed: None,
            // Lenses of 8 to 14 coefficients crawl along nearly flat valleys to the exact optimum
            // (thin prism and tilt terms on Bouguet's views need 80 to 150 iterations), each
            // iteration costs a millisecond: room for them.
            lm: LmOptions { max_iterations: 500, ..LmOptions::default() },
            corner_outlier_sigmas: 5.0,
            view_outlier_ratio: 2.0,
            reject_outliers: false,
            max_rejection_rounds: 3,
        }
    }
}

impl PlanarOptions {
    /// The lens coefficients held fixed ([`Self::fixed`] or the model's default), checked
    /// against the model's names.
    pub fn fixed_coefficients(&self) -> Result<Vec<String>> {
        let names = self.model.coefficient_names();
        let list = match &self.fixed {
            Some(v) => v.clone(),
            None if self.model == CameraModel::OpenCv5 => vec!["k3".to_string()],
            None => Vec::new(),
        };
        if let Some(bad) = list.iter().find(|n| !names.contains(&n.as_str())) {
            return Err(Error::invalid(
                "fixed",
                format!("expected coefficient names of {} ({}), got {bad:?}", self.model.name(), names.join(", ")),
            ));
        }
        Ok(list)
    }

    /// Whether c_x, c_y are held at the image centre: by `fix_principal_point`, or because a shift
    /// of one is exactly a turn of the camera for the model's lens (the longitude of a lon-lat or
    /// cylindrical image), which no set of views can tell from the poses.
    pub fn holds_principal_point(&self) -> [bool; 2] {
        let turn = self.model.lens_kind().shift_is_turn();
        [self.fix_principal_point || turn[0], self.fix_principal_point || turn[1]]
    }

    /// Every intrinsic parameter held fixed, by name, in the layout's order.
    pub fn fixed_names(&self) -> Result<Vec<&'static str>> {
        let layout = Layout::new(self.model)?;
        let coefs = self.fixed_coefficients()?;
        Ok(layout
            .names()
            .into_iter()
            .enumerate()
            .filter(|(i, n)| {
                let map = *i < layout.n_map;
                (map && self.fix_aspect_ratio && layout.n_map == 4 && *n == "fy")
                    || (map && self.holds_principal_point()[usize::from(*n == "cy")] && (*n == "cx" || *n == "cy"))
                    || (*i == layout.skew() && self.fix_skew)
                    || (*i > layout.skew() && coefs.iter().any(|c| c == n))
            })
            .map(|(_, n)| n)
            .collect())
    }
}

/// A calibration: the camera, its parameters' uncertainties and the quality of the fit.
#[derive(Debug, Clone)]
pub struct Calibration {
    /// The calibrated camera (pose the identity): projects, undistorts and saves directly.
    pub camera: Camera,
    /// Names of the intrinsic parameters: the model's pixel map, "skew", its coefficients.
    pub names: Vec<&'static str>,
    /// Their values, in the order of `names`.
    pub values: Vec<f64>,
    /// The names held fixed.
    pub fixed: Vec<&'static str>,
    /// One `cam_from_board` (`cam_from_world`) pose per view used.
    pub cam_from_board: Vec<Rigid3>,
    /// The same poses as rotation vectors (radians)...
    pub rvecs: Vec<[f64; 3]>,
    /// ... and translations (board units).
    pub tvecs: Vec<[f64; 3]>,
    /// One standard deviation of each intrinsic parameter, in the order of `names` (0 for a
    /// fixed parameter; fy's equals fx's when the aspect ratio is fixed).
    pub std: Vec<f64>,
    /// One standard deviation of each pose parameter, in the order of [`POSE_NAMES`].
    pub pose_std: Vec<[f64; 6]>,
    /// Covariance sigma^2 (J^T J)^-1 of the intrinsic parameters (order of `names`).
    pub covariance: DMatrix<f64>,
    /// observed - predicted pixels, per view and corner (NaN for a rejected view's corners
    /// that do not project).
    pub residuals: Vec<Vec<[f64; 2]>>,
    pub quality: FitQuality,
    /// Per view: used in the final fit (false: rejected as an outlier view).
    pub views_used: Vec<bool>,
    /// Per view and corner: used in the final fit.
    pub corners_used: Vec<Vec<bool>>,
    /// Levenberg-Marquardt iterations used (all refits together).
    pub iterations: usize,
    /// Intrinsic parameters the views do not tell apart (their values are not meaningful, though
    /// the camera projects the views' field well; hold some with `fixed`): empty normally.
    pub undetermined: Vec<&'static str>,
}

/// The free intrinsic parameters (directions in the layout's space).
fn free_intrinsics(layout: &Layout, fixed: &[&str]) -> FreeIntrinsics {
    let n = layout.len();
    let names = layout.names();
    let unit = |i: usize| -> Vec<f64> { (0..n).map(|k| if k == i { 1.0 } else { 0.0 }).collect() };
    let tied = fixed.contains(&"fy");
    let mut directions = Vec::new();
    for (i, name) in names.iter().enumerate() {
        if *name == "fx" && tied {
            // fx = fy: one direction moving both
            directions.push((0..n).map(|k| if k < 2 { 1.0 } else { 0.0 }).collect());
        } else if !fixed.contains(name) {
            directions.push(unit(i));
        }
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

/// The starting camera and poses: Zhang's closed form on the pixels for a perspective lens; for a
/// wide one (fisheye, unified models), the pixels lifted by an equidistant lens whose focal length
/// is searched (principal point at the image centre), Zhang's homographies on the lifted points
/// giving the poses. The lens starts at its model's defaults (the plain perspective or
/// equidistant lens, or near it).
fn start(
    board: &[Vec<[f64; 2]>],
    pixels: &[&[[f64; 2]]],
    image_size: [usize; 2],
    layout: &Layout,
    opts: &PlanarOptions,
) -> Result<(Vec<f64>, Vec<PoseVector>)> {
    let centre = [(image_size[0] as f64 - 1.0) / 2.0, (image_size[1] as f64 - 1.0) / 2.0];
    let scale = image_size[0].max(image_size[1]) as f64 / 2.0;
    let model = layout.model;
    let defaults = model.lens_kind().defaults();
    let coefs: Vec<f64> = model.slots().iter().map(|s| defaults[*s]).collect();
    let pose_of = |k: &Matrix3<f64>, h: &Matrix3<f64>| -> Result<PoseVector> {
        let (r, t) = zhang::pose_from_homography(k, h)?;
        let rv = crate::rotation::rvec_from_matrix(&r);
        Ok([rv[0], rv[1], rv[2], t.x, t.y, t.z])
    };
    let (fx, fy, cx, cy, skew, poses) = if model.lens_kind().wide() {
        let (f, hs) = wide::equidistant_start(board, pixels, centre, scale)?;
        let poses = hs.iter().map(|h| pose_of(&Matrix3::identity(), h)).collect::<Result<Vec<_>>>()?;
        (f, f, centre[0], centre[1], 0.0, poses)
    } else {
        let hs: Vec<Matrix3<f64>> =
            board.iter().zip(pixels).enumerate().map(|(v, (w, p))| zhang::view_homography(v, w, p)).collect::<Result<_>>()?;
        let cf = zhang::ClosedFormOptions {
            fix_skew: opts.fix_skew,
            fix_aspect_ratio: opts.fix_aspect_ratio || layout.n_map == 3,
            principal_point: opts.fix_principal_point.then_some(centre),
        };
        let mut k = zhang::intrinsics_from_homographies(&hs, cf, centre, scale)?;
        if opts.fix_skew {
            k[(0, 1)] = 0.0;
        }
        if opts.fix_aspect_ratio || layout.n_map == 3 {
            let f = 0.5 * (k[(0, 0)] + k[(1, 1)]);
            k[(0, 0)] = f;
            k[(1, 1)] = f;
        }
        if opts.fix_principal_point {
            k[(0, 2)] = centre[0];
            k[(1, 2)] = centre[1];
        }
        let poses = hs.iter().map(|h| pose_of(&k, h)).collect::<Result<Vec<_>>>()?;
        (k[(0, 0)], k[(1, 1)], k[(0, 2)], k[(1, 2)], k[(0, 1)], poses)
    };
    let held = opts.holds_principal_point();
    let (cx, cy) = (if held[0] { centre[0] } else { cx }, if held[1] { centre[1] } else { cy });
    let mut a = if layout.n_map == 3 { vec![0.5 * (fx + fy), cx, cy] } else { vec![fx, fy, cx, cy] };
    a.push(if opts.fix_skew { 0.0 } else { skew });
    a.extend(coefs);
    Ok((a, poses))
}

mod wide;

/// Calibrate a camera of `opts.model` from views of a planar board.
///
/// `board_points[v]` are the board points of view v in the board frame, with Z = 0 (any unit;
/// translations come out in it); `image_points[v]` their observed pixels ((0, 0) = centre of the
/// top-left pixel). `image_size` = (width, height) in pixels. `progress(iteration, rms)` is called
/// after each accepted Levenberg-Marquardt step and stops the calibration by returning false.
///
/// With `opts.reject_outliers` the views and corners flagged as outliers are dropped and the
/// camera refitted from the current estimate, until none is flagged or `max_rejection_rounds`
/// refits are done; the result says which were used.
///
/// Errors: `InvalidArgument` for mismatched or non-finite input, a board with Z != 0, a model
/// without a focal length or unknown fixed names; `NotEnoughPoints` below 4 points per view or when
/// parameters outnumber residuals; `Degenerate` when the views cannot determine the parameters
/// (collinear points, boards all parallel to the sensor); `NotConverged` when `opts.lm.max_iterations`
/// is reached.
pub fn calibrate_planar(
    board_points: &[&[[f64; 3]]],
    image_points: &[&[[f64; 2]]],
    image_size: [usize; 2],
    opts: &PlanarOptions,
    mut progress: Option<&mut dyn FnMut(usize, f64) -> bool>,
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
    let layout = Layout::new(opts.model)?;
    let fixed = opts.fixed_names()?;
    // Each view's homography gives two constraints on (fx, fy, cx, cy, skew) (Zhang, section 3.1).
    let one_focal = opts.fix_aspect_ratio || layout.n_map == 3;
    let linear_unknowns = 2 - usize::from(one_focal) + 2 * usize::from(!opts.fix_principal_point) + usize::from(!opts.fix_skew);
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
    let plane: Vec<Vec<[f64; 2]>> = board_points.iter().map(|w| w.iter().map(|q| [q[0], q[1]]).collect()).collect();
    let (mut a, mut poses) = start(&plane, image_points, image_size, &layout, opts)?;
    let free = free_intrinsics(&layout, &fixed);
    let n_views = board_points.len();
    let mut views_used = vec![true; n_views];
    let mut corners_used: Vec<Vec<bool>> = board_points.iter().map(|w| vec![true; w.len()]).collect();
    let mut iterations = 0;
    let mut round = 0;
    loop {
        // the views and corners in use
        let (mut ws, mut ps, mut idx) = (Vec::new(), Vec::new(), Vec::new());
        for v in 0..n_views {
            if !views_used[v] {
                continue;
            }
            let (w, p): (Vec<[f64; 3]>, Vec<[f64; 2]>) =
                board_points[v].iter().zip(image_points[v]).zip(&corners_used[v]).filter(|(_, u)| **u).map(|((w, p), _)| (*w, *p)).unzip();
            ws.push(w);
            ps.push(p);
            idx.push(v);
        }
        let views: Vec<View> = ws.iter().zip(&ps).map(|(w, p)| View { world: w, pixels: p }).collect();
        let p0: Vec<PoseVector> = idx.iter().map(|v| poses[*v]).collect();
        let cb: Option<&mut dyn FnMut(usize, f64) -> bool> = match progress.as_mut() {
            Some(p) => Some(&mut **p),
            None => None,
        };
        let fit = refine::refine(&views, &layout, &free, a.clone(), p0, false, &opts.lm, cb)?;
        iterations += fit.iterations;
        a = fit.intrinsics.clone();
        for (k, v) in idx.iter().enumerate() {
            poses[*v] = fit.poses[k];
        }
        let quality = uncertainty::fit_quality(&fit.residuals, fit.n_params, opts.corner_outlier_sigmas, opts.view_outlier_ratio);
        let flagged = quality.view_outliers.iter().any(|b| *b) || quality.corner_outliers.iter().flatten().any(|b| *b);
        if opts.reject_outliers && flagged && round < opts.max_rejection_rounds && idx.len() > views_needed {
            round += 1;
            // corners first: one wild corner lifts its view's RMS, and the view is fine without it
            let corners_flagged = quality.corner_outliers.iter().flatten().any(|b| *b);
            for (k, v) in idx.iter().enumerate() {
                if !corners_flagged && quality.view_outliers[k] {
                    views_used[*v] = false;
                    continue;
                }
                for (u, out) in corners_used[*v].iter_mut().filter(|u| **u).zip(&quality.corner_outliers[k]) {
                    if *out {
                        *u = false;
                    }
                }
            }
            continue;
        }
        let camera = layout.camera(&a).map_err(|_| Error::degenerate("the refinement reached parameters outside the model's domain"))?;
        let s2 = quality.sigma * quality.sigma;
        let std: Vec<f64> = fit.intrinsic_cov.diagonal().iter().map(|d| quality.sigma * d.max(0.0).sqrt()).collect();
        let used: Vec<&PoseVector> = idx.iter().map(|v| &poses[*v]).collect();
        return Ok(Calibration {
            camera,
            names: layout.names(),
            values: a,
            fixed,
            cam_from_board: used
                .iter()
                .map(|p| Rigid3::new(crate::rotation::matrix_from_rvec(&[p[0], p[1], p[2]]), Vector3::new(p[3], p[4], p[5])))
                .collect(),
            rvecs: used.iter().map(|p| [p[0], p[1], p[2]]).collect(),
            tvecs: used.iter().map(|p| [p[3], p[4], p[5]]).collect(),
            std,
            pose_std: fit.pose_cov.iter().map(|c| std::array::from_fn(|i| quality.sigma * c[(i, i)].max(0.0).sqrt())).collect(),
            covariance: fit.intrinsic_cov * s2,
            residuals: fit.residuals,
            undetermined: fit.undetermined,
            quality,
            views_used,
            corners_used,
            iterations,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::matrix_from_rvec;
    use rand::{Rng, SeedableRng};

    /// Views of a 9 x 7 board of 30 mm squares seen by `cam`, pixels with uniform noise.
    fn views_of(cam: &Camera, noise: f64, seed: u64, depth: f64) -> (Vec<Vec<[f64; 3]>>, Vec<Vec<[f64; 2]>>) {
        let board: Vec<[f64; 3]> = (0..9).flat_map(|i| (0..7).map(move |j| [i as f64 * 30.0, j as f64 * 30.0, 0.0])).collect();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let (mut ws, mut ps) = (Vec::new(), Vec::new());
        for v in 0..8 {
            let rv = [0.4 * ((v % 3) as f64 - 1.0) + 0.05, 0.35 * ((v % 4) as f64 - 1.5), 0.1 * v as f64];
            let r = matrix_from_rvec(&rv);
            let t = Vector3::new(-120.0, -90.0, depth + 20.0 * v as f64);
            let px: Vec<[f64; 2]> = board
                .iter()
                .map(|p| {
                    let pc = r * Vector3::new(p[0], p[1], p[2]) + t;
                    let q = cam.pixel_of(&[pc.x, pc.y, pc.z]).unwrap();
                    [q[0] + noise * rng.random_range(-1.0..1.0), q[1] + noise * rng.random_range(-1.0..1.0)]
                })
                .collect();
            ws.push(board.clone());
            ps.push(px);
        }
        (ws, ps)
    }

    fn truth() -> Camera {
        Camera::new(CameraModel::OpenCv5, &[660.0, 655.0, 310.0, 236.0, -0.25, 0.12, 0.0008, -0.0004, 0.0]).unwrap()
    }

    fn run(ws: &[Vec<[f64; 3]>], ps: &[Vec<[f64; 2]>], opts: &PlanarOptions) -> Result<Calibration> {
        let w: Vec<&[[f64; 3]]> = ws.iter().map(|v| v.as_slice()).collect();
        let p: Vec<&[[f64; 2]]> = ps.iter().map(|v| v.as_slice()).collect();
        calibrate_planar(&w, &p, [640, 480], opts, None)
    }

    #[test]
    fn exact_views_recover_every_parameter() {
        let (ws, ps) = views_of(&truth(), 0.0, 1, 650.0);
        let c = run(&ws, &ps, &PlanarOptions::default()).unwrap();
        let (got, want) = (c.camera.params(), truth().params());
        // Exact data: the optimum is the truth; the stopping rule leaves ~1e-9 px of residual.
        for (g, w) in got.iter().zip(&want).take(4) {
            assert!((g - w).abs() < 1e-6, "{got:?}");
        }
        for (g, w) in got.iter().zip(&want).skip(4) {
            assert!((g - w).abs() < 1e-8, "{got:?}");
        }
        assert!(c.quality.rms < 1e-6);
        assert_eq!(c.names, vec!["fx", "fy", "cx", "cy", "skew", "k1", "k2", "p1", "p2", "k3"]);
    }

    #[test]
    fn fixed_parameters_stay_fixed() {
        let (ws, ps) = views_of(&truth(), 0.1, 2, 650.0);
        let opts = PlanarOptions {
            fix_aspect_ratio: true,
            fix_principal_point: true,
            fixed: Some(vec!["p1".into(), "p2".into(), "k3".into()]),
            ..Default::default()
        };
        let c = run(&ws, &ps, &opts).unwrap();
        let p = c.camera.params();
        assert_eq!(p[0], p[1]);
        assert_eq!([p[2], p[3]], [319.5, 239.5]);
        assert_eq!([p[6], p[7], p[8]], [0.0; 3]);
        assert_eq!(c.std[2], 0.0);
        assert_eq!(c.std[0], c.std[1]);
        assert_eq!(c.fixed, vec!["fy", "cx", "cy", "skew", "p1", "p2", "k3"]);
        let bad = PlanarOptions { fixed: Some(vec!["k9".into()]), ..Default::default() };
        assert!(matches!(run(&ws, &ps, &bad), Err(Error::InvalidArgument { .. })));
    }

    #[test]
    fn bad_input_is_named() {
        let (ws, mut ps) = views_of(&truth(), 0.0, 3, 650.0);
        ps[1].pop();
        assert!(matches!(run(&ws, &ps, &PlanarOptions::default()), Err(Error::InvalidArgument { .. })));
        let (mut ws, ps) = views_of(&truth(), 0.0, 3, 650.0);
        ws[0][3][2] = 1.0;
        assert!(matches!(run(&ws, &ps, &PlanarOptions::default()), Err(Error::InvalidArgument { .. })));
        let eq = PlanarOptions { model: CameraModel::Equirectangular, ..Default::default() };
        assert!(matches!(run(&ws, &ps, &eq), Err(Error::InvalidArgument { .. })));
    }

    #[test]
    fn std_matches_spread_over_noise() {
        // 0.3 px uniform noise; the returned std of fx should match the spread over seeds.
        let mut fx = Vec::new();
        let mut std = 0.0;
        for seed in 0..30 {
            let (ws, ps) = views_of(&truth(), 0.3, 100 + seed, 650.0);
            let c = run(&ws, &ps, &PlanarOptions::default()).unwrap();
            fx.push(c.camera.params()[0]);
            std += c.std[0] / 30.0;
        }
        let m = fx.iter().sum::<f64>() / 30.0;
        let s = (fx.iter().map(|f| (f - m).powi(2)).sum::<f64>() / 29.0).sqrt();
        // Sample std over 30 seeds is within about +-35% of the true std at 95% (chi-square, 29 dof).
        assert!(s / std > 0.6 && s / std < 1.5, "spread {s} vs returned {std}");
    }

    #[test]
    fn every_calibratable_model_recovers_its_exact_camera() {
        for model in CameraModel::ALL {
            if model.pixel_map() == crate::camera::PixelMap::Size {
                continue;
            }
            // a board 40 degrees across does not tell the rational model's denominator from its
            // numerator, nor a sensor tilt from the pose: those are held (at zero) there
            let names = model.coefficient_names();
            let fixed: Vec<String> = ["k4", "k5", "k6", "tau_x", "tau_y"]
                .iter()
                .filter(|n| names.contains(n) && names.contains(&"k6"))
                .map(|n| n.to_string())
                .collect();
            let mut p = crate::camera::central::tests::example(*model).params();
            let n_map = model.pixel_map().len();
            for (i, name) in names.iter().enumerate() {
                if fixed.iter().any(|f| f == name) {
                    p[n_map + i] = 0.0;
                }
            }
            let cam = Camera::new(*model, &p).unwrap();
            // wide lenses: a closer board, so the views reach far off the axis
            let depth = if model.lens_kind().wide() { 260.0 } else { 650.0 };
            let (ws, ps) = views_of(&cam, 0.0, 5, depth);
            // lon-lat and cylindrical images hold the coordinate of the principal point that is a
            // turn of the camera by themselves (at the image centre, the truth here)
            let opts = PlanarOptions { model: *model, fixed: Some(fixed), ..Default::default() };
            let c = run(&ws, &ps, &opts).unwrap_or_else(|e| panic!("{model:?}: {e}"));
            // exact data: the fit reaches the data to rounding, whatever the model
            assert!(c.quality.rms < 1e-6, "{model:?}: rms {}", c.quality.rms);
        }
    }

    #[test]
    fn map_projections_hold_the_principal_point_coordinate_that_is_a_turn() {
        for (model, held) in [(CameraModel::LonLat, "cx"), (CameraModel::Cylindrical, "cx"), (CameraModel::LatLon, "cy")] {
            let mut p = crate::camera::central::tests::example(model).params();
            // the truth 7 px off the centre along the held axis: a turn of every pose absorbs it
            p[if held == "cx" { 2 } else { 3 }] += 7.0;
            let cam = Camera::new(model, &p).unwrap();
            let (ws, ps) = views_of(&cam, 0.0, 5, 260.0);
            let c = run(&ws, &ps, &PlanarOptions { model, ..Default::default() }).unwrap_or_else(|e| panic!("{model:?}: {e}"));
            let other = if held == "cx" { "cy" } else { "cx" };
            assert!(c.fixed.contains(&held) && !c.fixed.contains(&other), "{model:?}: {:?}", c.fixed);
            // exact data: the gauge is exact, so the fit still reaches the data to rounding
            assert!(c.quality.rms < 1e-6, "{model:?}: rms {}", c.quality.rms);
            let i = if held == "cx" { 2 } else { 3 };
            assert_eq!(c.camera.params()[i], [319.5, 239.5][i - 2]);
        }
    }

    #[test]
    fn parameters_the_views_do_not_determine_are_named() {
        // a board 40 degrees across, every one of OpenCV's 14 coefficients free: the rational
        // denominator is not told from the numerator
        let mut p = vec![660.0, 655.0, 310.0, 236.0];
        p.extend([-0.25, 0.12, 0.0008, -0.0004, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let cam = Camera::new(CameraModel::OpenCv14, &p).unwrap();
        let (ws, ps) = views_of(&cam, 0.05, 3, 650.0);
        let c = run(&ws, &ps, &PlanarOptions { model: CameraModel::OpenCv14, ..Default::default() }).unwrap();
        assert!(c.undetermined.contains(&"k1") && c.undetermined.contains(&"k4"), "{:?}", c.undetermined);
        // held at zero, the rational terms leave a determined fit of the truth
        let fixed = Some(["k4", "k5", "k6", "tau_x", "tau_y"].map(String::from).to_vec());
        let c = run(&ws, &ps, &PlanarOptions { model: CameraModel::OpenCv14, fixed, ..Default::default() }).unwrap();
        assert!(c.undetermined.is_empty(), "{:?}", c.undetermined);
        // 0.05 px noise on 8 views of 63 corners: k1 within a few thousandths
        assert!((c.camera.params()[4] + 0.25).abs() < 0.01, "{:?}", c.camera.params());
    }

    #[test]
    fn outlier_views_and_corners_are_dropped_and_refitted() {
        let (ws, mut ps) = views_of(&truth(), 0.05, 7, 650.0);
        ps[3][10][0] += 6.0;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(70);
        for p in ps[5].iter_mut() {
            p[1] += rng.random_range(-1.0..1.0);
        }
        let c = run(&ws, &ps, &PlanarOptions { reject_outliers: true, ..Default::default() }).unwrap();
        assert!(!c.views_used[5] && c.views_used.iter().filter(|u| **u).count() == 7);
        assert!(!c.corners_used[3][10]);
        let p = c.camera.params();
        // 0.05 px noise on 7 views: the truth to a few hundredths of a pixel
        assert!((p[0] - 660.0).abs() < 0.2 && (p[2] - 310.0).abs() < 0.2, "{p:?}");
    }
}
