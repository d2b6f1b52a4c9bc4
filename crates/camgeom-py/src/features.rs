//! Bindings for local features: SIFT detection and description, descriptor matching, and the
//! pipeline from two images to a verified homography.

use crate::convert::Int;
use crate::errors::{invalid, IntoPy};
use crate::image::AnyImage;
use camgeom::features::matching::{self, Descriptor, Index, MatchOptions};
use camgeom::features::{self, Features as CoreFeatures, SiftOptions, DESCRIPTOR_LEN};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

/// Keypoints and descriptors found by :func:`detect_features`.
///
/// Attributes:
///     keypoints: (N, 5) float64, columns x, y, scale, angle, response: position in pixels
///         ((0, 0) = centre of the top-left pixel), Gaussian scale sigma in pixels (OpenCV's
///         ``size`` is 2 sigma), gradient direction in radians in [0, 2 pi) measured from +x
///         towards +y (OpenCV's degrees are 360 - angle in degrees), and |DoG| at the extremum
///         (intensities in [0, 1]).
///     points: (N, 2) float64, the first two columns of ``keypoints``.
///     descriptors: (N, 128) uint8 SIFT (or RootSIFT) descriptors, row i for keypoint i.
///     octaves: (N,) int32, the octave each was found in (-1 = the upsampled image).
#[pyclass(frozen, module = "camgeom._camgeom")]
pub struct Features {
    pub(crate) inner: CoreFeatures,
}

#[pymethods]
impl Features {
    #[getter]
    fn keypoints<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let k = &self.inner.keypoints;
        let flat: Vec<f64> = k.iter().flat_map(|p| [p.x, p.y, p.scale, p.angle, p.response]).collect();
        PyArray1::from_vec(py, flat).reshape([k.len(), 5])
    }
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let k = &self.inner.keypoints;
        let flat: Vec<f64> = k.iter().flat_map(|p| [p.x, p.y]).collect();
        PyArray1::from_vec(py, flat).reshape([k.len(), 2])
    }
    #[getter]
    fn descriptors<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u8>>> {
        let d = &self.inner.descriptors;
        PyArray1::from_vec(py, d.concat()).reshape([d.len(), DESCRIPTOR_LEN])
    }
    #[getter]
    fn octaves<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i32>> {
        PyArray1::from_vec(py, self.inner.keypoints.iter().map(|k| k.octave).collect())
    }
    fn __len__(&self) -> usize {
        self.inner.keypoints.len()
    }
    fn __repr__(&self) -> String {
        format!("Features({} keypoints)", self.inner.keypoints.len())
    }
}

fn count(py: Python<'_>, name: &str, v: Option<i64>, lo: i64, hi: i64) -> PyResult<Option<usize>> {
    match v {
        Some(x) if !(lo..=hi).contains(&x) => Err(invalid(py, name, format!("expected an integer in [{lo}, {hi}], got {x}"))),
        x => Ok(x.map(|x| x as usize)),
    }
}

