//! Bindings for the geometry area: rotations (chapter angles, Euler orders, rotation vectors,
//! quaternions), rigid poses and the projection matrix.
//!
//! Rotation conversions are batched: a single item ((3,) angles, (3, 3) matrix, (4,) quaternion)
//! gives a single result; a stack ((N, 3), (N, 3, 3), (N, 4)) gives a stack of N results.
//! Argument names follow the maths (R, T, K, P, M), as in the Python API.
#![allow(non_snake_case)]

use crate::convert::{array2, f64_array, matrix, matrix3, matrix_out, vector, vector3, Points};
use crate::errors::{invalid, IntoPy};
use camgeom::error::check_finite_points;
use camgeom::intrinsics::Intrinsics;
use camgeom::pose::Rigid3 as CoreRigid3;
use camgeom::projection::{self, ChapterParameters as CoreChapter};
use camgeom::rotation::{self, EulerSequence};
use nalgebra::{Matrix3, Matrix3x4};
use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;

// ---------------------------------------------------------------------------------------------
// Batched conversion (local: only rotation conversions take either one item or a stack)
// ---------------------------------------------------------------------------------------------

/// Rows of length D from a (D,) array (single) or an (N, D) array, all finite.
/// A shape as numpy prints it: (3,), (2, 3).
fn shape_str(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!("({})", shape.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", ")),
    }
}

fn rows_in<const D: usize>(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<[f64; D]>, bool)> {
    let arr = f64_array(obj, name)?;
    let single = match arr.shape() {
        [d] if *d == D => true,
        [_, d] if *d == D => false,
        s => return Err(invalid(obj.py(), name, format!("expected an array of shape ({D},) or (N, {D}), got shape {}", shape_str(s)))),
    };
    let flat = arr.as_slice()?;
    if let Some(v) = flat.iter().find(|v| !v.is_finite()) {
        return Err(invalid(obj.py(), name, format!("expected finite values, found {v}")));
    }
    let rows = flat.chunks_exact(D).map(|c| std::array::from_fn(|i| c[i])).collect();
    Ok((rows, single))
}

/// 3x3 matrices from a (3, 3) array (single) or an (N, 3, 3) array, all finite.
fn matrices_in(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<Matrix3<f64>>, bool)> {
    let arr = f64_array(obj, name)?;
    let single = match arr.shape() {
        [3, 3] => true,
        [_, 3, 3] => false,
        s => return Err(invalid(obj.py(), name, format!("expected an array of shape (3, 3) or (N, 3, 3), got shape {}", shape_str(s)))),
    };
    let flat = arr.as_slice()?;
    if let Some(v) = flat.iter().find(|v| !v.is_finite()) {
        return Err(invalid(obj.py(), name, format!("expected finite values, found {v}")));
    }
    Ok((flat.chunks_exact(9).map(Matrix3::from_row_slice).collect(), single))
}

/// Refuse any non-rotation of a batch; the error names the matrix (`R` or `R[i]`).
fn check_rotations(mats: &[Matrix3<f64>], name: &str, single: bool) -> camgeom::Result<()> {
    for (i, m) in mats.iter().enumerate() {
        if rotation::check_rotation(name, m).is_err() {
            let arg = if single { name.to_string() } else { format!("{name}[{i}]") };
            return rotation::check_rotation(&arg, m);
        }
    }
    Ok(())
}

fn rows_out<'py, const D: usize>(py: Python<'py>, rows: Vec<[f64; D]>, single: bool) -> PyResult<Bound<'py, PyAny>> {
    if single {
        Ok(PyArray1::from_vec(py, rows[0].to_vec()).into_any())
    } else {
        Ok(array2(py, rows)?.into_any())
    }
}

/// Matrices flattened row by row (numpy's layout), built inside the GIL-free section.
fn row_major(mats: impl ExactSizeIterator<Item = Matrix3<f64>>) -> Vec<f64> {
    let mut flat = Vec::with_capacity(9 * mats.len());
    for m in mats {
        // nalgebra stores columns: the transpose's storage is the row-major order.
        flat.extend_from_slice(m.transpose().as_slice());
    }
    flat
}

