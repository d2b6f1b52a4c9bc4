//! The standard pinhole camera with lens distortion, as OpenCV users spell it (K, a distortion
//! vector, a pose): a constructor and view over the one camera of the crate, [`Camera`]. Every
//! map (projection, rays, render) goes through [`PinholeCamera::camera`], so there is one lens
//! path per model.

use super::{chapter_flip, Camera, ChapterCamera};
use crate::distortion::Distortion;
use crate::error::{Error, Result};
use crate::intrinsics::Intrinsics;
use crate::pose::Rigid3;

/// A pinhole camera in the standard convention: p_cam = R p_world + T (`cam_from_world`), camera
/// frame X right, Y down, Z forward; a camera-frame point (X, Y, Z) with Z > 0 has ideal
/// normalised coordinates (X/Z, Y/Z), distorted by `distortion`, then mapped to pixels by
/// `intrinsics` (pixel (0, 0) = centre of the top-left pixel). It is the [`Camera`] of model
/// PINHOLE, OPENCV.. or CHAPTER_RADIAL that [`Self::camera`] returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinholeCamera {
    /// f_x, f_y, c_x, c_y, skew in pixels.
    pub intrinsics: Intrinsics,
    /// Lens model in normalised camera coordinates.
    pub distortion: Distortion,
    /// World to camera: p_cam = R p_world + T. R is taken as given (check it with
    /// [`crate::rotation::check_rotation`] when it comes from users).
    pub cam_from_world: Rigid3,
}

impl PinholeCamera {
    pub fn new(intrinsics: Intrinsics, distortion: Distortion, cam_from_world: Rigid3) -> Self {
        PinholeCamera { intrinsics, distortion, cam_from_world }
    }

    /// The camera of the one model list that projects exactly as this one (see
    /// `impl From<&PinholeCamera> for Camera`): what every map of this camera runs on.
    pub fn camera(&self) -> Camera {
        Camera::from(self)
    }

    /// Project world points (N, 3) to pixels (N, 2). Points at or behind the camera (or past the
    /// lens's fold) are NaN with `false` in the mask. A non-finite input row is NaN and false too.
    pub fn project(&self, points_world: &[[f64; 3]], arg: &str) -> Result<(Vec<[f64; 2]>, Vec<bool>)> {
        self.camera().project(points_world, arg)
    }

    /// Project camera-frame points (N, 3) to pixels (N, 2), as [`Self::project`] without the pose.
    pub fn project_camera_points(&self, points_cam: &[[f64; 3]], arg: &str) -> Result<(Vec<[f64; 2]>, Vec<bool>)> {
        self.camera().pixel_from_cam(points_cam, arg)
    }

    /// Rays through pixels (N, 2), undistorted first: directions (x, y, 1) in the camera frame
    /// (so the point at depth Z along the ray is Z * ray). Pixels whose undistortion does not
    /// converge are NaN with `false` in the mask.
    pub fn rays_camera(&self, pixels: &[[f64; 2]], arg: &str) -> Result<(Vec<[f64; 3]>, Vec<bool>)> {
        self.rays_at_depth_one(pixels, arg, nalgebra::Matrix3::identity())
    }

    /// Rays through pixels (N, 2) in the world frame: R^T (x, y, 1), starting at the camera
    /// centre [`Self::center`]. Failed pixels as in [`Self::rays_camera`].
    pub fn rays_world(&self, pixels: &[[f64; 2]], arg: &str) -> Result<(Vec<[f64; 3]>, Vec<bool>)> {
        self.rays_at_depth_one(pixels, arg, self.cam_from_world.r.transpose())
    }

    /// `frame` (x, y, 1) for the unit rays of the camera: every lens of a pinhole camera sees
    /// Z > 0 only, and a failed pixel's NaN ray stays NaN.
    fn rays_at_depth_one(&self, pixels: &[[f64; 2]], arg: &str, frame: nalgebra::Matrix3<f64>) -> Result<(Vec<[f64; 3]>, Vec<bool>)> {
        use rayon::prelude::*;
        let (mut rays, ok) = self.camera().ray_from_pixel(pixels, arg)?;
        rays.par_iter_mut().with_min_len(crate::batch::CHUNK).for_each(|r| {
            let z = r[2];
            if !z.is_nan() {
                let v = frame * nalgebra::Vector3::new(r[0] / z, r[1] / z, 1.0);
                *r = [v.x, v.y, v.z];
            }
        });
        Ok((rays, ok))
    }

    /// Camera centre in world coordinates, -R^T T.
    pub fn center(&self) -> [f64; 3] {
        let c = self.cam_from_world.origin_of_b_in_a();
        [c.x, c.y, c.z]
    }

    /// P = K [R | T] (3x4), ignoring distortion.
    pub fn projection_matrix(&self) -> nalgebra::Matrix3x4<f64> {
        self.intrinsics.k() * self.cam_from_world.matrix3x4()
    }

