//! Bindings for the models area: the camera kinds (one set of method names: project, matrix,
//! parameters), the plane camera, vanishing points and lines, triangulation.
// Argument names are Python's: K, R, A as in the chapter and in OpenCV.
#![allow(non_snake_case)]

use crate::central::PyCamera;
use crate::convert::Int;
use crate::convert::{array1, array2, map_points, mask1, matrix, matrix3, matrix_out, points_valid_out, vector3, Points, PointsValid};
use crate::errors::{invalid, IntoPy};
use camgeom::camera::Camera;
use camgeom::camera::{AffineCamera, CameraKind, OrthographicCamera, ProjectiveCamera, WeakPerspectiveCamera};
use camgeom::geometry::plane::{self, PlaneFrame};
use camgeom::geometry::triangulation::{self, Triangulation, TriangulationOptions};
use camgeom::geometry::{triangulation_camera, vanishing};
use nalgebra::{Matrix2x3, Matrix3x4, Vector2, Vector3};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A camera argument: a (3, 4) projection matrix, or any object with a `matrix()` method
/// returning one (every camera class of camgeom has it).
fn camera_matrix(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Matrix3x4<f64>> {
    if !obj.hasattr("shape")? {
        if let Ok(method) = obj.getattr("matrix") {
            if method.is_callable() {
                return matrix::<3, 4>(&method.call0()?, name);
            }
        }
    }
    matrix::<3, 4>(obj, name)
}

fn project_any<'py>(cam: &dyn CameraKind, points_world: &Bound<'py, PyAny>) -> PyResult<PointsValid<'py>> {
    map_points(points_world, "points_world", |s, _| cam.project(s))
}

fn matrix_any<'py>(py: Python<'py>, cam: &dyn CameraKind) -> PyResult<Bound<'py, PyArray2<f64>>> {
    match cam.matrix3x4() {
        Some(m) => matrix_out(py, &m),
        None => Err(invalid(py, "camera", format!("a {} camera has no 3x4 matrix", cam.kind()))),
    }
}

fn parameters_any<'py>(py: Python<'py>, cam: &dyn CameraKind) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, value) in cam.parameters() {
        d.set_item(name, value)?;
    }
    Ok(d)
}

fn pose(py: Python<'_>, r: &Bound<'_, PyAny>, t: &Bound<'_, PyAny>) -> PyResult<camgeom::pose::Rigid3> {
    camgeom::pose::checked_pose(matrix3(r, "R")?, vector3(t, "T")?, "R").py_err(py)
}

fn intrinsics(py: Python<'_>, k: &Bound<'_, PyAny>) -> PyResult<camgeom::intrinsics::Intrinsics> {
    camgeom::intrinsics::Intrinsics::from_k(&matrix3(k, "K")?, "K").py_err(py)
}

/// A perspective camera given by its 3x4 projection matrix M = K [R | t] (world frame to pixels,
/// pixel (0, 0) = centre of the top-left pixel), at any non-zero scale, no distortion.
#[pyclass(name = "ProjectiveCamera", module = "camgeom", frozen)]
pub struct PyProjectiveCamera {
    inner: ProjectiveCamera,
}

#[pymethods]
impl PyProjectiveCamera {
    /// From a (3, 4) matrix whose left 3x3 block is non-singular (a finite camera centre).
    #[new]
    fn new(py: Python<'_>, matrix: &Bound<'_, PyAny>) -> PyResult<Self> {
        let m = crate::convert::matrix::<3, 4>(matrix, "matrix")?;
        Ok(PyProjectiveCamera { inner: ProjectiveCamera::from_matrix(&m).py_err(py)? })
    }

    /// M = K [R | T] from K (3, 3) and the pose cam_from_world (R (3, 3), T (3,)): P_cam = R P_world + T.
    #[staticmethod]
    fn from_intrinsics_pose(py: Python<'_>, K: &Bound<'_, PyAny>, R: &Bound<'_, PyAny>, T: &Bound<'_, PyAny>) -> PyResult<Self> {
        let k = intrinsics(py, K)?;
        let p = pose(py, R, T)?;
        Ok(PyProjectiveCamera { inner: ProjectiveCamera::checked_from_intrinsics_pose(&k, &p).py_err(py)? })
    }

