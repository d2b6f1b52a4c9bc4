//! Lens distortion models. The two models go in opposite directions, so each names its direction:
//!
//! - [`ChapterRadial`], the chapter's Eq. 4: x = x_d (1 + k1 r^2 + k2 r^4), r^2 = x_d^2 + y_d^2,
//!   maps DISTORTED coordinates to CORRECTED (ideal) ones in closed form. The chapter applies it
//!   to physical image coordinates (mm); here it works in whatever unit the caller uses (a
//!   camera converts: see [`crate::camera`]).
//! - [`BrownConrady`], OpenCV's model, coefficients in OpenCV's order (k1, k2, p1, p2[, k3[, k4,
//!   k5, k6]]), maps IDEAL normalised coordinates (X/Z, Y/Z) to DISTORTED ones in closed form.
//!
//! The opposite direction of each is found by Newton's method with the analytic 2x2 Jacobian, to
//! full float64 precision. A point where it does not converge (or converges to a root on the far
//! side of a fold of the distortion, where its Jacobian determinant is not positive) comes back as
//! `None` / NaN with a `false` flag, never as a wrong value.

use crate::error::{check_finite, Error, Result};

/// The chapter's radial model (Eq. 4), distorted -> corrected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChapterRadial {
    /// Coefficient of r^2 (unit: 1 / unit^2 of the coordinates it is applied to).
    pub k1: f64,
    /// Coefficient of r^4 (1 / unit^4).
    pub k2: f64,
}

impl ChapterRadial {
    pub fn new(k1: f64, k2: f64) -> Result<Self> {
        check_finite("k1", k1)?;
        check_finite("k2", k2)?;
        Ok(ChapterRadial { k1, k2 })
    }

    /// The same lens for coordinates multiplied by `scale` (x' = scale x): k1 / scale^2,
    /// k2 / scale^4. Used to move Eq. 4 between millimetres and normalised coordinates.
    pub fn rescaled(&self, scale: f64) -> Self {
        let s2 = scale * scale;
        ChapterRadial { k1: self.k1 / s2, k2: self.k2 / (s2 * s2) }
    }

    /// Eq. 4: corrected (x, y) from distorted (x_d, y_d), closed form.
    #[inline]
    pub fn corrected_from_distorted(&self, d: [f64; 2]) -> [f64; 2] {
        let r2 = d[0] * d[0] + d[1] * d[1];
        let s = 1.0 + r2 * (self.k1 + r2 * self.k2);
        [d[0] * s, d[1] * s]
    }

    /// Eq. 4 and its Jacobian with respect to (x_d, y_d).
    #[inline]
    fn eval(&self, d: [f64; 2]) -> ([f64; 2], [[f64; 2]; 2]) {
        let (x, y) = (d[0], d[1]);
        let r2 = x * x + y * y;
        let s = 1.0 + r2 * (self.k1 + r2 * self.k2);
        let ds = 2.0 * (self.k1 + 2.0 * self.k2 * r2); // d s / d x = ds * x
        let xy = ds * x * y;
        ([x * s, y * s], [[s + ds * x * x, xy], [xy, s + ds * y * y]])
    }

    /// Distorted (x_d, y_d) from corrected (x, y): Eq. 4 inverted by Newton's method; `None`
    /// where it does not converge.
    #[inline]
    pub fn distorted_from_corrected(&self, c: [f64; 2]) -> Option<[f64; 2]> {
        newton_invert(c, |d| self.eval(d))
    }
}

/// OpenCV's Brown-Conrady model, ideal normalised -> distorted normalised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BrownConrady {
    /// k1, k2, p1, p2, k3, k4, k5, k6 (OpenCV's order); coefficients beyond `count` are zero.
    c: [f64; 8],
    count: usize,
}

impl BrownConrady {
    /// From 4, 5 or 8 coefficients in OpenCV's order (k1, k2, p1, p2[, k3[, k4, k5, k6]]).
    pub fn new(coeffs: &[f64]) -> Result<Self> {
        if !matches!(coeffs.len(), 4 | 5 | 8) {
            return Err(Error::invalid(
                "coefficients",
                format!("expected 4, 5 or 8 coefficients (k1, k2, p1, p2[, k3[, k4, k5, k6]]), got {}", coeffs.len()),
            ));
        }
        if let Some(v) = coeffs.iter().find(|v| !v.is_finite()) {
            return Err(Error::invalid("coefficients", format!("expected finite values, found {v}")));
        }
        let mut c = [0.0; 8];
        c[..coeffs.len()].copy_from_slice(coeffs);
        Ok(BrownConrady { c, count: coeffs.len() })
    }

