//! The Kannala-Brandt lens (OpenCV's `cv2.fisheye`, COLMAP's OPENCV_FISHEYE): with theta the
//! angle of the ray from the optical axis, theta = atan2(r, Z), r = |(X, Y)|, the lens-plane point
//! is theta_d (X, Y) / r with theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 +
//! k4 theta^8). With all coefficients zero it is the equidistant lens (COLMAP's SIMPLE_FISHEYE and
//! FISHEYE); with k2 = k3 = k4 = 0 COLMAP's SIMPLE_RADIAL_FISHEYE, with k3 = k4 = 0 its
//! RADIAL_FISHEYE.
//!
//! Valid domain: theta up to pi (rays behind the camera included, unlike COLMAP's and OpenCV's
//! implementations, which go through X/Z and stop at the image plane: OpenCV's projectPoints maps
//! a ray at 100 degrees to where the ray at 80 degrees reflected through the centre lands), or up
//! to the first fold of theta_d(theta) where it comes earlier. The inverse is a bracketed Newton
//! iteration on theta, to full precision.

use super::newton::{first_failure, invert_increasing};
use super::{
    angle_from_axis, check_coefficients, fisheye, fisheye_point, ray_from_fisheye, CoeffJacobian, LensModel, PointJacobian, SERIES_RATIO,
};
use crate::batch::LANES;
use crate::error::Result;
use crate::simd::Isa;
use std::f64::consts::PI;

/// The Kannala-Brandt fisheye lens, OpenCV's coefficients (k1, k2, k3, k4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KannalaBrandt {
    k: [f64; 4],
    /// The largest theta of the valid domain.
    theta_max: f64,
}

impl KannalaBrandt {
    /// theta_d / theta at theta^2 = t, and its derivative with respect to t.
    #[inline(always)]
    fn factor(&self, t: f64) -> (f64, f64) {
        let [k1, k2, k3, k4] = self.k;
        (1.0 + t * (k1 + t * (k2 + t * (k3 + t * k4))), k1 + t * (2.0 * k2 + t * (3.0 * k3 + 4.0 * k4 * t)))
    }
}

impl KannalaBrandt {
    /// [`LensModel::project`] of a block of up to [`LANES`] points, compiled for `isa`: the
    /// arithmetic of every lane in one branch-free loop (the same operations in the same order as
    /// the single-point map, so the same bits), the rare lanes on the series branch near the axis
    /// through the single-point map itself.
    #[inline]
    fn project_block_on(&self, isa: Isa, p: &[[f64; 3]], out: &mut [Option<[f64; 2]>]) {
        #[cfg(target_arch = "x86_64")]
        if isa == Isa::Avx2 {
            // SAFETY: `isa` is Avx2 only when the CPU has AVX2 and FMA (Isa::best).
            unsafe { self.project_block_avx2(p, out) };
            return;
        }
        let _ = isa;
        self.project_block_body(p, out);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn project_block_avx2(&self, p: &[[f64; 3]], out: &mut [Option<[f64; 2]>]) {
        self.project_block_body(p, out);
    }

    #[inline(always)]
    fn project_block_body(&self, p: &[[f64; 3]], out: &mut [Option<[f64; 2]>]) {
        let n = p.len().min(LANES);
        // unused lanes hold the axis point: every lane is computed, none is read
        let (mut xs, mut ys, mut zs) = ([0.0; LANES], [0.0; LANES], [1.0; LANES]);
        for (i, q) in p[..n].iter().enumerate() {
            (xs[i], ys[i], zs[i]) = (q[0], q[1], q[2]);
        }
        let (mut dx, mut dy) = ([0.0; LANES], [0.0; LANES]);
        // 1: the answer is (dx, dy); 0: none; -1: the series branch, left to the single-point map
        let mut state = [0.0; LANES];
        for i in 0..LANES {
            let (x, y, z) = (xs[i], ys[i], zs[i]);
            let r = (x * x + y * y).sqrt();
            let theta = angle_from_axis(r, z);
            let a = theta / r;
            let f = self.factor(theta * theta).0;
            dx[i] = (x * a) * f;
            dy[i] = (y * a) * f;
            let series = r < SERIES_RATIO * z.abs() && z > 0.0;
            let good = r > 0.0 && theta <= self.theta_max;
            state[i] = if series {
                -1.0
            } else if good {
                1.0
            } else {
                0.0
            };
        }
        for (i, o) in out[..n].iter_mut().enumerate() {
            *o = if state[i] < 0.0 {
                self.project(&p[i])
            } else if state[i] > 0.0 {
                Some([dx[i], dy[i]])
            } else {
                None
            };
        }
    }
}

impl LensModel for KannalaBrandt {
    const NAME: &'static str = "kannala_brandt";
    const COEFFS: &'static [&'static str] = &["k1", "k2", "k3", "k4"];
    const DEFAULTS: &'static [f64] = &[0.0; 4];
    const WIDE: bool = true;

    fn new(c: &[f64]) -> Result<Self> {
        check_coefficients(Self::NAME, Self::COEFFS, c)?;
        let mut m = KannalaBrandt { k: [c[0], c[1], c[2], c[3]], theta_max: PI };
        m.theta_max = first_failure(PI, |t| {
            let (f, df) = m.factor(t * t);
            f > 0.0 && f + 2.0 * t * t * df > 0.0
        });
        Ok(m)
    }

