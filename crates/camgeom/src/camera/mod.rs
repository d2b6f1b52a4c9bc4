//! Cameras: every camera kind of the crate, projecting world points to pixels and pixels back to
//! rays, behind one interface ([`CameraKind`]).
//!
//! - [`Camera`]: the one list of central camera models ([`CameraModel`]: COLMAP's, OpenCV's,
//!   the wide-angle ones), a pixel map, a lens from [`crate::lens`] and a pose.
//! - [`ProjectiveCamera`], [`WeakPerspectiveCamera`], [`OrthographicCamera`], [`AffineCamera`]:
//!   the chapter's other cameras (sections 2.3, 4.2).
//! - [`PinholeCamera`]: the standard camera (OpenCV, COLMAP, mrcal): camera frame X right, Y down,
//!   Z forward; p_cam = R p_world + T (`cam_from_world`); normalised (x, y) = (X/Z, Y/Z), then
//!   distortion in normalised coordinates, then K. Pixel (0, 0) is the centre of the top-left
//!   pixel.
//! - [`ChapterCamera`]: the chapter's camera, exactly: its R and T, its M_int with -f_x, -f_y
//!   (Eq. 23), its physical image plane (x = -(x_im - o_x) s_x, Eq. 3) and its radial model (Eq. 4)
//!   in millimetres. It is the standard camera with R' = D R, T' = D T, D = diag(-1, -1, 1);
//!   [`ChapterCamera::to_standard`] and [`PinholeCamera::to_chapter`] convert without loss.

pub mod affine;
pub mod central;
pub mod chapter;
pub mod convert;
pub mod kind;
pub mod models;
pub mod orthographic;
pub mod pinhole;
pub mod projective;
pub mod reproject;
pub mod undistort_map;
pub mod weak_perspective;

pub use affine::{estimate_affine_camera, AffineCamera};
pub use central::{Camera, CameraVisitor, Kernel};
pub use chapter::ChapterCamera;
pub use kind::CameraKind;
pub use models::{CameraModel, PixelMap};
pub use orthographic::OrthographicCamera;
pub use pinhole::PinholeCamera;
pub use projective::ProjectiveCamera;
pub use reproject::{
    panorama_view, pinhole_view, pinhole_view_fov, reproject_image, reprojection_maps, reprojection_maps_as, reprojection_maps_into,
};
pub use undistort_map::{
    new_intrinsics_for_undistortion, undistort_image, undistortion_map, undistortion_maps_as, undistortion_maps_into, Keep, MapValue,
};
pub use weak_perspective::{estimate_weak_perspective_camera, WeakPerspectiveCamera, WeakPerspectiveDiagnostic};

use nalgebra::Matrix3;

/// D = diag(-1, -1, 1): the chapter's camera frame to the standard one (and back).
pub fn chapter_flip() -> Matrix3<f64> {
    Matrix3::from_diagonal(&nalgebra::Vector3::new(-1.0, -1.0, 1.0))
}
