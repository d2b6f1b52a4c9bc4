//! OpenCV's Brown-Conrady lens: the normalised point (x, y) = (X/Z, Y/Z) is distorted as
//!
//! x'' = x (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6) + 2 p1 x y
//!       + p2 (r^2 + 2 x^2) + s1 r^2 + s2 r^4
//! y'' = y (...) / (...) + p1 (r^2 + 2 y^2) + 2 p2 x y + s3 r^2 + s4 r^4
//!
//! then, with a tilted sensor (tau_x, tau_y), mapped by OpenCV's tilt homography. The 14
//! coefficients are OpenCV's, in its order (k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4,
//! tau_x, tau_y); its 4-, 5-, 8- and 12-coefficient models are this one with the rest zero, and so
//! are COLMAP's SIMPLE_RADIAL (k = k1), RADIAL, OPENCV and FULL_OPENCV, and Bouguet's model.
//!
//! Valid domain: Z > 0 and r below the first radius at which the model may stop being
//! one-to-one: where the smallest eigenvalue of the symmetric part of its Jacobian may reach zero
//! (a map whose Jacobian has a positive definite symmetric part on a disc is one-to-one there).
//! Without tangential and prism terms this is exactly the first fold of the radial part, where
//! r (radial factor) stops increasing (k1 = -0.3 alone folds at r = 1.054: the point (2, 0, 1) has
//! no pixel); those terms, bounded by their size times r, shrink it slightly.

use super::newton::{first_failure, invert_increasing, newton2};
use super::{check_coefficients, perspective, perspective_point, ray_from_normalized, CoeffJacobian, LensModel, PointJacobian};
use crate::batch::LANES;
use crate::error::{Error, Result};

/// Plain Newton steps taken on a block before verification: from the fixed-point start, 3 steps
/// reach rounding level for typical lenses (k1 = -0.3, k2 = 0.1 over a 1280x720 image at f = 1000).
const BLOCK_STEPS: usize = 3;

/// OpenCV's sensor tilt: the homography `m` (and its inverse) and its derivatives with respect to
/// tau_x and tau_y.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Tilt {
    m: [[f64; 3]; 3],
    inv: [[f64; 3]; 3],
    d_tau: [[[f64; 3]; 3]; 2],
}

fn mul3(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

fn add3(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|i| std::array::from_fn(|j| a[i][j] + b[i][j]))
}

impl Tilt {
    /// OpenCV's computeTiltProjectionMatrix: M = P_z R_xy with R_xy = R_y(tau_y) R_x(tau_x) and
    /// P_z the projection back onto the plane z = 1 along the tilted axis.
    fn new(tau_x: f64, tau_y: f64) -> Option<Self> {
        let (sx, cx) = tau_x.sin_cos();
        let (sy, cy) = tau_y.sin_cos();
        let rx = [[1.0, 0.0, 0.0], [0.0, cx, sx], [0.0, -sx, cx]];
        let drx = [[0.0, 0.0, 0.0], [0.0, -sx, cx], [0.0, -cx, -sx]];
        let ry = [[cy, 0.0, -sy], [0.0, 1.0, 0.0], [sy, 0.0, cy]];
        let dry = [[-sy, 0.0, -cy], [0.0, 0.0, 0.0], [cy, 0.0, -sy]];
        let proj = |r: &[[f64; 3]; 3]| [[r[2][2], 0.0, -r[0][2]], [0.0, r[2][2], -r[1][2]], [0.0, 0.0, 0.0]];
        let rxy = mul3(&ry, &rx);
        let mut pz = proj(&rxy);
        pz[2][2] = 1.0;
        let m = mul3(&pz, &rxy);
        // d M = d P_z R_xy + P_z d R_xy, d P_z linear in d R_xy (its constant entry drops out)
        let d = |drxy: [[f64; 3]; 3]| add3(&mul3(&proj(&drxy), &rxy), &mul3(&pz, &drxy));
        let d_tau = [d(mul3(&ry, &drx)), d(mul3(&dry, &rx))];
        let inv = nalgebra::Matrix3::from_fn(|i, j| m[i][j]).try_inverse()?;
        Some(Tilt { m, inv: std::array::from_fn(|i| std::array::from_fn(|j| inv[(i, j)])), d_tau })
    }

