//! The plane camera (chapter section 4.3, Eq. 28, Question 3): a camera restricted to a world
//! plane is a 3x3 homography `image_from_plane`; two cameras seeing one plane are related by the
//! plane-induced homography; a pixel back-projects to one point of a known plane.
//!
//! # Coordinates on a plane
//! A plane n^T P_w = d (n != 0, any length) gets the frame [`PlaneFrame::from_plane`]:
//! - origin: the plane's point closest to the world origin, d n / |n|^2;
//! - normal n̂ = n / |n|;
//! - e1: the world X axis projected onto the plane and normalised, or the world Y axis projected
//!   if the plane is nearly perpendicular to X (|n̂_x| > 0.9, which keeps the projection longer
//!   than 0.43, so e1 is accurate to rounding);
//! - e2 = n̂ x e1, so (e1, e2, n̂) is right-handed.
//!
//! A point with plane coordinates (a, b) is P_w = origin + a e1 + b e2 (world units). For the
//! plane Z_w = 0 (n = (0, 0, 1), d = 0) this is (a, b) = (X_w, Y_w) and `image_from_plane` is the
//! chapter's Eq. 28, the columns (m1, m2, m4) of M. Planes with n_z = 0 (walls, seen by a camera
//! looking along them) are covered by the same rule.

use crate::camera::kind::check_finite_camera;
use crate::error::{check_finite, check_finite_points, Error, Result};
use crate::simd::Isa;
use nalgebra::{Matrix3, Matrix3x4, Matrix4x3, Vector3};
use std::mem::MaybeUninit;

/// A 2D orthonormal coordinate frame on a world plane (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneFrame {
    /// World point with plane coordinates (0, 0).
    pub origin: Vector3<f64>,
    /// World direction of the plane's first axis (unit).
    pub e1: Vector3<f64>,
    /// World direction of the plane's second axis (unit, orthogonal to e1).
    pub e2: Vector3<f64>,
}

impl PlaneFrame {
    /// The documented frame of the plane n^T P_w = d.
    pub fn from_plane(normal: &Vector3<f64>, d: f64) -> Result<Self> {
        check_finite("d", d)?;
        let len = normal.norm();
        if !len.is_finite() || !(len > 0.0) {
            return Err(Error::invalid("normal", format!("expected a finite non-zero vector, got {:?}", normal.as_slice())));
        }
        let n = normal / len;
        let axis = if n.x.abs() > 0.9 { Vector3::y() } else { Vector3::x() };
        let e1 = (axis - n * n.dot(&axis)).normalize();
        let e2 = n.cross(&e1);
        Ok(PlaneFrame { origin: n * (d / len), e1, e2 })
    }

    /// A frame from an origin and two orthonormal in-plane axes (checked to 1e-9).
    pub fn new(origin: Vector3<f64>, e1: Vector3<f64>, e2: Vector3<f64>) -> Result<Self> {
        if origin.iter().chain(e1.iter()).chain(e2.iter()).any(|v| !v.is_finite()) {
            return Err(Error::invalid("plane frame", "expected finite origin, e1, e2"));
        }
        // 1e-9: orthonormality to what a user typing or computing the axes in float64 reaches.
        if (e1.norm() - 1.0).abs() > 1e-9 || (e2.norm() - 1.0).abs() > 1e-9 || e1.dot(&e2).abs() > 1e-9 {
            return Err(Error::invalid("plane frame", "expected orthonormal axes e1, e2"));
        }
        Ok(PlaneFrame { origin, e1, e2 })
    }

    /// Unit normal e1 x e2.
    pub fn normal(&self) -> Vector3<f64> {
        self.e1.cross(&self.e2)
    }

    /// The 4x3 matrix taking homogeneous plane coordinates (a, b, 1) to homogeneous world points.
    pub fn world_from_plane(&self) -> Matrix4x3<f64> {
        let mut b = Matrix4x3::zeros();
        b.fixed_view_mut::<3, 1>(0, 0).copy_from(&self.e1);
        b.fixed_view_mut::<3, 1>(0, 1).copy_from(&self.e2);
        b.fixed_view_mut::<3, 1>(0, 2).copy_from(&self.origin);
        b[(3, 2)] = 1.0;
        b
    }

