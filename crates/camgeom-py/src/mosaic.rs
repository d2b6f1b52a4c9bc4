//! Bindings for mosaics: numpy images in, the canvas (colour, alpha) and where it lies out.

use crate::convert::matrix3;
use crate::convert::Int;
use crate::errors::{invalid, IntoPy};
use crate::image::{image_out, AnyImage, SampleType};
use camgeom::image::ImageView;
use camgeom::mosaic::{self as core, Blend, GainCompensation, MosaicOptions, Seams, Stage, Surface};
use camgeom::warp::Interpolation;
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

/// Run `job` on the images as views of one sample type (the first image's), with the GIL
/// released and `progress` called back; re-raise the callback's first exception.
fn with_views<T: SampleType, R: Send>(
    py: Python<'_>,
    images: &[AnyImage<'_>],
    progress: Option<&PyProgress>,
    job: impl FnOnce(&[ImageView<T>], core::Progress) -> camgeom::Result<R> + Send,
) -> PyResult<R> {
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
    let result = py.detach(|| job(&views, &cb));
    if let Some(p) = progress {
        if let Some(e) = p.error.lock().unwrap_or_else(|e| e.into_inner()).take() {
            return Err(e);
        }
    }
    result.py_err(py)
}

/// A mosaic's canvas as an array: (H, W, C) with the colour channels and alpha, or (H, W) for
/// a flattened gray one (like a gray input).
fn canvas_out<T: SampleType>(py: Python<'_>, img: camgeom::image::Image<T>) -> PyResult<Py<PyAny>> {
    let channel_axis = img.channels() > 1;
    Ok(image_out(py, img, channel_axis)?.unbind())
}

fn gains_out(py: Python<'_>, gains: &[Vec<f64>]) -> PyResult<Py<PyAny>> {
    let k = gains.first().map_or(1, |g| g.len());
    Ok(PyArray1::from_vec(py, gains.concat()).reshape([gains.len(), k])?.into_any().unbind())
}

fn run_planar<T: SampleType>(
    py: Python<'_>,
    images: &[AnyImage<'_>],
    homographies: Vec<Matrix3<f64>>,
    options: MosaicOptions,
    progress: Option<&PyProgress>,
) -> PyResult<MosaicResult> {
    let m = with_views::<T, _>(py, images, progress, |views, p| core::mosaic(views, &homographies, &options, Some(p)))?;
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
        gains: gains_out(py, &m.gains)?,
        image: canvas_out(py, m.image)?,
        offset: (m.offset[0], m.offset[1]),
        canvas_from_image: canvas_from_image.into_any().unbind(),
    })
}

/// The result of `mosaic_rotations`.
///
/// Attributes:
///     image: the canvas, as ``MosaicResult.image``.
///     surface: 'cylinder' or 'sphere'.
///     pixels_per_radian: canvas pixels per radian f.
///     origin: (u0, v0): canvas pixel (u, v) is longitude (u + u0) / f and, on the cylinder,
///         height (v + v0) / f on the unit cylinder, on the sphere latitude (v + v0) / f
///         (radians; longitude 0 on the world's +Z axis, positive towards +X; heights and
///         latitudes positive downwards, along +Y).
///     wraps: whether the canvas is a full turn (its width exactly 2 pi f pixels, column 0
///         following the last).
///     gains: as ``MosaicResult.gains``.
#[pyclass(frozen, module = "camgeom._camgeom")]
pub struct SurfaceMosaicResult {
    #[pyo3(get)]
    image: Py<PyAny>,
    #[pyo3(get)]
    surface: &'static str,
    #[pyo3(get)]
    pixels_per_radian: f64,
    #[pyo3(get)]
    origin: (f64, f64),
    #[pyo3(get)]
    wraps: bool,
    #[pyo3(get)]
    gains: Py<PyAny>,
}

