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

    /// The radial factor 1 + k1 r^2 + k2 r^4 at (x_d, y_d).
    #[inline]
    fn factor(&self, d: [f64; 2]) -> f64 {
        let r2 = d[0] * d[0] + d[1] * d[1];
        1.0 + r2 * (self.k1 + r2 * self.k2)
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
        // one fixed-point step as the start: d = c / s(c)
        let r2 = c[0] * c[0] + c[1] * c[1];
        let s = 1.0 + r2 * (self.k1 + r2 * self.k2);
        let start = if s > 0.0 { [c[0] / s, c[1] / s] } else { c };
        newton_invert(c, start, |d| self.eval(d), |d| self.factor(d) > 0.0)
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

    /// One step of OpenCV's fixed-point iteration from x = d: x = (d - tangential(d)) / radial(d).
    #[inline]
    fn fixed_point_start(&self, d: [f64; 2]) -> [f64; 2] {
        let [k1, k2, p1, p2, k3, k4, k5, k6] = self.c;
        let (x, y) = (d[0], d[1]);
        let r2 = x * x + y * y;
        let mut radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        if self.count == 8 {
            radial /= 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6));
        }
        if radial.is_nan() || radial <= 0.0 {
            return d;
        }
        let xy2 = 2.0 * x * y;
        [(x - p1 * xy2 - p2 * (r2 + 2.0 * x * x)) / radial, (y - p1 * (r2 + 2.0 * y * y) - p2 * xy2) / radial]
    }

    /// Ideal normalised coordinates from distorted ones: the model inverted by Newton's method;
    /// `None` where it does not converge.
    #[inline]
    pub fn ideal_from_distorted(&self, d: [f64; 2]) -> Option<[f64; 2]> {
        newton_invert(d, self.fixed_point_start(d), |p| self.eval(p), |p| self.radial(p) > 0.0)
    }

    /// The radial factor at r^2 = u and its derivative with respect to u.
    #[inline]
    fn radial_and_slope(&self, u: f64) -> (f64, f64) {
        let [k1, k2, _, _, k3, k4, k5, k6] = self.c;
        let a = 1.0 + u * (k1 + u * (k2 + u * k3));
        let da = k1 + u * (2.0 * k2 + 3.0 * k3 * u);
        if self.count == 8 {
            let b = 1.0 + u * (k4 + u * (k5 + u * k6));
            let db = k4 + u * (2.0 * k5 + 3.0 * k6 * u);
            (a / b, (da * b - a * db) / (b * b))
        } else {
            (a, da)
        }
    }

    /// The radial factor (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6) at (x, y).
    #[inline]
    fn radial(&self, p: [f64; 2]) -> f64 {
        let [k1, k2, _, _, k3, k4, k5, k6] = self.c;
        let r2 = p[0] * p[0] + p[1] * p[1];
        let a = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        if self.count == 8 {
            a / (1.0 + r2 * (k4 + r2 * (k5 + r2 * k6)))
        } else {
            a
        }
    }

    /// [`Self::ideal_from_distorted`] for up to [`LANES`] points at once: a few plain Newton steps
    /// on all lanes interleaved (independent dependency chains keep the core busy; without
    /// tangential terms the steps are taken on the radius alone, an exact reduction), then every
    /// lane is verified (residual at rounding level, positive Jacobian determinant) and any lane
    /// that is not goes through the safeguarded scalar iteration from where it stands. The
    /// answers are those of the scalar method's convergence test, only faster.
    #[inline]
    pub fn ideal_from_distorted_block(&self, d: &[[f64; 2]], out: &mut [Option<[f64; 2]>]) {
        let n = d.len().min(LANES);
        let mut x = [[0.0; 2]; LANES];
        if self.c[2] == 0.0 && self.c[3] == 0.0 {
            // No tangential terms: the model scales each point along its radius, so the 2x2
            // system reduces exactly to one equation in the radius, r radial(r^2) = r_d; the 2D
            // verification below is unchanged.
            let mut r = [0.0; LANES];
            let mut rd = [0.0; LANES];
            for i in 0..n {
                rd[i] = d[i][0].hypot(d[i][1]);
                r[i] = rd[i] / self.radial_and_slope(rd[i] * rd[i]).0;
            }
            for _ in 0..BLOCK_STEPS {
                for i in 0..n {
                    let u = r[i] * r[i];
                    let (rad, drad) = self.radial_and_slope(u);
                    r[i] -= (r[i] * rad - rd[i]) / (rad + 2.0 * u * drad);
                }
            }
            for i in 0..n {
                let s = if rd[i] > 0.0 { r[i] / rd[i] } else { 1.0 };
                x[i] = [d[i][0] * s, d[i][1] * s];
            }
        } else {
            for i in 0..n {
                x[i] = self.fixed_point_start(d[i]);
            }
            self.newton_steps(&d[..n], &mut x[..n]);
        }
        self.verify_block(d, &x[..n], out);
    }

    /// [`BLOCK_STEPS`] plain 2D Newton steps on every lane.
    #[inline]
    fn newton_steps(&self, d: &[[f64; 2]], x: &mut [[f64; 2]]) {
        let n = d.len();
        for _ in 0..BLOCK_STEPS {
            for i in 0..n {
                let (v, j) = self.eval(x[i]);
                let (r0, r1) = (v[0] - d[i][0], v[1] - d[i][1]);
                let inv_det = 1.0 / (j[0][0] * j[1][1] - j[0][1] * j[1][0]);
                x[i][0] -= (j[1][1] * r0 - j[0][1] * r1) * inv_det;
                x[i][1] -= (j[0][0] * r1 - j[1][0] * r0) * inv_det;
            }
        }
    }

    /// Accept the lanes at a verified root; send the others through the safeguarded iteration.
    #[inline]
    fn verify_block(&self, d: &[[f64; 2]], x: &[[f64; 2]], out: &mut [Option<[f64; 2]>]) {
        for i in 0..x.len() {
            let (v, j) = self.eval(x[i]);
            let rn = (v[0] - d[i][0]).abs().max((v[1] - d[i][1]).abs());
            let tight = 4.0 * f64::EPSILON * (1.0 + d[i][0].abs().max(d[i][1].abs()));
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            out[i] = if rn <= tight && det > 0.0 && self.radial(x[i]) > 0.0 {
                Some(x[i])
            } else {
                // restart from the fixed-point start: a lane that went astray may sit near a
                // mirror root, which the safeguarded iteration must not start from
                let d = d[i];
                newton_invert(d, self.fixed_point_start(d), |p| self.eval(p), |p| self.radial(p) > 0.0)
            };
        }
    }
}