    /// The coefficients as given (4, 5 or 8 of them).
    pub fn coefficients(&self) -> &[f64] {
        &self.c[..self.count]
    }

    /// Distorted normalised coordinates from ideal ones (X/Z, Y/Z), closed form, as OpenCV.
    #[inline]
    pub fn distorted_from_ideal(&self, p: [f64; 2]) -> [f64; 2] {
        let [k1, k2, p1, p2, k3, k4, k5, k6] = self.c;
        let (x, y) = (p[0], p[1]);
        let r2 = x * x + y * y;
        let mut radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        if self.count == 8 {
            radial /= 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6));
        }
        let xy2 = 2.0 * x * y;
        [x * radial + p1 * xy2 + p2 * (r2 + 2.0 * x * x), y * radial + p1 * (r2 + 2.0 * y * y) + p2 * xy2]
    }

    /// The model and its Jacobian with respect to (x, y).
    #[inline]
    fn eval(&self, p: [f64; 2]) -> ([f64; 2], [[f64; 2]; 2]) {
        let [k1, k2, p1, p2, k3, k4, k5, k6] = self.c;
        let (x, y) = (p[0], p[1]);
        let r2 = x * x + y * y;
        let a = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let da = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2);
        let (radial, drad) = if self.count == 8 {
            let b = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6));
            let db = k4 + r2 * (2.0 * k5 + 3.0 * k6 * r2);
            (a / b, (da * b - a * db) / (b * b))
        } else {
            (a, da)
        };
        // d radial / dx = 2 x drad, d radial / dy = 2 y drad
        let xy2 = 2.0 * x * y;
        let f = [x * radial + p1 * xy2 + p2 * (r2 + 2.0 * x * x), y * radial + p1 * (r2 + 2.0 * y * y) + p2 * xy2];
        let cross = xy2 * drad + 2.0 * (p1 * x + p2 * y);
        let j = [
            [radial + 2.0 * x * x * drad + 2.0 * p1 * y + 6.0 * p2 * x, cross],
            [cross, radial + 2.0 * y * y * drad + 6.0 * p1 * y + 2.0 * p2 * x],
        ];
        (f, j)
    }

    /// Ideal normalised coordinates from distorted ones: the model inverted by Newton's method;
    /// `None` where it does not converge.
    #[inline]
    pub fn ideal_from_distorted(&self, d: [f64; 2]) -> Option<[f64; 2]> {
        newton_invert(d, |p| self.eval(p))
    }
}

/// A lens model of a camera, in normalised camera coordinates (X/Z, Y/Z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distortion {
    /// An ideal pinhole.
    None,
    /// OpenCV's Brown-Conrady model (closed form ideal -> distorted).
    BrownConrady(BrownConrady),
    /// The chapter's Eq. 4 in normalised coordinates (closed form distorted -> ideal).
    ChapterRadial(ChapterRadial),
}

impl Distortion {
    /// Distorted normalised coordinates from ideal ones; `None` where a Newton inversion (the
    /// chapter's model) does not converge.
    #[inline]
    pub fn distorted_from_ideal(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        match self {
            Distortion::None => Some(p),
            Distortion::BrownConrady(m) => Some(m.distorted_from_ideal(p)),
            Distortion::ChapterRadial(m) => m.distorted_from_corrected(p),
        }
    }

    /// Ideal normalised coordinates from distorted ones; `None` where a Newton inversion
    /// (Brown-Conrady) does not converge.
    #[inline]
    pub fn ideal_from_distorted(&self, d: [f64; 2]) -> Option<[f64; 2]> {
        match self {
            Distortion::None => Some(d),
            Distortion::BrownConrady(m) => m.ideal_from_distorted(d),
            Distortion::ChapterRadial(m) => Some(m.corrected_from_distorted(d)),
        }
    }

    /// Apply [`Self::distorted_from_ideal`] to every point (in parallel); failed points are NaN
    /// with `false` in the returned mask. Non-finite input is an error naming `arg`.
    pub fn distort_points(&self, points: &[[f64; 2]], arg: &str) -> Result<(Vec<[f64; 2]>, Vec<bool>)> {
        crate::error::check_finite_points(arg, points)?;
        Ok(map_points(points, |p| self.distorted_from_ideal(*p)))
    }