#[pymethods]
impl SurfaceMosaicResult {
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let shape: Vec<usize> = self.image.bind(py).getattr("shape")?.extract()?;
        Ok(format!("SurfaceMosaicResult({} canvas {shape:?}, {:.2} px/rad, wraps={})", self.surface, self.pixels_per_radian, self.wraps))
    }
}

#[allow(clippy::too_many_arguments)]
fn run_surface<T: SampleType>(
    py: Python<'_>,
    images: &[AnyImage<'_>],
    rotations: Vec<Matrix3<f64>>,
    intrinsics: Vec<Matrix3<f64>>,
    surface: Surface,
    pixels_per_radian: Option<f64>,
    options: MosaicOptions,
    progress: Option<&PyProgress>,
) -> PyResult<SurfaceMosaicResult> {
    let m = with_views::<T, _>(py, images, progress, |views, p| {
        core::mosaic_rotations(views, &rotations, &intrinsics, surface, pixels_per_radian, &options, Some(p))
    })?;
    let c = m.canvas;
    Ok(SurfaceMosaicResult {
        gains: gains_out(py, &m.gains)?,
        image: canvas_out(py, m.image)?,
        surface: if c.surface == Surface::Sphere { "sphere" } else { "cylinder" },
        pixels_per_radian: c.pixels_per_radian,
        origin: (c.u0, c.v0),
        wraps: c.wraps,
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
        other => return Err(invalid(py, "blend", format!("expected 'first', 'last', 'average', 'feather' or 'multiband', got {other:?}"))),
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

/// The blending options of `mosaic` and `mosaic_rotations`: the core's defaults where not given.
#[allow(clippy::too_many_arguments)]
fn blend_options(
    py: Python<'_>,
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
) -> PyResult<MosaicOptions> {
    let d = MosaicOptions::default();
    Ok(MosaicOptions {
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
    })
}

/// The largest canvas a plan accepts: `given` (at least one pixel), else `default`.
fn canvas_limit(py: Python<'_>, given: Option<Int<usize>>, default: usize) -> PyResult<usize> {
    match given {
        Some(Int(0)) => Err(invalid(py, "max_canvas_pixels", "expected a positive number of pixels, got 0")),
        Some(Int(v)) => Ok(v),
        None => Ok(default),
    }
}

fn py_progress(py: Python<'_>, progress: Option<Py<PyAny>>) -> PyResult<Option<PyProgress>> {
    match progress {
        Some(cb) if !cb.bind(py).is_callable() => Err(invalid(py, "progress", "expected a callable progress(done, total, stage) or None")),
        p => Ok(p.map(|callback| PyProgress { callback, error: Mutex::new(None) })),
    }
}

fn extract_images<'py>(py: Python<'py>, images: &Bound<'py, PyAny>) -> PyResult<Vec<AnyImage<'py>>> {
    let items: Vec<Bound<'py, PyAny>> =
        images.try_iter().map_err(|_| invalid(py, "images", "expected a sequence of arrays"))?.collect::<PyResult<_>>()?;
    if items.is_empty() {
        return Err(invalid(py, "images", "expected at least one image"));
    }
    items.iter().enumerate().map(|(i, im)| AnyImage::extract(im, &format!("images[{i}]"))).collect()
}

/// One 3x3 matrix per image, from a sequence or an (N, 3, 3) array.
fn matrices(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Vec<Matrix3<f64>>> {
    let items: Vec<Bound<'_, PyAny>> =
        obj.try_iter().map_err(|_| invalid(py, name, "expected a sequence of 3x3 arrays"))?.collect::<PyResult<_>>()?;
    if items.len() != n {
        return Err(invalid(py, name, format!("expected one per image ({n}), got {}", items.len())));
    }
    items.iter().enumerate().map(|(i, h)| matrix3(h, &format!("{name}[{i}]"))).collect()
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
///         1024 for 'multiband'). Memory is the output plus a few tiles' buffers per thread.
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
    use_alpha = None, alpha = None, tile_size = None, progress = None))]
#[allow(clippy::too_many_arguments)]
fn mosaic(
    py: Python<'_>,
    images: &Bound<'_, PyAny>,
    homographies: &Bound<'_, PyAny>,
    blend: Option<&str>,
    levels: Option<Int<usize>>,
    seams: Option<&str>,
    gain_compensation: Option<GainArg>,
    gain_sigma_n: Option<f64>,
    gain_sigma_g: Option<f64>,
    interpolation: Option<&str>,
    reference: Option<Int<usize>>,
    use_alpha: Option<bool>,
    alpha: Option<bool>,
    tile_size: Option<Int<usize>>,
    progress: Option<Py<PyAny>>,
) -> PyResult<MosaicResult> {
    let levels = levels.map(|v| v.0);
    let reference = reference.map(|v| v.0);
    let tile_size = tile_size.map(|v| v.0);
    let images = extract_images(py, images)?;
    let hs = matrices(py, homographies, "homographies", images.len())?;
    let options = blend_options(
        py,
        blend,
        levels,
        seams,
        gain_compensation,
        gain_sigma_n,
        gain_sigma_g,
        interpolation,
        reference,
        use_alpha,
        alpha,
        tile_size,
    )?;
    let progress = py_progress(py, progress)?;
    let p = progress.as_ref();
    match &images[0] {
        AnyImage::U8(_) => run_planar::<u8>(py, &images, hs, options, p),
        AnyImage::U16(_) => run_planar::<u16>(py, &images, hs, options, p),
        AnyImage::F32(_) => run_planar::<f32>(py, &images, hs, options, p),
    }
}

/// A mosaic's plan: everything decided once for the whole canvas (where each image lands, the
/// gains, the seams), from which any region of the canvas can be made alone, with only the
/// images it needs, and have the bits of the same pixels of ``mosaic()``'s canvas. What a
/// tiled or distributed mosaic (``camgeom.tiled``) is built on.
///
/// Attributes:
///     size: (width, height) of the canvas, pixels.
///     offset: (x, y): canvas pixel (u, v) is reference pixel (u + x, v + y).
///     canvas_from_image: (N, 3, 3) float64 array.
///     gains: (N, K) float64 array, as ``MosaicResult.gains``.
///     seam_labels: None, or for graph-cut seams (step, labels): labels an (h, w) uint32 array,
///         grid point (a, b) being canvas pixel (o + step a, o + step b), o = (step - 1) // 2,
///         holding the image it is taken from (2**32 - 1 where none covers it).
///     tile_size: side of the tiles the canvas is made in.
///     dtype, channels: the sample type ('uint8', 'uint16', 'float32') and channel count of the
///         images it was planned for.
#[pyclass(frozen, module = "camgeom._camgeom", name = "MosaicPlan")]
pub struct PyMosaicPlan {
    plan: core::MosaicPlan,
    #[pyo3(get)]
    offset: (i64, i64),
    canvas_from_image: Vec<Matrix3<f64>>,
    #[pyo3(get)]
    dtype: &'static str,
    #[pyo3(get)]
    channels: usize,
}

fn stack3(py: Python<'_>, ms: &[Matrix3<f64>]) -> PyResult<Py<PyAny>> {
    let flat: Vec<f64> = ms.iter().flat_map(|m| (0..9).map(move |k| m[(k / 3, k % 3)])).collect();
    Ok(PyArray1::from_vec(py, flat).reshape([ms.len(), 3, 3])?.into_any().unbind())
}

#[pymethods]
impl PyMosaicPlan {
    #[getter]
    fn size(&self) -> (usize, usize) {
        (self.plan.width, self.plan.height)
    }
    #[getter]
    fn tile_size(&self) -> usize {
        self.plan.tile_size
    }
    #[getter]
    fn canvas_from_image(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        stack3(py, &self.canvas_from_image)
    }
    #[getter]
    fn gains(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        gains_out(py, &self.plan.gains)
    }
    #[getter]
    fn seam_labels(&self, py: Python<'_>) -> PyResult<Option<(usize, Py<PyAny>)>> {
        let Some(l) = self.plan.solved().seams else {
            return Ok(None);
        };
        let arr = PyArray1::from_vec(py, l.labels).reshape([l.height, l.width])?;
        Ok(Some((l.step, arr.into_any().unbind())))
    }

    /// The images (indices, ascending) that making the canvas pixels ``x0 <= x < x1``,
    /// ``y0 <= y < y1`` reads; empty outside the canvas.
    fn sources(&self, area: (i64, i64, i64, i64)) -> Vec<usize> {
        let (x0, y0, x1, y1) = area;
        self.plan.sources(&core::Area::new(x0, y0, x1, y1))
    }

    /// Make the canvas pixels ``x0 <= x < x1``, ``y0 <= y < y1`` (inside the canvas) from the
    /// images ``indices`` (ascending; at least those ``sources(area)`` names), ``images[k]``
    /// being image ``indices[k]``. Returns the pixels as ``MosaicResult.image`` holds them.
    #[pyo3(signature = (images, indices, area, *, progress = None))]
    fn render(
        &self,
        py: Python<'_>,
        images: &Bound<'_, PyAny>,
        indices: Vec<usize>,
        area: (i64, i64, i64, i64),
        progress: Option<Py<PyAny>>,
    ) -> PyResult<Py<PyAny>> {
        let items: Vec<Bound<'_, PyAny>> =
            images.try_iter().map_err(|_| invalid(py, "images", "expected a sequence of arrays"))?.collect::<PyResult<_>>()?;
        if items.len() != indices.len() {
            return Err(invalid(py, "indices", format!("expected one index per image ({}), got {}", items.len(), indices.len())));
        }
        let imgs = items.iter().enumerate().map(|(i, im)| AnyImage::extract(im, &format!("images[{i}]"))).collect::<PyResult<Vec<_>>>()?;
        if let Some((i, im)) = imgs.iter().enumerate().find(|(_, im)| im.dtype_name() != self.dtype) {
            return Err(invalid(py, &format!("images[{i}]"), format!("expected {} as planned, got {}", self.dtype, im.dtype_name())));
        }
        let (x0, y0, x1, y1) = area;
        let area = core::Area::new(x0, y0, x1, y1);
        let progress = py_progress(py, progress)?;
        let p = progress.as_ref();
        let plan = &self.plan;
        macro_rules! run {
            ($t:ty) => {{
                let out = with_views::<$t, _>(py, &imgs, p, |views, cb| {
                    let given: Vec<_> = indices.iter().copied().zip(views.iter().copied()).collect();
                    plan.render_from(&given, area, Some(cb))
                })?;
                canvas_out(py, out)
            }};
        }
        if imgs.is_empty() {
            return Err(invalid(py, "images", "expected at least one image"));
        }
        match &imgs[0] {
            AnyImage::U8(_) => run!(u8),
            AnyImage::U16(_) => run!(u16),
            AnyImage::F32(_) => run!(f32),
        }
    }

    fn __repr__(&self) -> String {
        format!(
            "MosaicPlan({} images, canvas {}x{}, offset {:?})",
            self.canvas_from_image.len(),
            self.plan.width,
            self.plan.height,
            self.offset
        )
    }
}

/// Plan a mosaic from the images (the gains and graph-cut seams are solved from their pixels):
/// the same arguments as ``mosaic`` (but ``progress`` reports 'gains' and 'seams' only), and
/// ``max_canvas_pixels`` as in ``mosaic_plan_from_sizes``. Returns a ``MosaicPlan``.
#[pyfunction]
#[pyo3(signature = (images, homographies, *, blend = None, levels = None, seams = None, gain_compensation = None,
    gain_sigma_n = None, gain_sigma_g = None, interpolation = None, reference = None,
    use_alpha = None, alpha = None, tile_size = None, max_canvas_pixels = None, progress = None))]
