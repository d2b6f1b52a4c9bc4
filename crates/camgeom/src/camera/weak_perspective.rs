//! The weak-perspective camera (the chapter's Eq. 2 and Eq. 25): every depth replaced by one
//! reference depth Z̄, the depth of the object's centroid.
//!
//! In the crate's camera frame, with P_c = R P_w + T = (X_c, Y_c, Z_c) and K the intrinsics,
//!   u = f_x X_c / Z̄ + skew Y_c / Z̄ + c_x,   v = f_y Y_c / Z̄ + c_y,
//! i.e. M_wp = K [[r1^T, t_x], [r2^T, t_y], [0, 0, 0, Z̄]] (r_i the rows of R). The chapter writes
//! the same matrix in its own frame (image plane at Z = -f, hence -f_x, -f_y); both give the same
//! pixels. Only Z̄ enters the projection, never t_z.

use super::affine::check_pairs;
use super::kind::CameraKind;
use super::projective::ProjectiveCamera;
use crate::error::{check_finite, check_finite_points, Error, Result};
use crate::intrinsics::Intrinsics;
use crate::pose::Rigid3;
use crate::rotation::matrix_from_rvec;
use nalgebra::{Matrix2, Matrix2x3, Matrix3x4, Matrix6, Vector2, Vector3, Vector6};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeakPerspectiveCamera {
    pub intrinsics: Intrinsics,
    pub cam_from_world: Rigid3,
    /// The reference depth Z̄ (world units, > 0) that replaces every point's depth.
    pub z_bar: f64,
}

/// How far weak perspective is from perspective for given points (same K and pose).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeakPerspectiveDiagnostic {
    /// (Z_max - Z_min) / Z̄ over the points' camera-frame depths: the chapter's rule of thumb
    /// asks for a depth range small against the average depth (say below 1/20).
    pub relative_depth_range: f64,
    /// The largest distance (pixels) between a point's weak-perspective and perspective pixels;
    /// infinite if a point is at or behind the camera, where perspective cannot project it.
    pub max_pixel_difference: f64,
}

impl WeakPerspectiveCamera {
    /// From intrinsics, `cam_from_world` and Z̄ > 0.
    pub fn new(intrinsics: Intrinsics, cam_from_world: Rigid3, z_bar: f64) -> Result<Self> {
        check_finite("z_bar", z_bar)?;
        if z_bar <= 0.0 {
            return Err(Error::invalid("z_bar", format!("expected a positive depth, got {z_bar}")));
        }
        Ok(WeakPerspectiveCamera { intrinsics, cam_from_world, z_bar })
    }

    /// Z̄ = the camera-frame depth of the centroid of `points_world` (Eq. 2's average depth).
    pub fn from_points(intrinsics: Intrinsics, cam_from_world: Rigid3, points_world: &[[f64; 3]]) -> Result<Self> {
        if points_world.is_empty() {
            return Err(Error::not_enough("WeakPerspectiveCamera::from_points", 1, 0));
        }
        check_finite_points("points_world", points_world)?;
        let n = points_world.len() as f64;
        let c = points_world.iter().fold(Vector3::zeros(), |s, p| s + Vector3::from(*p)) / n;
        let z = cam_from_world.apply(&[c.x, c.y, c.z])[2];
        if z <= 0.0 {
            return Err(Error::degenerate(format!("the centroid of the points is at or behind the camera (depth {z})")));
        }
        WeakPerspectiveCamera::new(intrinsics, cam_from_world, z)
    }

    /// The perspective camera K [R | T] this camera approximates.
    pub fn perspective(&self) -> ProjectiveCamera {
        ProjectiveCamera::from_intrinsics_pose(&self.intrinsics, &self.cam_from_world)
    }

    /// Relative depth range and largest pixel difference from perspective, over `points_world`.
    pub fn diagnose(&self, points_world: &[[f64; 3]]) -> Result<WeakPerspectiveDiagnostic> {
        if points_world.is_empty() {
            return Err(Error::not_enough("WeakPerspectiveCamera::diagnose", 1, 0));
        }
        check_finite_points("points_world", points_world)?;
        let persp = self.perspective();
        let (mut zmin, mut zmax, mut dmax) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
        for p in points_world {
            let z = self.cam_from_world.apply(p)[2];
            zmin = zmin.min(z);
            zmax = zmax.max(z);
            let w = self.project_point(p).expect("weak perspective projects every point");
            let d = match persp.project_point(p) {
                Some(q) => (w[0] - q[0]).hypot(w[1] - q[1]),
                None => f64::INFINITY,
            };
            dmax = dmax.max(d);
        }
        Ok(WeakPerspectiveDiagnostic { relative_depth_range: (zmax - zmin) / self.z_bar, max_pixel_difference: dmax })
    }
}

