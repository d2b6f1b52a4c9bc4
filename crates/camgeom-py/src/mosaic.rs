//! Bindings for mosaics: numpy images in, the RGBA (or gray+alpha) canvas and its offset out.

use crate::convert::matrix3;
use crate::errors::{invalid, IntoPy};
use camgeom::mosaic::{self as core, Blend, GainCompensation, MosaicOptions, Seams, Stage};
use crate::image::{image_out, AnyImage, SampleType};
use camgeom::warp::{ImageView, Interpolation};
use nalgebra::Matrix3;
use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use std::sync::Mutex;

/// The result of `mosaic`.
///
/// Attributes:
///     image: (H, W, C + 1) array of the input dtype: the colour channels (C = 1 for gray or
///         gray+alpha inputs, 3 for RGB or RGBA) then alpha, full range (255, 65535 or 1.0) where
///         an image covers the pixel and 0 elsewhere (colour 0 there too).
///     offset: (x, y) integers: canvas pixel (u, v) is reference pixel (u + x, v + y), i.e.
///         canvas = reference - offset.
///     gains: (N, K) float64 array: the gain applied to each image (K = C per channel, K = 1 for
///         one gain per image); all ones without gain compensation.
///     canvas_from_image: (N, 3, 3) float64 array: where each image's pixels land on the canvas.
#[pyclass(frozen, module = "camgeom._camgeom")]
pub struct MosaicResult {
    #[pyo3(get)]
    image: Py<PyAny>,
    #[pyo3(get)]
    offset: (i64, i64),
    #[pyo3(get)]
    gains: Py<PyAny>,
    #[pyo3(get)]
    canvas_from_image: Py<PyAny>,
}

#[pymethods]
impl MosaicResult {
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let shape: Vec<usize> = self.image.bind(py).getattr("shape")?.extract()?;
        Ok(format!("MosaicResult(image shape {shape:?}, offset {:?})", self.offset))
    }
}

/// Call a Python progress callable from any thread; keep its first exception for later.
struct PyProgress {
    callback: Py<PyAny>,
    error: Mutex<Option<PyErr>>,
}

impl PyProgress {
    fn call(&self, stage: Stage, done: usize, total: usize) {
        let mut err = self.error.lock().unwrap_or_else(|e| e.into_inner());
        if err.is_some() {
            return;
        }
        Python::attach(|py| {
            if let Err(e) = self.callback.call1(py, (done, total, stage.name())) {
                *err = Some(e);
            }
        });
    }
}