    /// The same camera in the chapter's convention: R = D R', T = D T' with D = diag(-1, -1, 1).
    /// The chapter's lens model is Eq. 4 in millimetres, so a [`Distortion::ChapterRadial`] lens
    /// needs the pixel size `pixel_size_mm` (s_x, s_y) to be expressed there; a Brown-Conrady lens
    /// has no chapter form and is refused.
    pub fn to_chapter(&self, pixel_size_mm: Option<[f64; 2]>) -> Result<ChapterCamera> {
        let d = chapter_flip();
        let pose = Rigid3::new(d * self.cam_from_world.r, d * self.cam_from_world.t);
        let cam = ChapterCamera::new(self.intrinsics, pose);
        let cam = match pixel_size_mm {
            Some(s) => cam.with_pixel_size(s)?,
            None => cam,
        };
        match (&self.distortion, pixel_size_mm) {
            (Distortion::None, _) => Ok(cam),
            (Distortion::ChapterRadial(m), Some(s)) => {
                // normalised x_n = x_mm / f, so the mm coefficients are k1 / f^2, k2 / f^4
                let f = self.intrinsics.fx * s[0];
                cam.with_radial(m.rescaled(f)?, s)
            }
            (Distortion::ChapterRadial(_), None) => Err(Error::invalid(
                "pixel_size_mm",
                "expected the pixel size (s_x, s_y) in mm to express the radial model in the chapter's millimetres, got none",
            )),
            (Distortion::BrownConrady(_), _) => Err(Error::invalid(
                "distortion",
                "expected no distortion or the chapter's radial model (Eq. 4), got Brown-Conrady, which the chapter's camera does not have",
            )),
        }
    }
}

/// The pinhole camera behind the shared camera interface: kind "pinhole"; a 3x4 matrix K [R | T]
/// only without distortion (a lens model makes projection non-linear in homogeneous
/// coordinates); parameters fx, fy, cx, cy, skew, rx, ry, rz (rotation vector), tx, ty, tz, then
/// the lens coefficients (k1, k2, p1, p2[, k3[, k4, k5, k6]] for Brown-Conrady, k1, k2 of Eq. 4
/// in normalised coordinates for the chapter's model).
impl super::kind::CameraKind for PinholeCamera {
    fn kind(&self) -> &'static str {
        "pinhole"
    }

    fn project_point(&self, point_world: &[f64; 3]) -> Option<[f64; 2]> {
        self.camera().pixel_of(&self.cam_from_world.apply(point_world))
    }

    fn matrix3x4(&self) -> Option<nalgebra::Matrix3x4<f64>> {
        matches!(self.distortion, Distortion::None).then(|| self.projection_matrix())
    }

    fn parameters(&self) -> Vec<(&'static str, f64)> {
        let mut v: Vec<_> = self.intrinsics.named_parameters().into_iter().chain(self.cam_from_world.named_parameters()).collect();
        match &self.distortion {
            Distortion::None => {}
            Distortion::BrownConrady(m) => {
                const NAMES: [&str; 14] = ["k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4", "tau_x", "tau_y"];
                v.extend(NAMES.iter().zip(m.opencv_coefficients()).map(|(n, c)| (*n, c)));
            }
            Distortion::ChapterRadial(m) => v.extend([("k1", m.k1()), ("k2", m.k2())]),
        }
        v
    }

    fn project(&self, points_world: &[[f64; 3]]) -> Result<(Vec<[f64; 2]>, Vec<bool>)> {
        PinholeCamera::project(self, points_world, "points_world")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distortion::BrownConrady;
    use nalgebra::Vector3;

    fn cam(dist: Distortion) -> PinholeCamera {
        let r = *nalgebra::Rotation3::from_euler_angles(0.1, -0.2, 0.3).matrix();
        PinholeCamera::new(Intrinsics::new(800.0, 780.0, 320.0, 240.0, 0.5).unwrap(), dist, Rigid3::new(r, Vector3::new(0.1, -0.2, 4.0)))
    }

    #[test]
    fn projection_matches_k_r_t() {
        let c = cam(Distortion::None);
        let pts = [[0.3, -0.2, 1.0], [1.0, 1.0, -1.0]];
        let (px, ok) = c.project(&pts, "points_world").unwrap();
        let h = c.projection_matrix() * nalgebra::Vector4::new(0.3, -0.2, 1.0, 1.0);
        assert!((px[0][0] - h.x / h.z).abs() < 1e-12 && (px[0][1] - h.y / h.z).abs() < 1e-12);
        assert!(ok[0]);
    }

    #[test]
    fn behind_the_camera_is_nan_and_flagged() {
        let c = PinholeCamera::new(Intrinsics::new(1.0, 1.0, 0.0, 0.0, 0.0).unwrap(), Distortion::None, Rigid3::identity());
        let (px, ok) = c.project(&[[0.0, 0.0, 0.0], [1.0, 0.0, -2.0], [1.0, 2.0, 2.0]], "p").unwrap();
        assert!(px[0][0].is_nan() && px[1][1].is_nan() && !ok[0] && !ok[1]);
        assert_eq!((px[2], ok[2]), ([0.5, 1.0], true));
        let (px, ok) = c.project(&[[f64::NAN, 0.0, 1.0], [f64::INFINITY, 0.0, 1.0]], "points_world").unwrap();
        assert!(px.iter().all(|p| p[0].is_nan() && p[1].is_nan()) && !ok[0] && !ok[1]);
    }

    #[test]
    fn rays_reproject_to_their_pixels() {
        let c = cam(Distortion::BrownConrady(BrownConrady::from_opencv(&[-0.25, 0.1, 0.001, -0.002, 0.01]).unwrap()));
        let pixels = [[10.0, 20.0], [320.0, 240.0], [630.0, 470.0]];
        let (rays, ok) = c.rays_world(&pixels, "pixels").unwrap();
        let ctr = c.center();
        let pts: Vec<[f64; 3]> = rays.iter().map(|r| [ctr[0] + 3.0 * r[0], ctr[1] + 3.0 * r[1], ctr[2] + 3.0 * r[2]]).collect();
        let (back, ok2) = c.project(&pts, "p").unwrap();
        for i in 0..3 {
            assert!(ok[i] && ok2[i]);
            assert!((back[i][0] - pixels[i][0]).abs() < 1e-9 && (back[i][1] - pixels[i][1]).abs() < 1e-9);
        }
    }
}