    /// Apply [`Self::ideal_from_distorted`] to every point (in parallel); failed points are NaN
    /// with `false` in the returned mask. Non-finite input is an error naming `arg`.
    pub fn undistort_points(&self, points: &[[f64; 2]], arg: &str) -> Result<(Vec<[f64; 2]>, Vec<bool>)> {
        crate::error::check_finite_points(arg, points)?;
        Ok(map_points(points, |p| self.ideal_from_distorted(*p)))
    }
}

/// Points per parallel task: large enough to amortise scheduling, small enough to balance.
pub(crate) const CHUNK: usize = 8192;

/// `f` over all points in parallel chunks, writing into preallocated outputs; `None` and
/// non-finite results (overflow far from the optical axis) become NaN and `false`.
pub(crate) fn map_points<const A: usize, const B: usize>(
    points: &[[f64; A]],
    f: impl Fn(&[f64; A]) -> Option<[f64; B]> + Sync,
) -> (Vec<[f64; B]>, Vec<bool>) {
    use rayon::prelude::*;
    let mut out = vec![[0.0; B]; points.len()];
    let mut ok = vec![false; points.len()];
    points
        .par_chunks(CHUNK)
        .zip(out.par_chunks_mut(CHUNK))
        .zip(ok.par_chunks_mut(CHUNK))
        .for_each(|((src, dst), flags)| {
            for ((p, q), flag) in src.iter().zip(dst.iter_mut()).zip(flags.iter_mut()) {
                match f(p) {
                    Some(v) if v.iter().all(|c| c.is_finite()) => {
                        *q = v;
                        *flag = true;
                    }
                    _ => {
                        *q = [f64::NAN; B];
                        *flag = false;
                    }
                }
            }
        });
    (out, ok)
}

const MAX_ITERATIONS: usize = 40;
const MAX_HALVINGS: usize = 30;

