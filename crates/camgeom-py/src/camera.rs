//! Bindings for the camera area: Intrinsics, Distortion, PinholeCamera, ChapterCamera.

use crate::convert::Int;
use crate::convert::{
    array1, array2, frame_is_world, map_points, matrix3, matrix_out, vector, vector3, vector_of_len, Points, PointsValid,
};
use crate::errors::{invalid, IntoPy};
use camgeom::camera::CameraKind;
use camgeom::camera::{ChapterCamera, PinholeCamera};
use camgeom::distortion::{BrownConrady, ChapterRadial, Distortion};
use camgeom::intrinsics::Intrinsics;
use camgeom::pose::checked_pose;
use camgeom::pose::Rigid3;
use camgeom::rotation::{matrix_from_rvec, rvec_from_matrix};
use nalgebra::Vector3;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Pinhole intrinsics in pixels: u = fx x + skew y + cx, v = fy y + cy for normalised camera
/// coordinates (x, y) = (X/Z, Y/Z); pixel (0, 0) is the centre of the top-left pixel.
/// ``Intrinsics(fx, fy, cx, cy, *, skew=0.0)``; see also ``from_physical`` and ``from_matrix``.
#[pyclass(name = "Intrinsics", module = "camgeom._camgeom", frozen)]
#[derive(Clone, Copy)]
pub struct PyIntrinsics(pub Intrinsics);

#[pymethods]
impl PyIntrinsics {
    #[new]
    #[pyo3(signature = (fx, fy, cx, cy, *, skew = 0.0))]
    fn new(py: Python<'_>, fx: f64, fy: f64, cx: f64, cy: f64, skew: f64) -> PyResult<Self> {
        Ok(PyIntrinsics(Intrinsics::new(fx, fy, cx, cy, skew).py_err(py)?))
    }

    /// The chapter's physical parameters: focal length ``f_mm``, pixel size ``sx_mm`` x ``sy_mm``
    /// (mm per pixel), image centre (``ox``, ``oy``) in pixels; fx = f / sx, fy = f / sy (Eq. 19).
    #[staticmethod]
    fn from_physical(py: Python<'_>, f_mm: f64, sx_mm: f64, sy_mm: f64, ox: f64, oy: f64) -> PyResult<Self> {
        Ok(PyIntrinsics(Intrinsics::from_physical(f_mm, sx_mm, sy_mm, ox, oy).py_err(py)?))
    }

    /// From K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]] (3x3); a singular, mirrored or
    /// non-upper-triangular K raises InvalidArgumentError.
    #[staticmethod]
    #[allow(non_snake_case)]
    fn from_matrix(py: Python<'_>, K: &Bound<'_, PyAny>) -> PyResult<Self> {
        let k = matrix3(K, "K")?;
        Ok(PyIntrinsics(Intrinsics::from_k(&k, "K").py_err(py)?))
    }

    #[getter]
    fn fx(&self) -> f64 {
        self.0.fx
    }
    #[getter]
    fn fy(&self) -> f64 {
        self.0.fy
    }
    #[getter]
    fn cx(&self) -> f64 {
        self.0.cx
    }
    #[getter]
    fn cy(&self) -> f64 {
        self.0.cy
    }
    #[getter]
    fn skew(&self) -> f64 {
        self.0.skew
    }

