//! Geometry on calibrated cameras: triangulation of world points from their pixels in several
//! cameras ([`triangulation`] through 3x4 matrices, [`triangulation_camera`] through cameras of
//! any lens model), the plane camera and plane-induced homographies ([`plane`], chapter section
//! 4.3), and vanishing points and lines ([`vanishing`]). The camera kinds themselves live in
//! [`crate::camera`].
//!
//! Frames and conventions are the crate's (see the crate docs): `cam_from_world` = (R, T) with
//! P_c = R P_w + T, pixel (0, 0) the centre of the top-left pixel.

pub mod plane;
pub mod triangulation;
pub mod triangulation_camera;
pub mod vanishing;
