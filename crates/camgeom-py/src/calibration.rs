//! Bindings for the calibration area: planar calibration (Zhang + Levenberg-Marquardt), DLT and PnP.

use crate::central::{camera_arg, model_arg, PyCamera};
use crate::convert::Int;
use crate::convert::{array1, array2, mask1, matrix_out, Points};
use crate::errors::{invalid, IntoPy};
use camgeom::calibration::{self as core, PlanarOptions};
use camgeom::optim::LmOptions;
use camgeom::ransac::RansacOptions;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

/// A list of (N_v, D) arrays, one per view, each named `name[v]` in errors.
fn per_view<'py, const D: usize>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Vec<Points<'py, D>>> {
    let iter = obj.try_iter().map_err(|_| invalid(obj.py(), name, format!("expected a sequence of (N, {D}) arrays, one per view")))?;
    iter.enumerate().map(|(v, item)| Points::<D>::extract(&item?, &format!("{name}[{v}]"))).collect()
}

/// Calls a Python progress callable from the core (re-acquiring the GIL); remembers its error.
struct Progress {
    callback: Option<Py<PyAny>>,
    error: Option<PyErr>,
}

impl Progress {
    fn call(&mut self, iteration: usize, rms: f64) -> bool {
        let Some(cb) = &self.callback else { return true };
        Python::attach(|py| match cb.call1(py, (iteration, rms)) {
            Ok(_) => true,
            Err(e) => {
                self.error = Some(e);
                false
            }
        })
    }
}

/// The result of `calibrate_planar`: the camera, one pose per view, the standard deviation of
/// every parameter and the quality of the fit. Pixels: (0, 0) = centre of the top-left pixel.
#[pyclass(frozen, get_all, module = "camgeom._camgeom")]
pub struct PlanarCalibration {
    /// The calibrated Camera (pose the identity): projects, undistorts and saves directly.
    camera: Py<PyAny>,
    /// The camera model's name.
    model: String,
    /// Camera matrix [[fx, skew, cx], [0, fy, cy], [0, 0, 1]] of the pixel map (pixels), (3, 3).
    #[pyo3(name = "K")]
    k: Py<PyAny>,
    /// The model's lens coefficients in its order (for OPENCV5: k1, k2, p1, p2, k3, OpenCV's).
    dist: Py<PyAny>,
    /// cam_from_board rotation vectors (radians), shape (V, 3): P_cam = R(rvec) P_board + tvec.
    rvecs: Py<PyAny>,
    /// cam_from_board translations (board units), shape (V, 3).
    tvecs: Py<PyAny>,
    /// cam_from_board rotation matrices R(rvec), shape (V, 3, 3).
    rotations: Py<PyAny>,
    /// One standard deviation of each intrinsic parameter by name (``parameter_names``); 0 for a
    /// fixed parameter.
    std: Py<PyAny>,
    /// One standard deviation of each pose parameter (rx, ry, rz, tx, ty, tz), shape (V, 6).
    pose_std: Py<PyAny>,
    /// Covariance sigma^2 (J^T J)^-1 of the intrinsics, in the order of `parameter_names`.
    intrinsic_covariance: Py<PyAny>,
    /// Names of the intrinsic parameters: the model's pixel map, "skew", its coefficients.
    parameter_names: Vec<String>,
    /// Names of the parameters held fixed.
    fixed: Vec<String>,
    /// RMS length of the residual vectors over all corners used (pixels), as cv2.calibrateCamera's.
    rms: f64,
    /// The same per view used, shape (V,).
    per_view_rms: Py<PyAny>,
    /// Standard deviation of the x and y residuals (pixels): Bouguet's "pixel error", shape (2,).
    pixel_error_std: Py<PyAny>,
    /// sqrt(SSE / (2N - #free parameters)): residual standard deviation per coordinate (pixels).
    sigma: f64,
    /// observed - predicted pixels, one (N_v, 2) array per view used (its corners used).
    residuals: Py<PyAny>,
    /// Per view used, a (N_v,) bool array: the corner's residual exceeds `corner_threshold`.
    corner_outliers: Py<PyAny>,
    /// Residual length (pixels) above which a corner is flagged.
    corner_threshold: f64,
    /// Views used whose RMS exceeds the outlier ratio times the median per-view RMS, shape (V,).
    view_outliers: Py<PyAny>,
    /// Per input view: used in the final fit (False: rejected with reject_outliers).
    views_used: Py<PyAny>,
    /// Per input view, a bool array per corner: used in the final fit.
    corners_used: Py<PyAny>,
    /// Levenberg-Marquardt iterations used.
    iterations: usize,
    /// Intrinsic parameters the views do not tell apart (values not meaningful, though the camera
    /// projects the views' field well; hold some with ``fixed``): empty normally.
    undetermined: Vec<String>,
    /// (width, height) in pixels.
    image_size: (usize, usize),
}

