//! The homography as a RANSAC [`Estimator`]: 4-point minimal fits with collinearity and
//! orientation checks, forward transfer residuals, DLT local optimisation, geometric refinement.

// Negated comparisons are how this file refuses NaN along with out-of-range values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::{dlt::dlt_normal, minimal::four_point, refine::refine};
use crate::optim::LmOptions;
use crate::ransac::Estimator;
use crate::simd::Isa;
use nalgebra::Matrix3;

/// Smallest |det| of a triple of a Hartley-normalised minimal sample (twice the triangle's area,
/// mean distance to the centroid sqrt(2)): flatter samples give models so ill-conditioned that
/// scoring them is a waste, and are skipped.
const SAMPLE_MIN_DET: f64 = 1e-3;

pub(crate) struct HomographyEstimator<'a> {
    src: &'a [[f64; 2]],
    dst: &'a [[f64; 2]],
    refine_options: LmOptions,
    /// The coordinates again as separate arrays (x_src, y_src, x_dst, y_dst), so that scoring
    /// runs in SIMD lanes.
    soa: [Vec<f64>; 4],
}

impl<'a> HomographyEstimator<'a> {
    pub fn new(src: &'a [[f64; 2]], dst: &'a [[f64; 2]], refine_options: LmOptions) -> Self {
        let soa = [
            src.iter().map(|p| p[0]).collect(),
            src.iter().map(|p| p[1]).collect(),
            dst.iter().map(|p| p[0]).collect(),
            dst.iter().map(|p| p[1]).collect(),
        ];
        HomographyEstimator { src, dst, refine_options, soa }
    }

    /// Flip the sign of `h` so that most of `idx` map with w > 0 (DLT and LM leave it arbitrary,
    /// and [`Estimator::residual_sq`] treats w <= 0 as "behind").
    fn oriented(&self, h: Matrix3<f64>, idx: &[usize]) -> Matrix3<f64> {
        let positive = idx
            .iter()
            .filter(|&&i| {
                let p = self.src[i];
                h[(2, 0)] * p[0] + h[(2, 1)] * p[1] + h[(2, 2)] > 0.0
            })
            .count();
        if 2 * positive >= idx.len() {
            h
        } else {
            -h
        }
    }
}

impl HomographyEstimator<'_> {
    /// [`Estimator::residuals_sq`]'s loop, written so that it vectorises: each lane computes
    /// what [`Estimator::residual_sq`] does, with the same operations in the same order.
    #[inline(always)]
    fn residuals_sq_in_lanes(&self, h: &Matrix3<f64>, start: usize, out: &mut [f64]) {
        let end = start + out.len();
        let [xs, ys, us, vs] = &self.soa;
        let (xs, ys, us, vs) = (&xs[start..end], &ys[start..end], &us[start..end], &vs[start..end]);
        let [h00, h10, h20, h01, h11, h21, h02, h12, h22] = h.as_slice().try_into().expect("3x3");
        for k in 0..out.len() {
            let (x, y) = (xs[k], ys[k]);
            let w = h20 * x + h21 * y + h22;
            let iw = 1.0 / w;
            let dx = (h00 * x + h01 * y + h02) * iw - us[k];
            let dy = (h10 * x + h11 * y + h12) * iw - vs[k];
            let r2 = dx * dx + dy * dy;
            // Same as residual_sq, written branch-free (a select) so that it vectorises.
            out[k] = if w > 0.0 { r2 } else { f64::INFINITY };
        }
    }

    /// The same loop in 4 lanes instead of the baseline's 2 (no fused operations: the same
    /// bits; the divisions are a fifth of a robust fit).
    ///
    /// # Safety
    /// The CPU has AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn residuals_sq_avx2(&self, h: &Matrix3<f64>, start: usize, out: &mut [f64]) {
        self.residuals_sq_in_lanes(h, start, out)
    }
}

