//! Rotations: matrices (orthonormal, det +1), rotation vectors (axis * angle, OpenCV's rvec) and
//! unit quaternions in (x, y, z, w) order (scipy, pycolmap).

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

/// R from a rotation vector (axis times angle in radians), as cv2.Rodrigues.
pub fn matrix_from_rvec(rvec: &[f64; 3]) -> Matrix3<f64> {
    Rotation3::from_scaled_axis(Vector3::new(rvec[0], rvec[1], rvec[2])).into_inner()
}

/// The rotation vector of a rotation matrix (angle in [0, pi]).
pub fn rvec_from_matrix(r: &Matrix3<f64>) -> [f64; 3] {
    let v = Rotation3::from_matrix_unchecked(*r).scaled_axis();
    [v.x, v.y, v.z]
}

/// R from a quaternion (x, y, z, w); the quaternion is normalised first.
pub fn matrix_from_quat_xyzw(q: &[f64; 4]) -> Matrix3<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[0], q[1], q[2]))
        .to_rotation_matrix()
        .into_inner()
}
