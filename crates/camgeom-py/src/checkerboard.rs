//! Bindings for the checkerboard detector.

use crate::convert::array2;
use crate::convert::Int;
use crate::errors::{invalid, IntoPy};
use camgeom::checkerboard::{self, DetectOptions, GrayImage};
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

    /// The requested (cols, rows) of inner corners.
    #[getter]
    fn pattern_size(&self) -> (usize, usize) {
        (self.cols, self.rows)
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
    let np = py.import("numpy")?;
    let arr = np.call_method1("asarray", (image,)).map_err(|_| invalid(py, "image", "expected an array"))?;
    let dtype: String = arr.getattr("dtype")?.getattr("name")?.extract()?;
    let ndim: usize = arr.getattr("ndim")?.extract()?;
    if dtype != "uint8" || ndim != 2 {
        let shape: Vec<usize> = arr.getattr("shape")?.extract()?;
        return Err(invalid(py, "image", format!("expected a (H, W) uint8 grayscale array, got dtype {dtype} and shape {shape:?}")));
    }
    let arr = np.call_method1("ascontiguousarray", (arr,))?;
    let arr = arr.cast_into::<numpy::PyArray2<u8>>()?;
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
    Ok(match outcome {
        Ok(d) => CheckerboardResult { corners: Some(d.corners), reason: None, cols, rows, candidates: d.candidates },
        Err(reason) => CheckerboardResult { corners: None, reason: Some(reason.to_string()), cols, rows, candidates: reason.candidates() },
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<CheckerboardResult>()?;
    m.add_function(wrap_pyfunction!(find_checkerboard, m)?)?;
    Ok(())
}