    #[inline]
    fn apply(m: &[[f64; 3]; 3], p: [f64; 2]) -> Option<[f64; 3]> {
        let v: [f64; 3] = std::array::from_fn(|i| m[i][0] * p[0] + m[i][1] * p[1] + m[i][2]);
        (v[2] > 0.0).then_some(v)
    }
}

/// A bound on the Frobenius norm of the tangential terms' Jacobian divided by r, for OpenCV's
/// tangential terms with coefficients (p1, p2) (COLMAP's fisheye models use the same form).
pub(crate) fn tangential_bound(p1: f64, p2: f64) -> f64 {
    let (a, b) = (p1.abs(), p2.abs());
    ((2.0 * a + 6.0 * b).powi(2) + 2.0 * (2.0 * a + 2.0 * b).powi(2) + (6.0 * a + 2.0 * b).powi(2)).sqrt()
}

/// A bound on the Frobenius norm of the Jacobian of thin-prism terms (s1 u + s2 u^2,
/// s3 u + s4 u^2), u = r^2, divided by r.
pub(crate) fn prism_bound(s: [f64; 4], u: f64) -> f64 {
    let g1 = 2.0 * s[0].abs() + 4.0 * s[1].abs() * u;
    let g2 = 2.0 * s[2].abs() + 4.0 * s[3].abs() * u;
    (g1 * g1 + g2 * g2).sqrt()
}

/// OpenCV's Brown-Conrady model with up to 14 coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BrownConrady {
    /// k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4, tau_x, tau_y.
    c: [f64; 14],
    /// How many of them the caller gave (OpenCV's 4, 5, 8, 12 or 14).
    count: usize,
    rational: bool,
    tangential: bool,
    prism: bool,
    tilted: bool,
    /// The tilt homography (the identity, with its derivatives, when untilted).
    tilt: Tilt,
    /// The fold radius, squared (infinite when the radial part never folds).
    r2_max: f64,
}

/// The radial factor and its slope at r^2 = u.
#[inline(always)]
fn radial(c: &[f64; 14], rational: bool, u: f64) -> (f64, f64) {
    let a = 1.0 + u * (c[0] + u * (c[1] + u * c[4]));
    let da = c[0] + u * (2.0 * c[1] + 3.0 * c[4] * u);
    if rational {
        let b = 1.0 + u * (c[5] + u * (c[6] + u * c[7]));
        let db = c[5] + u * (2.0 * c[6] + 3.0 * c[7] * u);
        (a / b, (da * b - a * db) / (b * b))
    } else {
        (a, da)
    }
}

/// The radial and tangential distortion of each point in place, NaN beyond the fold: the
/// operations of [`BrownConrady::distorted_from_ideal`] without prism and tilt, in its order.
#[inline(always)]
fn distort_run<const RATIONAL: bool>(c: &[f64; 14], r2_max: f64, xs: &mut [f64], ys: &mut [f64]) {
    let (k1, k2, p1, p2, k3, k4, k5, k6) = (c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]);
    for (x, y) in xs.iter_mut().zip(ys.iter_mut()) {
        let (a, b) = (*x, *y);
        let u = a * a + b * b;
        let mut rad = 1.0 + u * (k1 + u * (k2 + u * k3));
        if RATIONAL {
            rad /= 1.0 + u * (k4 + u * (k5 + u * k6));
        }
        let xy2 = 2.0 * a * b;
        let dx = a * rad + p1 * xy2 + p2 * (u + 2.0 * a * a);
        let dy = b * rad + p1 * (u + 2.0 * b * b) + p2 * xy2;
        let inside = u <= r2_max;
        *x = if inside { dx } else { f64::NAN };
        *y = if inside { dy } else { f64::NAN };
    }
}

impl BrownConrady {
    /// From 4, 5, 8, 12 or 14 coefficients in OpenCV's order (missing ones are zero).
    pub fn from_opencv(coeffs: &[f64]) -> Result<Self> {
        if !matches!(coeffs.len(), 4 | 5 | 8 | 12 | 14) {
            return Err(Error::invalid(
                "coefficients",
                format!(
                    "expected 4, 5, 8, 12 or 14 coefficients (k1, k2, p1, p2[, k3[, k4, k5, k6[, s1, s2, s3, s4[, tau_x, tau_y]]]]), got {}",
                    coeffs.len()
                ),
            ));
        }
        let mut c = [0.0; 14];
        c[..coeffs.len()].copy_from_slice(coeffs);
        let mut m = Self::new(&c)?;
        m.count = coeffs.len();
        Ok(m)
    }

