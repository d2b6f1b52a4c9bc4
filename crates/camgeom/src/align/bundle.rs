//! Bundle adjustment: cameras, shared parameters and points refined together over every
//! observation by Levenberg-Marquardt with a robust (Huber) loss, the points eliminated by the
//! Schur complement (each point has 2 degrees of freedom and touches few cameras, so the reduced
//! system is the cameras' and the shared parameters' only).
//!
//! The loss of an observation with residual r (pixels) is Huber's: |r|^2 / 2 within `scale`,
//! `scale (|r| - scale / 2)` beyond, minimised by iteratively reweighted least squares.

use crate::{Error, Result};
use nalgebra::{DMatrix, DVector, Matrix2, Vector2};
use rayon::prelude::*;

/// What [`adjust`] refines: `cameras()` cameras of `CAM` parameters each, `GLOBAL` parameters
/// shared by all, and points of 2 degrees of freedom.
pub(crate) trait Model: Clone + Sync {
    type Point: Clone + Send + Sync;
    /// Parameters per camera (of its local update).
    const CAM: usize;
    /// Parameters shared by all cameras.
    const GLOBAL: usize;

    /// The pixel of `point` in camera `k`, with its derivatives (row-major, 2 rows) by camera
    /// k's update parameters (`jc`, 2 x CAM), the point's (`jp`, 2 x 2) and the shared ones
    /// (`jg`, 2 x GLOBAL); `None` where the point does not project (behind the camera).
    fn project(&self, k: usize, point: &Self::Point, jc: &mut [f64], jp: &mut [f64; 4], jg: &mut [f64]) -> Option<[f64; 2]>;
    /// Apply the update `dc` (CAM values per camera, in camera order, zero for fixed cameras)
    /// and `dg`.
    fn step(&mut self, dc: &[f64], dg: &[f64]);
    /// The point moved by its update.
    fn step_point(&self, p: &Self::Point, d: [f64; 2]) -> Self::Point;
}

/// One point and the cameras that see it (camera index, observed pixel).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Track {
    pub obs: Vec<(usize, [f64; 2])>,
}

/// Options of [`adjust`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BundleOptions {
    /// Huber scale, pixels.
    pub scale: f64,
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the cost by less than this fraction.
    pub cost_tolerance: f64,
}

/// What [`adjust`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BundleReport {
    pub iterations: usize,
    pub initial_cost: f64,
    pub cost: f64,
}

fn huber(r2: f64, scale: f64) -> (f64, f64) {
    let r = r2.sqrt();
    if r <= scale {
        (0.5 * r2, 1.0)
    } else {
        (scale * (r - 0.5 * scale), scale / r)
    }
}

/// The robust cost of every observation, `None` if one does not project.
fn cost<M: Model>(m: &M, points: &[M::Point], tracks: &[Track], scale: f64) -> Option<f64> {
    let (mut jc, mut jp, mut jg) = (vec![0.0; 2 * M::CAM], [0.0; 4], vec![0.0; 2 * M::GLOBAL]);
    let mut c = 0.0;
    for (p, t) in points.iter().zip(tracks) {
        for &(k, x) in &t.obs {
            let y = m.project(k, p, &mut jc, &mut jp, &mut jg)?;
            let (dx, dy) = (y[0] - x[0], y[1] - x[1]);
            c += huber(dx * dx + dy * dy, scale).0;
        }
    }
    Some(c)
}

/// One point's share of the normal equations: its own 2 x 2 block and right-hand side, and its
/// coupling blocks (CAM x 2 per free camera seeing it, then GLOBAL x 2).
struct PointBlocks {
    v: Matrix2<f64>,
    bp: Vector2<f64>,
    /// (offset in the reduced system, rows x 2 block row-major).
    w: Vec<(usize, Vec<f64>)>,
}

