//! Rigid transforms between frames, named `b_from_a`: p_b = R p_a + T (the chapter's Eq. 5 with
//! a = world, b = camera, so `cam_from_world` is the chapter's extrinsic (R, T)).

use crate::error::{check_finite, Error, Result};
use crate::rotation::{check_rotation, matrix_from_rvec, rvec_from_matrix};
use nalgebra::{Matrix3, Matrix3x4, Vector3};

/// A pose `b_from_a` from user input, checked: `r` must be a rotation ([`check_rotation`], errors
/// name `arg_r`), `t` finite (errors name "T").
pub fn checked_pose(r: Matrix3<f64>, t: Vector3<f64>, arg_r: &str) -> Result<Rigid3> {
    check_rotation(arg_r, &r)?;
    for v in t.iter() {
        check_finite("T", *v)?;
    }
    Ok(Rigid3 { r, t })
}

/// A rigid transform `b_from_a`: `apply(p_a) = r * p_a + t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rigid3 {
    /// Rotation matrix (orthonormal, det +1) taking frame-a directions to frame-b directions.
    pub r: Matrix3<f64>,
    /// Translation: the origin of frame a expressed in frame b.
    pub t: Vector3<f64>,
}

impl Rigid3 {
    pub fn identity() -> Self {
        Rigid3 { r: Matrix3::identity(), t: Vector3::zeros() }
    }

    /// From (R, T) without checking R; see [`crate::rotation::check_rotation`] for checked input.
    pub fn new(r: Matrix3<f64>, t: Vector3<f64>) -> Self {
        Rigid3 { r, t }
    }

    /// From OpenCV's (rvec, tvec) pair, e.g. the output of cv2.solvePnP (a `cam_from_world`).
    pub fn from_rvec_tvec(rvec: &[f64; 3], tvec: &[f64; 3]) -> Result<Self> {
        for v in rvec {
            check_finite("rvec", *v)?;
        }
        for v in tvec {
            check_finite("tvec", *v)?;
        }
        Ok(Rigid3 { r: matrix_from_rvec(rvec), t: Vector3::new(tvec[0], tvec[1], tvec[2]) })
    }

    /// The rotation as OpenCV's rvec (axis * angle, angle in [0, pi]).
    pub fn rvec(&self) -> [f64; 3] {
        rvec_from_matrix(&self.r)
    }

    /// The pose by name, as camera models list it: rotation vector (rx, ry, rz), then T (tx, ty, tz).
    pub fn named_parameters(&self) -> [(&'static str, f64); 6] {
        let r = self.rvec();
        [("rx", r[0]), ("ry", r[1]), ("rz", r[2]), ("tx", self.t.x), ("ty", self.t.y), ("tz", self.t.z)]
    }

    /// A `cam_from_world` for a camera at `eye` looking at `target` (world coordinates), in the
    /// camera frame X right, Y down, Z forward. `up` is the world direction that appears upwards
    /// in the image: the camera's -Y axis is `up` made orthogonal to the viewing direction (it need
    /// not be orthogonal or unit-length itself). The camera centre is exactly `eye`. Refuses
    /// non-finite input, `target == eye` and `up` parallel to the viewing direction (the roll
    /// about it is then undetermined).
    pub fn look_at(eye: &[f64; 3], target: &[f64; 3], up: &[f64; 3]) -> Result<Self> {
        for (name, p) in [("eye", eye), ("target", target), ("up", up)] {
            for v in p {
                check_finite(name, *v)?;
            }
        }
        let eye_v = Vector3::from(*eye);
        let view = Vector3::from(*target) - eye_v;
        let scale = eye_v.amax().max(Vector3::from(*target).amax()).max(1.0);
        if view.norm() <= 1e-12 * scale {
            return Err(Error::invalid("target", format!("expected a point different from eye {eye:?}, got {target:?}")));
        }
        let forward = view.normalize();
        let up_v = Vector3::from(*up);
        let right = forward.cross(&up_v);
        // |forward x up| = |up| sin(angle): refuse angles below ~1e-9 rad, whose roll is noise.
        if up_v.norm() == 0.0 || right.norm() <= 1e-9 * up_v.norm() {
            return Err(Error::invalid(
                "up",
                format!("expected a direction not parallel to target - eye = {:?}, got {up:?}", [view.x, view.y, view.z]),
            ));
        }
        let right = right.normalize();
        let down = forward.cross(&right);
        // Rows of cam_from_world are the camera axes in world coordinates.
        let r = Matrix3::from_rows(&[right.transpose(), down.transpose(), forward.transpose()]);
        Ok(Rigid3 { r, t: -(r * eye_v) })
    }

    /// p_b = R p_a + T.
    #[inline]
    pub fn apply(&self, p: &[f64; 3]) -> [f64; 3] {
        let q = self.r * Vector3::new(p[0], p[1], p[2]) + self.t;
        [q.x, q.y, q.z]
    }

    /// `apply` on every row: points in frame a to frame b (same length, same order).
    pub fn apply_points(&self, points: &[[f64; 3]]) -> Vec<[f64; 3]> {
        points.iter().map(|p| self.apply(p)).collect()
    }

    /// `a_from_b` = (R^T, -R^T T) (the chapter's Eq. 15).
    pub fn inverse(&self) -> Self {
        let rt = self.r.transpose();
        Rigid3 { r: rt, t: -(rt * self.t) }
    }

    /// `c_from_a = self (c_from_b) * other (b_from_a)`.
    pub fn compose(&self, other: &Rigid3) -> Self {
        Rigid3 { r: self.r * other.r, t: self.r * other.t + self.t }
    }

    /// Where the origin of frame b lies in frame a: -R^T T. For `cam_from_world` this is the
    /// camera centre in world coordinates.
    pub fn origin_of_b_in_a(&self) -> Vector3<f64> {
        -(self.r.transpose() * self.t)
    }

    /// [R | T] as a 3x4 matrix (the chapter's M_ext, Eq. 22).
    pub fn matrix3x4(&self) -> Matrix3x4<f64> {
        let mut m = Matrix3x4::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.r);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.t);
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::matrix_from_chapter_angles;
    use proptest::prelude::*;