fn run<T: SampleType>(
    py: Python<'_>,
    images: &[AnyImage<'_>],
    homographies: Vec<Matrix3<f64>>,
    options: MosaicOptions,
    progress: Option<&PyProgress>,
) -> PyResult<MosaicResult> {
    let views = images
        .iter()
        .enumerate()
        .map(|(i, im)| {
            T::typed(im).map(|t| t.view()).ok_or_else(|| {
                invalid(
                    py,
                    &format!("images[{i}]"),
                    format!("expected the dtype of images[0] ({}), got {}", images[0].dtype_name(), im.dtype_name()),
                )
            })
        })
        .collect::<PyResult<Vec<ImageView<T>>>>()?;
    let cb = |s: Stage, d: usize, t: usize| {
        if let Some(p) = progress {
            p.call(s, d, t)
        }
    };
    let result = py.detach(|| core::mosaic(&views, &homographies, &options, Some(&cb)));
    if let Some(p) = progress {
        if let Some(e) = p.error.lock().unwrap_or_else(|e| e.into_inner()).take() {
            return Err(e);
        }
    }
    let m = result.py_err(py)?;
    // A flattened gray mosaic is (H, W), like a gray input.
    let channel_axis = m.image.channels() > 1;
    let image = image_out(py, m.image, channel_axis)?;
    let k = m.gains.first().map_or(1, |g| g.len());
    let gains = PyArray1::from_vec(py, m.gains.concat()).reshape([m.gains.len(), k])?;
    let n = m.canvas_from_image.len();
    let mut flat = Vec::with_capacity(n * 9);
    for hm in &m.canvas_from_image {
        for r in 0..3 {
            for c in 0..3 {
                flat.push(hm[(r, c)]);
            }
        }
    }
    let canvas_from_image = PyArray1::from_vec(py, flat).reshape([n, 3, 3])?;
    Ok(MosaicResult {
        image: image.unbind(),
        offset: (m.offset[0], m.offset[1]),
        gains: gains.into_any().unbind(),
        canvas_from_image: canvas_from_image.into_any().unbind(),
    })
}

/// `gain_compensation`: a flag or a mode name.
#[derive(FromPyObject)]
pub enum GainArg {
    #[pyo3(transparent)]
    Flag(bool),
    #[pyo3(transparent)]
    Mode(String),
}

fn parse_blend(py: Python<'_>, blend: &str, levels: usize) -> PyResult<Blend> {
    Ok(match blend {
        "first" => Blend::First,
        "last" => Blend::Last,
        "average" => Blend::Average,
        "feather" => Blend::Feather,
        "multiband" => Blend::MultiBand { levels },
        other => {
            return Err(invalid(py, "blend", format!("expected 'first', 'last', 'average', 'feather' or 'multiband', got {other:?}")))
        }
    })
}

fn parse_seams(py: Python<'_>, seams: Option<&str>) -> PyResult<Option<Seams>> {
    Ok(match seams {
        None => None,
        Some("none") => Some(Seams::None),
        Some("distance") => Some(Seams::Distance),
        Some("graphcut") => Some(Seams::GraphCut),
        Some(other) => return Err(invalid(py, "seams", format!("expected None, 'none', 'distance' or 'graphcut', got {other:?}"))),
    })
}

fn parse_gain(py: Python<'_>, gain: &GainArg) -> PyResult<GainCompensation> {
    match gain {
        GainArg::Flag(false) => Ok(GainCompensation::Off),
        GainArg::Flag(true) => Ok(GainCompensation::PerImage),
        GainArg::Mode(m) => match m.as_str() {
            "image" => Ok(GainCompensation::PerImage),
            "channel" => Ok(GainCompensation::PerChannel),
            other => Err(invalid(py, "gain_compensation", format!("expected False, True, 'image' or 'channel', got {other:?}"))),
        },
    }
}

fn parse_interpolation(py: Python<'_>, s: &str) -> PyResult<Interpolation> {
    match s {
        "nearest" => Ok(Interpolation::Nearest),
        "bilinear" => Ok(Interpolation::Bilinear),
        "bicubic" => Ok(Interpolation::Bicubic),
        other => Err(invalid(py, "interpolation", format!("expected 'nearest', 'bilinear' or 'bicubic', got {other:?}"))),
    }
}

/// Mosaic of N images on the plane of a reference image.
///
/// Image i is mapped to the reference plane by ``homographies[i]`` (``ref_from_image``, 3x3,
/// pixels: x_ref ~ H x_i; pixel (0, 0) is the centre of the top-left pixel). The canvas is the
/// smallest pixel rectangle of the reference plane holding every pixel centre of the union of
/// the footprints (an image of w x h pixels covers [-0.5, w - 0.5) x [-0.5, h - 0.5) of its own
/// plane); ``result.offset`` gives where it lies: canvas = reference - offset.
///
/// Args:
///     images: sequence of (H, W) or (H, W, C) arrays, C in 1..4, all uint8, all uint16 or all
///         float32, all gray (C = 1, 2) or all colour (C = 3, 4). With ``use_alpha``, the last
///         channel of 2- and 4-channel images is alpha: only pixels with alpha >= half the full
///         range belong to the footprint (otherwise alpha is ignored).
///     homographies: N 3x3 arrays (or an (N, 3, 3) array), ``ref_from_image``.
///     blend: overlapping pixels take 'first' (the first image covering them, in input order),
///         'last', 'average', 'feather' (the default: mean weighted by each image's distance, in
///         canvas pixels, to its footprint's edge, plus 1/2) or 'multiband' (Burt-Adelson
///         Laplacian pyramids with ``levels`` levels; the seam masks, blurred per band, weight
///         the bands).
///     levels: multiband pyramid levels, 1 to 7 (default 5).
///     seams: how overlaps are divided: 'none' (every image keeps its whole footprint; overlaps
///         are blended throughout), 'distance' (each pixel to the covering image farthest from
///         its edge: the seam runs along the middle of the overlap), 'graphcut' (minimum cuts
///         on the images' colour and gradient differences, found on a canvas downsampled to at
///         most 0.1 megapixel: the seams run where the images agree, around what moved); None:
///         'distance' for 'multiband', 'none' otherwise. 'first' and 'last' ignore seams.
///     gain_compensation: False (the default), True or 'image' (one gain per image, on the mean
///         of the channels), 'channel' (one gain per image and channel): Brown & Lowe's least
///         squares over the overlaps' means (sampled every pixel up to 2^20 canvas pixels, on a
///         coarser grid beyond).
///     gain_sigma_n: intensity noise of the gain objective, as a fraction of the full range
///         (default Brown & Lowe's 10/255).
///     gain_sigma_g: spread of the gains about 1 (default Brown & Lowe's 0.1). It also pulls
///         gain ratios towards 1; a larger value follows the data more closely.
///     interpolation: 'nearest', 'bilinear' (the default) or 'bicubic'.
///     reference: if given, the index of the image whose plane is the canvas: the homographies
///         may then map to any common plane (they are re-expressed as H[reference]^-1 H[i]).
///     use_alpha: read the alpha of 2- and 4-channel images (see ``images``; default True).
///     alpha: give the output an alpha channel (coverage); False: the colour channels only,
///         black where no image covers the canvas (for formats without alpha, such as JPEG).
///     tile_size: side of the square tiles the canvas is made in (16 to 4096 pixels; None: 256,
///         512 for 'multiband'). Memory is the output plus a few tiles' buffers per thread.
///     progress: a callable ``progress(done, total, stage)`` called as each stage advances
///         ('gains', 'seams', 'blend'; ``done`` counts up to ``total`` within a stage), from any
///         thread but never concurrently; an exception it raises is re-raised once the mosaic is
///         done.
///
/// Returns:
///     MosaicResult with ``image`` ((H, W, C + 1), alpha = coverage; (H, W, C) or (H, W) without
///     alpha), ``offset`` ((x, y)),
///     ``gains`` and ``canvas_from_image``.
#[pyfunction]
#[pyo3(signature = (images, homographies, *, blend = None, levels = None, seams = None, gain_compensation = None,
    gain_sigma_n = None, gain_sigma_g = None, interpolation = None, reference = None,
    use_alpha = None, alpha = None, tile_size = None, progress = None),
    text_signature = "(images, homographies, *, blend=None, levels=None, seams=None, gain_compensation=None, \
        gain_sigma_n=None, gain_sigma_g=None, interpolation=None, reference=None, use_alpha=None, alpha=None, \
        tile_size=None, progress=None)")]
