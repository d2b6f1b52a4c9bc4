//! COLMAP's RAD_TAN_THIN_PRISM_FISHEYE lens (Project Aria's Fisheye624): the equidistant point
//! u = theta (X, Y) / r is scaled radially, w = u (1 + k0 t + k1 t^2 + ... + k5 t^6) with
//! t = theta^2, then given tangential and thin-prism terms with s = |w|^2:
//!
//! x_d = w_x + 2 p1 w_x w_y + p0 (s + 2 w_x^2) + s0 s + s1 s^2
//! y_d = w_y + 2 p0 w_x w_y + p1 (s + 2 w_y^2) + s2 s + s3 s^2
//!
//! coefficients in COLMAP's order (k0 .. k5, p0, p1, s0 .. s3). Valid domain: theta up to pi or
//! the first angle where the map may stop being one-to-one (the radial part's fold, or the
//! tangential and prism terms outweighing the identity); the inverse is the safeguarded 2D
//! Newton iteration.

use super::brown_conrady::{prism_bound, tangential_bound};
use super::newton::{first_failure, invert_increasing, newton2};
use super::{check_coefficients, fisheye, fisheye_point, ray_from_fisheye, CoeffJacobian, LensModel, PointJacobian};
use crate::error::Result;
use std::f64::consts::PI;

/// COLMAP's radial-tangential-thin-prism fisheye lens.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RadTanThinPrismFisheye {
    /// k0 .. k5, p0, p1, s0, s1, s2, s3.
    c: [f64; 12],
    theta_max: f64,
}

/// The scaled point w, the distorted point, dD/dw and dw/du.
type Distorted = ([f64; 2], [f64; 2], [[f64; 2]; 2], [[f64; 2]; 2]);

impl RadTanThinPrismFisheye {
    /// The radial factor at t = theta^2 and its derivative with respect to t.
    #[inline(always)]
    fn radial(&self, t: f64) -> (f64, f64) {
        let k = &self.c[..6];
        let mut f = 0.0;
        let mut df = 0.0;
        for i in (0..6).rev() {
            f = f * t + k[i];
            df = df * t + (i + 1) as f64 * k[i];
        }
        (1.0 + t * f, df)
    }

    /// (w, the distorted point, dD/dw, dw/du).
    #[inline(always)]
    fn distort(&self, u: [f64; 2]) -> Distorted {
        let c = &self.c;
        let (p0, p1, s0, s1, s2, s3) = (c[6], c[7], c[8], c[9], c[10], c[11]);
        let t = u[0] * u[0] + u[1] * u[1];
        let (f, df) = self.radial(t);
        let w = [u[0] * f, u[1] * f];
        let jw = [[f + 2.0 * df * u[0] * u[0], 2.0 * df * u[0] * u[1]], [2.0 * df * u[0] * u[1], f + 2.0 * df * u[1] * u[1]]];
        let (x, y) = (w[0], w[1]);
        let s = x * x + y * y;
        let d = [
            x + 2.0 * p1 * x * y + p0 * (s + 2.0 * x * x) + s * (s0 + s1 * s),
            y + 2.0 * p0 * x * y + p1 * (s + 2.0 * y * y) + s * (s2 + s3 * s),
        ];
        let (gx, gy) = (2.0 * s0 + 4.0 * s1 * s, 2.0 * s2 + 4.0 * s3 * s);
        let jd = [
            [1.0 + 2.0 * p1 * y + 6.0 * p0 * x + gx * x, 2.0 * p1 * x + 2.0 * p0 * y + gx * y],
            [2.0 * p0 * y + 2.0 * p1 * x + gy * x, 1.0 + 2.0 * p0 * x + 6.0 * p1 * y + gy * y],
        ];
        (w, d, jd, jw)
    }

    #[inline(always)]
    fn distort_jac(&self, u: [f64; 2]) -> ([f64; 2], [[f64; 2]; 2]) {
        let (_, d, jd, jw) = self.distort(u);
        (d, std::array::from_fn(|i| std::array::from_fn(|k| jd[i][0] * jw[0][k] + jd[i][1] * jw[1][k])))
    }
}

