//! The projection every estimator of this folder fits, for a camera of any model: the pixel of
//! a world point seen by `cam_from_world` = (R(rvec), t), with its analytic Jacobian with respect
//! to the camera's parameter vector and to the six pose parameters (rotation vector,
//! translation). The lens and its Jacobians are the camera's own ([`crate::lens`]); this file
//! only chains them with the pixel map and the pose.
//!
//! The parameter vector of a calibration is the model's pixel map (f or f_x, f_y; c_x, c_y), the
//! skew, then the model's lens coefficients: for OpenCV's 5-coefficient model
//! (fx, fy, cx, cy, skew, k1, k2, p1, p2, k3). Pixels: (0, 0) is the centre of the top-left pixel.

use crate::camera::{Camera, CameraModel, Kernel, PixelMap};
use crate::error::{Error, Result};
use crate::lens::{LensModel, MAX_COEFFS};
use nalgebra::{Matrix3, Vector3};

/// Pose parameter vector of `cam_from_world`: [rvec (3), tvec (3)].
pub type PoseVector = [f64; 6];
/// Names of the pose parameters, in the order of [`PoseVector`].
pub const POSE_NAMES: [&str; 6] = ["rx", "ry", "rz", "tx", "ty", "tz"];
/// Most intrinsic parameters of a calibration (4 of the pixel map, skew, 14 coefficients).
pub const MAX_INTRINSIC: usize = 5 + MAX_COEFFS;
/// Columns of a point's Jacobian: the intrinsics, then the pose.
pub const MAX_COLUMNS: usize = MAX_INTRINSIC + 6;

/// How a model's camera is laid out as a calibration parameter vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    pub model: CameraModel,
    /// Parameters of the pixel map (3 or 4).
    pub n_map: usize,
    /// Lens coefficients of the model.
    pub n_coef: usize,
}

impl Layout {
    /// The layout of `model`; an equirectangular image (a fixed pixel map) has nothing to
    /// calibrate and is refused.
    pub fn new(model: CameraModel) -> Result<Self> {
        if model.pixel_map() == PixelMap::Size {
            return Err(Error::invalid(
                "model",
                format!("expected a model with a focal length, got {} (its pixel map is fixed by the image size)", model.name()),
            ));
        }
        Ok(Layout { model, n_map: model.pixel_map().len(), n_coef: model.coefficient_names().len() })
    }

    /// Length of the intrinsic vector.
    pub fn len(&self) -> usize {
        self.n_map + 1 + self.n_coef
    }

    /// Always false: there is a pixel map.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Index of the skew.
    pub fn skew(&self) -> usize {
        self.n_map
    }

    /// Names of the intrinsic parameters, in order.
    pub fn names(&self) -> Vec<&'static str> {
        let p = self.model.param_names();
        let mut v: Vec<&'static str> = p[..self.n_map].to_vec();
        v.push("skew");
        v.extend_from_slice(&p[self.n_map..]);
        v
    }

    /// The intrinsic vector of a camera.
    pub fn vector(&self, cam: &Camera) -> Vec<f64> {
        let p = cam.params();
        let mut v = p[..self.n_map].to_vec();
        v.push(cam.intrinsics().skew);
        v.extend_from_slice(&p[self.n_map..]);
        v
    }

    /// The camera of an intrinsic vector (pose the identity); an error where the vector is
    /// outside the model's domain (a non-positive focal length, coefficients out of range).
    pub fn camera(&self, a: &[f64]) -> Result<Camera> {
        let mut p = a[..self.n_map].to_vec();
        p.extend_from_slice(&a[self.n_map + 1..]);
        Camera::new(self.model, &p)?.with_skew(a[self.n_map])
    }
}

/// R(v) and dR/dv_i for a rotation vector v (Gallego and Yezzi, "A compact formula for the
/// derivative of a 3-D rotation in exponential coordinates", 2015), computed once per view.
pub struct RotationWithDerivatives {
    pub r: Matrix3<f64>,
    pub dr: [Matrix3<f64>; 3],
}