fn matrices_out<'py>(py: Python<'py>, flat: Vec<f64>, single: bool) -> PyResult<Bound<'py, PyAny>> {
    let n = flat.len() / 9;
    let arr = PyArray1::from_vec(py, flat);
    if single {
        Ok(arr.reshape([3, 3])?.into_any())
    } else {
        Ok(arr.reshape([n, 3, 3])?.into_any())
    }
}

fn parse_seq(py: Python<'_>, seq: &str) -> PyResult<EulerSequence> {
    EulerSequence::parse("seq", seq).py_err(py)
}

// ---------------------------------------------------------------------------------------------
// Rotations
// ---------------------------------------------------------------------------------------------

/// The chapter's rotation R = R_alpha R_beta R_gamma (Eq. 16): first gamma about Z_w, then beta
/// about Y_w, then alpha about X_w, with the chapter's matrices (its R_beta is the standard
/// rotation about Y by -beta). Follows the product of Eq. 16: the chapter's printed Eq. 17 has a
/// misprint, r33 = cos(alpha) cos(gamma), where the product gives cos(alpha) cos(beta).
///
/// angles: (alpha, beta, gamma) in radians, shape (3,) or (N, 3).
/// Returns R, shape (3, 3) or (N, 3, 3).
#[pyfunction]
fn matrix_from_chapter_angles<'py>(py: Python<'py>, angles: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let (rows, single) = rows_in::<3>(angles, "angles")?;
    let mats = py.detach(|| row_major(rows.iter().map(|a| rotation::matrix_from_chapter_angles(a[0], a[1], a[2]))));
    matrices_out(py, mats, single)
}

/// The chapter's angles (alpha, beta, gamma) of rotation matrices (chapter Question 1): beta in
/// [-pi/2, pi/2], alpha and gamma in [-pi, pi]. At gimbal lock (cos beta = 0) only alpha - gamma
/// (beta = pi/2) or alpha + gamma (beta = -pi/2) is determined: alpha = 0 is returned.
///
/// R: shape (3, 3) or (N, 3, 3), each a rotation (InvalidArgumentError otherwise).
/// Returns (alpha, beta, gamma) in radians, shape (3,) or (N, 3).
#[pyfunction]
#[pyo3(name = "chapter_angles_from_matrix")]
fn chapter_angles_from_matrix_py<'py>(py: Python<'py>, R: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let (mats, single) = matrices_in(R, "R")?;
    let rows = py
        .detach(|| {
            check_rotations(&mats, "R", single)?;
            Ok(mats.iter().map(rotation::chapter_angles_from_matrix).collect::<Vec<_>>())
        })
        .py_err(py)?;
    rows_out(py, rows, single)
}

/// R from Euler angles in the order `seq`, named as scipy names them: lowercase ("xyz", "zxz"...)
/// is extrinsic (rotations about the fixed axes), uppercase ("XYZ", "ZXZ"...) intrinsic (about
/// the moving axes). Angles are in the order of the letters: "xyz" gives R = R_z(c) R_y(b) R_x(a),
/// "XYZ" gives R = R_x(a) R_y(b) R_z(c). The 12 orders (6 Tait-Bryan, 6 proper Euler) in both forms.
///
/// angles: radians, shape (3,) or (N, 3). Returns R, shape (3, 3) or (N, 3, 3).
#[pyfunction]
fn matrix_from_euler<'py>(py: Python<'py>, seq: &str, angles: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let seq = parse_seq(py, seq)?;
    let (rows, single) = rows_in::<3>(angles, "angles")?;
    let mats = py.detach(|| row_major(rows.iter().map(|a| rotation::matrix_from_euler(seq, a))));
    matrices_out(py, mats, single)
}

