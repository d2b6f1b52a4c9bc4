//! Bindings for the board detectors: checkerboards and circle grids.

use crate::convert::array2;
use crate::convert::Int;
use crate::errors::{invalid, IntoPy};
use camgeom::checkerboard::{self, DetectOptions, GrayImage};
use camgeom::circles::{self, BlobColor, CircleGridOptions, GridKind};
use numpy::{PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;

/// The outcome of `find_checkerboard` for one image.
///
/// `found` is True when the board was found; then `corners` is an (N, 2) float64 array of pixel
/// positions ((0, 0) = centre of the top-left pixel, x right, y down), N = cols * rows, row-major
/// (rows of `cols` corners), and `reason` is None. Otherwise `corners` is None and `reason` says
/// why (no candidate corners, grid too small: found a x b, wrong size, ...). `bool(result)` is
/// `found`.
#[pyclass(frozen, module = "camgeom")]
pub struct CheckerboardResult {
    corners: Option<Vec<[f64; 2]>>,
    reason: Option<String>,
    cols: usize,
    rows: usize,
    candidates: usize,
    origin: Option<(usize, usize)>,
}

#[pymethods]
impl CheckerboardResult {
    #[getter]
    fn found(&self) -> bool {
        self.corners.is_some()
    }

    /// (N, 2) float64 corner positions in pixels, row-major; None if not found.
    #[getter]
    fn corners<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        self.corners.as_ref().map(|c| array2(py, c.clone())).transpose()
    }

    /// Why the board was not found; None if it was.
    #[getter]
    fn reason(&self) -> Option<String> {
        self.reason.clone()
    }

    /// The requested (cols, rows) of inner corners (`find_marked_checkerboard`: of the grid found,
    /// (0, 0) when none was).
    #[getter]
    fn pattern_size(&self) -> (usize, usize) {
        (self.cols, self.rows)
    }

    /// `find_marked_checkerboard`: (column, row) in the grid of the marker's origin corner; None
    /// for `find_checkerboard` or when not found.
    #[getter]
    fn origin(&self) -> Option<(usize, usize)> {
        self.origin
    }

    /// Number of X-junction candidates found in the image (a diagnostic).
    #[getter]
    fn candidates(&self) -> usize {
        self.candidates
    }

    fn __bool__(&self) -> bool {
        self.found()
    }

    fn __repr__(&self) -> String {
        match &self.reason {
            None => format!("CheckerboardResult(found=True, pattern_size=({}, {}))", self.cols, self.rows),
            Some(r) => format!("CheckerboardResult(found=False, reason={r:?})"),
        }
    }
}

impl CheckerboardResult {
    /// The result of a detection. `requested`: the (cols, rows) asked for, reported either way;
    /// `None` (a marked board, of any size): the size found, (0, 0) when none was.
    fn of(outcome: std::result::Result<checkerboard::Detection, checkerboard::NotFound>, requested: Option<(usize, usize)>) -> Self {
        match outcome {
            Ok(d) => {
                let (cols, rows) = requested.unwrap_or((d.inner_cols, d.inner_rows));
                CheckerboardResult {
                    origin: d.origin.map(|[c, r]| (c, r)),
                    corners: Some(d.corners),
                    reason: None,
                    cols,
                    rows,
                    candidates: d.candidates,
                }
            }
            Err(reason) => {
                let (cols, rows) = requested.unwrap_or((0, 0));
                CheckerboardResult {
                    corners: None,
                    reason: Some(reason.to_string()),
                    cols,
                    rows,
                    candidates: reason.candidates(),
                    origin: None,
                }
            }
        }
    }
}

/// Finds the inner corners of a checkerboard in a grayscale image.
///
/// image: (H, W) uint8 array (convert colour images first, e.g. `cv2.cvtColor` or
/// `PIL.Image.convert("L")`). pattern_size: (cols, rows) inner corners, i.e. a board of
/// (cols + 1) x (rows + 1) squares; the board may appear either way round in the image.
/// The board's outer squares may run to its edge (no white margin needed); strong lens
/// distortion, oblique views and uneven lighting are handled by growing the grid locally.
///
/// Returns a `CheckerboardResult` (never raises for a board that is simply not found, so a batch
/// of images can be processed in a loop): `.found`, `.corners` ((cols * rows, 2) float64,
/// pixels, (0, 0) = centre of the top-left pixel), `.reason`.
///
/// Corner order: row-major, `rows` rows of `cols` corners. The row direction turned clockwise on
/// screen gives the column direction (like x and y); corner 0 is the one whose square diagonally
/// inward (corners 0, 1, cols, cols + 1) is dark. When cols + rows is odd this is the same board
/// corner in every view; when it is even the board is symmetric under a half turn and corner 0
/// is the candidate nearest the image's top-left (smallest x + y).
///
/// Options: sigma (smoothing of the corner response, pixels, default 1.5), min_contrast (grey
/// levels, default 5), refine_half_window (sub-pixel window half-size in pixels; default adapts
/// to the square size, at most 5), max_seeds (grid seeds tried, default 60).
/// Raises InvalidArgumentError for a bad image (shape, dtype), pattern_size or option.
#[pyfunction]
#[pyo3(signature = (image, pattern_size, *, sigma = 1.5, min_contrast = 5.0, refine_half_window = None, max_seeds = Int(60)))]
pub fn find_checkerboard(
    py: Python<'_>,
    image: &Bound<'_, PyAny>,
    pattern_size: &Bound<'_, PyAny>,
    sigma: f64,
    min_contrast: f64,
    refine_half_window: Option<Int<usize>>,
    max_seeds: Int<usize>,
) -> PyResult<CheckerboardResult> {
    let refine_half_window = refine_half_window.map(|v| v.0);
    let max_seeds = max_seeds.0;
    let (cols, rows): (usize, usize) =
        pattern_size.extract().map_err(|_| invalid(py, "pattern_size", "expected a pair of positive integers (cols, rows)"))?;
    let arr = gray_u8(py, image)?;
    let ro = arr.readonly();
    let (h, w) = (ro.shape()[0], ro.shape()[1]);
    let data = ro.as_slice()?;
    let options = DetectOptions { sigma, min_contrast, refine_half_window, max_seeds };
    let outcome = py
        .detach(|| {
            let img = GrayImage::new(data, w, h)?;
            checkerboard::detect(&img, cols, rows, &options)
        })
        .py_err(py)?;
    Ok(CheckerboardResult::of(outcome, Some((cols, rows))))
}