    /// The OpenCV coefficient list: as many as given to [`Self::from_opencv`], or the shortest
    /// of 4, 5, 8, 12 or 14 that holds the lens if more are non-zero.
    pub fn opencv_coefficients(&self) -> Vec<f64> {
        let last = self.c.iter().rposition(|v| *v != 0.0).map_or(0, |i| i + 1).max(self.count);
        let n = [4, 5, 8, 12, 14].into_iter().find(|n| *n >= last).expect("at most 14");
        self.c[..n].to_vec()
    }

    /// The distortion (without the tilt) and its 2x2 Jacobian with respect to (x, y).
    #[inline(always)]
    fn distort_jac(&self, x: f64, y: f64) -> ([f64; 2], [[f64; 2]; 2]) {
        let c = &self.c;
        let u = x * x + y * y;
        let (rad, drad) = radial(c, self.rational, u);
        let (p1, p2) = (c[2], c[3]);
        let xy2 = 2.0 * x * y;
        let mut f = [x * rad + p1 * xy2 + p2 * (u + 2.0 * x * x), y * rad + p1 * (u + 2.0 * y * y) + p2 * xy2];
        let cross = xy2 * drad + 2.0 * (p1 * x + p2 * y);
        let mut j = [
            [rad + 2.0 * x * x * drad + 2.0 * p1 * y + 6.0 * p2 * x, cross],
            [cross, rad + 2.0 * y * y * drad + 6.0 * p1 * y + 2.0 * p2 * x],
        ];
        if self.prism {
            let (s1, s2, s3, s4) = (c[8], c[9], c[10], c[11]);
            f[0] += u * (s1 + s2 * u);
            f[1] += u * (s3 + s4 * u);
            // d (s u + t u^2) / dx = (2 s + 4 t u) x
            let (gx, gy) = (2.0 * s1 + 4.0 * s2 * u, 2.0 * s3 + 4.0 * s4 * u);
            j[0][0] += gx * x;
            j[0][1] += gx * y;
            j[1][0] += gy * x;
            j[1][1] += gy * y;
        }
        (f, j)
    }

    /// The distortion without the tilt.
    #[inline(always)]
    fn distort(&self, x: f64, y: f64) -> [f64; 2] {
        let c = &self.c;
        let u = x * x + y * y;
        let mut rad = 1.0 + u * (c[0] + u * (c[1] + u * c[4]));
        if self.rational {
            rad /= 1.0 + u * (c[5] + u * (c[6] + u * c[7]));
        }
        let xy2 = 2.0 * x * y;
        let mut f = [x * rad + c[2] * xy2 + c[3] * (u + 2.0 * x * x), y * rad + c[2] * (u + 2.0 * y * y) + c[3] * xy2];
        if self.prism {
            f[0] += u * (c[8] + c[9] * u);
            f[1] += u * (c[10] + c[11] * u);
        }
        f
    }

    /// The radial factor at (x, y).
    #[inline(always)]
    fn radial_at(&self, p: [f64; 2]) -> f64 {
        radial(&self.c, self.rational, p[0] * p[0] + p[1] * p[1]).0
    }

    /// Is (x, y) in the valid domain (inside the fold)?
    #[inline(always)]
    fn inside(&self, p: [f64; 2]) -> bool {
        p[0] * p[0] + p[1] * p[1] <= self.r2_max
    }

    /// One step of OpenCV's fixed-point iteration from x = d: x = (d - tangential(d)) / radial(d).
    #[inline]
    fn fixed_point_start(&self, d: [f64; 2]) -> [f64; 2] {
        let c = &self.c;
        let (x, y) = (d[0], d[1]);
        let u = x * x + y * y;
        let rad = radial(c, self.rational, u).0;
        if rad.is_nan() || rad <= 0.0 {
            return d;
        }
        let xy2 = 2.0 * x * y;
        [(x - c[2] * xy2 - c[3] * (u + 2.0 * x * x)) / rad, (y - c[2] * (u + 2.0 * y * y) - c[3] * xy2) / rad]
    }

