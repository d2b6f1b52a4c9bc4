//! camgeom: camera geometry as a textbook chapter defines it, and as OpenCV/COLMAP users expect it.
//!
//! # Conventions (stated once, used everywhere)
//! - Transforms are named `b_from_a`: `cam_from_world` maps world points into the camera frame,
//!   `dst_from_src` maps source pixels to destination pixels. A rigid transform is (R, T) with
//!   P_b = R P_a + T (the chapter's Eq. 5 with a = world, b = camera).
//! - Camera frame: X right, Y down, Z forward (OpenCV, COLMAP, mrcal). The chapter's own camera
//!   (image plane at Z = -f, pixel axes flipped) is supported exactly by [`camera::chapter`] and
//!   converts to this one without loss.
//! - Pixels: (0, 0) is the centre of the top-left pixel, x to the right (columns), y down (rows).
//!   COLMAP's (0.5, 0.5) and MATLAB's (1, 1) conventions are converted at the file boundary.
//! - Units: pixel coordinates in pixels, focal lengths in pixels unless a name says `_mm`,
//!   angles in radians.
//! - Points are slices of `[f64; 2]` or `[f64; 3]`, one row per point. Images are row-major,
//!   interleaved channels.
//! - A point that cannot be projected (at or behind the camera) is NaN in the output and flagged
//!   in a mask; it is never a silently wrong value. Bad arguments and degenerate geometry are
//!   [`Error`]s.
// Style lints this code base departs from on purpose: `!(x > t)` refuses NaN together with the
// out-of-range values; index loops over channels and small fixed arrays read as the formulas
// they implement; the (points, mask) tuple types are clearer spelled out than aliased.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop, clippy::type_complexity)]

pub mod error;
pub use error::{Error, Result};

pub mod align;
pub mod batch;
pub mod calibration;
pub mod camera;
pub mod checkerboard;
pub mod circles;
pub mod distortion;
pub mod features;
pub mod geometry;
pub mod homography;
pub mod image;
pub mod imageio;
pub mod intrinsics;
pub mod lens;
pub(crate) mod linalg;
pub mod markers;
pub mod memory;
pub mod mosaic;
pub mod optim;
pub mod pose;
pub mod projection;
pub mod ransac;
pub mod render;
pub mod rotation;
mod simd;
pub mod warp;
