//! The 3x4 projection matrix M = K [R | T] (the chapter's M = M_int M_ext, Eq. 21-23) mapping
//! homogeneous world points to homogeneous pixels ((0, 0) = centre of the top-left pixel), and its
//! decomposition back into intrinsics and the `cam_from_world` pose, in the standard camera frame
//! (X right, Y down, Z forward) or in the chapter's ten parameters.

use crate::error::{Error, Result};
use crate::intrinsics::Intrinsics;
use crate::pose::Rigid3;
use crate::rotation::{chapter_angles_from_matrix, matrix_from_chapter_angles};
use nalgebra::{Matrix3, Matrix3x4, Vector3};

/// M = K [R | T] for intrinsics K and pose `cam_from_world` = (R, T): a world point P_w projects
/// to the pixel (u, v) = (m_1, m_2) / m_3 with m = M (P_w, 1).
pub fn projection_matrix(intrinsics: &Intrinsics, cam_from_world: &Rigid3) -> Matrix3x4<f64> {
    intrinsics.k() * cam_from_world.matrix3x4()
}

/// A projection matrix taken apart: P = scale * K [R | T].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProjectionDecomposition {
    /// K with a positive diagonal and K[2, 2] = 1 (skew kept, pixel units).
    pub intrinsics: Intrinsics,
    /// (R, T) with det R = +1: the camera looks along +Z of its frame, so world points in front of
    /// the camera have positive depth.
    pub cam_from_world: Rigid3,
    /// The non-zero factor (of either sign) by which P differs from K [R | T].
    pub scale: f64,
}

/// Decompose any 3x4 projection matrix whose left 3x3 block is non-singular, at any non-zero
/// scale including a negative one (where cv2.decomposeProjectionMatrix returns a K with a
/// negative diagonal), into K (positive diagonal, K[2, 2] = 1), R (det +1), T and the scale.
/// RQ decomposition of the left block by Householder QR. Errors: non-finite entries
/// (InvalidArgument naming "P"); a left block of rank < 3, including any P of rank < 3
/// (Degenerate: such a matrix has its centre at infinity or is no camera at all).
pub fn decompose_projection_matrix(p: &Matrix3x4<f64>) -> Result<ProjectionDecomposition> {
    if let Some(v) = p.iter().find(|v| !v.is_finite()) {
        return Err(Error::invalid("P", format!("expected finite entries, found {v}")));
    }
    // K, R and T do not depend on P's scale: dividing by the largest entry keeps the
    // factorisation's arithmetic (sums of squares) finite for entries near the float limit, and
    // the scale is multiplied back into `scale` alone.
    let unit = p.amax();
    if unit == 0.0 {
        return Err(Error::degenerate("P: the left 3x3 block is singular (the matrix is zero): not a finite projective camera"));
    }
    let p = &(p / unit);
    let a: Matrix3<f64> = p.fixed_view::<3, 3>(0, 0).into_owned();
    let s = a.singular_values();
    let (smax, smin) = (s.max(), s.min());
    // Relative threshold a few hundred times eps: below it, K and R are rounding noise.
    if smax == 0.0 || smin <= 1e-13 * smax {
        return Err(Error::degenerate(format!(
            "P: the left 3x3 block is singular (singular values {:.3e}, {:.3e}, {:.3e}): not a finite \
             projective camera",
            s[0], s[1], s[2]
        )));
    }
    // det(K R) = det K > 0, so the sign of the scale is the sign of det(A).
    let sign = a.determinant().signum();
    let a = a * sign;
    let p4: Vector3<f64> = p.column(3) * sign;

    // RQ from QR: with J the exchange matrix, (J A)^T = Q R gives A = (J R^T J)(J Q^T).
    let j = Matrix3::new(0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0);
    let qr = (j * a).transpose().qr();
    let mut k = j * qr.r().transpose() * j;
    let mut rot = j * qr.q().transpose();
    // Make K's diagonal positive: K D and D Q with D = diag(sign K_ii), D^2 = I.
    for i in 0..3 {
        if k[(i, i)] < 0.0 {
            k.column_mut(i).neg_mut();
            rot.row_mut(i).neg_mut();
        }
    }
    // K is upper triangular by construction; clear the rounding left below the diagonal.
    k[(1, 0)] = 0.0;
    k[(2, 0)] = 0.0;
    k[(2, 1)] = 0.0;
    let t = k.solve_upper_triangular(&p4).ok_or_else(|| Error::degenerate("P: the left 3x3 block is singular"))?;
    let k22 = k[(2, 2)];
    let intrinsics = Intrinsics::new(k[(0, 0)] / k22, k[(1, 1)] / k22, k[(0, 2)] / k22, k[(1, 2)] / k22, k[(0, 1)] / k22)?;
    let scale = sign * k22 * unit;
    if !(scale.is_finite() && t.iter().all(|v| v.is_finite())) {
        return Err(Error::invalid("P", "expected a matrix whose decomposition is finite (its translation or scale overflows)"));
    }
    Ok(ProjectionDecomposition { intrinsics, cam_from_world: Rigid3::new(rot, t), scale })
}