#[pymethods]
impl PlanarCalibration {
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!(
            "PlanarCalibration(camera={}, views={}, rms={:.5} px)",
            self.camera.bind(py).repr()?,
            self.per_view_rms.bind(py).len()?,
            self.rms
        ))
    }
}

/// Calibrate a camera of any model from views of a planar board: Zhang's closed form (for wide
/// lenses, an equidistant start with a searched focal length), then Levenberg-Marquardt over the
/// model's parameters and every pose.
///
/// object_points_per_view: one (N_v, 3) array per view of board points with Z = 0 (any unit,
/// e.g. mm; translations come out in it). image_points_per_view: the matching (N_v, 2) pixels,
/// (0, 0) = centre of the top-left pixel. image_size: (width, height). model: a name of
/// ``Camera.models()`` (default OPENCV5, OpenCV's k1, k2, p1, p2, k3). fix_aspect_ratio holds
/// fx = fy; fix_principal_point holds (cx, cy) at ((w-1)/2, (h-1)/2) (LONLAT and CYLINDRICAL
/// always hold cx there, LATLON cy: a shift of it is a turn of the camera, which no views tell
/// from the poses); fix_skew holds the skew at 0; fixed: lens coefficients held at their start,
/// by the model's names (default: k3 for OPENCV5, none otherwise). max_iterations: of
/// Levenberg-Marquardt (default 500). reject_outliers: drop the outlier corners, then views, and
/// refit. Parameters the views do not tell apart are named in ``undetermined`` (and raise
/// DegenerateGeometryError, naming them, where the fit is singular).
/// progress(iteration, rms) is called after each accepted step; an exception raised by it stops
/// the calibration and is re-raised. Returns a PlanarCalibration. Raises InvalidArgumentError,
/// NotEnoughPointsError, DegenerateGeometryError or NotConvergedError.
#[pyfunction]
#[pyo3(signature = (object_points_per_view, image_points_per_view, image_size, *, model=None, fix_aspect_ratio=None,
    fix_principal_point=None, fix_skew=None, fixed=None, max_iterations=None, corner_outlier_sigmas=None,
    view_outlier_ratio=None, reject_outliers=None, progress=None))]
