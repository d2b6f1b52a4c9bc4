//! Graph-cut seams, found once on a downsampled canvas: each point of a coarse grid of canvas
//! points gets the image it is taken from, starting from the distance seams, then improved pair
//! by pair of overlapping images by a minimum cut (Kwatra et al. 2003, as OpenCV's
//! GraphCutSeamFinder does) on their colour and gradient differences, so that seams run where
//! the images agree and where the scene is busy, around what moved or what parallax displaced.
//!
//! Cost of the seam between neighbouring points p and q for images A and B:
//! `LENGTH + (d(p) + d(q)) / (1 + GRADIENT * g(p, q))`, with d the mean absolute colour difference
//! of A and B (gains applied, as a fraction of the full range) and g the mean of A's and B's
//! absolute differences between p and q. Points only one image of the pair covers (or that
//! another image owns) bound the cut: those owned by A are tied to A's side, by B to B's. For
//! multi-band blending, whose coarse bands near a footprint's edge are extrapolations, points
//! closer than 2^levels pixels to one image's edge (and not to the other's) go to the other.

use super::area::Area;
use super::maxflow::Graph;
use super::placed::Grid;
use super::plan::TileJob;
use super::{Blend, Progress, Stage};
use crate::image::Pixel;
use crate::warp::Border;
use crate::Result;
use rayon::prelude::*;

/// Points of the coarse grid the seams are found on, at most (OpenCV's stitcher: 0.1 MP).
pub(crate) const SEAM_PIXELS: usize = 100_000;
/// A small cost per unit of seam length: of two seams through equally good places, the
/// shorter.
const LENGTH: f64 = 1e-3;
/// How much busy places (large gradients) hide a seam.
const GRADIENT: f64 = 10.0;
/// The capacity tying a point to one side: more than any seam can cost.
const TIED: f64 = 1e9;

/// The image each point of a coarse grid of the canvas is taken from.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LabelMap {
    /// Grid point (a, b) is canvas pixel (off + step a, off + step b), off = (step - 1) / 2.
    pub step: usize,
    pub width: usize,
    pub height: usize,
    /// Image index per point, row-major; `u32::MAX` where no image covers it.
    pub labels: Vec<u32>,
}

impl LabelMap {
    fn off(&self) -> i64 {
        (self.step as i64 - 1) / 2
    }

    /// How much of canvas pixel (x, y) image `image` owns: the bilinear interpolation of the
    /// grid points' "taken from `image`" (grid indices clamped).
    #[cfg(test)]
    pub fn share(&self, image: usize, x: i64, y: i64) -> f32 {
        let mut out = [0.0];
        self.share_row(image, x, y, &[true], &mut out);
        out[0]
    }

    /// [`Self::share`] of canvas pixels x0 .. x0 + out.len() of row y where `mask` holds (0
    /// elsewhere), with the row's grid rows and weights found once.
    pub fn share_row(&self, image: usize, x0: i64, y: i64, mask: &[bool], out: &mut [f32]) {
        let s = self.step as f32;
        let off = self.off() as f32;
        let gy = ((y as f32 - off) / s).clamp(0.0, (self.height - 1) as f32);
        let ay = gy.floor() as usize;
        let by = (ay + 1).min(self.height - 1);
        let fy = gy - ay as f32;
        let w = self.width;
        let (top, bottom) = (&self.labels[ay * w..(ay + 1) * w], &self.labels[by * w..(by + 1) * w]);
        let id = image as u32;
        for (k, (o, &m)) in out.iter_mut().zip(mask).enumerate() {
            if !m {
                *o = 0.0;
                continue;
            }
            let gx = (((x0 + k as i64) as f32 - off) / s).clamp(0.0, (w - 1) as f32);
            let ax = gx.floor() as usize;
            let bx = (ax + 1).min(w - 1);
            let fx = gx - ax as f32;
            let is = |v: u32| (v == id) as u8 as f32;
            *o = (1.0 - fy) * ((1.0 - fx) * is(top[ax]) + fx * is(top[bx])) + fy * ((1.0 - fx) * is(bottom[ax]) + fx * is(bottom[bx]));
        }
    }
}

/// One image on the coarse grid.
struct Coarse {
    /// The grid points sampled (grid coordinates).
    area: Area,
    /// Colour with gains, `colour` values per point; mask; feather weight.
    values: Vec<f32>,
    mask: Vec<bool>,
    weight: Vec<f32>,
}

