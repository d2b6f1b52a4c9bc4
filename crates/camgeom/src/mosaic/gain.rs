//! Gain compensation (Brown & Lowe 2007, section 6): one gain per image (or per image and
//! channel) minimising, over every pair of overlapping images i, j,
//!
//! e = 1/2 sum_ij N_ij [ (g_i m_ij - g_j m_ji)^2 / sigma_n^2 + (1 - g_i)^2 / sigma_g^2 ]
//!
//! where N_ij is the number of canvas pixels both images cover and m_ij the mean of image i over
//! them. The second term keeps the gains near 1 (without it g = 0 would be optimal); it also pulls
//! the gain ratios slightly towards 1, by an amount that shrinks as sigma_g grows. The minimiser
//! is the solution of a small symmetric positive-definite linear system.

use super::layer::Layer;
use crate::{Error, Result};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

/// What two layers share: pixel count and per-channel sums of each over the shared pixels.
struct Overlap {
    i: usize,
    j: usize,
    count: f64,
    sum_i: Vec<f64>,
    sum_j: Vec<f64>,
}

fn overlap(layers: &[Layer], i: usize, j: usize) -> Option<Overlap> {
    let (a, b) = (&layers[i], &layers[j]);
    let x0 = a.x0.max(b.x0);
    let x1 = (a.x0 + a.width).min(b.x0 + b.width);
    let y0 = a.y0.max(b.y0);
    let y1 = (a.y0 + a.height).min(b.y0 + b.height);
    if x1 <= x0 || y1 <= y0 {
        return None;
    }
    let c = a.channels;
    let mut o = Overlap { i, j, count: 0.0, sum_i: vec![0.0; c], sum_j: vec![0.0; c] };
    for y in y0..y1 {
        let (va, ma) = a.row(y);
        let (vb, mb) = b.row(y);
        for x in x0..x1 {
            let (ka, kb) = (x - a.x0, x - b.x0);
            if ma[ka] && mb[kb] {
                o.count += 1.0;
                for ch in 0..c {
                    o.sum_i[ch] += va[ka * c + ch] as f64;
                    o.sum_j[ch] += vb[kb * c + ch] as f64;
                }
            }
        }
    }
    (o.count > 0.0).then_some(o)
}

/// The gains of `layers`: `gains[i]` has one entry per channel if `per_channel`, else one entry
/// (computed on the mean of the channels) that applies to every channel. `sigma_n` is in the
/// layers' value units, `sigma_g` is dimensionless. An image that overlaps no other keeps gain 1.
pub fn gains(layers: &[Layer], per_channel: bool, sigma_n: f64, sigma_g: f64) -> Result<Vec<Vec<f64>>> {
    let n = layers.len();
    let pairs: Vec<(usize, usize)> = (0..n).flat_map(|i| (i + 1..n).map(move |j| (i, j))).collect();
    let overlaps: Vec<Overlap> = pairs.par_iter().filter_map(|&(i, j)| overlap(layers, i, j)).collect();
    let channels = layers.first().map_or(1, |l| l.channels);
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
        for o in &overlaps {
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
        let g = a
            .cholesky()
            .map(|ch| ch.solve(&b))
            .ok_or_else(|| Error::degenerate("gain compensation: the overlap system is singular"))?;
        if g.iter().any(|v| !v.is_finite() || *v <= 0.0) {
            return Err(Error::degenerate("gain compensation gave a non-positive gain"));
        }
        for k in 0..n {
            out[k][s] = g[k];
        }
    }
    Ok(out)
}

/// Multiply each layer's values by its gains (one per channel, or one for all channels).
pub fn apply(layers: &mut [Layer], gains: &[Vec<f64>]) {
    layers.par_iter_mut().zip(gains).for_each(|(layer, g)| {
        let c = layer.channels;
        for px in layer.values.chunks_mut(c) {
            for (ch, v) in px.iter_mut().enumerate() {
                *v *= g[if g.len() == 1 { 0 } else { ch }] as f32;
            }
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    fn textured(x0: usize, w: usize, gain: f32, channels: usize) -> Layer {
        let h = 10;
        let mut values = Vec::new();
        for y in 0..h {
            for x in x0..x0 + w {
                for ch in 0..channels {
                    values.push(gain * (50.0 + ((x * 7 + y * 13 + ch * 29) % 60) as f32));
                }
            }
        }
        Layer { x0, y0: 0, width: w, height: h, channels, values, mask: vec![true; w * h] }
    }

    #[test]
    fn a_weak_prior_recovers_the_gain_ratio() {
        let layers = [textured(0, 30, 1.0, 3), textured(10, 30, 1.3, 3)];
        let g = gains(&layers, false, 10.0, 1e3).unwrap();
        // Prior weight 1e-6 against a data weight ~ 2 m^2 / sigma_n^2 ~ 160: bias ~ 1e-8.
        assert!((g[0][0] / g[1][0] - 1.3).abs() < 1e-6, "{g:?}");
    }

    #[test]
    fn brown_lowe_defaults_match_the_closed_form() {
        let layers = [textured(0, 30, 1.0, 1), textured(10, 30, 1.3, 1)];
        let (sn, sg) = (10.0, 0.1);
        let g = gains(&layers, true, sn, sg).unwrap();
        // The 2x2 system written out by hand for means m and 1.3 m over the 20x10 overlap.
        let ov = overlap(&layers, 0, 1).unwrap();
        let (m1, m2) = (ov.sum_i[0] / ov.count, ov.sum_j[0] / ov.count);
        let (p, q) = (1.0 / (sn * sn), 1.0 / (sg * sg));
        let a = nalgebra::Matrix2::new(2.0 * m1 * m1 * p + q, -2.0 * m1 * m2 * p, -2.0 * m1 * m2 * p, 2.0 * m2 * m2 * p + q);
        let x = a.lu().solve(&nalgebra::Vector2::new(q, q)).unwrap();
        assert!((g[0][0] - x[0]).abs() < 1e-12 && (g[1][0] - x[1]).abs() < 1e-12);
        // The prior pulls the ratio towards 1 (here to about 1.25).
        assert!(g[0][0] / g[1][0] < 1.3 && g[0][0] / g[1][0] > 1.2);
    }

    #[test]
    fn per_channel_gains_are_independent() {
        let mut b = textured(10, 30, 1.0, 2);
        for px in b.values.chunks_mut(2) {
            px[1] *= 0.8;
        }
        let g = gains(&[textured(0, 30, 1.0, 2), b], true, 10.0, 1e3).unwrap();
        assert!((g[0][0] / g[1][0] - 1.0).abs() < 1e-6);
        assert!((g[0][1] / g[1][1] - 0.8).abs() < 1e-6);
    }

    #[test]
    fn an_isolated_image_keeps_gain_one() {
        let layers = [textured(0, 10, 1.0, 1), textured(20, 10, 2.0, 1)];
        assert_eq!(gains(&layers, false, 10.0, 0.1).unwrap(), vec![vec![1.0], vec![1.0]]);
    }
}