    /// Pixels (N, 2) of world points (N, 3) and a bool mask (N,): False (pixel NaN) for points
    /// at or behind the camera.
    fn project<'py>(&self, points_world: &Bound<'py, PyAny>) -> PyResult<PointsValid<'py>> {
        project_any(&self.inner, points_world)
    }

    /// The (3, 4) projection matrix, as given.
    fn matrix<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_any(py, &self.inner)
    }

    /// The 12 matrix entries by name, m11 .. m34 (row, column).
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        parameters_any(py, &self.inner)
    }

    /// "projective".
    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.kind()
    }

    fn __repr__(&self) -> String {
        format!("ProjectiveCamera(matrix={:?})", self.inner.matrix().as_slice())
    }
}

/// The affine camera (chapter Eq. 26): pixel = A P_world + b, A (2, 3), b (2,); its 3x4 matrix
/// is [[A, b], [0, 0, 0, 1]] (8 independent entries).
#[pyclass(name = "AffineCamera", module = "camgeom", frozen)]
pub struct PyAffineCamera {
    inner: AffineCamera,
}

#[pymethods]
impl PyAffineCamera {
    #[new]
    fn new(py: Python<'_>, A: &Bound<'_, PyAny>, b: &Bound<'_, PyAny>) -> PyResult<Self> {
        let a: Matrix2x3<f64> = matrix::<2, 3>(A, "A")?;
        let bv = crate::convert::vector(b, "b", 2)?;
        Ok(PyAffineCamera { inner: AffineCamera::new(a, Vector2::new(bv[0], bv[1])).py_err(py)? })
    }

    /// From a (3, 4) matrix with last row (0, 0, 0, w), w != 0 (any scale).
    #[staticmethod]
    fn from_matrix(py: Python<'_>, matrix: &Bound<'_, PyAny>) -> PyResult<Self> {
        let m = crate::convert::matrix::<3, 4>(matrix, "matrix")?;
        Ok(PyAffineCamera { inner: AffineCamera::from_matrix(&m).py_err(py)? })
    }

    /// The least-squares affine camera from >= 4 pairs of world points (N, 3), not coplanar, and
    /// pixels (N, 2): minimises the sum of squared pixel residuals (exact on exact data).
    #[staticmethod]
    fn estimate(py: Python<'_>, points_world: &Bound<'_, PyAny>, pixels: &Bound<'_, PyAny>) -> PyResult<Self> {
        let w = Points::<3>::extract(points_world, "points_world")?;
        let p = Points::<2>::extract(pixels, "pixels")?;
        let (ws, ps) = (w.as_slice(), p.as_slice());
        let inner = py.detach(|| camgeom::camera::estimate_affine_camera(ws, ps)).py_err(py)?;
        Ok(PyAffineCamera { inner })
    }

    /// Pixels (N, 2) of world points (N, 3) and a mask (N,), all True (every point projects).
    fn project<'py>(&self, points_world: &Bound<'py, PyAny>) -> PyResult<PointsValid<'py>> {
        project_any(&self.inner, points_world)
    }

    /// The (3, 4) matrix [[A, b], [0, 0, 0, 1]].
    fn matrix<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_any(py, &self.inner)
    }

    /// a11, a12, a13, b1, a21, a22, a23, b2.
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        parameters_any(py, &self.inner)
    }

    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.kind()
    }

    /// A (2, 3), pixels per world unit.
    #[getter]
    fn A<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_out(py, &self.inner.a)
    }

    /// b (2,), pixels.
    #[getter]
    fn b<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, vec![self.inner.b.x, self.inner.b.y])
    }

    fn __repr__(&self) -> String {
        format!("AffineCamera(A={:?}, b={:?})", self.inner.a.transpose().as_slice(), self.inner.b.as_slice())
    }
}

/// The weak-perspective camera (chapter Eq. 2, Eq. 25): every depth replaced by z_bar.
/// u = fx X_c / z_bar + skew Y_c / z_bar + cx, v = fy Y_c / z_bar + cy, with
/// (X_c, Y_c, Z_c) = R P_world + t. Its matrix is K [[r1, tx], [r2, ty], [0, 0, 0, z_bar]].
#[pyclass(name = "WeakPerspectiveCamera", module = "camgeom", frozen)]
pub struct PyWeakPerspectiveCamera {
    inner: WeakPerspectiveCamera,
}