/// Euler angles of rotation matrices in the order `seq` (see `matrix_from_euler`), in scipy's
/// ranges: first and third angle in [-pi, pi], the middle one in [-pi/2, pi/2] (Tait-Bryan) or
/// [0, pi] (proper Euler). At gimbal lock the third angle is 0 (as scipy; no warning).
///
/// R: shape (3, 3) or (N, 3, 3), each a rotation. Returns radians, shape (3,) or (N, 3).
#[pyfunction]
fn euler_from_matrix<'py>(py: Python<'py>, seq: &str, R: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let seq = parse_seq(py, seq)?;
    let (mats, single) = matrices_in(R, "R")?;
    let rows = py
        .detach(|| {
            check_rotations(&mats, "R", single)?;
            Ok(mats.iter().map(|m| rotation::euler_from_matrix(seq, m)).collect::<Vec<_>>())
        })
        .py_err(py)?;
    rows_out(py, rows, single)
}

/// R from rotation vectors (axis times angle in radians, OpenCV's rvec, as cv2.Rodrigues).
///
/// rvec: shape (3,) or (N, 3). Returns R, shape (3, 3) or (N, 3, 3).
#[pyfunction]
fn matrix_from_rvec<'py>(py: Python<'py>, rvec: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let (rows, single) = rows_in::<3>(rvec, "rvec")?;
    let mats = py.detach(|| row_major(rows.iter().map(rotation::matrix_from_rvec)));
    matrices_out(py, mats, single)
}

/// Rotation vectors (axis times angle, angle in [0, pi]) of rotation matrices; exact near pi. At
/// exactly pi, of +axis and -axis the one with its first non-zero component positive is returned.
///
/// R: shape (3, 3) or (N, 3, 3), each a rotation. Returns shape (3,) or (N, 3).
#[pyfunction]
#[pyo3(name = "rvec_from_matrix")]
fn rvec_from_matrix_py<'py>(py: Python<'py>, R: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let (mats, single) = matrices_in(R, "R")?;
    let rows = py
        .detach(|| {
            check_rotations(&mats, "R", single)?;
            Ok(mats.iter().map(rotation::rvec_from_matrix).collect::<Vec<_>>())
        })
        .py_err(py)?;
    rows_out(py, rows, single)
}

/// R from quaternions in (x, y, z, w) order (scipy, pycolmap; w is the scalar part). Each is
/// normalised first, so q and -q give the same R; a zero quaternion is refused.
///
/// quat: shape (4,) or (N, 4). Returns R, shape (3, 3) or (N, 3, 3).
#[pyfunction]
fn matrix_from_quat_xyzw<'py>(py: Python<'py>, quat: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let (rows, single) = rows_in::<4>(quat, "quat")?;
    let mats = py
        .detach(|| {
            rows.iter()
                .enumerate()
                .map(|(i, q)| {
                    let name = if single { "quat".to_string() } else { format!("quat[{i}]") };
                    rotation::matrix_from_quat_xyzw_checked(&name, q)
                })
                .collect::<camgeom::Result<Vec<_>>>()
                .map(|m| row_major(m.into_iter()))
        })
        .py_err(py)?;
    matrices_out(py, mats, single)
}

/// Unit quaternions (x, y, z, w) of rotation matrices, with the sign chosen so that w >= 0 (and,
/// when w = 0, the first non-zero of x, y, z positive): scipy's `as_quat(canonical=True)`.
///
/// R: shape (3, 3) or (N, 3, 3), each a rotation. Returns shape (4,) or (N, 4).
#[pyfunction]
#[pyo3(name = "quat_xyzw_from_matrix")]
fn quat_xyzw_from_matrix_py<'py>(py: Python<'py>, R: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let (mats, single) = matrices_in(R, "R")?;
    let rows = py
        .detach(|| {
            check_rotations(&mats, "R", single)?;
            Ok(mats.iter().map(rotation::quat_xyzw_from_matrix).collect::<Vec<_>>())
        })
        .py_err(py)?;
    rows_out(py, rows, single)
}