    /// The radial part inverted alone along the radius of `d` (exact without tangential and
    /// prism terms, the start of the 2D iteration with them); `None` beyond the fold.
    #[inline]
    fn undistort_radial(&self, d: [f64; 2]) -> Option<[f64; 2]> {
        let rd = d[0].hypot(d[1]);
        let r = invert_increasing(rd, rd / radial(&self.c, self.rational, rd * rd).0, self.r2_max.sqrt(), |r| {
            let (f, df) = radial(&self.c, self.rational, r * r);
            (r * f, f + 2.0 * r * r * df)
        })?;
        let s = if rd > 0.0 { r / rd } else { 1.0 / radial(&self.c, self.rational, 0.0).0 };
        Some([d[0] * s, d[1] * s])
    }

    /// The normalised point whose distortion (without the tilt) is `d`; `None` beyond the fold or
    /// where the iteration does not converge.
    #[inline]
    fn undistort(&self, d: [f64; 2]) -> Option<[f64; 2]> {
        if !self.tangential && !self.prism {
            // the model scales each point along its radius: one equation in the radius
            return self.undistort_radial(d);
        }
        // the tangential and prism terms may move a point inside the fold beyond the radial
        // part's image: start on the fold's circle then, along d
        let start = self.undistort_radial(d).unwrap_or_else(|| {
            let (rd, rm) = (d[0].hypot(d[1]), self.r2_max.sqrt());
            if rm.is_finite() && rd > 0.0 {
                [d[0] * rm / rd, d[1] * rm / rd]
            } else {
                self.fixed_point_start(d)
            }
        });
        newton2(d, start, |p| self.distort_jac(p[0], p[1]), |p| self.radial_at(p) > 0.0 && self.inside(p))
    }

    /// Distorted normalised coordinates of ideal ones (x, y) = (X/Z, Y/Z), tilt included;
    /// `None` beyond the fold.
    #[inline(always)]
    pub fn distorted_from_ideal(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        if !self.inside(p) {
            return None;
        }
        let d = self.distort(p[0], p[1]);
        if !self.tilted {
            return Some(d);
        }
        Tilt::apply(&self.tilt.m, d).map(|v| [v[0] / v[2], v[1] / v[2]])
    }

    /// [`Self::distorted_from_ideal`] of the points (xs[i], ys[i]) in place, NaN where it is
    /// `None`: without prism or tilt terms a branch-free loop the compiler vectorises, with the
    /// same operations in the same order as the scalar map (the same bits).
    #[inline(always)]
    pub fn distort_in_place(&self, xs: &mut [f64], ys: &mut [f64]) {
        if self.tilted || self.prism {
            for (x, y) in xs.iter_mut().zip(ys.iter_mut()) {
                let d = self.distorted_from_ideal([*x, *y]).unwrap_or([f64::NAN; 2]);
                (*x, *y) = (d[0], d[1]);
            }
        } else if self.rational {
            distort_run::<true>(&self.c, self.r2_max, xs, ys);
        } else {
            distort_run::<false>(&self.c, self.r2_max, xs, ys);
        }
    }

    /// Ideal normalised coordinates of distorted ones, by Newton's method; `None` where there is
    /// no preimage inside the fold.
    #[inline]
    pub fn ideal_from_distorted(&self, d: [f64; 2]) -> Option<[f64; 2]> {
        if !self.tilted {
            return self.undistort(d);
        }
        let v = Tilt::apply(&self.tilt.inv, d)?;
        self.undistort([v[0] / v[2], v[1] / v[2]])
    }

