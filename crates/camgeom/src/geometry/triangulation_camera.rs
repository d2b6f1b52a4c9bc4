//! Triangulation through cameras of any model ([`crate::camera::Camera`]: distortion, fisheye,
//! fields of view past 180 degrees). Each pixel becomes its unit ray through the lens's
//! safeguarded inverse; the linear estimate is the point nearest to all rays (least squares over
//! the squared distances to the lines, valid for rays in any direction, where a 3x4 DLT needs
//! Z > 0); the refinement minimises the sum of squared reprojection errors in pixels through the
//! lens (Levenberg-Marquardt on the point's 3 coordinates, with the lens's Jacobian).
//!
//! Frames: pixels of camera i are in camgeom's convention ((0, 0) = centre of the top-left
//! pixel), the camera's `cam_from_world` maps world points into its frame. A point is "in front"
//! of a camera when it lies inside the lens's valid domain there and on the side of the ray
//! (for a perspective lens: Z > 0).

use super::triangulation::{check_baseline, check_views, collect, damped_step, Triangulation, TriangulationOptions};
use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::lens::{CoeffJacobian, PointJacobian};
use nalgebra::{Matrix3, Vector3};

/// The checked views: each camera's pose as matrices, its centre, and the rays of its pixels.
struct Views<'a> {
    cams: &'a [Camera],
    r: Vec<Matrix3<f64>>,
    t: Vec<Vector3<f64>>,
    centre: Vec<Vector3<f64>>,
    /// World-frame unit rays, `None` where the lens has no inverse at the pixel.
    rays: Vec<Vec<Option<Vector3<f64>>>>,
}

fn checked_views<'a>(cameras: &'a [Camera], pixels: &[&[[f64; 2]]], options: &TriangulationOptions) -> Result<(Views<'a>, usize)> {
    let n = check_views(cameras.len(), pixels, options)?;
    let mut v = Views { cams: cameras, r: vec![], t: vec![], centre: vec![], rays: vec![] };
    for (cam, px) in cameras.iter().zip(pixels) {
        v.r.push(cam.cam_from_world.r);
        v.t.push(cam.cam_from_world.t);
        v.centre.push(Vector3::from(cam.center()));
        let (rays, ok) = cam.rays_world(px, "pixels")?;
        v.rays.push(rays.iter().zip(&ok).map(|(r, ok)| ok.then(|| Vector3::from(*r))).collect());
    }
    check_baseline(&v.centre)?;
    Ok((v, n))
}

/// The point nearest (least squares) to the lines c_i + s w_i; `None` for rays that are all
/// parallel (they meet at infinity) or a pixel without a ray.
fn nearest_to_rays(v: &Views, j: usize) -> Option<Vector3<f64>> {
    let mut a = Matrix3::zeros();
    let mut b = Vector3::zeros();
    for (rays, c) in v.rays.iter().zip(&v.centre) {
        let w = rays[j]?;
        let m = Matrix3::identity() - w * w.transpose();
        a += m;
        b += m * c;
    }
    // Nearly parallel rays: A's smallest eigenvalue ~ sin^2 of the largest angle between them;
    // below 1e-14 (angles below 1e-7 rad) the point is at infinity to float64.
    let e = a.symmetric_eigenvalues();
    if !(e.min() > 1e-14 * e.max()) {
        return None;
    }
    a.cholesky().map(|ch| ch.solve(&b))
}