impl RadTanThinPrismFisheye {
    /// The start of the 2D iteration: the radial part inverted alone (the tangential and prism
    /// terms are small corrections).
    fn radial_start(&self, d: [f64; 2]) -> Option<[f64; 2]> {
        let rd = d[0].hypot(d[1]);
        let t = invert_increasing(rd, rd, self.theta_max, |t| {
            let (f, df) = self.radial(t * t);
            (t * f, f + 2.0 * t * t * df)
        })
        .unwrap_or(rd.min(self.theta_max));
        Some(if rd > 0.0 { [d[0] * t / rd, d[1] * t / rd] } else { d })
    }
}

impl LensModel for RadTanThinPrismFisheye {
    const NAME: &'static str = "rad_tan_thin_prism_fisheye";
    const COEFFS: &'static [&'static str] = &["k0", "k1", "k2", "k3", "k4", "k5", "p0", "p1", "s0", "s1", "s2", "s3"];
    const DEFAULTS: &'static [f64] = &[0.0; 12];
    const WIDE: bool = true;

    fn new(coeffs: &[f64]) -> Result<Self> {
        check_coefficients(Self::NAME, Self::COEFFS, coeffs)?;
        let mut m = RadTanThinPrismFisheye { c: [0.0; 12], theta_max: PI };
        m.c.copy_from_slice(coeffs);
        // the radial scaling must be one-to-one (its fold) and the tangential and prism terms
        // must keep the symmetric part of their map's Jacobian (identity plus their terms)
        // positive definite at the scaled radius
        let tangential = tangential_bound(m.c[7], m.c[6]);
        m.theta_max = first_failure(PI, |t| {
            let (f, df) = m.radial(t * t);
            let w = t * f;
            let m2 = 1.0 - w * (tangential + prism_bound([m.c[8], m.c[9], m.c[10], m.c[11]], w * w));
            f > 0.0 && f + 2.0 * t * t * df > 0.0 && m2 > 0.0
        });
        Ok(m)
    }

    fn coefficients(&self) -> Vec<f64> {
        self.c.to_vec()
    }

    #[inline(always)]
    fn project(&self, p: &[f64; 3]) -> Option<[f64; 2]> {
        let (u, theta) = fisheye_point(p)?;
        (theta <= self.theta_max).then(|| self.distort(u).1)
    }

    fn project_jacobian(&self, p: &[f64; 3], d_point: &mut PointJacobian, d_coeffs: &mut CoeffJacobian) -> Option<[f64; 2]> {
        let (u, theta, ju) = fisheye(p)?;
        if !(theta <= self.theta_max) {
            return None;
        }
        let (w, d, jd, jw) = self.distort(u);
        let t = u[0] * u[0] + u[1] * u[1];
        let (x, y) = (w[0], w[1]);
        let s = x * x + y * y;
        let mut tp = 1.0;
        for k in 0..6 {
            tp *= t;
            // dw/dk = u t^(k+1), through dD/dw
            for (row, j) in d_coeffs.iter_mut().zip(&jd) {
                row[k] = j[0] * u[0] * tp + j[1] * u[1] * tp;
            }
        }
        let rest: [[f64; 2]; 6] =
            [[s + 2.0 * x * x, 2.0 * x * y], [2.0 * x * y, s + 2.0 * y * y], [s, 0.0], [s * s, 0.0], [0.0, s], [0.0, s * s]];
        for i in 0..2 {
            for (k, col) in rest.iter().enumerate() {
                d_coeffs[i][6 + k] = col[i];
            }
            let j: [f64; 2] = std::array::from_fn(|k| jd[i][0] * jw[0][k] + jd[i][1] * jw[1][k]);
            for k in 0..3 {
                d_point[i][k] = j[0] * ju[0][k] + j[1] * ju[1][k];
            }
        }
        Some(d)
    }

    fn unproject(&self, d: [f64; 2]) -> Option<[f64; 3]> {
        let u = newton2(
            d,
            self.radial_start(d)?,
            |u| self.distort_jac(u),
            |u| {
                let t = u[0] * u[0] + u[1] * u[1];
                self.radial(t).0 > 0.0 && t.sqrt() <= self.theta_max
            },
        )?;
        ray_from_fisheye(u, u[0].hypot(u[1]))
    }

    fn max_angle(&self) -> f64 {
        self.theta_max
    }
}
