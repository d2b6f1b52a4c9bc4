//! The pinhole + Brown-Conrady (OpenCV order k1, k2, p1, p2, k3) projection of a world point, with
//! its analytic Jacobian with respect to the ten intrinsic parameters and the six pose parameters
//! (rotation vector, translation). This is the model every estimator of this folder fits.
//!
//! Pixels: (0, 0) is the centre of the top-left pixel. Normalised coordinates (x, y) = (X/Z, Y/Z)
//! in the camera frame (X right, Y down, Z forward).

use nalgebra::{Matrix3, SMatrix, Vector3};

/// Intrinsic parameter vector: [fx, fy, cx, cy, skew, k1, k2, p1, p2, k3].
pub type IntrinsicVector = [f64; N_INTRINSIC];
/// Pose parameter vector of `cam_from_world`: [rvec (3), tvec (3)].
pub type PoseVector = [f64; 6];

pub const N_INTRINSIC: usize = 10;
/// Names of the intrinsic parameters, in the order of [`IntrinsicVector`].
pub const INTRINSIC_NAMES: [&str; N_INTRINSIC] =
    ["fx", "fy", "cx", "cy", "skew", "k1", "k2", "p1", "p2", "k3"];
/// Names of the pose parameters, in the order of [`PoseVector`].
pub const POSE_NAMES: [&str; 6] = ["rx", "ry", "rz", "tx", "ty", "tz"];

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

/// Brown-Conrady distortion of normalised (x, y): the distorted normalised point, its 2x2
/// Jacobian with respect to (x, y), and its 2x5 Jacobian with respect to (k1, k2, p1, p2, k3).
#[inline]
pub fn distort(k: &[f64], x: f64, y: f64) -> ([f64; 2], [[f64; 2]; 2], [[f64; 5]; 2]) {
    let (k1, k2, p1, p2, k3) = (k[0], k[1], k[2], k[3], k[4]);
    let r2 = x * x + y * y;
    let r4 = r2 * r2;
    let r6 = r4 * r2;
    let rad = 1.0 + k1 * r2 + k2 * r4 + k3 * r6;
    let drad = k1 + 2.0 * k2 * r2 + 3.0 * k3 * r4;
    let xy = x * y;
    let xd = x * rad + 2.0 * p1 * xy + p2 * (r2 + 2.0 * x * x);
    let yd = y * rad + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * xy;
    let d_xy = [
        [rad + 2.0 * x * x * drad + 2.0 * p1 * y + 6.0 * p2 * x, 2.0 * xy * drad + 2.0 * p1 * x + 2.0 * p2 * y],
        [2.0 * xy * drad + 2.0 * p1 * x + 2.0 * p2 * y, rad + 2.0 * y * y * drad + 6.0 * p1 * y + 2.0 * p2 * x],
    ];
    let d_k = [
        [x * r2, x * r4, 2.0 * xy, r2 + 2.0 * x * x, x * r6],
        [y * r2, y * r4, r2 + 2.0 * y * y, 2.0 * xy, y * r6],
    ];
    ([xd, yd], d_xy, d_k)
}

/// Pixel of a camera-frame point with intrinsics `a`, or None at or behind the camera (Z <= 0).
#[inline]
pub fn pixel_from_cam(a: &IntrinsicVector, pc: &Vector3<f64>) -> Option<[f64; 2]> {
    if pc.z <= 0.0 {
        return None;
    }
    let (d, _, _) = distort(&a[5..], pc.x / pc.z, pc.y / pc.z);
    Some([a[0] * d[0] + a[4] * d[1] + a[2], a[1] * d[1] + a[3]])
}