#[allow(clippy::too_many_arguments)]
fn calibrate_planar(
    py: Python<'_>,
    object_points_per_view: &Bound<'_, PyAny>,
    image_points_per_view: &Bound<'_, PyAny>,
    image_size: (i64, i64),
    model: Option<&str>,
    fix_aspect_ratio: Option<bool>,
    fix_principal_point: Option<bool>,
    fix_skew: Option<bool>,
    fixed: Option<Vec<String>>,
    max_iterations: Option<Int<usize>>,
    corner_outlier_sigmas: Option<f64>,
    view_outlier_ratio: Option<f64>,
    reject_outliers: Option<bool>,
    progress: Option<Py<PyAny>>,
) -> PyResult<PlanarCalibration> {
    let max_iterations = max_iterations.map(|v| v.0);
    if let Some(cb) = &progress {
        if !cb.bind(py).is_callable() {
            return Err(invalid(py, "progress", "expected a callable progress(iteration, rms) or None"));
        }
    }
    if image_size.0 <= 0 || image_size.1 <= 0 {
        return Err(invalid(py, "image_size", format!("expected (width, height) > 0, got {image_size:?}")));
    }
    let image_size = (image_size.0 as usize, image_size.1 as usize);
    let world = per_view::<3>(object_points_per_view, "object_points_per_view")?;
    let pixels = per_view::<2>(image_points_per_view, "image_points_per_view")?;
    let w: Vec<&[[f64; 3]]> = world.iter().map(|p| p.as_slice()).collect();
    let p: Vec<&[[f64; 2]]> = pixels.iter().map(|p| p.as_slice()).collect();
    let d = PlanarOptions::default();
    let opts = PlanarOptions {
        model: match model {
            Some(m) => model_arg(py, m)?,
            None => d.model,
        },
        fix_aspect_ratio: fix_aspect_ratio.unwrap_or(d.fix_aspect_ratio),
        fix_principal_point: fix_principal_point.unwrap_or(d.fix_principal_point),
        fix_skew: fix_skew.unwrap_or(d.fix_skew),
        fixed: fixed.or(d.fixed.clone()),
        lm: LmOptions { max_iterations: max_iterations.unwrap_or(d.lm.max_iterations), ..d.lm },
        corner_outlier_sigmas: corner_outlier_sigmas.unwrap_or(d.corner_outlier_sigmas),
        view_outlier_ratio: view_outlier_ratio.unwrap_or(d.view_outlier_ratio),
        reject_outliers: reject_outliers.unwrap_or(d.reject_outliers),
        max_rejection_rounds: d.max_rejection_rounds,
    };
    let has_callback = progress.is_some();
    let mut prog = Progress { callback: progress, error: None };
    let result = py.detach(|| {
        let mut cb = |i: usize, rms: f64| prog.call(i, rms);
        let cb_ref: Option<&mut dyn FnMut(usize, f64) -> bool> = if has_callback { Some(&mut cb) } else { None };
        core::calibrate_planar(&w, &p, [image_size.0, image_size.1], &opts, cb_ref)
    });
    if let Some(e) = prog.error.take() {
        return Err(e);
    }
    let c = result.py_err(py)?;
    let std = PyDict::new(py);
    for (name, s) in c.names.iter().zip(&c.std) {
        std.set_item(*name, *s)?;
    }
    let residuals = PyList::empty(py);
    for r in &c.residuals {
        residuals.append(array2(py, r.clone())?)?;
    }
    let outliers = PyList::empty(py);
    for o in &c.quality.corner_outliers {
        outliers.append(mask1(py, o.clone()))?;
    }
    let used = PyList::empty(py);
    for o in &c.corners_used {
        used.append(mask1(py, o.clone()))?;
    }
    let n = c.covariance.nrows();
    let cov = PyArray1::from_vec(py, (0..n * n).map(|i| c.covariance[(i / n, i % n)]).collect()).reshape([n, n])?;
    Ok(PlanarCalibration {
        camera: Bound::new(py, PyCamera(c.camera))?.into_any().unbind(),
        model: c.camera.model().name().to_string(),
        k: matrix_out(py, &c.camera.intrinsics().k())?.into_any().unbind(),
        dist: PyArray1::from_vec(py, c.camera.coefficients()).into_any().unbind(),
        rvecs: array2(py, c.rvecs.clone())?.into_any().unbind(),
        tvecs: array2(py, c.tvecs.clone())?.into_any().unbind(),
        rotations: PyArray1::from_vec(py, c.cam_from_board.iter().flat_map(|p| p.r.transpose().as_slice().to_vec()).collect())
            .reshape([c.cam_from_board.len(), 3, 3])?
            .into_any()
            .unbind(),
        std: std.into_any().unbind(),
        pose_std: array2(py, c.pose_std.clone())?.into_any().unbind(),
        intrinsic_covariance: cov.into_any().unbind(),
        parameter_names: c.names.iter().map(|s| s.to_string()).collect(),
        fixed: c.fixed.iter().map(|s| s.to_string()).collect(),
        rms: c.quality.rms,
        per_view_rms: array1(py, c.quality.per_view_rms.clone()).into_any().unbind(),
        pixel_error_std: PyArray1::from_slice(py, &c.quality.pixel_error_std).into_any().unbind(),
        sigma: c.quality.sigma,
        residuals: residuals.into_any().unbind(),
        corner_outliers: outliers.into_any().unbind(),
        corner_threshold: c.quality.corner_threshold,
        view_outliers: mask1(py, c.quality.view_outliers.clone()).into_any().unbind(),
        views_used: mask1(py, c.views_used.clone()).into_any().unbind(),
        corners_used: used.into_any().unbind(),
        iterations: c.iterations,
        undetermined: c.undetermined.iter().map(|s| s.to_string()).collect(),
        image_size,
    })
}