impl CameraKind for WeakPerspectiveCamera {
    fn kind(&self) -> &'static str {
        "weak_perspective"
    }

    fn project_point(&self, p: &[f64; 3]) -> Option<[f64; 2]> {
        let c = self.cam_from_world.apply(p);
        Some(self.intrinsics.pixel_from_normalized(c[0] / self.z_bar, c[1] / self.z_bar))
    }

    fn matrix3x4(&self) -> Option<Matrix3x4<f64>> {
        let mut e = self.cam_from_world.matrix3x4();
        e.fixed_view_mut::<1, 3>(2, 0).fill(0.0);
        e[(2, 3)] = self.z_bar;
        Some(self.intrinsics.k() * e)
    }

    fn parameters(&self) -> Vec<(&'static str, f64)> {
        // Depth enters only through z_bar, so tz is not a parameter of this model.
        let pose = self.cam_from_world.named_parameters();
        self.intrinsics.named_parameters().into_iter().chain(pose[..5].iter().copied()).chain([("z_bar", self.z_bar)]).collect()
    }
}

/// The weak-perspective camera with known intrinsics that best fits >= 4 world-pixel pairs (world
/// points not coplanar): the rotation, t_x, t_y and Z̄ minimising the sum of squared pixel
/// residuals (Gauss-Newton with Levenberg-Marquardt damping, started from the affine
/// least-squares fit projected onto scaled rotations). t_z is set so that Z̄ is the depth of the
/// world points' centroid. Exact on exact data.
///
/// With unknown intrinsics a weak-perspective camera is an affine camera and nothing more: any
/// full-rank 2x3 A factors as K_2x2 [r1; r2] / Z̄ (RQ decomposition), and the principal point is
/// absorbed into b. Use [`super::affine::estimate_affine_camera`] then.
pub fn estimate_weak_perspective_camera(
    intrinsics: &Intrinsics,
    points_world: &[[f64; 3]],
    pixels: &[[f64; 2]],
) -> Result<WeakPerspectiveCamera> {
    let (centroid, _) = check_pairs("estimate_weak_perspective_camera", points_world, pixels)?;
    let k2 = Matrix2::new(intrinsics.fx, intrinsics.skew, 0.0, intrinsics.fy);
    let c = Vector2::new(intrinsics.cx, intrinsics.cy);
    // Centred world points: the model is then x = m R2 (P - centroid) + b with b the normalised
    // image of the centroid, which decouples b from the rotation.
    let pts: Vec<Vector3<f64>> = points_world.iter().map(|p| Vector3::from(*p) - centroid).collect();
    let norm: Vec<[f64; 2]> = pixels.iter().map(|p| intrinsics.normalized_from_pixel(p[0], p[1])).collect();
    let shifted: Vec<[f64; 3]> = pts.iter().map(|p| [p.x, p.y, p.z]).collect();
    let aff = super::affine::estimate_affine_camera(&shifted, &norm)?;
    let svd = crate::linalg::svd(aff.a, true, true)
        .ok_or_else(|| Error::degenerate("estimate_weak_perspective_camera: the affine fit is not finite"))?;
    let (u, vt) = (svd.u.expect("requested"), svd.v_t.expect("requested"));
    let r2: Matrix2x3<f64> = u * vt;
    let r1v = r2.row(0).transpose();
    let r2v = r2.row(1).transpose();
    let mut rot = nalgebra::Matrix3::from_rows(&[r1v.transpose(), r2v.transpose(), r1v.cross(&r2v).transpose()]);
    let mut m = 0.5 * (svd.singular_values[0] + svd.singular_values[1]);
    let mut b = aff.b;

    let cost = |rot: &nalgebra::Matrix3<f64>, m: f64, b: &Vector2<f64>| -> f64 {
        pts.iter()
            .zip(pixels)
            .map(|(p, px)| {
                let q = rot * p;
                let pred = k2 * (m * Vector2::new(q.x, q.y) + b) + c;
                (pred - Vector2::from(*px)).norm_squared()
            })
            .sum()
    };
    // Its own loop rather than crate::optim::levenberg_marquardt: the rotation is updated on the
    // manifold (R <- exp([w]_x) R, the Jacobian taken at w = 0), which optim's additive update of
    // a flat parameter vector cannot express without re-parametrising R around a fixed start.
    let mut current = cost(&rot, m, &b);
    let mut lambda = 1e-3;
    let mut converged = false;
    for _ in 0..100 {
        let mut jtj = Matrix6::<f64>::zeros();
        let mut jtr = Vector6::<f64>::zeros();
        for (p, px) in pts.iter().zip(pixels) {
            let q = rot * p;
            let pred = k2 * (m * Vector2::new(q.x, q.y) + b) + c;
            let r = pred - Vector2::from(*px);
            // d(R p) / dw = -[q]_x for R <- exp([w]_x) R; keep its first two rows.
            let dq = Matrix2x3::new(0.0, q.z, -q.y, -q.z, 0.0, q.x);
            let mut j = nalgebra::Matrix2x6::<f64>::zeros();
            j.fixed_view_mut::<2, 3>(0, 0).copy_from(&(k2 * dq * m));
            j.fixed_view_mut::<2, 1>(0, 3).copy_from(&(k2 * Vector2::new(q.x, q.y)));
            j.fixed_view_mut::<2, 2>(0, 4).copy_from(&k2);
            jtj += j.transpose() * j;
            jtr += j.transpose() * r;
        }
        let mut accepted = false;
        while lambda < 1e12 {
            let mut damped = jtj;
            for i in 0..6 {
                damped[(i, i)] += lambda * jtj[(i, i)].max(1e-12);
            }
            let Some(step) = damped.cholesky().map(|ch| ch.solve(&(-jtr))) else {
                lambda *= 10.0;
                continue;
            };
            let new_rot = matrix_from_rvec(&[step[0], step[1], step[2]]) * rot;
            let (new_m, new_b) = (m + step[3], b + Vector2::new(step[4], step[5]));
            let new_cost = cost(&new_rot, new_m, &new_b);
            if new_cost <= current {
                let small = step.norm() < 1e-14 * (1.0 + m.abs() + b.norm()) || current - new_cost <= 1e-15 * current;
                rot = new_rot;
                m = new_m;
                b = new_b;
                current = new_cost;
                lambda = (lambda * 0.1).max(1e-12);
                accepted = true;
                converged = small || current == 0.0;
                break;
            }
            lambda *= 10.0;
        }
        if !accepted {
            // No decreasing step exists at any damping: the gradient vanishes to rounding.
            converged = true;
        }
        if converged {
            break;
        }
    }
    if !converged {
        return Err(Error::NotConverged("estimate_weak_perspective_camera: 100 Levenberg-Marquardt iterations".into()));
    }
    if m <= 0.0 {
        return Err(Error::degenerate("estimate_weak_perspective_camera: the fitted scale f/Z̄ is not positive"));
    }
    let z_bar = 1.0 / m;
    let r_c = rot * centroid;
    // x = m (R P + T)_{xy} with Z̄ = (R centroid + T)_z, so T_xy = b / m - (R centroid)_xy.
    let t = Vector3::new(b.x * z_bar - r_c.x, b.y * z_bar - r_c.y, z_bar - r_c.z);
    WeakPerspectiveCamera::new(*intrinsics, Rigid3::new(rot, t), z_bar)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn cam() -> WeakPerspectiveCamera {
        let k = Intrinsics::new(900.0, 880.0, 330.0, 250.0, 1.5).unwrap();
        let pose = Rigid3::new(matrix_from_rvec(&[0.3, -0.5, 0.2]), Vector3::new(0.2, -0.3, 20.0));
        WeakPerspectiveCamera::new(k, pose, 20.5).unwrap()
    }

    #[test]
    fn eq25_written_out() {
        let c = cam();
        let (k, r, t) = (c.intrinsics, c.cam_from_world.r, c.cam_from_world.t);
        let p = [0.3, -0.7, 0.4];
        let pw = Vector3::from(p);
        let xc = r.row(0).dot(&pw.transpose()) + t.x;
        let yc = r.row(1).dot(&pw.transpose()) + t.y;
        let u = k.fx * xc / c.z_bar + k.skew * yc / c.z_bar + k.cx;
        let v = k.fy * yc / c.z_bar + k.cy;
        let q = c.project_point(&p).unwrap();
        assert!((q[0] - u).abs() < 1e-12 && (q[1] - v).abs() < 1e-12);
    }

    #[test]
    fn estimation_recovers_exact_camera() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let pts: Vec<[f64; 3]> =
            (0..8).map(|_| [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)]).collect();
        let truth = WeakPerspectiveCamera::from_points(cam().intrinsics, cam().cam_from_world, &pts).unwrap();
        let (px, _) = truth.project(&pts).unwrap();
        let est = estimate_weak_perspective_camera(&truth.intrinsics, &pts, &px).unwrap();
        // 1e-9: relative float64 error of an iterative fit on data of size ~1, amplified by Z̄ = 20.
        assert!((est.cam_from_world.r - truth.cam_from_world.r).abs().max() < 1e-9);
        assert!((est.cam_from_world.t - truth.cam_from_world.t).abs().max() < 1e-8);
        assert!((est.z_bar - truth.z_bar).abs() < 1e-8);
    }

    #[test]
    fn diagnostic_grows_with_depth_range() {
        let c = cam();
        let near = [[0.0, 0.0, 0.0], [0.1, 0.1, 0.1]];
        let far = [[0.0, 0.0, -5.0], [1.0, 1.0, 5.0]];
        let a = c.diagnose(&near).unwrap();
        let b = c.diagnose(&far).unwrap();
        assert!(a.relative_depth_range < b.relative_depth_range);
        assert!(a.max_pixel_difference < b.max_pixel_difference);
        let behind = [[0.0, 0.0, 0.0], [0.0, 0.0, -100.0]];
        let rot_z = c.cam_from_world.r.row(2).transpose();
        let d = c.diagnose(&[behind[0], [-30.0 * rot_z.x, -30.0 * rot_z.y, -30.0 * rot_z.z]]).unwrap();
        assert!(d.max_pixel_difference.is_infinite());
    }

    #[test]
    fn bad_z_bar_is_refused() {
        assert!(WeakPerspectiveCamera::new(cam().intrinsics, cam().cam_from_world, 0.0).is_err());
        assert!(WeakPerspectiveCamera::new(cam().intrinsics, cam().cam_from_world, f64::NAN).is_err());
    }
}
