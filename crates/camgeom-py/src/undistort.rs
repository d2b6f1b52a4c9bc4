//! Bindings for image undistortion: the ideal camera of an undistorted view, its maps, and the
//! undistorted image (the maps resampled by the warp engine's remap).

use crate::camera::{PyIntrinsics, PyPinholeCamera};
use crate::central::PyCamera;
use crate::convert::Int;
use crate::errors::{invalid, IntoPy};
use crate::image::{warped_out, AnyImage, ImageIn, SampleType};
use crate::warp::{options, size_arg, BorderValue};
use camgeom::camera::{
    new_intrinsics_for_undistortion, panorama_view, pinhole_view, pinhole_view_fov, reproject_image, reprojection_maps_into,
    undistort_image as undistort_pinhole, undistortion_maps_into, Camera, CameraModel, Keep, MapValue, PinholeCamera,
};
use camgeom::distortion::Distortion;
use camgeom::intrinsics::Intrinsics;
use camgeom::warp::WarpOptions;
use numpy::{Element, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

fn keep_arg(py: Python<'_>, keep: &str) -> PyResult<Keep> {
    match keep {
        "all" => Ok(Keep::All),
        "valid" => Ok(Keep::Valid),
        s => Err(invalid(py, "keep", format!("expected 'all' or 'valid', got {s:?}"))),
    }
}

/// The new intrinsics (given, or chosen for `keep`) and the output size.
fn pinhole_intrinsics_view(
    py: Python<'_>,
    cam: &PinholeCamera,
    image_size: (usize, usize),
    keep: Option<&str>,
    size: Option<(i64, i64)>,
    new_intrinsics: Option<PyRef<'_, PyIntrinsics>>,
) -> PyResult<(Intrinsics, (usize, usize))> {
    if keep.is_some() && new_intrinsics.is_some() {
        return Err(invalid(py, "keep", "expected None with new_intrinsics (the given intrinsics set the view)"));
    }
    let keep = keep_arg(py, keep.unwrap_or("all"))?;
    let (ow, oh) = match size {
        Some(s) => size_arg(py, s)?,
        None => image_size,
    };
    let k = match new_intrinsics {
        Some(k) => k.0,
        None => {
            let (k, d) = (cam.intrinsics, cam.distortion);
            py.detach(|| new_intrinsics_for_undistortion(&k, &d, image_size.0, image_size.1, keep, ow, oh)).py_err(py)?
        }
    };
    Ok((k, (ow, oh)))
}

/// The maps of one undistortion as (h, w) arrays of `T`, written once by the core straight into
/// numpy's uninitialised memory (numpy asks the kernel for huge pages for large arrays: far fewer
/// page faults than a fresh Rust allocation; no zero-fill pass first).
fn maps_out<'py, T: MapValue + Element>(
    py: Python<'py>,
    job: &Job,
    (w, h): (usize, usize),
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let j = *job;
    let what = || format!("two {w} x {h} maps of {}-byte values", std::mem::size_of::<T>());
    camgeom::memory::check("size", &what, camgeom::memory::bytes_of::<T>(w * h).map(|b| 2 * b)).py_err(py)?;
    // SAFETY: fresh C-contiguous arrays of plain values, not shared with Python code until
    // every entry has been written (the core writes all h * w of each, or fails and they are
    // dropped unread).
    let (ax, ay) = unsafe { (PyArray2::<T>::new(py, [h, w], false), PyArray2::<T>::new(py, [h, w], false)) };
    let (sx, sy) = unsafe { (crate::convert::uninit_slice(&ax), crate::convert::uninit_slice(&ay)) };
    py.detach(|| match j {
        Job::Pinhole(k, d, nk) => undistortion_maps_into::<T>(&k, &d, &nk, w, h, sx, sy),
        Job::Camera(src, dst) => reprojection_maps_into::<T>(&src, &dst, w, h, sx, sy),
    })
    .py_err(py)?;
    Ok((ax.into_any(), ay.into_any()))
}

/// One undistortion: a PinholeCamera's lens to an ideal view, or any Camera to another.
// both variants are a few hundred bytes, copied once a call
#[derive(Clone, Copy)]
#[allow(clippy::large_enum_variant)]
enum Job {
    Pinhole(Intrinsics, Distortion, Intrinsics),
    Camera(Camera, Camera),
}

