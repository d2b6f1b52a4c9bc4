//! Triangulation of world points from their pixels in two or more calibrated cameras (chapter
//! section 2.2): linear (DLT with Hartley normalisation of each camera's pixels), then refined to
//! minimise the sum of squared reprojection errors (Levenberg-Marquardt on the 3 coordinates of
//! each point). Points behind a camera, and points seen under too small an angle between rays
//! (nearly parallel rays: depth badly determined), are flagged.
//!
//! Cameras are 3x4 matrices (world frame, pixels with (0, 0) the centre of the top-left pixel,
//! any non-zero scale, no distortion: undistort pixels first) with a finite centre.

use crate::camera::kind::{camera_centre, check_finite_camera};
use crate::error::{check_bounded_points, check_finite, check_finite_points, Error, Result};
use nalgebra::{DMatrix, Matrix3, Matrix3x4, Matrix4, RowVector4, Vector3, Vector4};
use rayon::prelude::*;

/// Options of [`triangulate_points`] and [`refine_points`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriangulationOptions {
    /// Refine the linear estimate by minimising reprojection error (default true).
    pub refine: bool,
    /// Points whose largest angle between two cameras' rays is below this (radians) are flagged
    /// as ill-conditioned (default 1 degree, COLMAP's order of magnitude).
    pub min_parallax: f64,
    /// Levenberg-Marquardt iterations per point at most (default 30).
    pub max_iterations: usize,
}

impl Default for TriangulationOptions {
    fn default() -> Self {
        TriangulationOptions { refine: true, min_parallax: 1.0f64.to_radians(), max_iterations: 30 }
    }
}

/// Triangulated points and their quality, one entry per point.
#[derive(Debug, Clone, PartialEq)]
pub struct Triangulation {
    /// World points (NaN where the rays meet only at infinity).
    pub points_world: Vec<[f64; 3]>,
    /// Root mean square over the cameras of the reprojection error, pixels.
    pub reprojection_error: Vec<f64>,
    /// Largest angle between the rays of two cameras through the point, radians.
    pub parallax: Vec<f64>,
    /// The point has positive depth in every camera.
    pub in_front: Vec<bool>,
    /// Finite, in front of every camera, and parallax >= `min_parallax`.
    pub valid: Vec<bool>,
}

/// Checked cameras: (matrix, depth sign, centre) for each.
struct Cameras {
    p: Vec<Matrix3x4<f64>>,
    sign: Vec<f64>,
    centre: Vec<Vector3<f64>>,
}

/// The checks every triangulation shares: at least two views, one pixel array per view, the
/// same count in each, bounded pixels, a valid `min_parallax`. Returns the point count.
pub(super) fn check_views(n_cameras: usize, pixels: &[&[[f64; 2]]], options: &TriangulationOptions) -> Result<usize> {
    if n_cameras < 2 {
        return Err(Error::invalid("cameras", format!("expected at least 2 cameras, got {}", n_cameras)));
    }
    if pixels.len() != n_cameras {
        return Err(Error::invalid("pixels", format!("expected one pixel array per camera ({}), got {}", n_cameras, pixels.len())));
    }
    let n = pixels[0].len();
    if let Some(i) = pixels.iter().position(|p| p.len() != n) {
        return Err(Error::invalid(
            "pixels",
            format!("expected the same number of points in every view, view 0 has {n}, view {i} has {}", pixels[i].len()),
        ));
    }
    for (i, p) in pixels.iter().enumerate() {
        check_bounded_points(&format!("pixels[{i}]"), p)?;
    }
    check_finite("min_parallax", options.min_parallax)?;
    if options.min_parallax < 0.0 {
        return Err(Error::invalid("min_parallax", format!("expected an angle >= 0 in radians, got {}", options.min_parallax)));
    }
    Ok(n)
}

/// Refuses centres equal to rounding: no baseline, no point is determined.
pub(super) fn check_baseline(centres: &[Vector3<f64>]) -> Result<()> {
    let spread = centres.iter().map(|c| (c - centres[0]).norm()).fold(0.0, f64::max);
    let size = centres.iter().map(|c| c.norm()).fold(1.0, f64::max);
    if !(spread > 1e-12 * size) {
        return Err(Error::degenerate("triangulation: all cameras have the same centre (no baseline)"));
    }
    Ok(())
}

