//! Python bindings of camgeom. This crate only converts arrays, calls the core with the GIL
//! released and maps errors: no geometry lives here. One file per area of the API.
// Style lints this code base departs from on purpose: `!(x > t)` refuses NaN together with the
// out-of-range values; index loops over channels and small fixed arrays read as the formulas
// they implement; the (points, mask) tuple types are clearer spelled out than aliased.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop, clippy::type_complexity)]

use pyo3::prelude::*;

mod convert;
mod errors;
mod image;

mod align;
mod calibration;
mod camera;
mod central;
mod checkerboard;
mod features;
mod geometry;
mod homography;
mod imageio;
mod markers;
mod models;
mod mosaic;
mod render;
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
    m.add_function(wrap_pyfunction!(image::release_buffers, m)?)?;
    warp::register(m)?;
    mosaic::register(m)?;
    align::register(m)?;
    models::register(m)?;
    checkerboard::register(m)?;
    markers::register(m)?;
    calibration::register(m)?;
    undistort::register(m)?;
    imageio::register(m)?;
    render::register(m)?;
    Ok(())
}
