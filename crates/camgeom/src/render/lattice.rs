//! Visibility on a lattice of samples (an ideal pinhole camera, a parallel camera): the samples
//! are the grid points (i, j) of sample space, where a triangle's edge functions and its depth
//! plane are affine in (i, j). Triangles are binned into tiles of [`LATTICE_TILE`] samples; each
//! tile, in parallel, walks its triangles in order over the rows of their bounding boxes (each
//! row first cut to the triangle, with a margin), with every plane taken relative to the tile's
//! corner in f64, and keeps per sample the nearest triangle (largest q) in a depth buffer that
//! stays in cache. The per-sample test is the exact f64 edge test: a shared edge has exactly
//! opposite values in its two triangles, so meshes stay watertight.

use super::camera::RayModel;
use super::grid::{Lattice, LATTICE_TILE as T};
use super::raster::{bin, plane_bbox, SharedMut, TriSetup};
use crate::simd::Isa;
use rayon::prelude::*;

const IDENTITY: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// Boxes wider than this many samples have each row's span cut to the triangle first.
const NARROW_ABOVE: u32 = 8;

/// The inclusive box (i0, j0, i1, j1) of the samples the triangle with camera-frame vertices
/// `v` may cover, or `None`.
fn sample_box(v: &[[f64; 3]; 3], l: &Lattice, model: RayModel) -> Option<[u32; 4]> {
    let p = v.map(|x| l.point(&x, model));
    let b = plane_bbox(&p, &IDENTITY, model == RayModel::Central)?;
    let (w, h) = ((l.size[0] - 1) as f64, (l.size[1] - 1) as f64);
    let (i0, j0) = (b[0].ceil().max(0.0), b[1].ceil().max(0.0));
    let (i1, j1) = (b[2].floor().min(w), b[3].floor().min(h));
    (i0 <= i1 && j0 <= j1).then_some([i0 as u32, j0 as u32, i1 as u32, j1 as u32])
}

/// A triangle's three edge planes and its depth plane over one tile, relative to the tile's
/// corner: value = a x + (b y + c) at tile sample (x, y).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Planes {
    pub a: [f64; 4],
    pub b: [f64; 4],
    pub c: [f64; 4],
}

impl Planes {
    /// The planes of set-up `s` (sample space) with depth plane `q`, for the tile whose corner is
    /// sample (ox, oy). Every step is an odd function of an edge vector, so an edge shared by two
    /// triangles keeps exactly opposite values in both.
    #[inline]
    pub fn new(s: &TriSetup, q: &[f64; 3], ox: f64, oy: f64) -> Self {
        let mut p = Planes { a: [0.0; 4], b: [0.0; 4], c: [0.0; 4] };
        for k in 0..4 {
            let n = if k < 3 { &s.n[k] } else { q };
            p.a[k] = n[0];
            p.b[k] = n[1];
            p.c[k] = n[0] * ox + n[1] * oy + n[2];
        }
        p
    }

    /// The columns of a row whose edge offsets are `rb`, within [x0, x1]: (lo, hi) that the
    /// triangle may cover (cut by the edges with a margin far above the rounding of the cut),
    /// and (in_lo, in_hi) where every edge is >= 0 beyond doubt (by the same margin), so only
    /// the samples between the two need the edge test (`in_lo > in_hi` when none are sure);
    /// `None` if the row misses the triangle.
    #[inline(always)]
    fn row_span(&self, rb: &[f64; 4], x0: u32, x1: u32) -> Option<(u32, u32, u32, u32)> {
        let (mut lo, mut hi) = (x0 as f64, x1 as f64);
        let (mut ilo, mut ihi) = (lo, hi);
        for (&a, &r) in self.a.iter().zip(rb).take(3) {
            if a != 0.0 {
                let t = -r / a;
                let m = 1e-9 * (1.0 + t.abs());
                if a > 0.0 {
                    lo = lo.max((t - m).floor());
                    ilo = ilo.max((t + m).ceil());
                } else {
                    hi = hi.min((t + m).ceil());
                    ihi = ihi.min((t - m).floor());
                }
            } else if !(r >= 0.0) {
                // A zero slope: the edge's value is r at every sample of the row, exactly.
                return None;
            }
        }
        if !(lo <= hi) {
            return None;
        }
        let (ilo, ihi) = (ilo.max(lo), ihi.min(hi));
        if ilo <= ihi {
            Some((lo as u32, hi as u32, ilo as u32, ihi as u32))
        } else {
            Some((lo as u32, hi as u32, 1, 0))
        }
    }
}