/// A mask the size of the image: bool or integer (H, W), nonzero = keep.
fn mask_arg(py: Python<'_>, mask: &Bound<'_, PyAny>, w: usize, h: usize) -> PyResult<Vec<u8>> {
    let np = py.import("numpy")?;
    let a = np.call_method1("asarray", (mask,)).map_err(|_| invalid(py, "mask", "expected an array"))?;
    let kind: String = a.getattr("dtype")?.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "b" | "u" | "i") {
        return Err(invalid(py, "mask", format!("expected a bool or integer array, got dtype kind {kind:?}")));
    }
    let shape: Vec<usize> = a.getattr("shape")?.extract()?;
    if shape != [h, w] {
        return Err(invalid(py, "mask", format!("expected shape ({h}, {w}) (the image's), got {shape:?}")));
    }
    let ne = a.call_method1("__ne__", (0,))?;
    let u8a = np.call_method1("ascontiguousarray", (ne, "uint8"))?;
    let arr = u8a.cast_into::<numpy::PyArray2<u8>>()?;
    Ok(arr.readonly().as_slice()?.to_vec())
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn sift_options(
    py: Python<'_>,
    max_features: Option<i64>,
    layers: Option<i64>,
    sigma: Option<f64>,
    contrast_threshold: Option<f64>,
    edge_threshold: Option<f64>,
    upsample: Option<bool>,
    root_sift: Option<bool>,
    threads: Option<i64>,
) -> PyResult<SiftOptions> {
    let d = SiftOptions::default();
    let o = SiftOptions {
        max_features: count(py, "max_features", max_features, 0, i64::MAX)?.unwrap_or(d.max_features),
        layers: count(py, "layers", layers, 1, 8)?.unwrap_or(d.layers),
        sigma: sigma.unwrap_or(d.sigma),
        contrast_threshold: contrast_threshold.unwrap_or(d.contrast_threshold),
        edge_threshold: edge_threshold.unwrap_or(d.edge_threshold),
        upsample: upsample.unwrap_or(d.upsample),
        root_sift: root_sift.unwrap_or(d.root_sift),
        threads: count(py, "threads", threads, 0, 1024)?.unwrap_or(d.threads),
    };
    o.check().py_err(py)?;
    Ok(o)
}

pub(crate) fn detect(
    py: Python<'_>,
    image: &Bound<'_, PyAny>,
    name: &str,
    mask: Option<&Bound<'_, PyAny>>,
    o: &SiftOptions,
) -> PyResult<CoreFeatures> {
    let img = AnyImage::extract(image, name)?;
    let (w, h, _, _) = img.geometry();
    let mask = mask.map(|m| mask_arg(py, m, w, h)).transpose()?;
    let m = mask.as_deref();
    match &img {
        AnyImage::U8(i) => {
            let v = i.view();
            py.detach(|| features::detect_features(&v, m, o)).py_err(py)
        }
        AnyImage::U16(i) => {
            let v = i.view();
            py.detach(|| features::detect_features(&v, m, o)).py_err(py)
        }
        AnyImage::F32(i) => {
            let v = i.view();
            py.detach(|| features::detect_features(&v, m, o)).py_err(py)
        }
    }
}

/// Detect SIFT keypoints and compute their descriptors (Lowe 2004).
///
/// Colour images are converted to luma 0.299 R + 0.587 G + 0.114 B (BT.601, as
/// ``cv2.COLOR_RGB2GRAY``); a second or fourth channel (alpha) is ignored. uint8 and uint16
/// images are scaled to [0, 1]; float32 images are expected in [0, 1].
///
/// Args:
///     image: (H, W) or (H, W, C) uint8, uint16 or float32.
///     mask: optional (H, W) bool or integer array; keypoints whose nearest pixel is 0 are dropped.
///     max_features: keep at most this many keypoints, those of largest response (0 = all).
///     layers: scale levels per octave (default 3).
///     sigma: scale of each octave's first level (default 1.6).
///     contrast_threshold: minimum |DoG| times ``layers`` (default 0.04, OpenCV's).
///     edge_threshold: maximum ratio of principal curvatures (default 10).
///     upsample: start from the image upsampled twice (default True, Lowe's octave -1).
///     root_sift: RootSIFT descriptors (Hellinger distance as Euclidean; default False).
///     threads: worker threads, 0 = all cores (default).
///
/// Returns:
///     Features with ``keypoints`` (N, 5), ``descriptors`` (N, 128) uint8 and ``octaves``.
#[pyfunction]
#[pyo3(signature = (image, *, mask=None, max_features=None, layers=None, sigma=None, contrast_threshold=None, edge_threshold=None, upsample=None, root_sift=None, threads=None))]
#[allow(clippy::too_many_arguments)]
pub fn detect_features(
    py: Python<'_>,
    image: &Bound<'_, PyAny>,
    mask: Option<&Bound<'_, PyAny>>,
    max_features: Option<Int<i64>>,
    layers: Option<Int<i64>>,
    sigma: Option<f64>,
    contrast_threshold: Option<f64>,
    edge_threshold: Option<f64>,
    upsample: Option<bool>,
    root_sift: Option<bool>,
    threads: Option<Int<i64>>,
) -> PyResult<Features> {
    let max_features = max_features.map(|v| v.0);
    let layers = layers.map(|v| v.0);
    let threads = threads.map(|v| v.0);
    let o = sift_options(py, max_features, layers, sigma, contrast_threshold, edge_threshold, upsample, root_sift, threads)?;
    Ok(Features { inner: detect(py, image, "image", mask, &o)? })
}