#[pymethods]
impl PyWeakPerspectiveCamera {
    /// From K (3, 3), the pose cam_from_world (R (3, 3), T (3,)) and the reference depth z_bar > 0.
    #[new]
    fn new(py: Python<'_>, K: &Bound<'_, PyAny>, R: &Bound<'_, PyAny>, T: &Bound<'_, PyAny>, z_bar: f64) -> PyResult<Self> {
        let inner = WeakPerspectiveCamera::new(intrinsics(py, K)?, pose(py, R, T)?, z_bar).py_err(py)?;
        Ok(PyWeakPerspectiveCamera { inner })
    }

    /// z_bar = the camera-frame depth of the centroid of points_world (N, 3).
    #[staticmethod]
    fn from_points(
        py: Python<'_>,
        K: &Bound<'_, PyAny>,
        R: &Bound<'_, PyAny>,
        T: &Bound<'_, PyAny>,
        points_world: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let (k, p) = (intrinsics(py, K)?, pose(py, R, T)?);
        let w = Points::<3>::extract(points_world, "points_world")?;
        Ok(PyWeakPerspectiveCamera { inner: WeakPerspectiveCamera::from_points(k, p, w.as_slice()).py_err(py)? })
    }

    /// The weak-perspective camera with known K (3, 3) best fitting >= 4 pairs of world points
    /// (N, 3), not coplanar, and pixels (N, 2): R, tx, ty and z_bar minimising the sum of squared
    /// pixel residuals; tz is set so that z_bar is the depth of the points' centroid.
    #[staticmethod]
    fn estimate(py: Python<'_>, K: &Bound<'_, PyAny>, points_world: &Bound<'_, PyAny>, pixels: &Bound<'_, PyAny>) -> PyResult<Self> {
        let k = intrinsics(py, K)?;
        let w = Points::<3>::extract(points_world, "points_world")?;
        let p = Points::<2>::extract(pixels, "pixels")?;
        let (ws, ps) = (w.as_slice(), p.as_slice());
        let inner = py.detach(|| camgeom::camera::estimate_weak_perspective_camera(&k, ws, ps)).py_err(py)?;
        Ok(PyWeakPerspectiveCamera { inner })
    }

    /// Pixels (N, 2) of world points (N, 3) and a mask (N,), all True (the depth is z_bar for all).
    fn project<'py>(&self, points_world: &Bound<'py, PyAny>) -> PyResult<PointsValid<'py>> {
        project_any(&self.inner, points_world)
    }

    /// The (3, 4) matrix M_wp = K [[r1, tx], [r2, ty], [0, 0, 0, z_bar]].
    fn matrix<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_any(py, &self.inner)
    }

    /// fx, fy, cx, cy, skew, rx, ry, rz (rotation vector, radians), tx, ty, z_bar (tz does not
    /// enter the projection).
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        parameters_any(py, &self.inner)
    }

    /// How far from perspective (same K, R, t) this camera is on points_world (N, 3): a dict with
    /// relative_depth_range = (Z_max - Z_min) / z_bar and max_pixel_difference (pixels; inf if a
    /// point is at or behind the camera).
    fn diagnose<'py>(&self, py: Python<'py>, points_world: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
        let w = Points::<3>::extract(points_world, "points_world")?;
        let ws = w.as_slice();
        let d = py.detach(|| self.inner.diagnose(ws)).py_err(py)?;
        let out = PyDict::new(py);
        out.set_item("relative_depth_range", d.relative_depth_range)?;
        out.set_item("max_pixel_difference", d.max_pixel_difference)?;
        Ok(out)
    }

    /// The perspective camera K [R | t] this one approximates.
    fn perspective(&self) -> PyProjectiveCamera {
        PyProjectiveCamera { inner: self.inner.perspective() }
    }

    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.kind()
    }

    #[getter]
    fn K<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_out(py, &self.inner.intrinsics.k())
    }

    #[getter]
    fn R<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_out(py, &self.inner.cam_from_world.r)
    }

    #[getter]
    fn T<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, self.inner.cam_from_world.t.as_slice().to_vec())
    }

    #[getter]
    fn z_bar(&self) -> f64 {
        self.inner.z_bar
    }

    fn __repr__(&self) -> String {
        format!("WeakPerspectiveCamera(z_bar={})", self.inner.z_bar)
    }
}

