//! The FOV lens (Devernay and Faugeras 2001; COLMAP's FOV, Project Tango's equidistant
//! calibration): the normalised point (x, y) = (X/Z, Y/Z) at radius r is moved to radius
//! atan(2 r tan(omega / 2)) / omega. Closed form both ways: r = tan(r_d omega) / (2 tan(omega / 2)).
//! Valid domain: Z > 0 (as COLMAP); the map has no fold. omega = 0 is the pinhole (the limit).
//!
//! COLMAP evaluates the factor by truncated series where omega^2 or r^2 is below 1e-4 (a few
//! 1e-8 px from the exact value at f = 1000); camgeom evaluates the exact expression everywhere
//! (a series only where its remainder is below rounding).

use super::{check_coefficients, perspective, perspective_point, ray_from_normalized, CoeffJacobian, LensModel, PointJacobian};
use crate::error::{Error, Result};

/// The FOV lens, coefficient omega (radians).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fov {
    omega: f64,
    /// 2 tan(omega / 2) / omega (1 at omega = 0).
    a_over_omega: f64,
    /// 2 tan(omega / 2).
    a: f64,
}

/// atan(s) / s and its derivative divided by s, exact to rounding for every s >= 0.
#[inline(always)]
fn h(s: f64) -> (f64, f64) {
    if s < 1e-4 {
        let s2 = s * s;
        (1.0 - s2 / 3.0 + s2 * s2 / 5.0, -2.0 / 3.0 + 4.0 / 5.0 * s2)
    } else {
        let hv = s.atan() / s;
        (hv, (1.0 / (1.0 + s * s) - hv) / (s * s))
    }
}

impl Fov {
    /// The factor g(r) = atan(a r) / (omega r) and (dg/dr) / r.
    #[inline(always)]
    fn factor(&self, r: f64) -> (f64, f64) {
        let (hv, hq) = h(self.a * r);
        (self.a_over_omega * hv, self.a_over_omega * self.a * self.a * hq)
    }
}

impl LensModel for Fov {
    const NAME: &'static str = "fov";
    const COEFFS: &'static [&'static str] = &["omega"];
    const DEFAULTS: &'static [f64] = &[0.1];
    const WIDE: bool = false;

    fn new(c: &[f64]) -> Result<Self> {
        check_coefficients(Self::NAME, Self::COEFFS, c)?;
        let omega = c[0];
        if !(0.0..std::f64::consts::PI).contains(&omega) {
            return Err(Error::invalid("omega", format!("expected 0 <= omega < pi, got {omega}")));
        }
        let a = 2.0 * (omega / 2.0).tan();
        let a_over_omega = if omega < 1e-6 { 1.0 + omega * omega / 12.0 } else { a / omega };
        Ok(Fov { omega, a_over_omega, a })
    }

    fn coefficients(&self) -> Vec<f64> {
        vec![self.omega]
    }

    #[inline(always)]
    fn project(&self, p: &[f64; 3]) -> Option<[f64; 2]> {
        let [x, y] = perspective_point(p)?;
        let g = self.factor(x.hypot(y)).0;
        Some([x * g, y * g])
    }

    fn project_jacobian(&self, p: &[f64; 3], d_point: &mut PointJacobian, d_coeffs: &mut CoeffJacobian) -> Option<[f64; 2]> {
        let ([x, y], jp) = perspective(p)?;
        let r = x.hypot(y);
        let (g, q) = self.factor(r);
        let m = [[g + q * x * x, q * x * y], [q * x * y, g + q * y * y]];
        // dg/domega = (a' / omega - a / omega^2) h + (a / omega) h'(a r) r a', a' = 1 + a^2 / 4
        let w = self.omega;
        let da = 1.0 + self.a * self.a / 4.0;
        let s = self.a * r;
        let (hv, hq) = h(s);
        let first = if w < 1e-3 { w / 6.0 } else { (w * da - self.a) / (w * w) };
        let dg = first * hv + self.a_over_omega * hq * s * r * da;
        for i in 0..2 {
            for k in 0..3 {
                d_point[i][k] = m[i][0] * jp[0][k] + m[i][1] * jp[1][k];
            }
        }
        d_coeffs[0][0] = x * dg;
        d_coeffs[1][0] = y * dg;
        Some([x * g, y * g])
    }

    #[inline]
    fn unproject(&self, d: [f64; 2]) -> Option<[f64; 3]> {
        let rd = d[0].hypot(d[1]);
        let t = rd * self.omega;
        if !(t < std::f64::consts::FRAC_PI_2) {
            return None;
        }
        // r / r_d = tan(r_d omega) / (r_d a)
        let k = if t < 1e-4 { (1.0 + t * t / 3.0 + 2.0 * t.powi(4) / 15.0) / self.a_over_omega } else { t.tan() / (rd * self.a) };
        Some(ray_from_normalized(d[0] * k, d[1] * k))
    }

    fn max_angle(&self) -> f64 {
        std::f64::consts::FRAC_PI_2
    }
}
