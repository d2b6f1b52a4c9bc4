//! The homography as a RANSAC [`Estimator`]: 4-point minimal fits with collinearity and
//! orientation checks, forward transfer residuals, DLT local optimisation, geometric refinement.

use super::{dlt::dlt_normal, minimal::four_point, refine::refine};
use crate::optim::LmOptions;
use crate::ransac::Estimator;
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
        if 2 * positive >= idx.len() { h } else { -h }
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
        let n = self.src.len();
        if n < 2 {
            return None;
        }
        let cell = threshold;
        let key = |p: &[f64; 2]| ((p[0] / cell).floor() as i64, (p[1] / cell).floor() as i64);
        let mut grid: std::collections::HashMap<(i64, i64), Vec<u32>> = std::collections::HashMap::with_capacity(n);
        for (j, q) in self.dst.iter().enumerate() {
            grid.entry(key(q)).or_default().push(j as u32);
        }
        let t2 = threshold * threshold;
        let mut hits = 0usize;
        for (i, &[x, y]) in self.src.iter().enumerate() {
            let w = h[(2, 0)] * x + h[(2, 1)] * y + h[(2, 2)];
            if w.is_nan() || w <= 0.0 {
                continue;
            }
            let m = [(h[(0, 0)] * x + h[(0, 1)] * y + h[(0, 2)]) / w, (h[(1, 0)] * x + h[(1, 1)] * y + h[(1, 2)]) / w];
            if !(m[0].is_finite() && m[1].is_finite()) || m[0].abs() > 1e12 || m[1].abs() > 1e12 {
                continue;
            }
            let (cx, cy) = key(&m);
            for gy in cy - 1..=cy + 1 {
                for gx in cx - 1..=cx + 1 {
                    if let Some(list) = grid.get(&(gx, gy)) {
                        hits += list
                            .iter()
                            .filter(|&&j| j as usize != i && (self.dst[j as usize][0] - m[0]).powi(2) + (self.dst[j as usize][1] - m[1]).powi(2) < t2)
                            .count();
                    }
                }
            }
        }
        Some(hits as f64 / (n as f64 * (n - 1) as f64))
    }

    fn refine(&self, h: &Matrix3<f64>, idx: &[usize]) -> Option<Matrix3<f64>> {
        refine(h, self.src, self.dst, Some(idx), &self.refine_options).map(|(h, _)| self.oriented(h, idx))
    }
}
