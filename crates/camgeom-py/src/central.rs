//! Bindings for the camera of the crate: `Camera` (any model of the one list) and the list
//! itself.

use crate::camera::{pose_arg, rigid3_out, vec3_out, PyIntrinsics};
use crate::convert::{array1, frame_is_world, map_points, matrix_out, vector_any, PointsValid};
use crate::errors::{invalid, IntoPy};
use camgeom::camera::{Camera, CameraModel};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A camera argument as the crate's one camera: a Camera, or a PinholeCamera (the Camera of the
/// one list it stands for, `PinholeCamera::camera`); `None` for any other object.
pub(crate) fn as_camera(obj: &Bound<'_, PyAny>) -> Option<Camera> {
    if let Ok(c) = obj.cast::<PyCamera>() {
        return Some(c.get().0);
    }
    obj.cast::<crate::camera::PyPinholeCamera>().ok().map(|p| p.get().0.camera())
}

/// [`as_camera`], required: InvalidArgumentError naming `arg` for any other object.
pub(crate) fn camera_arg(obj: &Bound<'_, PyAny>, arg: &str) -> PyResult<Camera> {
    as_camera(obj).ok_or_else(|| {
        let got = obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into());
        invalid(obj.py(), arg, format!("expected a Camera or a PinholeCamera, got {got}"))
    })
}

pub(crate) fn model_arg(py: Python<'_>, model: &str) -> PyResult<CameraModel> {
    CameraModel::from_name(model).py_err(py)
}

/// A camera of any model: COLMAP's list (SIMPLE_PINHOLE ... EQUIRECTANGULAR, with COLMAP's names
/// and parameter order), OpenCV's 5-, 12- and 14-coefficient models (OPENCV5, OPENCV12, OPENCV14),
/// UCM, DOUBLE_SPHERE, the chapter's radial model (CHAPTER_RADIAL), LONLAT and CYLINDRICAL.
/// ``Camera(model, params, *, cam_from_world=None, R=None, T=None, rvec=None, tvec=None, skew=0.0)``.
///
/// Frames: p_cam = R p_world + T (``cam_from_world``); camera frame X right, Y down, Z forward.
/// Pixels: (0, 0) is the centre of the top-left pixel (COLMAP's (0.5, 0.5): convert with
/// ``camgeom.camera_io``'s pixel-convention functions). ``params`` are in the model's order
/// (``Camera.param_names(model)``), principal point in camgeom's convention.
#[pyclass(name = "Camera", module = "camgeom._camgeom", frozen)]
#[derive(Clone)]
pub struct PyCamera(pub Camera);