    /// World points of plane coordinates (a, b).
    pub fn points_world(&self, plane_points: &[[f64; 2]]) -> Result<Vec<[f64; 3]>> {
        check_finite_points("plane_points", plane_points)?;
        Ok(plane_points
            .iter()
            .map(|q| {
                let p = self.origin + self.e1 * q[0] + self.e2 * q[1];
                [p.x, p.y, p.z]
            })
            .collect())
    }
}

fn check_matrix(arg: &str, p: &Matrix3x4<f64>) -> Result<()> {
    if p.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid(arg, "expected a 3x4 matrix with finite entries"));
    }
    Ok(())
}

/// `image_from_plane` = M B: pixel ~ H (a, b, 1) for plane coordinates (a, b) of `frame`, where M
/// is the camera's 3x4 matrix (perspective or affine, any scale). Eq. 28 for Z_w = 0.
pub fn image_from_plane(camera: &Matrix3x4<f64>, frame: &PlaneFrame) -> Result<Matrix3<f64>> {
    check_matrix("camera", camera)?;
    Ok(camera * frame.world_from_plane())
}

/// Refuse a homography that cannot be inverted: the camera sees the plane edge-on (its centre is
/// on the plane).
fn invertible(arg: &str, h: &Matrix3<f64>) -> Result<Matrix3<f64>> {
    let sv = h.singular_values();
    // Singular values of a 3x3 homography; 1e-12 relative is where its inverse has lost all but
    // ~4 significant digits.
    if !(sv.min() > 1e-12 * sv.max()) {
        return Err(Error::degenerate(format!(
            "{arg} sees the plane edge-on (its centre lies on the plane): image_from_plane is singular"
        )));
    }
    Ok(h.try_inverse().expect("checked non-singular"))
}

/// Scale a homography to H[2, 2] = 1 where that entry is not ~0, else to unit Frobenius norm.
fn normalised(h: Matrix3<f64>) -> Matrix3<f64> {
    let s = if h[(2, 2)].abs() > 1e-12 * h.norm() { h[(2, 2)] } else { h.norm() };
    h / s
}

/// `cam2_from_cam1`: the homography induced by the plane of `frame` between two cameras (3x4
/// matrices, world frame, any scale): pixel_2 ~ H pixel_1 for the image of every plane point.
/// H = image_from_plane_2 (image_from_plane_1)^{-1}, scaled to H[2, 2] = 1 where that entry is
/// not ~0. Degenerate if camera 1 sees the plane edge-on.
pub fn homography_from_plane(camera1: &Matrix3x4<f64>, camera2: &Matrix3x4<f64>, frame: &PlaneFrame) -> Result<Matrix3<f64>> {
    check_matrix("camera1", camera1)?;
    check_matrix("camera2", camera2)?;
    // A 3x4 matrix of rank below 3 (the zero matrix, among others) images the world onto a line
    // or a point: no camera, and its "homography" would come out NaN after normalisation.
    let m = camera2 / camera2.amax().max(f64::MIN_POSITIVE);
    let sv = (m * m.transpose()).singular_values();
    if !(sv.min() > 1e-24 * sv.max()) {
        return Err(Error::degenerate("camera2: the 3x4 matrix has rank below 3 (the zero matrix, for one): not a camera"));
    }
    let h1 = invertible("camera1", &image_from_plane(camera1, frame)?)?;
    let h2 = image_from_plane(camera2, frame)?;
    Ok(normalised(h2 * h1))
}

/// Back-projection of pixels onto the plane of `frame`: the world points (world frame, world
/// units) where each pixel's ray meets the plane, with the pixel-centre convention of the crate.
/// `mask[i]` is false (point NaN) where the ray is parallel to the plane or meets it behind the
/// camera. Degenerate if the camera sees the plane edge-on. The camera is a 3x4 matrix
/// (perspective or affine, any scale).
pub fn backproject_to_plane(camera: &Matrix3x4<f64>, frame: &PlaneFrame, pixels: &[[f64; 2]]) -> Result<(Vec<[f64; 3]>, Vec<bool>)> {
    let n = pixels.len();
    let (mut out, mut ok) = (Vec::with_capacity(n), Vec::with_capacity(n));
    backproject_to_plane_into(camera, frame, pixels, &mut out.spare_capacity_mut()[..n], &mut ok.spare_capacity_mut()[..n])?;
    // SAFETY: `backproject_to_plane_into` wrote all n entries of both (it fails before writing
    // any), and the capacities are n.
    unsafe {
        out.set_len(n);
        ok.set_len(n);
    }
    Ok((out, ok))
}