/// The near distance of a central camera with `near` > 0, over one tile: a sample at distance
/// |d| / q (d = (x, y, 1) on the ideal plane) is drawn only beyond `near`, q^2 near^2 < |d|^2.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Near {
    /// Face coordinates of the tile's samples: (x, y) = (ma x + (mb y + mc)) per axis.
    pub ma: [f64; 2],
    pub mb: [f64; 2],
    pub mc: [f64; 2],
    pub near2: f64,
}

impl Near {
    fn new(l: &Lattice, ox: f64, oy: f64, near: f64) -> Self {
        let m = &l.m;
        Near {
            ma: [m[0][0], m[1][0]],
            mb: [m[0][1], m[1][1]],
            mc: [0, 1].map(|k| m[k][0] * ox + m[k][1] * oy + m[k][2]),
            near2: near * near,
        }
    }
}

/// What one tile draws a triangle into: its depth values and triangle ids, row-major with rows
/// of [`T`] samples.
pub(crate) struct TileBuf {
    pub zb: Vec<f64>,
    pub id: Vec<u32>,
}

impl TileBuf {
    pub fn new() -> Self {
        TileBuf { zb: vec![0.0; T * T], id: vec![u32::MAX; T * T] }
    }

    fn clear(&mut self, z: f64) {
        self.zb.fill(z);
        self.id.fill(u32::MAX);
    }
}

