//! The ideal perspective lens: the lens-plane point is the normalised point (X/Z, Y/Z), defined
//! for Z > 0. COLMAP's SIMPLE_PINHOLE and PINHOLE.

use super::{no_coefficients, perspective, perspective_point, ray_from_normalized, CoeffJacobian, LensModel, PointJacobian};

/// No distortion.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pinhole;

impl LensModel for Pinhole {
    no_coefficients!("pinhole", wide = false);

    #[inline(always)]
    fn project(&self, p: &[f64; 3]) -> Option<[f64; 2]> {
        perspective_point(p)
    }

    #[inline(always)]
    fn project_jacobian(&self, p: &[f64; 3], d_point: &mut PointJacobian, _: &mut CoeffJacobian) -> Option<[f64; 2]> {
        let (x, j) = perspective(p)?;
        *d_point = j;
        Some(x)
    }

    #[inline(always)]
    fn unproject(&self, d: [f64; 2]) -> Option<[f64; 3]> {
        Some(ray_from_normalized(d[0], d[1]))
    }

    fn max_angle(&self) -> f64 {
        std::f64::consts::FRAC_PI_2
    }
}
