//! Visibility for samples scattered by a lens, binned on the faces of the ideal image plane
//! ([`Binned`]): each triangle goes to the tiles its projected box covers; each tile, in
//! parallel, tests its triangles against the samples of the cells under their boxes (a
//! contiguous range of sorted samples per cell row), with the exact
//! edge functions on each sample's own ray, in f64.

use super::camera::RayModel;
use super::grid::{Binned, Face, TILE};
use super::raster::{bin, plane_bbox, TriSetup};
use crate::simd::Isa;
use rayon::prelude::*;

/// Boxes wider than this many cells have each cell row cut to the projected triangle first.
const NARROW_ABOVE: usize = 6;

/// A triangle's cells on one face: its index and the inclusive cell ranges along u and v.
#[derive(Debug, Clone, Copy, Default)]
struct Entry {
    tri: u32,
    a: [u32; 2],
    b: [u32; 2],
}

/// A triangle's edge vectors and its depth plane: value = (n0 x + n1 y) + n2 z.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Planes {
    pub n: [[f64; 3]; 4],
}

impl Planes {
    pub fn new(s: &TriSetup, q: &[f64; 3]) -> Self {
        Planes { n: [s.n[0], s.n[1], s.n[2], *q] }
    }
}

/// The rays of sorted samples, one slice per coordinate.
pub(crate) struct Rays<'a> {
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub z: &'a [f64],
}

/// Test sorted samples `p0..p1` against a triangle: every sample with all three edges >= 0 and q
/// above its depth value `zb[p - base]` (and below `q_max`) takes q and `tri`. Every version
/// compiles the same source (no fused multiply-adds), so they agree bit for bit.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) fn draw_range(
    isa: Isa,
    pl: &Planes,
    rays: &Rays<'_>,
    range: [usize; 2],
    base: usize,
    q_max: f64,
    tri: u32,
    zb: &mut [f64],
    id: &mut [u32],
) {
    match isa {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: Isa::Avx2 is only chosen after detecting AVX2 and FMA on this CPU.
        Isa::Avx2 => unsafe { draw_range_avx2(pl, rays, range, base, q_max, tri, zb, id) },
        _ => draw_range_body(pl, rays, range, base, q_max, tri, zb, id),
    }
}

