//! Levenberg-Marquardt over shared intrinsics and one pose per view, minimising the sum of squared
//! pixel reprojection errors. The normal equations have an arrow structure (intrinsic block U,
//! one 6x6 block V_i per view, coupling W_i): each step eliminates the poses with the Schur
//! complement S = U - sum W_i V_i^-1 W_i^T, solves the small intrinsic system, then each view's
//! pose independently. The cost per iteration is linear in the number of views.

use super::camera_jacobian::{project_with_jacobian, Layout, PoseVector, RotationWithDerivatives, MAX_COLUMNS};
use crate::camera::{Camera, CameraVisitor, Kernel};
use crate::error::{Error, Result};
use crate::lens::LensModel;
use crate::optim::LmOptions;
use nalgebra::{DMatrix, DVector, Matrix6, Vector3, Vector6};
use rayon::prelude::*;

/// One view: world (board) points and their observed pixels, row for row.
#[derive(Clone, Copy)]
pub struct View<'a> {
    pub world: &'a [[f64; 3]],
    pub pixels: &'a [[f64; 2]],
}

/// Which intrinsic parameters move: each free parameter is a direction in the full intrinsic
/// space of the layout (a unit vector, or (1, 1, 0, ...) for fx = fy when the aspect ratio is
/// fixed).
#[derive(Clone, Debug)]
pub struct FreeIntrinsics {
    pub directions: Vec<Vec<f64>>,
}

impl FreeIntrinsics {
    fn g(&self, n: usize) -> DMatrix<f64> {
        DMatrix::from_fn(n, self.directions.len(), |r, c| self.directions[c][r])
    }
}

/// What one refinement returns: the estimate, its residuals, and the unscaled covariance blocks
/// (J^T J)^-1 of the free parameters (multiply by sigma^2 for a covariance).
pub struct Fit {
    pub intrinsics: Vec<f64>,
    pub poses: Vec<PoseVector>,
    /// observed - predicted, per view and point (pixels).
    pub residuals: Vec<Vec<[f64; 2]>>,
    pub sse: f64,
    pub iterations: usize,
    /// (J^T J)^-1 restricted to the intrinsics, mapped to the full intrinsic vector (n x n).
    pub intrinsic_cov: DMatrix<f64>,
    /// (J^T J)^-1 restricted to each view's pose.
    pub pose_cov: Vec<Matrix6<f64>>,
    /// Number of free parameters (intrinsic + 6 per view).
    pub n_params: usize,
    /// The intrinsic parameters of a direction the views do not determine (empty when they
    /// determine every one): hold some of them for meaningful values.
    pub undetermined: Vec<&'static str>,
}

/// Per-view normal-equation blocks over [intrinsics (n) | pose (6)], and the cost.
struct Blocks {
    h: Vec<DMatrix<f64>>,
    g: Vec<DVector<f64>>,
    sse: f64,
}

fn pose_parts(p: &PoseVector) -> (RotationWithDerivatives, Vector3<f64>) {
    (RotationWithDerivatives::new(&[p[0], p[1], p[2]]), Vector3::new(p[3], p[4], p[5]))
}

/// One view's normal-equation block J^T J (upper triangle filled, then mirrored), J^T r and SSE.
fn linearise_view<L: LensModel>(
    k: &Kernel<L>,
    layout: &Layout,
    view: &View,
    pose: &PoseVector,
) -> Option<(DMatrix<f64>, DVector<f64>, f64)> {
    let (rot, t) = pose_parts(pose);
    let m = layout.len() + 6;
    let mut h = [[0.0; MAX_COLUMNS]; MAX_COLUMNS];
    let mut g = [0.0; MAX_COLUMNS];
    let mut sse = 0.0;
    let mut j = [[0.0; MAX_COLUMNS]; 2];
    for (p, obs) in view.world.iter().zip(view.pixels) {
        let pix = project_with_jacobian(k, layout, &rot, &t, p, &mut j)?;
        let (r0, r1) = (pix[0] - obs[0], pix[1] - obs[1]);
        sse += r0 * r0 + r1 * r1;
        for c in 0..m {
            let (j0, j1) = (j[0][c], j[1][c]);
            g[c] += j0 * r0 + j1 * r1;
            let hc = &mut h[c];
            for r in c..m {
                hc[r] += j[0][r] * j0 + j[1][r] * j1;
            }
        }
    }
    let hm = DMatrix::from_fn(m, m, |r, c| if r >= c { h[c][r] } else { h[r][c] });
    Some((hm, DVector::from_fn(m, |r, _| g[r]), sse))
}