#[allow(clippy::too_many_arguments)]
fn mosaic(
    py: Python<'_>,
    images: &Bound<'_, PyAny>,
    homographies: &Bound<'_, PyAny>,
    blend: Option<&str>,
    levels: Option<usize>,
    seams: Option<&str>,
    gain_compensation: Option<GainArg>,
    gain_sigma_n: Option<f64>,
    gain_sigma_g: Option<f64>,
    interpolation: Option<&str>,
    reference: Option<usize>,
    use_alpha: Option<bool>,
    alpha: Option<bool>,
    tile_size: Option<usize>,
    progress: Option<Py<PyAny>>,
) -> PyResult<MosaicResult> {
    let items: Vec<Bound<'_, PyAny>> = images
        .try_iter()
        .map_err(|_| invalid(py, "images", "expected a sequence of arrays"))?
        .collect::<PyResult<_>>()?;
    let hs: Vec<Bound<'_, PyAny>> = homographies
        .try_iter()
        .map_err(|_| invalid(py, "homographies", "expected a sequence of 3x3 arrays"))?
        .collect::<PyResult<_>>()?;
    if items.is_empty() {
        return Err(invalid(py, "images", "expected at least one image"));
    }
    if hs.len() != items.len() {
        return Err(invalid(py, "homographies", format!("expected one per image ({}), got {}", items.len(), hs.len())));
    }
    let hs = hs
        .iter()
        .enumerate()
        .map(|(i, h)| matrix3(h, &format!("homographies[{i}]")))
        .collect::<PyResult<Vec<_>>>()?;
    let d = MosaicOptions::default();
    let options = MosaicOptions {
        blend: match blend {
            Some(b) => parse_blend(py, b, levels.unwrap_or(core::DEFAULT_LEVELS))?,
            None => d.blend,
        },
        seams: parse_seams(py, seams)?,
        gain: match &gain_compensation {
            Some(g) => parse_gain(py, g)?,
            None => d.gain,
        },
        gain_sigma_n: gain_sigma_n.unwrap_or(d.gain_sigma_n),
        gain_sigma_g: gain_sigma_g.unwrap_or(d.gain_sigma_g),
        interpolation: match interpolation {
            Some(i) => parse_interpolation(py, i)?,
            None => d.interpolation,
        },
        reference,
        use_alpha: use_alpha.unwrap_or(d.use_alpha),
        output_alpha: alpha.unwrap_or(d.output_alpha),
        tile_size,
        ..d
    };
    if let Some(cb) = &progress {
        if !cb.bind(py).is_callable() {
            return Err(invalid(py, "progress", "expected a callable progress(done, total) or None"));
        }
    }
    let progress = progress.map(|callback| PyProgress { callback, error: Mutex::new(None) });
    let images = items
        .iter()
        .enumerate()
        .map(|(i, im)| AnyImage::extract(im, &format!("images[{i}]")))
        .collect::<PyResult<Vec<_>>>()?;
    let p = progress.as_ref();
    match &images[0] {
        AnyImage::U8(_) => run::<u8>(py, &images, hs, options, p),
        AnyImage::U16(_) => run::<u16>(py, &images, hs, options, p),
        AnyImage::F32(_) => run::<f32>(py, &images, hs, options, p),
    }
}