    /// K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]], a new (3, 3) array.
    #[getter]
    #[allow(non_snake_case)]
    fn K<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_out(py, &self.0.k())
    }

    /// K^-1, a new (3, 3) array.
    #[getter]
    #[allow(non_snake_case)]
    fn K_inv<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_out(py, &self.0.k_inv())
    }

    /// The chapter's M_int (Eq. 23): [[-fx, -skew, cx], [0, -fy, cy], [0, 0, 1]] = K diag(-1, -1, 1).
    #[getter]
    fn chapter_m_int<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_out(py, &self.0.chapter_m_int())
    }

    /// (horizontal, vertical) field of view in radians of a ``width`` x ``height`` image,
    /// measured between the outer edges of the border pixels (edges at -0.5 and width - 0.5).
    fn field_of_view(&self, py: Python<'_>, width: Int<i64>, height: Int<i64>) -> PyResult<(f64, f64)> {
        let width = width.0;
        let height = height.0;
        if width <= 0 || height <= 0 {
            return Err(invalid(py, "image_size", format!("expected a positive width and height, got {width} x {height}")));
        }
        self.0.field_of_view(width as usize, height as usize).py_err(py)
    }

    /// Pixels (N, 2) from normalised camera coordinates (N, 2) (no distortion).
    fn pixel_from_normalized<'py>(&self, py: Python<'py>, points: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let p = Points::<2>::extract(points, "points")?;
        let k = self.0;
        let s = p.as_slice();
        let out = py.detach(|| k.pixels_from_normalized(s, "points")).py_err(py)?;
        array2(py, out)
    }

    /// Normalised camera coordinates (N, 2) from pixels (N, 2) (no distortion).
    fn normalized_from_pixel<'py>(&self, py: Python<'py>, pixels: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let p = Points::<2>::extract(pixels, "pixels")?;
        let k = self.0;
        let s = p.as_slice();
        let out = py.detach(|| k.normalized_from_pixels(s, "pixels")).py_err(py)?;
        array2(py, out)
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<PyIntrinsics>().map(|o| o.get().0 == self.0).unwrap_or(false)
    }

    fn __hash__(&self) -> u64 {
        let v = [self.0.fx, self.0.fy, self.0.cx, self.0.cy, self.0.skew];
        v.iter().fold(1469598103934665603u64, |h, x| (h ^ x.to_bits()).wrapping_mul(1099511628211))
    }

    fn __repr__(&self) -> String {
        let k = &self.0;
        format!("Intrinsics(fx={:?}, fy={:?}, cx={:?}, cy={:?}, skew={:?})", k.fx, k.fy, k.cx, k.cy, k.skew)
    }
}

/// A lens model in normalised camera coordinates. Two models, going in opposite directions:
/// ``Distortion.brown_conrady(coefficients)``: OpenCV's model, (k1, k2, p1, p2[, k3[, k4, k5, k6]])
/// (4, 5 or 8 values), closed form from IDEAL to DISTORTED; ``Distortion.chapter_radial(k1, k2)``:
/// the chapter's Eq. 4, x = x_d (1 + k1 r^2 + k2 r^4), closed form from DISTORTED to IDEAL.
/// The other direction is solved by Newton's method to full float64 precision; points where it
/// does not converge are NaN with False in the returned mask. ``Distortion.none()``: ideal lens.
#[pyclass(name = "Distortion", module = "camgeom._camgeom", frozen)]
#[derive(Clone, Copy)]
pub struct PyDistortion(pub Distortion);

#[pymethods]
impl PyDistortion {
    /// An ideal lens.
    #[staticmethod]
    fn none() -> Self {
        PyDistortion(Distortion::None)
    }

    /// OpenCV's Brown-Conrady model from 4, 5 or 8 coefficients in OpenCV's order.
    #[staticmethod]
    fn brown_conrady(py: Python<'_>, coefficients: &Bound<'_, PyAny>) -> PyResult<Self> {
        let c = vector_of_len(coefficients, "coefficients", &[4, 5, 8, 12, 14])?;
        Ok(PyDistortion(Distortion::BrownConrady(BrownConrady::from_opencv(&c).py_err(py)?)))
    }

    /// The chapter's radial model (Eq. 4) in normalised coordinates (distorted -> ideal).
    #[staticmethod]
    fn chapter_radial(py: Python<'_>, k1: f64, k2: f64) -> PyResult<Self> {
        Ok(PyDistortion(Distortion::ChapterRadial(ChapterRadial::new(k1, k2).py_err(py)?)))
    }

