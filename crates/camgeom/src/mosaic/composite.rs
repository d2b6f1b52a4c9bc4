//! One tile of the canvas by a per-pixel rule: first, last, average and feather (the mean
//! weighted by each image's distance to its own footprint's edge).

use super::area::Area;
use super::plan::{Layer, TileJob};
use super::Blend;
use crate::image::Pixel;
use crate::warp::Border;
use crate::Result;

/// Blend the images reaching `core` into its output samples (row-major, the plan's output
/// channels).
pub(crate) fn composite_tile<T: Pixel>(job: &TileJob<'_, T>, core: Area) -> Result<Vec<T>> {
    let plan = job.plan;
    let colour = plan.colour;
    let n = core.pixels();
    let mut acc = vec![0f32; n * colour];
    let mut wsum = vec![0f32; n];
    let mut covered = vec![false; n];
    let feather = plan.blend == Blend::Feather;
    // The weights are needed for feathering, and for the seams (which compare them).
    let weights = feather || plan.seams.needs_weights();
    let layers: Vec<Layer<T>> = job.layers(&core, |_, a| a, Border::Transparent, weights)?;
    let own = plan.seams.ownership(&layers);
    // First: paint in reverse order so that the first image covering a pixel wins.
    let order: Vec<usize> = match plan.blend {
        Blend::First => (0..layers.len()).rev().collect(),
        _ => (0..layers.len()).collect(),
    };
    for li in order {
        let layer = &layers[li];
        let gain = &plan.gains_f32[layer.image];
        let c = layer.samples.values.channels();
        let (lw, cw) = (layer.area.width(), core.width());
        let (ox, oy) = ((layer.area.x0 - core.x0) as usize, (layer.area.y0 - core.y0) as usize);
        let mut orow = vec![1f32; lw];
        for r in 0..layer.area.height() {
            let vals = &layer.samples.values.data()[r * lw * c..(r + 1) * lw * c];
            let mask = &layer.samples.mask[r * lw..(r + 1) * lw];
            let base = (oy + r) * cw + ox;
            match plan.blend {
                Blend::First | Blend::Last => {
                    for k in 0..lw {
                        if mask[k] {
                            let o = base + k;
                            for ch in 0..colour {
                                acc[o * colour + ch] = gain[ch] * vals[k * c + ch].to_f32();
                            }
                            wsum[o] = 1.0;
                            covered[o] = true;
                        }
                    }
                }
                _ => {
                    let wrow = feather.then(|| &layer.samples.weight[r * lw..(r + 1) * lw]);
                    own.row(li, layer.area.y0 + r as i64, layer.area.x0, &mut orow);
                    for k in 0..lw {
                        if !mask[k] {
                            continue;
                        }
                        let o = base + k;
                        covered[o] = true;
                        let w = wrow.map_or(1.0, |w| w[k]) * orow[k];
                        for ch in 0..colour {
                            acc[o * colour + ch] += w * (gain[ch] * vals[k * c + ch].to_f32());
                        }
                        wsum[o] += w;
                    }
                }
            }
        }
    }
    let normalise = !matches!(plan.blend, Blend::First | Blend::Last);
    let out_c = plan.output_channels();
    let opaque = T::from_f32(plan.full_range);
    let mut out = vec![T::default(); n * out_c];
    for ((px, (v, &w)), &c) in out.chunks_exact_mut(out_c).zip(acc.chunks_exact(colour).zip(&wsum)).zip(&covered) {
        if !c || w <= 0.0 {
            continue;
        }
        for ch in 0..colour {
            px[ch] = T::from_f32(if normalise { v[ch] / w } else { v[ch] });
        }
        if plan.output_alpha {
            px[colour] = opaque;
        }
    }
    Ok(out)
}