/// Descriptors from a Features object or an (N, 128) uint8 array.
pub(crate) enum DescriptorsIn<'py> {
    Array(PyReadonlyArray2<'py, u8>),
    Owned(Vec<Descriptor>),
}

impl<'py> DescriptorsIn<'py> {
    pub fn extract(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Self> {
        let py = obj.py();
        if let Ok(f) = obj.cast::<Features>() {
            return Ok(DescriptorsIn::Owned(f.get().inner.descriptors.clone()));
        }
        let a = obj
            .cast::<PyArray2<u8>>()
            .map_err(|_| invalid(py, name, "expected a Features object or an (N, 128) uint8 array of descriptors"))?;
        if a.shape()[1] != DESCRIPTOR_LEN {
            return Err(invalid(py, name, format!("expected an array of shape (N, 128), got (N, {})", a.shape()[1])));
        }
        let r = a.try_readonly()?;
        if !r.is_c_contiguous() {
            let c: Vec<Descriptor> = r.as_array().rows().into_iter().map(|row| std::array::from_fn(|k| row[k])).collect();
            return Ok(DescriptorsIn::Owned(c));
        }
        Ok(DescriptorsIn::Array(r))
    }
    pub fn as_slice(&self) -> &[Descriptor] {
        match self {
            DescriptorsIn::Owned(v) => v,
            DescriptorsIn::Array(a) => {
                let flat = a.as_slice().expect("checked contiguous");
                // SAFETY: [u8; 128] has size 128 and alignment 1; the buffer holds n * 128 bytes.
                unsafe { std::slice::from_raw_parts(flat.as_ptr() as *const Descriptor, flat.len() / DESCRIPTOR_LEN) }
            }
        }
    }
}

fn index_arg(py: Python<'_>, index: &str, trees: Option<i64>, checks: Option<i64>) -> PyResult<Index> {
    let trees = count(py, "trees", trees, 1, 64)?;
    let checks = count(py, "checks", checks, 1, i64::MAX)?;
    let forest = Index::KdForest { trees: trees.unwrap_or(4), checks: checks.unwrap_or(128) };
    if index != "kdtree" && (trees.is_some() || checks.is_some()) {
        return Err(invalid(py, "index", "trees and checks apply to index=\"kdtree\" only"));
    }
    match index {
        "auto" => Ok(Index::Auto),
        "brute" => Ok(Index::BruteForce),
        "kdtree" => Ok(forest),
        s => Err(invalid(py, "index", format!("expected \"auto\", \"brute\" or \"kdtree\", got {s:?}"))),
    }
}

/// Matches between two sets of descriptors (see :func:`match_features`).
///
/// Attributes:
///     indices: (M, 2) int64: row ``(i, j)`` matches query descriptor i to train descriptor j.
///     distances: (M,) float64 Euclidean distances between the matched descriptors.
#[pyclass(frozen, module = "camgeom._camgeom")]
pub struct Matches {
    pub(crate) inner: Vec<matching::Match>,
}

#[pymethods]
impl Matches {
    #[getter]
    fn indices<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i64>>> {
        let flat: Vec<i64> = self.inner.iter().flat_map(|m| [m.query as i64, m.train as i64]).collect();
        PyArray1::from_vec(py, flat).reshape([self.inner.len(), 2])
    }
    #[getter]
    fn distances<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.iter().map(|m| m.distance).collect())
    }
    fn __len__(&self) -> usize {
        self.inner.len()
    }
    fn __repr__(&self) -> String {
        format!("Matches({} matches)", self.inner.len())
    }
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn match_options(
    py: Python<'_>,
    ratio: Option<f64>,
    mutual: Option<bool>,
    index: &str,
    trees: Option<i64>,
    checks: Option<i64>,
    seed: Option<i64>,
    threads: Option<i64>,
) -> PyResult<MatchOptions> {
    let d = MatchOptions::default();
    Ok(MatchOptions {
        ratio: ratio.unwrap_or(d.ratio),
        mutual: mutual.unwrap_or(d.mutual),
        index: index_arg(py, index, trees, checks)?,
        seed: count(py, "seed", seed, 0, i64::MAX)?.map_or(d.seed, |s| s as u64),
        threads: count(py, "threads", threads, 0, 1024)?.unwrap_or(d.threads),
    })
}