/// Solve g(x) = target by Newton's method from x = target, with step halving when a step does
/// not reduce the residual. Converged means the residual is at rounding level (or the step is,
/// with a residual close to it) and the Jacobian determinant at the root is positive: a root
/// beyond a fold of g is a mirror image, not the point the lens imaged, and is refused.
#[inline]
fn newton_invert(target: [f64; 2], g: impl Fn([f64; 2]) -> ([f64; 2], [[f64; 2]; 2])) -> Option<[f64; 2]> {
    let scale = 1.0 + target[0].abs().max(target[1].abs());
    let tight = 8.0 * f64::EPSILON * scale;
    let loose = 1024.0 * f64::EPSILON * scale;
    let res = |v: [f64; 2]| [v[0] - target[0], v[1] - target[1]];
    let norm = |r: [f64; 2]| r[0].abs().max(r[1].abs());
    let mut x = target;
    let (v, mut j) = g(x);
    let mut r = res(v);
    let mut rn = norm(r);
    for _ in 0..MAX_ITERATIONS {
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        if rn <= tight {
            return (det > 0.0).then_some(x);
        }
        if !(det.is_finite() && det != 0.0) {
            return None;
        }
        let step = [
            (j[1][1] * r[0] - j[0][1] * r[1]) / det,
            (j[0][0] * r[1] - j[1][0] * r[0]) / det,
        ];
        let mut t = 1.0;
        let mut accepted = false;
        for _ in 0..MAX_HALVINGS {
            let xn = [x[0] - t * step[0], x[1] - t * step[1]];
            let (vn, jn) = g(xn);
            let rnew = res(vn);
            let rnn = norm(rnew);
            if rnn < rn || (rnn <= loose && rnn == rn) {
                let tiny = norm([t * step[0], t * step[1]]) <= 4.0 * f64::EPSILON * (1.0 + norm(xn));
                x = xn;
                j = jn;
                r = rnew;
                rn = rnn;
                accepted = true;
                if tiny && rn <= loose {
                    let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
                    return (det > 0.0).then_some(x);
                }
                break;
            }
            t *= 0.5;
        }
        if !accepted {
            // No step reduces the residual: at rounding level this is the root, otherwise a
            // stationary point of the residual (no preimage nearby).
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            return (rn <= loose && det > 0.0).then_some(x);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn refuses_bad_coefficients() {
        assert!(BrownConrady::new(&[0.1, 0.2, 0.0]).is_err());
        assert!(BrownConrady::new(&[0.1, f64::NAN, 0.0, 0.0]).is_err());
        assert!(ChapterRadial::new(f64::INFINITY, 0.0).is_err());
    }

    fn check_jacobian(g: impl Fn([f64; 2]) -> ([f64; 2], [[f64; 2]; 2])) {
        let h = 1e-6;
        for p in [[0.3, -0.2], [-0.5, 0.4], [0.01, 0.7]] {
            let (_, j) = g(p);
            for c in 0..2 {
                let (mut a, mut b) = (p, p);
                a[c] += h;
                b[c] -= h;
                let (fa, fb) = (g(a).0, g(b).0);
                for r in 0..2 {
                    // central differences: truncation error ~h^2, rounding ~1e-16/h
                    let fd = (fa[r] - fb[r]) / (2.0 * h);
                    assert!((fd - j[r][c]).abs() < 1e-8, "d{r}/d{c}: {fd} vs {}", j[r][c]);
                }
            }
        }
    }

    #[test]
    fn jacobians_match_finite_differences() {
        let bc8 = BrownConrady::new(&[-0.2, 0.05, 0.001, -0.002, 0.01, 0.02, -0.01, 0.005]).unwrap();
        let bc5 = BrownConrady::new(&[-0.2, 0.05, 0.001, -0.002, 0.01]).unwrap();
        let ch = ChapterRadial::new(-0.3, 0.1).unwrap();
        check_jacobian(|p| bc8.eval(p));
        check_jacobian(|p| bc5.eval(p));
        check_jacobian(|p| ch.eval(p));
    }

    #[test]
    fn strong_barrel_inverts_to_full_precision() {
        let m = Distortion::BrownConrady(BrownConrady::new(&[-0.3, 0.1, 0.0, 0.0]).unwrap());
        for i in 0..=20 {
            for k in 0..=20 {
                let p = [-0.64 + 0.064 * i as f64, -0.36 + 0.036 * k as f64];
                let d = m.distorted_from_ideal(p).unwrap();
                let q = m.ideal_from_distorted(d).unwrap();
                assert!((q[0] - p[0]).abs() < 1e-14 && (q[1] - p[1]).abs() < 1e-14, "{p:?} -> {q:?}");
            }
        }
    }

    #[test]
    fn beyond_the_fold_is_flagged_not_wrong() {
        // r (1 - 0.3 r^2) peaks at r = 1/sqrt(0.9) with value ~0.703: larger distorted radii
        // have no preimage.
        let m = BrownConrady::new(&[-0.3, 0.0, 0.0, 0.0]).unwrap();
        assert!(m.ideal_from_distorted([0.8, 0.0]).is_none());
        let (out, ok) = Distortion::BrownConrady(m).undistort_points(&[[0.8, 0.0], [0.1, 0.1]], "p").unwrap();
        assert!(out[0][0].is_nan() && !ok[0] && ok[1]);
    }

    proptest! {
        #[test]
        fn chapter_radial_round_trip(k1 in -0.3f64..0.3, k2 in -0.05f64..0.05, x in -0.7f64..0.7, y in -0.7f64..0.7) {
            let m = ChapterRadial::new(k1, k2).unwrap();
            let c = m.corrected_from_distorted([x, y]);
            if let Some(d) = m.distorted_from_corrected(c) {
                prop_assert!((d[0] - x).abs() < 1e-13 && (d[1] - y).abs() < 1e-13);
            } else {
                // Only allowed where the model folds over.
                let (_, j) = m.eval([x, y]);
                prop_assert!(j[0][0] * j[1][1] - j[0][1] * j[1][0] <= 1e-3);
            }
        }

        #[test]
        fn brown_conrady_round_trip(k1 in -0.2f64..0.2, k2 in -0.05f64..0.05, p1 in -0.01f64..0.01,
                                    p2 in -0.01f64..0.01, x in -0.5f64..0.5, y in -0.5f64..0.5) {
            let m = BrownConrady::new(&[k1, k2, p1, p2, 0.01]).unwrap();
            let d = m.distorted_from_ideal([x, y]);
            let q = m.ideal_from_distorted(d).unwrap();
            prop_assert!((q[0] - x).abs() < 1e-13 && (q[1] - y).abs() < 1e-13);
        }
    }
}