/// [`backproject_to_plane`] into caller-provided outputs of the pixels' length (for callers that
/// own the memory, e.g. arrays handed to Python; uninitialised memory is fine): every entry of
/// `out` and `ok` is written once, nothing is read.
pub fn backproject_to_plane_into(
    camera: &Matrix3x4<f64>,
    frame: &PlaneFrame,
    pixels: &[[f64; 2]],
    out: &mut [MaybeUninit<[f64; 3]>],
    ok: &mut [MaybeUninit<bool>],
) -> Result<()> {
    let n = pixels.len();
    if out.len() != n || ok.len() != n {
        return Err(Error::invalid(
            "out",
            format!("expected output buffers of {n} rows (those of pixels), got {} and {}", out.len(), ok.len()),
        ));
    }
    let map = PlaneRays::new(camera, frame)?;
    let isa = Isa::best();
    if n <= crate::batch::CHUNK {
        map.run(isa, pixels, out, ok);
    } else {
        use rayon::prelude::*;
        pixels
            .par_chunks(crate::batch::CHUNK)
            .zip(out.par_chunks_mut(crate::batch::CHUNK))
            .zip(ok.par_chunks_mut(crate::batch::CHUNK))
            .for_each(|((s, d), f)| map.run(isa, s, d, f));
    }
    Ok(())
}

/// The per-pixel map of [`backproject_to_plane_into`]: plane_from_image H^-1 and the plane's
/// frame, with the depth sign of a perspective camera.
#[derive(Debug, Clone, Copy)]
struct PlaneRays {
    m: [[f64; 3]; 3],
    o: [f64; 3],
    e1: [f64; 3],
    e2: [f64; 3],
    /// The sign of q_z for points in front, 0 for an affine camera (no "behind").
    sign: f64,
}

impl PlaneRays {
    fn new(camera: &Matrix3x4<f64>, frame: &PlaneFrame) -> Result<Self> {
        check_matrix("camera", camera)?;
        let h = invertible("camera", &image_from_plane(camera, frame)?)?;
        // Affine cameras have no "behind"; perspective ones have a depth sign. The depth of the
        // world point B q / q_z is row_3(P) B q / q_z = (H H^-1 p)_z / q_z = 1 / q_z (p = (u, v, 1)),
        // so the point is in front exactly when sign * q_z > 0: no world-frame product per point.
        let sign = check_finite_camera("camera", camera).unwrap_or(0.0);
        let v = |a: &Vector3<f64>| [a.x, a.y, a.z];
        Ok(PlaneRays {
            m: std::array::from_fn(|i| std::array::from_fn(|j| h[(i, j)])),
            o: v(&frame.origin),
            e1: v(&frame.e1),
            e2: v(&frame.e2),
            sign,
        })
    }

