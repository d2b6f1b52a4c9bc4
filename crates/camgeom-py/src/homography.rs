//! Bindings for the homography area: estimation (exact, least squares, robust) and application.

use crate::convert::Int;
use crate::convert::{mask1, matrix3, matrix_out, points_valid_out, Points, PointsValid};
use crate::errors::{invalid, IntoPy};
use camgeom::homography::{self, HomographyFit as CoreFit};
use camgeom::ransac::RansacOptions;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

/// The result of :func:`find_homography`.
///
/// Attributes:
///     dst_from_src: (3, 3) float64 homography mapping source pixels to destination pixels,
///         x_dst ~ H x_src, scaled so that H[2, 2] = 1 (or ||H||_F = 1 if H[2, 2] = 0).
///     inliers: (N,) bool, True for pairs consistent with H (all True for ``method="lsq"``).
///     num_inliers: number of True entries of ``inliers``.
///     rms_error: root mean square of the forward transfer error ||x_dst - H(x_src)|| over the
///         inliers, in destination pixels.
///     iterations: RANSAC samples drawn (0 for ``"lsq"``).
///     local_optimizations: RANSAC local optimisations run (0 for ``"lsq"``).
///     threshold: inlier threshold used in destination pixels (None for ``"lsq"``).
///     method: ``"lsq"`` or ``"ransac"``.
#[pyclass(frozen, module = "camgeom._camgeom")]
pub struct HomographyFit {
    pub(crate) fit: CoreFit,
    #[pyo3(get)]
    pub(crate) method: &'static str,
}

#[pymethods]
impl HomographyFit {
    #[getter]
    fn dst_from_src<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_out(py, &self.fit.dst_from_src)
    }
    #[getter]
    fn inliers<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        mask1(py, self.fit.inliers.clone())
    }
    #[getter]
    fn num_inliers(&self) -> usize {
        self.fit.num_inliers
    }
    #[getter]
    fn rms_error(&self) -> f64 {
        self.fit.rms_error
    }
    #[getter]
    fn iterations(&self) -> usize {
        self.fit.iterations
    }
    #[getter]
    fn local_optimizations(&self) -> usize {
        self.fit.local_optimizations
    }
    #[getter]
    fn threshold(&self) -> Option<f64> {
        self.fit.threshold
    }
    fn __repr__(&self) -> String {
        format!(
            "HomographyFit(method={:?}, num_inliers={}/{}, rms_error={:.4} px, iterations={})",
            self.method,
            self.fit.num_inliers,
            self.fit.inliers.len(),
            self.fit.rms_error,
            self.fit.iterations
        )
    }
}

/// Estimate the homography ``dst_from_src`` mapping source pixels to destination pixels
/// (x_dst ~ H x_src; pixel (0, 0) is the centre of the top-left pixel).
///
/// A homography has 8 degrees of freedom (a 3x3 matrix up to scale) and each pair gives 2
/// equations: at least 4 pairs are needed, no three of them collinear in either image.
///
/// Args:
///     src, dst: (N, 2) arrays of corresponding pixel coordinates, N >= 4.
///     method: ``"lsq"`` (default): least squares on all pairs, exact for 4 pairs; for more, the
///         Hartley-normalised DLT refined by Levenberg-Marquardt on the symmetric transfer error.
///         ``"ransac"``: robust to outliers: LO-MSAC with adaptive stopping, then the same
///         refinement on the pairs within 1.5 x threshold (refitting only on the pairs that
///         already agree with the model biases it towards itself); ``inliers`` and
///         ``rms_error`` use the threshold itself.
///     threshold: ``"ransac"`` only: inlier threshold on the forward transfer error, in
///         destination pixels (default 3.0).
///     confidence: ``"ransac"`` only: stop once an all-inlier sample has been drawn with this
///         probability (default 0.999).
///     max_iterations: ``"ransac"`` only: at most this many samples (default 10000).
///     seed: ``"ransac"`` only: seed of the sampler (0 <= seed < 2**63); the same seed gives the
///         same answer (default 0).
///
/// Returns:
///     HomographyFit with ``dst_from_src``, ``inliers`` and diagnostics.
///
/// Raises:
///     NotEnoughPointsError: fewer than 4 pairs.
///     InvalidArgumentError: wrong shapes, unequal N, non-finite values, options out of range or
///         given for ``"lsq"``.
///     DegenerateGeometryError: the pairs do not determine H (three of 4 collinear, repeated
///         points, all points on a line).
///     NoConsensusError: ``"ransac"`` found no model supported by more than its sample.
#[pyfunction]
#[pyo3(signature = (src, dst, *, method = "lsq", threshold = None, confidence = None, max_iterations = None, seed = None))]
#[allow(clippy::too_many_arguments)]
pub fn find_homography(
    py: Python<'_>,
    src: &Bound<'_, PyAny>,
    dst: &Bound<'_, PyAny>,
    method: &str,
    threshold: Option<f64>,
    confidence: Option<f64>,
    max_iterations: Option<Int<i64>>,
    seed: Option<Int<i64>>,
) -> PyResult<HomographyFit> {
    let max_iterations = max_iterations.map(|v| v.0);
    let seed = seed.map(|v| v.0);
    let src = Points::<2>::extract(src, "src")?;
    let dst = Points::<2>::extract(dst, "dst")?;
    let (s, d) = (src.as_slice(), dst.as_slice());
    fit_by_method(
        py,
        method,
        (threshold, confidence, max_iterations, seed),
        || homography::fit_homography(s, d),
        |o| homography::find_homography_ransac(s, d, o),
    )
}

