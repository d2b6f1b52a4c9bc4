//! Bindings for the calibration area: planar calibration (Zhang + Levenberg-Marquardt), DLT and PnP.

use crate::convert::{array1, array2, mask1, matrix_out, Points};
use crate::errors::{invalid, IntoPy};
use camgeom::calibration::{self as core, PlanarOptions, INTRINSIC_NAMES};
use nalgebra::SMatrix;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

/// A list of (N_v, D) arrays, one per view, each named `name[v]` in errors.
fn per_view<'py, const D: usize>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Vec<Points<'py, D>>> {
    let iter = obj
        .try_iter()
        .map_err(|_| invalid(obj.py(), name, format!("expected a sequence of (N, {D}) arrays, one per view")))?;
    iter.enumerate()
        .map(|(v, item)| Points::<D>::extract(&item?, &format!("{name}[{v}]")))
        .collect()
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
    /// Camera matrix [[fx, skew, cx], [0, fy, cy], [0, 0, 1]] (pixels), shape (3, 3).
    #[pyo3(name = "K")]
    k: Py<PyAny>,
    /// Distortion (k1, k2, p1, p2, k3), OpenCV's order, shape (5,).
    dist: Py<PyAny>,
    /// cam_from_board rotation vectors (radians), shape (V, 3): P_cam = R(rvec) P_board + tvec.
    rvecs: Py<PyAny>,
    /// cam_from_board translations (board units), shape (V, 3).
    tvecs: Py<PyAny>,
    /// One standard deviation of each intrinsic parameter by name ("fx", "fy", "cx", "cy",
    /// "skew", "k1", "k2", "p1", "p2", "k3"); 0 for a fixed parameter.
    std: Py<PyAny>,
    /// One standard deviation of each pose parameter (rx, ry, rz, tx, ty, tz), shape (V, 6).
    pose_std: Py<PyAny>,
    /// Covariance sigma^2 (J^T J)^-1 of the intrinsics, in the order of `parameter_names`, (10, 10).
    intrinsic_covariance: Py<PyAny>,
    /// Names of the intrinsic parameters, in the order of `intrinsic_covariance`.
    parameter_names: Vec<String>,
    /// Names of the parameters held fixed.
    fixed: Vec<String>,
    /// RMS length of the residual vectors over all corners (pixels), as cv2.calibrateCamera's.
    rms: f64,
    /// The same per view, shape (V,).
    per_view_rms: Py<PyAny>,
    /// Standard deviation of the x and y residuals (pixels): Bouguet's "pixel error", shape (2,).
    pixel_error_std: Py<PyAny>,
    /// sqrt(SSE / (2N - #free parameters)): residual standard deviation per coordinate (pixels).
    sigma: f64,
    /// observed - predicted pixels, one (N_v, 2) array per view.
    residuals: Py<PyAny>,
    /// Per view, a (N_v,) bool array: the corner's residual exceeds `corner_threshold`.
    corner_outliers: Py<PyAny>,
    /// Residual length (pixels) above which a corner is flagged.
    corner_threshold: f64,
    /// Views whose RMS exceeds the outlier ratio times the median per-view RMS, shape (V,).
    view_outliers: Py<PyAny>,
    /// Levenberg-Marquardt iterations used.
    iterations: usize,
    /// (width, height) in pixels.
    image_size: (usize, usize),
}

#[pymethods]
impl PlanarCalibration {
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let k = self.k.bind(py);
        let get = |r: usize, c: usize| -> PyResult<f64> { k.get_item((r, c))?.extract() };
        Ok(format!(
            "PlanarCalibration(fx={:.5}, fy={:.5}, cx={:.5}, cy={:.5}, views={}, rms={:.5} px)",
            get(0, 0)?,
            get(1, 1)?,
            get(0, 2)?,
            get(1, 2)?,
            self.per_view_rms.bind(py).len()?,
            self.rms
        ))
    }
}

fn fixed_names(o: &PlanarOptions) -> Vec<String> {
    let mut out = Vec::new();
    if o.fix_aspect_ratio {
        out.push("fy");
    }
    if o.fix_principal_point {
        out.extend(["cx", "cy"]);
    }
    if o.fix_skew {
        out.push("skew");
    }
    if o.fix_tangential {
        out.extend(["p1", "p2"]);
    }
    if o.fix_k3 {
        out.push("k3");
    }
    out.into_iter().map(String::from).collect()
}

