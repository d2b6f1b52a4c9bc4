//! The equirectangular (longitude-latitude) lens: the lens-plane point is (longitude, latitude)
//! = (atan2(X, Z), atan2(Y, sqrt(X^2 + Z^2))) in radians, latitude positive downwards (the camera
//! frame's Y), so every direction has a point. COLMAP's EQUIRECTANGULAR camera is this lens with
//! the pixel map f_x = w / (2 pi), f_y = h / pi at the image centre; mrcal's LENSMODEL_LONLAT is
//! it with a free pixel map.

use super::{no_coefficients, CoeffJacobian, LensModel, PointJacobian};
use std::f64::consts::{FRAC_PI_2, PI};

/// The longitude-latitude lens (no coefficients).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Equirectangular;

impl LensModel for Equirectangular {
    no_coefficients!("equirectangular", wide = true);
    // the longitude is an angle about the camera's Y axis
    const SHIFT_IS_TURN: [bool; 2] = [true, false];

    #[inline(always)]
    fn project(&self, p: &[f64; 3]) -> Option<[f64; 2]> {
        let h = p[0].hypot(p[2]);
        if !(h > 0.0 || p[1] != 0.0) {
            return None;
        }
        Some([p[0].atan2(p[2]), p[1].atan2(h)])
    }

    fn project_jacobian(&self, p: &[f64; 3], d_point: &mut PointJacobian, _: &mut CoeffJacobian) -> Option<[f64; 2]> {
        let (x, y, z) = (p[0], p[1], p[2]);
        let h2 = x * x + z * z;
        let h = h2.sqrt();
        if !(h > 0.0) {
            // at a pole the longitude has no derivative
            return None;
        }
        let n2 = h2 + y * y;
        *d_point = [[z / h2, 0.0, -x / h2], [-y * x / (h * n2), h / n2, -y * z / (h * n2)]];
        Some([x.atan2(z), y.atan2(h)])
    }

    #[inline]
    fn unproject(&self, d: [f64; 2]) -> Option<[f64; 3]> {
        if !(d[0].abs() <= PI && d[1].abs() <= FRAC_PI_2) {
            return None;
        }
        let (so, co) = d[0].sin_cos();
        let (sa, ca) = d[1].sin_cos();
        Some([ca * so, sa, ca * co])
    }

    fn max_angle(&self) -> f64 {
        PI
    }
}
