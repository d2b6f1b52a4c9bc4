//! Per-pixel compositing of layers: first, last, average and feather (distance-weighted average).

use super::feather::distance_to_outside;
use super::layer::Layer;
use rayon::prelude::*;

/// How overlapping pixels are combined (see [`super::Blend`] for the public choice).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Composite {
    /// The first layer (in input order) that covers the pixel.
    First,
    /// The last layer that covers the pixel.
    Last,
    /// The plain mean of the layers covering the pixel.
    Average,
    /// The mean weighted by each layer's distance to the edge of its footprint.
    Feather,
}

/// Feather weights of a layer: distance to the nearest canvas pixel outside its footprint.
pub fn feather_weights(layer: &Layer) -> Vec<f32> {
    distance_to_outside(&layer.mask, layer.width, layer.height)
}

/// Composite `layers` on a `width` x `height` canvas: colour values (interleaved, `channels`
/// per pixel) and coverage. Uncovered pixels are 0 and not covered. `weights[i]` is layer i's
/// per-pixel weight (only read for [`Composite::Feather`]).
pub fn composite(
    layers: &[Layer],
    weights: &[Vec<f32>],
    width: usize,
    height: usize,
    channels: usize,
    mode: Composite,
) -> (Vec<f32>, Vec<bool>) {
    let mut values = vec![0f32; width * height * channels];
    let mut covered = vec![false; width * height];
    values
        .par_chunks_mut(width * channels)
        .zip(covered.par_chunks_mut(width))
        .enumerate()
        .for_each(|(y, (row, cov))| {
            let mut wsum = vec![0f32; width];
            let order: Box<dyn Iterator<Item = usize>> = match mode {
                // Painting in reverse order lets the first layer win.
                Composite::First => Box::new((0..layers.len()).rev()),
                _ => Box::new(0..layers.len()),
            };
            for i in order {
                let layer = &layers[i];
                if !layer.rows().contains(&y) {
                    continue;
                }
                let (src, mask) = layer.row(y);
                let wrow = match mode {
                    Composite::Feather => {
                        let r = y - layer.y0;
                        Some(&weights[i][r * layer.width..(r + 1) * layer.width])
                    }
                    _ => None,
                };
                for (k, &m) in mask.iter().enumerate() {
                    if !m {
                        continue;
                    }
                    let x = layer.x0 + k;
                    let s = &src[k * channels..(k + 1) * channels];
                    let d = &mut row[x * channels..(x + 1) * channels];
                    match mode {
                        Composite::First | Composite::Last => {
                            d.copy_from_slice(s);
                            wsum[x] = 1.0;
                        }
                        Composite::Average | Composite::Feather => {
                            let w = wrow.map_or(1.0, |w| w[k]);
                            for (dv, sv) in d.iter_mut().zip(s) {
                                *dv += w * sv;
                            }
                            wsum[x] += w;
                        }
                    }
                }
            }
            for x in 0..width {
                if wsum[x] > 0.0 {
                    cov[x] = true;
                    if matches!(mode, Composite::Average | Composite::Feather) {
                        for v in &mut row[x * channels..(x + 1) * channels] {
                            *v /= wsum[x];
                        }
                    }
                }
            }
        });
    (values, covered)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A layer of constant value `v` over the whole rectangle.
    pub(crate) fn flat(x0: usize, y0: usize, w: usize, h: usize, v: f32) -> Layer {
        Layer { x0, y0, width: w, height: h, channels: 1, values: vec![v; w * h], mask: vec![true; w * h] }
    }

    fn run(mode: Composite) -> (Vec<f32>, Vec<bool>) {
        // Two 6x1 layers on a 10x1 canvas overlapping on columns 4 and 5.
        let layers = [flat(0, 0, 6, 1, 10.0), flat(4, 0, 6, 1, 20.0)];
        let weights: Vec<Vec<f32>> = layers.iter().map(feather_weights).collect();
        composite(&layers, &weights, 10, 1, 1, mode)
    }

    #[test]
    fn first_and_last_take_their_layer_in_the_overlap() {
        let (first, cov) = run(Composite::First);
        let (last, _) = run(Composite::Last);
        assert!(cov.iter().all(|&c| c));
        assert_eq!(&first[3..7], &[10.0, 10.0, 10.0, 20.0]);
        assert_eq!(&last[3..7], &[10.0, 20.0, 20.0, 20.0]);
    }

    #[test]
    fn average_and_feather_weights() {
        let (avg, _) = run(Composite::Average);
        assert_eq!(&avg[3..7], &[10.0, 15.0, 15.0, 20.0]);
        let (fea, _) = run(Composite::Feather);
        // In a 6x1 layer every pixel is 1 from the rows above and below: weights are all 1.
        assert_eq!(&fea[3..7], &[10.0, 15.0, 15.0, 20.0]);
    }

    #[test]
    fn feather_follows_the_distance_to_each_edge() {
        // 6x5 layers overlapping on columns 4..6 of a 10x5 canvas; row 2 is the middle row.
        let layers = [flat(0, 0, 6, 5, 0.0), flat(4, 0, 6, 5, 30.0)];
        let weights: Vec<Vec<f32>> = layers.iter().map(feather_weights).collect();
        let (v, _) = composite(&layers, &weights, 10, 5, 1, Composite::Feather);
        // Column 4: distances 2 (to column 6) in layer 0 and 1 (to column 3) in layer 1.
        let expect4 = (2.0 * 0.0 + 1.0 * 30.0) / 3.0;
        assert!((v[2 * 10 + 4] - expect4).abs() < 1e-5);
        let expect5 = (1.0 * 0.0 + 2.0 * 30.0) / 3.0;
        assert!((v[2 * 10 + 5] - expect5).abs() < 1e-5);
    }

    #[test]
    fn uncovered_pixels_stay_transparent() {
        let layers = [flat(0, 0, 2, 1, 5.0), flat(5, 0, 2, 1, 5.0)];
        let (v, cov) = composite(&layers, &[vec![], vec![]], 8, 1, 1, Composite::Average);
        assert_eq!(cov, vec![true, true, false, false, false, true, true, false]);
        assert_eq!(v[3], 0.0);
    }
}