/// Feather weights of a footprint mask: the Euclidean distance, in pixels, from each pixel of
/// ``mask`` to the nearest pixel outside it (pixels beyond the array count as outside), as
/// float32; 0 outside the mask, 1 along its edge. ``mosaic(..., blend='feather')`` weights each
/// image by these distances computed on its footprint in the canvas.
///
/// Args:
///     mask: (H, W) bool array.
#[pyfunction]
fn feather_weights<'py>(py: Python<'py>, mask: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let arr = py.import("numpy")?.call_method1("ascontiguousarray", (mask,))?;
    let arr = arr
        .cast_into::<PyArrayDyn<bool>>()
        .map_err(|_| invalid(py, "mask", "expected a bool array"))?;
    let shape = arr.shape().to_vec();
    let [h, w] = shape[..] else {
        return Err(invalid(py, "mask", format!("expected an (H, W) array, got shape {shape:?}")));
    };
    let ro = arr.readonly();
    let m = ro.as_slice()?;
    let d = py.detach(|| core::distance_to_outside(m, w, h));
    Ok(PyArray1::from_vec(py, d).reshape([h, w])?.into_any())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<MosaicResult>()?;
    m.add_function(wrap_pyfunction!(mosaic, m)?)?;
    m.add_function(wrap_pyfunction!(feather_weights, m)?)?;
    Ok(())
}
