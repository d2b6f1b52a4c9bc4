//! Seams: which image each canvas pixel is taken from where images overlap, as per-image
//! ownership weights in [0, 1] that the blends multiply their own weights by.

use super::area::Area;
use super::graphcut::LabelMap;
use super::plan::Layer;
use rayon::prelude::*;

/// How overlaps are divided between images.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Seams {
    /// Every image keeps its whole footprint: overlaps are blended throughout (feathering
    /// weights each image by its distance to its edge; multi-band blending gives each band
    /// equal weights, as OpenCV's blender fed whole masks).
    None,
    /// Each pixel goes to the covering image whose footprint edge is farthest (the largest
    /// feather weight; ties to the lower index): the seam runs along the middle of the overlap.
    /// Cheap and local, but blind to the content.
    Distance,
    /// Seams found by minimum graph cuts on the images' colour and gradient differences, on a
    /// downsampled canvas (at most 0.1 megapixel), starting from the distance seams: they run
    /// where the images agree, around what moved between them or what parallax displaced. A
    /// pixel's ownership is the bilinear interpolation of the coarse grid's; where no covering
    /// image owns any of its four grid points, the distance seam decides.
    GraphCut,
}

/// The seams a plan uses.
#[derive(Debug, Clone)]
pub(crate) enum SeamPlan {
    None,
    Distance,
    Labels(LabelMap),
}

/// Which layers of a tile own which pixels.
pub(crate) enum Ownership {
    /// Every covered pixel belongs to every image covering it.
    All,
    /// Each pixel of `hull` belongs to one layer (its index; `u32::MAX`: none).
    Owner { hull: Area, owner: Vec<u32> },
    /// Each layer's share of each pixel of its area.
    Shares { areas: Vec<Area>, shares: Vec<Vec<f32>> },
}

impl Ownership {
    /// Layer `li`'s ownership weights at columns `x0 .. x0 + out.len()` of row `y` (canvas
    /// pixels inside the layer's area).
    pub fn row(&self, li: usize, y: i64, x0: i64, out: &mut [f32]) {
        match self {
            Ownership::All => out.fill(1.0),
            Ownership::Owner { hull, owner } => {
                let s = (y - hull.y0) as usize * hull.width() + (x0 - hull.x0) as usize;
                let n = out.len();
                for (o, &w) in out.iter_mut().zip(&owner[s..s + n]) {
                    *o = (w == li as u32) as u8 as f32;
                }
            }
            Ownership::Shares { areas, shares } => {
                let a = areas[li];
                let s = (y - a.y0) as usize * a.width() + (x0 - a.x0) as usize;
                let n = out.len();
                out.copy_from_slice(&shares[li][s..s + n]);
            }
        }
    }
}

impl SeamPlan {
    /// Whether [`Self::ownership`] compares feather weights.
    pub fn needs_weights(&self) -> bool {
        !matches!(self, SeamPlan::None)
    }

    /// Ownership of the canvas pixels of the layers' areas. Needs the layers' weights (see
    /// [`Self::needs_weights`]) and, to be the same in every tile, every image covering a pixel
    /// of any layer's area among the layers (a tile samples all the images reaching the region
    /// it samples).
    pub fn ownership<T: Sync>(&self, layers: &[Layer<T>]) -> Ownership {
        match self {
            SeamPlan::None => Ownership::All,
            SeamPlan::Distance => distance_ownership(layers),
            SeamPlan::Labels(map) => label_ownership(map, layers),
        }
    }
}

/// Soft ownership from a label map, the distance seam where it leaves a covered pixel to no
/// covering image. Every pass runs over rows in parallel.
fn label_ownership<T: Sync>(map: &LabelMap, layers: &[Layer<T>]) -> Ownership {
    let mut shares: Vec<Vec<f32>> = layers
        .par_iter()
        .map(|l| {
            let w = l.area.width();
            let mut v = vec![0f32; l.area.pixels()];
            v.par_chunks_mut(w.max(1)).enumerate().for_each(|(r, row)| {
                map.share_row(l.image, l.area.x0, l.area.y0 + r as i64, &l.samples.mask[r * w..(r + 1) * w], row);
            });
            v
        })
        .collect();
    let Ownership::Owner { hull, owner } = distance_ownership(layers) else { unreachable!("distance ownership") };
    let hw = hull.width().max(1);
    // The hull pixels some covering image owns a share of.
    let mut owned = vec![false; hull.pixels()];
    owned.par_chunks_mut(hw).enumerate().for_each(|(r, orow)| {
        let y = hull.y0 + r as i64;
        for (l, sh) in layers.iter().zip(&shares) {
            if y < l.area.y0 || y >= l.area.y1 {
                continue;
            }
            let lw = l.area.width();
            let off = (l.area.x0 - hull.x0) as usize;
            for (o, &v) in orow[off..off + lw].iter_mut().zip(&sh[(y - l.area.y0) as usize * lw..][..lw]) {
                *o |= v > 0.0;
            }
        }
    });
    shares.par_iter_mut().zip(layers).enumerate().for_each(|(li, (sh, l))| {
        let lw = l.area.width();
        sh.par_chunks_mut(lw.max(1)).enumerate().for_each(|(r, srow)| {
            let h0 = (l.area.y0 + r as i64 - hull.y0) as usize * hw + (l.area.x0 - hull.x0) as usize;
            for ((v, &o), &w) in srow.iter_mut().zip(&owned[h0..h0 + lw]).zip(&owner[h0..h0 + lw]) {
                if !o && w == li as u32 {
                    *v = 1.0;
                }
            }
        });
    });
    Ownership::Shares { areas: layers.iter().map(|l| l.area).collect(), shares }
}

/// Hard ownership by the largest weight (ties to the lower layer, i.e. image, index).
fn distance_ownership<T: Sync>(layers: &[Layer<T>]) -> Ownership {
    let hull = layers.iter().fold(Area::EMPTY, |h, l| h.hull(&l.area));
    let hw = hull.width().max(1);
    let mut owner = vec![u32::MAX; hull.pixels()];
    owner.par_chunks_mut(hw).enumerate().for_each_init(
        || vec![0f32; hw],
        |best, (r, orow)| {
            let y = hull.y0 + r as i64;
            best.fill(0.0);
            for (li, l) in layers.iter().enumerate() {
                if y < l.area.y0 || y >= l.area.y1 {
                    continue;
                }
                let lw = l.area.width();
                let off = (l.area.x0 - hull.x0) as usize;
                let w = &l.samples.weight[(y - l.area.y0) as usize * lw..][..lw];
                for (k, &wv) in w.iter().enumerate() {
                    if wv > best[off + k] {
                        best[off + k] = wv;
                        orow[off + k] = li as u32;
                    }
                }
            }
        },
    );
    Ownership::Owner { hull, owner }
}
