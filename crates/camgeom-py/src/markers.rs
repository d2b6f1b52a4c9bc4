//! Bindings for ArUco markers and ChArUco boards.

use crate::checkerboard::gray_u8;
use crate::convert::{array2, Int};
use crate::errors::{invalid, IntoPy};
use camgeom::checkerboard::GrayImage;
use camgeom::markers::{self, CharucoBoard, Dictionary, Marker, MarkerOptions};
use numpy::{PyArray1, PyArray3, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;

type Ids<'py> = Bound<'py, PyArray1<i64>>;

fn ids_out(py: Python<'_>, ids: impl Iterator<Item = usize>) -> Ids<'_> {
    PyArray1::from_vec(py, ids.map(|i| i as i64).collect())
}

fn marker_corners<'py>(py: Python<'py>, m: &[Marker]) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let flat: Vec<f64> = m.iter().flat_map(|m| m.corners.into_iter().flatten()).collect();
    PyArray1::from_vec(py, flat).reshape([m.len(), 4, 2])
}

/// The names of the predefined ArUco dictionaries (OpenCV's, e.g. "DICT_4X4_50").
#[pyfunction]
pub fn aruco_dictionaries() -> Vec<&'static str> {
    Dictionary::all().iter().map(|d| d.name).collect()
}

/// Finds the ArUco markers of `dictionary` (OpenCV's name, e.g. "DICT_6X6_250") in a grayscale
/// image, as `cv2.aruco.ArucoDetector.detectMarkers` with `CORNER_REFINE_SUBPIX`.
///
/// image: (H, W) uint8 array. Returns (ids, corners): ids (N,) int64 ascending, corners
/// (N, 4, 2) float64 pixels ((0, 0) = centre of the top-left pixel), each marker's top-left,
/// top-right, bottom-right and bottom-left corner as printed (OpenCV's order). Options:
/// min_side (least mean marker side, pixels, default 10), error_correction (fraction of the
/// dictionary's correctable bits corrected, default 0.6 as OpenCV), refine (sub-pixel corners,
/// default True). Raises InvalidArgumentError for a bad image, dictionary or option.
#[pyfunction]
#[pyo3(signature = (image, dictionary = "DICT_4X4_50", *, min_side = 10.0, error_correction = 0.6, refine = true))]
pub fn detect_markers<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    dictionary: &str,
    min_side: f64,
    error_correction: f64,
    refine: bool,
) -> PyResult<(Ids<'py>, Bound<'py, PyArray3<f64>>)> {
    let dict = Dictionary::named(dictionary).py_err(py)?;
    let options = MarkerOptions { error_correction, min_side, refine };
    let arr = gray_u8(py, image)?;
    let ro = arr.readonly();
    let (h, w) = (ro.shape()[0], ro.shape()[1]);
    let data = ro.as_slice()?;
    let found = py.detach(|| markers::detect_markers(&GrayImage::new(data, w, h)?, dict, &options)).py_err(py)?;
    Ok((ids_out(py, found.iter().map(|m| m.id)), marker_corners(py, &found)?))
}

/// Finds the chessboard corners of a ChArUco board (`cv2.aruco.CharucoBoard`: squares (cols,
/// rows) of squares, markers of `marker_ratio` times the square's side, from `dictionary`) in a
/// grayscale image, as `cv2.aruco.CharucoDetector.detectBoard`.
///
/// A corner is given where both markers beside it are found; the view may show any part of the
/// board. Returns (ids, corners, marker_ids, marker_corners): ids (M,) int64 ascending, corner id
/// k being the inner corner ((k % (cols - 1) + 1), (k // (cols - 1) + 1)) in squares on the board
/// (OpenCV's `getChessboardCorners` order); corners (M, 2) float64 pixels ((0, 0) = centre of the
/// top-left pixel); the board's markers found as `detect_markers` gives them. `legacy`: the
/// layout OpenCV drew before 4.6 for boards with an even number of rows
/// (`CharucoBoard.setLegacyPattern(True)`: the top-left square white, holding marker 0). Raises
/// InvalidArgumentError for a bad image, squares, marker_ratio, dictionary (or one with fewer
/// markers than the board) or option.
#[pyfunction]
#[pyo3(signature = (image, squares, marker_ratio, dictionary = "DICT_4X4_50", *, min_side = 10.0, error_correction = 0.6, legacy = false))]
#[allow(clippy::too_many_arguments)]
pub fn detect_charuco<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    squares: &Bound<'py, PyAny>,
    marker_ratio: f64,
    dictionary: &str,
    min_side: f64,
    error_correction: f64,
    legacy: bool,
) -> PyResult<(Ids<'py>, Bound<'py, numpy::PyArray2<f64>>, Ids<'py>, Bound<'py, PyArray3<f64>>)> {
    let (sx, sy): (Int<usize>, Int<usize>) =
        squares.extract().map_err(|_| invalid(py, "squares", "expected a pair of positive integers (cols, rows) of squares"))?;
    let dict = Dictionary::named(dictionary).py_err(py)?;
    let board = CharucoBoard { legacy, ..CharucoBoard::new(sx.0, sy.0, marker_ratio, dict).py_err(py)? };
    let options = MarkerOptions { error_correction, min_side, refine: true };
    let arr = gray_u8(py, image)?;
    let ro = arr.readonly();
    let (h, w) = (ro.shape()[0], ro.shape()[1]);
    let data = ro.as_slice()?;
    let d = py.detach(|| markers::detect_charuco(&GrayImage::new(data, w, h)?, &board, &options)).py_err(py)?;
    Ok((
        ids_out(py, d.ids.iter().copied()),
        array2(py, d.corners)?,
        ids_out(py, d.markers.iter().map(|m| m.id)),
        marker_corners(py, &d.markers)?,
    ))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(aruco_dictionaries, m)?)?;
    m.add_function(wrap_pyfunction!(detect_markers, m)?)?;
    m.add_function(wrap_pyfunction!(detect_charuco, m)?)?;
    Ok(())
}