/// Finds a checkerboard with OpenCV's marker (`cv2.findChessboardCornersSB` with
/// `CALIB_CB_MARKER`; the "radon checkerboard" of OpenCV's `gen_pattern.py -m`: three squares near
/// the board's centre hold a dot of the opposite colour, in an L), partly hidden or larger than
/// the image or not.
///
/// Returns a `CheckerboardResult`: `.corners` the largest complete grid of inner corners holding
/// the marker, `.pattern_size` (cols, rows) its size, row-major in the marker's frame as OpenCV
/// orders it with `CALIB_CB_MARKER | CALIB_CB_LARGER` (columns from the L's corner square towards
/// one arm, rows towards the other, the column direction turned counter-clockwise on screen giving
/// the row direction), and `.origin` (column, row) of the origin corner (the L's corner square's
/// corner of lowest column and row; OpenCV's meta value 3): grid corner (c, r) is board corner
/// (c - origin[0], r - origin[1]) of the marker's frame in every view. Options as
/// `find_checkerboard`. Raises InvalidArgumentError for a bad image or option.
#[pyfunction]
#[pyo3(signature = (image, *, sigma = 1.5, min_contrast = 5.0, refine_half_window = None, max_seeds = Int(60)))]
pub fn find_marked_checkerboard(
    py: Python<'_>,
    image: &Bound<'_, PyAny>,
    sigma: f64,
    min_contrast: f64,
    refine_half_window: Option<Int<usize>>,
    max_seeds: Int<usize>,
) -> PyResult<CheckerboardResult> {
    let arr = gray_u8(py, image)?;
    let ro = arr.readonly();
    let (h, w) = (ro.shape()[0], ro.shape()[1]);
    let data = ro.as_slice()?;
    let options = DetectOptions { sigma, min_contrast, refine_half_window: refine_half_window.map(|v| v.0), max_seeds: max_seeds.0 };
    let outcome = py
        .detach(|| {
            let img = GrayImage::new(data, w, h)?;
            checkerboard::detect_marked(&img, &options)
        })
        .py_err(py)?;
    Ok(CheckerboardResult::of(outcome, None))
}

/// A C-contiguous (H, W) uint8 array from `image`, or InvalidArgumentError naming `image`.
pub(crate) fn gray_u8<'py>(py: Python<'py>, image: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<u8>>> {
    let np = py.import("numpy")?;
    let arr = np.call_method1("asarray", (image,)).map_err(|_| invalid(py, "image", "expected an array"))?;
    let dtype: String = arr.getattr("dtype")?.getattr("name")?.extract()?;
    let ndim: usize = arr.getattr("ndim")?.extract()?;
    if dtype != "uint8" || ndim != 2 {
        let shape: Vec<usize> = arr.getattr("shape")?.extract()?;
        return Err(invalid(py, "image", format!("expected a (H, W) uint8 grayscale array, got dtype {dtype} and shape {shape:?}")));
    }
    let arr = np.call_method1("ascontiguousarray", (arr,))?;
    Ok(arr.cast_into::<PyArray2<u8>>()?)
}

/// The outcome of `find_circle_grid` for one image.
///
/// `found` is True when the grid was found; then `centres` is an (N, 2) float64 array of pixel
/// positions ((0, 0) = centre of the top-left pixel, x right, y down), N = cols * rows, in
/// `cv2.findCirclesGrid`'s order, and `reason` is None. Otherwise `centres` is None and `reason`
/// says why (no blobs, grid too small, wrong size: found a x b, ...). `bool(result)` is `found`.
#[pyclass(frozen, module = "camgeom")]
pub struct CircleGridResult {
    centres: Option<Vec<[f64; 2]>>,
    reason: Option<String>,
    cols: usize,
    rows: usize,
    asymmetric: bool,
    blobs: usize,
}