#[pymethods]
impl PyCamera {
    #[new]
    #[pyo3(signature = (model, params, *, cam_from_world = None, R = None, T = None, rvec = None, tvec = None, skew = 0.0))]
    #[allow(non_snake_case, clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        model: &str,
        params: &Bound<'_, PyAny>,
        cam_from_world: Option<&Bound<'_, PyAny>>,
        R: Option<&Bound<'_, PyAny>>,
        T: Option<&Bound<'_, PyAny>>,
        rvec: Option<&Bound<'_, PyAny>>,
        tvec: Option<&Bound<'_, PyAny>>,
        skew: f64,
    ) -> PyResult<Self> {
        let m = model_arg(py, model)?;
        let p = vector_any(params, "params")?;
        let pose = pose_arg(py, cam_from_world, R, T, rvec, tvec)?;
        let cam = Camera::new(m, &p).and_then(|c| c.with_skew(skew)).py_err(py)?;
        Ok(PyCamera(cam.with_pose(pose)))
    }

    /// The parameter names of a model, in order (e.g. ["fx", "fy", "cx", "cy", "k1", ...]).
    #[staticmethod]
    fn param_names(py: Python<'_>, model: &str) -> PyResult<Vec<&'static str>> {
        Ok(model_arg(py, model)?.param_names())
    }

    /// Every model name, in the order of the one list.
    #[staticmethod]
    fn models() -> Vec<&'static str> {
        CameraModel::ALL.iter().map(|m| m.name()).collect()
    }

    /// The names of the models COLMAP has (those cameras.txt and cameras.bin hold), in the order
    /// of the one list (COLMAP's model ids 0, 1, ...).
    #[staticmethod]
    fn colmap_models() -> Vec<&'static str> {
        CameraModel::ALL.iter().filter(|m| m.is_colmap()).map(|m| m.name()).collect()
    }

    /// The same camera with another pose (Rigid3 ``cam_from_world``, or R/rvec and T/tvec).
    #[pyo3(signature = (*, cam_from_world = None, R = None, T = None, rvec = None, tvec = None))]
    #[allow(non_snake_case)]
    fn with_pose(
        &self,
        py: Python<'_>,
        cam_from_world: Option<&Bound<'_, PyAny>>,
        R: Option<&Bound<'_, PyAny>>,
        T: Option<&Bound<'_, PyAny>>,
        rvec: Option<&Bound<'_, PyAny>>,
        tvec: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        Ok(PyCamera(self.0.with_pose(pose_arg(py, cam_from_world, R, T, rvec, tvec)?)))
    }

    /// This camera as a camera of ``model``, every pixel unchanged (same lens, pixel map and pose),
    /// or InvalidArgumentError naming the parameter that model cannot hold (no approximation).
    fn to_model(&self, py: Python<'_>, model: &str) -> PyResult<Self> {
        let m = model_arg(py, model)?;
        Ok(PyCamera(self.0.to_model(m).py_err(py)?))
    }

    /// The camera whose pixels are this camera's plus (dx, dy): the principal point moves (+0.5
    /// takes camgeom's / OpenCV's pixels to COLMAP's, +1 to MATLAB's). An EQUIRECTANGULAR camera
    /// becomes its LONLAT equivalent first (its pixel map is fixed by the image size).
    fn with_pixel_offset(&self, py: Python<'_>, dx: f64, dy: f64) -> PyResult<Self> {
        Ok(PyCamera(self.0.with_pixel_offset(dx, dy).py_err(py)?))
    }

    /// The model's name.
    #[getter]
    fn model(&self) -> &'static str {
        self.0.model().name()
    }

    /// COLMAP's CameraModelId for COLMAP's models, 100 and up for camgeom's own.
    #[getter]
    fn model_id(&self) -> i32 {
        self.0.model().id()
    }

    /// The parameters in the model's order, a new (n,) array.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, self.0.params())
    }

    /// The parameters by name, then the pose (rx, ry, rz, tx, ty, tz) and skew if not zero.
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (n, v) in self.0.named_parameters() {
            d.set_item(n, v)?;
        }
        Ok(d)
    }

    /// The pixel map (fx, fy, cx, cy, skew) as Intrinsics.
    #[getter]
    fn intrinsics(&self) -> PyIntrinsics {
        PyIntrinsics(*self.0.intrinsics())
    }

    /// K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]] of the pixel map, (3, 3).
    #[getter]
    #[allow(non_snake_case)]
    fn K<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_out(py, &self.0.intrinsics().k())
    }

    /// The lens's name ("pinhole", "brown_conrady", "kannala_brandt", ...).
    #[getter]
    fn lens(&self) -> &'static str {
        self.0.lens().kind().name()
    }

    /// The largest angle from the optical axis (radians) of a ray the lens images.
    #[getter]
    fn max_angle(&self) -> f64 {
        self.0.lens().max_angle()
    }

    /// The pose p_cam = R p_world + T as a Rigid3.
    #[getter]
    fn cam_from_world<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        rigid3_out(py, &self.0.cam_from_world)
    }

    /// R of cam_from_world, (3, 3).
    #[getter]
    #[allow(non_snake_case)]
    fn R<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_out(py, &self.0.cam_from_world.r)
    }

    /// T of cam_from_world, (3,).
    #[getter]
    #[allow(non_snake_case)]
    fn T<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3_out(py, &self.0.cam_from_world.t)
    }

    /// The camera centre in world coordinates, -R^T T (3,).
    #[getter]
    fn center<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, self.0.center().to_vec())
    }

    /// Pixels (N, 2) of camera-frame points (N, 3), and valid (N,): False (pixel NaN) outside the
    /// lens's valid domain (behind a perspective camera, past the model's fold).
    fn pixel_from_cam<'py>(&self, points_cam: &Bound<'py, PyAny>) -> PyResult<PointsValid<'py>> {
        let c = self.0;
        map_points(points_cam, "points_cam", |s, name| c.pixel_from_cam(s, name))
    }

    /// Unit rays (N, 3) in the camera frame through pixels (N, 2), and valid (N,): False (ray
    /// NaN) where the lens has no inverse (outside its image, past the fold).
    fn ray_from_pixel<'py>(&self, pixels: &Bound<'py, PyAny>) -> PyResult<PointsValid<'py>> {
        let c = self.0;
        map_points(pixels, "pixels", |s, name| c.ray_from_pixel(s, name))
    }

    /// Pixels (N, 2) of world points (N, 3) through cam_from_world, and valid (N,).
    fn project<'py>(&self, points_world: &Bound<'py, PyAny>) -> PyResult<PointsValid<'py>> {
        let c = self.0;
        map_points(points_world, "points_world", |s, name| c.project(s, name))
    }

    /// Unit rays (N, 3) through pixels (N, 2): frame="camera" (as ray_from_pixel) or "world"
    /// (R^T times them, starting at ``center``); and valid (N,).
    #[pyo3(signature = (pixels, *, frame = "camera"))]
    fn rays<'py>(&self, py: Python<'py>, pixels: &Bound<'py, PyAny>, frame: &str) -> PyResult<PointsValid<'py>> {
        let world = frame_is_world(py, frame)?;
        let c = self.0;
        map_points(pixels, "pixels", |s, name| if world { c.rays_world(s, name) } else { c.ray_from_pixel(s, name) })
    }

    /// P = K [R | T] (3, 4): the projection matrix of a pinhole model; for other models the
    /// matrix of the pinhole with the same pixel map (the lens left out).
    #[getter]
    fn projection_matrix<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_out(py, &self.0.projection_matrix())
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<PyCamera>().map(|o| o.get().0 == self.0).unwrap_or(false)
    }

    fn __hash__(&self) -> u64 {
        self.0.params().iter().fold(self.0.model().id() as u64, |h, x| (h ^ x.to_bits()).wrapping_mul(1099511628211))
    }

    fn __repr__(&self) -> String {
        let c = &self.0;
        let t = c.cam_from_world.t;
        format!(
            "Camera({:?}, params={:?}, rvec={:?}, T={:?}{})",
            c.model().name(),
            c.params(),
            c.cam_from_world.rvec(),
            [t.x, t.y, t.z],
            if c.intrinsics().skew != 0.0 { format!(", skew={:?}", c.intrinsics().skew) } else { String::new() }
        )
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyCamera>()?;
    Ok(())
}
