//! The cylindrical lens: the lens-plane point is (atan2(X, Z), Y / sqrt(X^2 + Z^2)), longitude in
//! radians and height on the unit cylinder about the camera's Y axis. Straight vertical lines stay
//! straight; a view of any horizontal extent up to 360 degrees (an undistortion target for very
//! wide lenses).

use super::{no_coefficients, CoeffJacobian, LensModel, PointJacobian};
use std::f64::consts::PI;

/// The cylindrical lens (no coefficients).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Cylindrical;

impl LensModel for Cylindrical {
    no_coefficients!("cylindrical", wide = true);
    // the longitude is an angle about the camera's Y axis
    const SHIFT_IS_TURN: [bool; 2] = [true, false];

    #[inline(always)]
    fn project(&self, p: &[f64; 3]) -> Option<[f64; 2]> {
        let h = p[0].hypot(p[2]);
        (h > 0.0).then(|| [p[0].atan2(p[2]), p[1] / h])
    }

    fn project_jacobian(&self, p: &[f64; 3], d_point: &mut PointJacobian, _: &mut CoeffJacobian) -> Option<[f64; 2]> {
        let (x, y, z) = (p[0], p[1], p[2]);
        let h2 = x * x + z * z;
        let h = h2.sqrt();
        if !(h > 0.0) {
            return None;
        }
        let h3 = h2 * h;
        *d_point = [[z / h2, 0.0, -x / h2], [-y * x / h3, 1.0 / h, -y * z / h3]];
        Some([x.atan2(z), y / h])
    }

    #[inline]
    fn unproject(&self, d: [f64; 2]) -> Option<[f64; 3]> {
        if !(d[0].abs() <= PI && d[1].is_finite()) {
            return None;
        }
        let (s, c) = d[0].sin_cos();
        let n = (1.0 + d[1] * d[1]).sqrt();
        Some([s / n, d[1] / n, c / n])
    }

    fn max_angle(&self) -> f64 {
        PI
    }
}