impl Estimator for HomographyEstimator<'_> {
    type Model = Matrix3<f64>;
    const SAMPLE_SIZE: usize = 4;

    fn num_data(&self) -> usize {
        self.src.len()
    }

    fn fit_minimal(&self, sample: &[usize], models: &mut Vec<Matrix3<f64>>) {
        let s = [self.src[sample[0]], self.src[sample[1]], self.src[sample[2]], self.src[sample[3]]];
        let d = [self.dst[sample[0]], self.dst[sample[1]], self.dst[sample[2]], self.dst[sample[3]]];
        if let Ok(h) = four_point(&s, &d, SAMPLE_MIN_DET, true) {
            models.push(h);
        }
    }

    /// Squared forward transfer error ||dst_i - proj(H src_i)||^2 in destination pixels^2;
    /// infinite for a source point on or behind the line H maps to infinity.
    #[inline]
    fn residual_sq(&self, h: &Matrix3<f64>, i: usize) -> f64 {
        let [x, y] = self.src[i];
        let w = h[(2, 0)] * x + h[(2, 1)] * y + h[(2, 2)];
        if w <= 0.0 || w.is_nan() {
            return f64::INFINITY;
        }
        let iw = 1.0 / w;
        let dx = (h[(0, 0)] * x + h[(0, 1)] * y + h[(0, 2)]) * iw - self.dst[i][0];
        let dy = (h[(1, 0)] * x + h[(1, 1)] * y + h[(1, 2)]) * iw - self.dst[i][1];
        dx * dx + dy * dy
    }

    fn residuals_sq(&self, h: &Matrix3<f64>, start: usize, out: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if Isa::best() == Isa::Avx2 {
            // SAFETY: AVX2 is available on this CPU.
            return unsafe { self.residuals_sq_avx2(h, start, out) };
        }
        self.residuals_sq_in_lanes(h, start, out)
    }

    fn fit_inliers(&self, idx: &[usize]) -> Option<Matrix3<f64>> {
        dlt_normal(self.src, self.dst, idx, None).map(|h| self.oriented(h, idx))
    }

    fn fit_weighted(&self, idx: &[usize], weights: &[f64]) -> Option<Matrix3<f64>> {
        dlt_normal(self.src, self.dst, idx, Some(weights)).map(|h| self.oriented(h, idx))
    }

    /// The rate at which a re-pairing of the same points agrees with `h` within `threshold`:
    /// the share of pairs (i, j), i != j, with dst_j within the threshold of H src_i. It holds
    /// the points' own clustering, which a uniform density over the image would miss.
    fn chance_rate(&self, h: &Matrix3<f64>, threshold: f64) -> Option<f64> {
        repairing_chance_rate(self.src, self.dst, threshold, |[x, y]| {
            let w = h[(2, 0)] * x + h[(2, 1)] * y + h[(2, 2)];
            if w.is_nan() || w <= 0.0 {
                return None;
            }
            Some([(h[(0, 0)] * x + h[(0, 1)] * y + h[(0, 2)]) / w, (h[(1, 0)] * x + h[(1, 1)] * y + h[(1, 2)]) / w])
        })
    }

    fn refine(&self, h: &Matrix3<f64>, idx: &[usize]) -> Option<Matrix3<f64>> {
        refine(h, self.src, self.dst, Some(idx), &self.refine_options).map(|(h, _)| self.oriented(h, idx))
    }
}

/// The rate at which a re-pairing of the same points agrees with a model within `threshold`:
/// the share of pairs (i, j), i != j, with dst_j within the threshold of `map(src_i)` (`None`:
/// src_i has no image). It holds the points' own clustering, which a uniform density over the
/// image would miss. It is at least the rate of the destination points spread uniformly over
/// their bounding box (widened by the threshold): the significance test bounds the chance of
/// every model tried by the winner's rate, and a winner that maps most points away from the
/// destination points (a stretched model from a near-degenerate sample) would otherwise claim
/// a rate far below that of the models it was chosen among (measured: 9 of 40 sets of random
/// pairs gave an affine map with one datum beyond its sample).
pub(crate) fn repairing_chance_rate(
    src: &[[f64; 2]],
    dst: &[[f64; 2]],
    threshold: f64,
    map: impl Fn([f64; 2]) -> Option<[f64; 2]>,
) -> Option<f64> {
    let n = src.len();
    if n < 2 {
        return None;
    }
    let t2 = threshold * threshold;
    let grid = DstGrid::new(dst, threshold);
    let mut hits = 0usize;
    for (i, &p) in src.iter().enumerate() {
        let Some(m) = map(p) else { continue };
        grid.for_each_near(m, |j| {
            let q = dst[j];
            hits += (j != i && (q[0] - m[0]).powi(2) + (q[1] - m[1]).powi(2) < t2) as usize;
        });
    }
    let floor = std::f64::consts::PI * t2 / grid.area(threshold);
    Some((hits as f64 / (n as f64 * (n - 1) as f64)).max(floor).min(1.0))
}