/// Calibrate a camera from views of a planar board: Zhang's closed form, then
/// Levenberg-Marquardt over intrinsics, distortion (k1, k2, p1, p2, k3) and every pose.
///
/// object_points_per_view: one (N_v, 3) array per view of board points with Z = 0 (any unit,
/// e.g. mm; translations come out in it). image_points_per_view: the matching (N_v, 2) pixels,
/// (0, 0) = centre of the top-left pixel. image_size: (width, height).
/// fix_aspect_ratio holds fx = fy; fix_principal_point holds (cx, cy) at ((w-1)/2, (h-1)/2);
/// fix_skew, fix_k3 and fix_tangential hold those at 0. progress(iteration, rms) is called after
/// each accepted step; an exception raised by it stops the calibration and is re-raised.
/// Returns a PlanarCalibration. Raises InvalidArgumentError, NotEnoughPointsError,
/// DegenerateGeometryError or NotConvergedError.
#[pyfunction]
#[pyo3(signature = (object_points_per_view, image_points_per_view, image_size, *, fix_aspect_ratio=false,
    fix_principal_point=false, fix_skew=true, fix_k3=true, fix_tangential=false, max_iterations=100,
    corner_outlier_sigmas=5.0, view_outlier_ratio=2.0, progress=None))]
#[allow(clippy::too_many_arguments)]
fn calibrate_planar(
    py: Python<'_>,
    object_points_per_view: &Bound<'_, PyAny>,
    image_points_per_view: &Bound<'_, PyAny>,
    image_size: (usize, usize),
    fix_aspect_ratio: bool,
    fix_principal_point: bool,
    fix_skew: bool,
    fix_k3: bool,
    fix_tangential: bool,
    max_iterations: usize,
    corner_outlier_sigmas: f64,
    view_outlier_ratio: f64,
    progress: Option<Py<PyAny>>,
) -> PyResult<PlanarCalibration> {
    if let Some(cb) = &progress {
        if !cb.bind(py).is_callable() {
            return Err(invalid(py, "progress", "expected a callable progress(iteration, rms) or None"));
        }
    }
    let world = per_view::<3>(object_points_per_view, "object_points_per_view")?;
    let pixels = per_view::<2>(image_points_per_view, "image_points_per_view")?;
    let w: Vec<&[[f64; 3]]> = world.iter().map(|p| p.as_slice()).collect();
    let p: Vec<&[[f64; 2]]> = pixels.iter().map(|p| p.as_slice()).collect();
    let opts = PlanarOptions {
        fix_aspect_ratio,
        fix_principal_point,
        fix_skew,
        fix_k3,
        fix_tangential,
        max_iterations,
        corner_outlier_sigmas,
        view_outlier_ratio,
    };
    let has_callback = progress.is_some();
    let mut prog = Progress { callback: progress, error: None };
    let result = py.detach(|| {
        let mut cb = |i: usize, rms: f64| prog.call(i, rms);
        let cb_ref: Option<&mut dyn FnMut(usize, f64) -> bool> =
            if has_callback { Some(&mut cb) } else { None };
        core::calibrate_planar(&w, &p, [image_size.0, image_size.1], &opts, cb_ref)
    });
    if let Some(e) = prog.error.take() {
        return Err(e);
    }
    let c = result.py_err(py)?;
    let std = PyDict::new(py);
    for (name, s) in INTRINSIC_NAMES.iter().zip(c.intrinsic_std) {
        std.set_item(*name, s)?;
    }
    let residuals = PyList::empty(py);
    for r in &c.residuals {
        residuals.append(array2(py, r.clone())?)?;
    }
    let outliers = PyList::empty(py);
    for o in &c.quality.corner_outliers {
        outliers.append(mask1(py, o.clone()))?;
    }
    let cov: SMatrix<f64, 10, 10> = c.intrinsic_covariance;
    Ok(PlanarCalibration {
        k: matrix_out(py, &c.intrinsics.k())?.into_any().unbind(),
        dist: PyArray1::from_slice(py, &c.distortion).into_any().unbind(),
        rvecs: array2(py, c.rvecs.clone())?.into_any().unbind(),
        tvecs: array2(py, c.tvecs.clone())?.into_any().unbind(),
        std: std.into_any().unbind(),
        pose_std: array2(py, c.pose_std.clone())?.into_any().unbind(),
        intrinsic_covariance: matrix_out(py, &cov)?.into_any().unbind(),
        parameter_names: INTRINSIC_NAMES.iter().map(|s| s.to_string()).collect(),
        fixed: fixed_names(&opts),
        rms: c.quality.rms,
        per_view_rms: array1(py, c.quality.per_view_rms.clone()).into_any().unbind(),
        pixel_error_std: PyArray1::from_slice(py, &c.quality.pixel_error_std).into_any().unbind(),
        sigma: c.quality.sigma,
        residuals: residuals.into_any().unbind(),
        corner_outliers: outliers.into_any().unbind(),
        corner_threshold: c.quality.corner_threshold,
        view_outliers: mask1(py, c.quality.view_outliers.clone()).into_any().unbind(),
        iterations: c.iterations,
        image_size,
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PlanarCalibration>()?;
    m.add_function(wrap_pyfunction!(calibrate_planar, m)?)?;
    Ok(())
}