#[allow(clippy::too_many_arguments)]
fn mosaic_plan(
    py: Python<'_>,
    images: &Bound<'_, PyAny>,
    homographies: &Bound<'_, PyAny>,
    blend: Option<&str>,
    levels: Option<Int<usize>>,
    seams: Option<&str>,
    gain_compensation: Option<GainArg>,
    gain_sigma_n: Option<f64>,
    gain_sigma_g: Option<f64>,
    interpolation: Option<&str>,
    reference: Option<Int<usize>>,
    use_alpha: Option<bool>,
    alpha: Option<bool>,
    tile_size: Option<Int<usize>>,
    max_canvas_pixels: Option<Int<usize>>,
    progress: Option<Py<PyAny>>,
) -> PyResult<PyMosaicPlan> {
    let levels = levels.map(|v| v.0);
    let reference = reference.map(|v| v.0);
    let tile_size = tile_size.map(|v| v.0);
    let images = extract_images(py, images)?;
    let hs = matrices(py, homographies, "homographies", images.len())?;
    let mut options = blend_options(
        py,
        blend,
        levels,
        seams,
        gain_compensation,
        gain_sigma_n,
        gain_sigma_g,
        interpolation,
        reference,
        use_alpha,
        alpha,
        tile_size,
    )?;
    options.max_canvas_pixels = canvas_limit(py, max_canvas_pixels, options.max_canvas_pixels)?;
    let progress = py_progress(py, progress)?;
    let p = progress.as_ref();
    let channels = images[0].geometry().2;
    let dtype = images[0].dtype_name();
    macro_rules! run {
        ($t:ty) => {
            with_views::<$t, _>(py, &images, p, |views, cb| core::plan_mosaic(views, &hs, &options, Some(cb)))?
        };
    }
    let (plan, offset, canvas_from_image) = match &images[0] {
        AnyImage::U8(_) => run!(u8),
        AnyImage::U16(_) => run!(u16),
        AnyImage::F32(_) => run!(f32),
    };
    Ok(PyMosaicPlan { plan, offset: (offset[0], offset[1]), canvas_from_image, dtype, channels })
}