/// The orthographic camera: u = mx X_c + cx, v = my Y_c + cy with (X_c, Y_c, Z_c) = R P_world + t;
/// mx, my in pixels per world unit (1 / pixel size), depth ignored.
#[pyclass(name = "OrthographicCamera", module = "camgeom", frozen)]
pub struct PyOrthographicCamera {
    inner: OrthographicCamera,
}

#[pymethods]
impl PyOrthographicCamera {
    #[new]
    fn new(py: Python<'_>, mx: f64, my: f64, cx: f64, cy: f64, R: &Bound<'_, PyAny>, T: &Bound<'_, PyAny>) -> PyResult<Self> {
        let p = pose(py, R, T)?;
        Ok(PyOrthographicCamera { inner: OrthographicCamera::new(mx, my, cx, cy, p).py_err(py)? })
    }

    /// Pixels (N, 2) of world points (N, 3) and a mask (N,), all True.
    fn project<'py>(&self, points_world: &Bound<'py, PyAny>) -> PyResult<PointsValid<'py>> {
        project_any(&self.inner, points_world)
    }

    /// The (3, 4) matrix [[mx r1, mx tx + cx], [my r2, my ty + cy], [0, 0, 0, 1]].
    fn matrix<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_any(py, &self.inner)
    }

    /// mx, my, cx, cy, rx, ry, rz (rotation vector, radians), tx, ty.
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        parameters_any(py, &self.inner)
    }

    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.kind()
    }

    fn __repr__(&self) -> String {
        format!("OrthographicCamera(mx={}, my={}, cx={}, cy={})", self.inner.mx, self.inner.my, self.inner.cx, self.inner.cy)
    }
}

fn frame(py: Python<'_>, normal: &Bound<'_, PyAny>, d: f64) -> PyResult<PlaneFrame> {
    PlaneFrame::from_plane(&vector3(normal, "normal")?, d).py_err(py)
}

type Vec1<'py> = Bound<'py, PyArray1<f64>>;

fn vec_out<'py>(py: Python<'py>, v: &Vector3<f64>) -> Vec1<'py> {
    array1(py, vec![v.x, v.y, v.z])
}

/// The documented 2D frame on the plane normal . P_world = d: (origin (3,), e1 (3,), e2 (3,)).
/// origin = d n / |n|^2; e1 = world X projected on the plane (world Y if |n_x| / |n| > 0.9),
/// normalised; e2 = (n / |n|) x e1. Plane coordinates (a, b) are P_world = origin + a e1 + b e2;
/// for Z_world = 0 they are (X_world, Y_world).
#[pyfunction]
fn plane_basis<'py>(py: Python<'py>, normal: &Bound<'py, PyAny>, d: f64) -> PyResult<(Vec1<'py>, Vec1<'py>, Vec1<'py>)> {
    let f = frame(py, normal, d)?;
    Ok((vec_out(py, &f.origin), vec_out(py, &f.e1), vec_out(py, &f.e2)))
}

/// World points (N, 3) of plane coordinates (N, 2) in the frame of plane_basis(normal, d).
#[pyfunction]
fn world_from_plane<'py>(
    py: Python<'py>,
    normal: &Bound<'py, PyAny>,
    d: f64,
    plane_points: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let f = frame(py, normal, d)?;
    let q = Points::<2>::extract(plane_points, "plane_points")?;
    array2(py, f.points_world(q.as_slice()).py_err(py)?)
}

/// image_from_plane (3, 3): pixel ~ H (a, b, 1) for plane coordinates (a, b) of
/// plane_basis(normal, d), for a camera (a (3, 4) matrix or a camera object). For the plane
/// Z_world = 0 (normal (0, 0, 1), d = 0) this is the chapter's Eq. 28: columns 1, 2, 4 of M.
#[pyfunction]
fn image_from_plane<'py>(
    py: Python<'py>,
    camera: &Bound<'py, PyAny>,
    normal: &Bound<'py, PyAny>,
    d: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let m = camera_matrix(camera, "camera")?;
    let h = plane::image_from_plane(&m, &frame(py, normal, d)?).py_err(py)?;
    matrix_out(py, &h)
}