#[pymethods]
impl CircleGridResult {
    #[getter]
    fn found(&self) -> bool {
        self.centres.is_some()
    }

    /// (N, 2) float64 circle centres in pixels, row-major; None if not found.
    #[getter]
    fn centres<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        self.centres.as_ref().map(|c| array2(py, c.clone())).transpose()
    }

    /// Why the grid was not found; None if it was.
    #[getter]
    fn reason(&self) -> Option<String> {
        self.reason.clone()
    }

    /// The requested (cols, rows) of circles.
    #[getter]
    fn pattern_size(&self) -> (usize, usize) {
        (self.cols, self.rows)
    }

    /// True for an asymmetric grid.
    #[getter]
    fn asymmetric(&self) -> bool {
        self.asymmetric
    }

    /// Number of circle-like blobs found in the image (a diagnostic).
    #[getter]
    fn blobs(&self) -> usize {
        self.blobs
    }

    fn __bool__(&self) -> bool {
        self.found()
    }

    fn __repr__(&self) -> String {
        match &self.reason {
            None => format!("CircleGridResult(found=True, pattern_size=({}, {}), asymmetric={})", self.cols, self.rows, self.asymmetric),
            Some(r) => format!("CircleGridResult(found=False, reason={r:?})"),
        }
    }
}

/// Finds the centres of a grid of circles in a grayscale image, as `cv2.findCirclesGrid`.
///
/// image: (H, W) uint8 array. pattern_size: (cols, rows) circles, OpenCV's convention (cols
/// circles a row; OpenCV's asymmetric sample pattern is (4, 11)). asymmetric: False for
/// `CALIB_CB_SYMMETRIC_GRID` (board point (j, i) at (j, i) * spacing), True for
/// `CALIB_CB_ASYMMETRIC_GRID` (at (2 j + i % 2, i) * spacing). The grid may appear in any
/// orientation, through perspective and lens distortion, among other blobs.
///
/// Order: OpenCV's, row-major (see the README's "Circle grids"): asymmetric grids with the row
/// direction turned clockwise giving the column direction; symmetric grids with rows and columns
/// both running towards the image's bottom-right. Centres are centroids of the circles' images
/// (unbiased by blur, noise and uneven light; under perspective the centroid of an ellipse).
///
/// Options: blob_color ("dark", default, or "light"), min_area (pixels, default 8), max_area
/// (pixels, default a sixteenth of the image), min_inertia (least ratio of a blob's second
/// moments, default 0.1). Returns a `CircleGridResult`; raises InvalidArgumentError for a bad
/// image, pattern_size or option.
#[pyfunction]
#[pyo3(signature = (image, pattern_size, *, asymmetric = false, blob_color = None, min_area = None, max_area = None, min_inertia = None))]
#[allow(clippy::too_many_arguments)]
pub fn find_circle_grid(
    py: Python<'_>,
    image: &Bound<'_, PyAny>,
    pattern_size: &Bound<'_, PyAny>,
    asymmetric: bool,
    blob_color: Option<String>,
    min_area: Option<f64>,
    max_area: Option<f64>,
    min_inertia: Option<f64>,
) -> PyResult<CircleGridResult> {
    let (cols, rows): (usize, usize) =
        pattern_size.extract().map_err(|_| invalid(py, "pattern_size", "expected a pair of positive integers (cols, rows)"))?;
    let d = CircleGridOptions::default();
    let blob_color = match blob_color.as_deref() {
        None => d.blob_color,
        Some("dark") => BlobColor::Dark,
        Some("light") => BlobColor::Light,
        Some(other) => return Err(invalid(py, "blob_color", format!("expected \"dark\" or \"light\", got {other:?}"))),
    };
    let options = CircleGridOptions {
        blob_color,
        min_area: min_area.unwrap_or(d.min_area),
        max_area: max_area.or(d.max_area),
        min_inertia: min_inertia.unwrap_or(d.min_inertia),
    };
    let kind = if asymmetric { GridKind::Asymmetric } else { GridKind::Symmetric };
    let arr = gray_u8(py, image)?;
    let ro = arr.readonly();
    let (h, w) = (ro.shape()[0], ro.shape()[1]);
    let data = ro.as_slice()?;
    let outcome = py
        .detach(|| {
            let img = GrayImage::new(data, w, h)?;
            circles::detect(&img, cols, rows, kind, &options)
        })
        .py_err(py)?;
    Ok(match outcome {
        Ok(g) => CircleGridResult { centres: Some(g.centres), reason: None, cols, rows, asymmetric, blobs: g.blobs },
        Err(reason) => CircleGridResult { centres: None, reason: Some(reason.to_string()), cols, rows, asymmetric, blobs: reason.blobs() },
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<CheckerboardResult>()?;
    m.add_function(wrap_pyfunction!(find_checkerboard, m)?)?;
    m.add_function(wrap_pyfunction!(find_marked_checkerboard, m)?)?;
    m.add_class::<CircleGridResult>()?;
    m.add_function(wrap_pyfunction!(find_circle_grid, m)?)?;
    Ok(())
}