/// Rebuild a mosaic's plan from the images' sizes, without their pixels: what a worker making
/// one region does. ``gains`` and ``seam_labels`` are what a plan made from the images solved
/// (``MosaicPlan.gains``, ``MosaicPlan.seam_labels``); without them only plans that learn
/// nothing from the pixels can be made (no gain compensation, no graph-cut seams).
///
/// Args:
///     sizes: N (width, height) pairs.
///     channels: the images' channel count (1 to 4).
///     dtype: 'uint8', 'uint16' or 'float32'.
///     homographies, blend, levels, seams, gain_compensation, gain_sigma_n, gain_sigma_g,
///         interpolation, reference, use_alpha, alpha, tile_size: as in ``mosaic``.
///     max_canvas_pixels: the largest canvas accepted (default 2^28, as ``mosaic``): a plan
///         whose regions are made apart (camgeom.tiled) may take a larger one.
///     gains: (N, K) gains; seam_labels: (step, (h, w) uint32 labels).
#[pyfunction]
#[pyo3(signature = (sizes, channels, dtype, homographies, *, blend = None, levels = None, seams = None,
    gain_compensation = None, gain_sigma_n = None, gain_sigma_g = None, interpolation = None, reference = None,
    use_alpha = None, alpha = None, tile_size = None, max_canvas_pixels = None, gains = None, seam_labels = None))]