/// The homography cam2_from_cam1 (3, 3) induced by the world plane normal . P_world = d between
/// two cameras ((3, 4) matrices or camera objects): pixel_2 ~ H pixel_1 for every plane point.
/// Scaled to H[2, 2] = 1 where that entry is not ~0. Raises DegenerateGeometryError if camera 1
/// sees the plane edge-on.
#[pyfunction]
fn homography_from_plane<'py>(
    py: Python<'py>,
    camera1: &Bound<'py, PyAny>,
    camera2: &Bound<'py, PyAny>,
    normal: &Bound<'py, PyAny>,
    d: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (m1, m2) = (camera_matrix(camera1, "camera1")?, camera_matrix(camera2, "camera2")?);
    let h = plane::homography_from_plane(&m1, &m2, &frame(py, normal, d)?).py_err(py)?;
    matrix_out(py, &h)
}

/// World points (N, 3) where the rays of pixels (N, 2) meet the plane normal . P_world = d, and
/// a mask (N,): False (point NaN) where the ray is parallel to the plane or meets it behind the
/// camera. Depth from a single image (chapter section 4.3). The camera is a (3, 4) matrix, a
/// camera object with ``matrix()``, or a Camera of any model or a PinholeCamera with distortion
/// (its lens inverted per pixel; the mask is then also False where a pixel has no ray).
#[pyfunction]
fn backproject_to_plane<'py>(
    py: Python<'py>,
    camera: &Bound<'py, PyAny>,
    pixels: &Bound<'py, PyAny>,
    normal: &Bound<'py, PyAny>,
    d: f64,
) -> PyResult<PointsValid<'py>> {
    let f = frame(py, normal, d)?;
    let p = Points::<2>::extract(pixels, "pixels")?;
    let ps = p.as_slice();
    // a lens (a Camera, or a PinholeCamera with distortion) goes through the camera's own inverse
    let lens = crate::central::as_camera(camera).filter(|c| camera.cast::<PyCamera>().is_ok() || !c.is_pinhole());
    if let Some(cam) = lens {
        let (pts, mask) = py.detach(|| plane::backproject_camera_to_plane(&cam, &f, ps)).py_err(py)?;
        return points_valid_out(py, (pts, mask));
    }
    let m = camera_matrix(camera, "camera")?;
    // written once straight into numpy's uninitialised memory (huge pages for large arrays:
    // fewer page faults; no zero-fill pass first)
    let n = ps.len();
    // SAFETY: fresh C-contiguous arrays of plain values, not shared with Python code until every
    // entry has been written (the core writes all of them, or fails first and they are dropped
    // unread); [f64; 3] has the size of 3 f64 and their alignment.
    let (out, mask) = unsafe { (PyArray2::<f64>::new(py, [n, 3], false), PyArray1::<bool>::new(py, n, false)) };
    let (so, sm) = unsafe {
        let flat = crate::convert::uninit_slice(&out);
        (std::slice::from_raw_parts_mut(flat.as_mut_ptr() as *mut std::mem::MaybeUninit<[f64; 3]>, n), crate::convert::uninit_slice(&mask))
    };
    py.detach(|| plane::backproject_to_plane_into(&m, &f, ps, so, sm)).py_err(py)?;
    Ok((out, mask))
}

/// Vanishing points (N, 2) of world directions (N, 3) for a camera, and a mask (N,): False
/// (pixel NaN) where the direction is parallel to the image plane (vanishing point at infinity).
#[pyfunction]
fn vanishing_points<'py>(py: Python<'py>, camera: &Bound<'py, PyAny>, directions: &Bound<'py, PyAny>) -> PyResult<PointsValid<'py>> {
    let m = camera_matrix(camera, "camera")?;
    let d = Points::<3>::extract(directions, "directions")?;
    let (v, mask) = vanishing::vanishing_points(&m, d.as_slice()).py_err(py)?;
    points_valid_out(py, (v, mask))
}