fn check_inputs(cameras: &[Matrix3x4<f64>], pixels: &[&[[f64; 2]]], options: &TriangulationOptions) -> Result<(Cameras, usize)> {
    let n = check_views(cameras.len(), pixels, options)?;
    let mut cams = Cameras { p: Vec::new(), sign: Vec::new(), centre: Vec::new() };
    for (i, p) in cameras.iter().enumerate() {
        let sign = check_finite_camera(&format!("cameras[{i}]"), p)?;
        cams.p.push(*p);
        cams.sign.push(sign);
        cams.centre.push(camera_centre(p));
    }
    check_baseline(&cams.centre)?;
    Ok((cams, n))
}

/// Hartley normalisation of one view's pixels: T with centroid at 0 and mean distance sqrt(2).
fn normaliser(pixels: &[[f64; 2]]) -> Matrix3<f64> {
    let n = pixels.len().max(1) as f64;
    let (mx, my) = pixels.iter().fold((0.0, 0.0), |(a, b), p| (a + p[0], b + p[1]));
    let (mx, my) = (mx / n, my / n);
    let mean = pixels.iter().map(|p| (p[0] - mx).hypot(p[1] - my)).sum::<f64>() / n;
    let s = if mean > 0.0 { std::f64::consts::SQRT_2 / mean } else { 1.0 };
    Matrix3::new(s, 0.0, -s * mx, 0.0, s, -s * my, 0.0, 0.0, 1.0)
}

/// Inverse iteration for the eigenvector of the smallest eigenvalue of a symmetric positive
/// semi-definite 4x4 matrix. The DLT's gap between the two smallest eigenvalues is large for
/// points seen under a useful angle, so this settles in 2-3 solves; `None` (then the caller takes
/// the SVD) where it does not settle within 8 or the matrix is exactly singular.
fn smallest_eigenvector(b: &Matrix4<f64>) -> Option<Vector4<f64>> {
    let lu = b.lu();
    let mut x = Vector4::new(0.5, 0.5, 0.5, 0.5);
    for _ in 0..8 {
        let y = lu.solve(&x)?;
        let n = y.norm();
        if !(n.is_finite() && n > 0.0) {
            return None;
        }
        let y = if y.dot(&x) < 0.0 { -y / n } else { y / n };
        // Unit vectors agreeing to 1e-14: converged to the last digits float64 can resolve.
        if (y - x).norm() < 1e-14 {
            return Some(y);
        }
        x = y;
    }
    None
}

/// Homogeneous DLT solution for one point from normalised cameras and pixels: the unit X
/// minimising |A X| (rows u p3 - p1, v p3 - p2 of each view).
fn dlt(pn: &[Matrix3x4<f64>], tn: &[Matrix3<f64>], pixels: &[&[[f64; 2]]], j: usize) -> Vector4<f64> {
    let row = |i: usize, k: usize| -> RowVector4<f64> {
        let q = tn[i] * Vector3::new(pixels[i][j][0], pixels[i][j][1], 1.0);
        let c = if k == 0 { q.x } else { q.y };
        pn[i].row(2) * c - pn[i].row(k)
    };
    let m = pn.len();
    let mut b = Matrix4::zeros();
    for i in 0..m {
        for k in 0..2 {
            let r = row(i, k);
            b += r.transpose() * r;
        }
    }
    if let Some(x) = smallest_eigenvector(&b) {
        return x;
    }
    let mut a = DMatrix::zeros(2 * m, 4);
    for i in 0..m {
        a.set_row(2 * i, &row(i, 0));
        a.set_row(2 * i + 1, &row(i, 1));
    }
    // A matrix that is not finite has no solution: NaN, which the assessment flags invalid.
    let Some(svd) = crate::linalg::svd(a, false, true) else { return Vector4::repeat(f64::NAN) };
    let v_t = svd.v_t.expect("requested");
    let k = svd.singular_values.imin();
    Vector4::new(v_t[(k, 0)], v_t[(k, 1)], v_t[(k, 2)], v_t[(k, 3)])
}