/// Points per block of the interleaved Newton iteration.
pub const LANES: usize = 8;
/// Plain Newton steps taken on a block before verification: from the fixed-point start, 3 steps
/// reach rounding level for typical lenses (k1 = -0.3, k2 = 0.1 over a 1280x720 image at f = 1000).
const BLOCK_STEPS: usize = 3;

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

    /// [`Self::ideal_from_distorted`] for up to [`LANES`] points (interleaved for Brown-Conrady).
    #[inline]
    pub fn ideal_from_distorted_block(&self, d: &[[f64; 2]], out: &mut [Option<[f64; 2]>]) {
        match self {
            Distortion::BrownConrady(m) => m.ideal_from_distorted_block(d, out),
            _ => {
                for (o, p) in out.iter_mut().zip(d) {
                    *o = self.ideal_from_distorted(*p);
                }
            }
        }
    }

    /// Apply [`Self::distorted_from_ideal`] to every point (in parallel); failed points are NaN
    /// with `false` in the returned mask. Non-finite input is an error naming `arg`.
    pub fn distort_points(&self, points: &[[f64; 2]], arg: &str) -> Result<(Vec<[f64; 2]>, Vec<bool>)> {
        map_points(arg, points, |p| self.distorted_from_ideal(*p))
    }

    /// Apply [`Self::ideal_from_distorted`] to every point (in parallel); failed points are NaN
    /// with `false` in the returned mask. Non-finite input is an error naming `arg`.
    pub fn undistort_points(&self, points: &[[f64; 2]], arg: &str) -> Result<(Vec<[f64; 2]>, Vec<bool>)> {
        map_blocks(arg, points, |src, dst| self.ideal_from_distorted_block(src, dst))
    }
}

