//! Bindings for the warp area: perspective warps and remapping of numpy images.

use crate::convert::Int;
use crate::convert::{f64_array, matrix3};
use crate::errors::{invalid, IntoPy};
use crate::image::{warped_out, AnyImage, ImageIn, SampleType};
use camgeom::image::Image;
use camgeom::warp::{self, Border, Interpolation, RemapMaps, WarpOptions};
use nalgebra::Matrix3;
use numpy::PyUntypedArrayMethods;
use pyo3::prelude::*;
use pyo3::types::PyTuple;

/// `border_value`: one number for every channel, or one per channel.
#[derive(FromPyObject)]
pub enum BorderValue {
    Scalar(f64),
    PerChannel(Vec<f64>),
}

pub(crate) fn options(
    py: Python<'_>,
    interpolation: &str,
    border: &str,
    border_value: &BorderValue,
    threads: i64,
    channels: usize,
) -> PyResult<WarpOptions> {
    let interpolation = match interpolation {
        "nearest" => Interpolation::Nearest,
        "bilinear" => Interpolation::Bilinear,
        "bicubic" => Interpolation::Bicubic,
        s => return Err(invalid(py, "interpolation", format!("expected 'nearest', 'bilinear' or 'bicubic', got {s:?}"))),
    };
    let border = match border {
        "constant" => Border::Constant,
        "replicate" => Border::Replicate,
        "reflect" => Border::Reflect,
        "reflect101" => Border::Reflect101,
        "transparent" => Border::Transparent,
        s => {
            return Err(invalid(
                py,
                "border",
                format!("expected 'constant', 'replicate', 'reflect', 'reflect101' or 'transparent', got {s:?}"),
            ))
        }
    };
    let mut value = [0.0; 4];
    match border_value {
        BorderValue::Scalar(v) => value = [*v; 4],
        BorderValue::PerChannel(v) if v.len() == channels => value[..channels].copy_from_slice(v),
        BorderValue::PerChannel(v) => {
            return Err(invalid(py, "border_value", format!("expected a number or {channels} values (one per channel), got {}", v.len())))
        }
    }
    if !(0..=1024).contains(&threads) {
        return Err(invalid(py, "threads", format!("expected 0 (all cores) to 1024, got {threads}")));
    }
    Ok(WarpOptions { interpolation, border, border_value: value, threads: threads as usize })
}

/// The destination's initial content: a copy of `dst` (same dtype and channels as the image).
fn initial_dst<T: SampleType>(py: Python<'_>, dst: &Bound<'_, PyAny>, image: &ImageIn<'_, T>, dtype: &str) -> PyResult<Image<T>> {
    let d = AnyImage::extract(dst, "dst")?;
    let (_, _, c, axis) = d.geometry();
    let typed = T::typed(&d).ok_or_else(|| invalid(py, "dst", format!("expected dtype {dtype} like the image, got {}", d.dtype_name())))?;
    if c != image.channels || axis != image.channel_axis {
        return Err(invalid(py, "dst", format!("expected {} channels like the image, got {c}", image.channels)));
    }
    Ok(typed.to_image())
}

pub(crate) fn size_arg(py: Python<'_>, size: (i64, i64)) -> PyResult<(usize, usize)> {
    let (w, h) = size;
    if w <= 0 || h <= 0 || w > 1 << 20 || h > 1 << 20 {
        return Err(invalid(py, "size", format!("expected (width, height) with each in 1..=2^20, got ({w}, {h})")));
    }
    Ok((w as usize, h as usize))
}