/// Pixel of world point `p` seen by `cam_from_world = (R, t)`, its Jacobian with respect to the
/// intrinsic vector (2x10) and with respect to (rvec, tvec) (2x6). None at or behind the camera.
#[inline]
pub fn project_with_jacobian(
    a: &IntrinsicVector,
    rot: &RotationWithDerivatives,
    t: &Vector3<f64>,
    p: &[f64; 3],
) -> Option<([f64; 2], SMatrix<f64, 2, 16>)> {
    let pw = Vector3::new(p[0], p[1], p[2]);
    let pc = rot.r * pw + t;
    if pc.z <= 0.0 {
        return None;
    }
    let iz = 1.0 / pc.z;
    let (x, y) = (pc.x * iz, pc.y * iz);
    let (d, d_xy, d_k) = distort(&a[5..], x, y);
    let (fx, fy, s) = (a[0], a[1], a[4]);
    let pix = [fx * d[0] + s * d[1] + a[2], fy * d[1] + a[3]];

    let mut j = SMatrix::<f64, 2, 16>::zeros();
    // Intrinsics.
    j[(0, 0)] = d[0];
    j[(0, 2)] = 1.0;
    j[(0, 4)] = d[1];
    j[(1, 1)] = d[1];
    j[(1, 3)] = 1.0;
    for c in 0..5 {
        j[(0, 5 + c)] = fx * d_k[0][c] + s * d_k[1][c];
        j[(1, 5 + c)] = fy * d_k[1][c];
    }
    // d pixel / d (x, y): the 2x2 product of the pixel map and the distortion Jacobian.
    let dp_dxy = [
        [fx * d_xy[0][0] + s * d_xy[1][0], fx * d_xy[0][1] + s * d_xy[1][1]],
        [fy * d_xy[1][0], fy * d_xy[1][1]],
    ];
    // d (x, y) / d camera point.
    let dxy_dpc = [[iz, 0.0, -x * iz], [0.0, iz, -y * iz]];
    let mut dp_dpc = [[0.0; 3]; 2];
    for r in 0..2 {
        for c in 0..3 {
            dp_dpc[r][c] = dp_dxy[r][0] * dxy_dpc[0][c] + dp_dxy[r][1] * dxy_dpc[1][c];
        }
    }
    for i in 0..3 {
        let dpc = rot.dr[i] * pw;
        for r in 0..2 {
            j[(r, 10 + i)] = dp_dpc[r][0] * dpc.x + dp_dpc[r][1] * dpc.y + dp_dpc[r][2] * dpc.z;
            j[(r, 13 + i)] = dp_dpc[r][i];
        }
    }
    Some((pix, j))
}