    /// "none", "brown_conrady" or "chapter_radial".
    #[getter]
    fn model(&self) -> &'static str {
        match self.0 {
            Distortion::None => "none",
            Distortion::BrownConrady(_) => "brown_conrady",
            Distortion::ChapterRadial(_) => "chapter_radial",
        }
    }

    /// The direction the model computes in closed form: "ideal_to_distorted" (Brown-Conrady,
    /// none) or "distorted_to_ideal" (the chapter's Eq. 4).
    #[getter]
    fn closed_form_direction(&self) -> &'static str {
        match self.0 {
            Distortion::ChapterRadial(_) => "distorted_to_ideal",
            _ => "ideal_to_distorted",
        }
    }

    /// The coefficients: Brown-Conrady's 4, 5 or 8 in OpenCV's order, (k1, k2) for the chapter's
    /// model, empty for none. A new array.
    #[getter]
    fn coefficients<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, coefficients(&self.0))
    }

    /// Distorted normalised coordinates (N, 2) from ideal ones (N, 2); returns (points, converged).
    fn distorted_from_ideal<'py>(&self, points: &Bound<'py, PyAny>) -> PyResult<PointsValid<'py>> {
        let d = self.0;
        map_points(points, "points", |s, name| d.distort_points(s, name))
    }

    /// Ideal normalised coordinates (N, 2) from distorted ones (N, 2); returns (points, converged).
    fn ideal_from_distorted<'py>(&self, points: &Bound<'py, PyAny>) -> PyResult<PointsValid<'py>> {
        let d = self.0;
        map_points(points, "points", |s, name| d.undistort_points(s, name))
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<PyDistortion>().map(|o| o.get().0 == self.0).unwrap_or(false)
    }

    fn __hash__(&self) -> u64 {
        coefficients(&self.0).iter().fold(self.model().len() as u64, |h, x| (h ^ x.to_bits()).wrapping_mul(1099511628211))
    }

    fn __repr__(&self) -> String {
        match self.0 {
            Distortion::None => "Distortion.none()".into(),
            Distortion::BrownConrady(m) => format!("Distortion.brown_conrady({:?})", m.opencv_coefficients()),
            Distortion::ChapterRadial(m) => format!("Distortion.chapter_radial(k1={:?}, k2={:?})", m.k1(), m.k2()),
        }
    }
}

fn coefficients(d: &Distortion) -> Vec<f64> {
    match d {
        Distortion::None => vec![],
        Distortion::BrownConrady(m) => m.opencv_coefficients(),
        Distortion::ChapterRadial(m) => vec![m.k1(), m.k2()],
    }
}

/// `distortion=`: a Distortion, None, or 4/5/8 Brown-Conrady coefficients.
fn distortion_arg(d: Option<&Bound<'_, PyAny>>) -> PyResult<Distortion> {
    match d {
        None => Ok(Distortion::None),
        Some(obj) if obj.is_none() => Ok(Distortion::None),
        Some(obj) => {
            if let Ok(d) = obj.cast::<PyDistortion>() {
                return Ok(d.get().0);
            }
            let c = vector_of_len(obj, "distortion", &[4, 5, 8, 12, 14])?;
            BrownConrady::from_opencv(&c).map(Distortion::BrownConrady).py_err(obj.py())
        }
    }
}

/// The pose from keyword arguments: R or rvec (not both), T or tvec (not both); identity and
/// zero by default; or `cam_from_world`, a Rigid3. R must be a rotation.
pub(crate) fn pose_arg<'py>(
    py: Python<'py>,
    cam_from_world: Option<&Bound<'py, PyAny>>,
    r: Option<&Bound<'py, PyAny>>,
    t: Option<&Bound<'py, PyAny>>,
    rvec: Option<&Bound<'py, PyAny>>,
    tvec: Option<&Bound<'py, PyAny>>,
) -> PyResult<Rigid3> {
    fn given<'py>(o: Option<&Bound<'py, PyAny>>) -> Option<Bound<'py, PyAny>> {
        o.filter(|v| !v.is_none()).cloned()
    }
    let (r, t, rvec, tvec) = (given(r), given(t), given(rvec), given(tvec));
    if let Some(pose) = given(cam_from_world) {
        if r.is_some() || t.is_some() || rvec.is_some() || tvec.is_some() {
            return Err(invalid(py, "cam_from_world", "expected either cam_from_world or R/rvec and T/tvec, got both"));
        }
        let (pr, pt) = match (pose.getattr("R"), pose.getattr("T")) {
            (Ok(pr), Ok(pt)) => (pr, pt),
            _ => return Err(invalid(py, "cam_from_world", "expected a Rigid3 (an object with R and T)")),
        };
        return checked_pose(matrix3(&pr, "cam_from_world.R")?, vector3(&pt, "cam_from_world.T")?, "cam_from_world.R").py_err(py);
    }
    if r.is_some() && rvec.is_some() {
        return Err(invalid(py, "rvec", "expected either R or rvec, got both"));
    }
    if t.is_some() && tvec.is_some() {
        return Err(invalid(py, "tvec", "expected either T or tvec, got both"));
    }
    let (rot, rname) = match (r, rvec) {
        (Some(r), _) => (matrix3(&r, "R")?, "R"),
        (None, Some(v)) => {
            let v = vector(&v, "rvec", 3)?;
            (matrix_from_rvec(&[v[0], v[1], v[2]]), "rvec")
        }
        (None, None) => (nalgebra::Matrix3::identity(), "R"),
    };
    let trans = match (t, tvec) {
        (Some(t), _) => vector3(&t, "T")?,
        (None, Some(t)) => vector3(&t, "tvec")?,
        (None, None) => Vector3::zeros(),
    };
    checked_pose(rot, trans, rname).py_err(py)
}

