//! The camera of the crate: a model from [`super::models`] (pixel map + lens), its parameters
//! and a pose `cam_from_world`. Every consumer of a camera (projection, back-projection,
//! calibration, PnP, triangulation, undistortion, camera files) goes through it.
//!
//! Frames: p_cam = R p_world + T (`cam_from_world`), camera frame X right, Y down, Z forward.
//! Pixels: (0, 0) is the centre of the top-left pixel; pixel = (f_x x_d + skew y_d + c_x,
//! f_y y_d + c_y) for the lens-plane point (x_d, y_d) of the camera-frame point.
//!
//! The batch methods dispatch on the lens once and run a loop compiled for it
//! ([`Camera::visit`]), in parallel chunks ([`crate::batch`]).

use super::models::{CameraModel, PixelMap};
use crate::batch::{map_blocks, map_blocks_into, map_blocks_uninit, LANES};
use crate::error::{check_finite, Error, Result};
use crate::image::as_uninit_mut;
use crate::intrinsics::Intrinsics;
use crate::lens::{with_lens, Lens, LensModel};
use crate::pose::Rigid3;
use std::f64::consts::PI;
use std::mem::MaybeUninit;

/// A central camera of any model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    model: CameraModel,
    intrinsics: Intrinsics,
    lens: Lens,
    /// World to camera: p_cam = R p_world + T.
    pub cam_from_world: Rigid3,
}

/// The pixel map and a concrete lens: what the per-point loops run on.
#[derive(Debug, Clone, Copy)]
pub struct Kernel<L: LensModel> {
    pub k: Intrinsics,
    pub lens: L,
}

impl<L: LensModel> Kernel<L> {
    /// Pixel of a camera-frame point, `None` outside the lens's valid domain.
    #[inline(always)]
    pub fn pixel_from_cam(&self, p: &[f64; 3]) -> Option<[f64; 2]> {
        let d = self.lens.project(p)?;
        Some(self.k.pixel_from_normalized(d[0], d[1]))
    }

    /// [`Self::pixel_from_cam`] for a block of up to [`LANES`] points.
    #[inline(always)]
    pub fn pixels_block(&self, p: &[[f64; 3]], out: &mut [Option<[f64; 2]>]) {
        self.lens.project_block(p, out);
        for o in out.iter_mut() {
            *o = o.map(|d| self.k.pixel_from_normalized(d[0], d[1]));
        }
    }

    /// Unit ray (camera frame) of a pixel, `None` where the lens has no inverse there.
    #[inline(always)]
    pub fn ray_from_pixel(&self, px: &[f64; 2]) -> Option<[f64; 3]> {
        self.lens.unproject(self.k.normalized_from_pixel(px[0], px[1]))
    }

    /// [`Self::ray_from_pixel`] for a block of up to [`LANES`] pixels.
    #[inline(always)]
    pub fn rays_block(&self, px: &[[f64; 2]], out: &mut [Option<[f64; 3]>]) {
        let mut d = [[0.0; 2]; LANES];
        let n = px.len().min(LANES);
        for (di, p) in d.iter_mut().zip(px) {
            *di = self.k.normalized_from_pixel(p[0], p[1]);
        }
        self.lens.unproject_block(&d[..n], &mut out[..n]);
    }
}

/// Code generic over the lens, run by [`Camera::visit`] with the camera's concrete lens.
pub trait CameraVisitor {
    type Output;
    fn visit<L: LensModel>(self, kernel: &Kernel<L>) -> Self::Output;
}

/// Rows of R and T as plain arrays, for the inner loops.
#[derive(Clone, Copy)]
pub(crate) struct FlatPose {
    r: [[f64; 3]; 3],
    t: [f64; 3],
}

impl FlatPose {
    pub(crate) fn new(p: &Rigid3) -> Self {
        let m = &p.r;
        FlatPose { r: std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)])), t: [p.t.x, p.t.y, p.t.z] }
    }

    #[inline(always)]
    pub(crate) fn apply(&self, p: &[f64; 3]) -> [f64; 3] {
        let r = &self.r;
        std::array::from_fn(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2] + self.t[i])
    }

    /// R^T v (a camera-frame direction in the world frame).
    #[inline(always)]
    pub(crate) fn rotate_back(&self, v: &[f64; 3]) -> [f64; 3] {
        let r = &self.r;
        std::array::from_fn(|j| r[0][j] * v[0] + r[1][j] * v[1] + r[2][j] * v[2])
    }
}