    fn close(a: &[f64; 3], b: &[f64; 3], tol: f64) -> bool {
        (0..3).all(|i| (a[i] - b[i]).abs() <= tol)
    }

    #[test]
    fn checked_pose_refuses_non_rotations_and_non_finite_t() {
        let e = checked_pose(Matrix3::from_element(1.0), Vector3::zeros(), "R").unwrap_err().to_string();
        assert!(e.starts_with("R: expected a rotation matrix"), "{e}");
        let e = checked_pose(Matrix3::identity(), Vector3::new(0.0, f64::NAN, 0.0), "R").unwrap_err().to_string();
        assert!(e.starts_with("T: "), "{e}");
    }

    #[test]
    fn look_at_points_z_at_the_target_and_keeps_up_up() {
        // World Z up; camera on the -X side looking along +X.
        let eye = [-5.0, 0.0, 1.0];
        let pose = Rigid3::look_at(&eye, &[3.0, 0.0, 1.0], &[0.0, 0.0, 2.0]).unwrap();
        assert!(check_rotation("R", &pose.r).is_ok());
        let centre = pose.origin_of_b_in_a();
        // Camera centre and axes are products of unit vectors: rounding only.
        assert!(close(&[centre.x, centre.y, centre.z], &eye, 1e-15));
        let target_cam = pose.apply(&[3.0, 0.0, 1.0]);
        assert!(close(&target_cam, &[0.0, 0.0, 8.0], 1e-14));
        // A point above the target is above the image centre (negative camera Y) ...
        assert!(pose.apply(&[3.0, 0.0, 2.0])[1] < 0.0);
        // ... and world -Y (on the right when looking along +X with Z up) is at positive camera X.
        assert!(pose.apply(&[3.0, -1.0, 1.0])[0] > 0.0);
    }

    #[test]
    fn look_at_refuses_degenerate_input() {
        let e = Rigid3::look_at(&[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0], &[0.0, 0.0, 1.0]).unwrap_err().to_string();
        assert!(e.starts_with("target: "), "{e}");
        let e = Rigid3::look_at(&[0.0; 3], &[0.0, 0.0, 5.0], &[0.0, 0.0, -1.0]).unwrap_err().to_string();
        assert!(e.starts_with("up: "), "{e}");
        let e = Rigid3::look_at(&[0.0; 3], &[0.0, 0.0, 5.0], &[0.0; 3]).unwrap_err().to_string();
        assert!(e.starts_with("up: "), "{e}");
        assert!(Rigid3::look_at(&[f64::INFINITY, 0.0, 0.0], &[0.0; 3], &[0.0, 0.0, 1.0]).is_err());
    }

    #[test]
    fn rvec_tvec_round_trip() {
        let pose = Rigid3::from_rvec_tvec(&[0.1, -0.2, 0.3], &[1.0, 2.0, 3.0]).unwrap();
        assert!(close(&pose.rvec(), &[0.1, -0.2, 0.3], 1e-15));
        assert_eq!(pose.t, Vector3::new(1.0, 2.0, 3.0));
        assert!(Rigid3::from_rvec_tvec(&[f64::NAN, 0.0, 0.0], &[0.0; 3]).is_err());
    }

    proptest! {
        #[test]
        fn inverse_and_composition(a in -3.0..3.0f64, b in -1.5..1.5f64, g in -3.0..3.0f64,
                                   t in proptest::array::uniform3(-10.0..10.0f64),
                                   p in proptest::array::uniform3(-10.0..10.0f64)) {
            let x = Rigid3::new(matrix_from_chapter_angles(a, b, g), Vector3::from(t));
            let y = Rigid3::new(matrix_from_chapter_angles(g, -b, a), Vector3::new(t[2], t[0], -t[1]));
            // Products of a few unit-scale matrices with coordinates up to ~30: ~1e-14 rounding.
            let back = x.inverse().apply(&x.apply(&p));
            prop_assert!(close(&back, &p, 1e-13));
            let composed = x.compose(&y).apply(&p);
            prop_assert!(close(&composed, &x.apply(&y.apply(&p)), 1e-13));
            let c = x.origin_of_b_in_a();
            prop_assert!(close(&x.apply(&[c.x, c.y, c.z]), &[0.0; 3], 1e-13));
            prop_assert!(x.apply_points(&[p, t]) == vec![x.apply(&p), x.apply(&t)]);
        }
    }
}