/// Normal-equation blocks at (camera, poses), views in parallel; None if a point falls outside
/// the lens's valid domain.
fn linearise(cam: &Camera, layout: &Layout, views: &[View], poses: &[PoseVector]) -> Option<Blocks> {
    struct V<'a>(&'a Layout, &'a [View<'a>], &'a [PoseVector]);
    impl CameraVisitor for V<'_> {
        type Output = Option<Vec<(DMatrix<f64>, DVector<f64>, f64)>>;
        fn visit<L: LensModel>(self, k: &Kernel<L>) -> Self::Output {
            self.1.par_iter().zip(self.2).map(|(v, p)| linearise_view(k, self.0, v, p)).collect()
        }
    }
    let per_view = cam.visit(V(layout, views, poses))?;
    let sse = per_view.iter().map(|b| b.2).sum();
    let (h, g) = per_view.into_iter().map(|(h, g, _)| (h, g)).unzip();
    Some(Blocks { h, g, sse })
}

/// observed - predicted pixels of every point of every view (`None` for a point outside the
/// lens's valid domain).
fn view_residuals(cam: &Camera, views: &[View], poses: &[PoseVector]) -> Vec<Vec<Option<[f64; 2]>>> {
    struct V<'a>(&'a [View<'a>], &'a [PoseVector]);
    impl CameraVisitor for V<'_> {
        type Output = Vec<Vec<Option<[f64; 2]>>>;
        fn visit<L: LensModel>(self, k: &Kernel<L>) -> Self::Output {
            self.0
                .par_iter()
                .zip(self.1)
                .map(|(view, pose)| {
                    let rot = crate::rotation::matrix_from_rvec(&[pose[0], pose[1], pose[2]]);
                    let t = Vector3::new(pose[3], pose[4], pose[5]);
                    view.world
                        .iter()
                        .zip(view.pixels)
                        .map(|(p, obs)| {
                            let pc = rot * Vector3::new(p[0], p[1], p[2]) + t;
                            k.pixel_from_cam(&[pc.x, pc.y, pc.z]).map(|q| [obs[0] - q[0], obs[1] - q[1]])
                        })
                        .collect()
                })
                .collect()
        }
    }
    cam.visit(V(views, poses))
}

fn cost(layout: &Layout, a: &[f64], views: &[View], poses: &[PoseVector]) -> Option<f64> {
    let cam = layout.camera(a).ok()?;
    let mut s = 0.0;
    for v in view_residuals(&cam, views, poses) {
        for r in v {
            let r = r?;
            s += r[0] * r[0] + r[1] * r[1];
        }
    }
    Some(s)
}

/// The reduced blocks in the free-parameter space.
struct Reduced {
    u: DMatrix<f64>,
    ga: DVector<f64>,
    w: Vec<DMatrix<f64>>, // p x 6
    v: Vec<Matrix6<f64>>,
    gb: Vec<Vector6<f64>>,
}

fn reduce(b: &Blocks, gm: &DMatrix<f64>) -> Reduced {
    let n = gm.nrows();
    let mut u_full = DMatrix::<f64>::zeros(n, n);
    let mut g_full = DVector::<f64>::zeros(n);
    let mut w = Vec::with_capacity(b.h.len());
    let mut v = Vec::with_capacity(b.h.len());
    let mut gb = Vec::with_capacity(b.h.len());
    for (h, g) in b.h.iter().zip(&b.g) {
        u_full += h.view((0, 0), (n, n));
        g_full += g.rows(0, n);
        w.push(gm.transpose() * h.view((0, n), (n, 6)));
        v.push(Matrix6::from_fn(|r, c| h[(n + r, n + c)]));
        gb.push(Vector6::from_fn(|r, _| g[n + r]));
    }
    Reduced { u: gm.transpose() * u_full * gm, ga: gm.transpose() * g_full, w, v, gb }
}