/// The pose as the geometry area's Rigid3.
pub(crate) fn rigid3_out<'py>(py: Python<'py>, pose: &Rigid3) -> PyResult<Bound<'py, PyAny>> {
    let r = matrix_out(py, &pose.r)?;
    let t = vec3_out(py, &pose.t);
    py.import("camgeom._camgeom")?.getattr("Rigid3")?.call1((r, t))
}

pub(crate) fn vec3_out<'py>(py: Python<'py>, v: &Vector3<f64>) -> Bound<'py, PyArray1<f64>> {
    array1(py, vec![v.x, v.y, v.z])
}

/// A pinhole camera in the standard convention (OpenCV, COLMAP): p_cam = R p_world + T
/// (``cam_from_world``), camera frame X right, Y down, Z forward; normalised (X/Z, Y/Z), then the
/// lens ``distortion``, then ``intrinsics``; pixel (0, 0) is the centre of the top-left pixel.
/// ``PinholeCamera(intrinsics, *, distortion=None, cam_from_world=None, R=None, T=None, rvec=None,
/// tvec=None)``: ``distortion`` is a Distortion or 4/5/8 OpenCV coefficients; the pose is a
/// Rigid3 ``cam_from_world``, or R (3x3 rotation) or rvec (OpenCV's rotation vector) with T or
/// tvec (3,); identity and zero by default.
#[pyclass(name = "PinholeCamera", module = "camgeom._camgeom", frozen)]
#[derive(Clone)]
pub struct PyPinholeCamera(pub PinholeCamera);