#[cfg(target_arch = "x86_64")]
#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "avx2,fma")]
unsafe fn draw_range_avx2(
    pl: &Planes,
    rays: &Rays<'_>,
    range: [usize; 2],
    base: usize,
    q_max: f64,
    tri: u32,
    zb: &mut [f64],
    id: &mut [u32],
) {
    draw_range_body(pl, rays, range, base, q_max, tri, zb, id)
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn draw_range_body(pl: &Planes, rays: &Rays<'_>, [p0, p1]: [usize; 2], base: usize, q_max: f64, tri: u32, zb: &mut [f64], id: &mut [u32]) {
    let (xs, ys, zs) = (&rays.x[p0..p1], &rays.y[p0..p1], &rays.z[p0..p1]);
    let (zb, id) = (&mut zb[p0 - base..p1 - base], &mut id[p0 - base..p1 - base]);
    let n = &pl.n;
    for k in 0..xs.len() {
        let (x, y, z) = (xs[k], ys[k], zs[k]);
        let e0 = (n[0][0] * x + n[0][1] * y) + n[0][2] * z;
        let e1 = (n[1][0] * x + n[1][1] * y) + n[1][2] * z;
        let e2 = (n[2][0] * x + n[2][1] * y) + n[2][2] * z;
        let q = (n[3][0] * x + n[3][1] * y) + n[3][2] * z;
        let take = e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0 && q > zb[k] && q < q_max;
        zb[k] = if take { q } else { zb[k] };
        id[k] = if take { tri } else { id[k] };
    }
}

/// The triangle's vertices projected on `face`, when all three are in front of it (then its
/// projection is the triangle of these points); `None` otherwise.
#[inline]
fn projected(v: &[[f64; 3]; 3], face: &Face, model: RayModel) -> Option<[[f64; 2]; 3]> {
    use super::grid::dot;
    match model {
        RayModel::Parallel => Some(v.map(|p| [p[0], p[1]])),
        RayModel::Central => {
            let [u, vv, n] = &face.axes;
            let mut q = [[0.0; 2]; 3];
            for (qi, p) in q.iter_mut().zip(v) {
                let w = dot(p, n);
                if !(w > 0.0) {
                    return None;
                }
                *qi = [dot(p, u) / w, dot(p, vv) / w];
            }
            Some(q)
        }
    }
}

/// The u-extent of triangle `q` within the band lo <= v <= hi (widened by the rounding margin),
/// or `None` if it misses the band.
#[inline]
fn row_span(q: &[[f64; 2]; 3], lo: f64, hi: f64) -> Option<(f64, f64)> {
    let m = |x: f64| 1e-9 * (1.0 + x.abs());
    let (lo, hi) = (lo - m(lo), hi + m(hi));
    let (mut u0, mut u1) = (f64::INFINITY, f64::NEG_INFINITY);
    for i in 0..3 {
        let (p, r) = (q[i], q[(i + 1) % 3]);
        if p[1] >= lo && p[1] <= hi {
            u0 = u0.min(p[0]);
            u1 = u1.max(p[0]);
        }
        for line in [lo, hi] {
            if (p[1] - line) * (r[1] - line) < 0.0 {
                let t = (line - p[1]) / (r[1] - p[1]);
                let u = p[0] + t * (r[0] - p[0]);
                u0 = u0.min(u);
                u1 = u1.max(u);
            }
        }
    }
    (u0 <= u1).then(|| (u0 - m(u0), u1 + m(u1)))
}

/// The nearest triangle of every sample with a ray, in sorted order, into `ids` (resized;
/// `u32::MAX` where no triangle is hit). `setups[t]` is `None` for triangles not drawn;
/// `verts_cam[t]` are triangle t's camera-frame vertices.
pub(crate) fn visibility(
    grid: &Binned,
    model: RayModel,
    verts_cam: &[[[f64; 3]; 3]],
    setups: &[Option<TriSetup>],
    near: f64,
    isa: Isa,
    ids: &mut Vec<u32>,
) {
    let n_tiles = grid.tiles.len();
    let central = model == RayModel::Central;
    let (start, entries) = bin::<Entry>(setups.len(), n_tiles, |t, push| {
        if setups[t].is_none() {
            return;
        }
        for face in &grid.faces {
            let Some(bb) = plane_bbox(&verts_cam[t], &face.axes, central) else {
                continue;
            };
            let (Some(a), Some(b)) = (face.cell_range(0, bb[0], bb[2]), face.cell_range(1, bb[1], bb[3])) else {
                continue;
            };
            for tb in b.0 / TILE..=b.1 / TILE {
                for ta in a.0 / TILE..=a.1 / TILE {
                    push(
                        face.tile_base + tb * face.tiles[0] + ta,
                        Entry { tri: t as u32, a: [a.0 as u32, a.1 as u32], b: [b.0 as u32, b.1 as u32] },
                    );
                }
            }
        }
    });

    // Each triangle's planes, built once rather than once per tile it reaches.
    let planes: Vec<Option<Planes>> = setups.par_iter().map(|s| s.as_ref().map(|s| Planes::new(s, &s.q_plane(model)))).collect();
    let n = grid.len();
    ids.resize(n, u32::MAX);
    // Each tile owns its contiguous range of samples (and writes all of it: the buffer is reused).
    let mut work = Vec::with_capacity(n_tiles);
    let mut rest = &mut ids[..];
    for (ti, tile) in grid.tiles.iter().enumerate() {
        let (mine, r) = std::mem::take(&mut rest).split_at_mut(tile.end - tile.start);
        rest = r;
        if !mine.is_empty() {
            work.push((ti, mine));
        }
    }
    let rays = Rays { x: &grid.sorted[0], y: &grid.sorted[1], z: &grid.sorted[2] };
    // Central cameras draw only what is in front (q = 1 / distance > 0) and beyond `near`.
    let (z0, q_max) = match model {
        RayModel::Central if near > 0.0 => (0.0, 1.0 / near),
        RayModel::Central => (0.0, f64::INFINITY),
        RayModel::Parallel => (f64::NEG_INFINITY, f64::INFINITY),
    };
    work.into_par_iter().for_each_init(
        || (Vec::<f64>::new(), Vec::<u32>::new()),
        |(zb, id), (ti, out)| {
            let tile = &grid.tiles[ti];
            let len = tile.end - tile.start;
            zb.clear();
            zb.resize(len + 8, z0);
            id.clear();
            id.resize(len + 8, u32::MAX);
            let face = &grid.faces[tile.face];
            let (a_lo, b_lo) = (tile.t[0] * TILE, tile.t[1] * TILE);
            let (a_hi, b_hi) = (a_lo + TILE - 1, b_lo + TILE - 1);
            for e in &entries[start[ti]..start[ti + 1]] {
                let (a0, a1) = ((e.a[0] as usize).max(a_lo), (e.a[1] as usize).min(a_hi));
                let (b0, b1) = ((e.b[0] as usize).max(b_lo), (e.b[1] as usize).min(b_hi));
                if a0 > a1 || b0 > b1 {
                    continue;
                }
                let pl = planes[e.tri as usize].as_ref().expect("binned triangles are set up");
                let proj = (e.a[1] - e.a[0] > NARROW_ABOVE as u32).then(|| projected(&verts_cam[e.tri as usize], face, model)).flatten();
                for b in b0..=b1 {
                    let (mut ra0, mut ra1) = (a0, a1);
                    if let Some(q) = &proj {
                        let lo = face.origin[1] + b as f64 * face.cell[1];
                        let Some((u0, u1)) = row_span(q, lo, lo + face.cell[1]) else {
                            continue;
                        };
                        let Some((c0, c1)) = face.cell_range(0, u0, u1) else {
                            continue;
                        };
                        ra0 = ra0.max(c0);
                        ra1 = ra1.min(c1);
                        if ra0 > ra1 {
                            continue;
                        }
                    }
                    let c0 = face.cell_index(ra0, b);
                    let c1 = c0 + (ra1 - ra0);
                    let (p0, p1) = (grid.cell_start[c0] as usize, grid.cell_start[c1 + 1] as usize);
                    if p0 < p1 {
                        draw_range(isa, pl, &rays, [p0, p1], tile.start, q_max, e.tri, zb, id);
                    }
                }
            }
            out.copy_from_slice(&id[..len]);
        },
    );
}