/// The destination points bucketed in square cells no smaller than a radius, over their
/// bounding box (cells stored contiguously: one sort by cell, no per-cell allocation), so that
/// the points within the radius of any position are among those of its 3 x 3 cells.
struct DstGrid {
    origin: [f64; 2],
    /// Width and height of the bounding box.
    extent: [f64; 2],
    cell: f64,
    nx: usize,
    ny: usize,
    /// Points of cell c are `order[start[c]..start[c + 1]]`.
    start: Vec<u32>,
    order: Vec<u32>,
}

impl DstGrid {
    fn new(pts: &[[f64; 2]], radius: f64) -> DstGrid {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in pts.iter().filter(|p| p[0].is_finite() && p[1].is_finite()) {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if !(lo[0] <= hi[0]) {
            return DstGrid { origin: [0.0; 2], extent: [0.0; 2], cell: 1.0, nx: 0, ny: 0, start: vec![0], order: Vec::new() };
        }
        let n = pts.len() as f64;
        let (ex, ey) = (hi[0] - lo[0], hi[1] - lo[1]);
        // At most ~4 cells per point on average (memory linear in the points, whatever the
        // threshold), and no side of more than 4n cells for points along a line.
        let cell = radius.max((ex * ey / (4.0 * n)).sqrt()).max(ex.max(ey) / (4.0 * n));
        let nx = (ex / cell) as usize + 1;
        let ny = (ey / cell) as usize + 1;
        let cell_of = |p: &[f64; 2]| -> Option<usize> {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return None;
            }
            let cx = (((p[0] - lo[0]) / cell) as usize).min(nx - 1);
            let cy = (((p[1] - lo[1]) / cell) as usize).min(ny - 1);
            Some(cy * nx + cx)
        };
        let mut start = vec![0u32; nx * ny + 1];
        for p in pts {
            if let Some(c) = cell_of(p) {
                start[c + 1] += 1;
            }
        }
        for c in 0..nx * ny {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut order = vec![0u32; start[nx * ny] as usize];
        for (j, p) in pts.iter().enumerate() {
            if let Some(c) = cell_of(p) {
                order[fill[c] as usize] = j as u32;
                fill[c] += 1;
            }
        }
        DstGrid { origin: lo, extent: [ex, ey], cell, nx, ny, start, order }
    }

    /// Area of the points' bounding box widened by `margin` on every side (pixels^2; the
    /// margin squared when there are no points).
    fn area(&self, margin: f64) -> f64 {
        let (ex, ey) = (self.extent[0] + 2.0 * margin, self.extent[1] + 2.0 * margin);
        ex * ey
    }

    /// Calls `f` on every point within one cell (at least the radius) of `m`, and some farther.
    #[inline]
    fn for_each_near(&self, m: [f64; 2], mut f: impl FnMut(usize)) {
        let gx = (m[0] - self.origin[0]) / self.cell;
        let gy = (m[1] - self.origin[1]) / self.cell;
        // Also refuses NaN: no point is within reach.
        if !(gx >= -1.0 && gy >= -1.0 && gx < self.nx as f64 + 1.0 && gy < self.ny as f64 + 1.0) {
            return;
        }
        let (cx, cy) = (gx.floor() as isize, gy.floor() as isize);
        for y in (cy - 1).max(0)..=(cy + 1).min(self.ny as isize - 1) {
            let row = y as usize * self.nx;
            let (x0, x1) = ((cx - 1).max(0) as usize, (cx + 1).min(self.nx as isize - 1));
            if x1 < x0 as isize {
                continue;
            }
            // The cells of a row are contiguous in `order`.
            let (a, b) = (self.start[row + x0] as usize, self.start[row + x1 as usize + 1] as usize);
            for &j in &self.order[a..b] {
                f(j as usize);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn block_residuals_have_the_bits_of_single_ones() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let n = 203;
        let src: Vec<[f64; 2]> = (0..n).map(|_| [rng.random_range(-100.0..900.0), rng.random_range(-100.0..700.0)]).collect();
        let dst: Vec<[f64; 2]> = (0..n).map(|_| [rng.random_range(0.0..800.0), rng.random_range(0.0..600.0)]).collect();
        let est = HomographyEstimator::new(&src, &dst, LmOptions::default());
        // The second maps part of the points behind the horizon (w <= 0).
        for h in
            [Matrix3::new(0.9, 0.05, 30.0, -0.08, 1.1, 12.0, 2e-4, -1e-4, 1.0), Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 2e-3, 0.0, -0.5)]
        {
            let want: Vec<u64> = (0..n).map(|i| est.residual_sq(&h, i).to_bits()).collect();
            let mut lanes = vec![0.0; n - 3];
            est.residuals_sq_in_lanes(&h, 3, &mut lanes);
            assert_eq!(lanes.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), want[3..]);
            let mut best = vec![0.0; n - 3];
            est.residuals_sq(&h, 3, &mut best);
            assert_eq!(best.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), want[3..]);
            assert!(want.iter().any(|&b| f64::from_bits(b) == f64::INFINITY) || h[(2, 2)] > 0.0);
        }
    }