/// The rotation nearest to each matrix in the Frobenius norm (SVD, determinant forced to +1), to
/// repair a noisy estimate. A matrix of rank < 2 raises DegenerateGeometryError.
///
/// M: shape (3, 3) or (N, 3, 3). Returns R, same shape.
#[pyfunction]
#[pyo3(name = "nearest_rotation")]
fn nearest_rotation_py<'py>(py: Python<'py>, M: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let (mats, single) = matrices_in(M, "M")?;
    let out = py
        .detach(|| {
            mats.iter()
                .enumerate()
                .map(|(i, m)| {
                    let name = if single { "M".to_string() } else { format!("M[{i}]") };
                    rotation::nearest_rotation(&name, m)
                })
                .collect::<camgeom::Result<Vec<_>>>()
                .map(|m| row_major(m.into_iter()))
        })
        .py_err(py)?;
    matrices_out(py, out, single)
}

/// Raise InvalidArgumentError (naming `name`) unless R is a rotation: finite, R^T R = I and
/// det R = +1 within 1e-6 (the message says how far off it is). Returns None.
///
/// R: shape (3, 3) or (N, 3, 3).
#[pyfunction]
#[pyo3(name = "check_rotation", signature = (R, *, name = "R"))]
fn check_rotation_py(py: Python<'_>, R: &Bound<'_, PyAny>, name: &str) -> PyResult<()> {
    let (mats, single) = matrices_in(R, name)?;
    py.detach(|| check_rotations(&mats, name, single)).py_err(py)
}

// ---------------------------------------------------------------------------------------------
// Rigid poses
// ---------------------------------------------------------------------------------------------

fn fmt_row(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", parts.join(", "))
}

/// A rigid transform `b_from_a`: p_b = R p_a + T (the chapter's Eq. 5 for `cam_from_world`,
/// where R, T are the extrinsic parameters and the camera frame is X right, Y down, Z forward).
///
/// Rigid3(R, T): R a (3, 3) rotation (checked: InvalidArgumentError otherwise), T shape (3,).
/// `a @ b` composes (`c_from_a = c_from_b @ b_from_a`).
#[pyclass(name = "Rigid3", module = "camgeom", frozen)]
#[derive(Clone)]
pub struct PyRigid3 {
    inner: CoreRigid3,
}

#[pymethods]
impl PyRigid3 {
    #[new]
    fn new(py: Python<'_>, R: &Bound<'_, PyAny>, T: &Bound<'_, PyAny>) -> PyResult<Self> {
        let r = matrix3(R, "R")?;
        let t = vector3(T, "T")?;
        Ok(PyRigid3 { inner: camgeom::pose::checked_pose(r, t, "R").py_err(py)? })
    }

    /// The identity transform.
    #[staticmethod]
    fn identity() -> Self {
        PyRigid3 { inner: CoreRigid3::identity() }
    }

    /// From OpenCV's (rvec, tvec), e.g. cv2.solvePnP's result (a `cam_from_world`).
    #[staticmethod]
    fn from_rvec_tvec(py: Python<'_>, rvec: &Bound<'_, PyAny>, tvec: &Bound<'_, PyAny>) -> PyResult<Self> {
        let r = vector(rvec, "rvec", 3)?;
        let t = vector(tvec, "tvec", 3)?;
        let inner = CoreRigid3::from_rvec_tvec(&[r[0], r[1], r[2]], &[t[0], t[1], t[2]]).py_err(py)?;
        Ok(PyRigid3 { inner })
    }

    /// The `cam_from_world` of a camera at `eye` looking at `target` (world coordinates), camera
    /// frame X right, Y down, Z forward. `up` is the world direction that appears upwards in the
    /// image (the camera's -Y is `up` made orthogonal to the viewing direction); it need not be a
    /// unit vector nor orthogonal to the view. Refuses target == eye and up parallel to the view.
    #[staticmethod]
    fn look_at(py: Python<'_>, eye: &Bound<'_, PyAny>, target: &Bound<'_, PyAny>, up: &Bound<'_, PyAny>) -> PyResult<Self> {
        let e = vector3(eye, "eye")?;
        let t = vector3(target, "target")?;
        let u = vector3(up, "up")?;
        let inner = CoreRigid3::look_at(&e.into(), &t.into(), &u.into()).py_err(py)?;
        Ok(PyRigid3 { inner })
    }