/// The maps that undistort a `image_size` = (width, height) image taken with `camera` (its
/// intrinsics and lens; the pose is not used).
///
/// The undistorted view is an ideal pinhole camera (no lens, no skew, the source's f_x / f_y)
/// with intrinsics `new_intrinsics`, or else the ones chosen for `keep` (default "all"; give
/// one of the two):
/// - "all": every source pixel centre lands inside the output (OpenCV's
///   getOptimalNewCameraMatrix with alpha=1); output pixels with no source are invalid.
/// - "valid": every output pixel has a source point (alpha=0), with the largest such view
///   (the largest rectangle of the output's shape inside the undistorted image border).
///
/// `size`: (width, height) of the output, default `image_size`. Output pixel (x, y) samples the
/// source at (map_x[y, x], map_y[y, x]) in source pixels, (0, 0) the centre of the top-left
/// pixel: the pixel centre through K'^-1, the lens model (closed form for Brown-Conrady, Newton
/// for the chapter's model) and K. Entries are NaN where the lens model has no answer (beyond a
/// Brown-Conrady model's fold, where its polynomial wraps round). Feed them to ``remap``.
///
/// `dtype`: "float64" (default) or "float32" (OpenCV's CV_32FC1 maps: half the memory, the
/// float64 values rounded to float32, within 2^-24 relative).
///
/// Returns (map_x, map_y, new_intrinsics), maps of shape (h, w) of `dtype`. Raises
/// DegenerateGeometryError when the lens model folds over inside the image (some border pixels
/// have no undistorted position), InvalidArgumentError for bad arguments.
///
/// With a Camera of any model instead: the target is `target` (any Camera with the same centre),
/// or the `view` "pinhole" (chosen for `keep`, or of horizontal field of view `fov` degrees),
/// "lonlat" (equirectangular) or "cylindrical" (`fov` degrees across, default the lens's whole
/// field); returns (map_x, map_y, target camera).
#[pyfunction]
#[pyo3(signature = (camera, image_size, *, keep = None, size = None, new_intrinsics = None, target = None, view = None, fov = None, dtype = "float64"))]
#[allow(clippy::too_many_arguments)]
fn undistortion_maps<'py>(
    py: Python<'py>,
    camera: &Bound<'py, PyAny>,
    image_size: (i64, i64),
    keep: Option<&str>,
    size: Option<(i64, i64)>,
    new_intrinsics: Option<PyRef<'py, PyIntrinsics>>,
    target: Option<PyRef<'py, PyCamera>>,
    view: Option<&str>,
    fov: Option<f64>,
    dtype: &str,
) -> PyResult<Bound<'py, PyTuple>> {
    let single = match dtype {
        "float64" => false,
        "float32" => true,
        other => return Err(invalid(py, "dtype", format!("expected \"float64\" or \"float32\", got {other:?}"))),
    };
    let maps = |job: Job, size: (usize, usize)| if single { maps_out::<f32>(py, &job, size) } else { maps_out::<f64>(py, &job, size) };
    let src = size_arg(py, image_size)
        .map_err(|_| invalid(py, "image_size", format!("expected (width, height) with each in 1..=2^20, got {image_size:?}")))?;
    if let Ok(c) = camera.cast::<PyCamera>() {
        if new_intrinsics.is_some() {
            return Err(invalid(py, "new_intrinsics", "expected target= (a Camera) with a Camera"));
        }
        let cam = c.get().0;
        let (t, (w, h)) = target_view(py, &cam, src, keep, size, target, view, fov)?;
        let (mx, my) = maps(Job::Camera(cam, t), (w, h))?;
        return PyTuple::new(py, [mx, my, Bound::new(py, PyCamera(t))?.into_any()]);
    }
    if target.is_some() || view.is_some() || fov.is_some() {
        return Err(invalid(py, "target", "expected a Camera for target, view or fov (a PinholeCamera has the pinhole view only)"));
    }
    let camera: PyRef<'py, PyPinholeCamera> =
        camera.extract().map_err(|_| invalid(py, "camera", "expected a Camera or a PinholeCamera"))?;
    let cam = camera.0;
    let (nk, (w, h)) = pinhole_intrinsics_view(py, &cam, src, keep, size, new_intrinsics)?;
    let (mx, my) = maps(Job::Pinhole(cam.intrinsics, cam.distortion, nk), (w, h))?;
    PyTuple::new(py, [mx, my, Bound::new(py, PyIntrinsics(nk))?.into_any()])
}