/// A damped step and the inverses it used: (delta_a, delta_b per view, S^-1, V_i^-1).
type Step = (DVector<f64>, Vec<Vector6<f64>>, DMatrix<f64>, Vec<Matrix6<f64>>);

/// Solve (H + mu D) delta = -g by the Schur complement on the intrinsic block; with mu = 0 the
/// inverses are the blocks of (J^T J)^-1 needed for the covariance.
fn solve(red: &Reduced, mu: f64) -> Option<Step> {
    let p = red.u.nrows();
    let mut s = red.u.clone();
    for i in 0..p {
        s[(i, i)] += mu * red.u[(i, i)].max(1e-12);
    }
    let mut rhs = -red.ga.clone();
    let mut vinv = Vec::with_capacity(red.v.len());
    for ((v, w), gb) in red.v.iter().zip(&red.w).zip(&red.gb) {
        let mut vd = *v;
        for i in 0..6 {
            vd[(i, i)] += mu * v[(i, i)].max(1e-12);
        }
        let vi = vd.cholesky()?.inverse();
        // S -= W V^-1 W^T; rhs -= W V^-1 (-g_b).
        let wv = w * DMatrix::from_fn(6, 6, |r, c| vi[(r, c)]);
        s -= &wv * w.transpose();
        rhs += &wv * DVector::from_fn(6, |r, _| gb[r]);
        vinv.push(vi);
    }
    let s_inv = if p == 0 { DMatrix::zeros(0, 0) } else { s.cholesky()?.inverse() };
    let da = &s_inv * &rhs;
    let db = vinv
        .iter()
        .zip(&red.w)
        .zip(&red.gb)
        .map(|((vi, w), gb)| {
            let wt_da = w.transpose() * &da;
            let rhs_b = -gb - Vector6::from_fn(|r, _| wt_da[r]);
            vi * rhs_b
        })
        .collect();
    Some((da, db, s_inv, vinv))
}