    /// The rotation, a (3, 3) array (a copy).
    #[getter]
    fn R<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        matrix_out(py, &self.inner.r)
    }

    /// The translation, a (3,) array (a copy): the origin of frame a expressed in frame b.
    #[getter]
    fn T<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.t.as_slice())
    }

    /// -R^T T, shape (3,): the origin of frame b in frame a; for `cam_from_world`, the camera
    /// centre in world coordinates.
    #[getter]
    fn center<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.origin_of_b_in_a().as_slice())
    }

    /// The rotation as OpenCV's rvec (axis * angle, angle in [0, pi]), shape (3,).
    #[getter]
    fn rvec<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.rvec().to_vec())
    }

    /// p_b = R p_a + T for points of shape (N, 3); returns (N, 3).
    fn apply<'py>(&self, py: Python<'py>, points: &Bound<'py, PyAny>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let pts = Points::<3>::extract(points, "points")?;
        let slice = pts.as_slice();
        let inner = self.inner;
        let out = py
            .detach(|| {
                check_finite_points("points", slice)?;
                Ok(inner.apply_points(slice))
            })
            .py_err(py)?;
        array2(py, out)
    }

    /// `a_from_b` = (R^T, -R^T T) (the chapter's Eq. 15).
    fn inverse(&self) -> Self {
        PyRigid3 { inner: self.inner.inverse() }
    }

    /// `c_from_a = self.compose(b_from_a)` for self = `c_from_b` (same as `self @ other`).
    fn compose(&self, other: &PyRigid3) -> Self {
        PyRigid3 { inner: self.inner.compose(&other.inner) }
    }

    fn __matmul__(&self, other: &PyRigid3) -> Self {
        self.compose(other)
    }

    /// [R | T] as a (3, 4) array (the chapter's M_ext, Eq. 22).
    fn matrix<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        matrix_out(py, &self.inner.matrix3x4())
    }

    fn __repr__(&self) -> String {
        let r = &self.inner.r;
        let rows: Vec<String> = (0..3).map(|i| fmt_row(&[r[(i, 0)], r[(i, 1)], r[(i, 2)]])).collect();
        format!("Rigid3(R=[{}], T={})", rows.join(", "), fmt_row(self.inner.t.as_slice()))
    }
}

// ---------------------------------------------------------------------------------------------
// The projection matrix
// ---------------------------------------------------------------------------------------------

/// M = K [R | T] (the chapter's Eq. 21 in the standard convention): world points P_w project to
/// pixels (u, v) = (m1, m2) / m3 with m = M (P_w, 1), pixel (0, 0) = centre of the top-left pixel.
///
/// K: (3, 3) [[fx, skew, cx], [0, fy, cy], [0, 0, 1]]; R: (3, 3) rotation and T: (3,) of
/// `cam_from_world`. Returns M, shape (3, 4).
#[pyfunction]
fn projection_matrix<'py>(
    py: Python<'py>,
    K: &Bound<'py, PyAny>,
    R: &Bound<'py, PyAny>,
    T: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    let k = Intrinsics::from_k(&matrix3(K, "K")?, "K").py_err(py)?;
    let pose = camgeom::pose::checked_pose(matrix3(R, "R")?, vector3(T, "T")?, "R").py_err(py)?;
    matrix_out(py, &projection::projection_matrix(&k, &pose))
}

/// (K, R, T, scale) as returned to Python.
type Decomposed<'py> = (Bound<'py, numpy::PyArray2<f64>>, Bound<'py, numpy::PyArray2<f64>>, Bound<'py, PyArray1<f64>>, f64);