/// Sum of squared reprojection errors, or None if the point is at a camera's principal plane.
fn cost(cams: &Cameras, pixels: &[&[[f64; 2]]], j: usize, x: &Vector3<f64>) -> Option<f64> {
    let xh = Vector4::new(x.x, x.y, x.z, 1.0);
    let mut s = 0.0;
    for (i, p) in cams.p.iter().enumerate() {
        let h = p * xh;
        if h.z == 0.0 {
            return None;
        }
        s += (h.x / h.z - pixels[i][j][0]).powi(2) + (h.y / h.z - pixels[i][j][1]).powi(2);
    }
    Some(s)
}

/// Levenberg-Marquardt on the point's 3 coordinates. Steps that would cross a camera's principal
/// plane are rejected (their cost is undefined), so a point stays on its side of every camera.
// Its own 3x3 stack-allocated loop rather than crate::optim::levenberg_marquardt: it runs once
// per point, and optim's dynamically sized buffers cost ~2x the run time (measured on 200 000
// noisy two-view points, release build: 95-140 ms here, 194-265 ms through optim, same points to
// 6e-9).
fn refine(cams: &Cameras, pixels: &[&[[f64; 2]]], j: usize, x0: Vector3<f64>, max_iterations: usize) -> Vector3<f64> {
    let mut x = x0;
    let Some(mut current) = cost(cams, pixels, j, &x) else { return x };
    let mut lambda = 1e-3;
    for _ in 0..max_iterations {
        if current == 0.0 {
            break;
        }
        let xh = Vector4::new(x.x, x.y, x.z, 1.0);
        let mut jtj = Matrix3::zeros();
        let mut jtr = Vector3::zeros();
        for (i, p) in cams.p.iter().enumerate() {
            let h = p * xh;
            let (u, v) = (h.x / h.z, h.y / h.z);
            let p3 = Vector3::new(p[(2, 0)], p[(2, 1)], p[(2, 2)]);
            let ju = (Vector3::new(p[(0, 0)], p[(0, 1)], p[(0, 2)]) - p3 * u) / h.z;
            let jv = (Vector3::new(p[(1, 0)], p[(1, 1)], p[(1, 2)]) - p3 * v) / h.z;
            let (ru, rv) = (u - pixels[i][j][0], v - pixels[i][j][1]);
            jtj += ju * ju.transpose() + jv * jv.transpose();
            jtr += ju * ru + jv * rv;
        }
        // A candidate on the other side of a camera's plane is refused (the cost is blind to it).
        let here = x;
        let accept = |cand: &Vector3<f64>| {
            let same_side = cams.p.iter().zip(&cams.sign).all(|(p, s)| {
                let a = (p.row(2) * Vector4::new(here.x, here.y, here.z, 1.0))[0] * s;
                let b = (p.row(2) * Vector4::new(cand.x, cand.y, cand.z, 1.0))[0] * s;
                a.signum() == b.signum()
            });
            if same_side {
                cost(cams, pixels, j, cand)
            } else {
                None
            }
        };
        let improved = damped_step(&jtj, &jtr, &mut x, &mut current, &mut lambda, accept);
        if !improved {
            break;
        }
    }
    x
}

/// One Levenberg-Marquardt step on a point's 3 coordinates from the normal equations `jtj`,
/// `jtr`: the damping grows until `cost` accepts a candidate (`None`: refused, e.g. outside a
/// lens's domain or across a camera's plane) no costlier than `current`. Returns whether the
/// point moved by more than rounding; false also once the Gauss-Newton step is already below
/// 1e-12 of the point's size (converged; this also spares the cascade of rejected damped steps
/// that rounding causes at the minimum).
pub(super) fn damped_step(
    jtj: &Matrix3<f64>,
    jtr: &Vector3<f64>,
    x: &mut Vector3<f64>,
    current: &mut f64,
    lambda: &mut f64,
    cost: impl Fn(&Vector3<f64>) -> Option<f64>,
) -> bool {
    if let Some(gn) = jtj.cholesky().map(|c| c.solve(&(-jtr))) {
        if gn.norm() <= 1e-12 * (1.0 + x.norm()) {
            return false;
        }
    }
    while *lambda < 1e10 {
        let mut damped = *jtj;
        for k in 0..3 {
            damped[(k, k)] += *lambda * jtj[(k, k)].max(1e-300);
        }
        let Some(step) = damped.cholesky().map(|c| c.solve(&(-jtr))) else {
            *lambda *= 10.0;
            continue;
        };
        let cand = *x + step;
        match cost(&cand) {
            Some(c) if c <= *current => {
                // A step below 1e-12 of the point's size, or a cost change at rounding level:
                // converged far beyond any pixel noise.
                let tiny = step.norm() <= 1e-12 * (1.0 + x.norm()) || *current - c <= 1e-15 * *current;
                *x = cand;
                *current = c;
                *lambda = (*lambda * 0.1).max(1e-15);
                return !tiny;
            }
            _ => *lambda *= 10.0,
        }
    }
    false
}

