//! COLMAP's THIN_PRISM_FISHEYE lens (Weng et al., TPAMI 1992, on the equidistant point): with
//! u = (u, v) the equidistant point theta (X, Y) / r and t = theta^2 = u^2 + v^2,
//!
//! x_d = u (1 + k1 t + k2 t^2 + k3 t^3 + k4 t^4) + 2 p1 u v + p2 (t + 2 u^2) + sx1 t
//! y_d = v (1 + ...) + 2 p2 u v + p1 (t + 2 v^2) + sy1 t
//!
//! coefficients in COLMAP's order (k1, k2, p1, p2, k3, k4, sx1, sy1). Valid domain: theta up to pi
//! or the first radius where the map may stop being one-to-one (the radial part's fold, less the
//! size of the tangential and prism terms); the inverse is the safeguarded 2D Newton iteration.

use super::brown_conrady::tangential_bound;
use super::newton::{first_failure, invert_increasing, newton2};
use super::{check_coefficients, fisheye, fisheye_point, ray_from_fisheye, CoeffJacobian, LensModel, PointJacobian};
use crate::error::Result;
use std::f64::consts::PI;

/// COLMAP's thin-prism fisheye lens.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThinPrismFisheye {
    /// k1, k2, p1, p2, k3, k4, sx1, sy1.
    c: [f64; 8],
    theta_max: f64,
}

impl ThinPrismFisheye {
    #[inline(always)]
    fn radial(&self, t: f64) -> (f64, f64) {
        let c = &self.c;
        (1.0 + t * (c[0] + t * (c[1] + t * (c[4] + t * c[5]))), c[0] + t * (2.0 * c[1] + t * (3.0 * c[4] + 4.0 * c[5] * t)))
    }

    /// The distortion of the equidistant point and its Jacobian.
    #[inline(always)]
    fn distort(&self, u: [f64; 2]) -> ([f64; 2], [[f64; 2]; 2]) {
        let c = &self.c;
        let (p1, p2, sx, sy) = (c[2], c[3], c[6], c[7]);
        let (x, y) = (u[0], u[1]);
        let t = x * x + y * y;
        let (f, df) = self.radial(t);
        let d = [x * f + 2.0 * p1 * x * y + p2 * (t + 2.0 * x * x) + sx * t, y * f + 2.0 * p2 * x * y + p1 * (t + 2.0 * y * y) + sy * t];
        let j = [
            [
                f + 2.0 * x * x * df + 2.0 * p1 * y + 6.0 * p2 * x + 2.0 * sx * x,
                2.0 * x * y * df + 2.0 * p1 * x + 2.0 * p2 * y + 2.0 * sx * y,
            ],
            [
                2.0 * x * y * df + 2.0 * p2 * y + 2.0 * p1 * x + 2.0 * sy * x,
                f + 2.0 * y * y * df + 2.0 * p2 * x + 6.0 * p1 * y + 2.0 * sy * y,
            ],
        ];
        (d, j)
    }
}

impl ThinPrismFisheye {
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

impl LensModel for ThinPrismFisheye {
    const NAME: &'static str = "thin_prism_fisheye";
    const COEFFS: &'static [&'static str] = &["k1", "k2", "p1", "p2", "k3", "k4", "sx1", "sy1"];
    const DEFAULTS: &'static [f64] = &[0.0; 8];
    const WIDE: bool = true;

    fn new(coeffs: &[f64]) -> Result<Self> {
        check_coefficients(Self::NAME, Self::COEFFS, coeffs)?;
        let mut m = ThinPrismFisheye { c: [0.0; 8], theta_max: PI };
        m.c.copy_from_slice(coeffs);
        // one-to-one while the symmetric part of the Jacobian stays positive definite (as for
        // Brown-Conrady: the radial part's bound less the tangential and prism terms' size)
        let tangential = tangential_bound(m.c[2], m.c[3]);
        m.theta_max = first_failure(PI, |t| {
            let (f, df) = m.radial(t * t);
            let prism = 2.0 * m.c[6].hypot(m.c[7]);
            f > 0.0 && f.min(f + 2.0 * t * t * df) - t * (tangential + prism) > 0.0
        });
        Ok(m)
    }

    fn coefficients(&self) -> Vec<f64> {
        self.c.to_vec()
    }

    #[inline(always)]
    fn project(&self, p: &[f64; 3]) -> Option<[f64; 2]> {
        let (u, theta) = fisheye_point(p)?;
        (theta <= self.theta_max).then(|| self.distort(u).0)
    }

    fn project_jacobian(&self, p: &[f64; 3], d_point: &mut PointJacobian, d_coeffs: &mut CoeffJacobian) -> Option<[f64; 2]> {
        let (u, theta, ju) = fisheye(p)?;
        if !(theta <= self.theta_max) {
            return None;
        }
        let (d, jd) = self.distort(u);
        let (x, y) = (u[0], u[1]);
        let t = x * x + y * y;
        let cols: [[f64; 2]; 8] = [
            [x * t, y * t],
            [x * t * t, y * t * t],
            [2.0 * x * y, t + 2.0 * y * y],
            [t + 2.0 * x * x, 2.0 * x * y],
            [x * t * t * t, y * t * t * t],
            [x * t * t * t * t, y * t * t * t * t],
            [t, 0.0],
            [0.0, t],
        ];
        for i in 0..2 {
            for k in 0..3 {
                d_point[i][k] = jd[i][0] * ju[0][k] + jd[i][1] * ju[1][k];
            }
            for (s, col) in cols.iter().enumerate() {
                d_coeffs[i][s] = col[i];
            }
        }
        Some(d)
    }

    fn unproject(&self, d: [f64; 2]) -> Option<[f64; 3]> {
        let u = newton2(
            d,
            self.radial_start(d)?,
            |u| self.distort(u),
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