/// The grid step giving at most [`SEAM_PIXELS`] points.
fn seam_step(width: usize, height: usize) -> usize {
    let mut s = 1;
    while width.div_ceil(s) * height.div_ceil(s) > SEAM_PIXELS {
        s += 1;
    }
    s
}

/// Find the seams of the plan's images (gains as planned).
pub(crate) fn find<T: Pixel>(job: &TileJob<'_, T>, progress: Option<Progress>) -> Result<LabelMap> {
    let plan = job.plan;
    let colour = plan.colour;
    let step = seam_step(plan.width, plan.height);
    let off = (step as i64 - 1) / 2;
    let gw = (plan.width as i64 - 1 - off) as usize / step + 1;
    let gh = (plan.height as i64 - 1 - off) as usize / step + 1;
    let grid_area = Area::of_size(gw, gh);
    let s = step as i64;
    // Each image on the grid points of its bounding box.
    let coarse: Vec<Option<Coarse>> = plan
        .placed
        .par_iter()
        .zip(job.images)
        .enumerate()
        .map(|(i, (p, img))| {
            let r = p.reach_in(&plan.canvas());
            if r.is_empty() {
                return Ok(None);
            }
            let up = |v: i64| (v - off + s - 1).div_euclid(s);
            let area = Area::new(up(r.x0), up(r.y0), up(r.x1), up(r.y1)).intersect(&grid_area);
            if area.is_empty() {
                return Ok(None);
            }
            let grid = Grid { x0: off + s * area.x0, y0: off + s * area.y0, step, width: area.width(), height: area.height() };
            let smp = p.sample(img, &grid, Border::Transparent, plan.interpolation, true)?;
            let c = smp.values.channels();
            let g = plan.gains_f32[i];
            let inv = 1.0 / plan.full_range;
            let mut values = Vec::with_capacity(area.pixels() * colour);
            for px in smp.values.data().chunks_exact(c) {
                values.extend((0..colour).map(|ch| g[ch] * px[ch].to_f32() * inv));
            }
            Ok(Some(Coarse { area, values, mask: smp.mask, weight: smp.weight }))
        })
        .collect::<Result<_>>()?;
    // Start from the distance seams.
    let mut labels = vec![u32::MAX; gw * gh];
    let mut best = vec![0f32; gw * gh];
    for (i, c) in coarse.iter().enumerate() {
        let Some(c) = c else { continue };
        for (k, (&m, &w)) in c.mask.iter().zip(&c.weight).enumerate() {
            let (a, b) = (c.area.x0 as usize + k % c.area.width(), c.area.y0 as usize + k / c.area.width());
            if m && w > best[b * gw + a] {
                best[b * gw + a] = w;
                labels[b * gw + a] = i as u32;
            }
        }
    }
    let n = coarse.len();
    let pairs: Vec<(usize, usize)> = (0..n)
        .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
        .filter(|&(i, j)| match (&coarse[i], &coarse[j]) {
            (Some(a), Some(b)) => !a.area.intersect(&b.area).is_empty(),
            _ => false,
        })
        .collect();
    if let Some(p) = progress {
        p(Stage::Seams, 0, pairs.len());
    }
    let margin = match plan.blend {
        Blend::MultiBand { levels } => (1u32 << levels) as f32,
        _ => 0.0,
    };
    for (done, &(i, j)) in pairs.iter().enumerate() {
        let (a, b) = (coarse[i].as_ref().expect("paired"), coarse[j].as_ref().expect("paired"));
        cut_pair([(i, a), (j, b)], colour, margin, &mut labels, gw);
        if let Some(p) = progress {
            p(Stage::Seams, done + 1, pairs.len());
        }
    }
    Ok(LabelMap { step, width: gw, height: gh, labels })
}

impl Coarse {
    /// Index of grid point (a, b) in this image's arrays, if it samples it and covers it.
    fn at(&self, a: i64, b: i64) -> Option<usize> {
        if !self.area.contains(a, b) {
            return None;
        }
        let k = (b - self.area.y0) as usize * self.area.width() + (a - self.area.x0) as usize;
        self.mask[k].then_some(k)
    }
}