#[allow(clippy::too_many_arguments)]
fn mosaic_plan_from_sizes(
    py: Python<'_>,
    sizes: Vec<(usize, usize)>,
    channels: Int<usize>,
    dtype: &str,
    homographies: &Bound<'_, PyAny>,
    blend: Option<&str>,
    levels: Option<Int<usize>>,
    seams: Option<&str>,
    gain_compensation: Option<GainArg>,
    gain_sigma_n: Option<f64>,
    gain_sigma_g: Option<f64>,
    interpolation: Option<&str>,
    reference: Option<Int<usize>>,
    use_alpha: Option<bool>,
    alpha: Option<bool>,
    tile_size: Option<Int<usize>>,
    max_canvas_pixels: Option<Int<usize>>,
    gains: Option<Vec<Vec<f64>>>,
    seam_labels: Option<(usize, numpy::PyReadonlyArray2<'_, u32>)>,
) -> PyResult<PyMosaicPlan> {
    let channels = channels.0;
    let levels = levels.map(|v| v.0);
    let reference = reference.map(|v| v.0);
    let tile_size = tile_size.map(|v| v.0);
    let hs = matrices(py, homographies, "homographies", sizes.len())?;
    let mut options = blend_options(
        py,
        blend,
        levels,
        seams,
        gain_compensation,
        gain_sigma_n,
        gain_sigma_g,
        interpolation,
        reference,
        use_alpha,
        alpha,
        tile_size,
    )?;
    options.max_canvas_pixels = canvas_limit(py, max_canvas_pixels, options.max_canvas_pixels)?;
    let labels = seam_labels.map(|(step, a)| {
        let shape = a.shape();
        core::SeamLabels { step, width: shape[1], height: shape[0], labels: a.as_array().iter().copied().collect() }
    });
    let solved = match (gains, labels) {
        (None, None) => None,
        (g, seams) => Some(core::Solved { gains: g.unwrap_or_else(|| vec![vec![1.0]; sizes.len()]), seams }),
    };
    macro_rules! run {
        ($t:ty, $name:expr) => {
            (py.detach(|| core::plan_from_sizes::<$t>(&sizes, channels, &hs, &options, solved.as_ref())).py_err(py)?, $name)
        };
    }
    let ((plan, offset, canvas_from_image), dtype) = match dtype {
        "uint8" => run!(u8, "uint8"),
        "uint16" => run!(u16, "uint16"),
        "float32" => run!(f32, "float32"),
        other => return Err(invalid(py, "dtype", format!("expected 'uint8', 'uint16' or 'float32', got {other:?}"))),
    };
    Ok(PyMosaicPlan { plan, offset: (offset[0], offset[1]), canvas_from_image, dtype, channels })
}

/// Mosaic of N images taken by a camera turning about its centre, on a cylinder or a sphere.
///
/// Image i has rotation ``rotations[i]`` (``cam_from_world``: X right, Y down, Z forward; the
/// world frame is any common frame, typically the reference camera's) and camera matrix
/// ``intrinsics[i]`` (pixels, [[fx, s, cx], [0, fy, cy], [0, 0, 1]], no distortion). Canvas pixel
/// (u, v) is the direction at longitude (u + u0) / f (0 on the world's +Z axis, positive towards
/// +X) and, on the cylinder, height (v + v0) / f on the unit cylinder about Y, on the sphere
/// latitude (v + v0) / f (positive downwards); see ``SurfaceMosaicResult``. The canvas holds every
/// footprint: a full turn when they leave no gap (a whole number of pixels per turn, the seam at
/// longitude -pi), else the arc they cover.
///
/// Args:
///     images: as in ``mosaic``.
///     rotations: N rotation matrices (or an (N, 3, 3) array).
///     intrinsics: N camera matrices (or an (N, 3, 3) array).
///     surface: 'cylinder' (the default) or 'sphere'. A cylinder refuses an image that sees
///         straight up or down (its footprint there is unbounded).
///     pixels_per_radian: canvas resolution f (default: the reference image's fx; ``reference``
///         defaults to image 0).
///     blend, levels, seams, gain_compensation, gain_sigma_n, gain_sigma_g, interpolation,
///         use_alpha, alpha, tile_size, progress: as in ``mosaic``. Feather weights are each
///         image's source-pixel distance to its border times f / fx.
///
/// Returns:
///     SurfaceMosaicResult.
#[pyfunction]
#[pyo3(signature = (images, rotations, intrinsics, *, surface = None, pixels_per_radian = None, blend = None, levels = None,
    seams = None, gain_compensation = None, gain_sigma_n = None, gain_sigma_g = None, interpolation = None, reference = None,
    use_alpha = None, alpha = None, tile_size = None, progress = None))]
