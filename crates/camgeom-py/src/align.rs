//! Bindings for aligning N images from pairwise correspondences.

use crate::convert::Int;
use crate::convert::Points;
use crate::errors::{invalid, IntoPy};
use camgeom::align::{self as core, AlignOptions, Exclusion, Matches, Motion};
use camgeom::ransac::RansacOptions;
use nalgebra::Matrix3;
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyList;

/// A stack of optional 3x3 matrices as an (N, 3, 3) float64 array, NaN for the missing ones.
fn stack<'py>(py: Python<'py>, ms: &[Option<Matrix3<f64>>]) -> PyResult<Bound<'py, PyAny>> {
    let mut flat = Vec::with_capacity(ms.len() * 9);
    for m in ms {
        for r in 0..3 {
            for c in 0..3 {
                flat.push(m.map_or(f64::NAN, |m| m[(r, c)]));
            }
        }
    }
    Ok(PyArray1::from_vec(py, flat).reshape([ms.len(), 3, 3])?.into_any())
}

/// The result of :func:`align_images`.
///
/// Attributes:
///     motion: 'planar' or 'rotation'.
///     reference: index of the reference image.
///     ref_from_image: (N, 3, 3) float64: image k's pixels on the reference's plane (x_ref ~ H
///         x_k, pixels; with 'rotation', the reference camera's view of the same directions,
///         K R_ref R_k^T K^-1); NaN for images left out.
///     aligned: (N,) bool: the images of the aligned component.
///     rotations: (N, 3, 3) float64 ``cam_from_world`` rotations (world = the reference
///         camera's frame) with 'rotation', NaN otherwise and for images left out.
///     focal: the focal length in pixels with 'rotation', else None.
///     left_out: list of (index, reason, images): reason 'no verified pair' (images empty) or
///         'separate component' (images: that component's indices, itself included).
///     pairs: list of (i, j, matches, inliers, verified, rms): each input pair, rms the RMS of
///         its inliers' residuals after adjustment (pixels; None where not adjusted).
///     tree: list of (i, j): the spanning tree of the initial estimate.
///     initial_rms, rms: RMS of all inlier residuals before and after adjustment, pixels.
///     iterations: bundle adjustment iterations.
#[pyclass(frozen, module = "camgeom._camgeom")]
pub struct AlignmentResult {
    a: core::Alignment,
}

#[pymethods]
impl AlignmentResult {
    #[getter]
    fn motion(&self) -> &'static str {
        match self.a.motion {
            Motion::Planar => "planar",
            Motion::Rotation => "rotation",
        }
    }
    #[getter]
    fn reference(&self) -> usize {
        self.a.reference
    }
    #[getter]
    fn ref_from_image<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        stack(py, &self.a.ref_from_image)
    }
    #[getter]
    fn aligned<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        PyArray1::from_vec(py, self.a.ref_from_image.iter().map(|h| h.is_some()).collect())
    }
    #[getter]
    fn rotations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        stack(py, &self.a.rotations)
    }
    #[getter]
    fn focal(&self) -> Option<f64> {
        self.a.focal
    }
    #[getter]
    fn left_out<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let items: Vec<(usize, &str, Vec<usize>)> = self
            .a
            .left_out
            .iter()
            .map(|(k, e)| match e {
                Exclusion::NoVerifiedPair => (*k, "no verified pair", vec![]),
                Exclusion::SeparateComponent(c) => (*k, "separate component", c.clone()),
            })
            .collect();
        PyList::new(py, items)
    }
    #[getter]
    fn pairs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        PyList::new(py, self.a.pairs.iter().map(|p| (p.i, p.j, p.matches, p.inliers, p.verified, p.rms)))
    }
    #[getter]
    fn tree<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        PyList::new(py, self.a.tree.iter().copied())
    }
    #[getter]
    fn initial_rms(&self) -> f64 {
        self.a.initial_rms
    }
    #[getter]
    fn rms(&self) -> f64 {
        self.a.rms
    }
    #[getter]
    fn iterations(&self) -> usize {
        self.a.iterations
    }
    fn __repr__(&self) -> String {
        let n = self.a.ref_from_image.len();
        let aligned = self.a.ref_from_image.iter().filter(|h| h.is_some()).count();
        format!("AlignmentResult({aligned}/{n} images aligned on image {}, rms {:.3} px)", self.a.reference, self.a.rms)
    }
}

