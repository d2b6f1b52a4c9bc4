//! What the renderer asks of a camera: where a camera-frame point lands in the image, and which
//! ray a pixel sees. Any camera that answers both, exactly, is rendered exactly (lens distortion
//! included), because the renderer never approximates the camera by a matrix.

use crate::camera::PinholeCamera;
use crate::camera::{AffineCamera, OrthographicCamera, WeakPerspectiveCamera};
use crate::intrinsics::Intrinsics;
use crate::pose::Rigid3;
use crate::{Error, Result};
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

/// How the rays of a camera are laid out in its camera frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RayModel {
    /// Every ray starts at the camera centre (the camera-frame origin); a pixel's ray is a unit
    /// direction. Pinhole cameras with or without a lens model, fisheye cameras.
    Central,
    /// Every ray points along +Z of the camera frame and starts on the plane Z = 0 at a point that
    /// depends on the pixel: the chapter's orthographic, weak-perspective and affine cameras.
    Parallel,
}

/// A camera the renderer can draw through. Both maps work in the camera frame (X right, Y down,
/// Z forward for the crate's cameras); pixel (0, 0) is the centre of the top-left pixel.
///
/// Implementations write every output entry; `valid[i] = false` marks a point or pixel the camera
/// cannot map (behind a central camera, outside a lens model's domain), and its value is ignored.
/// The renderer calls both maps from several threads on blocks of a few thousand entries.
pub trait RenderCamera: Sync {
    /// `cam_from_world`: P_cam = R P_world + T.
    fn cam_from_world(&self) -> Rigid3;

    /// Whether rays start at the camera centre or are parallel to +Z.
    fn ray_model(&self) -> RayModel;

    /// Pixels (u, v) of camera-frame points.
    fn pixel_from_cam(&self, points_cam: &[[f64; 3]], pixels: &mut [[f64; 2]], valid: &mut [bool]);

    /// The ray of each pixel, in the camera frame: for [`RayModel::Central`] its unit direction;
    /// for [`RayModel::Parallel`] its starting point (X, Y, 0) (its direction is +Z).
    fn ray_from_pixel(&self, pixels: &[[f64; 2]], rays: &mut [[f64; 3]], valid: &mut [bool]);
}

/// Fill `out`/`valid` from a per-entry map.
#[inline]
fn each<const I: usize, const O: usize>(
    input: &[[f64; I]],
    out: &mut [[f64; O]],
    valid: &mut [bool],
    f: impl Fn(&[f64; I]) -> Option<[f64; O]>,
) {
    for ((o, v), p) in out.iter_mut().zip(valid.iter_mut()).zip(input) {
        match f(p) {
            Some(q) => {
                *o = q;
                *v = true;
            }
            None => {
                *o = [f64::NAN; O];
                *v = false;
            }
        }
    }
}

/// The pinhole camera with its lens model (none, Brown-Conrady, the chapter's Eq. 4): the maps of
/// the camera of the one list it stands for ([`PinholeCamera::camera`]).
impl RenderCamera for PinholeCamera {
    fn cam_from_world(&self) -> Rigid3 {
        self.cam_from_world
    }

    fn ray_model(&self) -> RayModel {
        RayModel::Central
    }

    fn pixel_from_cam(&self, points_cam: &[[f64; 3]], pixels: &mut [[f64; 2]], valid: &mut [bool]) {
        RenderCamera::pixel_from_cam(&self.camera(), points_cam, pixels, valid);
    }

    fn ray_from_pixel(&self, pixels: &[[f64; 2]], rays: &mut [[f64; 3]], valid: &mut [bool]) {
        RenderCamera::ray_from_pixel(&self.camera(), pixels, rays, valid);
    }
}

/// Every camera model of the crate's one list (COLMAP's, OpenCV's fisheye, the unified and
/// double-sphere models...): rays by the lens's own inverse, unit directions, so fields of view past
/// 180 degrees are rendered through the cube faces.
impl RenderCamera for crate::camera::Camera {
    fn cam_from_world(&self) -> Rigid3 {
        self.cam_from_world
    }

    fn ray_model(&self) -> RayModel {
        RayModel::Central
    }

    fn pixel_from_cam(&self, points_cam: &[[f64; 3]], pixels: &mut [[f64; 2]], valid: &mut [bool]) {
        // Non-finite points (rare: a degenerate vertex) are the only error; they are invalid.
        if crate::camera::Camera::pixel_from_cam_into(self, points_cam, pixels, valid, "points_cam").is_err() {
            each(points_cam, pixels, valid, |p| self.pixel_of(p));
        }
    }

    fn ray_from_pixel(&self, pixels: &[[f64; 2]], rays: &mut [[f64; 3]], valid: &mut [bool]) {
        if crate::camera::Camera::ray_from_pixel_into(self, pixels, rays, valid, "pixels").is_err() {
            each(pixels, rays, valid, |p| self.ray_of(p));
        }
    }
}

/// The weak-perspective camera (Eq. 25): pixel = K (X / Z̄, Y / Z̄); the ray of a pixel starts at
/// (x Z̄, y Z̄, 0) for its normalised coordinates (x, y).
impl RenderCamera for WeakPerspectiveCamera {
    fn cam_from_world(&self) -> Rigid3 {
        self.cam_from_world
    }