/// Refine `model` and `points` so that every observation of `tracks` is predicted, in the
/// robust least-squares sense. `free[k]`: camera k is refined (else held).
pub(crate) fn adjust<M: Model>(
    model: &mut M,
    points: &mut [M::Point],
    tracks: &[Track],
    free: &[bool],
    opts: &BundleOptions,
) -> Result<BundleReport> {
    let (c, g) = (M::CAM, M::GLOBAL);
    // Offsets of the free cameras in the reduced system, the shared parameters last.
    let mut offset = vec![usize::MAX; free.len()];
    let mut n = 0;
    for (k, &f) in free.iter().enumerate() {
        if f {
            offset[k] = n;
            n += c;
        }
    }
    let goff = n;
    n += g;
    let scale = opts.scale;
    let initial_cost =
        cost(model, points, tracks, scale).ok_or_else(|| Error::degenerate("bundle adjustment: a point does not project at the start"))?;
    let mut current = initial_cost;
    let mut lambda = 1e-4;
    let mut iterations = 0;
    while iterations < opts.max_iterations {
        iterations += 1;
        // The normal equations at the current point: linearised per point (in parallel), then
        // summed in track order.
        let blocks: Vec<(PointBlocks, Vec<Linear>)> =
            points.par_iter().zip(tracks).map(|(p, t)| point_blocks(model, p, t, &offset, goff, scale)).collect();
        let mut a = DMatrix::<f64>::zeros(n, n);
        let mut by = DVector::<f64>::zeros(n);
        for (_, lin) in &blocks {
            for l in lin {
                l.add_to(&mut a, &mut by);
            }
        }
        let mut accepted = false;
        for _ in 0..10 {
            // Marquardt's damping: the diagonal scaled by 1 + lambda (a floor for unused entries).
            let mut s = a.clone();
            for d in 0..n {
                s[(d, d)] = a[(d, d)] * (1.0 + lambda) + 1e-12;
            }
            let mut rhs = by.clone();
            let mut vinv = Vec::with_capacity(blocks.len());
            for (pb, _) in &blocks {
                let mut v = pb.v;
                v[(0, 0)] = v[(0, 0)] * (1.0 + lambda) + 1e-12;
                v[(1, 1)] = v[(1, 1)] * (1.0 + lambda) + 1e-12;
                let vi = v.try_inverse().unwrap_or_else(Matrix2::zeros);
                // S -= W V^-1 W^T, rhs -= W V^-1 bp.
                let vb = vi * pb.bp;
                for (oa, wa) in &pb.w {
                    let ra = wa.len() / 2;
                    for r in 0..ra {
                        let wv = [wa[2 * r] * vi[(0, 0)] + wa[2 * r + 1] * vi[(1, 0)], wa[2 * r] * vi[(0, 1)] + wa[2 * r + 1] * vi[(1, 1)]];
                        rhs[oa + r] -= wa[2 * r] * vb[0] + wa[2 * r + 1] * vb[1];
                        for (ob, wb) in &pb.w {
                            for q in 0..wb.len() / 2 {
                                s[(oa + r, ob + q)] -= wv[0] * wb[2 * q] + wv[1] * wb[2 * q + 1];
                            }
                        }
                    }
                }
                vinv.push(vi);
            }
            let Some(chol) = s.clone().cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let dy = chol.solve(&rhs);
            // Back-substitution: dp = V^-1 (bp - W^T dy).
            let new_points: Vec<M::Point> = points
                .par_iter()
                .zip(&blocks)
                .zip(&vinv)
                .map(|((p, (pb, _)), vi)| {
                    let mut r = pb.bp;
                    for (o, w) in &pb.w {
                        for q in 0..w.len() / 2 {
                            r[0] -= w[2 * q] * dy[o + q];
                            r[1] -= w[2 * q + 1] * dy[o + q];
                        }
                    }
                    let d = vi * r;
                    model.step_point(p, [d[0], d[1]])
                })
                .collect();
            let mut dc = vec![0.0; free.len() * c];
            for (k, &o) in offset.iter().enumerate() {
                if o != usize::MAX {
                    dc[k * c..(k + 1) * c].copy_from_slice(&dy.as_slice()[o..o + c]);
                }
            }
            let mut trial = model.clone();
            trial.step(&dc, &dy.as_slice()[goff..goff + g]);
            match cost(&trial, &new_points, tracks, scale) {
                Some(t) if t < current => {
                    let decrease = current - t;
                    *model = trial;
                    points.clone_from_slice(&new_points);
                    current = t;
                    lambda = (lambda / 3.0).max(1e-12);
                    accepted = true;
                    if decrease <= opts.cost_tolerance * (current + decrease) {
                        return Ok(BundleReport { iterations, initial_cost, cost: current });
                    }
                    break;
                }
                _ => lambda *= 10.0,
            }
        }
        if !accepted {
            break;
        }
    }
    Ok(BundleReport { iterations, initial_cost, cost: current })
}