#[allow(clippy::too_many_arguments)]
fn warp_typed<'py, T: SampleType>(
    py: Python<'py>,
    image: &ImageIn<'py, T>,
    dtype: &str,
    h: Matrix3<f64>,
    size: Option<(i64, i64)>,
    opts: WarpOptions,
    auto_bounds: bool,
    dst: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyTuple>> {
    let src = image.view();
    if auto_bounds {
        if size.is_some() || dst.is_some() {
            let arg = if size.is_some() { "size" } else { "dst" };
            return Err(invalid(py, arg, "expected None with auto_bounds=True (the bounds set the size)"));
        }
        let (warped, b) = py.detach(|| warp::warp_perspective_auto(&src, &h, &opts)).py_err(py)?;
        let (img, mask) = warped_out(py, warped, image.channel_axis)?;
        return PyTuple::new(py, [img, mask, (b.x0, b.y0).into_pyobject(py)?.into_any()]);
    }
    let out = |warped: warp::Warped<T>| {
        let (img, mask) = warped_out(py, warped, image.channel_axis)?;
        PyTuple::new(py, [img, mask])
    };
    let Some(d) = dst else {
        let (w, hh) = match size {
            Some(s) => size_arg(py, s)?,
            None => (image.width, image.height),
        };
        return out(py.detach(|| warp::warp_perspective(&src, &h, w, hh, &opts)).py_err(py)?);
    };
    let mut image_dst = initial_dst(py, d, image, dtype)?;
    if let Some(s) = size {
        if size_arg(py, s)? != (image_dst.width(), image_dst.height()) {
            return Err(invalid(
                py,
                "size",
                format!("expected None or dst's size ({}, {}), got {s:?}", image_dst.width(), image_dst.height()),
            ));
        }
    }
    let mask = py.detach(|| warp::warp_perspective_into(&src, &h, &mut image_dst, &opts)).py_err(py)?;
    out(warp::Warped { image: image_dst, mask })
}

/// Warp an image by a homography, by inverse mapping.
///
/// `image`: (H, W) or (H, W, C) array of uint8, uint16 or float32, C in 1..4 (any strides; never
/// modified). `dst_from_src`: 3x3 homography in pixels, x_dst ~ H x_src, with (0, 0) the centre
/// of the top-left pixel (OpenCV's `M` without `WARP_INVERSE_MAP`). Each destination pixel
/// samples the source at H^-1 x_dst, computed exactly in float64 (no 1/32-pixel quantisation).
///
/// Options (keyword-only):
/// - `size`: (width, height) of the output; default: the input's size (or `dst`'s).
/// - `interpolation`: "nearest", "bilinear" (default) or "bicubic" (Keys a = -0.5, Catmull-Rom;
///   OpenCV's INTER_CUBIC uses a = -0.75). Integer outputs are rounded to nearest and saturated.
/// - `border`: "constant" (default, `border_value`), "replicate", "reflect" (OpenCV
///   BORDER_REFLECT, cba|abc), "reflect101" (BORDER_REFLECT_101, cb|abc) or "transparent"
///   (pixels whose source is outside keep `dst`'s value, zero without `dst`).
/// - `border_value`: one number or one per channel (default 0).
/// - `auto_bounds`: output on the smallest canvas containing the whole warped image.
/// - `threads`: worker threads, 0 = all cores (default), 1 = no parallelism.
/// - `dst`: initial content of the output (copied, not modified); its shape sets the size.
///
/// Returns `(warped, mask)`, or `(warped, mask, (x0, y0))` with `auto_bounds=True`, where
/// canvas pixel (i, j) is the destination point (i + x0, j + y0). `mask` is an (h, w) bool array,
/// True where the source point lies inside the source image's footprint
/// [-0.5, W - 0.5) x [-0.5, H - 0.5) and in front of the horizon (homogeneous w > 0).
#[pyfunction]
#[pyo3(signature = (image, dst_from_src, *, size=None, interpolation="bilinear", border="constant", border_value=BorderValue::Scalar(0.0), auto_bounds=false, threads = Int(0), dst=None))]
#[allow(clippy::too_many_arguments)]
fn warp_perspective<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    dst_from_src: &Bound<'py, PyAny>,
    size: Option<(i64, i64)>,
    interpolation: &str,
    border: &str,
    border_value: BorderValue,
    auto_bounds: bool,
    threads: Int<i64>,
    dst: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyTuple>> {
    let threads = threads.0;
    let img = AnyImage::extract(image, "image")?;
    let h = matrix3(dst_from_src, "dst_from_src")?;
    let (_, _, c, _) = img.geometry();
    let opts = options(py, interpolation, border, &border_value, threads, c)?;
    match &img {
        AnyImage::U8(i) => warp_typed(py, i, "uint8", h, size, opts, auto_bounds, dst),
        AnyImage::U16(i) => warp_typed(py, i, "uint16", h, size, opts, auto_bounds, dst),
        AnyImage::F32(i) => warp_typed(py, i, "float32", h, size, opts, auto_bounds, dst),
    }
}

