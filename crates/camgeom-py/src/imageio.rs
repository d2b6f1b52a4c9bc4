//! Bindings for image files: read into numpy arrays, write from them (the core's `imageio`).

use crate::convert::Int;
use crate::errors::{invalid, IntoPy};
use crate::image::{image_out, AnyImage as InImage};
use camgeom::imageio::{self as core, AnyImage, AnyView, ReadOptions};
use pyo3::prelude::*;
use std::path::PathBuf;

/// `read_image(path, *, max_pixels=None)`: (H, W) for one channel, (H, W, C) otherwise.
#[pyfunction]
#[pyo3(signature = (path, *, max_pixels=None))]
fn read_image<'py>(py: Python<'py>, path: PathBuf, max_pixels: Option<&Bound<'py, PyAny>>) -> PyResult<Bound<'py, PyAny>> {
    let mut opts = ReadOptions::default();
    if let Some(m) = max_pixels {
        opts.max_pixels = match m.extract::<i128>() {
            Ok(v) if v >= 1 => v.min(u64::MAX as i128) as u64,
            _ => return Err(invalid(py, "max_pixels", format!("expected a positive integer, got {m}"))),
        };
    }
    let img = py.detach(|| core::read_image(&path, &opts)).py_err(py)?;
    match img {
        AnyImage::U8(i) => {
            let c = i.channels();
            image_out(py, i, c > 1)
        }
        AnyImage::U16(i) => {
            let c = i.channels();
            image_out(py, i, c > 1)
        }
        AnyImage::F32(i) => {
            let c = i.channels();
            image_out(py, i, c > 1)
        }
    }
}

/// `write_image(path, image)`: the format follows the extension; written atomically.
#[pyfunction]
fn write_image(py: Python<'_>, path: PathBuf, image: &Bound<'_, PyAny>) -> PyResult<()> {
    let img = InImage::extract(image, "image")?;
    match &img {
        InImage::U8(i) => {
            let v = i.view();
            py.detach(|| core::write_image(&path, AnyView::U8(v)))
        }
        InImage::U16(i) => {
            let v = i.view();
            py.detach(|| core::write_image(&path, AnyView::U16(v)))
        }
        InImage::F32(i) => {
            let v = i.view();
            py.detach(|| core::write_image(&path, AnyView::F32(v)))
        }
    }
    .py_err(py)
}

/// `check_image_writable(path, dtype, channels)`: raise now if `path` cannot take such an image.
#[pyfunction]
fn check_image_writable(py: Python<'_>, path: PathBuf, dtype: &str, channels: Int<usize>) -> PyResult<()> {
    let channels = channels.0;
    core::check_writable(&path, dtype, channels).py_err(py)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(read_image, m)?)?;
    m.add_function(wrap_pyfunction!(write_image, m)?)?;
    m.add_function(wrap_pyfunction!(check_image_writable, m)?)?;
    m.add("DEFAULT_MAX_IMAGE_PIXELS", core::DEFAULT_MAX_PIXELS)?;
    Ok(())
}