impl Camera {
    /// A camera of `model` with parameters `params` in the model's order ([`CameraModel::param_names`],
    /// camgeom's pixel convention), pose the identity. Errors name the parameter: wrong count,
    /// non-finite values, non-positive focal lengths or sizes, lens coefficients outside their
    /// domain.
    pub fn new(model: CameraModel, params: &[f64]) -> Result<Self> {
        let names = model.param_names();
        if params.len() != names.len() {
            return Err(Error::invalid(
                "params",
                format!("expected {} parameters ({}) for {}, got {}", names.len(), names.join(", "), model.name(), params.len()),
            ));
        }
        for (n, v) in names.iter().zip(params) {
            check_finite(n, *v)?;
        }
        let map = model.pixel_map();
        let intrinsics = match map {
            PixelMap::F => Intrinsics::new(params[0], params[0], params[1], params[2], 0.0),
            PixelMap::FxFy => Intrinsics::new(params[0], params[1], params[2], params[3], 0.0),
            PixelMap::Size => {
                let (w, h) = (params[0], params[1]);
                if !(w > 0.0 && h > 0.0) {
                    return Err(Error::invalid("w", format!("expected a positive image width and height, got {w} x {h}")));
                }
                Intrinsics::new(w / (2.0 * PI), h / PI, w / 2.0 - 0.5, h / 2.0 - 0.5, 0.0)
            }
        }
        .map_err(|e| match (e, map) {
            (Error::InvalidArgument { expected, .. }, PixelMap::F) => Error::invalid("f", expected),
            (e, _) => e,
        })?;
        Self::from_parts(model, intrinsics, &params[map.len()..])
    }

    /// A camera of `model` from its pixel map (skew allowed: see [`Self::with_skew`]) and the
    /// model's lens coefficients (in the order of [`CameraModel::coefficient_names`]). A one-focal
    /// model needs f_x = f_y; an equirectangular image its fixed pixel map.
    pub fn from_parts(model: CameraModel, intrinsics: Intrinsics, coefficients: &[f64]) -> Result<Self> {
        let names = model.coefficient_names();
        if coefficients.len() != names.len() {
            return Err(Error::invalid(
                "coefficients",
                format!(
                    "expected {} lens coefficients ({}) for {}, got {}",
                    names.len(),
                    names.join(", "),
                    model.name(),
                    coefficients.len()
                ),
            ));
        }
        let k = intrinsics;
        match model.pixel_map() {
            PixelMap::F if k.fx != k.fy => {
                return Err(Error::invalid(
                    "fy",
                    format!("expected f_x = f_y for the one-focal model {}, got {} and {}", model.name(), k.fx, k.fy),
                ))
            }
            PixelMap::Size
                if ((k.cx + 0.5) * 2.0 - 2.0 * PI * k.fx).abs() > 1e-9 * k.cx.abs().max(1.0)
                    || ((k.cy + 0.5) * 2.0 - PI * k.fy).abs() > 1e-9 * k.cy.abs().max(1.0) =>
            {
                return Err(Error::invalid(
                    "intrinsics",
                    "expected the pixel map of a full equirectangular image (f_x = w / 2 pi, f_y = h / pi, centred)",
                ))
            }
            _ => {}
        }
        let kind = model.lens_kind();
        let mut slots = kind.defaults().to_vec();
        for (slot, v) in model.slots().iter().zip(coefficients) {
            slots[*slot] = *v;
        }
        let lens = kind.lens(&slots)?;
        Ok(Camera { model, intrinsics, lens, cam_from_world: Rigid3::identity() })
    }

    /// The same camera with pose `cam_from_world` (taken as given: check a user's R with
    /// [`crate::pose::checked_pose`]).
    pub fn with_pose(mut self, cam_from_world: Rigid3) -> Self {
        self.cam_from_world = cam_from_world;
        self
    }

    /// The same camera with a skewed pixel map (K[0, 1] = `skew` pixels). No COLMAP model has
    /// skew; OpenCV's K and camgeom's files do.
    pub fn with_skew(mut self, skew: f64) -> Result<Self> {
        check_finite("skew", skew)?;
        self.intrinsics.skew = skew;
        Ok(self)
    }

    pub fn model(&self) -> CameraModel {
        self.model
    }