/// Estimate an affine map or a similarity ``dst_from_src`` (pixels), the models of OpenCV's
/// ``estimateAffine2D`` and ``estimateAffinePartial2D``, returned as a homography with last row
/// (0, 0, 1): x_dst = A x_src + t.
///
/// Args:
///     src, dst: (N, 2) arrays of corresponding pixel coordinates; N >= 3 for an affine map,
///         N >= 2 for a similarity.
///     similarity: ``False`` (default): a general affine map (6 degrees of freedom);
///         ``True``: rotation, uniform scale and translation only (4).
///     method: ``"ransac"`` (default): robust to outliers, with the same loop and options as
///         :func:`find_homography`'s ``"ransac"`` (MAGSAC++ scoring, local optimisation, a
///         consensus no larger than chance refused); ``"lsq"``: least squares of the forward
///         transfer error on all pairs (closed form).
///     threshold, confidence, max_iterations, seed: as for :func:`find_homography`
///         (``"ransac"`` only).
///
/// Returns:
///     HomographyFit with the (3, 3) ``dst_from_src``, ``inliers`` and diagnostics.
///
/// Raises:
///     NotEnoughPointsError: fewer than 3 (affine) or 2 (similarity) pairs.
///     InvalidArgumentError: wrong shapes, unequal N, non-finite values, options out of range or
///         given for ``"lsq"``.
///     DegenerateGeometryError: ``"lsq"`` with collinear source points (affine) or all
///         coincident (similarity).
///     NoConsensusError: ``"ransac"`` found no model supported by more pairs than chance.
#[pyfunction]
#[pyo3(signature = (src, dst, *, similarity = false, method = "ransac", threshold = None, confidence = None, max_iterations = None, seed = None))]
#[allow(clippy::too_many_arguments)]
pub fn find_affine(
    py: Python<'_>,
    src: &Bound<'_, PyAny>,
    dst: &Bound<'_, PyAny>,
    similarity: bool,
    method: &str,
    threshold: Option<f64>,
    confidence: Option<f64>,
    max_iterations: Option<Int<i64>>,
    seed: Option<Int<i64>>,
) -> PyResult<HomographyFit> {
    let max_iterations = max_iterations.map(|v| v.0);
    let seed = seed.map(|v| v.0);
    let src = Points::<2>::extract(src, "src")?;
    let dst = Points::<2>::extract(dst, "dst")?;
    let (s, d) = (src.as_slice(), dst.as_slice());
    let model = if similarity { homography::AffineModel::Similarity } else { homography::AffineModel::Affine };
    fit_by_method(
        py,
        method,
        (threshold, confidence, max_iterations, seed),
        || homography::fit_affine(s, d, model),
        |o| homography::find_affine_ransac(s, d, model, o),
    )
}