fn names_dict<'py>(py: Python<'py>, names: &[&str], values: &[f64]) -> PyResult<Py<PyAny>> {
    let d = PyDict::new(py);
    for (n, v) in names.iter().zip(values) {
        d.set_item(*n, *v)?;
    }
    Ok(d.into_any().unbind())
}

/// The linear projection matrix M (3, 4) with pixels ~ M [X, Y, Z, 1] from >= 6 non-coplanar
/// pairs (normalised DLT), scaled so that M[2, :3] has unit norm and depths are positive.
/// world_points (N, 3), image_points (N, 2) in pixels ((0, 0) = centre of the top-left pixel).
/// Raises NotEnoughPointsError below 6 pairs, DegenerateGeometryError for coplanar points.
#[pyfunction]
fn dlt_projection_matrix<'py>(
    py: Python<'py>,
    world_points: &Bound<'py, PyAny>,
    image_points: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let w = Points::<3>::extract(world_points, "world_points")?;
    let p = Points::<2>::extract(image_points, "image_points")?;
    let (ws, ps) = (w.as_slice(), p.as_slice());
    let m = py.detach(|| core::dlt::dlt_projection_matrix(ws, ps)).py_err(py)?;
    matrix_out(py, &m)
}

/// A camera calibrated from image-world pairs by calibrate_dlt.
#[pyclass(frozen, get_all, module = "camgeom._camgeom")]
pub struct DltCalibration {
    /// The linear DLT projection matrix (3, 4), before refinement.
    #[pyo3(name = "M_dlt")]
    m_dlt: Py<PyAny>,
    /// Refined camera matrix (3, 3), skew 0.
    #[pyo3(name = "K")]
    k: Py<PyAny>,
    /// Refined distortion (k1, k2, p1, p2, k3); zeros beyond the terms estimated.
    dist: Py<PyAny>,
    /// cam_from_world rotation (3, 3): P_cam = R P_world + T.
    #[pyo3(name = "R")]
    r: Py<PyAny>,
    /// cam_from_world translation (3,), world units.
    #[pyo3(name = "T")]
    t: Py<PyAny>,
    /// Rotation vector of R (3,).
    rvec: Py<PyAny>,
    /// The chapter's ten parameters by name: f_x, f_y, o_x, o_y (pixels), alpha, beta, gamma
    /// (radians, R_ch = R_alpha R_beta R_gamma), T_x, T_y, T_z, of the chapter's camera
    /// (R_ch = diag(-1, -1, 1) R, T_ch = diag(-1, -1, 1) T).
    chapter: Py<PyAny>,
    /// One standard deviation of each chapter parameter, by name.
    chapter_std: Py<PyAny>,
    /// One standard deviation of each intrinsic parameter (fx ... k3), by name; 0 if fixed.
    std: Py<PyAny>,
    /// One standard deviation of (rx, ry, rz, tx, ty, tz), shape (6,).
    pose_std: Py<PyAny>,
    /// RMS length of the residual vectors (pixels).
    rms: f64,
    /// sqrt(SSE / (2N - #parameters)) (pixels).
    sigma: f64,
    /// observed - predicted pixels (N, 2).
    residuals: Py<PyAny>,
    iterations: usize,
}