/// Unit world directions (N, 3) whose vanishing points are pixels (N, 2), pointing into the
/// scene (positive depth). Needs a camera with a finite centre.
#[pyfunction]
fn directions_from_vanishing_points<'py>(
    py: Python<'py>,
    camera: &Bound<'py, PyAny>,
    pixels: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let m = camera_matrix(camera, "camera")?;
    let p = Points::<2>::extract(pixels, "pixels")?;
    array2(py, vanishing::directions_from_vanishing_points(&m, p.as_slice()).py_err(py)?)
}

/// The image line (a, b, c) (3,), a^2 + b^2 = 1, a u + b v + c = 0, of the world line through
/// point (3,) with direction (3,). Raises DegenerateGeometryError if the line passes through the
/// camera centre.
#[pyfunction]
fn project_line<'py>(
    py: Python<'py>,
    camera: &Bound<'py, PyAny>,
    point: &Bound<'py, PyAny>,
    direction: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let m = camera_matrix(camera, "camera")?;
    let l = vanishing::project_line(&m, &vector3(point, "point")?, &vector3(direction, "direction")?).py_err(py)?;
    Ok(vec_out(py, &l))
}

/// The interpretation plane of the image line (a, b, c): the world plane through the camera
/// centre that projects onto the line, as (unit normal (3,), d) with normal . P_world = d.
#[pyfunction]
fn interpretation_plane<'py>(
    py: Python<'py>,
    camera: &Bound<'py, PyAny>,
    line: &Bound<'py, PyAny>,
) -> PyResult<(Bound<'py, PyArray1<f64>>, f64)> {
    let m = camera_matrix(camera, "camera")?;
    let (n, d) = vanishing::interpretation_plane(&m, &vector3(line, "line")?).py_err(py)?;
    Ok((vec_out(py, &n), d))
}

/// The vanishing line (a, b, c) (3,), a^2 + b^2 = 1, of world planes with the given normal (3,).
#[pyfunction]
fn vanishing_line<'py>(py: Python<'py>, camera: &Bound<'py, PyAny>, normal: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let m = camera_matrix(camera, "camera")?;
    let l = vanishing::vanishing_line(&m, &vector3(normal, "normal")?).py_err(py)?;
    Ok(vec_out(py, &l))
}

fn three_vps(obj: &Bound<'_, PyAny>) -> PyResult<[[f64; 2]; 3]> {
    let p = Points::<2>::extract(obj, "vanishing_points")?;
    if p.len() != 3 {
        return Err(invalid(obj.py(), "vanishing_points", format!("expected 3 points (shape (3, 2)), got {}", p.len())));
    }
    let s = p.as_slice();
    Ok([s[0], s[1], s[2]])
}

/// (f, cx, cy), pixels, from the vanishing points (3, 2) of three mutually orthogonal world
/// directions, assuming square pixels and zero skew: the principal point is the orthocentre of
/// their triangle. Raises DegenerateGeometryError for collinear points or a non-acute triangle.
#[pyfunction]
fn intrinsics_from_vanishing_points(py: Python<'_>, vanishing_points: &Bound<'_, PyAny>) -> PyResult<(f64, f64, f64)> {
    vanishing::intrinsics_from_vanishing_points(&three_vps(vanishing_points)?).py_err(py)
}

/// The rotation cam_from_world (3, 3) whose world X, Y, Z axes have the vanishing points (3, 2),
/// for known K (3, 3). The X and Y axes are taken pointing into the scene and Z completes a
/// right-handed frame; R diag(s1, s2, s1 s2) (signs s1, s2) fit the points equally.
#[pyfunction]
fn rotation_from_vanishing_points<'py>(
    py: Python<'py>,
    K: &Bound<'py, PyAny>,
    vanishing_points: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let k = intrinsics(py, K)?;
    let r = vanishing::rotation_from_vanishing_points(&k, &three_vps(vanishing_points)?).py_err(py)?;
    matrix_out(py, &r)
}

/// Triangulated points and their quality; every attribute is an array with one entry per point.
#[pyclass(name = "Triangulation", module = "camgeom", frozen)]
pub struct PyTriangulation {
    inner: Triangulation,
}