/// Refine intrinsics `a0` (in `layout`'s order, only along `free`) and every pose from `poses0`
/// (held where `fix_poses`). Stops when an accepted step lowers the cost by at most
/// `opts.cost_tolerance` of it or no damped step lowers it at all; `opts.max_iterations` reached
/// first is `NotConverged`. The progress callback gets (iteration, RMS pixel error) after each
/// accepted step and returns false to stop.
#[allow(clippy::too_many_arguments)]
pub fn refine(
    views: &[View],
    layout: &Layout,
    free: &FreeIntrinsics,
    a0: Vec<f64>,
    poses0: Vec<PoseVector>,
    fix_poses: bool,
    opts: &LmOptions,
    mut progress: Option<&mut dyn FnMut(usize, f64) -> bool>,
) -> Result<Fit> {
    let n = layout.len();
    let gm = free.g(n);
    let n_obs: usize = views.iter().map(|v| v.world.len()).sum();
    let n_params = free.directions.len() + if fix_poses { 0 } else { 6 * views.len() };
    if 2 * n_obs <= n_params {
        return Err(Error::not_enough("the refinement (2 residuals per point > parameters)", n_params / 2 + 1, n_obs));
    }
    let (mut a, mut poses) = (a0, poses0);
    let lin = |a: &[f64], poses: &[PoseVector]| -> Option<Blocks> {
        let mut b = linearise(&layout.camera(a).ok()?, layout, views, poses)?;
        if fix_poses {
            // a held pose: no coupling, and a unit block that the steps leave at zero
            for (h, g) in b.h.iter_mut().zip(b.g.iter_mut()) {
                for r in n..n + 6 {
                    for c in 0..n + 6 {
                        h[(r, c)] = 0.0;
                        h[(c, r)] = 0.0;
                    }
                    h[(r, r)] = 1.0;
                    g[r] = 0.0;
                }
            }
        }
        Some(b)
    };
    let mut blocks = lin(&a, &poses).ok_or_else(|| {
        Error::degenerate("a point lies outside the lens's valid domain (behind the camera, past the fold) at the starting estimate")
    })?;
    let mut red = reduce(&blocks, &gm);
    let (mut mu, mut nu) = (1e-3, 2.0);
    let mut converged = false;
    let mut iterations = 0;
    while iterations < opts.max_iterations {
        iterations += 1;
        let Some((da, db, _, _)) = solve(&red, mu) else {
            mu *= nu;
            nu *= 2.0;
            continue;
        };
        let mut a_new = a.clone();
        for (k, dir) in free.directions.iter().enumerate() {
            for i in 0..n {
                a_new[i] += dir[i] * da[k];
            }
        }
        let poses_new: Vec<PoseVector> = poses.iter().zip(&db).map(|(p, d)| std::array::from_fn(|i| p[i] + d[i])).collect();
        // Predicted decrease of SSE/2 for the damped step: (mu delta^T D delta - g^T delta) / 2.
        let mut pred = 0.0;
        for k in 0..da.len() {
            pred += mu * red.u[(k, k)].max(1e-12) * da[k] * da[k] - red.ga[k] * da[k];
        }
        for ((v, gb), d) in red.v.iter().zip(&red.gb).zip(&db) {
            for i in 0..6 {
                pred += mu * v[(i, i)].max(1e-12) * d[i] * d[i] - gb[i] * d[i];
            }
        }
        let new_cost = cost(layout, &a_new, views, &poses_new);
        let rho = match new_cost {
            Some(c) if pred > 0.0 => (blocks.sse - c) / pred,
            _ => -1.0,
        };
        let new_blocks = if rho > 0.0 { lin(&a_new, &poses_new) } else { None };
        if let Some(nb) = new_blocks {
            let old = blocks.sse;
            a = a_new;
            poses = poses_new;
            blocks = nb;
            red = reduce(&blocks, &gm);
            mu *= (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3));
            nu = 2.0;
            if let Some(cb) = progress.as_mut() {
                if !cb(iterations, (blocks.sse / n_obs as f64).sqrt()) {
                    return Err(Error::NotConverged(format!("stopped by the progress callback after {iterations} iterations")));
                }
            }
            // Converged when a full step no longer changes the cost beyond the tolerance.
            if old - blocks.sse <= opts.cost_tolerance * old.max(1e-300) {
                converged = true;
                break;
            }
        } else {
            mu *= nu;
            nu *= 2.0;
            if mu > 1e12 {
                // No step direction lowers the cost any more: a minimum to machine precision.
                converged = true;
                break;
            }
        }
    }
    if !converged {
        return Err(Error::NotConverged(format!(
            "Levenberg-Marquardt still improving after {} iterations (raise max_iterations)",
            opts.max_iterations
        )));
    }
    let (_, _, s_inv, vinv) = solve(&red, 0.0).ok_or_else(|| Error::degenerate(undetermined(&red, free, layout)))?;
    let undetermined = match weakest_direction(&red, free, layout) {
        Ok((e, names)) if e < UNDETERMINED => names,
        _ => Vec::new(),
    };
    let intrinsic_cov = &gm * &s_inv * gm.transpose();
    // Pose covariance: V^-1 + V^-1 W^T S^-1 W V^-1 (zero for held poses).
    let pose_cov = vinv
        .iter()
        .zip(&red.w)
        .map(|(vi, w)| {
            if fix_poses {
                return Matrix6::zeros();
            }
            let m = DMatrix::from_fn(6, 6, |r, c| vi[(r, c)]);
            let x = w.transpose() * &s_inv * w;
            let full = &m + &m * x * &m;
            Matrix6::from_fn(|r, c| full[(r, c)])
        })
        .collect();
    let cam = layout.camera(&a)?;
    let residuals = residuals(&cam, views, &poses);
    Ok(Fit { intrinsics: a, poses, residuals, sse: blocks.sse, iterations, intrinsic_cov, pose_cov, n_params, undetermined })
}