/// Calibrate a camera from >= 6 non-coplanar image-world pairs (the chapter's section 5.2):
/// normalised DLT, decomposition into the chapter's ten parameters, then Levenberg-Marquardt on
/// the reprojection error over f_x, f_y, o_x, o_y, the pose and `distortion` Brown-Conrady terms
/// (0, 2: k1 k2, 4: + p1 p2, 5: + k3), with each parameter's standard deviation.
/// world_points (N, 3) in any unit; image_points (N, 2) pixels, (0, 0) = centre of top-left pixel.
/// Raises NotEnoughPointsError below 6 pairs, DegenerateGeometryError for coplanar points.
#[pyfunction]
#[pyo3(signature = (world_points, image_points, *, distortion = Int(0), max_iterations = Int(100)))]
fn calibrate_dlt(
    py: Python<'_>,
    world_points: &Bound<'_, PyAny>,
    image_points: &Bound<'_, PyAny>,
    distortion: Int<usize>,
    max_iterations: Int<usize>,
) -> PyResult<DltCalibration> {
    let distortion = distortion.0;
    let max_iterations = max_iterations.0;
    let w = Points::<3>::extract(world_points, "world_points")?;
    let p = Points::<2>::extract(image_points, "image_points")?;
    let (ws, ps) = (w.as_slice(), p.as_slice());
    let opts = core::dlt::DltOptions { distortion_terms: distortion, max_iterations };
    let c = py.detach(|| core::dlt::calibrate_dlt(ws, ps, &opts)).py_err(py)?;
    let rv = camgeom::rotation::rvec_from_matrix(&c.cam_from_world.r);
    Ok(DltCalibration {
        m_dlt: matrix_out(py, &c.projection_dlt)?.into_any().unbind(),
        k: matrix_out(py, &c.intrinsics.k())?.into_any().unbind(),
        dist: PyArray1::from_slice(py, &c.distortion).into_any().unbind(),
        r: matrix_out(py, &c.cam_from_world.r)?.into_any().unbind(),
        t: PyArray1::from_slice(py, c.cam_from_world.t.as_slice()).into_any().unbind(),
        rvec: PyArray1::from_slice(py, &rv).into_any().unbind(),
        chapter: names_dict(py, &core::dlt::CHAPTER_NAMES, &c.chapter)?,
        chapter_std: names_dict(py, &core::dlt::CHAPTER_NAMES, &c.chapter_std)?,
        std: names_dict(py, &["fx", "fy", "cx", "cy", "skew", "k1", "k2", "p1", "p2", "k3"], &c.intrinsic_std)?,
        pose_std: PyArray1::from_slice(py, &c.pose_std).into_any().unbind(),
        rms: c.quality.rms,
        sigma: c.quality.sigma,
        residuals: array2(py, c.residuals)?.into_any().unbind(),
        iterations: c.iterations,
    })
}

/// A camera pose found by solve_pnp or solve_pnp_ransac.
#[pyclass(frozen, get_all, module = "camgeom._camgeom")]
pub struct PnpResult {
    /// cam_from_world rotation vector (3,): P_cam = R(rvec) P_world + tvec.
    rvec: Py<PyAny>,
    /// cam_from_world translation (3,), world units.
    tvec: Py<PyAny>,
    /// cam_from_world rotation matrix (3, 3).
    #[pyo3(name = "R")]
    r: Py<PyAny>,
    /// One standard deviation of (rx, ry, rz, tx, ty, tz), shape (6,).
    pose_std: Py<PyAny>,
    /// RMS length of the residual vectors over the inliers (pixels).
    rms: f64,
    /// observed - predicted pixels for every input point (N, 2).
    residuals: Py<PyAny>,
    /// Points used in the final fit, shape (N,) (all True for solve_pnp).
    inliers: Py<PyAny>,
    /// RANSAC trials made (0 for solve_pnp).
    trials: usize,
}

fn pnp_out(py: Python<'_>, r: core::pnp::Pnp) -> PyResult<PnpResult> {
    Ok(PnpResult {
        rvec: PyArray1::from_slice(py, &r.rvec).into_any().unbind(),
        tvec: PyArray1::from_slice(py, &r.tvec).into_any().unbind(),
        r: matrix_out(py, &r.cam_from_world.r)?.into_any().unbind(),
        pose_std: PyArray1::from_slice(py, &r.pose_std).into_any().unbind(),
        rms: r.rms,
        residuals: array2(py, r.residuals)?.into_any().unbind(),
        inliers: mask1(py, r.inliers).into_any().unbind(),
        trials: r.trials,
    })
}