/// Draw triangle `tri` (planes `p`) over tile rows y0..=y1, columns x0..=x1: every sample with
/// all three edges >= 0 and q above its depth value (and, with `near`, beyond it) takes q and
/// `tri`. Every version compiles the same source (no fused multiply-adds), so they agree bit
/// for bit.
#[inline]
pub(crate) fn draw(isa: Isa, p: &Planes, near: Option<&Near>, bx: [u32; 4], tri: u32, buf: &mut TileBuf) {
    match isa {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: Isa::Avx2 is only chosen after detecting AVX2 and FMA on this CPU.
        Isa::Avx2 => unsafe { draw_avx2(p, near, bx, tri, buf) },
        _ => draw_body(p, near, bx, tri, buf),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn draw_avx2(p: &Planes, near: Option<&Near>, bx: [u32; 4], tri: u32, buf: &mut TileBuf) {
    draw_body(p, near, bx, tri, buf)
}

#[inline(always)]
fn draw_body(p: &Planes, near: Option<&Near>, [x0, y0, x1, y1]: [u32; 4], tri: u32, buf: &mut TileBuf) {
    let cut = x1 - x0 + 1 > NARROW_ABOVE;
    for y in y0..=y1 {
        let yf = y as f64;
        let rb = [0, 1, 2, 3].map(|k| p.b[k] * yf + p.c[k]);
        let (xl, xr, il, ir) = if cut {
            match p.row_span(&rb, x0, x1) {
                Some(s) => s,
                None => continue,
            }
        } else {
            (x0, x1, 1, 0)
        };
        let row = y as usize * T;
        let fy = near.map(|n| [0, 1].map(|k| n.mb[k] * yf + n.mc[k]));
        let mut run = |from: u32, to: u32, test: bool| {
            if from > to {
                return;
            }
            let zb = &mut buf.zb[row + from as usize..=row + to as usize];
            let id = &mut buf.id[row + from as usize..=row + to as usize];
            match (near, fy) {
                (Some(n), Some(fy)) => {
                    for (k, (z, i)) in zb.iter_mut().zip(id.iter_mut()).enumerate() {
                        let xf = (from as usize + k) as f64;
                        let q = p.a[3] * xf + rb[3];
                        let (fx0, fx1) = (n.ma[0] * xf + fy[0], n.ma[1] * xf + fy[1]);
                        let beyond = q * q * n.near2 < fx0 * fx0 + fx1 * fx1 + 1.0;
                        let inside = !test || ((p.a[0] * xf + rb[0] >= 0.0) & (p.a[1] * xf + rb[1] >= 0.0) & (p.a[2] * xf + rb[2] >= 0.0));
                        let take = inside & (q > *z) & beyond;
                        *z = if take { q } else { *z };
                        *i = if take { tri } else { *i };
                    }
                }
                _ if test => {
                    for (k, (z, i)) in zb.iter_mut().zip(id.iter_mut()).enumerate() {
                        let xf = (from as usize + k) as f64;
                        let q = p.a[3] * xf + rb[3];
                        let inside = (p.a[0] * xf + rb[0] >= 0.0) & (p.a[1] * xf + rb[1] >= 0.0) & (p.a[2] * xf + rb[2] >= 0.0);
                        let take = inside & (q > *z);
                        *z = if take { q } else { *z };
                        *i = if take { tri } else { *i };
                    }
                }
                _ => {
                    for (k, (z, i)) in zb.iter_mut().zip(id.iter_mut()).enumerate() {
                        let q = p.a[3] * (from as usize + k) as f64 + rb[3];
                        let take = q > *z;
                        *z = if take { q } else { *z };
                        *i = if take { tri } else { *i };
                    }
                }
            }
        };
        if il > ir {
            run(xl, xr, true);
        } else {
            if il > xl {
                run(xl, il - 1, true);
            }
            run(il, ir, false);
            run(ir + 1, xr, true);
        }
    }
}

/// The triangle each sample sees, in sample order, into `ids` (resized; `u32::MAX` where none).
/// `setups` are in sample space, `verts_cam` in the camera frame.
pub(crate) fn visibility(
    l: &Lattice,
    model: RayModel,
    verts_cam: &[[[f64; 3]; 3]],
    setups: &[Option<TriSetup>],
    near: f64,
    isa: Isa,
    ids: &mut Vec<u32>,
) {
    let [sw, sh] = l.size;
    let n_tiles = l.tiles[0] * l.tiles[1];
    let boxes: Vec<Option<[u32; 4]>> =
        setups.par_iter().zip(verts_cam.par_iter()).map(|(s, v)| s.as_ref().and_then(|_| sample_box(v, l, model))).collect();
    let (start, entries) = bin::<u32>(setups.len(), n_tiles, |t, push| {
        if let Some(b) = boxes[t] {
            let tt = T as u32;
            for ty in b[1] / tt..=b[3] / tt {
                for tx in b[0] / tt..=b[2] / tt {
                    push(ty as usize * l.tiles[0] + tx as usize, t as u32);
                }
            }
        }
    });
    ids.resize(sw * sh, u32::MAX);
    let out = SharedMut(ids.as_mut_ptr());
    // Central cameras draw only what is in front (q = 1 / hit > 0).
    let z0 = match model {
        RayModel::Central => 0.0,
        RayModel::Parallel => f64::NEG_INFINITY,
    };
    let with_near = model == RayModel::Central && near > 0.0;
    (0..n_tiles).into_par_iter().for_each_init(TileBuf::new, |buf, tile| {
        let (tx, ty) = (tile % l.tiles[0], tile / l.tiles[0]);
        let (ox, oy) = (tx * T, ty * T);
        let (tw, th) = (T.min(sw - ox), T.min(sh - oy));
        buf.clear(z0);
        let nearp = with_near.then(|| Near::new(l, ox as f64, oy as f64, near));
        for &t in &entries[start[tile]..start[tile + 1]] {
            let (Some(s), Some(b)) = (&setups[t as usize], boxes[t as usize]) else {
                continue;
            };
            let (ox32, oy32) = (ox as u32, oy as u32);
            let bx = [
                b[0].max(ox32) - ox32,
                b[1].max(oy32) - oy32,
                b[2].min(ox32 + tw as u32 - 1) - ox32,
                b[3].min(oy32 + th as u32 - 1) - oy32,
            ];
            let p = Planes::new(s, &s.q_plane(model), ox as f64, oy as f64);
            draw(isa, &p, nearp.as_ref(), bx, t, buf);
        }
        for y in 0..th {
            // SAFETY: tile (tx, ty) alone writes samples ox..ox + tw of rows oy..oy + th.
            unsafe {
                std::ptr::copy_nonoverlapping(buf.id.as_ptr().add(y * T), out.get().add((oy + y) * sw + ox), tw);
            }
        }
    });
}