/// observed - predicted pixels for every point of every view (NaN where not projectable).
pub fn residuals(cam: &Camera, views: &[View], poses: &[PoseVector]) -> Vec<Vec<[f64; 2]>> {
    view_residuals(cam, views, poses).into_iter().map(|v| v.into_iter().map(|r| r.unwrap_or([f64::NAN; 2])).collect()).collect()
}

/// Below this smallest eigenvalue of the scaled intrinsic information (see
/// [`weakest_direction`]) a fit does not determine its parameters: their standard deviations
/// are 1e5 times those of independent ones and their values along that direction are noise,
/// though the camera still projects the views' field well (exact synthetic fits of every model
/// stay above 1e-7; a rational lens on Bouguet's 40-degree views falls to 1e-11). The fit is
/// returned with those parameters named in [`Fit::undetermined`].
const UNDETERMINED: f64 = 1e-10;

/// The least determined direction of the intrinsic parameters: the smallest eigenvalue of the
/// intrinsic block's Schur complement S scaled to unit diagonal (so that units do not matter;
/// 1 for independent parameters, 0 for a combination the views do not fix), and the names of
/// the parameters taking part in its eigenvector. `Err` names a view whose own pose is free.
fn weakest_direction(red: &Reduced, free: &FreeIntrinsics, layout: &Layout) -> std::result::Result<(f64, Vec<&'static str>), String> {
    let mut s = red.u.clone();
    for (i, (v, w)) in red.v.iter().zip(&red.w).enumerate() {
        let Some(c) = v.cholesky() else {
            return Err(format!("view {i} does not determine its own pose (too few points, or all on one line)"));
        };
        let vi = c.inverse();
        let wv = w * DMatrix::from_fn(6, 6, |r, c| vi[(r, c)]);
        s -= &wv * w.transpose();
    }
    let p = s.nrows();
    if p == 0 {
        return Ok((1.0, Vec::new()));
    }
    let names = layout.names();
    let name_of = |k: usize| free.directions[k].iter().position(|x| *x != 0.0).map_or("?", |i| names[i]);
    let d: Vec<f64> = (0..p).map(|i| s[(i, i)].max(0.0).sqrt()).collect();
    // A parameter no residual depends on.
    if let Some(k) = d.iter().position(|x| !(*x > 0.0)) {
        return Ok((0.0, vec![name_of(k)]));
    }
    let sn = DMatrix::from_fn(p, p, |r, c| s[(r, c)] / (d[r] * d[c]));
    let eig = sn.symmetric_eigen();
    let k_min = (0..p).min_by(|a, b| eig.eigenvalues[*a].total_cmp(&eig.eigenvalues[*b])).unwrap_or(0);
    let e = eig.eigenvectors.column(k_min);
    let big = e.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let mut part: Vec<(f64, &'static str)> = (0..p).filter(|k| e[*k].abs() >= 0.25 * big).map(|k| (e[k].abs(), name_of(k))).collect();
    part.sort_by(|a, b| b.0.total_cmp(&a.0));
    Ok((eig.eigenvalues[k_min].max(0.0), part.into_iter().map(|x| x.1).collect()))
}

/// Why the fit does not determine its parameters, naming them, with how to hold them.
fn undetermined(red: &Reduced, free: &FreeIntrinsics, layout: &Layout) -> String {
    let head = "the normal equations are singular at the solution";
    match weakest_direction(red, free, layout) {
        Err(why) => format!("{head}: {why}"),
        Ok((_, names)) => format!(
            "{head}: these views do not tell apart {} (with the poses); hold some of them (`fixed`, --fix; \
             --fix-principal-point for cx, cy) or add views that do (boards tilted more, reaching the image corners)",
            names.join(", ")
        ),
    }
}