/// The pose cam_from_world of a known camera (a Camera of any model or a PinholeCamera; its own
/// pose is not used) from
/// world_points (N, 3) and their image_points (N, 2) in pixels ((0, 0) = centre of the top-left
/// pixel): >= 4 coplanar or >= 6 non-coplanar points. Linear start (homography or DLT on the
/// pixels' rays), then Levenberg-Marquardt on the reprojection error.
#[pyfunction]
#[pyo3(signature = (world_points, image_points, camera, *, max_iterations=None))]
fn solve_pnp(
    py: Python<'_>,
    world_points: &Bound<'_, PyAny>,
    image_points: &Bound<'_, PyAny>,
    camera: &Bound<'_, PyAny>,
    max_iterations: Option<Int<usize>>,
) -> PyResult<PnpResult> {
    let max_iterations = max_iterations.map(|v| v.0);
    let w = Points::<3>::extract(world_points, "world_points")?;
    let p = Points::<2>::extract(image_points, "image_points")?;
    let (ws, ps, cam) = (w.as_slice(), p.as_slice(), camera_arg(camera, "camera")?);
    let d = LmOptions::default();
    let lm = LmOptions { max_iterations: max_iterations.unwrap_or(d.max_iterations), ..d };
    let r = py.detach(|| core::pnp::solve_pnp(ws, ps, &cam, &lm)).py_err(py)?;
    pnp_out(py, r)
}

/// solve_pnp robust to outliers: RANSAC over minimal samples (4 coplanar / 6 general points),
/// inliers within `threshold` pixels, adaptive trial count for `confidence` (at most
/// `max_trials`), seeded by `seed`; the best pose is refined on its inliers. Defaults are
/// camgeom's RANSAC defaults. Raises NoConsensusError if no pose is supported.
#[pyfunction]
#[pyo3(signature = (world_points, image_points, camera, *, threshold=None, confidence=None,
    max_trials=None, seed=None, max_iterations=None))]
#[allow(clippy::too_many_arguments)]
fn solve_pnp_ransac(
    py: Python<'_>,
    world_points: &Bound<'_, PyAny>,
    image_points: &Bound<'_, PyAny>,
    camera: &Bound<'_, PyAny>,
    threshold: Option<f64>,
    confidence: Option<f64>,
    max_trials: Option<Int<usize>>,
    seed: Option<Int<u64>>,
    max_iterations: Option<Int<usize>>,
) -> PyResult<PnpResult> {
    let max_trials = max_trials.map(|v| v.0);
    let seed = seed.map(|v| v.0);
    let max_iterations = max_iterations.map(|v| v.0);
    let w = Points::<3>::extract(world_points, "world_points")?;
    let p = Points::<2>::extract(image_points, "image_points")?;
    let (ws, ps, cam) = (w.as_slice(), p.as_slice(), camera_arg(camera, "camera")?);
    let d = RansacOptions::default();
    let opts = RansacOptions {
        threshold: threshold.unwrap_or(d.threshold),
        confidence: confidence.unwrap_or(d.confidence),
        max_iterations: max_trials.unwrap_or(d.max_iterations),
        seed: seed.unwrap_or(d.seed),
        ..d
    };
    // the sampling budget is called max_trials here, beside the refinement's max_iterations
    opts.check().map_err(|e| e.renamed("max_iterations", "max_trials")).py_err(py)?;
    let dl = LmOptions::default();
    let lm = LmOptions { max_iterations: max_iterations.unwrap_or(dl.max_iterations), ..dl };
    let r = py.detach(|| core::pnp::solve_pnp_ransac(ws, ps, &cam, &opts, &lm)).py_err(py)?;
    pnp_out(py, r)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PlanarCalibration>()?;
    m.add_function(wrap_pyfunction!(calibrate_planar, m)?)?;
    m.add_class::<DltCalibration>()?;
    m.add_function(wrap_pyfunction!(dlt_projection_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate_dlt, m)?)?;
    m.add_class::<PnpResult>()?;
    m.add_function(wrap_pyfunction!(solve_pnp, m)?)?;
    m.add_function(wrap_pyfunction!(solve_pnp_ransac, m)?)?;
    Ok(())
}