    fn coefficients(&self) -> Vec<f64> {
        self.k.to_vec()
    }

    #[inline(always)]
    fn project(&self, p: &[f64; 3]) -> Option<[f64; 2]> {
        let (u, theta) = fisheye_point(p)?;
        if !(theta <= self.theta_max) {
            return None;
        }
        let f = self.factor(theta * theta).0;
        Some([u[0] * f, u[1] * f])
    }

    #[inline]
    fn project_block(&self, p: &[[f64; 3]], out: &mut [Option<[f64; 2]>]) {
        self.project_block_on(Isa::best(), p, out);
    }

    fn project_jacobian(&self, p: &[f64; 3], d_point: &mut PointJacobian, d_coeffs: &mut CoeffJacobian) -> Option<[f64; 2]> {
        let (u, theta, ju) = fisheye(p)?;
        if !(theta <= self.theta_max) {
            return None;
        }
        let t = theta * theta;
        let (f, df) = self.factor(t);
        // D(u) = u f(|u|^2): dD/du = f I + 2 f' u u^T
        let m = [[f + 2.0 * df * u[0] * u[0], 2.0 * df * u[0] * u[1]], [2.0 * df * u[0] * u[1], f + 2.0 * df * u[1] * u[1]]];
        for i in 0..2 {
            for k in 0..3 {
                d_point[i][k] = m[i][0] * ju[0][k] + m[i][1] * ju[1][k];
            }
            let mut w = 1.0;
            for c in d_coeffs[i].iter_mut().take(4) {
                w *= t;
                *c = u[i] * w;
            }
        }
        Some([u[0] * f, u[1] * f])
    }

    #[inline]
    fn unproject(&self, d: [f64; 2]) -> Option<[f64; 3]> {
        let rd = d[0].hypot(d[1]);
        let theta = invert_increasing(rd, rd, self.theta_max, |t| {
            let (f, df) = self.factor(t * t);
            (t * f, f + 2.0 * t * t * df)
        })?;
        ray_from_fisheye(d, theta)
    }

    fn max_angle(&self) -> f64 {
        self.theta_max
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equidistant_and_beyond_ninety_degrees() {
        let m = KannalaBrandt::new(&[0.0; 4]).unwrap();
        assert_eq!(m.max_angle(), PI);
        let t = 100f64.to_radians();
        let d = m.project(&[t.sin(), 0.0, t.cos()]).unwrap();
        // equidistant: the lens-plane radius is the angle itself
        assert!((d[0] - t).abs() < 1e-15 && d[1] == 0.0);
        let r = m.unproject(d).unwrap();
        assert!((r[0] - t.sin()).abs() < 1e-15 && (r[2] - t.cos()).abs() < 1e-15);
        assert!(m.project(&[0.0, 0.0, -1.0]).is_none());
    }

    #[test]
    fn blocks_are_the_single_point_map_bit_for_bit_on_every_isa() {
        for c in [[0.0; 4], [-0.013, -0.0034, 0.0021, -0.0005], [-0.2, 0.0, 0.0, 0.0]] {
            let m = KannalaBrandt::new(&c).unwrap();
            // the sphere from the axis to behind the camera (past the fold for the last lens),
            // at several ranges, then the axis, the series branch, the image plane and degenerate
            // points
            let mut pts: Vec<[f64; 3]> = (0..997)
                .map(|i| {
                    let (t, ph, s) = (PI * i as f64 / 996.0, 2.399 * i as f64, 0.5 + (i % 7) as f64);
                    [s * t.sin() * ph.cos(), s * t.sin() * ph.sin(), s * t.cos()]
                })
                .collect();
            pts.extend([
                [0.0, 0.0, 1.0],
                [1e-6, 0.0, 1.0],
                [0.0, 0.0, -1.0],
                [0.0; 3],
                [1.0, 0.0, 0.0],
                [1.0, 2.0, -0.0],
                [-3.0, 1e-5, -2.0],
            ]);
            for isa in Isa::available() {
                for ch in pts.chunks(LANES - 1) {
                    let mut out = [None; LANES];
                    m.project_block_on(isa, ch, &mut out[..ch.len()]);
                    for (p, o) in ch.iter().zip(&out) {
                        let bits = |v: Option<[f64; 2]>| v.map(|d| d.map(f64::to_bits));
                        assert_eq!(bits(m.project(p)), bits(*o), "{c:?} {isa:?} {p:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn fold_bounds_the_domain() {
        // theta (1 - 0.2 theta^2) folds at theta = 1 / sqrt(0.6)
        let m = KannalaBrandt::new(&[-0.2, 0.0, 0.0, 0.0]).unwrap();
        assert!((m.max_angle() - 1.0 / 0.6f64.sqrt()).abs() < 1e-12);
        let t = 1.4f64;
        assert!(m.project(&[t.sin(), 0.0, t.cos()]).is_none());
        assert!(m.unproject([0.9, 0.0]).is_none());
    }
}
