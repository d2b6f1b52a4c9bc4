//! The enhanced unified camera model (Khomutenko, Garcia, Martinet 2016; COLMAP's EUCM): the
//! lens-plane point is (X, Y) / (alpha rho + (1 - alpha) Z) with rho = sqrt(beta (X^2 + Y^2) +
//! Z^2), alpha in [0, 1], beta > 0. With beta = 1 it is the unified camera model (UCM, Mei and
//! Geyer in the alpha form: xi = alpha / (1 - alpha)); alpha = 0 is the pinhole.
//!
//! Valid domain: rays up to the angle where the projection stops increasing or its denominator
//! stops being positive (found once, when the lens is made); beyond 90 degrees for alpha > 0
//! (COLMAP's implementation stops at the image plane). Unprojection is closed form.

use super::newton::first_failure;
use super::{check_coefficients, CoeffJacobian, LensModel, PointJacobian};
use crate::error::{Error, Result};
use std::f64::consts::PI;

/// The enhanced unified camera model lens, coefficients (alpha, beta).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Eucm {
    alpha: f64,
    beta: f64,
    theta_max: f64,
    cos_max: f64,
}

impl Eucm {
    /// Is the unit-scaled direction p (norm `n`) in the valid domain?
    #[inline(always)]
    fn inside(&self, p: &[f64; 3], n: f64) -> bool {
        p[2] >= self.cos_max * n
    }
}

impl LensModel for Eucm {
    const NAME: &'static str = "eucm";
    const COEFFS: &'static [&'static str] = &["alpha", "beta"];
    const DEFAULTS: &'static [f64] = &[0.5, 1.0];
    const WIDE: bool = true;

    fn new(c: &[f64]) -> Result<Self> {
        check_coefficients(Self::NAME, Self::COEFFS, c)?;
        let (alpha, beta) = (c[0], c[1]);
        if !(0.0..=1.0).contains(&alpha) {
            return Err(Error::invalid("alpha", format!("expected 0 <= alpha <= 1, got {alpha}")));
        }
        if !(beta > 0.0) {
            return Err(Error::invalid("beta", format!("expected beta > 0, got {beta}")));
        }
        let theta_max = first_failure(PI, |t| {
            let (s, c) = t.sin_cos();
            let q = (beta * s * s + c * c).sqrt();
            let den = alpha * q + (1.0 - alpha) * c;
            let dden = alpha * (beta - 1.0) * s * c / q - (1.0 - alpha) * s;
            den > 0.0 && c * den - s * dden > 0.0
        });
        Ok(Eucm { alpha, beta, theta_max, cos_max: theta_max.cos() })
    }

    fn coefficients(&self) -> Vec<f64> {
        vec![self.alpha, self.beta]
    }

    #[inline(always)]
    fn project(&self, p: &[f64; 3]) -> Option<[f64; 2]> {
        let r2 = p[0] * p[0] + p[1] * p[1];
        if !self.inside(p, (r2 + p[2] * p[2]).sqrt()) {
            return None;
        }
        let rho = (self.beta * r2 + p[2] * p[2]).sqrt();
        let den = self.alpha * rho + (1.0 - self.alpha) * p[2];
        (den > 0.0).then(|| [p[0] / den, p[1] / den])
    }

    fn project_jacobian(&self, p: &[f64; 3], d_point: &mut PointJacobian, d_coeffs: &mut CoeffJacobian) -> Option<[f64; 2]> {
        let (x, y, z) = (p[0], p[1], p[2]);
        let r2 = x * x + y * y;
        if !self.inside(p, (r2 + z * z).sqrt()) {
            return None;
        }
        let (a, b) = (self.alpha, self.beta);
        let rho = (b * r2 + z * z).sqrt();
        let den = a * rho + (1.0 - a) * z;
        if !(den > 0.0 && rho > 0.0) {
            return None;
        }
        let dden = [a * b * x / rho, a * b * y / rho, a * z / rho + 1.0 - a];
        let dden_c = [rho - z, a * r2 / (2.0 * rho)];
        let out = [x / den, y / den];
        for i in 0..2 {
            for k in 0..3 {
                d_point[i][k] = if i == k { 1.0 / den } else { 0.0 } - out[i] * dden[k] / den;
            }
            for s in 0..2 {
                d_coeffs[i][s] = -out[i] * dden_c[s] / den;
            }
        }
        Some(out)
    }

    #[inline]
    fn unproject(&self, d: [f64; 2]) -> Option<[f64; 3]> {
        let (a, b) = (self.alpha, self.beta);
        let r2 = d[0] * d[0] + d[1] * d[1];
        let radicand = 1.0 - (2.0 * a - 1.0) * b * r2;
        if !(radicand >= 0.0) {
            return None;
        }
        let den = a * radicand.sqrt() + 1.0 - a;
        if !(den > 0.0) {
            return None;
        }
        let z = (1.0 - a * a * b * r2) / den;
        let n = (r2 + z * z).sqrt();
        let ray = [d[0] / n, d[1] / n, z / n];
        self.inside(&ray, 1.0).then_some(ray)
    }

    fn max_angle(&self) -> f64 {
        self.theta_max
    }
}
