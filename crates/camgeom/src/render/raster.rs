//! Visibility: which triangle each sample sees, and at what distance.
//!
//! A triangle with camera-frame vertices V0, V1, V2 is set up once as three edge vectors
//! N_i = V_j x V_k ((i, j, k) cyclic). For a central ray d, E_i = N_i . d is det(V_j, V_k, d):
//! d passes through the triangle, in front of the camera, exactly when the three E_i have the
//! sign of det(V0, V1, V2), and then E_i / sum(E) are the barycentric coordinates of the hit
//! point (perspective-correct by construction) and the distance along the unit ray is
//! |det| / |sum(E)|. A parallel ray starting at (x, y, 0) is the same with V_i replaced by
//! (X_i, Y_i, 1) and d by (x, y, 1): then E_i / sum(E) are the affine barycentrics and the
//! depth is their blend of the vertices' Z. A shared edge gives exactly opposite E in its two
//! triangles (the cross product and dot product are exactly antisymmetric in floating point), so
//! meshes render without cracks.

use super::camera::RayModel;
use super::grid::{dot, Face, SampleGrid, TILE};
use rayon::prelude::*;

/// A triangle ready for the per-sample test: sign-normalised edge vectors (inside iff every
/// E_i = n_i . ray >= 0), and the depth key (a + E . c) / sum(E).
#[derive(Debug, Clone, Copy)]
pub(crate) struct TriSetup {
    pub n: [[f64; 3]; 3],
    pub a: f64,
    pub c: [f64; 3],
}

#[inline(always)]
pub(crate) fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

impl TriSetup {
    /// The set-up of a triangle with camera-frame vertices `v`; `None` for a degenerate one (its
    /// plane through the camera centre, or zero area seen along parallel rays) and, with
    /// `cull_back`, for one seen from the back (front: counter-clockwise, normal
    /// (v1 - v0) x (v2 - v0) towards the camera).
    #[inline]
    pub fn new(v: &[[f64; 3]; 3], model: RayModel, cull_back: bool) -> Option<Self> {
        let w = match model {
            RayModel::Central => *v,
            RayModel::Parallel => [
                [v[0][0], v[0][1], 1.0],
                [v[1][0], v[1][1], 1.0],
                [v[2][0], v[2][1], 1.0],
            ],
        };
        let n = [
            cross(&w[1], &w[2]),
            cross(&w[2], &w[0]),
            cross(&w[0], &w[1]),
        ];
        let det = dot(&w[0], &n[0]);
        if det == 0.0 || !det.is_finite() || (cull_back && det > 0.0) {
            return None;
        }
        let s = det.signum();
        let n = n.map(|e| e.map(|x| x * s));
        Some(match model {
            RayModel::Central => TriSetup {
                n,
                a: det.abs(),
                c: [0.0; 3],
            },
            RayModel::Parallel => TriSetup {
                n,
                a: 0.0,
                c: [v[0][2], v[1][2], v[2][2]],
            },
        })
    }

    /// (E_0, E_1, E_2) for a ray.
    #[inline(always)]
    pub fn edges(&self, d: &[f64; 3]) -> [f64; 3] {
        [dot(&self.n[0], d), dot(&self.n[1], d), dot(&self.n[2], d)]
    }

    /// The depth key (distance along a central unit ray, Z for a parallel one) from edge values.
    #[inline(always)]
    pub fn key(&self, e: &[f64; 3]) -> f64 {
        (self.a + e[0] * self.c[0] + e[1] * self.c[1] + e[2] * self.c[2]) / (e[0] + e[1] + e[2])
    }
}

/// A triangle's cells on one face: its index and the inclusive cell ranges along u and v.
#[derive(Debug, Clone, Copy)]
struct Entry {
    tile: u32,
    tri: u32,
    a: [u32; 2],
    b: [u32; 2],
}