fn remap_typed<'py, T: SampleType>(
    py: Python<'py>,
    image: &ImageIn<'py, T>,
    dtype: &str,
    maps: &RemapMaps,
    opts: WarpOptions,
    dst: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyTuple>> {
    let src = image.view();
    let warped = match dst {
        Some(d) => {
            let mut image_dst = initial_dst(py, d, image, dtype)?;
            let mask = py.detach(|| warp::remap_into(&src, maps, &mut image_dst, &opts)).py_err(py)?;
            warp::Warped { image: image_dst, mask }
        }
        None => py.detach(|| warp::remap(&src, maps, &opts)).py_err(py)?,
    };
    let (img, mask) = warped_out(py, warped, image.channel_axis)?;
    PyTuple::new(py, [img, mask])
}

/// Remap an image: output pixel (x, y) samples `image` at (map_x[y, x], map_y[y, x]).
///
/// `image`: as for `warp_perspective`. `map_x`, `map_y`: (h, w) arrays of source pixel
/// coordinates ((0, 0) = centre of the top-left pixel), converted to float64; a NaN or infinite
/// entry means "no source point" (that pixel is invalid). This is the engine behind undistortion
/// (maps from a camera model) and any inverse mapping. Options as for `warp_perspective`;
/// `dst`, if given, must have the maps' size.
///
/// Returns `(remapped, mask)`; `mask` (h, w) bool is True where the source point lies inside the
/// source footprint [-0.5, W - 0.5) x [-0.5, H - 0.5).
#[pyfunction]
#[pyo3(signature = (image, map_x, map_y, *, interpolation="bilinear", border="constant", border_value=BorderValue::Scalar(0.0), threads = Int(0), dst=None))]
#[allow(clippy::too_many_arguments)]
fn remap<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    map_x: &Bound<'py, PyAny>,
    map_y: &Bound<'py, PyAny>,
    interpolation: &str,
    border: &str,
    border_value: BorderValue,
    threads: Int<i64>,
    dst: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyTuple>> {
    let threads = threads.0;
    let img = AnyImage::extract(image, "image")?;
    let mx = f64_array(map_x, "map_x")?;
    let my = f64_array(map_y, "map_y")?;
    if mx.ndim() != 2 {
        return Err(invalid(py, "map_x", format!("expected an (h, w) array, got shape {:?}", mx.shape())));
    }
    if my.shape() != mx.shape() {
        return Err(invalid(py, "map_y", format!("expected map_x's shape {:?}, got {:?}", mx.shape(), my.shape())));
    }
    let (h, w) = (mx.shape()[0], mx.shape()[1]);
    let maps = RemapMaps::new(mx.as_slice()?, my.as_slice()?, w, h).py_err(py)?;
    let (_, _, c, _) = img.geometry();
    let opts = options(py, interpolation, border, &border_value, threads, c)?;
    match &img {
        AnyImage::U8(i) => remap_typed(py, i, "uint8", &maps, opts, dst),
        AnyImage::U16(i) => remap_typed(py, i, "uint16", &maps, opts, dst),
        AnyImage::F32(i) => remap_typed(py, i, "float32", &maps, opts, dst),
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(warp_perspective, m)?)?;
    m.add_function(wrap_pyfunction!(remap, m)?)?;
    Ok(())
}