    fn ray_model(&self) -> RayModel {
        RayModel::Parallel
    }

    fn pixel_from_cam(&self, points_cam: &[[f64; 3]], pixels: &mut [[f64; 2]], valid: &mut [bool]) {
        let (k, z) = (self.intrinsics, self.z_bar);
        each(points_cam, pixels, valid, |p| Some(k.pixel_from_normalized(p[0] / z, p[1] / z)));
    }

    fn ray_from_pixel(&self, pixels: &[[f64; 2]], rays: &mut [[f64; 3]], valid: &mut [bool]) {
        let (k, z) = (self.intrinsics, self.z_bar);
        each(pixels, rays, valid, |p| {
            let n = k.normalized_from_pixel(p[0], p[1]);
            Some([n[0] * z, n[1] * z, 0.0])
        });
    }
}

/// The orthographic camera (section 2.3): pixel = (m_x X + c_x, m_y Y + c_y).
impl RenderCamera for OrthographicCamera {
    fn cam_from_world(&self) -> Rigid3 {
        self.cam_from_world
    }

    fn ray_model(&self) -> RayModel {
        RayModel::Parallel
    }

    fn pixel_from_cam(&self, points_cam: &[[f64; 3]], pixels: &mut [[f64; 2]], valid: &mut [bool]) {
        each(points_cam, pixels, valid, |p| Some([self.mx * p[0] + self.cx, self.my * p[1] + self.cy]));
    }

    fn ray_from_pixel(&self, pixels: &[[f64; 2]], rays: &mut [[f64; 3]], valid: &mut [bool]) {
        each(pixels, rays, valid, |p| Some([(p[0] - self.cx) / self.mx, (p[1] - self.cy) / self.my, 0.0]));
    }
}

/// The affine camera (Eq. 26) seen as a parallel camera: pixel = A P_world + b has no camera frame
/// of its own, so [`AffineRenderCamera::new`] builds one: Z along the direction A projects to
/// nothing, oriented as a1 x a2 (a1, a2 the rows of A: the viewing direction of a weak-perspective
/// camera written as an affine one), X and Y completing a right-handed frame, origin at the world
/// origin. Depth is then the distance along the viewing direction from the plane through the
/// world origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AffineRenderCamera {
    /// The affine camera itself.
    pub camera: AffineCamera,
    cam_from_world: Rigid3,
    /// pixel = m (X_cam, Y_cam) + b.
    m: Matrix2<f64>,
    m_inv: Matrix2<f64>,
}

impl AffineRenderCamera {
    /// Refuses an A of rank < 2 (every world point on one image line: no image to render).
    pub fn new(camera: AffineCamera) -> Result<Self> {
        let a1 = Vector3::new(camera.a[(0, 0)], camera.a[(0, 1)], camera.a[(0, 2)]);
        let a2 = Vector3::new(camera.a[(1, 0)], camera.a[(1, 1)], camera.a[(1, 2)]);
        let z = a1.cross(&a2);
        // |a1 x a2| = |a1| |a2| sin(angle): refuse rows closer than ~1e-9 rad to parallel.
        if !(z.norm() > 1e-9 * a1.norm() * a2.norm()) {
            return Err(Error::invalid("camera", "expected an affine camera whose 2x3 A has rank 2"));
        }
        let z = z.normalize();
        let x = {
            let h = if z.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
            (h - z * z.dot(&h)).normalize()
        };
        let y = z.cross(&x);
        let r = Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
        // pixel = A R^T P_cam + b, and A R^T z-column = A z = 0.
        let ar = camera.a * r.transpose();
        let m = Matrix2::new(ar[(0, 0)], ar[(0, 1)], ar[(1, 0)], ar[(1, 1)]);
        let m_inv = m.try_inverse().ok_or_else(|| Error::invalid("camera", "expected an affine camera whose 2x3 A has rank 2"))?;
        Ok(AffineRenderCamera { camera, cam_from_world: Rigid3::new(r, Vector3::zeros()), m, m_inv })
    }
}

impl RenderCamera for AffineRenderCamera {
    fn cam_from_world(&self) -> Rigid3 {
        self.cam_from_world
    }

    fn ray_model(&self) -> RayModel {
        RayModel::Parallel
    }

    fn pixel_from_cam(&self, points_cam: &[[f64; 3]], pixels: &mut [[f64; 2]], valid: &mut [bool]) {
        each(points_cam, pixels, valid, |p| {
            let q = self.m * Vector2::new(p[0], p[1]) + self.camera.b;
            Some([q.x, q.y])
        });
    }

    fn ray_from_pixel(&self, pixels: &[[f64; 2]], rays: &mut [[f64; 3]], valid: &mut [bool]) {
        each(pixels, rays, valid, |p| {
            let q = self.m_inv * (Vector2::new(p[0], p[1]) - self.camera.b);
            Some([q.x, q.y, 0.0])
        });
    }
}

/// A pinhole camera without a lens model from intrinsics and pose (a convenience for scenes and
/// camera paths).
pub fn pinhole(intrinsics: Intrinsics, cam_from_world: Rigid3) -> PinholeCamera {
    PinholeCamera::new(intrinsics, crate::distortion::Distortion::None, cam_from_world)
}