#[pymethods]
impl PyTriangulation {
    /// World points (N, 3); NaN where the rays meet only at infinity.
    #[getter]
    fn points_world<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        array2(py, self.inner.points_world.clone())
    }
    /// RMS over the cameras of the reprojection error (N,), pixels.
    #[getter]
    fn reprojection_error<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, self.inner.reprojection_error.clone())
    }
    /// Largest angle between two cameras' rays through each point (N,), radians.
    #[getter]
    fn parallax<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, self.inner.parallax.clone())
    }
    /// True where the point has positive depth in every camera (N,).
    #[getter]
    fn in_front<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        mask1(py, self.inner.in_front.clone())
    }
    /// True where the point is finite, in front of every camera and parallax >= min_parallax (N,).
    #[getter]
    fn valid<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        mask1(py, self.inner.valid.clone())
    }
    fn __len__(&self) -> usize {
        self.inner.points_world.len()
    }
    fn __repr__(&self) -> String {
        let ok = self.inner.valid.iter().filter(|v| **v).count();
        format!("Triangulation({} points, {} valid)", self.inner.points_world.len(), ok)
    }
}

fn cameras_arg(obj: &Bound<'_, PyAny>) -> PyResult<Vec<Matrix3x4<f64>>> {
    let py = obj.py();
    let it = obj.try_iter().map_err(|_| invalid(py, "cameras", "expected a sequence of cameras ((3, 4) matrices or camera objects)"))?;
    it.enumerate().map(|(i, c)| camera_matrix(&c?, &format!("cameras[{i}]"))).collect()
}

/// The cameras as lens cameras when one of them is a Camera (of any model) or a PinholeCamera
/// with distortion (a lens a 3x4 matrix cannot hold): then every one must be a Camera or a
/// PinholeCamera. `None` when all are matrices (the DLT path).
fn lens_cameras_arg(obj: &Bound<'_, PyAny>) -> PyResult<Option<Vec<Camera>>> {
    let py = obj.py();
    let items: Vec<Bound<'_, PyAny>> = match obj.try_iter() {
        Ok(it) => it.collect::<PyResult<_>>()?,
        Err(_) => return Ok(None),
    };
    let as_camera = crate::central::as_camera;
    // a Camera always (it has no 3x4 `matrix()`), a PinholeCamera when it distorts
    let lens = items.iter().any(|c| c.cast::<PyCamera>().is_ok() || as_camera(c).is_some_and(|c| !c.is_pinhole()));
    if !lens {
        return Ok(None);
    }
    items
        .iter()
        .enumerate()
        .map(|(i, c)| {
            as_camera(c).ok_or_else(|| {
                invalid(
                    py,
                    &format!("cameras[{i}]"),
                    "expected a Camera or PinholeCamera: another camera has a lens (distortion) that a 3x4 matrix cannot express, so every camera needs its model",
                )
            })
        })
        .collect::<PyResult<Vec<_>>>()
        .map(Some)
}

fn pixels_arg<'py>(obj: &Bound<'py, PyAny>) -> PyResult<Vec<Points<'py, 2>>> {
    let py = obj.py();
    let it = obj.try_iter().map_err(|_| invalid(py, "pixels", "expected a sequence of (N, 2) pixel arrays, one per camera"))?;
    it.enumerate().map(|(i, p)| Points::<2>::extract(&p?, &format!("pixels[{i}]"))).collect()
}

fn options(refine: bool, min_parallax: f64, max_iterations: usize) -> TriangulationOptions {
    TriangulationOptions { refine, min_parallax, max_iterations }
}