/// Match descriptors by nearest neighbour with Lowe's ratio test.
///
/// Args:
///     query, train: Features objects or (N, 128) uint8 descriptor arrays.
///     ratio: keep a match if its distance is below ``ratio`` times the second nearest's
///         (default 0.8; 1 = no test).
///     mutual: also require the query to be the nearest of its train descriptor (default False).
///     index: ``"brute"`` (exact), ``"kdtree"`` (randomized kd-forest, approximate) or
///         ``"auto"`` (default: brute force up to 25 million pairs, the forest beyond).
///     trees, checks: ``"kdtree"`` only: trees (default 4) and descriptors examined per query
///         (default 128).
///     seed: seed of the forest's random splits (default 0).
///     threads: worker threads, 0 = all cores (default).
///
/// Returns:
///     Matches with ``indices`` (M, 2) and ``distances`` (M,), in query order.
#[pyfunction]
#[pyo3(signature = (query, train, *, ratio=None, mutual=None, index="auto", trees=None, checks=None, seed=None, threads=None))]
#[allow(clippy::too_many_arguments)]
pub fn match_features(
    py: Python<'_>,
    query: &Bound<'_, PyAny>,
    train: &Bound<'_, PyAny>,
    ratio: Option<f64>,
    mutual: Option<bool>,
    index: &str,
    trees: Option<Int<i64>>,
    checks: Option<Int<i64>>,
    seed: Option<Int<i64>>,
    threads: Option<Int<i64>>,
) -> PyResult<Matches> {
    let trees = trees.map(|v| v.0);
    let checks = checks.map(|v| v.0);
    let seed = seed.map(|v| v.0);
    let threads = threads.map(|v| v.0);
    let q = DescriptorsIn::extract(query, "query")?;
    let t = DescriptorsIn::extract(train, "train")?;
    let o = match_options(py, ratio, mutual, index, trees, checks, seed, threads)?;
    let (qs, ts) = (q.as_slice(), t.as_slice());
    let m = py.detach(|| matching::match_descriptors(qs, ts, &o)).py_err(py)?;
    Ok(Matches { inner: m })
}