/// One observation linearised: its weighted rows in the reduced system (offset, Jacobian
/// 2 x len row-major), and its residual.
struct Linear {
    wt: f64,
    r: [f64; 2],
    rows: Vec<(usize, Vec<f64>)>,
}

impl Linear {
    /// `a += wt J^T J`, `b -= wt J^T r` over this observation's rows.
    fn add_to(&self, a: &mut DMatrix<f64>, b: &mut DVector<f64>) {
        for (oa, ja) in &self.rows {
            let na = ja.len() / 2;
            for i in 0..na {
                b[oa + i] -= self.wt * (ja[i] * self.r[0] + ja[na + i] * self.r[1]);
                for (ob, jb) in &self.rows {
                    let nb = jb.len() / 2;
                    for j in 0..nb {
                        a[(oa + i, ob + j)] += self.wt * (ja[i] * jb[j] + ja[na + i] * jb[nb + j]);
                    }
                }
            }
        }
    }
}

/// The blocks of one track and its observations linearised (IRLS weights from the current
/// residuals).
fn point_blocks<M: Model>(m: &M, p: &M::Point, t: &Track, offset: &[usize], goff: usize, scale: f64) -> (PointBlocks, Vec<Linear>) {
    let (c, g) = (M::CAM, M::GLOBAL);
    let (mut jc, mut jp, mut jg) = (vec![0.0; 2 * c], [0.0; 4], vec![0.0; 2 * g]);
    let mut v = Matrix2::zeros();
    let mut bp = Vector2::zeros();
    let mut w: Vec<(usize, Vec<f64>)> = Vec::new();
    let mut wg = vec![0.0; 2 * g];
    let mut lin = Vec::with_capacity(t.obs.len());
    for &(k, x) in &t.obs {
        let Some(y) = m.project(k, p, &mut jc, &mut jp, &mut jg) else {
            continue;
        };
        let r = [y[0] - x[0], y[1] - x[1]];
        let (_, wt) = huber(r[0] * r[0] + r[1] * r[1], scale);
        for i in 0..2 {
            for j in 0..2 {
                v[(i, j)] += wt * (jp[i] * jp[j] + jp[2 + i] * jp[2 + j]);
            }
            bp[i] -= wt * (jp[i] * r[0] + jp[2 + i] * r[1]);
        }
        let mut rows = Vec::with_capacity(2);
        if offset[k] != usize::MAX {
            rows.push((offset[k], jc.clone()));
            let mut blk = vec![0.0; 2 * c];
            for i in 0..c {
                for j in 0..2 {
                    blk[2 * i + j] = wt * (jc[i] * jp[j] + jc[c + i] * jp[2 + j]);
                }
            }
            w.push((offset[k], blk));
        }
        if g > 0 {
            rows.push((goff, jg.clone()));
            for i in 0..g {
                for j in 0..2 {
                    wg[2 * i + j] += wt * (jg[i] * jp[j] + jg[g + i] * jp[2 + j]);
                }
            }
        }
        lin.push(Linear { wt, r, rows });
    }
    if g > 0 {
        w.push((goff, wg));
    }
    (PointBlocks { v, bp, w }, lin)
}