/// Re-divide between images `i` and `j` the grid points both cover and one of them owns, by a
/// minimum cut; points within `margin` canvas pixels of one's edge only go to the other.
fn cut_pair([(i, a), (j, b)]: [(usize, &Coarse); 2], colour: usize, margin: f32, labels: &mut [u32], gw: usize) {
    let area = a.area.intersect(&b.area);
    let aw = area.width();
    // The free points and their nodes.
    let mut node = vec![u32::MAX; area.pixels()];
    let mut points = Vec::new();
    for y in area.y0..area.y1 {
        for x in area.x0..area.x1 {
            let l = labels[y as usize * gw + x as usize];
            if (l == i as u32 || l == j as u32) && a.at(x, y).is_some() && b.at(x, y).is_some() {
                node[(y - area.y0) as usize * aw + (x - area.x0) as usize] = points.len() as u32;
                points.push((x, y));
            }
        }
    }
    if points.is_empty() {
        return;
    }
    let diff = |x: i64, y: i64| -> f64 {
        let (ka, kb) = (a.at(x, y).expect("covered"), b.at(x, y).expect("covered"));
        let (va, vb) = (&a.values[ka * colour..(ka + 1) * colour], &b.values[kb * colour..(kb + 1) * colour]);
        va.iter().zip(vb).map(|(p, q)| (p - q).abs() as f64).sum::<f64>() / colour as f64
    };
    let grad = |c: &Coarse, p: (i64, i64), q: (i64, i64)| -> Option<f64> {
        let (kp, kq) = (c.at(p.0, p.1)?, c.at(q.0, q.1)?);
        let (vp, vq) = (&c.values[kp * colour..(kp + 1) * colour], &c.values[kq * colour..(kq + 1) * colour]);
        Some(vp.iter().zip(vq).map(|(u, v)| (u - v).abs() as f64).sum::<f64>() / colour as f64)
    };
    let mut g = Graph::new(points.len());
    for (pi, &(x, y)) in points.iter().enumerate() {
        let (wa, wb) = (a.weight[a.at(x, y).expect("covered")], b.weight[b.at(x, y).expect("covered")]);
        if wa < margin && wb >= margin {
            g.add_terminal(pi, 0.0, TIED);
        } else if wb < margin && wa >= margin {
            g.add_terminal(pi, TIED, 0.0);
        }
        let dp = diff(x, y);
        for (dx, dy) in [(1, 0), (0, 1), (-1, 0), (0, -1)] {
            let (qx, qy) = (x + dx, y + dy);
            let inside = area.contains(qx, qy);
            let qn = if inside { node[(qy - area.y0) as usize * aw + (qx - area.x0) as usize] } else { u32::MAX };
            if qn != u32::MAX {
                // A free neighbour: each edge once, from its left or upper end.
                if dx + dy > 0 {
                    let dq = diff(qx, qy);
                    let gsum = grad(a, (x, y), (qx, qy)).unwrap_or(0.0) + grad(b, (x, y), (qx, qy)).unwrap_or(0.0);
                    let c = LENGTH + (dp + dq) / (1.0 + GRADIENT * 0.5 * gsum);
                    g.add_edge(pi, qn as usize, c, c);
                }
                continue;
            }
            if qx < 0 || qy < 0 || qx as usize >= gw || qy as usize >= labels.len() / gw {
                continue;
            }
            // A fixed neighbour ties p to its side by the cost of a seam between them.
            let l = labels[qy as usize * gw + qx as usize];
            let c = LENGTH + 2.0 * dp;
            if l == i as u32 && a.at(qx, qy).is_some() {
                g.add_terminal(pi, c, 0.0);
            } else if l == j as u32 && b.at(qx, qy).is_some() {
                g.add_terminal(pi, 0.0, c);
            }
        }
    }
    g.max_flow();
    for (pi, &(x, y)) in points.iter().enumerate() {
        labels[y as usize * gw + x as usize] = if g.source_side(pi) { i as u32 } else { j as u32 };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shares_interpolate_the_labels() {
        // Step 2: points at canvas 0, 2, 4 (off 0).
        let m = LabelMap { step: 2, width: 3, height: 1, labels: vec![0, 1, 1] };
        assert_eq!(m.share(0, 0, 0), 1.0);
        assert_eq!(m.share(0, 1, 0), 0.5);
        assert_eq!(m.share(1, 1, 0), 0.5);
        assert_eq!(m.share(1, 3, 0), 1.0);
        // Beyond the last point: clamped.
        assert_eq!(m.share(1, 9, 0), 1.0);
    }

    #[test]
    fn the_step_keeps_the_grid_small() {
        assert_eq!(seam_step(300, 300), 1);
        assert_eq!(seam_step(800, 739), 3);
        let s = seam_step(40_000, 30_000);
        assert!(40_000usize.div_ceil(s) * 30_000usize.div_ceil(s) <= SEAM_PIXELS);
    }
}