/// The k nearest train descriptors of every query descriptor.
///
/// Returns:
///     (indices, distances): (N, k) int64 and float64, nearest first; where ``train`` has fewer
///     than k descriptors the missing entries are -1 and inf.
#[pyfunction]
#[pyo3(signature = (query, train, k = Int(2), *, index="auto", trees=None, checks=None, threads=None))]
#[allow(clippy::too_many_arguments)]
pub fn knn_match<'py>(
    py: Python<'py>,
    query: &Bound<'py, PyAny>,
    train: &Bound<'py, PyAny>,
    k: Int<i64>,
    index: &str,
    trees: Option<Int<i64>>,
    checks: Option<Int<i64>>,
    threads: Option<Int<i64>>,
) -> PyResult<(Bound<'py, PyArray2<i64>>, Bound<'py, PyArray2<f64>>)> {
    let k = k.0;
    let trees = trees.map(|v| v.0);
    let checks = checks.map(|v| v.0);
    let threads = threads.map(|v| v.0);
    let q = DescriptorsIn::extract(query, "query")?;
    let t = DescriptorsIn::extract(train, "train")?;
    let k = count(py, "k", Some(k), 1, 64)?.unwrap_or(2);
    let index = index_arg(py, index, trees, checks)?;
    let threads = count(py, "threads", threads, 0, 1024)?.unwrap_or(0);
    let (qs, ts) = (q.as_slice(), t.as_slice());
    let nb = py.detach(|| matching::knn_match(qs, ts, k, index, threads)).py_err(py)?;
    let n = nb.len();
    let mut idx = vec![-1i64; n * k];
    let mut dist = vec![f64::INFINITY; n * k];
    for (i, row) in nb.iter().enumerate() {
        for (c, &(j, d)) in row.iter().enumerate() {
            idx[i * k + c] = j as i64;
            dist[i * k + c] = d;
        }
    }
    Ok((PyArray1::from_vec(py, idx).reshape([n, k])?, PyArray1::from_vec(py, dist).reshape([n, k])?))
}

/// The result of :func:`homography_from_images`.
///
/// Attributes:
///     dst_from_src: (3, 3) float64 homography, x_dst ~ H x_src (pixels, H[2, 2] = 1).
///     fit: the HomographyFit (``inliers`` is over ``matches``).
///     inliers: (M,) bool, matches consistent with H within the threshold.
///     num_inliers, rms_error, threshold: as in ``fit``.
///     matches: Matches from source (query) to destination (train) keypoints.
///     src_points, dst_points: (M, 2) float64 keypoint positions of every match.
///     src_features, dst_features: the Features of both images.
#[pyclass(frozen, module = "camgeom._camgeom")]
pub struct ImageHomography {
    inner: camgeom::features::pipeline::ImageHomography,
}

impl ImageHomography {
    fn points(&self, src: bool) -> Vec<[f64; 2]> {
        let r = &self.inner;
        r.matches
            .iter()
            .map(|m| {
                let k = if src { r.src_features.keypoints[m.query] } else { r.dst_features.keypoints[m.train] };
                [k.x, k.y]
            })
            .collect()
    }
}

#[pymethods]
impl ImageHomography {
    #[getter]
    fn dst_from_src<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        crate::convert::matrix_out(py, &self.inner.fit.dst_from_src)
    }
    #[getter]
    fn fit(&self) -> crate::homography::HomographyFit {
        crate::homography::HomographyFit { fit: self.inner.fit.clone(), method: "ransac" }
    }
    #[getter]
    fn inliers<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        PyArray1::from_vec(py, self.inner.fit.inliers.clone())
    }
    #[getter]
    fn num_inliers(&self) -> usize {
        self.inner.fit.num_inliers
    }
    #[getter]
    fn rms_error(&self) -> f64 {
        self.inner.fit.rms_error
    }
    #[getter]
    fn threshold(&self) -> Option<f64> {
        self.inner.fit.threshold
    }
    #[getter]
    fn matches(&self) -> Matches {
        Matches { inner: self.inner.matches.clone() }
    }
    #[getter]
    fn src_points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        crate::convert::array2(py, self.points(true))
    }
    #[getter]
    fn dst_points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        crate::convert::array2(py, self.points(false))
    }
    #[getter]
    fn src_features(&self) -> Features {
        Features { inner: self.inner.src_features.clone() }
    }
    #[getter]
    fn dst_features(&self) -> Features {
        Features { inner: self.inner.dst_features.clone() }
    }
    fn __repr__(&self) -> String {
        format!(
            "ImageHomography(num_inliers={}/{} matches, rms_error={:.4} px, keypoints {} and {})",
            self.inner.fit.num_inliers,
            self.inner.matches.len(),
            self.inner.fit.rms_error,
            self.inner.src_features.keypoints.len(),
            self.inner.dst_features.keypoints.len()
        )
    }
}