    /// The pixel map f_x, f_y, c_x, c_y, skew.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    pub fn lens(&self) -> &Lens {
        &self.lens
    }

    /// The parameters in the model's order ([`CameraModel::param_names`]).
    pub fn params(&self) -> Vec<f64> {
        let k = &self.intrinsics;
        let mut p = match self.model.pixel_map() {
            PixelMap::F => vec![k.fx, k.cx, k.cy],
            PixelMap::FxFy => vec![k.fx, k.fy, k.cx, k.cy],
            PixelMap::Size => vec![(k.cx + 0.5) * 2.0, (k.cy + 0.5) * 2.0],
        };
        let c = self.lens.coefficients();
        p.extend(self.model.slots().iter().map(|s| c[*s]));
        p
    }

    /// The coefficients of the lens that this model does not list differ from their defaults
    /// never (a camera is made from its model's parameters only), so the lens is a function of
    /// the parameters; this returns the model's coefficients.
    pub fn coefficients(&self) -> Vec<f64> {
        self.params()[self.model.pixel_map().len()..].to_vec()
    }

    /// Run `v` with this camera's concrete lens (one dispatch, then code compiled for the lens).
    pub fn visit<V: CameraVisitor>(&self, v: V) -> V::Output {
        let k = self.intrinsics;
        with_lens!(&self.lens, |l| v.visit(&Kernel { k, lens: *l }))
    }

    /// Pixel of one camera-frame point (dispatching per call; use the batch methods for many).
    pub fn pixel_of(&self, p_cam: &[f64; 3]) -> Option<[f64; 2]> {
        let d = self.lens.project(p_cam)?;
        Some(self.intrinsics.pixel_from_normalized(d[0], d[1]))
    }

    /// Unit ray (camera frame) of one pixel (dispatching per call).
    pub fn ray_of(&self, px: &[f64; 2]) -> Option<[f64; 3]> {
        self.lens.unproject(self.intrinsics.normalized_from_pixel(px[0], px[1]))
    }

    /// Pixels (N, 2) of camera-frame points (N, 3), and a mask: false (pixel NaN) outside the
    /// lens's valid domain (behind a perspective camera, past the fold). A non-finite input row is NaN and false too.
    pub fn pixel_from_cam(&self, points_cam: &[[f64; 3]], arg: &str) -> Result<(Vec<[f64; 2]>, Vec<bool>)> {
        let n = points_cam.len();
        let (mut out, mut ok) = (Vec::with_capacity(n), Vec::with_capacity(n));
        self.pixel_from_cam_uninit(points_cam, &mut out.spare_capacity_mut()[..n], &mut ok.spare_capacity_mut()[..n], arg)?;
        // SAFETY: all n entries of both were written (the buffers have the input's length, so
        // the call cannot fail), and the capacities are n.
        unsafe {
            out.set_len(n);
            ok.set_len(n);
        }
        Ok((out, ok))
    }

    /// [`Self::pixel_from_cam`] into caller buffers of the input's length.
    pub fn pixel_from_cam_into(&self, points_cam: &[[f64; 3]], out: &mut [[f64; 2]], ok: &mut [bool], arg: &str) -> Result<()> {
        // SAFETY: only initialised values are written.
        self.pixel_from_cam_uninit(points_cam, unsafe { as_uninit_mut(out) }, unsafe { as_uninit_mut(ok) }, arg)
    }

    /// [`Self::pixel_from_cam`] into buffers of the input's length that need not be initialised:
    /// every entry is written once.
    pub fn pixel_from_cam_uninit(
        &self,
        points_cam: &[[f64; 3]],
        out: &mut [MaybeUninit<[f64; 2]>],
        ok: &mut [MaybeUninit<bool>],
        arg: &str,
    ) -> Result<()> {
        struct V<'a> {
            pts: &'a [[f64; 3]],
            out: &'a mut [MaybeUninit<[f64; 2]>],
            ok: &'a mut [MaybeUninit<bool>],
            arg: &'a str,
        }
        impl CameraVisitor for V<'_> {
            type Output = Result<()>;
            fn visit<L: LensModel>(self, k: &Kernel<L>) -> Result<()> {
                map_blocks_uninit(self.arg, self.pts, self.out, self.ok, |src, dst| k.pixels_block(src, dst))
            }
        }
        self.visit(V { pts: points_cam, out, ok, arg })
    }

    /// Pixels (N, 2) of world points (N, 3) through `cam_from_world`; mask and errors as
    /// [`Self::pixel_from_cam`].
    pub fn project(&self, points_world: &[[f64; 3]], arg: &str) -> Result<(Vec<[f64; 2]>, Vec<bool>)> {
        struct V<'a> {
            pts: &'a [[f64; 3]],
            pose: FlatPose,
            arg: &'a str,
        }
        impl CameraVisitor for V<'_> {
            type Output = Result<(Vec<[f64; 2]>, Vec<bool>)>;
            fn visit<L: LensModel>(self, k: &Kernel<L>) -> Self::Output {
                let pose = self.pose;
                map_blocks(self.arg, self.pts, |src, dst| {
                    let mut cam = [[0.0; 3]; LANES];
                    for (c, p) in cam.iter_mut().zip(src) {
                        *c = pose.apply(p);
                    }
                    k.pixels_block(&cam[..src.len()], dst)
                })
            }
        }
        self.visit(V { pts: points_world, pose: FlatPose::new(&self.cam_from_world), arg })
    }

    /// Unit rays (N, 3) in the camera frame through pixels (N, 2), and a mask: false (ray NaN)
    /// where the lens has no inverse (outside its image, beyond the fold, an iteration that did
    /// not converge). A non-finite input row is NaN and false too.
    pub fn ray_from_pixel(&self, pixels: &[[f64; 2]], arg: &str) -> Result<(Vec<[f64; 3]>, Vec<bool>)> {
        let mut out = vec![[0.0; 3]; pixels.len()];
        let mut ok = vec![false; pixels.len()];
        self.ray_from_pixel_into(pixels, &mut out, &mut ok, arg)?;
        Ok((out, ok))
    }

    /// [`Self::ray_from_pixel`] into caller buffers of the input's length.
    pub fn ray_from_pixel_into(&self, pixels: &[[f64; 2]], out: &mut [[f64; 3]], ok: &mut [bool], arg: &str) -> Result<()> {
        self.rays_into(pixels, out, ok, arg, None)
    }

    /// Unit rays in the world frame (R^T times the camera-frame rays, starting at
    /// [`Self::center`]); mask and errors as [`Self::ray_from_pixel`].
    pub fn rays_world(&self, pixels: &[[f64; 2]], arg: &str) -> Result<(Vec<[f64; 3]>, Vec<bool>)> {
        let mut out = vec![[0.0; 3]; pixels.len()];
        let mut ok = vec![false; pixels.len()];
        self.rays_into(pixels, &mut out, &mut ok, arg, Some(FlatPose::new(&self.cam_from_world)))?;
        Ok((out, ok))
    }

    fn rays_into(&self, pixels: &[[f64; 2]], out: &mut [[f64; 3]], ok: &mut [bool], arg: &str, world: Option<FlatPose>) -> Result<()> {
        struct V<'a> {
            px: &'a [[f64; 2]],
            out: &'a mut [[f64; 3]],
            ok: &'a mut [bool],
            arg: &'a str,
            world: Option<FlatPose>,
        }
        impl CameraVisitor for V<'_> {
            type Output = Result<()>;
            fn visit<L: LensModel>(self, k: &Kernel<L>) -> Result<()> {
                let world = self.world;
                map_blocks_into(self.arg, self.px, self.out, self.ok, |src, dst| {
                    k.rays_block(src, dst);
                    if let Some(pose) = &world {
                        for d in dst.iter_mut().flatten() {
                            *d = pose.rotate_back(d);
                        }
                    }
                })
            }
        }
        self.visit(V { px: pixels, out, ok, arg, world })
    }

    /// Camera centre in world coordinates, -R^T T.
    pub fn center(&self) -> [f64; 3] {
        let c = self.cam_from_world.origin_of_b_in_a();
        [c.x, c.y, c.z]
    }

    /// Is the model the plain pinhole (projection linear in homogeneous coordinates)?
    pub fn is_pinhole(&self) -> bool {
        matches!(self.lens, Lens::Pinhole(_))
    }

    /// P = K [R | T] (3x4): the camera's projection matrix when [`Self::is_pinhole`]; for other
    /// models the matrix of the pinhole with the same pixel map (the lens left out).
    pub fn projection_matrix(&self) -> nalgebra::Matrix3x4<f64> {
        self.intrinsics.k() * self.cam_from_world.matrix3x4()
    }

    /// The parameters by name: the model's, then the pose (rx, ry, rz rotation vector, tx, ty,
    /// tz), then "skew" if it is not zero.
    pub fn named_parameters(&self) -> Vec<(&'static str, f64)> {
        let mut v: Vec<(&'static str, f64)> = self.model.param_names().into_iter().zip(self.params()).collect();
        v.extend(self.cam_from_world.named_parameters());
        if self.intrinsics.skew != 0.0 {
            v.push(("skew", self.intrinsics.skew));
        }
        v
    }
}

