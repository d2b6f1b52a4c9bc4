//! The interface shared by every camera kind of the crate, and the checks of a 3x4 projection
//! matrix that the geometry on such matrices ([`crate::geometry`]) uses.
//!
//! Frames and conventions are the crate's (see the crate docs): world points P_w, camera frame
//! X right, Y down, Z forward, `cam_from_world` = (R, T) with P_c = R P_w + T, pixel (0, 0) the
//! centre of the top-left pixel. Every camera kind gives the same pixels as the chapter's own
//! sign convention (image plane at Z = -f, M_int with -f_x, -f_y), because the chapter's camera is
//! this one with R' = diag(-1, -1, 1) R and T' = diag(-1, -1, 1) T.
//!
//! [`CameraKind`] is what code written for "a camera" uses: project world points to pixels (with
//! a mask of points that cannot be projected), the 3x4 matrix where the model has one, and the
//! parameters by name. The kinds: [`super::Camera`] (every lens model of the one list),
//! [`super::ProjectiveCamera`] (any finite 3x4 matrix, the chapter's M = M_int M_ext),
//! [`super::WeakPerspectiveCamera`] (Eq. 2, Eq. 25), [`super::OrthographicCamera`] and
//! [`super::AffineCamera`] (Eq. 26). The test module runs one suite over every kind; a new kind
//! implements the trait and adds one line to it.

use crate::error::{Error, Result};
use nalgebra::{Matrix3x4, Vector3};

/// One interface for every camera kind.
///
/// Implementing it for another camera (e.g. the pinhole camera with distortion): give
/// [`CameraKind::kind`], [`CameraKind::project_point`] (`None` for a point that cannot be
/// projected, e.g. at or behind the camera), [`CameraKind::matrix3x4`] (`None` where projection
/// is not linear in homogeneous coordinates, e.g. with distortion) and
/// [`CameraKind::parameters`]; [`CameraKind::project`] then validates the input and runs the
/// loop (in parallel for large inputs). Add the kind to the shared suite in this module's tests.
pub trait CameraKind: Sync {
    /// A short lowercase name of the model ("affine", "weak_perspective", ...).
    fn kind(&self) -> &'static str;

    /// The pixel (u, v) of one world point, or `None` where the model cannot project it.
    /// The point is finite (checked by [`CameraKind::project`]).
    fn project_point(&self, point_world: &[f64; 3]) -> Option<[f64; 2]>;

    /// The 3x4 matrix M with pixel ~ M [P_w; 1] (up to scale), where the model has one.
    fn matrix3x4(&self) -> Option<Matrix3x4<f64>>;

    /// The parameters that determine the projection, by name, in a fixed order. Rotations appear
    /// as a rotation vector (rx, ry, rz: axis times angle, radians), lengths in world units,
    /// focal lengths and principal points in pixels.
    fn parameters(&self) -> Vec<(&'static str, f64)>;

    /// Pixels of world points (N x 3, world frame) and a mask: `mask[i]` is false (and the pixel
    /// NaN) where the point cannot be projected. A non-finite input row is NaN and false too.
    fn project(&self, points_world: &[[f64; 3]]) -> Result<(Vec<[f64; 2]>, Vec<bool>)> {
        crate::batch::map_points("points_world", points_world, |p| self.project_point(p))
    }
}

/// Refuse a non-finite 3x4 matrix or one whose left 3x3 block is singular (a camera at infinity
/// or a rank-deficient matrix), naming `arg`. Returns sign(det M), the sign that makes
/// sign * (P X)_3 the depth direction (positive in front of the camera).
pub(crate) fn check_finite_camera(arg: &str, p: &Matrix3x4<f64>) -> Result<f64> {
    if p.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid(arg, "expected a 3x4 matrix with finite entries"));
    }
    let m = p.fixed_view::<3, 3>(0, 0).into_owned();
    let det = m.determinant();
    // Relative to the block's scale: det scales with the cube of the matrix norm.
    let scale = m.norm().powi(3);
    if !(det.abs() > 1e-12 * scale) {
        return Err(Error::degenerate(format!(
            "{arg}: the left 3x3 block of the projection matrix is singular (det = {det:.3e}); \
             a perspective camera with a finite centre is needed"
        )));
    }
    Ok(det.signum())
}

