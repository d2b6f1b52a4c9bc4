//! Levenberg-Marquardt over shared intrinsics and one pose per view, minimising the sum of squared
//! pixel reprojection errors. The normal equations have an arrow structure (intrinsic block U,
//! one 6x6 block V_i per view, coupling W_i): each step eliminates the poses with the Schur
//! complement S = U - sum W_i V_i^-1 W_i^T, solves the small intrinsic system, then each view's
//! pose independently. The cost per iteration is linear in the number of views.

use super::projection_jacobian::{project_with_jacobian, IntrinsicVector, PoseVector, RotationWithDerivatives, N_INTRINSIC};
use crate::error::{Error, Result};
use nalgebra::{DMatrix, DVector, Matrix6, SMatrix, Vector3, Vector6};
use rayon::prelude::*;

/// One view: world (board) points and their observed pixels, row for row.
#[derive(Clone, Copy)]
pub struct View<'a> {
    pub world: &'a [[f64; 3]],
    pub pixels: &'a [[f64; 2]],
}

/// Which intrinsic parameters move: each free parameter is a direction in the full ten-parameter
/// space (a unit vector, or (1, 1, 0, ...) for fx = fy when the aspect ratio is fixed).
#[derive(Clone, Debug)]
pub struct FreeIntrinsics {
    pub directions: Vec<IntrinsicVector>,
}

impl FreeIntrinsics {
    fn g(&self) -> DMatrix<f64> {
        DMatrix::from_fn(N_INTRINSIC, self.directions.len(), |r, c| self.directions[c][r])
    }
}

/// What one refinement returns: the estimate, its residuals, and the unscaled covariance blocks
/// (J^T J)^-1 of the free parameters (multiply by sigma^2 for a covariance).
pub struct Fit {
    pub intrinsics: IntrinsicVector,
    pub poses: Vec<PoseVector>,
    /// observed - predicted, per view and point (pixels).
    pub residuals: Vec<Vec<[f64; 2]>>,
    pub sse: f64,
    pub iterations: usize,
    /// (J^T J)^-1 restricted to the intrinsics, mapped to the full ten parameters (10x10).
    pub intrinsic_cov: SMatrix<f64, N_INTRINSIC, N_INTRINSIC>,
    /// (J^T J)^-1 restricted to each view's pose.
    pub pose_cov: Vec<Matrix6<f64>>,
    /// Number of free parameters (intrinsic + 6 per view).
    pub n_params: usize,
}

/// Per-view normal-equation blocks over [intrinsics (10) | pose (6)], and the cost.
struct Blocks {
    h: Vec<SMatrix<f64, 16, 16>>,
    g: Vec<SMatrix<f64, 16, 1>>,
    sse: f64,
}

fn pose_parts(p: &PoseVector) -> (RotationWithDerivatives, Vector3<f64>) {
    (RotationWithDerivatives::new(&[p[0], p[1], p[2]]), Vector3::new(p[3], p[4], p[5]))
}

/// One view's normal-equation block J^T J (upper triangle filled, then mirrored), J^T r and SSE.
fn linearise_view(view: &View, a: &IntrinsicVector, pose: &PoseVector) -> Option<(SMatrix<f64, 16, 16>, SMatrix<f64, 16, 1>, f64)> {
    let (rot, t) = pose_parts(pose);
    let mut h = SMatrix::<f64, 16, 16>::zeros();
    let mut g = SMatrix::<f64, 16, 1>::zeros();
    let mut sse = 0.0;
    for (p, obs) in view.world.iter().zip(view.pixels) {
        let (pix, j) = project_with_jacobian(a, &rot, &t, p)?;
        let (r0, r1) = (pix[0] - obs[0], pix[1] - obs[1]);
        sse += r0 * r0 + r1 * r1;
        for c in 0..16 {
            let (j0, j1) = (j[(0, c)], j[(1, c)]);
            g[c] += j0 * r0 + j1 * r1;
            for r in 0..=c {
                h[(r, c)] += j[(0, r)] * j0 + j[(1, r)] * j1;
            }
        }
    }
    for c in 0..16 {
        for r in 0..c {
            h[(c, r)] = h[(r, c)];
        }
    }
    Some((h, g, sse))
}

/// Normal-equation blocks at (a, poses), views in parallel; None if a point falls at or behind
/// a camera.
fn linearise(views: &[View], a: &IntrinsicVector, poses: &[PoseVector]) -> Option<Blocks> {
    let per_view: Option<Vec<_>> = views.par_iter().zip(poses).map(|(v, p)| linearise_view(v, a, p)).collect();
    let per_view = per_view?;
    let sse = per_view.iter().map(|b| b.2).sum();
    let (h, g) = per_view.into_iter().map(|(h, g, _)| (h, g)).unzip();
    Some(Blocks { h, g, sse })
}