/// The chapter's ten camera parameters (section 4): M = M_int M_ext with
/// M_int = [[-f_x, 0, o_x], [0, -f_y, o_y], [0, 0, 1]] (Eq. 23) and M_ext = [R | T] (Eq. 22),
/// R = R_alpha R_beta R_gamma ([`matrix_from_chapter_angles`]), in the chapter's camera frame (image
/// plane at Z = -f, pixel axes flipped). It is the standard camera with K = [[f_x, 0, o_x],
/// [0, f_y, o_y], [0, 0, 1]], R' = D R and T' = D T, D = diag(-1, -1, 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChapterParameters {
    /// f / s_x, in pixels (Eq. 19), positive.
    pub fx: f64,
    /// f / s_y, in pixels, positive.
    pub fy: f64,
    /// Image centre x, in pixels.
    pub ox: f64,
    /// Image centre y, in pixels.
    pub oy: f64,
    /// Rotation about X_w, radians, in [-pi, pi].
    pub alpha: f64,
    /// Rotation about Y_w (the chapter's sign), radians, in [-pi/2, pi/2].
    pub beta: f64,
    /// Rotation about Z_w, radians, in [-pi, pi].
    pub gamma: f64,
    /// T_x of P = R P_w + T (world units).
    pub tx: f64,
    /// T_y (world units).
    pub ty: f64,
    /// T_z (world units).
    pub tz: f64,
    /// The standard K[0, 1] (pixels). The chapter's cameras have none (0); a projection matrix
    /// with skew keeps it here, so that M_int M_ext reproduces the matrix.
    pub skew: f64,
}

impl ChapterParameters {
    /// M_int = [[-f_x, -skew, o_x], [0, -f_y, o_y], [0, 0, 1]] (Eq. 23, skew 0 in the chapter):
    /// the standard K with its first two columns negated.
    pub fn m_int(&self) -> Matrix3<f64> {
        Matrix3::new(-self.fx, -self.skew, self.ox, 0.0, -self.fy, self.oy, 0.0, 0.0, 1.0)
    }

    /// M_ext = [R | T] (Eq. 22) with the chapter's R (Eq. 16).
    pub fn m_ext(&self) -> Matrix3x4<f64> {
        let r = matrix_from_chapter_angles(self.alpha, self.beta, self.gamma);
        Rigid3::new(r, Vector3::new(self.tx, self.ty, self.tz)).matrix3x4()
    }

    /// M = M_int M_ext (Eq. 21).
    pub fn projection_matrix(&self) -> Matrix3x4<f64> {
        self.m_int() * self.m_ext()
    }
}

/// A projection matrix taken apart into the chapter's parameters: P = scale * M_int M_ext, with
/// the skew (0 for any M built from the ten parameters) in `parameters.skew`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChapterDecomposition {
    pub parameters: ChapterParameters,
    /// The non-zero factor (of either sign) by which P differs from M_int M_ext.
    pub scale: f64,
}