/// Triangulate N points seen by M >= 2 cameras: cameras is a sequence of M (3, 4) matrices (or
/// camera objects), pixels a sequence of M arrays (N, 2) (or one (M, N, 2) array), pixel (0, 0) =
/// centre of the top-left pixel. With a Camera of any lens model (distortion, fisheye) or a
/// PinholeCamera with distortion among them, pixels are as the lenses image them: each becomes its
/// ray through the lens's inverse, the linear estimate is the point nearest to the rays and the
/// refinement minimises the reprojection error through the lenses (every camera must then be a
/// Camera or PinholeCamera); with matrices, pixels are undistorted and the linear step is the DLT. Linear DLT (Hartley-normalised), then, if refine,
/// the point minimising the sum of squared reprojection errors (Levenberg-Marquardt, at most
/// max_iterations). Points behind a camera or with parallax below min_parallax (radians) are
/// flagged in the result's valid mask.
#[pyfunction]
#[pyo3(signature = (cameras, pixels, *, refine = true, min_parallax = 0.017453292519943295, max_iterations = Int(30)))]
fn triangulate_points(
    py: Python<'_>,
    cameras: &Bound<'_, PyAny>,
    pixels: &Bound<'_, PyAny>,
    refine: bool,
    min_parallax: f64,
    max_iterations: Int<usize>,
) -> PyResult<PyTriangulation> {
    let max_iterations = max_iterations.0;
    let views = pixels_arg(pixels)?;
    let slices: Vec<&[[f64; 2]]> = views.iter().map(|v| v.as_slice()).collect();
    let opts = options(refine, min_parallax, max_iterations);
    if let Some(cams) = lens_cameras_arg(cameras)? {
        let inner = py.detach(|| triangulation_camera::triangulate_with_cameras(&cams, &slices, &opts)).py_err(py)?;
        return Ok(PyTriangulation { inner });
    }
    let cams = cameras_arg(cameras)?;
    let inner = py.detach(|| triangulation::triangulate_points(&cams, &slices, &opts)).py_err(py)?;
    Ok(PyTriangulation { inner })
}

/// Refine world points (N, 3) from any triangulator by the same reprojection-error minimisation
/// as triangulate_points (through the lenses when a camera is a Camera or a distorting
/// PinholeCamera), and assess them the same way (refine=False only assesses).
#[pyfunction]
#[pyo3(signature = (cameras, pixels, points_world, *, refine = true, min_parallax = 0.017453292519943295, max_iterations = Int(30)))]
fn refine_points(
    py: Python<'_>,
    cameras: &Bound<'_, PyAny>,
    pixels: &Bound<'_, PyAny>,
    points_world: &Bound<'_, PyAny>,
    refine: bool,
    min_parallax: f64,
    max_iterations: Int<usize>,
) -> PyResult<PyTriangulation> {
    let max_iterations = max_iterations.0;
    let views = pixels_arg(pixels)?;
    let w = Points::<3>::extract(points_world, "points_world")?;
    let slices: Vec<&[[f64; 2]]> = views.iter().map(|v| v.as_slice()).collect();
    let ws = w.as_slice();
    let opts = options(refine, min_parallax, max_iterations);
    if let Some(cams) = lens_cameras_arg(cameras)? {
        let inner = py.detach(|| triangulation_camera::refine_with_cameras(&cams, &slices, ws, &opts)).py_err(py)?;
        return Ok(PyTriangulation { inner });
    }
    let cams = cameras_arg(cameras)?;
    let inner = py.detach(|| triangulation::refine_points(&cams, &slices, ws, &opts)).py_err(py)?;
    Ok(PyTriangulation { inner })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyProjectiveCamera>()?;
    m.add_class::<PyAffineCamera>()?;
    m.add_class::<PyWeakPerspectiveCamera>()?;
    m.add_class::<PyOrthographicCamera>()?;
    m.add_class::<PyTriangulation>()?;
    for f in [
        wrap_pyfunction!(plane_basis, m)?,
        wrap_pyfunction!(world_from_plane, m)?,
        wrap_pyfunction!(image_from_plane, m)?,
        wrap_pyfunction!(homography_from_plane, m)?,
        wrap_pyfunction!(backproject_to_plane, m)?,
        wrap_pyfunction!(vanishing_points, m)?,
        wrap_pyfunction!(directions_from_vanishing_points, m)?,
        wrap_pyfunction!(project_line, m)?,
        wrap_pyfunction!(interpretation_plane, m)?,
        wrap_pyfunction!(vanishing_line, m)?,
        wrap_pyfunction!(intrinsics_from_vanishing_points, m)?,
        wrap_pyfunction!(rotation_from_vanishing_points, m)?,
        wrap_pyfunction!(triangulate_points, m)?,
        wrap_pyfunction!(refine_points, m)?,
    ] {
        m.add_function(f)?;
    }
    Ok(())
}
