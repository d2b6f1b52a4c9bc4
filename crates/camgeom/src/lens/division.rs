//! Fitzgibbon's one-parameter division lens (COLMAP's SIMPLE_DIVISION and DIVISION): the ray of
//! a lens-plane point d is (d, 1 + k |d|^2), so unprojection is closed form and projection solves
//! a quadratic: d = 2 (X, Y) / (Z + sqrt(Z^2 - 4 k (X^2 + Y^2))), the root nearer the centre.
//!
//! Valid domain: for k > 0 the rays within atan(1 / (2 sqrt k)) of the axis (|d| <= 1 / sqrt k,
//! the fold); for k <= 0 every ray with Z + sqrt(...) > 0, which for k < 0 includes rays behind
//! the camera (COLMAP computes the same formula but without this test, so it maps points behind a
//! k >= 0 lens to mirrored pixels).

use super::{check_coefficients, ray_from_normalized, CoeffJacobian, LensModel, PointJacobian};
use crate::error::Result;

/// The division lens, coefficient k.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Division {
    k: f64,
}

/// Z + D with D = sqrt(Z^2 - 4 k rho^2), without the cancellation of Z < 0 (rays behind a
/// k < 0 lens): Z + D = -4 k rho^2 / (D - Z) there.
#[inline(always)]
fn stable_sum(z: f64, d: f64, k: f64, rho2: f64) -> f64 {
    if z >= 0.0 {
        z + d
    } else {
        -4.0 * k * rho2 / (d - z)
    }
}

impl LensModel for Division {
    const NAME: &'static str = "division";
    const COEFFS: &'static [&'static str] = &["k"];
    const DEFAULTS: &'static [f64] = &[0.0];
    const WIDE: bool = false;

    fn new(c: &[f64]) -> Result<Self> {
        check_coefficients(Self::NAME, Self::COEFFS, c)?;
        Ok(Division { k: c[0] })
    }

    fn coefficients(&self) -> Vec<f64> {
        vec![self.k]
    }

    #[inline(always)]
    fn project(&self, p: &[f64; 3]) -> Option<[f64; 2]> {
        let rho2 = p[0] * p[0] + p[1] * p[1];
        let disc2 = p[2] * p[2] - 4.0 * self.k * rho2;
        if !(disc2 >= 0.0) {
            return None;
        }
        let s = stable_sum(p[2], disc2.sqrt(), self.k, rho2);
        if !(s > 0.0) {
            return None;
        }
        let r = 2.0 / s;
        Some([r * p[0], r * p[1]])
    }

    fn project_jacobian(&self, p: &[f64; 3], d_point: &mut PointJacobian, d_coeffs: &mut CoeffJacobian) -> Option<[f64; 2]> {
        let (x, y, z) = (p[0], p[1], p[2]);
        let rho2 = x * x + y * y;
        let disc2 = z * z - 4.0 * self.k * rho2;
        if !(disc2 > 0.0) {
            return None;
        }
        let dd = disc2.sqrt();
        let s = stable_sum(z, dd, self.k, rho2);
        if !(s > 0.0) {
            return None;
        }
        // d_i = 2 P_i / s, s = Z + D, D = sqrt(Z^2 - 4 k rho^2)
        let ds = [-4.0 * self.k * x / dd, -4.0 * self.k * y / dd, 1.0 + z / dd];
        let ds_dk = -2.0 * rho2 / dd;
        let out = [2.0 * x / s, 2.0 * y / s];
        for i in 0..2 {
            for k in 0..3 {
                d_point[i][k] = if i == k { 2.0 / s } else { 0.0 } - out[i] * ds[k] / s;
            }
            d_coeffs[i][0] = -out[i] * ds_dk / s;
        }
        Some(out)
    }

    #[inline]
    fn unproject(&self, d: [f64; 2]) -> Option<[f64; 3]> {
        let r2 = d[0] * d[0] + d[1] * d[1];
        if self.k > 0.0 && !(self.k * r2 <= 1.0) {
            return None;
        }
        let w = 1.0 + self.k * r2;
        let n = (r2 + w * w).sqrt();
        if !(n > 0.0) {
            return None;
        }
        if w > 0.0 {
            // through the normalised point: the same rounding as the perspective lenses
            return Some(ray_from_normalized(d[0] / w, d[1] / w));
        }
        Some([d[0] / n, d[1] / n, w / n])
    }

    fn max_angle(&self) -> f64 {
        if self.k > 0.0 {
            (0.5 / self.k.sqrt()).atan()
        } else if self.k == 0.0 {
            std::f64::consts::FRAC_PI_2
        } else {
            std::f64::consts::PI
        }
    }
}