#[pymethods]
impl PyPinholeCamera {
    #[new]
    #[pyo3(signature = (intrinsics, *, distortion = None, cam_from_world = None, R = None, T = None, rvec = None, tvec = None))]
    #[allow(non_snake_case, clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        intrinsics: PyRef<'_, PyIntrinsics>,
        distortion: Option<&Bound<'_, PyAny>>,
        cam_from_world: Option<&Bound<'_, PyAny>>,
        R: Option<&Bound<'_, PyAny>>,
        T: Option<&Bound<'_, PyAny>>,
        rvec: Option<&Bound<'_, PyAny>>,
        tvec: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let d = distortion_arg(distortion)?;
        let pose = pose_arg(py, cam_from_world, R, T, rvec, tvec)?;
        Ok(PyPinholeCamera(PinholeCamera::new(intrinsics.0, d, pose)))
    }

    #[getter]
    fn intrinsics(&self) -> PyIntrinsics {
        PyIntrinsics(self.0.intrinsics)
    }
    #[getter]
    fn distortion(&self) -> PyDistortion {
        PyDistortion(self.0.distortion)
    }
    /// The pose p_cam = R p_world + T as a Rigid3.
    #[getter]
    fn cam_from_world<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        rigid3_out(py, &self.0.cam_from_world)
    }
    /// R of cam_from_world, a new (3, 3) array.
    #[getter]
    #[allow(non_snake_case)]
    fn R<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_out(py, &self.0.cam_from_world.r)
    }
    /// T of cam_from_world (the world origin in the camera frame), a new (3,) array.
    #[getter]
    #[allow(non_snake_case)]
    fn T<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3_out(py, &self.0.cam_from_world.t)
    }
    /// R as OpenCV's rotation vector (3,).
    #[getter]
    fn rvec<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, rvec_from_matrix(&self.0.cam_from_world.r).to_vec())
    }
    /// The camera centre in world coordinates, -R^T T (3,).
    #[getter]
    fn center<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, self.0.center().to_vec())
    }
    /// P = K [R | T] (3, 4), ignoring distortion.
    #[getter]
    fn projection_matrix<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_out(py, &self.0.projection_matrix())
    }

    /// Project world points (N, 3) to pixels (N, 2). Returns (pixels, valid): points at or
    /// behind the camera (Z_cam <= 0) are NaN with valid False.
    fn project<'py>(&self, points_world: &Bound<'py, PyAny>) -> PyResult<PointsValid<'py>> {
        let c = self.0;
        map_points(points_world, "points_world", |s, name| c.project(s, name))
    }

    /// Project camera-frame points (N, 3) to pixels (N, 2); returns (pixels, valid) as ``project``.
    fn project_camera_points<'py>(&self, points_cam: &Bound<'py, PyAny>) -> PyResult<PointsValid<'py>> {
        let c = self.0;
        map_points(points_cam, "points_cam", |s, name| c.project_camera_points(s, name))
    }

    /// Rays through pixels (N, 2), undistorted first, as (rays (N, 3), valid). frame="camera":
    /// (x, y, 1) in the camera frame (the point at depth Z is Z * ray); frame="world":
    /// R^T (x, y, 1), starting at ``center``. Pixels whose undistortion does not converge are NaN
    /// with valid False.
    #[pyo3(signature = (pixels, *, frame = "camera"))]
    fn rays<'py>(&self, py: Python<'py>, pixels: &Bound<'py, PyAny>, frame: &str) -> PyResult<PointsValid<'py>> {
        let world = frame_is_world(py, frame)?;
        let c = self.0;
        map_points(pixels, "pixels", |s, name| if world { c.rays_world(s, name) } else { c.rays_camera(s, name) })
    }

    /// The same camera in the chapter's convention (R = D R', T = D T', D = diag(-1, -1, 1)).
    /// A chapter_radial lens needs ``pixel_size_mm`` (sx, sy) to be expressed in mm; a
    /// Brown-Conrady lens has no chapter form (InvalidArgumentError).
    #[pyo3(signature = (*, pixel_size_mm = None))]
    fn to_chapter(&self, py: Python<'_>, pixel_size_mm: Option<&Bound<'_, PyAny>>) -> PyResult<PyChapterCamera> {
        let s = pixel_size_opt(pixel_size_mm)?;
        Ok(PyChapterCamera(self.0.to_chapter(s).py_err(py)?))
    }

    /// The (3, 4) matrix K [R | T], pixel ~ M (X_w, 1), as for the other camera kinds. A camera
    /// with a lens model is not a matrix camera (projection is not linear in homogeneous
    /// coordinates): InvalidArgumentError, as for ``matrix`` of any kind without one. Use
    /// ``projection_matrix`` for K [R | T] that ignores the lens.
    fn matrix<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        match CameraKind::matrix3x4(&self.0) {
            Some(m) => matrix_out(py, &m),
            None => Err(invalid(
                py,
                "camera",
                format!(
                    "a pinhole camera with a {} lens is not a matrix camera (projection is not linear in homogeneous \
                     coordinates); use projection_matrix for K [R | T] ignoring the lens, or project()",
                    PyDistortion(self.0.distortion).model()
                ),
            )),
        }
    }

    /// The parameters by name, in order: fx, fy, cx, cy, skew (pixels), rx, ry, rz (rotation
    /// vector, radians), tx, ty, tz (world units), then the lens coefficients (k1, k2, p1, p2[,
    /// k3[, k4, k5, k6]] for Brown-Conrady; k1, k2 for the chapter's model, normalised units).
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, value) in CameraKind::parameters(&self.0) {
            d.set_item(name, value)?;
        }
        Ok(d)
    }

    /// The Camera (of the one model list) that projects exactly as this one: PINHOLE, OPENCV,
    /// OPENCV5, FULL_OPENCV, OPENCV12 or OPENCV14 by the number of Brown-Conrady coefficients,
    /// CHAPTER_RADIAL for the chapter's model; skew and pose kept.
    fn to_camera(&self) -> crate::central::PyCamera {
        crate::central::PyCamera(camgeom::camera::Camera::from(&self.0))
    }

    /// "pinhole".
    #[getter]
    fn kind(&self) -> &'static str {
        CameraKind::kind(&self.0)
    }

    fn __repr__(&self) -> String {
        let c = &self.0;
        format!(
            "PinholeCamera({}, distortion={}, rvec={:?}, T={:?})",
            PyIntrinsics(c.intrinsics).__repr__(),
            PyDistortion(c.distortion).__repr__(),
            rvec_from_matrix(&c.cam_from_world.r),
            [c.cam_from_world.t.x, c.cam_from_world.t.y, c.cam_from_world.t.z]
        )
    }
}