macro_rules! with_view {
    ($img:expr, |$v:ident| $body:expr) => {
        match $img {
            AnyImage::U8(i) => {
                let $v = i.view();
                $body
            }
            AnyImage::U16(i) => {
                let $v = i.view();
                $body
            }
            AnyImage::F32(i) => {
                let $v = i.view();
                $body
            }
        }
    };
}

/// The homography ``dst_from_src`` between two photographs of a plane, from the images alone:
/// SIFT features in both, nearest-neighbour matches with the ratio test, then the robust fit of
/// :func:`find_homography` (``method="ransac"``: MAGSAC++ scoring, the noise scale re-estimated
/// for the final refit, and a significance test that refuses a consensus no larger than chance).
///
/// Args:
///     src, dst: images ((H, W) or (H, W, C), uint8, uint16 or float32); H maps src pixels to
///         dst pixels.
///     threshold: largest transfer error of an inlier, destination pixels (default 3).
///     confidence, max_iterations, seed: as in :func:`find_homography`.
///     ratio, mutual: as in :func:`match_features` (default 0.8, False).
///     max_features, root_sift, upsample: as in :func:`detect_features`.
///     threads: worker threads, 0 = all cores (default).
///
/// Raises:
///     NotEnoughPointsError: fewer than 4 matches.
///     NoConsensusError: no homography supported by more matches than chance.
#[pyfunction]
#[pyo3(signature = (src, dst, *, threshold=None, confidence=None, max_iterations=None, seed=None, ratio=None, mutual=None, max_features=None, root_sift=None, upsample=None, threads=None))]
#[allow(clippy::too_many_arguments)]
pub fn homography_from_images(
    py: Python<'_>,
    src: &Bound<'_, PyAny>,
    dst: &Bound<'_, PyAny>,
    threshold: Option<f64>,
    confidence: Option<f64>,
    max_iterations: Option<Int<i64>>,
    seed: Option<Int<i64>>,
    ratio: Option<f64>,
    mutual: Option<bool>,
    max_features: Option<Int<i64>>,
    root_sift: Option<bool>,
    upsample: Option<bool>,
    threads: Option<Int<i64>>,
) -> PyResult<ImageHomography> {
    let max_iterations = max_iterations.map(|v| v.0);
    let seed = seed.map(|v| v.0);
    let max_features = max_features.map(|v| v.0);
    let threads = threads.map(|v| v.0);
    let sift = sift_options(py, max_features, None, None, None, None, upsample, root_sift, threads)?;
    let matching = match_options(py, ratio, mutual, "auto", None, None, None, threads)?;
    let ransac = crate::homography::ransac_options(py, threshold, confidence, max_iterations, seed)?;
    let a = AnyImage::extract(src, "src")?;
    let b = AnyImage::extract(dst, "dst")?;
    let r = with_view!(&a, |va| with_view!(&b, |vb| py
        .detach(|| camgeom::features::pipeline::homography_from_images(&va, &vb, &sift, &matching, &ransac))));
    Ok(ImageHomography { inner: r.py_err(py)? })
}

/// Free the scale-space buffers :func:`detect_features` keeps between calls (up to 320 MB, about
/// two 1000 x 1000 images' worth; reused, they save faulting in fresh memory, a fifth of a
/// detection's time) and return the number of bytes freed. Later detections allocate afresh
/// and keep their buffers again. Safe at any time, also while other threads detect.
#[pyfunction]
pub fn release_feature_buffers(py: Python<'_>) -> usize {
    py.detach(features::release_feature_buffers)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<ImageHomography>()?;
    m.add_function(wrap_pyfunction!(homography_from_images, m)?)?;
    m.add_class::<Features>()?;
    m.add_class::<Matches>()?;
    m.add_function(wrap_pyfunction!(detect_features, m)?)?;
    m.add_function(wrap_pyfunction!(release_feature_buffers, m)?)?;
    m.add_function(wrap_pyfunction!(match_features, m)?)?;
    m.add_function(wrap_pyfunction!(knn_match, m)?)?;
    Ok(())
}
