//! Seams: which image each canvas pixel is taken from where images overlap, as per-image
//! ownership weights in [0, 1] that the blends multiply their own weights by.

use super::area::Area;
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
}

/// The seams a plan uses.
#[derive(Debug, Clone)]
pub(crate) enum SeamPlan {
    None,
    Distance,
}

/// Which layers of a tile own which pixels.
pub(crate) enum Ownership {
    /// Every covered pixel belongs to every image covering it.
    All,
    /// Each pixel of `hull` belongs to one layer (its index; `u32::MAX`: none).
    Owner { hull: Area, owner: Vec<u32> },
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
        }
    }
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