    /// The points of `src` into `dst` and `flags`, with the AVX2 build of the loop where `isa`
    /// says the CPU has it (no fused operations: the same bits either way).
    #[inline]
    fn run(&self, isa: Isa, src: &[[f64; 2]], dst: &mut [MaybeUninit<[f64; 3]>], flags: &mut [MaybeUninit<bool>]) {
        #[cfg(target_arch = "x86_64")]
        if isa == Isa::Avx2 {
            // SAFETY: `isa` is Avx2 only when the CPU has AVX2 and FMA (Isa::best).
            unsafe { self.run_avx2(src, dst, flags) };
            return;
        }
        let _ = isa;
        self.run_body(src, dst, flags);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn run_avx2(&self, src: &[[f64; 2]], dst: &mut [MaybeUninit<[f64; 3]>], flags: &mut [MaybeUninit<bool>]) {
        self.run_body(src, dst, flags);
    }

    /// One branch-free pass (the selects compile to blends): a non-finite pixel makes q
    /// non-finite, which fails the comparisons and comes out NaN and false.
    #[inline(always)]
    fn run_body(&self, src: &[[f64; 2]], dst: &mut [MaybeUninit<[f64; 3]>], flags: &mut [MaybeUninit<bool>]) {
        let (m, o, e1, e2) = (&self.m, self.o, self.e1, self.e2);
        for ((px, d), f) in src.iter().zip(dst.iter_mut()).zip(flags.iter_mut()) {
            let (u, v) = (px[0], px[1]);
            let qx = m[0][0] * u + m[0][1] * v + m[0][2];
            let qy = m[1][0] * u + m[1][1] * v + m[1][2];
            let qz = m[2][0] * u + m[2][1] * v + m[2][2];
            let inv = 1.0 / qz;
            let (a, b) = (qx * inv, qy * inv);
            let p = [e1[0] * a + e2[0] * b + o[0], e1[1] * a + e2[1] * b + o[1], e1[2] * a + e2[2] * b + o[2]];
            // |q_z| tiny against (q_x, q_y): the ray meets the plane at infinity
            let meets = qz.abs() > 1e-14 * (qx.abs() + qy.abs() + qz.abs());
            let front = self.sign == 0.0 || self.sign * qz > 0.0;
            let good = meets & front & p[0].is_finite() & p[1].is_finite() & p[2].is_finite();
            d.write(if good { p } else { [f64::NAN; 3] });
            f.write(good);
        }
    }
}

/// Back-projection of pixels onto the plane of `frame` through a camera of any model
/// (distortion included): each pixel's ray from the camera's own inverse, from its centre, met
/// with the plane. World points (world frame, world units); `mask[i]` false (point NaN) where the
/// pixel has no ray, the ray is parallel to the plane or meets it behind the camera. Degenerate if
/// the camera's centre lies on the plane (every ray meets it there or nowhere).
pub fn backproject_camera_to_plane(
    camera: &crate::camera::Camera,
    frame: &PlaneFrame,
    pixels: &[[f64; 2]],
) -> Result<(Vec<[f64; 3]>, Vec<bool>)> {
    let n = frame.normal();
    let c = Vector3::from(camera.center());
    let dist = n.dot(&(frame.origin - c));
    let scale = frame.origin.norm().max(c.norm()).max(1.0);
    if !(dist.abs() > 1e-12 * scale) {
        return Err(Error::degenerate("camera sees the plane edge-on (its centre lies on the plane)"));
    }
    let (mut rays, ok) = camera.rays_world(pixels, "pixels")?;
    let mut mask = ok;
    for (r, m) in rays.iter_mut().zip(mask.iter_mut()) {
        if !*m {
            continue;
        }
        let d = Vector3::from(*r);
        let den = n.dot(&d);
        // the ray parallel to the plane (to rounding), or meeting it behind the camera
        let s = dist / den;
        if !(den.abs() > 1e-14 && s > 0.0) {
            *r = [f64::NAN; 3];
            *m = false;
            continue;
        }
        let p = c + d * s;
        *r = [p.x, p.y, p.z];
    }
    Ok((rays, mask))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{CameraKind, ProjectiveCamera};
    use crate::intrinsics::Intrinsics;
    use crate::pose::Rigid3;
    use crate::rotation::matrix_from_rvec;
    use nalgebra::Vector4;

    fn look_at(centre: Vector3<f64>, target: Vector3<f64>) -> Rigid3 {
        let z = (target - centre).normalize();
        let x = Vector3::new(0.3, 0.1, 1.0).cross(&z).normalize();
        let y = z.cross(&x);
        let r = Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
        Rigid3::new(r, -(r * centre))
    }

    fn camera(centre: Vector3<f64>, target: Vector3<f64>) -> ProjectiveCamera {
        let k = Intrinsics::new(800.0, 810.0, 320.0, 240.0, 0.0).unwrap();
        ProjectiveCamera::from_intrinsics_pose(&k, &look_at(centre, target))
    }

    #[test]
    fn z0_frame_is_eq28() {
        let f = PlaneFrame::from_plane(&Vector3::new(0.0, 0.0, 2.0), 0.0).unwrap();
        assert_eq!(f.e1, Vector3::x());
        assert_eq!(f.e2, Vector3::y());
        let cam = camera(Vector3::new(1.0, -2.0, -6.0), Vector3::zeros());
        let m = cam.matrix();
        let h = image_from_plane(m, &f).unwrap();
        for (j, col) in [0, 1, 3].into_iter().enumerate() {
            assert_eq!(h.column(j), m.column(col));
        }
    }

    #[test]
    fn frames_are_orthonormal_and_on_the_plane() {
        for n in [Vector3::new(1.0, 0.0, 0.0), Vector3::new(0.0, 3.0, 0.0), Vector3::new(1.0, 1.0, 0.0), Vector3::new(-0.2, 0.5, 0.9)] {
            let f = PlaneFrame::from_plane(&n, 2.5).unwrap();
            let nh = n.normalize();
            assert!((f.e1.norm() - 1.0).abs() < 1e-15 && (f.e2.norm() - 1.0).abs() < 1e-15);
            assert!(f.e1.dot(&nh).abs() < 1e-15 && f.e2.dot(&nh).abs() < 1e-15);
            assert!((n.dot(&f.origin) - 2.5).abs() < 1e-14);
            assert!((f.normal() - nh).norm() < 1e-15);
        }
        assert!(PlaneFrame::from_plane(&Vector3::zeros(), 1.0).is_err());
    }

    #[test]
    fn induced_homography_and_backprojection_on_a_wall() {
        // A wall X_w = 2 (n_z = 0), two cameras looking at it from different places.
        let frame = PlaneFrame::from_plane(&Vector3::new(1.0, 0.0, 0.0), 2.0).unwrap();
        let c1 = camera(Vector3::new(-5.0, 0.5, 0.3), Vector3::new(2.0, 0.0, 0.0));
        let c2 = camera(Vector3::new(-4.0, -2.0, 1.5), Vector3::new(2.0, 0.3, 0.2));
        let plane_pts: Vec<[f64; 2]> = (0..25).map(|i| [(i % 5) as f64 * 0.4 - 0.8, (i / 5) as f64 * 0.3 - 0.6]).collect();
        let world = frame.points_world(&plane_pts).unwrap();
        let (p1, _) = c1.project(&world).unwrap();
        let (p2, _) = c2.project(&world).unwrap();
        let h = homography_from_plane(c1.matrix(), c2.matrix(), &frame).unwrap();
        for (a, b) in p1.iter().zip(&p2) {
            let q = h * Vector3::new(a[0], a[1], 1.0);
            // 1e-9 px: rounding of a 3x3 product and inverse on pixel values ~1e3.
            assert!((q.x / q.z - b[0]).abs() < 1e-9 && (q.y / q.z - b[1]).abs() < 1e-9);
        }
        let (back, mask) = backproject_to_plane(c1.matrix(), &frame, &p1).unwrap();
        for (p, w) in back.iter().zip(&world) {
            assert!((Vector3::from(*p) - Vector3::from(*w)).norm() < 1e-9);
        }
        assert!(mask.iter().all(|m| *m));
    }

    #[test]
    fn behind_and_edge_on() {
        let frame = PlaneFrame::from_plane(&Vector3::z(), 0.0).unwrap();
        let pose = Rigid3::new(matrix_from_rvec(&[0.0, 0.0, 0.0]), Vector3::new(0.0, 0.0, 5.0));
        let k = Intrinsics::new(500.0, 500.0, 100.0, 100.0, 0.0).unwrap();
        let cam = ProjectiveCamera::from_intrinsics_pose(&k, &pose);
        // The camera looks along +Z at the plane Z_w = 0 from Z_w = -5: pixels all hit it in front.
        let (_, mask) = backproject_to_plane(cam.matrix(), &frame, &[[100.0, 100.0], [0.0, 300.0]]).unwrap();
        assert_eq!(mask, vec![true, true]);
        // Camera turned away from the plane: the ray's backward extension meets it, flagged.
        let away = Rigid3::new(matrix_from_rvec(&[std::f64::consts::PI, 0.0, 0.0]), Vector3::new(0.0, 0.0, -5.0));
        let cam_away = ProjectiveCamera::from_intrinsics_pose(&k, &away);
        let (pts, mask) = backproject_to_plane(cam_away.matrix(), &frame, &[[100.0, 100.0]]).unwrap();
        assert_eq!(mask, vec![false]);
        assert!(pts[0][0].is_nan());
        // Camera centre on the plane: edge-on, degenerate.
        let on = Rigid3::new(matrix_from_rvec(&[1.0, 0.0, 0.0]), Vector3::zeros());
        let cam_on = ProjectiveCamera::from_intrinsics_pose(&k, &on);
        assert!(matches!(backproject_to_plane(cam_on.matrix(), &frame, &[[0.0, 0.0]]), Err(Error::Degenerate(_))));
        assert!(matches!(homography_from_plane(cam_on.matrix(), cam.matrix(), &frame), Err(Error::Degenerate(_))));
    }

    #[test]
    fn any_camera_backprojects_onto_a_plane() {
        use crate::camera::{Camera, CameraModel};
        let frame = PlaneFrame::from_plane(&Vector3::new(0.1, -0.2, 1.0), 0.3).unwrap();
        let pose = look_at(Vector3::new(0.5, -0.4, -4.0), frame.origin);
        let plane_pts: Vec<[f64; 2]> = (0..49).map(|i| [(i % 7) as f64 * 0.5 - 1.5, (i / 7) as f64 * 0.5 - 1.5]).collect();
        let world = frame.points_world(&plane_pts).unwrap();
        for cam in [
            Camera::new(CameraModel::OpenCv5, &[800.0, 790.0, 320.0, 240.0, -0.25, 0.1, 0.001, -0.002, 0.0]).unwrap(),
            Camera::new(CameraModel::OpenCvFisheye, &[300.0, 300.0, 320.0, 240.0, -0.01, 0.002, 0.0, 0.0]).unwrap(),
        ] {
            let cam = cam.with_pose(pose);
            let (px, ok) = cam.project(&world, "w").unwrap();
            assert!(ok.iter().all(|o| *o));
            let (back, mask) = backproject_camera_to_plane(&cam, &frame, &px).unwrap();
            for (p, w) in back.iter().zip(&world) {
                // rounding through the lens's inverse and a ray-plane intersection ~4 units away
                assert!((Vector3::from(*p) - Vector3::from(*w)).norm() < 1e-9);
            }
            assert!(mask.iter().all(|m| *m));
        }
    }

    /// The per-point definition the fast path must reproduce: the pixel through H^-1 and the
    /// plane frame to a homogeneous world point, in front where P X has the camera's depth sign.
    fn backproject_reference(camera: &Matrix3x4<f64>, frame: &PlaneFrame, px: [f64; 2]) -> Option<[f64; 3]> {
        let hinv = invertible("camera", &image_from_plane(camera, frame).unwrap()).unwrap();
        let q = hinv * Vector3::new(px[0], px[1], 1.0);
        if !(q.z.abs() > 1e-14 * (q.x.abs() + q.y.abs() + q.z.abs())) {
            return None;
        }
        let x: Vector4<f64> = frame.world_from_plane() * (q / q.z);
        let in_front = check_finite_camera("camera", camera).map_or(true, |s| s * (camera.row(2) * x)[0] > 0.0);
        (in_front && x.iter().all(|v| v.is_finite())).then(|| [x.x, x.y, x.z])
    }

    #[test]
    fn fast_backprojection_equals_the_reference() {
        let frame = PlaneFrame::from_plane(&Vector3::new(0.2, -0.1, 1.0), 0.3).unwrap();
        // looking obliquely at the plane: its horizon crosses the image
        let persp = camera(Vector3::new(0.5, -0.4, -4.0), frame.origin + frame.e1 * 10.0);
        let mut affine = *persp.matrix();
        affine.fixed_view_mut::<1, 3>(2, 0).fill(0.0);
        affine[(2, 3)] = 1.0;
        // pixels over and far beyond the image (the horizon and behind the camera), and non-finite
        let mut px: Vec<[f64; 2]> =
            (0..20_000).map(|i| [((i * 7919) % 4001) as f64 - 1700.0, ((i * 104_729) % 3001) as f64 - 1300.0]).collect();
        px.extend([[f64::NAN, 1.0], [f64::INFINITY, 0.0], [0.0, f64::NEG_INFINITY]]);
        for (m, behind) in [(*persp.matrix(), 100), (affine, 3), (-persp.matrix(), 100)] {
            let (pts, mask) = backproject_to_plane(&m, &frame, &px).unwrap();
            let (mut front, mut back) = (0, 0);
            for ((p, ok), q) in pts.iter().zip(&mask).zip(&px) {
                match backproject_reference(&m, &frame, *q) {
                    Some(r) => {
                        assert!(*ok, "{q:?}");
                        front += 1;
                        // the same products in another order: rounding on values up to ~1e3
                        assert!((Vector3::from(*p) - Vector3::from(r)).norm() <= 1e-12 * (1.0 + Vector3::from(r).norm()), "{q:?}");
                    }
                    None => {
                        assert!(!*ok && p.iter().all(|v| v.is_nan()), "{q:?}");
                        back += 1;
                    }
                }
            }
            // both sides of the horizon are exercised (an affine camera has no behind)
            assert!(front > 1000 && back >= behind, "{front} {back}");
            // and every instruction set gives the same bits
            let map = PlaneRays::new(&m, &frame).unwrap();
            for isa in Isa::available() {
                let (mut out, mut ok) = (vec![MaybeUninit::uninit(); px.len()], vec![MaybeUninit::uninit(); px.len()]);
                map.run(isa, &px, &mut out, &mut ok);
                for ((o, k), (p, f)) in out.iter().zip(&ok).zip(pts.iter().zip(&mask)) {
                    // SAFETY: `run` wrote every entry.
                    let (o, k) = unsafe { (o.assume_init(), k.assume_init()) };
                    assert!(k == *f && o.iter().zip(p).all(|(a, b)| a.to_bits() == b.to_bits()), "{isa:?}");
                }
            }
        }
    }

    proptest::proptest! {
        /// Any plane (any normal, n_z = 0 included) and two cameras looking at it from the same
        /// side: the induced homography maps plane points' pixels to 1e-9 px, back-projection
        /// recovers them to 1e-9.
        #[test]
        fn random_planes(nx in -1.0f64..1.0, ny in -1.0f64..1.0, nz in -1.0f64..1.0, d in -3.0f64..3.0,
                         s1 in -2.0f64..2.0, s2 in -2.0f64..2.0) {
            let n = Vector3::new(nx, ny, nz);
            proptest::prop_assume!(n.norm() > 0.2);
            let nh = n.normalize();
            let frame = PlaneFrame::from_plane(&n, d).unwrap();
            let side = nh.cross(&Vector3::new(0.3, 0.5, 0.8)).normalize();
            let other = nh.cross(&side);
            let c1 = camera(frame.origin + nh * 6.0 + side * s1, frame.origin);
            let c2 = camera(frame.origin + nh * 5.0 + other * s2 - side, frame.origin + side * 0.2);
            let plane_pts: Vec<[f64; 2]> = (0..16).map(|i| [(i % 4) as f64 * 0.5 - 0.75, (i / 4) as f64 * 0.5 - 0.75]).collect();
            let world = frame.points_world(&plane_pts).unwrap();
            let (p1, _) = c1.project(&world).unwrap();
            let (p2, _) = c2.project(&world).unwrap();
            let h = homography_from_plane(c1.matrix(), c2.matrix(), &frame).unwrap();
            for (a, b) in p1.iter().zip(&p2) {
                let q = h * Vector3::new(a[0], a[1], 1.0);
                proptest::prop_assert!((q.x / q.z - b[0]).abs() < 1e-9 && (q.y / q.z - b[1]).abs() < 1e-9);
            }
            let (back, mask) = backproject_to_plane(c1.matrix(), &frame, &p1).unwrap();
            proptest::prop_assert!(mask.iter().all(|m| *m));
            for (p, w) in back.iter().zip(&world) {
                proptest::prop_assert!((Vector3::from(*p) - Vector3::from(*w)).norm() < 1e-9);
            }
        }
    }
}