/// Decompose a (3, 4) projection matrix at any non-zero scale, negative included, as
/// P = scale * K [R | T]: K with a positive diagonal and K[2, 2] = 1 (skew kept), R a rotation
/// (det +1, so points in front of the camera have positive depth), T of `cam_from_world`.
/// Unlike cv2.decomposeProjectionMatrix, a negative scale does not give a negative K.
///
/// Returns (K (3, 3), R (3, 3), T (3,), scale). Raises DegenerateGeometryError when the left
/// 3x3 block is singular (rank-deficient P, camera centre at infinity).
#[pyfunction]
#[pyo3(name = "decompose_projection_matrix")]
fn decompose_projection_matrix_py<'py>(py: Python<'py>, P: &Bound<'py, PyAny>) -> PyResult<Decomposed<'py>> {
    let p: Matrix3x4<f64> = matrix::<3, 4>(P, "P")?;
    let d = py.detach(|| projection::decompose_projection_matrix(&p)).py_err(py)?;
    Ok((
        matrix_out(py, &d.intrinsics.k())?,
        matrix_out(py, &d.cam_from_world.r)?,
        PyArray1::from_slice(py, d.cam_from_world.t.as_slice()),
        d.scale,
    ))
}

/// The chapter's ten camera parameters (section 4): M = M_int M_ext with
/// M_int = [[-fx, 0, ox], [0, -fy, oy], [0, 0, 1]] (Eq. 23), M_ext = [R | T] (Eq. 22) and R from
/// the chapter's angles (alpha, beta, gamma) (Eq. 16), in the chapter's camera frame (image plane
/// at Z = -f). Equivalent to the standard camera K [D R | D T], D = diag(-1, -1, 1).
///
/// ChapterParameters(fx, fy, ox, oy, alpha, beta, gamma, tx, ty, tz, *, skew=0): pixels, radians,
/// world units. `skew` is the standard K[0, 1] (the chapter's cameras have none; M_int carries
/// -skew so that M_int M_ext reproduces a matrix with skew). From
/// `chapter_parameters_from_projection_matrix`, `scale` (P / (M_int M_ext)) is also set; otherwise 1.
#[pyclass(name = "ChapterParameters", module = "camgeom", frozen)]
pub struct PyChapterParameters {
    inner: CoreChapter,
    #[pyo3(get)]
    scale: f64,
}

