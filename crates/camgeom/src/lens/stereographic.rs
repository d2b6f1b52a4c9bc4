//! The stereographic lens: the lens-plane point is u = 2 tan(theta / 2) (X, Y) / r, theta the
//! angle from the optical axis, which is 2 (X, Y) / (|P| + Z). It images every direction but the
//! one straight behind, is conformal (small circles stay circles), and is mrcal's
//! LENSMODEL_STEREOGRAPHIC with a free pixel map (the base of its splined models).

use super::{no_coefficients, CoeffJacobian, LensModel, PointJacobian};
use std::f64::consts::PI;

/// The stereographic lens (no coefficients).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stereographic;

/// |P| + Z without the cancellation of |P| - |Z| behind the camera: there it is r^2 / (|P| - Z).
#[inline(always)]
fn norm_plus_z(p: &[f64; 3]) -> (f64, f64) {
    let r2 = p[0] * p[0] + p[1] * p[1];
    let n = (r2 + p[2] * p[2]).sqrt();
    let den = if p[2] >= 0.0 { n + p[2] } else { r2 / (n - p[2]) };
    (n, den)
}

impl LensModel for Stereographic {
    no_coefficients!("stereographic", wide = true);

    #[inline(always)]
    fn project(&self, p: &[f64; 3]) -> Option<[f64; 2]> {
        let (_, den) = norm_plus_z(p);
        // zero for the zero vector and for points straight behind (no azimuth, infinitely far)
        if !(den > 0.0) {
            return None;
        }
        let s = 2.0 / den;
        Some([p[0] * s, p[1] * s])
    }

    fn project_jacobian(&self, p: &[f64; 3], d_point: &mut PointJacobian, _: &mut CoeffJacobian) -> Option<[f64; 2]> {
        let (n, den) = norm_plus_z(p);
        if !(den > 0.0) {
            return None;
        }
        let s = 2.0 / den;
        let (u, v) = (p[0] * s, p[1] * s);
        // d den / d P = P / |P| + (0, 0, 1); u = 2 X / den, so du = s dX - (u / den) d den
        let g = [p[0] / n, p[1] / n, p[2] / n + 1.0];
        let (a, b) = (u / den, v / den);
        *d_point = [[s - a * g[0], -a * g[1], -a * g[2]], [-b * g[0], s - b * g[1], -b * g[2]]];
        Some([u, v])
    }

    #[inline]
    fn unproject(&self, d: [f64; 2]) -> Option<[f64; 3]> {
        let s = d[0] * d[0] + d[1] * d[1];
        if !s.is_finite() {
            return None;
        }
        // the inverse of u = 2 (X, Y) / (1 + Z) on the unit sphere, already of unit length
        let k = 1.0 / (4.0 + s);
        Some([4.0 * d[0] * k, 4.0 * d[1] * k, (4.0 - s) * k])
    }

    fn max_angle(&self) -> f64 {
        PI
    }
}