/// The camera centre -M^{-1} p4 of a finite camera (checked by [`check_finite_camera`]).
pub(crate) fn camera_centre(p: &Matrix3x4<f64>) -> Vector3<f64> {
    let m = p.fixed_view::<3, 3>(0, 0).into_owned();
    let p4 = p.column(3).into_owned();
    -(m.try_inverse().expect("checked non-singular") * p4)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{AffineCamera, OrthographicCamera, ProjectiveCamera, WeakPerspectiveCamera};
    use crate::intrinsics::Intrinsics;
    use crate::pose::Rigid3;

    fn pose() -> Rigid3 {
        let r = crate::rotation::matrix_from_rvec(&[0.1, -0.2, 0.05]);
        Rigid3::new(r, Vector3::new(0.3, -0.1, 5.0))
    }

    fn k() -> Intrinsics {
        Intrinsics::new(800.0, 780.0, 320.0, 240.0, 0.5).unwrap()
    }

    fn points() -> Vec<[f64; 3]> {
        let mut v = Vec::new();
        for i in 0..5 {
            for j in 0..4 {
                v.push([i as f64 * 0.2 - 0.4, j as f64 * 0.15 - 0.2, (i * j) as f64 * 0.03]);
            }
        }
        v
    }

    /// The suite every camera kind passes.
    fn shared_suite(cam: &dyn CameraKind) {
        let pts = points();
        let (px, mask) = cam.project(&pts).unwrap();
        assert_eq!(px.len(), pts.len());
        assert_eq!(mask.len(), pts.len());
        // Projection by the 3x4 matrix, where there is one, gives the same pixels; 1e-9 px is
        // float64 rounding on pixel coordinates of ~1e3.
        if let Some(m) = cam.matrix3x4() {
            for (p, (q, ok)) in pts.iter().zip(px.iter().zip(&mask)) {
                let h = m * nalgebra::Vector4::new(p[0], p[1], p[2], 1.0);
                assert!(*ok);
                assert!((h.x / h.z - q[0]).abs() < 1e-9 && (h.y / h.z - q[1]).abs() < 1e-9);
            }
        }
        let params = cam.parameters();
        let mut names: Vec<&str> = params.iter().map(|(n, _)| *n).collect();
        assert!(params.iter().all(|(_, v)| v.is_finite()));
        names.sort();
        names.dedup();
        assert_eq!(names.len(), params.len(), "parameter names of {} repeat", cam.kind());
        // a NaN row is NaN and false; huge finite points overflow to a pixel flagged invalid
        let (q, ok) = cam.project(&[[0.0, f64::NAN, 1.0], [1e300, -1e300, 1e300], pts[0]]).unwrap();
        assert!(q[0][0].is_nan() && !ok[0] && ok[2], "{}", cam.kind());
        assert!(ok[1] == (q[1][0].is_finite() && q[1][1].is_finite()), "{}", cam.kind());
        // The parallel path gives the same answer as the sequential one.
        let many: Vec<[f64; 3]> = (0..crate::batch::CHUNK + 3).map(|i| pts[i % pts.len()]).collect();
        let (pm, _) = cam.project(&many).unwrap();
        for (i, q) in pm.iter().enumerate() {
            assert_eq!(*q, px[i % pts.len()]);
        }
    }

    #[test]
    fn every_kind_passes_the_shared_suite() {
        let proj = ProjectiveCamera::from_intrinsics_pose(&k(), &pose());
        let wp = WeakPerspectiveCamera::new(k(), pose(), 5.0).unwrap();
        let orth = OrthographicCamera::new(100.0, 110.0, 320.0, 240.0, pose()).unwrap();
        let aff = AffineCamera::from_matrix(&wp.matrix3x4().unwrap()).unwrap();
        let pin = crate::camera::PinholeCamera::new(k(), crate::distortion::Distortion::None, pose());
        let lens = crate::distortion::BrownConrady::from_opencv(&[-0.2, 0.05, 0.001, -0.002, 0.01]).unwrap();
        let pin_bc = crate::camera::PinholeCamera::new(k(), crate::distortion::Distortion::BrownConrady(lens), pose());
        let chapter = crate::distortion::ChapterRadial::new(0.1, 0.01).unwrap();
        let pin_ch = crate::camera::PinholeCamera::new(k(), crate::distortion::Distortion::ChapterRadial(chapter), pose());
        let cams: [&dyn CameraKind; 7] = [&proj, &wp, &orth, &aff, &pin, &pin_bc, &pin_ch];
        for cam in cams {
            shared_suite(cam);
        }
        // the pinhole camera is a matrix camera exactly when it has no lens model, and then it
        // is the projective camera of K [R | T]
        assert!(pin_bc.matrix3x4().is_none() && pin_ch.matrix3x4().is_none());
        assert_eq!(pin.matrix3x4(), proj.matrix3x4());
        assert_eq!(pin_bc.parameters().len(), 11 + 5);
    }

    #[test]
    fn k_matrix_is_checked() {
        assert!(Intrinsics::from_k(&k().k(), "K").is_ok());
        let mut bad = k().k();
        bad[(2, 0)] = 1.0;
        assert!(matches!(Intrinsics::from_k(&bad, "K"), Err(Error::InvalidArgument { .. })));
        let mut neg = k().k();
        neg[(0, 0)] = -1.0;
        assert!(matches!(Intrinsics::from_k(&neg, "K"), Err(Error::InvalidArgument { arg, .. }) if arg == "K"));
    }

    #[test]
    fn rotation_is_checked() {
        use crate::pose::checked_pose;
        assert!(checked_pose(pose().r, pose().t, "R").is_ok());
        assert!(checked_pose(pose().r * 1.01, pose().t, "R").is_err());
        assert!(checked_pose(-pose().r, pose().t, "R").is_err());
    }
}