/// Points per parallel task: large enough to amortise scheduling, small enough to balance.
pub(crate) const CHUNK: usize = 8192;

/// `f` over all points in parallel chunks, writing into preallocated outputs; `None` and
/// non-finite results (overflow far from the optical axis) become NaN and `false`. Input rows are
/// checked for finiteness chunk by chunk in the same pass (one read of the input): a non-finite
/// row is an error naming `arg` and the first such row.
pub(crate) fn map_points<const A: usize, const B: usize>(
    arg: &str,
    points: &[[f64; A]],
    f: impl Fn(&[f64; A]) -> Option<[f64; B]> + Sync,
) -> Result<(Vec<[f64; B]>, Vec<bool>)> {
    map_blocks(arg, points, |src, dst| {
        for (d, p) in dst.iter_mut().zip(src) {
            *d = f(p);
        }
    })
}

/// As [`map_points`], with `f` mapping blocks of up to [`LANES`] points at a time.
pub(crate) fn map_blocks<const A: usize, const B: usize>(
    arg: &str,
    points: &[[f64; A]],
    f: impl Fn(&[[f64; A]], &mut [Option<[f64; B]>]) + Sync,
) -> Result<(Vec<[f64; B]>, Vec<bool>)> {
    use rayon::prelude::*;
    use std::sync::atomic::{AtomicUsize, Ordering};
    let first_bad = AtomicUsize::new(usize::MAX);
    let mut out = vec![[0.0; B]; points.len()];
    let mut ok = vec![false; points.len()];
    points
        .par_chunks(CHUNK)
        .zip(out.par_chunks_mut(CHUNK))
        .zip(ok.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(c, ((src, dst), flags))| {
            if let Some(i) = src.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
                first_bad.fetch_min(c * CHUNK + i, Ordering::Relaxed);
                return;
            }
            let mut res = [None; LANES];
            for ((s, d), fl) in src.chunks(LANES).zip(dst.chunks_mut(LANES)).zip(flags.chunks_mut(LANES)) {
                f(s, &mut res[..s.len()]);
                for ((q, flag), r) in d.iter_mut().zip(fl.iter_mut()).zip(&res) {
                    match r {
                        Some(v) if v.iter().all(|c| c.is_finite()) => {
                            *q = *v;
                            *flag = true;
                        }
                        _ => {
                            *q = [f64::NAN; B];
                            *flag = false;
                        }
                    }
                }
            }
        });
    match first_bad.into_inner() {
        usize::MAX => Ok((out, ok)),
        i => Err(Error::invalid(arg, format!("expected finite coordinates, row {i} is {:?}", points[i]))),
    }
}

const MAX_ITERATIONS: usize = 40;
const MAX_HALVINGS: usize = 30;

/// Solve g(x) = target by Newton's method from `start`, halving a step that does not reduce the
/// residual while the residual is above rounding level. Converged means the residual reached
/// rounding level (`tight`, or `loose` once no step improves it any more), the Jacobian
/// determinant at the root is positive and the root is `principal` (its radial factor is
/// positive): a root beyond a fold of g, or one mirrored through the centre, is not the point the
/// lens imaged and is refused.
#[inline]
fn newton_invert(
    target: [f64; 2],
    start: [f64; 2],
    g: impl Fn([f64; 2]) -> ([f64; 2], [[f64; 2]; 2]),
    principal: impl Fn([f64; 2]) -> bool,
) -> Option<[f64; 2]> {
    newton_root(target, start, g).filter(|x| principal(*x))
}