/// Bounding box (lo_u, lo_v, hi_u, hi_v) on `face` of the part of the triangle its rays can
/// reach, or `None` if none.
#[inline]
fn face_bbox(v: &[[f64; 3]; 3], face: &Face, model: RayModel) -> Option<[f64; 4]> {
    let [u, vv, n] = &face.axes;
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    let mut grow = |p: [f64; 2]| {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    };
    match model {
        RayModel::Parallel => {
            for p in v {
                grow([p[0], p[1]]);
            }
        }
        RayModel::Central => {
            let w = [dot(&v[0], n), dot(&v[1], n), dot(&v[2], n)];
            if w.iter().all(|&x| x <= 0.0) {
                return None;
            }
            let mut to_inf = [[false; 2]; 2]; // [axis][0 = -inf, 1 = +inf]
            for i in 0..3 {
                if w[i] > 0.0 {
                    grow([dot(&v[i], u) / w[i], dot(&v[i], vv) / w[i]]);
                }
                let j = (i + 1) % 3;
                // Where an edge leaves the front half-space its projection runs off to infinity
                // in the direction of the crossing point (a crossing at the face's own axis
                // stays finite: the edge then projects onto its front end's coordinates).
                if (w[i] > 0.0) != (w[j] > 0.0) {
                    let t = w[i] / (w[i] - w[j]);
                    let q = [
                        v[i][0] + t * (v[j][0] - v[i][0]),
                        v[i][1] + t * (v[j][1] - v[i][1]),
                        v[i][2] + t * (v[j][2] - v[i][2]),
                    ];
                    for (k, ax) in [u, vv].into_iter().enumerate() {
                        let c = dot(&q, ax);
                        if c > 0.0 {
                            to_inf[k][1] = true;
                        } else if c < 0.0 {
                            to_inf[k][0] = true;
                        }
                    }
                }
            }
            for k in 0..2 {
                if to_inf[k][0] {
                    lo[k] = f64::NEG_INFINITY;
                }
                if to_inf[k][1] {
                    hi[k] = f64::INFINITY;
                }
            }
        }
    }
    if !(lo[0] <= hi[0] && lo[1] <= hi[1]) {
        return None;
    }
    // A sample on the box's edge must not fall out of it by the rounding of its own coordinates.
    let m = |x: f64| 1e-9 * (1.0 + x.abs());
    Some([
        lo[0] - m(lo[0]),
        lo[1] - m(lo[1]),
        hi[0] + m(hi[0]),
        hi[1] + m(hi[1]),
    ])
}

