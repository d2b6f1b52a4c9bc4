//! Gain compensation (Brown & Lowe 2007, section 6): one gain per image (or per image and
//! channel) minimising, over every pair of overlapping images i, j,
//!
//! e = 1/2 sum_ij N_ij [ (g_i m_ij - g_j m_ji)^2 / sigma_n^2 + (1 - g_i)^2 / sigma_g^2 ]
//!
//! where N_ij is the number of canvas pixels both images cover and m_ij the mean of image i over
//! them. The second term keeps the gains near 1 (without it g = 0 would be optimal); it also pulls
//! the gain ratios slightly towards 1, by an amount that shrinks as sigma_g grows. The minimiser
//! is the solution of a small symmetric positive-definite linear system. N_ij and m_ij are taken
//! at the canvas points of a grid: every pixel up to [`GAIN_SAMPLES`] points, every s-th pixel in
//! both directions on larger canvases.

use super::area::Area;
use super::placed::Grid;
use super::plan::TileJob;
use crate::image::Pixel;
use crate::warp::Border;
use crate::{Error, Result};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use std::collections::BTreeMap;

/// What two images share: pixel count and per-channel sums of each over the shared pixels.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Overlap {
    pub i: usize,
    pub j: usize,
    pub count: f64,
    pub sum_i: Vec<f64>,
    pub sum_j: Vec<f64>,
}

/// Canvas points sampled for the gains, at most: on a larger canvas they are every `step`-th
/// pixel in both directions, which estimates overlap means to far better than the gains need.
pub(crate) const GAIN_SAMPLES: usize = 1 << 20;

/// The grid step giving at most [`GAIN_SAMPLES`] points on a `width` x `height` canvas.
pub(crate) fn gain_step(width: usize, height: usize) -> usize {
    let mut s = 1;
    while width.div_ceil(s) * height.div_ceil(s) > GAIN_SAMPLES {
        s += 1;
    }
    s
}

/// The overlap statistics of every pair of images, from the canvas points whose coordinates
/// are multiples of `step` (colour channels only, values as sampled, before any gain). Made
/// tile by tile (tiles of `tile * step` canvas pixels), summed in tile order: the same numbers
/// on any number of threads.
pub(crate) fn overlaps<T: Pixel>(job: &TileJob<'_, T>, step: usize, tile: usize) -> Result<Vec<Overlap>> {
    let plan = job.plan;
    let colour = plan.colour;
    let span = tile * step;
    let (nx, ny) = (plan.width.div_ceil(span) as i64, plan.height.div_ceil(span) as i64);
    let span = span as i64;
    let tiles: Vec<Area> = (0..ny)
        .flat_map(|ty| (0..nx).map(move |tx| Area::new(tx * span, ty * span, (tx + 1) * span, (ty + 1) * span)))
        .map(|a| a.intersect(&plan.canvas()))
        .collect();
    let s = step as i64;
    let per_tile: Vec<Vec<Overlap>> = tiles
        .par_iter()
        .map(|area| {
            // The grid of multiples of step inside the tile.
            let (gx, gy) = (area.x0.div_euclid(s) * s, area.y0.div_euclid(s) * s);
            let (gx, gy) = (if gx < area.x0 { gx + s } else { gx }, if gy < area.y0 { gy + s } else { gy });
            let grid = Grid {
                x0: gx,
                y0: gy,
                step,
                width: ((area.x1 - gx).max(0) as usize).div_ceil(step),
                height: ((area.y1 - gy).max(0) as usize).div_ceil(step),
            };
            if grid.width == 0 || grid.height == 0 {
                return Ok(Vec::new());
            }
            let mut layers = Vec::new();
            for (i, (p, img)) in plan.placed.iter().zip(job.images).enumerate() {
                if p.reaches(area) {
                    layers.push((i, p.sample(img, &grid, Border::Transparent, plan.interpolation, false)?));
                }
            }
            let mut out = Vec::new();
            for a in 0..layers.len() {
                for b in a + 1..layers.len() {
                    let ((i, sa), (j, sb)) = (&layers[a], &layers[b]);
                    let (ca, cb) = (sa.values.channels(), sb.values.channels());
                    let mut o = Overlap { i: *i, j: *j, count: 0.0, sum_i: vec![0.0; colour], sum_j: vec![0.0; colour] };
                    for (k, (&ma, &mb)) in sa.mask.iter().zip(&sb.mask).enumerate() {
                        if ma && mb {
                            o.count += 1.0;
                            for ch in 0..colour {
                                o.sum_i[ch] += sa.values.data()[k * ca + ch].to_f32() as f64;
                                o.sum_j[ch] += sb.values.data()[k * cb + ch].to_f32() as f64;
                            }
                        }
                    }
                    if o.count > 0.0 {
                        out.push(o);
                    }
                }
            }
            Ok(out)
        })
        .collect::<Result<_>>()?;
    let mut total: BTreeMap<(usize, usize), Overlap> = BTreeMap::new();
    for o in per_tile.into_iter().flatten() {
        match total.get_mut(&(o.i, o.j)) {
            Some(t) => {
                t.count += o.count;
                for ch in 0..colour {
                    t.sum_i[ch] += o.sum_i[ch];
                    t.sum_j[ch] += o.sum_j[ch];
                }
            }
            None => {
                total.insert((o.i, o.j), o);
            }
        }
    }
    Ok(total.into_values().collect())
}