/// Decompose a projection matrix into the chapter's ten parameters (f_x, f_y, o_x, o_y, alpha,
/// beta, gamma, T_x, T_y, T_z), with the skew and scale reported separately. Same conditions and
/// errors as [`decompose_projection_matrix`]; the angles are those of
/// [`chapter_angles_from_matrix`] (alpha = 0 at gimbal lock).
pub fn chapter_parameters_from_projection_matrix(p: &Matrix3x4<f64>) -> Result<ChapterDecomposition> {
    let d = decompose_projection_matrix(p)?;
    let flip = Matrix3::from_diagonal(&Vector3::new(-1.0, -1.0, 1.0));
    let r = flip * d.cam_from_world.r;
    let t = flip * d.cam_from_world.t;
    let [alpha, beta, gamma] = chapter_angles_from_matrix(&r);
    let k = &d.intrinsics;
    Ok(ChapterDecomposition {
        parameters: ChapterParameters {
            fx: k.fx,
            fy: k.fy,
            ox: k.cx,
            oy: k.cy,
            alpha,
            beta,
            gamma,
            tx: t.x,
            ty: t.y,
            tz: t.z,
            skew: k.skew,
        },
        scale: d.scale,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::{check_rotation, matrix_from_rvec};
    use proptest::prelude::*;

    fn example() -> (Intrinsics, Rigid3) {
        let k = Intrinsics::new(812.5, 790.25, 640.3, 355.7, 1.5).unwrap();
        let pose = Rigid3::new(matrix_from_rvec(&[0.4, -1.1, 2.5]), Vector3::new(0.3, -0.2, 4.0));
        (k, pose)
    }

    fn assert_recovers(k: &Intrinsics, pose: &Rigid3, scale: f64, tol: f64) {
        let p = projection_matrix(k, pose) * scale;
        let d = decompose_projection_matrix(&p).unwrap();
        let e = &d.intrinsics;
        for (got, want) in [(e.fx, k.fx), (e.fy, k.fy), (e.cx, k.cx), (e.cy, k.cy), (e.skew, k.skew)] {
            assert!((got - want).abs() <= tol * k.fx, "K: {got} vs {want} (scale {scale})");
        }
        assert!((d.cam_from_world.r - pose.r).amax() <= tol, "R (scale {scale})");
        assert!((d.cam_from_world.t - pose.t).amax() <= tol * pose.t.amax().max(1.0), "T (scale {scale})");
        assert!((d.scale - scale).abs() <= tol * scale.abs(), "scale {} vs {scale}", d.scale);
        check_rotation("R", &d.cam_from_world.r).unwrap();
    }

    #[test]
    fn recovers_k_r_t_at_scales_1_3_7_and_minus_2() {
        let (k, pose) = example();
        for scale in [1.0, 3.7, -2.0, -1e-6, 1e8] {
            // Householder QR is backward stable: ~1e-15 relative, far below 1e-9.
            assert_recovers(&k, &pose, scale, 1e-12);
        }
    }

    #[test]
    fn singular_left_block_and_rank_deficient_p_are_degenerate() {
        let affine = Matrix3x4::new(800.0, 0.0, 0.0, 320.0, 0.0, 800.0, 0.0, 240.0, 0.0, 0.0, 0.0, 1.0);
        let rank2 = Matrix3x4::new(1.0, 2.0, 3.0, 4.0, 2.0, 4.0, 6.0, 8.0, 0.0, 1.0, 0.0, 1.0);
        for p in [affine, rank2, Matrix3x4::zeros()] {
            let e = decompose_projection_matrix(&p).unwrap_err();
            assert!(matches!(e, Error::Degenerate(_)), "{e}");
        }
        let mut p = projection_matrix(&example().0, &example().1);
        p[(1, 2)] = f64::NAN;
        let e = decompose_projection_matrix(&p).unwrap_err().to_string();
        assert!(e.starts_with("P: expected finite"), "{e}");
    }

    /// A camera in the chapter's parameters, off-centre and rotated about all three axes.
    fn chapter_example() -> ChapterParameters {
        ChapterParameters {
            fx: 900.0,
            fy: 880.0,
            ox: 320.0,
            oy: 240.0,
            alpha: 0.2,
            beta: -0.3,
            gamma: 2.9,
            tx: 0.5,
            ty: -1.0,
            tz: 7.0,
            skew: 0.0,
        }
    }

    #[test]
    fn chapter_parameters_round_trip() {
        let c = chapter_example();
        for scale in [1.0, 3.7, -2.0] {
            let d = chapter_parameters_from_projection_matrix(&(c.projection_matrix() * scale)).unwrap();
            let g = d.parameters;
            let pairs = [
                (g.fx, c.fx),
                (g.fy, c.fy),
                (g.ox, c.ox),
                (g.oy, c.oy),
                (g.alpha, c.alpha),
                (g.beta, c.beta),
                (g.gamma, c.gamma),
                (g.tx, c.tx),
                (g.ty, c.ty),
                (g.tz, c.tz),
            ];
            for (got, want) in pairs {
                // Relative to each value's magnitude (pixels ~1e3, angles and translations ~1).
                assert!((got - want).abs() <= 1e-12 * want.abs().max(1.0), "{got} vs {want}");
            }
            assert!(d.parameters.skew.abs() < 1e-12 * c.fx);
            assert!((d.scale - scale).abs() < 1e-12);
        }
    }

    #[test]
    fn chapter_camera_is_the_standard_camera_with_flipped_axes() {
        let c = chapter_example();
        let d = decompose_projection_matrix(&c.projection_matrix()).unwrap();
        let flip = Matrix3::from_diagonal(&Vector3::new(-1.0, -1.0, 1.0));
        let r = matrix_from_chapter_angles(c.alpha, c.beta, c.gamma);
        assert!((d.cam_from_world.r - flip * r).amax() < 1e-14);
        assert!((projection_matrix(&d.intrinsics, &d.cam_from_world) - c.projection_matrix()).amax() < 1e-10);
    }

    proptest! {
        #[test]
        fn decomposition_recovers_random_cameras(
            fx in 50.0..5000.0f64, aspect in 0.5..2.0f64, cx in -500.0..2000.0f64, cy in -500.0..2000.0f64,
            skew in -10.0..10.0f64, rv in proptest::array::uniform3(-2.0..2.0f64),
            t in proptest::array::uniform3(-50.0..50.0f64), scale in prop_oneof![-1e3..-1e-3f64, 1e-3..1e3f64]) {
            let k = Intrinsics::new(fx, fx * aspect, cx, cy, skew).unwrap();
            let pose = Rigid3::new(matrix_from_rvec(&rv), Vector3::from(t));
            // 1e-9 relative: the bound, with QR's rounding (~1e-14 here) far below it.
            assert_recovers(&k, &pose, scale, 1e-9);
        }
    }
}