fn cost(views: &[View], a: &IntrinsicVector, poses: &[PoseVector]) -> Option<f64> {
    let per_view: Option<Vec<f64>> = views
        .par_iter()
        .zip(poses)
        .map(|(view, pose)| {
            let rot = crate::rotation::matrix_from_rvec(&[pose[0], pose[1], pose[2]]);
            let t = Vector3::new(pose[3], pose[4], pose[5]);
            let mut sse = 0.0;
            for (p, obs) in view.world.iter().zip(view.pixels) {
                let pc = rot * Vector3::new(p[0], p[1], p[2]) + t;
                let pix = super::projection_jacobian::pixel_from_cam(a, &pc)?;
                sse += (pix[0] - obs[0]).powi(2) + (pix[1] - obs[1]).powi(2);
            }
            Some(sse)
        })
        .collect();
    Some(per_view?.iter().sum())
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
    let mut u_full = SMatrix::<f64, N_INTRINSIC, N_INTRINSIC>::zeros();
    let mut g_full = SMatrix::<f64, N_INTRINSIC, 1>::zeros();
    let mut w = Vec::with_capacity(b.h.len());
    let mut v = Vec::with_capacity(b.h.len());
    let mut gb = Vec::with_capacity(b.h.len());
    for (h, g) in b.h.iter().zip(&b.g) {
        u_full += h.fixed_view::<10, 10>(0, 0);
        g_full += g.fixed_view::<10, 1>(0, 0);
        let w_full = h.fixed_view::<10, 6>(0, 10);
        w.push(gm.transpose() * DMatrix::from_fn(10, 6, |r, c| w_full[(r, c)]));
        v.push(h.fixed_view::<6, 6>(10, 10).into_owned());
        gb.push(g.fixed_view::<6, 1>(10, 0).into_owned());
    }
    let u_full = DMatrix::from_fn(10, 10, |r, c| u_full[(r, c)]);
    let g_full = DVector::from_fn(10, |r, _| g_full[r]);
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

/// Options of the refinement.
#[derive(Clone, Copy, Debug)]
pub struct LmOptions {
    pub max_iterations: usize,
}

/// Refine intrinsics `a0` (only along `free`) and every pose from `poses0`. The progress callback
/// gets (iteration, RMS pixel error) after each accepted step and returns false to stop.
pub fn refine(
    views: &[View],
    free: &FreeIntrinsics,
    a0: IntrinsicVector,
    poses0: Vec<PoseVector>,
    opts: LmOptions,
    mut progress: Option<&mut dyn FnMut(usize, f64) -> bool>,
) -> Result<Fit> {
    let gm = free.g();
    let n_obs: usize = views.iter().map(|v| v.world.len()).sum();
    let n_params = free.directions.len() + 6 * views.len();
    if 2 * n_obs <= n_params {
        return Err(Error::not_enough("the refinement (2 residuals per point > parameters)", n_params / 2 + 1, n_obs));
    }
    let (mut a, mut poses) = (a0, poses0);
    let mut blocks = linearise(views, &a, &poses)
        .ok_or_else(|| Error::degenerate("a point lies at or behind the camera at the starting estimate"))?;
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
        let mut a_new = a;
        for (k, dir) in free.directions.iter().enumerate() {
            for i in 0..N_INTRINSIC {
                a_new[i] += dir[i] * da[k];
            }
        }
        let poses_new: Vec<PoseVector> = poses
            .iter()
            .zip(&db)
            .map(|(p, d)| std::array::from_fn(|i| p[i] + d[i]))
            .collect();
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
        let new_cost = cost(views, &a_new, &poses_new);
        let rho = match new_cost {
            Some(c) if pred > 0.0 => (blocks.sse - c) / pred,
            _ => -1.0,
        };
        if rho > 0.0 {
            let old = blocks.sse;
            a = a_new;
            poses = poses_new;
            blocks = linearise(views, &a, &poses).expect("cost was finite at this estimate");
            red = reduce(&blocks, &gm);
            mu *= (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3));
            nu = 2.0;
            if let Some(cb) = progress.as_mut() {
                if !cb(iterations, (blocks.sse / n_obs as f64).sqrt()) {
                    return Err(Error::NotConverged(format!("stopped by the progress callback after {iterations} iterations")));
                }
            }
            // Converged when a full step no longer changes the cost beyond rounding.
            if old - blocks.sse <= 1e-12 * old.max(1e-300) {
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
    let (_, _, s_inv, vinv) = solve(&red, 0.0)
        .ok_or_else(|| Error::degenerate("the normal equations are singular at the solution: the views do not determine every free parameter"))?;
    let cov_full = &gm * &s_inv * gm.transpose();
    let intrinsic_cov = SMatrix::<f64, 10, 10>::from_fn(|r, c| cov_full[(r, c)]);
    // Pose covariance: V^-1 + V^-1 W^T S^-1 W V^-1.
    let pose_cov = vinv
        .iter()
        .zip(&red.w)
        .map(|(vi, w)| {
            let m = DMatrix::from_fn(6, 6, |r, c| vi[(r, c)]);
            let x = w.transpose() * &s_inv * w;
            let full = &m + &m * x * &m;
            Matrix6::from_fn(|r, c| full[(r, c)])
        })
        .collect();
    let residuals = residuals(views, &a, &poses);
    Ok(Fit { intrinsics: a, poses, residuals, sse: blocks.sse, iterations, intrinsic_cov, pose_cov, n_params })
}

/// observed - predicted pixels for every point of every view (NaN where not projectable).
pub fn residuals(views: &[View], a: &IntrinsicVector, poses: &[PoseVector]) -> Vec<Vec<[f64; 2]>> {
    views
        .iter()
        .zip(poses)
        .map(|(view, pose)| {
            let rot = crate::rotation::matrix_from_rvec(&[pose[0], pose[1], pose[2]]);
            let t = Vector3::new(pose[3], pose[4], pose[5]);
            view.world
                .iter()
                .zip(view.pixels)
                .map(|(p, obs)| {
                    let pc = rot * Vector3::new(p[0], p[1], p[2]) + t;
                    match super::projection_jacobian::pixel_from_cam(a, &pc) {
                        Some(pix) => [obs[0] - pix[0], obs[1] - pix[1]],
                        None => [f64::NAN, f64::NAN],
                    }
                })
                .collect()
        })
        .collect()
}