/// The largest angle between two cameras' rays through `x`, radians.
fn parallax(cams: &Cameras, x: &Vector3<f64>) -> f64 {
    let mut best = 0.0f64;
    for a in 0..cams.centre.len() {
        for b in a + 1..cams.centre.len() {
            let (ra, rb) = (x - cams.centre[a], x - cams.centre[b]);
            best = best.max(ra.cross(&rb).norm().atan2(ra.dot(&rb)));
        }
    }
    best
}

fn assess(
    cams: &Cameras,
    pixels: &[&[[f64; 2]]],
    j: usize,
    x: Option<Vector3<f64>>,
    options: &TriangulationOptions,
) -> ([f64; 3], f64, f64, bool, bool) {
    let Some(x) = x else {
        return ([f64::NAN; 3], f64::NAN, 0.0, false, false);
    };
    let xh = Vector4::new(x.x, x.y, x.z, 1.0);
    let in_front = cams.p.iter().zip(&cams.sign).all(|(p, s)| s * (p.row(2) * xh)[0] > 0.0);
    let err = cost(cams, pixels, j, &x).map_or(f64::INFINITY, |c| (c / cams.p.len() as f64).sqrt());
    let par = parallax(cams, &x);
    let valid = in_front && par >= options.min_parallax && err.is_finite();
    ([x.x, x.y, x.z], err, par, in_front, valid)
}

/// Parallel over points above this count.
const PARALLEL_MIN_POINTS: usize = 512;

pub(crate) fn collect(n: usize, f: impl Fn(usize) -> ([f64; 3], f64, f64, bool, bool) + Sync) -> Triangulation {
    let rows: Vec<_> = if n >= PARALLEL_MIN_POINTS { (0..n).into_par_iter().map(&f).collect() } else { (0..n).map(&f).collect() };
    let mut t = Triangulation {
        points_world: Vec::with_capacity(n),
        reprojection_error: Vec::with_capacity(n),
        parallax: Vec::with_capacity(n),
        in_front: Vec::with_capacity(n),
        valid: Vec::with_capacity(n),
    };
    for (p, e, a, f, v) in rows {
        t.points_world.push(p);
        t.reprojection_error.push(e);
        t.parallax.push(a);
        t.in_front.push(f);
        t.valid.push(v);
    }
    t
}

/// Triangulate N points seen by M >= 2 cameras: `pixels[i][j]` is point j's pixel in camera i.
/// Linear DLT (each view's pixels Hartley-normalised), then, if `options.refine`, the
/// minimiser of the sum of squared reprojection errors nearest to it. Errors: fewer than two
/// cameras, mismatched counts, non-finite input, a camera without a finite centre, all centres
/// equal (no baseline).
pub fn triangulate_points(cameras: &[Matrix3x4<f64>], pixels: &[&[[f64; 2]]], options: &TriangulationOptions) -> Result<Triangulation> {
    let (cams, n) = check_inputs(cameras, pixels, options)?;
    let tn: Vec<Matrix3<f64>> = pixels.iter().map(|p| normaliser(p)).collect();
    let pn: Vec<Matrix3x4<f64>> = cams
        .p
        .iter()
        .zip(&tn)
        .map(|(p, t)| {
            let q = t * p;
            q / q.norm()
        })
        .collect();
    Ok(collect(n, |j| {
        let h = dlt(&pn, &tn, pixels, j);
        // The homogeneous coordinate negligible against the rest: the rays meet at infinity.
        let x = (h.w.abs() > 1e-14 * h.norm()).then(|| Vector3::new(h.x / h.w, h.y / h.w, h.z / h.w));
        let x = match x {
            Some(x) if options.refine => Some(refine(&cams, pixels, j, x, options.max_iterations)),
            other => other,
        };
        assess(&cams, pixels, j, x, options)
    }))
}

