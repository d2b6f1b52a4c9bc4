//! The perspective camera as a 3x4 projection matrix M = M_int M_ext = K [R | T] (the chapter's
//! Eq. 24), defined up to a non-zero scale of either sign, no distortion.

use super::kind::{check_finite_camera, CameraKind};
use crate::error::Result;
use crate::intrinsics::Intrinsics;
use crate::pose::Rigid3;
use nalgebra::{Matrix3x4, Vector4};

/// A finite projective camera: pixel ~ M [P_w; 1], M 3x4 with a non-singular left 3x3 block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProjectiveCamera {
    m: Matrix3x4<f64>,
    /// sign(det M[:, :3]): sign * (M [P_w; 1])_3 is positive for points in front of the camera,
    /// whatever the scale of M.
    depth_sign: f64,
}

impl ProjectiveCamera {
    /// From any finite 3x4 matrix with a non-singular left 3x3 block, at any non-zero scale.
    pub fn from_matrix(m: &Matrix3x4<f64>) -> Result<Self> {
        let depth_sign = check_finite_camera("matrix", m)?;
        Ok(ProjectiveCamera { m: *m, depth_sign })
    }

    /// M = K [R | T] from intrinsics and `cam_from_world`.
    pub fn from_intrinsics_pose(k: &Intrinsics, cam_from_world: &Rigid3) -> Self {
        ProjectiveCamera { m: k.k() * cam_from_world.matrix3x4(), depth_sign: 1.0 }
    }

    /// [`Self::from_intrinsics_pose`] for values from a caller: refuses intrinsics and a pose
    /// whose product overflows the float range (naming `T`, the usual culprit) rather than
    /// building a matrix with inf entries.
    pub fn checked_from_intrinsics_pose(k: &Intrinsics, cam_from_world: &Rigid3) -> Result<Self> {
        let cam = Self::from_intrinsics_pose(k, cam_from_world);
        if cam.m.iter().all(|v| v.is_finite()) {
            Ok(cam)
        } else {
            Err(crate::error::Error::invalid(
                "T",
                format!(
                    "expected K [R | T] within the float range, got T = {:?} with f = {}: scale the world units down",
                    cam_from_world.t.as_slice(),
                    k.fx
                ),
            ))
        }
    }

    pub fn matrix(&self) -> &Matrix3x4<f64> {
        &self.m
    }
}

impl CameraKind for ProjectiveCamera {
    fn kind(&self) -> &'static str {
        "projective"
    }

    fn project_point(&self, p: &[f64; 3]) -> Option<[f64; 2]> {
        let h = self.m * Vector4::new(p[0], p[1], p[2], 1.0);
        (self.depth_sign * h.z > 0.0).then(|| [h.x / h.z, h.y / h.z])
    }

    fn matrix3x4(&self) -> Option<Matrix3x4<f64>> {
        Some(self.m)
    }

    fn parameters(&self) -> Vec<(&'static str, f64)> {
        const NAMES: [&str; 12] = ["m11", "m12", "m13", "m14", "m21", "m22", "m23", "m24", "m31", "m32", "m33", "m34"];
        NAMES.iter().enumerate().map(|(i, n)| (*n, self.m[(i / 4, i % 4)])).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_product_beyond_the_float_range_is_refused() {
        let k = Intrinsics::new(1e300, 1e300, 0.0, 0.0, 0.0).unwrap();
        let pose = Rigid3::new(nalgebra::Matrix3::identity(), nalgebra::Vector3::new(1e300, 0.0, 1.0));
        assert!(ProjectiveCamera::checked_from_intrinsics_pose(&k, &pose).is_err());
        assert!(ProjectiveCamera::checked_from_intrinsics_pose(&k, &Rigid3::identity()).is_ok());
    }
    use crate::error::Error;
    use nalgebra::Vector3;

    #[test]
    fn negative_scale_keeps_points_in_front() {
        let k = Intrinsics::new(500.0, 500.0, 100.0, 80.0, 0.0).unwrap();
        let pose = Rigid3::new(nalgebra::Matrix3::identity(), Vector3::new(0.0, 0.0, 2.0));
        let cam = ProjectiveCamera::from_intrinsics_pose(&k, &pose);
        let flipped = ProjectiveCamera::from_matrix(&(cam.matrix() * -2.0)).unwrap();
        let pts = [[0.1, 0.2, 0.0], [0.0, 0.0, -3.0]];
        assert_eq!(cam.project(&pts).unwrap().1, vec![true, false]);
        assert_eq!(flipped.project(&pts).unwrap().1, vec![true, false]);
        let a = cam.project_point(&pts[0]).unwrap();
        let b = flipped.project_point(&pts[0]).unwrap();
        assert!((a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12);
    }

    #[test]
    fn singular_matrix_is_degenerate() {
        let mut m = Matrix3x4::zeros();
        m[(0, 0)] = 1.0;
        m[(1, 1)] = 1.0;
        m[(2, 3)] = 1.0;
        assert!(matches!(ProjectiveCamera::from_matrix(&m), Err(Error::Degenerate(_))));
    }
}
