//! The double sphere lens (Usenko, Demmel, Cremers 2018): with d1 = |P| and
//! d2 = |(X, Y, xi d1 + Z)|, the lens-plane point is (X, Y) / (alpha d2 + (1 - alpha)(xi d1 + Z)),
//! xi in [-1, 1], alpha in [0, 1]. xi = 0 is the unified model (UCM) with the same alpha.
//!
//! Valid domain: rays up to the angle where the projection stops increasing or its denominator
//! stops being positive (found once, when the lens is made). Unprojection is closed form.

use super::newton::first_failure;
use super::{check_coefficients, CoeffJacobian, LensModel, PointJacobian};
use crate::error::{Error, Result};
use std::f64::consts::PI;

/// The double sphere lens, coefficients (xi, alpha).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DoubleSphere {
    xi: f64,
    alpha: f64,
    theta_max: f64,
    cos_max: f64,
}

impl LensModel for DoubleSphere {
    const NAME: &'static str = "double_sphere";
    const COEFFS: &'static [&'static str] = &["xi", "alpha"];
    const DEFAULTS: &'static [f64] = &[0.0, 0.5];
    const WIDE: bool = true;

    fn new(c: &[f64]) -> Result<Self> {
        check_coefficients(Self::NAME, Self::COEFFS, c)?;
        let (xi, alpha) = (c[0], c[1]);
        if !(-1.0..=1.0).contains(&xi) {
            return Err(Error::invalid("xi", format!("expected -1 <= xi <= 1, got {xi}")));
        }
        if !(0.0..=1.0).contains(&alpha) {
            return Err(Error::invalid("alpha", format!("expected 0 <= alpha <= 1, got {alpha}")));
        }
        let theta_max = first_failure(PI, |t| {
            let (s, c) = t.sin_cos();
            let w = xi + c;
            let d2 = (s * s + w * w).sqrt();
            let den = alpha * d2 + (1.0 - alpha) * w;
            let dden = -alpha * xi * s / d2 - (1.0 - alpha) * s;
            den > 0.0 && c * den - s * dden > 0.0
        });
        Ok(DoubleSphere { xi, alpha, theta_max, cos_max: theta_max.cos() })
    }

    fn coefficients(&self) -> Vec<f64> {
        vec![self.xi, self.alpha]
    }

    #[inline(always)]
    fn project(&self, p: &[f64; 3]) -> Option<[f64; 2]> {
        let r2 = p[0] * p[0] + p[1] * p[1];
        let d1 = (r2 + p[2] * p[2]).sqrt();
        if !(p[2] >= self.cos_max * d1) {
            return None;
        }
        let w = self.xi * d1 + p[2];
        let d2 = (r2 + w * w).sqrt();
        let den = self.alpha * d2 + (1.0 - self.alpha) * w;
        (den > 0.0).then(|| [p[0] / den, p[1] / den])
    }

    fn project_jacobian(&self, p: &[f64; 3], d_point: &mut PointJacobian, d_coeffs: &mut CoeffJacobian) -> Option<[f64; 2]> {
        let (x, y, z) = (p[0], p[1], p[2]);
        let r2 = x * x + y * y;
        let d1 = (r2 + z * z).sqrt();
        if !(p[2] >= self.cos_max * d1) || !(d1 > 0.0) {
            return None;
        }
        let (xi, a) = (self.xi, self.alpha);
        let w = xi * d1 + z;
        let d2 = (r2 + w * w).sqrt();
        let den = a * d2 + (1.0 - a) * w;
        if !(den > 0.0 && d2 > 0.0) {
            return None;
        }
        let dw = [xi * x / d1, xi * y / d1, xi * z / d1 + 1.0];
        let dd2 = [(x + w * dw[0]) / d2, (y + w * dw[1]) / d2, w * dw[2] / d2];
        let dden: [f64; 3] = std::array::from_fn(|k| a * dd2[k] + (1.0 - a) * dw[k]);
        let dden_c = [a * w * d1 / d2 + (1.0 - a) * d1, d2 - w];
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
        let (xi, a) = (self.xi, self.alpha);
        let r2 = d[0] * d[0] + d[1] * d[1];
        let radicand = 1.0 - (2.0 * a - 1.0) * r2;
        if !(radicand >= 0.0) {
            return None;
        }
        let den = a * radicand.sqrt() + 1.0 - a;
        if !(den > 0.0) {
            return None;
        }
        let mz = (1.0 - a * a * r2) / den;
        let q = mz * mz + (1.0 - xi * xi) * r2;
        if !(q >= 0.0) {
            return None;
        }
        let k = (mz * xi + q.sqrt()) / (mz * mz + r2);
        let v = [k * d[0], k * d[1], k * mz - xi];
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if !(n > 0.0) {
            return None;
        }
        let ray = [v[0] / n, v[1] / n, v[2] / n];
        (ray[2] >= self.cos_max).then_some(ray)
    }

    fn max_angle(&self) -> f64 {
        self.theta_max
    }
}