/// Refine given world points (e.g. from another triangulator) by the same reprojection-error
/// minimisation as [`triangulate_points`], and assess them the same way. `options.refine` false
/// only assesses.
pub fn refine_points(
    cameras: &[Matrix3x4<f64>],
    pixels: &[&[[f64; 2]]],
    points_world: &[[f64; 3]],
    options: &TriangulationOptions,
) -> Result<Triangulation> {
    let (cams, n) = check_inputs(cameras, pixels, options)?;
    if points_world.len() != n {
        return Err(Error::invalid("points_world", format!("expected {n} points (one per pixel), got {}", points_world.len())));
    }
    check_finite_points("points_world", points_world)?;
    Ok(collect(n, |j| {
        let x0 = Vector3::from(points_world[j]);
        let x = if options.refine { refine(&cams, pixels, j, x0, options.max_iterations) } else { x0 };
        assess(&cams, pixels, j, Some(x), options)
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{CameraKind, ProjectiveCamera};
    use crate::intrinsics::Intrinsics;
    use crate::pose::Rigid3;
    use crate::rotation::matrix_from_rvec;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn cams() -> Vec<ProjectiveCamera> {
        let k = Intrinsics::new(800.0, 800.0, 320.0, 240.0, 0.0).unwrap();
        [([0.0, 0.1, 0.0], [0.0, 0.0, 5.0]), ([0.05, -0.2, 0.02], [1.0, 0.1, 5.2]), ([-0.1, 0.3, 0.0], [-1.2, 0.0, 4.8])]
            .iter()
            .map(|(r, t)| ProjectiveCamera::from_intrinsics_pose(&k, &Rigid3::new(matrix_from_rvec(r), Vector3::from(*t))))
            .collect()
    }

    fn data(n: usize, seed: u64) -> (Vec<[f64; 3]>, Vec<Vec<[f64; 2]>>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let pts: Vec<[f64; 3]> =
            (0..n).map(|_| [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)]).collect();
        let px = cams().iter().map(|c| c.project(&pts).unwrap().0).collect();
        (pts, px)
    }

    #[test]
    fn exact_data_two_and_three_views() {
        let (pts, px) = data(50, 1);
        let ms: Vec<Matrix3x4<f64>> = cams().iter().map(|c| *c.matrix() * -3.0).collect();
        for m in [2, 3] {
            let views: Vec<&[[f64; 2]]> = px[..m].iter().map(|v| v.as_slice()).collect();
            let t = triangulate_points(&ms[..m], &views, &TriangulationOptions::default()).unwrap();
            for (a, b) in t.points_world.iter().zip(&pts) {
                // 1e-9 world units at ~5 units from the cameras: float64 rounding.
                assert!((Vector3::from(*a) - Vector3::from(*b)).norm() < 1e-9);
            }
            assert!(t.valid.iter().all(|v| *v));
            assert!(t.reprojection_error.iter().all(|e| *e < 1e-9));
        }
    }

    #[test]
    fn noisy_refinement_lowers_reprojection_error() {
        let (_, mut px) = data(200, 2);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for v in px.iter_mut() {
            for p in v.iter_mut() {
                p[0] += rng.random_range(-1.0..1.0);
                p[1] += rng.random_range(-1.0..1.0);
            }
        }
        let ms: Vec<Matrix3x4<f64>> = cams().iter().map(|c| *c.matrix()).collect();
        let views: Vec<&[[f64; 2]]> = px[..2].iter().map(|v| v.as_slice()).collect();
        let lin = triangulate_points(&ms[..2], &views, &TriangulationOptions { refine: false, ..Default::default() }).unwrap();
        let opt = triangulate_points(&ms[..2], &views, &TriangulationOptions::default()).unwrap();
        for (a, b) in lin.reprojection_error.iter().zip(&opt.reprojection_error) {
            assert!(*b <= *a * (1.0 + 1e-12));
        }
        let again = refine_points(&ms[..2], &views, &lin.points_world, &TriangulationOptions::default()).unwrap();
        assert_eq!(again.points_world, opt.points_world);
    }

    #[test]
    fn flags_behind_and_parallel() {
        let cs = cams();
        let ms: Vec<Matrix3x4<f64>> = cs[..2].iter().map(|c| *c.matrix()).collect();
        // Behind both cameras: the pixels of a point mirrored through the camera centres project
        // the same way in homogeneous terms; build one from a point behind camera 0.
        let behind = [[0.0, 0.0, -10.0]];
        let pix: Vec<Vec<[f64; 2]>> = ms
            .iter()
            .map(|m| {
                let h = m * Vector4::new(0.0, 0.0, -10.0, 1.0);
                vec![[h.x / h.z, h.y / h.z]]
            })
            .collect();
        let views: Vec<&[[f64; 2]]> = pix.iter().map(|v| v.as_slice()).collect();
        let t = triangulate_points(&ms, &views, &TriangulationOptions::default()).unwrap();
        assert!((Vector3::from(t.points_world[0]) - Vector3::from(behind[0])).norm() < 1e-9);
        assert!(!t.in_front[0] && !t.valid[0]);
        // Far away along the baseline's normal: rays nearly parallel.
        let far = [[0.0, 0.0, 3000.0]];
        let pix: Vec<Vec<[f64; 2]>> = cs[..2].iter().map(|c| c.project(&far).unwrap().0).collect();
        let views: Vec<&[[f64; 2]]> = pix.iter().map(|v| v.as_slice()).collect();
        let t = triangulate_points(&ms, &views, &TriangulationOptions::default()).unwrap();
        assert!(t.in_front[0] && !t.valid[0] && t.parallax[0] < 1.0f64.to_radians());
    }

    #[test]
    fn degenerate_inputs_are_typed_errors() {
        let cs = cams();
        let m = *cs[0].matrix();
        let (_, px) = data(3, 3);
        let one: Vec<&[[f64; 2]]> = vec![&px[0]];
        assert!(matches!(triangulate_points(&[m], &one, &Default::default()), Err(Error::InvalidArgument { .. })));
        let two: Vec<&[[f64; 2]]> = vec![&px[0], &px[1]];
        assert!(matches!(triangulate_points(&[m, m * 2.0], &two, &Default::default()), Err(Error::Degenerate(_))));
        let short: Vec<&[[f64; 2]]> = vec![&px[0], &px[1][..2]];
        assert!(matches!(triangulate_points(&[m, *cs[1].matrix()], &short, &Default::default()), Err(Error::InvalidArgument { .. })));
        let mut sing = m;
        sing.fixed_view_mut::<1, 3>(2, 0).fill(0.0);
        assert!(matches!(triangulate_points(&[sing, *cs[1].matrix()], &two, &Default::default()), Err(Error::Degenerate(_))));
    }

    proptest::proptest! {
        /// Random points in front of the rig are recovered exactly (1e-9) from exact pixels.
        #[test]
        fn random_points_exact(x in -2.0f64..2.0, y in -2.0f64..2.0, z in -2.0f64..4.0) {
            let cs = cams();
            let ms: Vec<Matrix3x4<f64>> = cs.iter().map(|c| *c.matrix()).collect();
            let px: Vec<Vec<[f64; 2]>> = cs.iter().map(|c| c.project(&[[x, y, z]]).unwrap().0).collect();
            let views: Vec<&[[f64; 2]]> = px[..2].iter().map(|v| v.as_slice()).collect();
            let t = triangulate_points(&ms[..2], &views, &TriangulationOptions::default()).unwrap();
            proptest::prop_assert!((Vector3::from(t.points_world[0]) - Vector3::new(x, y, z)).norm() < 1e-9);
            proptest::prop_assert!(t.in_front[0]);
        }
    }
}