/// One fit by its `method` name: `"lsq"` (refuses the robust-fit options) or `"ransac"`
/// (options from the optional arguments, defaults the core's), without the GIL.
fn fit_by_method<L, R>(
    py: Python<'_>,
    method: &str,
    (threshold, confidence, max_iterations, seed): (Option<f64>, Option<f64>, Option<i64>, Option<i64>),
    lsq: L,
    ransac: R,
) -> PyResult<HomographyFit>
where
    L: FnOnce() -> camgeom::Result<CoreFit> + Send,
    R: FnOnce(&RansacOptions) -> camgeom::Result<CoreFit> + Send,
{
    match method {
        "lsq" => {
            if threshold.is_some() || confidence.is_some() || max_iterations.is_some() || seed.is_some() {
                return Err(invalid(py, "method", "threshold, confidence, max_iterations and seed apply to method=\"ransac\" only"));
            }
            let fit = py.detach(lsq).py_err(py)?;
            Ok(HomographyFit { fit, method: "lsq" })
        }
        "ransac" => {
            let options = ransac_options(py, threshold, confidence, max_iterations, seed)?;
            let fit = py.detach(|| ransac(&options)).py_err(py)?;
            Ok(HomographyFit { fit, method: "ransac" })
        }
        other => Err(invalid(py, "method", format!("expected \"lsq\" or \"ransac\", got {other:?}"))),
    }
}

/// Robust-fit options from the binding's optional arguments (defaults: the core's).
pub(crate) fn ransac_options(
    py: Python<'_>,
    threshold: Option<f64>,
    confidence: Option<f64>,
    max_iterations: Option<i64>,
    seed: Option<i64>,
) -> PyResult<RansacOptions> {
    let defaults = RansacOptions::default();
    let max_iterations = match max_iterations {
        Some(m) if m < 1 => return Err(invalid(py, "max_iterations", format!("expected at least 1, got {m}"))),
        m => m.map(|m| m as usize),
    };
    let seed = match seed {
        Some(s) if s < 0 => return Err(invalid(py, "seed", format!("expected a non-negative integer, got {s}"))),
        s => s.map(|s| s as u64),
    };
    Ok(RansacOptions {
        threshold: threshold.unwrap_or(defaults.threshold),
        confidence: confidence.unwrap_or(defaults.confidence),
        max_iterations: max_iterations.unwrap_or(defaults.max_iterations),
        seed: seed.unwrap_or(defaults.seed),
        ..defaults
    })
}

/// The exact homography ``dst_from_src`` of 4 pairs: maps each ``src[i]`` to ``dst[i]`` to
/// rounding error (~1e-12 px), as a (3, 3) float64 array with H[2, 2] = 1.
///
/// Args:
///     src, dst: (4, 2) arrays of pixel coordinates; no three points collinear in either.
///
/// Raises:
///     NotEnoughPointsError: fewer than 4 pairs.
///     InvalidArgumentError: more than 4 pairs, wrong shapes, non-finite values.
///     DegenerateGeometryError: three points collinear or two coincident in either image.
#[pyfunction]
pub fn homography_from_4_points<'py>(
    py: Python<'py>,
    src: &Bound<'py, PyAny>,
    dst: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let src = Points::<2>::extract(src, "src")?;
    let dst = Points::<2>::extract(dst, "dst")?;
    let (s, d) = (src.as_slice(), dst.as_slice());
    let h = py.detach(|| homography::homography_from_4_points(s, d)).py_err(py)?;
    matrix_out(py, &h)
}

/// Map pixels by a homography: ``proj(H @ (x, y, 1))``.
///
/// Args:
///     dst_from_src: (3, 3) homography, finite and non-zero.
///     points: (N, 2) source pixel coordinates.
///
/// Returns:
///     (mapped, valid): (N, 2) float64 destination pixels and (N,) bool. A point mapped to
///     infinity (on the line H maps to infinity) is NaN with valid False.
#[pyfunction]
pub fn apply_homography<'py>(py: Python<'py>, dst_from_src: &Bound<'py, PyAny>, points: &Bound<'py, PyAny>) -> PyResult<PointsValid<'py>> {
    let h = matrix3(dst_from_src, "dst_from_src")?;
    let pts = Points::<2>::extract(points, "points")?;
    let p = pts.as_slice();
    let (out, ok) = py.detach(|| homography::apply_homography(&h, p)).py_err(py)?;
    points_valid_out(py, (out, ok))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<HomographyFit>()?;
    m.add_function(wrap_pyfunction!(find_homography, m)?)?;
    m.add_function(wrap_pyfunction!(find_affine, m)?)?;
    m.add_function(wrap_pyfunction!(homography_from_4_points, m)?)?;
    m.add_function(wrap_pyfunction!(apply_homography, m)?)?;
    Ok(())
}