#[allow(clippy::too_many_arguments)]
fn mosaic_rotations(
    py: Python<'_>,
    images: &Bound<'_, PyAny>,
    rotations: &Bound<'_, PyAny>,
    intrinsics: &Bound<'_, PyAny>,
    surface: Option<&str>,
    pixels_per_radian: Option<f64>,
    blend: Option<&str>,
    levels: Option<Int<usize>>,
    seams: Option<&str>,
    gain_compensation: Option<GainArg>,
    gain_sigma_n: Option<f64>,
    gain_sigma_g: Option<f64>,
    interpolation: Option<&str>,
    reference: Option<Int<usize>>,
    use_alpha: Option<bool>,
    alpha: Option<bool>,
    tile_size: Option<Int<usize>>,
    progress: Option<Py<PyAny>>,
) -> PyResult<SurfaceMosaicResult> {
    let levels = levels.map(|v| v.0);
    let reference = reference.map(|v| v.0);
    let tile_size = tile_size.map(|v| v.0);
    let images = extract_images(py, images)?;
    let rs = matrices(py, rotations, "rotations", images.len())?;
    let ks = matrices(py, intrinsics, "intrinsics", images.len())?;
    let surface = match surface.unwrap_or("cylinder") {
        "cylinder" => Surface::Cylinder,
        "sphere" => Surface::Sphere,
        other => return Err(invalid(py, "surface", format!("expected 'cylinder' or 'sphere', got {other:?}"))),
    };
    let options = blend_options(
        py,
        blend,
        levels,
        seams,
        gain_compensation,
        gain_sigma_n,
        gain_sigma_g,
        interpolation,
        reference,
        use_alpha,
        alpha,
        tile_size,
    )?;
    let progress = py_progress(py, progress)?;
    let p = progress.as_ref();
    match &images[0] {
        AnyImage::U8(_) => run_surface::<u8>(py, &images, rs, ks, surface, pixels_per_radian, options, p),
        AnyImage::U16(_) => run_surface::<u16>(py, &images, rs, ks, surface, pixels_per_radian, options, p),
        AnyImage::F32(_) => run_surface::<f32>(py, &images, rs, ks, surface, pixels_per_radian, options, p),
    }
}

