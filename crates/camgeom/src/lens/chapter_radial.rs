//! The chapter's radial model (Eq. 4): x = x_d (1 + k1 r^2 + k2 r^4), r^2 = x_d^2 + y_d^2, maps
//! the DISTORTED (observed) point to the CORRECTED (ideal) one in closed form. The chapter applies
//! it to physical image coordinates (mm); as a lens of a camera it works on normalised coordinates
//! (the camera converts: [`ChapterRadial::rescaled`]).
//!
//! As a lens, the lens-plane point is the distorted one: projecting (ideal -> distorted) solves
//! Eq. 4 along the radius (a bracketed Newton iteration, to full precision), unprojecting is the
//! closed form. Valid domain: distorted radii below the first fold of r (1 + k1 r^2 + k2 r^4)
//! (where it stops increasing or its factor stops being positive).

use super::newton::{first_failure, invert_increasing};
use super::{check_coefficients, perspective, perspective_point, ray_from_normalized, CoeffJacobian, LensModel, PointJacobian};
use crate::error::{check_finite, Result};

/// The chapter's radial model (Eq. 4), distorted -> corrected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChapterRadial {
    k1: f64,
    k2: f64,
    /// The fold: largest distorted radius of the valid domain (infinite if none).
    rd_max: f64,
}

impl ChapterRadial {
    /// Eq. 4 with coefficients k1 (1 / unit^2 of the coordinates it is applied to) and k2
    /// (1 / unit^4).
    pub fn new(k1: f64, k2: f64) -> Result<Self> {
        check_finite("k1", k1)?;
        check_finite("k2", k2)?;
        let rd_max = first_failure(f64::INFINITY, |r| {
            let u = r * r;
            let s = 1.0 + u * (k1 + u * k2);
            s > 0.0 && s + 2.0 * u * (k1 + 2.0 * k2 * u) > 0.0
        });
        Ok(ChapterRadial { k1, k2, rd_max })
    }

    /// Coefficient of r^2.
    pub fn k1(&self) -> f64 {
        self.k1
    }

    /// Coefficient of r^4.
    pub fn k2(&self) -> f64 {
        self.k2
    }

    /// The same lens for coordinates multiplied by `scale` (x' = scale x): k1 / scale^2,
    /// k2 / scale^4. Used to move Eq. 4 between millimetres and normalised coordinates.
    pub fn rescaled(&self, scale: f64) -> Result<Self> {
        let s2 = scale * scale;
        ChapterRadial::new(self.k1 / s2, self.k2 / (s2 * s2))
    }

    #[inline(always)]
    fn factor(&self, u: f64) -> (f64, f64) {
        (1.0 + u * (self.k1 + u * self.k2), self.k1 + 2.0 * self.k2 * u)
    }

    /// Eq. 4: corrected (x, y) from distorted (x_d, y_d), closed form; `None` beyond the fold.
    #[inline]
    pub fn corrected_from_distorted(&self, d: [f64; 2]) -> Option<[f64; 2]> {
        let u = d[0] * d[0] + d[1] * d[1];
        if !(u <= self.rd_max * self.rd_max) {
            return None;
        }
        let s = self.factor(u).0;
        Some([d[0] * s, d[1] * s])
    }

    /// Distorted (x_d, y_d) from corrected (x, y): Eq. 4 inverted along the radius; `None`
    /// where no distorted point inside the fold maps there.
    #[inline]
    pub fn distorted_from_corrected(&self, c: [f64; 2]) -> Option<[f64; 2]> {
        let rc = c[0].hypot(c[1]);
        let s0 = self.factor(rc * rc).0;
        let start = if s0 > 0.0 { rc / s0 } else { rc };
        let rd = invert_increasing(rc, start, self.rd_max, |r| {
            let (s, ds) = self.factor(r * r);
            (r * s, s + 2.0 * r * r * ds)
        })?;
        let k = if rc > 0.0 { rd / rc } else { 1.0 };
        Some([c[0] * k, c[1] * k])
    }
}

impl LensModel for ChapterRadial {
    const NAME: &'static str = "chapter_radial";
    const COEFFS: &'static [&'static str] = &["k1", "k2"];
    const DEFAULTS: &'static [f64] = &[0.0, 0.0];
    const WIDE: bool = false;

    fn new(c: &[f64]) -> Result<Self> {
        check_coefficients(Self::NAME, Self::COEFFS, c)?;
        ChapterRadial::new(c[0], c[1])
    }

    fn coefficients(&self) -> Vec<f64> {
        vec![self.k1, self.k2]
    }

    #[inline(always)]
    fn project(&self, p: &[f64; 3]) -> Option<[f64; 2]> {
        self.distorted_from_corrected(perspective_point(p)?)
    }

    fn project_jacobian(&self, p: &[f64; 3], d_point: &mut PointJacobian, d_coeffs: &mut CoeffJacobian) -> Option<[f64; 2]> {
        let (c, jp) = perspective(p)?;
        let d = self.distorted_from_corrected(c)?;
        // c = d s(|d|^2): dc/dd = s I + 2 s' d d^T, inverted; dc/dk = d (u, u^2)
        let u = d[0] * d[0] + d[1] * d[1];
        let (s, ds) = self.factor(u);
        let m = [[s + 2.0 * ds * d[0] * d[0], 2.0 * ds * d[0] * d[1]], [2.0 * ds * d[0] * d[1], s + 2.0 * ds * d[1] * d[1]]];
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        let inv = [[m[1][1] / det, -m[0][1] / det], [-m[1][0] / det, m[0][0] / det]];
        for i in 0..2 {
            for k in 0..3 {
                d_point[i][k] = inv[i][0] * jp[0][k] + inv[i][1] * jp[1][k];
            }
            for (slot, w) in [u, u * u].into_iter().enumerate() {
                d_coeffs[i][slot] = -(inv[i][0] * d[0] + inv[i][1] * d[1]) * w;
            }
        }
        Some(d)
    }

    #[inline]
    fn unproject(&self, d: [f64; 2]) -> Option<[f64; 3]> {
        self.corrected_from_distorted(d).map(|c| ray_from_normalized(c[0], c[1]))
    }

    fn max_angle(&self) -> f64 {
        let r = self.rd_max;
        if r.is_finite() {
            (r * self.factor(r * r).0).atan()
        } else {
            std::f64::consts::FRAC_PI_2
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_fold() {
        let m = ChapterRadial::new(-0.3, 0.0).unwrap();
        // r (1 - 0.3 r^2) folds at r = 1 / sqrt(0.9)
        assert!((m.rd_max - 1.0 / 0.9f64.sqrt()).abs() < 1e-12);
        assert!(m.corrected_from_distorted([1.1, 0.0]).is_none());
        for d in [[0.3, -0.2], [0.0, 0.0], [0.7, 0.5]] {
            let c = m.corrected_from_distorted(d).unwrap();
            let back = m.distorted_from_corrected(c).unwrap();
            // rounding level on values ~1
            assert!((back[0] - d[0]).abs() < 1e-14 && (back[1] - d[1]).abs() < 1e-14);
        }
        assert!(m.distorted_from_corrected([0.9, 0.0]).is_none());
        assert!(ChapterRadial::new(f64::INFINITY, 0.0).is_err());
    }
}