    /// [`Self::ideal_from_distorted`] for up to [`LANES`] points at once: a few plain Newton steps
    /// on all lanes interleaved (independent dependency chains keep the core busy; without
    /// tangential terms the steps are taken on the radius alone, an exact reduction), then every
    /// lane is verified (residual at rounding level, positive Jacobian determinant, inside the
    /// fold) and any lane that is not goes through the safeguarded scalar iteration. The answers
    /// are those of the scalar method's convergence test, only faster.
    #[inline]
    pub fn ideal_from_distorted_block(&self, d: &[[f64; 2]], out: &mut [Option<[f64; 2]>]) {
        if self.tilted || self.prism {
            for (o, p) in out.iter_mut().zip(d) {
                *o = self.ideal_from_distorted(*p);
            }
            return;
        }
        let n = d.len().min(LANES);
        let mut x = [[0.0; 2]; LANES];
        if !self.tangential {
            let mut r = [0.0; LANES];
            let mut rd = [0.0; LANES];
            for i in 0..n {
                rd[i] = d[i][0].hypot(d[i][1]);
                r[i] = rd[i] / radial(&self.c, self.rational, rd[i] * rd[i]).0;
            }
            for _ in 0..BLOCK_STEPS {
                for i in 0..n {
                    let u = r[i] * r[i];
                    let (rad, drad) = radial(&self.c, self.rational, u);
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
            for _ in 0..BLOCK_STEPS {
                for i in 0..n {
                    let (v, j) = self.distort_jac(x[i][0], x[i][1]);
                    let (r0, r1) = (v[0] - d[i][0], v[1] - d[i][1]);
                    let inv_det = 1.0 / (j[0][0] * j[1][1] - j[0][1] * j[1][0]);
                    x[i][0] -= (j[1][1] * r0 - j[0][1] * r1) * inv_det;
                    x[i][1] -= (j[0][0] * r1 - j[1][0] * r0) * inv_det;
                }
            }
        }
        for i in 0..n {
            let (v, j) = self.distort_jac(x[i][0], x[i][1]);
            let rn = (v[0] - d[i][0]).abs().max((v[1] - d[i][1]).abs());
            let tight = 4.0 * f64::EPSILON * (1.0 + d[i][0].abs().max(d[i][1].abs()));
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            out[i] = if rn <= tight && det > 0.0 && self.radial_at(x[i]) > 0.0 && self.inside(x[i]) {
                Some(x[i])
            } else {
                // restart from scratch: a lane that went astray may sit near a mirror root,
                // which the safeguarded iteration must not start from
                self.undistort(d[i])
            };
        }
    }
}

impl LensModel for BrownConrady {
    const NAME: &'static str = "brown_conrady";
    const COEFFS: &'static [&'static str] = &["k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4", "tau_x", "tau_y"];
    const DEFAULTS: &'static [f64] = &[0.0; 14];
    const WIDE: bool = false;

    fn new(coeffs: &[f64]) -> Result<Self> {
        check_coefficients(Self::NAME, Self::COEFFS, coeffs)?;
        let mut c = [0.0; 14];
        c.copy_from_slice(coeffs);
        let rational = c[5] != 0.0 || c[6] != 0.0 || c[7] != 0.0;
        if c[12].abs() >= std::f64::consts::FRAC_PI_2 || c[13].abs() >= std::f64::consts::FRAC_PI_2 {
            return Err(Error::invalid("tau_x", format!("expected tilt angles below pi/2 in size, got ({}, {})", c[12], c[13])));
        }
        let tilt = Tilt::new(c[12], c[13]).ok_or_else(|| Error::invalid("tau_x", "the tilt homography is singular"))?;
        let tangential = tangential_bound(c[2], c[3]);
        let r_max = first_failure(f64::INFINITY, |r| {
            let u = r * r;
            let b = 1.0 + u * (c[5] + u * (c[6] + u * c[7]));
            let (f, df) = radial(&c, rational, u);
            let m = f.min(f + 2.0 * u * df) - r * (tangential + prism_bound([c[8], c[9], c[10], c[11]], u));
            b > 0.0 && f > 0.0 && m > 0.0
        });
        Ok(BrownConrady {
            c,
            count: 4,
            rational,
            tangential: c[2] != 0.0 || c[3] != 0.0,
            prism: c[8..12].iter().any(|v| *v != 0.0),
            tilted: c[12] != 0.0 || c[13] != 0.0,
            tilt,
            r2_max: r_max * r_max,
        })
    }

    fn coefficients(&self) -> Vec<f64> {
        self.c.to_vec()
    }

    #[inline(always)]
    fn project(&self, p: &[f64; 3]) -> Option<[f64; 2]> {
        self.distorted_from_ideal(perspective_point(p)?)
    }

    fn project_jacobian(&self, p: &[f64; 3], d_point: &mut PointJacobian, d_coeffs: &mut CoeffJacobian) -> Option<[f64; 2]> {
        let ([x, y], jp) = perspective(p)?;
        if !self.inside([x, y]) {
            return None;
        }
        let c = &self.c;
        let u = x * x + y * y;
        let (d, jd) = self.distort_jac(x, y);
        // coefficient columns of the distortion (before the tilt)
        let a = 1.0 + u * (c[0] + u * (c[1] + u * c[4]));
        let b = 1.0 + u * (c[5] + u * (c[6] + u * c[7]));
        let mut dc = [[0.0; 14]; 2];
        let powers = [u, u * u, u * u * u];
        for (k, (slot, pw)) in [(0, powers[0]), (1, powers[1]), (4, powers[2])].into_iter().enumerate() {
            let _ = k;
            dc[0][slot] = x * pw / b;
            dc[1][slot] = y * pw / b;
        }
        for (slot, pw) in [(5, powers[0]), (6, powers[1]), (7, powers[2])] {
            dc[0][slot] = -x * a * pw / (b * b);
            dc[1][slot] = -y * a * pw / (b * b);
        }
        let xy2 = 2.0 * x * y;
        dc[0][2] = xy2;
        dc[1][2] = u + 2.0 * y * y;
        dc[0][3] = u + 2.0 * x * x;
        dc[1][3] = xy2;
        dc[0][8] = u;
        dc[0][9] = u * u;
        dc[1][10] = u;
        dc[1][11] = u * u;
        // the tilt: out = (v0, v1) / v2 with v = M (d, 1) (M the identity when untilted, its
        // derivatives still those at tau = 0)
        let t = &self.tilt;
        let v = Tilt::apply(&t.m, d)?;
        let iw = 1.0 / v[2];
        let out = [v[0] * iw, v[1] * iw];
        let jt: [[f64; 2]; 2] = std::array::from_fn(|i| std::array::from_fn(|k| (t.m[i][k] - out[i] * t.m[2][k]) * iw));
        for (s, dm) in t.d_tau.iter().enumerate() {
            let dv: [f64; 3] = std::array::from_fn(|i| dm[i][0] * d[0] + dm[i][1] * d[1] + dm[i][2]);
            dc[0][12 + s] = (dv[0] - out[0] * dv[2]) * iw;
            dc[1][12 + s] = (dv[1] - out[1] * dv[2]) * iw;
        }
        let j: [[f64; 2]; 2] = std::array::from_fn(|i| std::array::from_fn(|k| jt[i][0] * jd[0][k] + jt[i][1] * jd[1][k]));
        for i in 0..2 {
            for k in 0..3 {
                d_point[i][k] = j[i][0] * jp[0][k] + j[i][1] * jp[1][k];
            }
            for s in 0..12 {
                d_coeffs[i][s] = jt[i][0] * dc[0][s] + jt[i][1] * dc[1][s];
            }
            d_coeffs[i][12] = dc[i][12];
            d_coeffs[i][13] = dc[i][13];
        }
        Some(out)
    }

    #[inline]
    fn unproject(&self, d: [f64; 2]) -> Option<[f64; 3]> {
        self.ideal_from_distorted(d).map(|p| ray_from_normalized(p[0], p[1]))
    }

    #[inline]
    fn unproject_block(&self, d: &[[f64; 2]], out: &mut [Option<[f64; 3]>]) {
        let mut n = [None; LANES];
        let k = d.len().min(LANES);
        self.ideal_from_distorted_block(&d[..k], &mut n[..k]);
        for (o, p) in out.iter_mut().zip(&n[..k]) {
            *o = p.map(|p| ray_from_normalized(p[0], p[1]));
        }
    }

    fn max_angle(&self) -> f64 {
        self.r2_max.sqrt().atan()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bc(c: &[f64]) -> BrownConrady {
        BrownConrady::from_opencv(c).unwrap()
    }

    #[test]
    fn refuses_bad_coefficients() {
        assert!(BrownConrady::from_opencv(&[0.1, 0.2, 0.0]).is_err());
        assert!(BrownConrady::from_opencv(&[0.1, f64::NAN, 0.0, 0.0]).is_err());
        let mut c = [0.0; 14];
        c[12] = 2.0;
        assert!(BrownConrady::new(&c).is_err());
    }

    #[test]
    fn past_the_fold_projects_to_nothing() {
        // r (1 - 0.3 r^2) peaks at r = 1/sqrt(0.9): (2, 0, 1) used to land on a wrong pixel
        let m = bc(&[-0.3, 0.0, 0.0, 0.0]);
        assert!(m.project(&[2.0, 0.0, 1.0]).is_none());
        assert!(m.project(&[1.0, 0.0, 1.0]).is_some());
        assert!((m.max_angle() - (1.0 / 0.9f64.sqrt()).atan()).abs() < 1e-12);
        // beyond the fold the inverse refuses too, and a mirrored root through the centre
        assert!(m.ideal_from_distorted([0.8, 0.0]).is_none());
        assert!(m.ideal_from_distorted([0.0, 0.9]).is_none());
        let mut out = [None; 2];
        m.ideal_from_distorted_block(&[[0.0, 0.9], [0.9, 0.0]], &mut out);
        assert_eq!(out, [None, None]);
    }

    #[test]
    fn strong_barrel_inverts_to_full_precision() {
        let m = bc(&[-0.3, 0.1, 0.0, 0.0]);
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
    fn in_place_distortion_is_the_scalar_map_bit_for_bit() {
        let sets: [&[f64]; 5] = [
            &[-0.25, 0.12, -0.0011, 0.0007, -0.03],
            &[-0.3, 0.0, 0.0, 0.0],
            &[-0.2, 0.05, 0.001, -0.002, 0.01, 0.1, -0.02, 0.003],
            &[-0.2, 0.05, 0.001, -0.002, 0.01, 0.0, 0.0, 0.0, 0.001, -0.002, 0.0005, 0.0003],
            &[-0.2, 0.05, 0.001, -0.002, 0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.01, -0.02],
        ];
        for c in sets {
            let m = bc(c);
            // over and far beyond the fold, with a non-finite point
            let mut pts: Vec<[f64; 2]> =
                (0..2000).map(|i| [((i * 37) % 200) as f64 / 50.0 - 2.0, ((i * 91) % 150) as f64 / 50.0 - 1.5]).collect();
            pts.push([f64::NAN, 0.0]);
            let (mut xs, mut ys): (Vec<f64>, Vec<f64>) = pts.iter().map(|p| (p[0], p[1])).unzip();
            m.distort_in_place(&mut xs, &mut ys);
            for (p, (x, y)) in pts.iter().zip(xs.iter().zip(&ys)) {
                let want = m.distorted_from_ideal(*p).unwrap_or([f64::NAN; 2]);
                assert!(want[0].to_bits() == x.to_bits() && want[1].to_bits() == y.to_bits(), "{c:?} {p:?}");
            }
        }
    }

    #[test]
    fn block_and_scalar_inversions_agree() {
        for c in [&[-0.3, 0.0, 0.001, -0.002, 0.0][..], &[-0.3, 0.1, 0.0, 0.0][..], &[-0.25, 0.12, 0.0, 0.0, -0.03, 0.05, 0.01, -0.002][..]]
        {
            let m = bc(c);
            let pts: Vec<[f64; 2]> =
                (0..37).map(|i| [0.02 * i as f64 - 0.4, 0.3 - 0.015 * i as f64]).chain([[0.9, 0.0], [0.0, 0.0]]).collect();
            for ch in pts.chunks(LANES) {
                let mut out = [None; LANES];
                m.ideal_from_distorted_block(ch, &mut out[..ch.len()]);
                for (p, b) in ch.iter().zip(&out) {
                    match (m.ideal_from_distorted(*p), b) {
                        // both at rounding level of values ~1
                        (Some(s), Some(b)) => assert!((s[0] - b[0]).abs() < 1e-15 && (s[1] - b[1]).abs() < 1e-15, "{p:?}"),
                        (None, None) => {}
                        (s, b) => panic!("{p:?}: scalar {s:?}, block {b:?}"),
                    }
                }
            }
        }
    }
}
