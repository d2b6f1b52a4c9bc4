//! Python bindings of camgeom. This crate only converts arrays, calls the core with the GIL
//! released and maps errors: no geometry lives here. One file per area of the API.

use pyo3::prelude::*;

mod convert;
mod errors;
mod image;

mod calibration;
mod camera;
mod central;
mod checkerboard;
mod features;
mod geometry;
mod homography;
mod imageio;
mod models;
mod render;
mod mosaic;
mod undistort;
mod warp;

#[pymodule]
fn _camgeom(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    geometry::register(m)?;
    camera::register(m)?;
    central::register(m)?;
    homography::register(m)?;
    features::register(m)?;
    warp::register(m)?;
    mosaic::register(m)?;
    models::register(m)?;
    checkerboard::register(m)?;
    calibration::register(m)?;
    undistort::register(m)?;
    imageio::register(m)?;
    render::register(m)?;
    Ok(())
}