/// The view ``undistortion_maps`` and ``undistort_image`` choose for `keep` ("all" by default,
/// or "valid"), without building maps: for a PinholeCamera its ideal Intrinsics (OpenCV's
/// getOptimalNewCameraMatrix, alpha 1 or 0, with the pixel aspect kept), for a Camera its pinhole
/// Camera. `image_size` and `size` = (width, height) of the source and of the view (default
/// `image_size`). Errors as for ``undistortion_maps``.
#[pyfunction]
#[pyo3(signature = (camera, image_size, *, keep = None, size = None))]
fn undistortion_view<'py>(
    py: Python<'py>,
    camera: &Bound<'py, PyAny>,
    image_size: (i64, i64),
    keep: Option<&str>,
    size: Option<(i64, i64)>,
) -> PyResult<Bound<'py, PyAny>> {
    let src = size_arg(py, image_size)
        .map_err(|_| invalid(py, "image_size", format!("expected (width, height) with each in 1..=2^20, got {image_size:?}")))?;
    if let Ok(c) = camera.cast::<PyCamera>() {
        let cam = c.get().0;
        let (t, _) = target_view(py, &cam, src, keep, size, None, None, None)?;
        return Ok(Bound::new(py, PyCamera(t))?.into_any());
    }
    let camera: PyRef<'py, PyPinholeCamera> =
        camera.extract().map_err(|_| invalid(py, "camera", "expected a Camera or a PinholeCamera"))?;
    let (nk, _) = pinhole_intrinsics_view(py, &camera.0, src, keep, size, None)?;
    Ok(Bound::new(py, PyIntrinsics(nk))?.into_any())
}

/// The camera of the undistorted view of a Camera (any model): `target` as given, or a pinhole
/// view (of field of view `fov` degrees, or chosen for `keep`), or a lon-lat or cylindrical one.
#[allow(clippy::too_many_arguments)]
fn target_view(
    py: Python<'_>,
    cam: &Camera,
    image_size: (usize, usize),
    keep: Option<&str>,
    size: Option<(i64, i64)>,
    target: Option<PyRef<'_, PyCamera>>,
    view: Option<&str>,
    fov: Option<f64>,
) -> PyResult<(Camera, (usize, usize))> {
    let (ow, oh) = match size {
        Some(s) => size_arg(py, s)?,
        None => image_size,
    };
    if let Some(t) = target {
        if keep.is_some() || view.is_some() || fov.is_some() {
            return Err(invalid(py, "target", "expected keep, view and fov to be None with a target camera (it sets the view)"));
        }
        return Ok((t.0, (ow, oh)));
    }
    let fov_rad = match fov {
        Some(f) if f.is_nan() || f <= 0.0 => {
            return Err(invalid(py, "fov", format!("expected a positive field of view in degrees, got {f}")))
        }
        Some(f) => Some(f.to_radians()),
        None => None,
    };
    let c = *cam;
    let v = match view.unwrap_or("pinhole") {
        "pinhole" => {
            if let Some(f) = fov_rad {
                if keep.is_some() {
                    return Err(invalid(py, "keep", "expected None with fov (the field of view sets the view)"));
                }
                pinhole_view_fov(&c, f, ow, oh)
            } else {
                let k = keep_arg(py, keep.unwrap_or("all"))?;
                py.detach(|| pinhole_view(&c, image_size.0, image_size.1, k, ow, oh))
            }
        }
        name @ ("lonlat" | "cylindrical") => {
            let model = if name == "lonlat" { CameraModel::LonLat } else { CameraModel::Cylindrical };
            let f = fov_rad.unwrap_or(2.0 * c.lens().max_angle().min(std::f64::consts::PI));
            panorama_view(&c, model, f, ow, oh)
        }
        other => return Err(invalid(py, "view", format!("expected \"pinhole\", \"lonlat\" or \"cylindrical\", got {other:?}"))),
    }
    .py_err(py)?;
    Ok((v, (ow, oh)))
}