/// The camera behind the shared camera interface of the chapter's camera kinds: kind "camera",
/// the 3x4 matrix only for the pinhole models.
impl super::kind::CameraKind for Camera {
    fn kind(&self) -> &'static str {
        "camera"
    }

    fn project_point(&self, point_world: &[f64; 3]) -> Option<[f64; 2]> {
        self.pixel_of(&self.cam_from_world.apply(point_world))
    }

    fn matrix3x4(&self) -> Option<nalgebra::Matrix3x4<f64>> {
        self.is_pinhole().then(|| self.projection_matrix())
    }

    fn parameters(&self) -> Vec<(&'static str, f64)> {
        self.named_parameters()
    }

    fn project(&self, points_world: &[[f64; 3]]) -> Result<(Vec<[f64; 2]>, Vec<bool>)> {
        Camera::project(self, points_world, "points_world")
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Parameters of a real-looking camera of every model (640 x 480 images, c in the middle).
    pub(crate) fn example(model: CameraModel) -> Camera {
        let coeffs: &[f64] = match model.name() {
            "SIMPLE_RADIAL" => &[-0.12],
            "RADIAL" => &[-0.25, 0.1],
            "OPENCV" => &[-0.254, 0.121, -0.00021, 0.00002],
            "OPENCV5" => &[-0.254, 0.121, -0.00021, 0.00002, -0.01],
            "FULL_OPENCV" => &[-0.28, 0.09, 0.001, -0.0007, -0.02, 0.1, 0.02, -0.01],
            "OPENCV12" => &[-0.2, 0.05, 0.001, -0.002, 0.01, 0.02, -0.01, 0.005, 0.001, -0.0005, 0.0008, 0.0002],
            "OPENCV14" => &[-0.2, 0.05, 0.001, -0.002, 0.01, 0.02, -0.01, 0.005, 0.001, -0.0005, 0.0008, 0.0002, 0.02, -0.015],
            "OPENCV_FISHEYE" => &[-0.013, -0.0034, 0.0021, -0.0005],
            "SIMPLE_RADIAL_FISHEYE" => &[0.02],
            "RADIAL_FISHEYE" => &[0.02, -0.003],
            "THIN_PRISM_FISHEYE" => &[0.05, -0.01, 0.001, -0.002, 0.001, 0.0, 0.0007, -0.0004],
            "RAD_TAN_THIN_PRISM_FISHEYE" => &[0.03, -0.01, 0.002, 0.0, 0.0, 0.0, 0.001, -0.0008, 0.0005, 0.0001, -0.0004, 0.0002],
            "FOV" => &[0.9],
            "SIMPLE_DIVISION" | "DIVISION" => &[-0.3],
            "EUCM" => &[0.6, 1.1],
            "UCM" => &[0.6],
            "DOUBLE_SPHERE" => &[-0.2, 0.59],
            "CHAPTER_RADIAL" => &[0.2, 0.02],
            _ => &[],
        };
        let (f, fy) = if model.lens_kind().wide() { (220.0, 215.0) } else { (500.0, 490.0) };
        let mut p: Vec<f64> = match model.pixel_map() {
            PixelMap::F => vec![f, 319.5, 239.5],
            PixelMap::FxFy => vec![f, fy, 319.5, 239.5],
            PixelMap::Size => vec![2000.0, 1000.0],
        };
        p.extend_from_slice(coeffs);
        Camera::new(model, &p).unwrap()
    }

    #[test]
    fn params_round_trip_and_are_checked() {
        for m in CameraModel::ALL {
            let c = example(*m);
            assert_eq!(Camera::new(*m, &c.params()).unwrap(), c, "{m:?}");
            assert_eq!(c.params().len(), m.num_params());
        }
        assert!(Camera::new(CameraModel::Pinhole, &[500.0, 500.0, 320.0]).is_err());
        let e = Camera::new(CameraModel::SimplePinhole, &[-5.0, 320.0, 240.0]).unwrap_err().to_string();
        assert!(e.starts_with("f:"), "{e}");
        let e = Camera::new(CameraModel::Eucm, &[500.0, 500.0, 320.0, 240.0, 2.0, 1.0]).unwrap_err().to_string();
        assert!(e.starts_with("alpha:"), "{e}");
        let e = Camera::new(CameraModel::OpenCv, &[500.0, 500.0, f64::NAN, 240.0, 0.0, 0.0, 0.0, 0.0]).unwrap_err().to_string();
        assert!(e.starts_with("cx:"), "{e}");
    }

    #[test]
    fn pixels_round_trip_over_the_valid_field() {
        for m in CameraModel::ALL {
            let cam = example(*m);
            // pixels of rays up to 99.5% of the valid field, and a grid over the image
            let top = (cam.lens().max_angle() * 0.995).min(179f64.to_radians());
            let mut rays = Vec::new();
            for i in 0..=60 {
                let t = top * i as f64 / 60.0;
                for a in 0..16 {
                    let phi = a as f64 * std::f64::consts::PI / 8.0 + 0.05;
                    rays.push([t.sin() * phi.cos(), t.sin() * phi.sin(), t.cos()]);
                }
            }
            let (px, ok) = cam.pixel_from_cam(&rays, "rays").unwrap();
            assert!(ok.iter().all(|o| *o), "{m:?}: a ray inside the field does not project");
            let grid: Vec<[f64; 2]> =
                (0..=32).flat_map(|i| (0..=24).map(move |j| [i as f64 * 20.0 - 0.5, j as f64 * 20.0 - 0.5])).collect();
            let all: Vec<[f64; 2]> = px.iter().copied().chain(grid).collect();
            let (back_rays, rok) = cam.ray_from_pixel(&all, "pixels").unwrap();
            let (back, pok) = cam
                .pixel_from_cam(&back_rays.iter().map(|r| if r[0].is_nan() { [0.0, 0.0, 1.0] } else { *r }).collect::<Vec<_>>(), "r")
                .unwrap();
            for i in 0..all.len() {
                if i < px.len() {
                    assert!(rok[i], "{m:?}: pixel {:?} of a valid ray has no ray", all[i]);
                }
                if !rok[i] {
                    continue;
                }
                assert!(pok[i]);
                let e = (back[i][0] - all[i][0]).abs().max((back[i][1] - all[i][1]).abs());
                // the issue's bound: 1e-10 px (COLMAP's own iterative inverse reaches ~1e-8); far
                // outside the image (a perspective lens near 90 degrees puts pixels at ~1e5) a few
                // units in the last place of the coordinate are more than that
                let mag = all[i][0].abs().max(all[i][1].abs());
                assert!(e < 1e-10f64.max(8.0 * f64::EPSILON * mag), "{m:?}: {:?} -> {:?} ({e:e} px)", all[i], back[i]);
                let n = back_rays[i].iter().map(|v| v * v).sum::<f64>().sqrt();
                assert!((n - 1.0).abs() < 1e-15, "{m:?}: rays are unit vectors");
            }
        }
    }

    #[test]
    fn world_projection_uses_the_pose_and_rays_rotate_back() {
        let pose = Rigid3::new(crate::rotation::matrix_from_rvec(&[0.1, -0.2, 0.3]), nalgebra::Vector3::new(0.1, -0.2, 4.0));
        for m in [CameraModel::OpenCv5, CameraModel::OpenCvFisheye, CameraModel::DoubleSphere] {
            let cam = example(m).with_pose(pose);
            let px = [[10.0, 20.0], [320.0, 240.0], [600.0, 450.0]];
            let (rays, ok) = cam.rays_world(&px, "px").unwrap();
            let c = cam.center();
            let pts: Vec<[f64; 3]> = rays.iter().map(|r| [c[0] + 3.0 * r[0], c[1] + 3.0 * r[1], c[2] + 3.0 * r[2]]).collect();
            let (back, ok2) = cam.project(&pts, "p").unwrap();
            for i in 0..3 {
                assert!(ok[i] && ok2[i]);
                // rounding through a rotation and back on pixel values ~1e3
                assert!((back[i][0] - px[i][0]).abs() < 1e-9 && (back[i][1] - px[i][1]).abs() < 1e-9, "{m:?}");
            }
        }
        // a NaN row is NaN and false, its neighbours unaffected
        let (px, ok) = example(CameraModel::Pinhole).project(&[[f64::NAN, 0.0, 1.0], [0.0, 0.0, 1.0]], "points_world").unwrap();
        assert!(px[0][0].is_nan() && px[0][1].is_nan() && !ok[0] && ok[1]);
    }
}