#[pymethods]
impl PyChapterParameters {
    #[new]
    #[pyo3(signature = (fx, fy, ox, oy, alpha, beta, gamma, tx, ty, tz, *, skew=0.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        fx: f64,
        fy: f64,
        ox: f64,
        oy: f64,
        alpha: f64,
        beta: f64,
        gamma: f64,
        tx: f64,
        ty: f64,
        tz: f64,
        skew: f64,
    ) -> PyResult<Self> {
        let values = [
            ("fx", fx),
            ("fy", fy),
            ("ox", ox),
            ("oy", oy),
            ("alpha", alpha),
            ("beta", beta),
            ("gamma", gamma),
            ("tx", tx),
            ("ty", ty),
            ("tz", tz),
            ("skew", skew),
        ];
        for (name, v) in values {
            camgeom::error::check_finite(name, v).py_err(py)?;
        }
        if fx <= 0.0 || fy <= 0.0 {
            return Err(invalid(
                py,
                if fx <= 0.0 { "fx" } else { "fy" },
                format!("expected a positive focal length in pixels, got fx={fx}, fy={fy}"),
            ));
        }
        let inner = CoreChapter { fx, fy, ox, oy, alpha, beta, gamma, tx, ty, tz, skew };
        Ok(PyChapterParameters { inner, scale: 1.0 })
    }

    #[getter]
    fn fx(&self) -> f64 {
        self.inner.fx
    }
    #[getter]
    fn fy(&self) -> f64 {
        self.inner.fy
    }
    #[getter]
    fn ox(&self) -> f64 {
        self.inner.ox
    }
    #[getter]
    fn oy(&self) -> f64 {
        self.inner.oy
    }
    #[getter]
    fn alpha(&self) -> f64 {
        self.inner.alpha
    }
    #[getter]
    fn beta(&self) -> f64 {
        self.inner.beta
    }
    #[getter]
    fn gamma(&self) -> f64 {
        self.inner.gamma
    }
    #[getter]
    fn tx(&self) -> f64 {
        self.inner.tx
    }
    #[getter]
    fn ty(&self) -> f64 {
        self.inner.ty
    }
    #[getter]
    fn tz(&self) -> f64 {
        self.inner.tz
    }
    #[getter]
    fn skew(&self) -> f64 {
        self.inner.skew
    }

    /// M_int = [[-fx, -skew, ox], [0, -fy, oy], [0, 0, 1]] (Eq. 23; skew 0 in the chapter), shape (3, 3).
    fn m_int<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        matrix_out(py, &self.inner.m_int())
    }

    /// M_ext = [R | T] (Eq. 22), shape (3, 4).
    fn m_ext<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        matrix_out(py, &self.inner.m_ext())
    }

    /// M = M_int M_ext (Eq. 21), shape (3, 4).
    fn projection_matrix<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        matrix_out(py, &self.inner.projection_matrix())
    }

    fn __repr__(&self) -> String {
        let c = &self.inner;
        format!(
            "ChapterParameters(fx={:?}, fy={:?}, ox={:?}, oy={:?}, alpha={:?}, beta={:?}, gamma={:?}, tx={:?}, ty={:?}, tz={:?}, skew={:?}, scale={:?})",
            c.fx, c.fy, c.ox, c.oy, c.alpha, c.beta, c.gamma, c.tx, c.ty, c.tz, c.skew, self.scale
        )
    }
}

/// The chapter's ten parameters of a (3, 4) projection matrix at any non-zero scale: fx, fy, ox,
/// oy, alpha, beta, gamma, tx, ty, tz, with `skew` (standard K[0, 1]; the chapter has none) and
/// `scale` reported separately. Angles as `chapter_angles_from_matrix` (alpha = 0 at gimbal lock).
/// Raises DegenerateGeometryError when the left 3x3 block is singular.
#[pyfunction]
#[pyo3(name = "chapter_parameters_from_projection_matrix")]
fn chapter_parameters_from_projection_matrix_py(py: Python<'_>, P: &Bound<'_, PyAny>) -> PyResult<PyChapterParameters> {
    let p: Matrix3x4<f64> = matrix::<3, 4>(P, "P")?;
    let d = py.detach(|| projection::chapter_parameters_from_projection_matrix(&p)).py_err(py)?;
    Ok(PyChapterParameters { inner: d.parameters, scale: d.scale })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(matrix_from_chapter_angles, m)?)?;
    m.add_function(wrap_pyfunction!(chapter_angles_from_matrix_py, m)?)?;
    m.add_function(wrap_pyfunction!(matrix_from_euler, m)?)?;
    m.add_function(wrap_pyfunction!(euler_from_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(matrix_from_rvec, m)?)?;
    m.add_function(wrap_pyfunction!(rvec_from_matrix_py, m)?)?;
    m.add_function(wrap_pyfunction!(matrix_from_quat_xyzw, m)?)?;
    m.add_function(wrap_pyfunction!(quat_xyzw_from_matrix_py, m)?)?;
    m.add_function(wrap_pyfunction!(nearest_rotation_py, m)?)?;
    m.add_function(wrap_pyfunction!(check_rotation_py, m)?)?;
    m.add_class::<PyRigid3>()?;
    m.add_function(wrap_pyfunction!(projection_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(decompose_projection_matrix_py, m)?)?;
    m.add_class::<PyChapterParameters>()?;
    m.add_function(wrap_pyfunction!(chapter_parameters_from_projection_matrix_py, m)?)?;
    Ok(())
}