/// Residuals (pixel - observed) of the point in every view and their Jacobians with respect to
/// the point; `None` outside a lens's valid domain.
fn residuals(v: &Views, pixels: &[&[[f64; 2]]], j: usize, x: &Vector3<f64>, jac: Option<&mut [[[f64; 3]; 2]]>) -> Option<f64> {
    let mut s = 0.0;
    let mut jac = jac;
    for (i, cam) in v.cams.iter().enumerate() {
        let pc = v.r[i] * x + v.t[i];
        let p = [pc.x, pc.y, pc.z];
        let k = cam.intrinsics();
        let d = if let Some(jac) = jac.as_deref_mut() {
            let mut dp: PointJacobian = [[0.0; 3]; 2];
            let mut dc: CoeffJacobian = [[0.0; crate::lens::MAX_COEFFS]; 2];
            let d = cam.lens().project_jacobian(&p, &mut dp, &mut dc)?;
            // pixel = (fx dx + skew dy + cx, fy dy + cy); d pixel / d x = K2 dp R
            let g = |row: usize, c: usize| (0..3).map(|m| dp[row][m] * v.r[i][(m, c)]).sum::<f64>();
            jac[i] = [std::array::from_fn(|c| k.fx * g(0, c) + k.skew * g(1, c)), std::array::from_fn(|c| k.fy * g(1, c))];
            d
        } else {
            cam.lens().project(&p)?
        };
        let px = k.pixel_from_normalized(d[0], d[1]);
        s += (px[0] - pixels[i][j][0]).powi(2) + (px[1] - pixels[i][j][1]).powi(2);
    }
    Some(s)
}

/// Levenberg-Marquardt on the point's 3 coordinates; steps leaving a lens's valid domain are
/// rejected, so the point stays where every camera images it.
fn refine(v: &Views, pixels: &[&[[f64; 2]]], j: usize, x0: Vector3<f64>, max_iterations: usize) -> Vector3<f64> {
    let m = v.cams.len();
    let mut jac = vec![[[0.0; 3]; 2]; m];
    let mut x = x0;
    let Some(mut current) = residuals(v, pixels, j, &x, None) else {
        return x;
    };
    let mut lambda = 1e-3;
    for _ in 0..max_iterations {
        if current == 0.0 {
            break;
        }
        residuals(v, pixels, j, &x, Some(&mut jac));
        let mut jtj = Matrix3::zeros();
        let mut jtr = Vector3::zeros();
        for (i, cam) in v.cams.iter().enumerate() {
            let pc = v.r[i] * x + v.t[i];
            let Some(d) = cam.lens().project(&[pc.x, pc.y, pc.z]) else {
                return x;
            };
            let px = cam.intrinsics().pixel_from_normalized(d[0], d[1]);
            let r = [px[0] - pixels[i][j][0], px[1] - pixels[i][j][1]];
            for (row, ri) in jac[i].iter().zip(r) {
                let g = Vector3::from(*row);
                jtj += g * g.transpose();
                jtr += g * ri;
            }
        }
        let improved = damped_step(&jtj, &jtr, &mut x, &mut current, &mut lambda, |cand| residuals(v, pixels, j, cand, None));
        if !improved {
            break;
        }
    }
    x
}

fn assess(
    v: &Views,
    pixels: &[&[[f64; 2]]],
    j: usize,
    x: Option<Vector3<f64>>,
    options: &TriangulationOptions,
) -> ([f64; 3], f64, f64, bool, bool) {
    let Some(x) = x.filter(|x| x.iter().all(|c| c.is_finite())) else {
        return ([f64::NAN; 3], f64::NAN, 0.0, false, false);
    };
    // in the lens's domain and on the ray's side (not the mirror point behind the centre)
    let in_front = v.cams.iter().enumerate().all(|(i, cam)| {
        let pc = v.r[i] * x + v.t[i];
        let ray_side = v.rays[i][j].is_none_or(|w| w.dot(&(x - v.centre[i])) > 0.0);
        cam.lens().project(&[pc.x, pc.y, pc.z]).is_some() && ray_side
    });
    let err = residuals(v, pixels, j, &x, None).map_or(f64::INFINITY, |c| (c / v.cams.len() as f64).sqrt());
    let mut par = 0.0f64;
    for a in 0..v.centre.len() {
        for b in a + 1..v.centre.len() {
            let (ra, rb) = (x - v.centre[a], x - v.centre[b]);
            par = par.max(ra.cross(&rb).norm().atan2(ra.dot(&rb)));
        }
    }
    let valid = in_front && par >= options.min_parallax && err.is_finite();
    ([x.x, x.y, x.z], err, par, in_front, valid)
}