fn pixel_size_opt(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<[f64; 2]>> {
    match obj {
        Some(o) if !o.is_none() => {
            let v = vector(o, "pixel_size_mm", 2)?;
            Ok(Some([v[0], v[1]]))
        }
        _ => Ok(None),
    }
}

/// The chapter's camera exactly: p = R p_w + T; ideal physical image point f (X/Z, Y/Z) in mm;
/// pixels x_im = o_x - x / s_x, y_im = o_y - y / s_y (Eq. 3), i.e. M_int = [[-fx, 0, ox],
/// [0, -fy, oy], [0, 0, 1]] (Eq. 23); optionally the lens of Eq. 4 in mm (distorted -> ideal).
/// ``ChapterCamera(intrinsics, *, cam_from_world=None, R=None, T=None, radial=None,
/// pixel_size_mm=None)`` (the pose a Rigid3, or R and T): ``radial``
/// is (k1, k2) in mm^-2, mm^-4 and then needs ``pixel_size_mm`` (sx, sy) with fx sx = fy sy.
/// It gives the same pixels as ``to_standard()`` (R' = D R, T' = D T, D = diag(-1, -1, 1)).
#[pyclass(name = "ChapterCamera", module = "camgeom._camgeom", frozen)]
#[derive(Clone)]
pub struct PyChapterCamera(pub ChapterCamera);

fn radial_opt(py: Python<'_>, obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<ChapterRadial>> {
    match obj {
        Some(o) if !o.is_none() => {
            let v = vector(o, "radial", 2)?;
            Ok(Some(ChapterRadial::new(v[0], v[1]).py_err(py)?))
        }
        _ => Ok(None),
    }
}

#[pymethods]
impl PyChapterCamera {
    #[new]
    #[pyo3(signature = (intrinsics, *, cam_from_world = None, R = None, T = None, radial = None, pixel_size_mm = None))]
    #[allow(non_snake_case)]
    fn new(
        py: Python<'_>,
        intrinsics: PyRef<'_, PyIntrinsics>,
        cam_from_world: Option<&Bound<'_, PyAny>>,
        R: Option<&Bound<'_, PyAny>>,
        T: Option<&Bound<'_, PyAny>>,
        radial: Option<&Bound<'_, PyAny>>,
        pixel_size_mm: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let pose = pose_arg(py, cam_from_world, R, T, None, None)?;
        let cam = ChapterCamera::new(intrinsics.0, pose);
        match (radial_opt(py, radial)?, pixel_size_opt(pixel_size_mm)?) {
            (None, None) => Ok(PyChapterCamera(cam)),
            (None, Some(s)) => Ok(PyChapterCamera(cam.with_pixel_size(s).py_err(py)?)),
            (Some(m), Some(s)) => Ok(PyChapterCamera(cam.with_radial(m, s).py_err(py)?)),
            (Some(_), None) => Err(invalid(py, "pixel_size_mm", "expected the pixel size (sx, sy) in mm with radial=, got none")),
        }
    }

    /// From the chapter's physical parameters: f in mm, pixel size (sx, sy) in mm, image centre
    /// (ox, oy) in pixels, optional radial (k1, k2) of Eq. 4 in mm^-2, mm^-4, and the pose R, T.
    #[staticmethod]
    #[pyo3(signature = (f_mm, pixel_size_mm, center_px, *, R = None, T = None, radial = None))]
    #[allow(non_snake_case)]
    fn from_physical(
        py: Python<'_>,
        f_mm: f64,
        pixel_size_mm: &Bound<'_, PyAny>,
        center_px: &Bound<'_, PyAny>,
        R: Option<&Bound<'_, PyAny>>,
        T: Option<&Bound<'_, PyAny>>,
        radial: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let s = vector(pixel_size_mm, "pixel_size_mm", 2)?;
        let c = vector(center_px, "center_px", 2)?;
        let pose = pose_arg(py, None, R, T, None, None)?;
        let m = radial_opt(py, radial)?;
        Ok(PyChapterCamera(ChapterCamera::from_physical(f_mm, [s[0], s[1]], [c[0], c[1]], m, pose).py_err(py)?))
    }

    #[getter]
    fn intrinsics(&self) -> PyIntrinsics {
        PyIntrinsics(self.0.intrinsics)
    }
    /// The chapter's pose p = R p_w + T (Eq. 5) as a Rigid3.
    #[getter]
    fn cam_from_world<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        rigid3_out(py, &self.0.cam_from_world)
    }
    /// The chapter's R (3, 3).
    #[getter]
    #[allow(non_snake_case)]
    fn R<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_out(py, &self.0.cam_from_world.r)
    }
    /// The chapter's T (3,).
    #[getter]
    #[allow(non_snake_case)]
    fn T<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3_out(py, &self.0.cam_from_world.t)
    }
    /// Eq. 4's (k1, k2) in mm^-2, mm^-4, or None for an ideal lens.
    #[getter]
    fn radial(&self) -> Option<(f64, f64)> {
        self.0.radial.map(|m| (m.k1(), m.k2()))
    }
    /// Pixel size (sx, sy) in mm, when known (from_physical, or given); else None.
    #[getter]
    fn pixel_size_mm(&self) -> Option<(f64, f64)> {
        self.0.pixel_size_mm.map(|s| (s[0], s[1]))
    }
    /// f = fx sx in mm, when the pixel size is known; else None.
    #[getter]
    fn focal_length_mm(&self) -> Option<f64> {
        self.0.focal_length_mm()
    }
    /// M_int (Eq. 23), (3, 3).
    #[getter]
    #[allow(non_snake_case)]
    fn M_int<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_out(py, &self.0.intrinsics.chapter_m_int())
    }
    /// M_ext = [R | T] (Eq. 22), (3, 4).
    #[getter]
    #[allow(non_snake_case)]
    fn M_ext<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_out(py, &self.0.cam_from_world.matrix3x4())
    }
    /// M = M_int M_ext (Eq. 21), (3, 4), ignoring the lens.
    #[getter]
    fn projection_matrix<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_out(py, &self.0.projection_matrix())
    }

    /// Project world points (N, 3) to pixels (N, 2) the chapter's way. Returns (pixels, valid):
    /// points at or behind the camera, or where Eq. 4 cannot be inverted, are NaN with valid False.
    fn project<'py>(&self, points_world: &Bound<'py, PyAny>) -> PyResult<PointsValid<'py>> {
        let c = self.0;
        map_points(points_world, "points_world", |s, name| c.project(s, name))
    }

    /// The standard PinholeCamera giving the same pixels (R' = D R, T' = D T; Eq. 4 moved to
    /// normalised coordinates as a chapter_radial Distortion with k1 f^2, k2 f^4).
    fn to_standard(&self) -> PyPinholeCamera {
        PyPinholeCamera(self.0.to_standard())
    }

    fn __repr__(&self) -> String {
        let c = &self.0;
        let radial = c.radial.map(|m| format!(", radial=({:?}, {:?})", m.k1(), m.k2())).unwrap_or_default();
        let size = c.pixel_size_mm.map(|s| format!(", pixel_size_mm=({:?}, {:?})", s[0], s[1])).unwrap_or_default();
        let lens = radial + &size;
        format!(
            "ChapterCamera({}, R={:?}, T={:?}{lens})",
            PyIntrinsics(c.intrinsics).__repr__(),
            c.cam_from_world.r.transpose().as_slice().chunks(3).map(|r| r.to_vec()).collect::<Vec<_>>(),
            [c.cam_from_world.t.x, c.cam_from_world.t.y, c.cam_from_world.t.z]
        )
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyIntrinsics>()?;
    m.add_class::<PyDistortion>()?;
    m.add_class::<PyPinholeCamera>()?;
    m.add_class::<PyChapterCamera>()?;
    Ok(())
}