/// Feather weights of a footprint mask: the Euclidean distance, in pixels, from each pixel of
/// ``mask`` to the nearest pixel outside it (pixels beyond the array count as outside), as
/// float32; 0 outside the mask, 1 along its edge. ``mosaic(..., blend='feather')`` weights an
/// image by its distance to its footprint's edge lines plus 1/2, which this equals for a
/// footprint aligned with the pixel grid; for an image with alpha, by these distances computed on
/// its own alpha footprint (in source pixels, scaled to the canvas).
///
/// Args:
///     mask: (H, W) bool array.
#[pyfunction]
fn feather_weights<'py>(py: Python<'py>, mask: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let arr = py.import("numpy")?.call_method1("ascontiguousarray", (mask,))?;
    let arr = arr.cast_into::<PyArrayDyn<bool>>().map_err(|_| invalid(py, "mask", "expected a bool array"))?;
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
    m.add_class::<SurfaceMosaicResult>()?;
    m.add_class::<PyMosaicPlan>()?;
    m.add_function(wrap_pyfunction!(mosaic, m)?)?;
    m.add_function(wrap_pyfunction!(mosaic_rotations, m)?)?;
    m.add_function(wrap_pyfunction!(mosaic_plan, m)?)?;
    m.add_function(wrap_pyfunction!(mosaic_plan_from_sizes, m)?)?;
    m.add_function(wrap_pyfunction!(feather_weights, m)?)?;
    Ok(())
}