/// Triangulate N points seen by M >= 2 cameras of any model: `pixels[i][j]` is point j's pixel
/// in camera i (camgeom's pixel convention, distorted as the lens images it). The point nearest
/// to the pixels' rays, then, if `options.refine`, the minimiser of the sum of squared
/// reprojection errors through the lenses nearest to it. Errors: fewer than two cameras,
/// mismatched counts, non-finite pixels, all centres equal (no baseline). A pixel outside its
/// lens's image (no ray) makes its point invalid (NaN).
pub fn triangulate_with_cameras(cameras: &[Camera], pixels: &[&[[f64; 2]]], options: &TriangulationOptions) -> Result<Triangulation> {
    let (v, n) = checked_views(cameras, pixels, options)?;
    Ok(collect(n, |j| {
        let x = nearest_to_rays(&v, j);
        let x = match x {
            Some(x) if options.refine => Some(refine(&v, pixels, j, x, options.max_iterations)),
            other => other,
        };
        assess(&v, pixels, j, x, options)
    }))
}

/// Refine given world points (e.g. from another triangulator) by the reprojection-error
/// minimisation through the lenses of [`triangulate_with_cameras`], and assess them the same way;
/// `options.refine` false only assesses.
pub fn refine_with_cameras(
    cameras: &[Camera],
    pixels: &[&[[f64; 2]]],
    points_world: &[[f64; 3]],
    options: &TriangulationOptions,
) -> Result<Triangulation> {
    let (v, n) = checked_views(cameras, pixels, options)?;
    if points_world.len() != n {
        return Err(Error::invalid("points_world", format!("expected {n} points (one per pixel), got {}", points_world.len())));
    }
    crate::error::check_finite_points("points_world", points_world)?;
    Ok(collect(n, |j| {
        let x0 = Vector3::from(points_world[j]);
        let x = if options.refine { refine(&v, pixels, j, x0, options.max_iterations) } else { x0 };
        assess(&v, pixels, j, Some(x), options)
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::central::tests::example;
    use crate::camera::CameraModel;
    use crate::pose::Rigid3;
    use crate::rotation::matrix_from_rvec;

    fn rig(model: CameraModel) -> Vec<Camera> {
        let poses = [([0.0, 0.0, 0.0], [0.0, 0.0, 0.0]), ([0.0, 0.3, 0.05], [-1.0, 0.1, 0.2]), ([0.1, -0.25, 0.0], [0.8, -0.2, 0.1])];
        poses.iter().map(|(rv, t)| example(model).with_pose(Rigid3::new(matrix_from_rvec(rv), Vector3::from(*t)))).collect()
    }

    #[test]
    fn points_come_back_through_every_lens() {
        for model in CameraModel::ALL {
            let cams = rig(*model);
            // points in front of the rig, within every camera's field
            let truth: Vec<[f64; 3]> = (0..60)
                .map(|i| {
                    let a = i as f64 * 0.7;
                    [0.8 * a.sin(), 0.5 * (1.3 * a).cos(), 4.0 + 1.5 * (0.9 * a).sin()]
                })
                .collect();
            let px: Vec<(Vec<[f64; 2]>, Vec<bool>)> = cams.iter().map(|c| c.project(&truth, "p").unwrap()).collect();
            let seen: Vec<usize> = (0..truth.len()).filter(|j| px.iter().all(|(_, ok)| ok[*j])).collect();
            assert!(seen.len() > 30, "{model:?}");
            let views: Vec<Vec<[f64; 2]>> = px.iter().map(|(p, _)| seen.iter().map(|j| p[*j]).collect()).collect();
            let slices: Vec<&[[f64; 2]]> = views.iter().map(|v| v.as_slice()).collect();
            let t = triangulate_with_cameras(&cams, &slices, &TriangulationOptions::default()).unwrap();
            for (k, j) in seen.iter().enumerate() {
                assert!(t.valid[k], "{model:?} point {j}");
                let e: f64 = (0..3).map(|c| (t.points_world[k][c] - truth[*j][c]).powi(2)).sum::<f64>().sqrt();
                // exact pixels: the lens inverses are exact to ~1e-12, the refinement lands on the
                // zero-residual point; 1e-8 of the 4-unit depth
                assert!(e < 1e-8, "{model:?} point {j}: {e}");
                assert!(t.reprojection_error[k] < 1e-7, "{model:?}");
            }
        }
    }

    #[test]
    fn a_fisheye_point_behind_the_image_plane_is_triangulated() {
        // two OpenCV fisheye cameras looking along +Z; a point 100 degrees off both axes
        let mut cams = rig(CameraModel::OpenCvFisheye);
        cams.truncate(2);
        cams[1] = cams[0].with_pose(Rigid3::new(Matrix3::identity(), Vector3::new(-0.5, 0.0, 0.0)));
        let x = [3.0, 0.2, -0.5];
        let px: Vec<Vec<[f64; 2]>> = cams
            .iter()
            .map(|c| c.project(&[x], "p").unwrap())
            .map(|(p, ok)| {
                assert!(ok[0]);
                p
            })
            .collect();
        let slices: Vec<&[[f64; 2]]> = px.iter().map(|v| v.as_slice()).collect();
        let t = triangulate_with_cameras(&cams, &slices, &TriangulationOptions::default()).unwrap();
        assert!(t.valid[0] && t.in_front[0]);
        let e: f64 = (0..3).map(|c| (t.points_world[0][c] - x[c]).powi(2)).sum::<f64>().sqrt();
        assert!(e < 1e-8, "{e}");
    }

    #[test]
    fn refining_a_perturbed_point_returns_it() {
        let cams = rig(CameraModel::OpenCvFisheye);
        let x = [0.3, -0.2, 4.0];
        let px: Vec<Vec<[f64; 2]>> = cams.iter().map(|c| c.project(&[x], "p").unwrap().0).collect();
        let slices: Vec<&[[f64; 2]]> = px.iter().map(|v| v.as_slice()).collect();
        let start = [[0.35, -0.1, 3.7]];
        let t = refine_with_cameras(&cams, &slices, &start, &TriangulationOptions::default()).unwrap();
        let e: f64 = (0..3).map(|c| (t.points_world[0][c] - x[c]).powi(2)).sum::<f64>().sqrt();
        assert!(e < 1e-8 && t.valid[0], "{e}");
        let opts = TriangulationOptions { refine: false, ..Default::default() };
        let a = refine_with_cameras(&cams, &slices, &start, &opts).unwrap();
        assert_eq!(a.points_world[0], start[0]);
        assert!(a.reprojection_error[0] > 1.0);
        assert!(refine_with_cameras(&cams, &slices, &[], &opts).is_err());
    }

    #[test]
    fn bad_input_is_refused_and_pixels_outside_the_lens_are_invalid() {
        let cams = rig(CameraModel::OpenCv);
        let p: Vec<[f64; 2]> = vec![[320.0, 240.0]];
        assert!(triangulate_with_cameras(&cams[..1], &[&p], &TriangulationOptions::default()).is_err());
        assert!(triangulate_with_cameras(&cams[..2], &[&p], &TriangulationOptions::default()).is_err());
        let same = [cams[0], cams[0]];
        let e = triangulate_with_cameras(&same, &[&p, &p], &TriangulationOptions::default()).unwrap_err();
        assert!(e.to_string().contains("no baseline"));
        let nan = vec![[f64::NAN, 0.0]];
        assert!(triangulate_with_cameras(&cams[..2], &[&p, &nan], &TriangulationOptions::default()).is_err());
        // a pixel far outside a double-sphere lens's image has no ray: the point is NaN, invalid
        let ds = rig(CameraModel::DoubleSphere);
        let far = vec![[1e5, 1e5]];
        let t = triangulate_with_cameras(&ds[..2], &[&p, &far], &TriangulationOptions::default()).unwrap();
        assert!(!t.valid[0] && t.points_world[0][0].is_nan());
    }
}
