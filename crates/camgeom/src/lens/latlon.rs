//! The latitude-longitude lens: the lens-plane point is (latitude, longitude) = (asin(X / |P|),
//! atan2(Y, Z)) in radians, the equirectangular lens turned on its side: the poles lie on the
//! camera's X axis, so the horizontal direction keeps straight vertical lines nearly straight in
//! a wide view of small height. mrcal's LENSMODEL_LATLON is this lens with a free pixel map (its
//! LONLAT is [`crate::lens::equirectangular`]).

use super::{no_coefficients, CoeffJacobian, LensModel, PointJacobian};
use std::f64::consts::{FRAC_PI_2, PI};

/// The latitude-longitude lens (no coefficients).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LatLon;

impl LensModel for LatLon {
    no_coefficients!("latlon", wide = true);
    // the longitude is an angle about the camera's X axis
    const SHIFT_IS_TURN: [bool; 2] = [false, true];

    #[inline(always)]
    fn project(&self, p: &[f64; 3]) -> Option<[f64; 2]> {
        let h = p[1].hypot(p[2]);
        if !(h > 0.0 || p[0] != 0.0) {
            return None;
        }
        Some([p[0].atan2(h), p[1].atan2(p[2])])
    }

    fn project_jacobian(&self, p: &[f64; 3], d_point: &mut PointJacobian, _: &mut CoeffJacobian) -> Option<[f64; 2]> {
        let (x, y, z) = (p[0], p[1], p[2]);
        let h2 = y * y + z * z;
        let h = h2.sqrt();
        if !(h > 0.0) {
            // at a pole the longitude has no derivative
            return None;
        }
        let n2 = h2 + x * x;
        *d_point = [[h / n2, -x * y / (h * n2), -x * z / (h * n2)], [0.0, z / h2, -y / h2]];
        Some([x.atan2(h), y.atan2(z)])
    }

    #[inline]
    fn unproject(&self, d: [f64; 2]) -> Option<[f64; 3]> {
        if !(d[0].abs() <= FRAC_PI_2 && d[1].abs() <= PI) {
            return None;
        }
        let (sa, ca) = d[0].sin_cos();
        let (so, co) = d[1].sin_cos();
        Some([sa, ca * so, ca * co])
    }

    fn max_angle(&self) -> f64 {
        PI
    }
}