    #[test]
    fn chance_rate_counts_every_near_pair_like_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let h = Matrix3::new(0.9, 0.05, 30.0, -0.08, 1.1, 12.0, 2e-4, -1e-4, 1.0);
        // A tight cluster, a wide spread and points on a line: the cell size adapts to each.
        for (n, spread, line) in [(300, 40.0, false), (500, 5000.0, false), (200, 800.0, true)] {
            let src: Vec<[f64; 2]> = (0..n).map(|_| [rng.random_range(0.0..spread), rng.random_range(0.0..spread)]).collect();
            let dst: Vec<[f64; 2]> = (0..n)
                .map(|_| {
                    if line {
                        [rng.random_range(0.0..spread), 7.0]
                    } else {
                        [rng.random_range(0.0..spread), rng.random_range(0.0..spread)]
                    }
                })
                .collect();
            let est = HomographyEstimator::new(&src, &dst, LmOptions::default());
            for t in [0.5, 3.0, 50.0] {
                let mut hits = 0;
                for (i, p) in src.iter().enumerate() {
                    let w = h[(2, 0)] * p[0] + h[(2, 1)] * p[1] + h[(2, 2)];
                    let m = [(h[(0, 0)] * p[0] + h[(0, 1)] * p[1] + h[(0, 2)]) / w, (h[(1, 0)] * p[0] + h[(1, 1)] * p[1] + h[(1, 2)]) / w];
                    hits +=
                        dst.iter().enumerate().filter(|(j, q)| *j != i && (q[0] - m[0]).powi(2) + (q[1] - m[1]).powi(2) < t * t).count();
                }
                let (lo, hi) = dst.iter().fold(([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]), |(lo, hi), q| {
                    ([lo[0].min(q[0]), lo[1].min(q[1])], [hi[0].max(q[0]), hi[1].max(q[1])])
                });
                let floor = std::f64::consts::PI * t * t / ((hi[0] - lo[0] + 2.0 * t) * (hi[1] - lo[1] + 2.0 * t));
                let expected = (hits as f64 / (n * (n - 1)) as f64).max(floor).min(1.0);
                assert_eq!(est.chance_rate(&h, t), Some(expected), "n {n} spread {spread} t {t}");
            }
        }
    }
}