/// Normalised undistorted (x, y) whose distortion is the distorted normalised point `d`, by
/// Newton's method; None if it does not converge to 1e-12 (used only for starting points).
pub fn undistort_normalized(k: &[f64], d: [f64; 2]) -> Option<[f64; 2]> {
    let (mut x, mut y) = (d[0], d[1]);
    for _ in 0..50 {
        let (f, j, _) = distort(k, x, y);
        let (ex, ey) = (f[0] - d[0], f[1] - d[1]);
        if ex.abs() < 1e-12 && ey.abs() < 1e-12 {
            return Some([x, y]);
        }
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        if !det.is_finite() || det.abs() < 1e-300 {
            return None;
        }
        x -= (j[1][1] * ex - j[0][1] * ey) / det;
        y -= (-j[1][0] * ex + j[0][0] * ey) / det;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::matrix_from_rvec;

    const A: IntrinsicVector = [812.0, 790.0, 320.5, 241.0, 1.5, -0.28, 0.11, 0.0012, -0.0007, 0.02];

    fn pixel(a: &IntrinsicVector, pose: &PoseVector, p: &[f64; 3]) -> [f64; 2] {
        let rot = RotationWithDerivatives::new(&[pose[0], pose[1], pose[2]]);
        let t = Vector3::new(pose[3], pose[4], pose[5]);
        project_with_jacobian(a, &rot, &t, p).unwrap().0
    }

    #[test]
    fn jacobian_matches_central_differences() {
        let p = [0.31, -0.12, 0.4];
        for pose in [[0.3, -0.5, 0.2, 0.1, -0.2, 2.5], [1e-9, 0.0, -2e-9, 0.0, 0.1, 1.5], [2.5, 0.4, -1.0, 0.0, 0.0, 3.0]] {
            let rot = RotationWithDerivatives::new(&[pose[0], pose[1], pose[2]]);
            let t = Vector3::new(pose[3], pose[4], pose[5]);
            let (_, j) = project_with_jacobian(&A, &rot, &t, &p).unwrap();
            for c in 0..16 {
                let h = 1e-6;
                let (mut ap, mut am, mut pp, mut pm) = (A, A, pose, pose);
                if c < 10 {
                    ap[c] += h;
                    am[c] -= h;
                } else {
                    pp[c - 10] += h;
                    pm[c - 10] -= h;
                }
                let (up, um) = (pixel(&ap, &pp, &p), pixel(&am, &pm, &p));
                for r in 0..2 {
                    let num = (up[r] - um[r]) / (2.0 * h);
                    // Central differences with h = 1e-6 on pixels ~1e3 are exact to ~1e-6
                    // relative (truncation h^2 and rounding 1e-13 / h); the near-zero rotation
                    // uses the O(theta) first-order derivative, theta ~ 1e-9.
                    assert!((num - j[(r, c)]).abs() < 1e-5 * (1.0 + num.abs()), "col {c} row {r}: {num} vs {}", j[(r, c)]);
                }
            }
        }
    }

    #[test]
    fn matches_plain_opencv_formula_without_distortion() {
        let a = [800.0, 810.0, 320.0, 240.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let u = pixel(&a, &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0], &[0.5, -0.25, 2.0]);
        assert!((u[0] - 520.0).abs() < 1e-12 && (u[1] - 138.75).abs() < 1e-12);
    }

    #[test]
    fn behind_the_camera_is_none() {
        let rot = RotationWithDerivatives::new(&[0.0; 3]);
        assert!(project_with_jacobian(&A, &rot, &Vector3::zeros(), &[0.0, 0.0, -1.0]).is_none());
    }

    #[test]
    fn undistort_inverts_distort() {
        let k = &A[5..];
        for (x, y) in [(0.3, -0.2), (0.0, 0.0), (-0.5, 0.45)] {
            let (d, _, _) = distort(k, x, y);
            let u = undistort_normalized(k, d).unwrap();
            assert!((u[0] - x).abs() < 1e-11 && (u[1] - y).abs() < 1e-11);
        }
    }

    proptest::proptest! {
        #[test]
        fn jacobian_matches_differences_everywhere(
            f in 300.0f64..2000.0, cx in 200.0f64..800.0, k1 in -0.4f64..0.4, p1 in -0.01f64..0.01,
            rx in -3.0f64..3.0, ry in -3.0f64..3.0, rz in -3.0f64..3.0,
            px in -0.5f64..0.5, py in -0.5f64..0.5, pz in 1.0f64..4.0,
        ) {
            let a: IntrinsicVector = [f, 0.97 * f, cx, 0.8 * cx, 0.3, k1, -0.3 * k1, p1, -p1, 0.01];
            // Rotate the point with the pose's inverse so that the camera-frame point stays in
            // front of the camera whatever the rotation.
            let pose: PoseVector = [rx, ry, rz, 0.05, -0.02, 0.0];
            let r = matrix_from_rvec(&[rx, ry, rz]);
            let pw = r.transpose() * (Vector3::new(px, py, pz) - Vector3::new(0.05, -0.02, 0.0));
            let p = [pw.x, pw.y, pw.z];
            let rot = RotationWithDerivatives::new(&[rx, ry, rz]);
            let (_, j) = project_with_jacobian(&a, &rot, &Vector3::new(0.05, -0.02, 0.0), &p).unwrap();
            for c in 0..16 {
                let h = 1e-6 * if c < 10 { a[c].abs().max(1e-3) } else { 1.0 };
                let (mut ap, mut am, mut pp, mut pm) = (a, a, pose, pose);
                if c < 10 { ap[c] += h; am[c] -= h; } else { pp[c - 10] += h; pm[c - 10] -= h; }
                let (up, um) = (pixel(&ap, &pp, &p), pixel(&am, &pm, &p));
                for row in 0..2 {
                    let num = (up[row] - um[row]) / (2.0 * h);
                    // Central differences: truncation O(h^2), rounding ~1e-13 / h relative.
                    proptest::prop_assert!((num - j[(row, c)]).abs() < 1e-4 * (1.0 + num.abs()), "col {} row {}: {} vs {}", c, row, num, j[(row, c)]);
                }
            }
        }
    }
}