/// The gains of `n` images from their overlaps: `gains[i]` has one entry per channel if
/// `per_channel`, else one entry (computed on the mean of the channels) that applies to every
/// channel. `sigma_n` is in the images' value units, `sigma_g` is dimensionless. An image that
/// overlaps no other keeps gain 1.
pub(crate) fn gains(
    overlaps: &[Overlap],
    n: usize,
    channels: usize,
    per_channel: bool,
    sigma_n: f64,
    sigma_g: f64,
) -> Result<Vec<Vec<f64>>> {
    let systems = if per_channel { channels } else { 1 };
    let (inv_n2, inv_g2) = (1.0 / (sigma_n * sigma_n), 1.0 / (sigma_g * sigma_g));
    let mut out = vec![vec![1.0; systems]; n];
    for s in 0..systems {
        let mean = |sum: &[f64], count: f64| -> f64 {
            if per_channel {
                sum[s] / count
            } else {
                sum.iter().sum::<f64>() / (sum.len() as f64 * count)
            }
        };
        let mut a = DMatrix::<f64>::zeros(n, n);
        let mut b = DVector::<f64>::zeros(n);
        for o in overlaps {
            let (mi, mj) = (mean(&o.sum_i, o.count), mean(&o.sum_j, o.count));
            a[(o.i, o.i)] += o.count * (2.0 * mi * mi * inv_n2 + inv_g2);
            a[(o.j, o.j)] += o.count * (2.0 * mj * mj * inv_n2 + inv_g2);
            a[(o.i, o.j)] -= o.count * 2.0 * mi * mj * inv_n2;
            a[(o.j, o.i)] -= o.count * 2.0 * mi * mj * inv_n2;
            b[o.i] += o.count * inv_g2;
            b[o.j] += o.count * inv_g2;
        }
        for k in 0..n {
            if a[(k, k)] == 0.0 {
                a[(k, k)] = 1.0;
                b[k] = 1.0;
            }
        }
        let g =
            a.cholesky().map(|ch| ch.solve(&b)).ok_or_else(|| Error::degenerate("gain compensation: the overlap system is singular"))?;
        if g.iter().any(|v| !v.is_finite() || *v <= 0.0) {
            return Err(Error::degenerate("gain compensation gave a non-positive gain"));
        }
        for k in 0..n {
            out[k][s] = g[k];
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The overlap of two images of means m and gain * m over `count` pixels.
    fn pair(m: f64, gain: f64, count: f64, channels: usize) -> Overlap {
        Overlap { i: 0, j: 1, count, sum_i: vec![m * count; channels], sum_j: vec![gain * m * count; channels] }
    }

    #[test]
    fn a_weak_prior_recovers_the_gain_ratio() {
        let g = gains(&[pair(80.0, 1.3, 200.0, 3)], 2, 3, false, 10.0, 1e3).unwrap();
        // Prior weight 1e-6 against a data weight ~ 2 m^2 / sigma_n^2 ~ 130: bias ~ 1e-8.
        assert!((g[0][0] / g[1][0] - 1.3).abs() < 1e-6, "{g:?}");
    }

    #[test]
    fn brown_lowe_defaults_match_the_closed_form() {
        let (sn, sg) = (10.0, 0.1);
        let g = gains(&[pair(80.0, 1.3, 200.0, 1)], 2, 1, true, sn, sg).unwrap();
        // The 2x2 system written out by hand for means m and 1.3 m.
        let (m1, m2) = (80.0, 104.0);
        let (p, q) = (1.0 / (sn * sn), 1.0 / (sg * sg));
        let a = nalgebra::Matrix2::new(2.0 * m1 * m1 * p + q, -2.0 * m1 * m2 * p, -2.0 * m1 * m2 * p, 2.0 * m2 * m2 * p + q);
        let x = a.lu().solve(&nalgebra::Vector2::new(q, q)).unwrap();
        assert!((g[0][0] - x[0]).abs() < 1e-12 && (g[1][0] - x[1]).abs() < 1e-12);
        // The prior pulls the ratio towards 1 (here to about 1.25).
        assert!(g[0][0] / g[1][0] < 1.3 && g[0][0] / g[1][0] > 1.2);
    }

    #[test]
    fn per_channel_gains_are_independent() {
        let mut o = pair(80.0, 1.0, 200.0, 2);
        o.sum_j[1] *= 0.8;
        let g = gains(&[o], 2, 2, true, 10.0, 1e3).unwrap();
        assert!((g[0][0] / g[1][0] - 1.0).abs() < 1e-6);
        assert!((g[0][1] / g[1][1] - 0.8).abs() < 1e-6);
    }

    #[test]
    fn an_isolated_image_keeps_gain_one() {
        assert_eq!(gains(&[], 2, 1, false, 10.0, 0.1).unwrap(), vec![vec![1.0], vec![1.0]]);
    }

    #[test]
    fn the_step_keeps_the_samples_bounded() {
        assert_eq!(gain_step(800, 739), 1);
        let s = gain_step(40_000, 30_000);
        assert!(40_000usize.div_ceil(s) * 30_000usize.div_ceil(s) <= GAIN_SAMPLES);
        assert!(40_000usize.div_ceil(s - 1) * 30_000usize.div_ceil(s - 1) > GAIN_SAMPLES);
    }
}