/// Align N images from pairwise correspondences: verify each pair (RANSAC homography, Brown &
/// Lowe's inlier test), keep the connected component of the match graph holding the reference
/// (others are left out, with the reason), chain initial homographies along the maximum
/// spanning tree from the reference, then refine all of them at once over every verified inlier
/// with a robust (Huber) loss, so that loops close.
///
/// Args:
///     sizes: N (width, height) pairs.
///     matches: sequence of (i, j, points_i, points_j): matched pixels of images i and j, (M, 2)
///         arrays each (pixel (0, 0) = centre of the top-left pixel), outliers allowed.
///     motion: 'planar' (views of one plane; the default) or 'rotation' (a camera turning about
///         its centre: a rotation per image and one focal length, estimated from the pairs'
///         homographies then refined with the rotations; principal points at the image centres,
///         square pixels, no distortion).
///     reference: the reference image; None: the centre of the match graph's spanning tree.
///     threshold: each pair's RANSAC inlier threshold, pixels (default 3).
///     seed: RANSAC seed (default 0).
///     min_inliers: fewest inliers of a verified pair (default 12), besides Brown & Lowe's
///         8 + 0.3 x matches.
///     loss_scale: Huber scale of the adjustment, pixels (default 1.5).
///     max_iterations: adjustment iterations, at most (default 100).
///
/// Returns:
///     AlignmentResult.
///
/// Raises:
///     InvalidArgumentError: bad sizes, pairs (indices, shapes, non-finite points) or options.
///     NoConsensusError: no pair is verified (with the reference, if given).
#[pyfunction]
#[pyo3(signature = (sizes, matches, *, motion = None, reference = None, threshold = None, seed = None, min_inliers = None,
    loss_scale = None, max_iterations = None))]
#[allow(clippy::too_many_arguments)]
fn align_images(
    py: Python<'_>,
    sizes: &Bound<'_, PyAny>,
    matches: &Bound<'_, PyAny>,
    motion: Option<&str>,
    reference: Option<Int<i64>>,
    threshold: Option<f64>,
    seed: Option<Int<i64>>,
    min_inliers: Option<Int<i64>>,
    loss_scale: Option<f64>,
    max_iterations: Option<Int<i64>>,
) -> PyResult<AlignmentResult> {
    let reference = reference.map(|v| v.0);
    let seed = seed.map(|v| v.0);
    let min_inliers = min_inliers.map(|v| v.0);
    let max_iterations = max_iterations.map(|v| v.0);
    let d = AlignOptions::default();
    let sizes: Vec<(i64, i64)> = sizes.extract().map_err(|_| invalid(py, "sizes", "expected a sequence of (width, height) integers"))?;
    if let Some(k) = sizes.iter().position(|&(w, h)| w <= 0 || h <= 0) {
        return Err(invalid(py, "sizes", format!("expected positive sizes, size {k} is {:?}", sizes[k])));
    }
    let sizes: Vec<(usize, usize)> = sizes.into_iter().map(|(w, h)| (w as usize, h as usize)).collect();
    let non_negative = |name: &str, v: Option<i64>| -> PyResult<Option<u64>> {
        match v {
            Some(x) if x < 0 => Err(invalid(py, name, format!("expected a non-negative integer, got {x}"))),
            x => Ok(x.map(|x| x as u64)),
        }
    };
    let reference = non_negative("reference", reference)?.map(|r| r as usize);
    let seed = non_negative("seed", seed)?;
    let min_inliers = non_negative("min_inliers", min_inliers)?.map(|v| v as usize);
    let max_iterations = non_negative("max_iterations", max_iterations)?.map(|v| v as usize);
    let motion = match motion {
        None => d.motion,
        Some("planar") => Motion::Planar,
        Some("rotation") => Motion::Rotation,
        Some(other) => return Err(invalid(py, "motion", format!("expected 'planar' or 'rotation', got {other:?}"))),
    };
    let items: Vec<Bound<'_, PyAny>> = matches
        .try_iter()
        .map_err(|_| invalid(py, "matches", "expected a sequence of (i, j, points_i, points_j)"))?
        .collect::<PyResult<_>>()?;
    let mut held = Vec::with_capacity(items.len());
    for (k, item) in items.iter().enumerate() {
        let (i, j, a, b): (usize, usize, Bound<'_, PyAny>, Bound<'_, PyAny>) =
            item.extract().map_err(|_| invalid(py, &format!("matches[{k}]"), "expected (i, j, points_i, points_j)"))?;
        held.push((
            i,
            j,
            Points::<2>::extract(&a, &format!("matches[{k}] points_i"))?,
            Points::<2>::extract(&b, &format!("matches[{k}] points_j"))?,
        ));
    }
    let m: Vec<Matches> =
        held.iter().map(|(i, j, a, b)| Matches { i: *i, j: *j, points_i: a.as_slice(), points_j: b.as_slice() }).collect();
    let options = AlignOptions {
        motion,
        reference,
        ransac: RansacOptions { threshold: threshold.unwrap_or(d.ransac.threshold), seed: seed.unwrap_or(d.ransac.seed), ..d.ransac },
        min_inliers: min_inliers.unwrap_or(d.min_inliers),
        loss_scale: loss_scale.unwrap_or(d.loss_scale),
        max_iterations: max_iterations.unwrap_or(d.max_iterations),
    };
    let a = py.detach(|| core::align(&sizes, &m, &options)).py_err(py)?;
    Ok(AlignmentResult { a })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<AlignmentResult>()?;
    m.add_function(wrap_pyfunction!(align_images, m)?)?;
    Ok(())
}