/// The triangle's vertices projected on `face`, when all three are in front of it (then its
/// projection is the triangle of these points); `None` otherwise.
#[inline]
fn projected(v: &[[f64; 3]; 3], face: &Face, model: RayModel) -> Option<[[f64; 2]; 3]> {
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

/// The nearest triangle and its depth key for every sample with a ray, in sorted order, into
/// `keys` and `ids` (resized; `u32::MAX` and infinity where no triangle is hit). `setups[t]` is `None` for triangles not
/// drawn; `verts_cam[t]` are triangle t's camera-frame vertices.
pub(crate) fn visibility(
    grid: &SampleGrid,
    verts_cam: &[[[f64; 3]; 3]],
    setups: &[Option<TriSetup>],
    near: f64,
    keys: &mut Vec<f64>,
    ids: &mut Vec<u32>,
) {
    let n_tiles = grid.tiles.len();
    // Bin: every drawn triangle into the tiles its box covers, in triangle order per tile.
    const CHUNK: usize = 2048;
    let chunks: Vec<Vec<Entry>> = setups
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(ci, chunk)| {
            let mut out = Vec::new();
            for (k, s) in chunk.iter().enumerate() {
                if s.is_none() {
                    continue;
                }
                let t = ci * CHUNK + k;
                for face in &grid.faces {
                    let Some(bb) = face_bbox(&verts_cam[t], face, grid.model) else {
                        continue;
                    };
                    let (Some(a), Some(b)) = (
                        face.cell_range(0, bb[0], bb[2]),
                        face.cell_range(1, bb[1], bb[3]),
                    ) else {
                        continue;
                    };
                    for tb in b.0 / TILE..=b.1 / TILE {
                        for ta in a.0 / TILE..=a.1 / TILE {
                            out.push(Entry {
                                tile: (face.tile_base + tb * face.tiles[0] + ta) as u32,
                                tri: t as u32,
                                a: [a.0 as u32, a.1 as u32],
                                b: [b.0 as u32, b.1 as u32],
                            });
                        }
                    }
                }
            }
            out
        })
        .collect();
    let mut start = vec![0usize; n_tiles + 1];
    for e in chunks.iter().flatten() {
        start[e.tile as usize + 1] += 1;
    }
    for i in 0..n_tiles {
        start[i + 1] += start[i];
    }
    let mut next = start.clone();
    let mut entries = vec![
        Entry {
            tile: 0,
            tri: 0,
            a: [0; 2],
            b: [0; 2]
        };
        start[n_tiles]
    ];
    for e in chunks.iter().flatten() {
        let p = &mut next[e.tile as usize];
        entries[*p] = *e;
        *p += 1;
    }
    drop(chunks);

    let n = grid.sorted.len();
    keys.resize(n, f64::INFINITY);
    ids.resize(n, u32::MAX);
    // Each tile owns its contiguous range of samples (and clears it: the buffers are reused).
    let mut work = Vec::with_capacity(n_tiles);
    let (mut kr, mut ir) = (&mut keys[..], &mut ids[..]);
    for (ti, tile) in grid.tiles.iter().enumerate() {
        let len = tile.end - tile.start;
        let (k, krest) = std::mem::take(&mut kr).split_at_mut(len);
        let (i, irest) = std::mem::take(&mut ir).split_at_mut(len);
        kr = krest;
        ir = irest;
        if len > 0 {
            work.push((ti, k, i));
        }
    }
    work.into_par_iter().for_each(|(ti, zb, id)| {
        zb.fill(f64::INFINITY);
        id.fill(u32::MAX);
        let tile = &grid.tiles[ti];
        let face = &grid.faces[tile.face];
        let (a_lo, b_lo) = (tile.t[0] * TILE, tile.t[1] * TILE);
        let (a_hi, b_hi) = (a_lo + TILE - 1, b_lo + TILE - 1);
        for e in &entries[start[ti]..start[ti + 1]] {
            let s = setups[e.tri as usize]
                .as_ref()
                .expect("binned triangles are set up");
            let (a0, a1) = ((e.a[0] as usize).max(a_lo), (e.a[1] as usize).min(a_hi));
            let (b0, b1) = ((e.b[0] as usize).max(b_lo), (e.b[1] as usize).min(b_hi));
            if a0 > a1 || b0 > b1 {
                continue;
            }
            let proj = projected(&verts_cam[e.tri as usize], face, grid.model);
            for b in b0..=b1 {
                // Only the cells of this row the projected triangle reaches.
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
                let (p0, p1) = (
                    grid.cell_start[c0] as usize,
                    grid.cell_start[c1 + 1] as usize,
                );
                for p in p0..p1 {
                    let d = &grid.sorted[p];
                    let e0 = dot(&s.n[0], d);
                    if e0 < 0.0 {
                        continue;
                    }
                    let e1 = dot(&s.n[1], d);
                    if e1 < 0.0 {
                        continue;
                    }
                    let e2 = dot(&s.n[2], d);
                    if e2 < 0.0 {
                        continue;
                    }
                    if !(e0 + e1 + e2 > 0.0) {
                        continue;
                    }
                    let key = s.key(&[e0, e1, e2]);
                    let k = p - tile.start;
                    if key < zb[k] && key > near {
                        zb[k] = key;
                        id[k] = e.tri;
                    }
                }
            }
        }
    });
}