fn undistort_typed<'py, T: SampleType>(
    py: Python<'py>,
    image: &ImageIn<'py, T>,
    job: Job,
    (w, h): (usize, usize),
    opts: WarpOptions,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let src = image.view();
    let r = py
        .detach(|| match job {
            Job::Pinhole(k, d, nk) => undistort_pinhole(&src, &k, &d, &nk, w, h, &opts),
            Job::Camera(s, t) => reproject_image(&src, &s, &t, w, h, &opts),
        })
        .py_err(py)?;
    warped_out(py, r, image.channel_axis)
}

/// Undistort an image taken with `camera` (its intrinsics and lens; the pose is not used).
///
/// `image`: (H, W) or (H, W, C) array of uint8, uint16 or float32 (never modified). The view
/// (`keep`, `size`, `new_intrinsics`) is as for ``undistortion_maps``; the maps are resampled by
/// the warp engine (``remap``) with `interpolation` ("nearest", "bilinear" or "bicubic") and
/// `border_value` (a number or one per channel) outside the source.
///
/// Returns (undistorted, mask, new_intrinsics): the image of the output size, an (h, w) bool
/// mask True where the source point lies inside the source footprint
/// [-0.5, W - 0.5) x [-0.5, H - 0.5) (all True with keep="valid"), and the ideal camera's
/// intrinsics (pixels of the undistorted image are K' (X/Z, Y/Z)).
///
/// With a Camera of any model: `target`, `view` and `fov` as for ``undistortion_maps``; the
/// third result is then the target camera.
#[pyfunction]
#[pyo3(signature = (image, camera, *, keep = None, size = None, interpolation = "bilinear", border_value = BorderValue::Scalar(0.0), new_intrinsics = None, threads = Int(0), target = None, view = None, fov = None))]
#[allow(clippy::too_many_arguments)]
fn undistort_image<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    camera: &Bound<'py, PyAny>,
    keep: Option<&str>,
    size: Option<(i64, i64)>,
    interpolation: &str,
    border_value: BorderValue,
    new_intrinsics: Option<PyRef<'py, PyIntrinsics>>,
    threads: Int<i64>,
    target: Option<PyRef<'py, PyCamera>>,
    view: Option<&str>,
    fov: Option<f64>,
) -> PyResult<Bound<'py, PyTuple>> {
    let threads = threads.0;
    let img = AnyImage::extract(image, "image")?;
    let (iw, ih, c, _) = img.geometry();
    let opts = options(py, interpolation, "constant", &border_value, threads, c)?;
    let (job, w, h, third) = if let Ok(cm) = camera.cast::<PyCamera>() {
        if new_intrinsics.is_some() {
            return Err(invalid(py, "new_intrinsics", "expected target= (a Camera) with a Camera"));
        }
        let cam = cm.get().0;
        let (t, (w, h)) = target_view(py, &cam, (iw, ih), keep, size, target, view, fov)?;
        (Job::Camera(cam, t), w, h, Bound::new(py, PyCamera(t))?.into_any())
    } else {
        if target.is_some() || view.is_some() || fov.is_some() {
            return Err(invalid(py, "target", "expected a Camera for target, view or fov (a PinholeCamera has the pinhole view only)"));
        }
        let camera: PyRef<'py, PyPinholeCamera> =
            camera.extract().map_err(|_| invalid(py, "camera", "expected a Camera or a PinholeCamera"))?;
        let cam = camera.0;
        let (nk, (w, h)) = pinhole_intrinsics_view(py, &cam, (iw, ih), keep, size, new_intrinsics)?;
        (Job::Pinhole(cam.intrinsics, cam.distortion, nk), w, h, Bound::new(py, PyIntrinsics(nk))?.into_any())
    };
    let (out, mask) = match &img {
        AnyImage::U8(i) => undistort_typed(py, i, job, (w, h), opts)?,
        AnyImage::U16(i) => undistort_typed(py, i, job, (w, h), opts)?,
        AnyImage::F32(i) => undistort_typed(py, i, job, (w, h), opts)?,
    };
    PyTuple::new(py, [out, mask, third])
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(undistortion_maps, m)?)?;
    m.add_function(wrap_pyfunction!(undistortion_view, m)?)?;
    m.add_function(wrap_pyfunction!(undistort_image, m)?)?;
    Ok(())
}