fn skew3(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

impl RotationWithDerivatives {
    pub fn new(rvec: &[f64; 3]) -> Self {
        let v = Vector3::new(rvec[0], rvec[1], rvec[2]);
        let r = crate::rotation::matrix_from_rvec(rvec);
        let theta2 = v.norm_squared();
        let e = [Vector3::x(), Vector3::y(), Vector3::z()];
        // Below this angle the compact formula loses digits to cancellation (its terms are
        // O(theta^2) divided by theta^2); the first-order value [e_i]x is then exact to O(theta).
        let dr = if theta2 < 1e-14 {
            e.map(|ei| skew3(&ei))
        } else {
            let vx = skew3(&v);
            let i_minus_r = Matrix3::identity() - r;
            e.map(|ei| {
                let c = v.cross(&(i_minus_r * ei));
                (vx * ei.dot(&v) + skew3(&c)) * r / theta2
            })
        };
        RotationWithDerivatives { r, dr }
    }
}

/// Pixel of world point `p` seen through `kernel` from the pose (rot, t), and its Jacobian: row i
/// of `jac` holds d pixel_i / d (intrinsics in `layout`'s order, then rvec, tvec). `None` outside
/// the lens's valid domain.
#[inline]
pub fn project_with_jacobian<L: LensModel>(
    kernel: &Kernel<L>,
    layout: &Layout,
    rot: &RotationWithDerivatives,
    t: &Vector3<f64>,
    p: &[f64; 3],
    jac: &mut [[f64; MAX_COLUMNS]; 2],
) -> Option<[f64; 2]> {
    let pw = Vector3::new(p[0], p[1], p[2]);
    let pc = rot.r * pw + t;
    let mut dp = [[0.0; 3]; 2];
    let mut dc = [[0.0; MAX_COEFFS]; 2];
    let d = kernel.lens.project_jacobian(&[pc.x, pc.y, pc.z], &mut dp, &mut dc)?;
    let k = &kernel.k;
    let (fx, fy, s) = (k.fx, k.fy, k.skew);
    let pix = [fx * d[0] + s * d[1] + k.cx, fy * d[1] + k.cy];
    let n = layout.len();
    for row in jac.iter_mut() {
        row[..n + 6].fill(0.0);
    }
    // the pixel map
    match layout.n_map {
        3 => {
            jac[0][0] = d[0];
            jac[1][0] = d[1];
            jac[0][1] = 1.0;
            jac[1][2] = 1.0;
        }
        _ => {
            jac[0][0] = d[0];
            jac[1][1] = d[1];
            jac[0][2] = 1.0;
            jac[1][3] = 1.0;
        }
    }
    jac[0][layout.skew()] = d[1];
    // the lens coefficients, through the pixel map's linear part [[fx, s], [0, fy]]
    for (j, slot) in layout.model.slots().iter().enumerate() {
        let c = layout.n_map + 1 + j;
        jac[0][c] = fx * dc[0][*slot] + s * dc[1][*slot];
        jac[1][c] = fy * dc[1][*slot];
    }
    // the pose
    let dpc = [
        [fx * dp[0][0] + s * dp[1][0], fx * dp[0][1] + s * dp[1][1], fx * dp[0][2] + s * dp[1][2]],
        [fy * dp[1][0], fy * dp[1][1], fy * dp[1][2]],
    ];
    for i in 0..3 {
        let v = rot.dr[i] * pw;
        for r in 0..2 {
            jac[r][n + i] = dpc[r][0] * v.x + dpc[r][1] * v.y + dpc[r][2] * v.z;
            jac[r][n + 3 + i] = dpc[r][i];
        }
    }
    Some(pix)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::CameraVisitor;

    /// Central differences of the pixel over every intrinsic and pose parameter, every model.
    #[test]
    fn jacobian_matches_central_differences() {
        for model in CameraModel::ALL {
            let Ok(layout) = Layout::new(*model) else { continue };
            let cam = crate::camera::central::tests::example(*model).with_skew(0.7).unwrap();
            let a = layout.vector(&cam);
            let pose: PoseVector = [0.3, -0.5, 0.2, 0.1, -0.2, 2.5];
            let p = [0.31, -0.12, 0.4];
            let pixel = |a: &[f64], pose: &PoseVector| -> Option<[f64; 2]> {
                let c = layout.camera(a).ok()?;
                let r = crate::rotation::matrix_from_rvec(&[pose[0], pose[1], pose[2]]);
                c.pixel_of(&(r * Vector3::from(p) + Vector3::new(pose[3], pose[4], pose[5])).into())
            };
            struct V<'a>(&'a Layout, [f64; 3], PoseVector);
            impl CameraVisitor for V<'_> {
                type Output = Option<([f64; 2], [[f64; MAX_COLUMNS]; 2])>;
                fn visit<L: LensModel>(self, k: &Kernel<L>) -> Self::Output {
                    let rot = RotationWithDerivatives::new(&[self.2[0], self.2[1], self.2[2]]);
                    let mut j = [[0.0; MAX_COLUMNS]; 2];
                    let px = project_with_jacobian(k, self.0, &rot, &Vector3::new(self.2[3], self.2[4], self.2[5]), &self.1, &mut j)?;
                    Some((px, j))
                }
            }
            let (px, j) = cam.visit(V(&layout, p, pose)).unwrap();
            let want = pixel(&a, &pose).unwrap();
            assert!((px[0] - want[0]).abs() < 1e-9 && (px[1] - want[1]).abs() < 1e-9, "{model:?}");
            let n = layout.len();
            for c in 0..n + 6 {
                let h = if c < n { 1e-5 * a[c].abs().max(1e-2) } else { 1e-6 };
                let f = |t: f64| {
                    let (mut aa, mut pp) = (a.clone(), pose);
                    if c < n {
                        aa[c] += t;
                    } else {
                        pp[c - n] += t;
                    }
                    pixel(&aa, &pp)
                };
                let (Some(u1), Some(u0)) = (f(h), f(-h)) else { continue };
                for r in 0..2 {
                    let fd = (u1[r] - u0[r]) / (2.0 * h);
                    // central differences on pixels ~1e3: truncation h^2, rounding 1e-13 / h
                    assert!((fd - j[r][c]).abs() < 1e-6 * (1.0 + fd.abs()) + 1e-12 / h, "{model:?} col {c} row {r}: {fd} vs {}", j[r][c]);
                }
            }
        }
    }
}