/// The iteration of [`newton_invert`], before the principal-region test.
#[inline]
fn newton_root(
    target: [f64; 2],
    start: [f64; 2],
    g: impl Fn([f64; 2]) -> ([f64; 2], [[f64; 2]; 2]),
) -> Option<[f64; 2]> {
    let scale = 1.0 + target[0].abs().max(target[1].abs());
    let tight = 4.0 * f64::EPSILON * scale;
    let loose = 256.0 * f64::EPSILON * scale;
    let res = |v: [f64; 2]| [v[0] - target[0], v[1] - target[1]];
    let norm = |r: [f64; 2]| r[0].abs().max(r[1].abs());
    let det_of = |j: &[[f64; 2]; 2]| j[0][0] * j[1][1] - j[0][1] * j[1][0];
    let mut x = start;
    let (v, mut j) = g(x);
    let mut r = res(v);
    let mut rn = norm(r);
    for _ in 0..MAX_ITERATIONS {
        let det = det_of(&j);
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
        let mut halvings = 0;
        loop {
            let xn = [x[0] - t * step[0], x[1] - t * step[1]];
            let (vn, jn) = g(xn);
            let rnew = res(vn);
            let rnn = norm(rnew);
            if rnn < rn {
                (x, j, r, rn) = (xn, jn, rnew, rnn);
                break;
            }
            if rn <= loose {
                // at rounding level no step can improve the residual: this is the root
                return (det > 0.0).then_some(x);
            }
            halvings += 1;
            if halvings > MAX_HALVINGS {
                // no descent along the Newton direction: a stationary point, no preimage here
                return None;
            }
            t *= 0.5;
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
        // y = -2.17 maps to y_d = +0.9 with a positive Jacobian determinant (both diagonal terms
        // negative): a mirror root through the centre, refused by its negative radial factor
        assert!(m.ideal_from_distorted([0.0, 0.9]).is_none());
        let mut out = [None; 2];
        m.ideal_from_distorted_block(&[[0.0, 0.9], [0.9, 0.0]], &mut out);
        assert_eq!(out, [None, None]);
        let (out, ok) = Distortion::BrownConrady(m).undistort_points(&[[0.8, 0.0], [0.1, 0.1]], "p").unwrap();
        assert!(out[0][0].is_nan() && !ok[0] && ok[1]);
    }

    #[test]
    fn radial_only_block_agrees_with_the_2d_iteration() {
        for c in [&[-0.3, 0.1, 0.0, 0.0][..], &[-0.25, 0.12, 0.0, 0.0, -0.03, 0.05, 0.01, -0.002][..]] {
            let m = BrownConrady::new(c).unwrap();
            let pts: Vec<[f64; 2]> = (0..40).map(|i| [0.017 * i as f64 - 0.64, 0.36 - 0.018 * i as f64]).chain([[0.0, 0.0], [0.8, 0.5]]).collect();
            let (blocked, ok) = Distortion::BrownConrady(m).undistort_points(&pts, "p").unwrap();
            for ((p, b), f) in pts.iter().zip(&blocked).zip(&ok) {
                match m.ideal_from_distorted(*p) {
                    // both at rounding level of values ~1
                    Some(s) => assert!(*f && (s[0] - b[0]).abs() < 1e-15 && (s[1] - b[1]).abs() < 1e-15, "{p:?}"),
                    None => assert!(!*f && b[0].is_nan()),
                }
            }
        }
    }

    #[test]
    fn block_and_scalar_inversions_agree() {
        // r (1 - 0.3 r^2) folds at r ~ 1.05 (distorted radius ~0.70): the last point has no preimage
        let m = BrownConrady::new(&[-0.3, 0.0, 0.001, -0.002, 0.0]).unwrap();
        let pts: Vec<[f64; 2]> = (0..37).map(|i| [0.02 * i as f64 - 0.4, 0.3 - 0.015 * i as f64]).chain([[0.9, 0.0]]).collect();
        let (blocked, ok) = Distortion::BrownConrady(m).undistort_points(&pts, "p").unwrap();
        for ((p, b), f) in pts.iter().zip(&blocked).zip(&ok) {
            match m.ideal_from_distorted(*p) {
                Some(s) => assert!(*f && (s[0] - b[0]).abs() < 1e-15 && (s[1] - b[1]).abs() < 1e-15),
                None => assert!(!*f && b[0].is_nan()),
            }
        }
        assert!(!ok[37]);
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
