//! Visibility on a lattice of samples (an ideal pinhole camera, a parallel camera): the samples
//! are the grid points (i, j) of sample space, where a triangle's edge functions and its depth
//! plane are affine in (i, j). Triangles are binned into tiles of [`LATTICE_TILE`] samples; each
//! tile, in parallel, walks its triangles in order over the rows of their bounding boxes (each
//! row first cut to the triangle, with a margin), with every plane taken relative to the tile's
//! corner in f64, and keeps per sample the nearest triangle (largest q) in a depth buffer that
//! stays in cache, eight samples a step; the tile's result goes straight to its consumer (the
//! shading, while it is still in cache). The per-sample test is the exact f64 edge test: a
//! shared edge has exactly opposite values in its two triangles, so meshes stay watertight.

use super::camera::RayModel;
use super::grid::{Lattice, LATTICE_TILE as T};
use super::raster::{bin, plane_bbox, TriSetup};
use crate::simd::Isa;
use rayon::prelude::*;

const IDENTITY: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// Boxes wider than this many samples have each row's span cut to the triangle first.
const NARROW_ABOVE: u32 = 8;

/// The inclusive box (i0, j0, i1, j1) of the samples the triangle with camera-frame vertices
/// `v` may cover, or `None`.
fn sample_box(v: &[[f64; 3]; 3], l: &Lattice, model: RayModel) -> Option<[u32; 4]> {
    let p = [l.point(&v[0], model), l.point(&v[1], model), l.point(&v[2], model)];
    let b = if p.iter().all(|q| q[2] > 0.0) {
        // Every vertex in front (or a parallel camera, w = 1): the box of the three samples, as
        // `plane_bbox` computes it without the products by the identity's zeros.
        let s = p.map(|q| [q[0] / q[2], q[1] / q[2]]);
        let lo = [s[0][0].min(s[1][0]).min(s[2][0]), s[0][1].min(s[1][1]).min(s[2][1])];
        let hi = [s[0][0].max(s[1][0]).max(s[2][0]), s[0][1].max(s[1][1]).max(s[2][1])];
        if !(lo[0] <= hi[0] && lo[1] <= hi[1]) {
            return None;
        }
        let m = |x: f64| 1e-9 * (1.0 + x.abs());
        [lo[0] - m(lo[0]), lo[1] - m(lo[1]), hi[0] + m(hi[0]), hi[1] + m(hi[1])]
    } else {
        plane_bbox(&p, &IDENTITY, model == RayModel::Central)?
    };
    let (w, h) = ((l.size[0] - 1) as f64, (l.size[1] - 1) as f64);
    // Clamped to the lattice first, so the integer parts below are of values in [0, w] (or NaN,
    // refused by the comparison): floor and ceil without a library call each.
    let (lo, hi) = ([b[0].max(0.0), b[1].max(0.0)], [b[2].min(w), b[3].min(h)]);
    if !(lo[0] <= hi[0] && lo[1] <= hi[1]) {
        return None;
    }
    let ceil = |x: f64| {
        let t = x as u32;
        t + ((t as f64) < x) as u32
    };
    let (i0, j0, i1, j1) = (ceil(lo[0]), ceil(lo[1]), hi[0] as u32, hi[1] as u32);
    (i0 <= i1 && j0 <= j1).then_some([i0, j0, i1, j1])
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
    /// The planes of a set-up's edge vectors (sample space) with depth plane `q`, for the tile whose corner is
    /// sample (ox, oy). Every step is an odd function of an edge vector, so an edge shared by two
    /// triangles keeps exactly opposite values in both.
    #[inline]
    pub fn new(edges: &[[f64; 3]; 3], q: &[f64; 3], ox: f64, oy: f64) -> Self {
        let mut p = Planes { a: [0.0; 4], b: [0.0; 4], c: [0.0; 4] };
        for k in 0..4 {
            let n = if k < 3 { &edges[k] } else { q };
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

/// What the tiles read of a triangle besides its set-up: its depth plane and its inclusive
/// sample box (i0, j0, i1, j1).
struct Tri {
    q: [f64; 3],
    b: [u32; 4],
}

/// Entries ahead of the one drawn whose triangle's data a tile asks the cache for: the
/// triangles of a tile are scattered over the mesh's arrays, and the shading, right after the
/// tile, reads the set-ups of the triangles it sees again.
const PREFETCH_AHEAD: usize = 4;

/// Ask the cache for the `bytes` at `p` (a hint: no effect on results).
#[inline(always)]
fn prefetch<T>(p: *const T, bytes: usize) {
    #[cfg(target_arch = "x86_64")]
    for off in (0..bytes).step_by(64) {
        // SAFETY: a prefetch never faults, whatever the address; `p` lies inside a live slice
        // (and the offsets within its element).
        unsafe {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
            _mm_prefetch::<_MM_HINT_T0>(p.cast::<i8>().wrapping_add(off));
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (p, bytes);
}

/// What one tile draws a triangle into: its depth values and triangle ids, row-major with rows
/// of [`T`] samples.
pub(crate) struct TileBuf {
    pub zb: Vec<f64>,
    pub id: Vec<u32>,
}

impl TileBuf {
    pub fn new() -> Self {
        TileBuf { zb: vec![0.0; T * T + LANES], id: vec![u32::MAX; T * T + LANES] }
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
        _ => draw_body::<false>(p, near, bx, tri, buf),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn draw_avx2(p: &Planes, near: Option<&Near>, bx: [u32; 4], tri: u32, buf: &mut TileBuf) {
    draw_body::<true>(p, near, bx, tri, buf)
}

/// `AVX2`: whether the caller runs with AVX2 enabled (then spans without a near test take the
/// explicit vector loop, which computes the same bits).
#[inline(always)]
fn draw_body<const AVX2: bool>(p: &Planes, near: Option<&Near>, [x0, y0, x1, y1]: [u32; 4], tri: u32, buf: &mut TileBuf) {
    let cut = x1 - x0 + 1 > NARROW_ABOVE;
    for y in y0..=y1 {
        let yf = y as f64;
        // Written out: `array::map` is not always inlined, and this runs for every row.
        let rb = [p.b[0] * yf + p.c[0], p.b[1] * yf + p.c[1], p.b[2] * yf + p.c[2], p.b[3] * yf + p.c[3]];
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
        let nf = near.zip(fy);
        #[cfg(target_arch = "x86_64")]
        if AVX2 && nf.is_none() {
            // SAFETY: AVX2 is only true in the AVX2 version of the loop.
            unsafe {
                if il > ir {
                    run_span_avx2(p, &rb, tri, buf, row, xl, xr, true);
                } else {
                    if il > xl {
                        run_span_avx2(p, &rb, tri, buf, row, xl, il - 1, true);
                    }
                    run_span_avx2(p, &rb, tri, buf, row, il, ir, false);
                    run_span_avx2(p, &rb, tri, buf, row, ir + 1, xr, true);
                }
            }
            continue;
        }
        if il > ir {
            run_span(p, nf, &rb, tri, buf, row, xl, xr, true);
        } else {
            if il > xl {
                run_span(p, nf, &rb, tri, buf, row, xl, il - 1, true);
            }
            run_span(p, nf, &rb, tri, buf, row, il, ir, false);
            run_span(p, nf, &rb, tri, buf, row, ir + 1, xr, true);
        }
    }
}

/// Samples per step of [`run_span`]: a span is drawn in whole steps, the lanes past its end
/// masked out, so that a few samples (a small triangle's row) cost one vector step, not a
/// scalar remainder loop.
const LANES: usize = 8;
const LANE_X: [f64; LANES] = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0];

/// Samples from..=to of the tile row starting at `row`, with edge offsets `rb` (and the near
/// test's face offsets): every sample inside (with `test`; all of them without) and nearer than
/// its depth value takes q and `tri`. A function, not a closure, so that it is compiled with the
/// target features of the version calling it.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn run_span(
    p: &Planes,
    near: Option<(&Near, [f64; 2])>,
    rb: &[f64; 4],
    tri: u32,
    buf: &mut TileBuf,
    row: usize,
    from: u32,
    to: u32,
    test: bool,
) {
    if from > to {
        return;
    }
    let n = (to - from + 1) as usize;
    let mut k0 = 0;
    while k0 < n {
        let at = row + from as usize + k0;
        // The buffers have LANES entries of padding past the last row, so a step stays inside.
        let zb: &mut [f64; LANES] = (&mut buf.zb[at..at + LANES]).try_into().expect("LANES entries");
        let id: &mut [u32; LANES] = (&mut buf.id[at..at + LANES]).try_into().expect("LANES entries");
        // Integers below 2^53: xb + k is exactly the sample's column, as (from + k) would be.
        let xb = (from as usize + k0) as f64;
        let left = n - k0;
        for k in 0..LANES {
            let xf = xb + LANE_X[k];
            let q = p.a[3] * xf + rb[3];
            let inside = !test || ((p.a[0] * xf + rb[0] >= 0.0) & (p.a[1] * xf + rb[1] >= 0.0) & (p.a[2] * xf + rb[2] >= 0.0));
            let beyond = match near {
                Some((nr, fy)) => {
                    let (fx0, fx1) = (nr.ma[0] * xf + fy[0], nr.ma[1] * xf + fy[1]);
                    q * q * nr.near2 < fx0 * fx0 + fx1 * fx1 + 1.0
                }
                None => true,
            };
            let take = (k < left) & inside & (q > zb[k]) & beyond;
            zb[k] = if take { q } else { zb[k] };
            id[k] = if take { tri } else { id[k] };
        }
        k0 += LANES;
    }
}

/// [`run_span`] without a near test, in AVX2 intrinsics: the same products and sums, unfused,
/// so the same bits.
#[cfg(target_arch = "x86_64")]
#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "avx2,fma")]
unsafe fn run_span_avx2(p: &Planes, rb: &[f64; 4], tri: u32, buf: &mut TileBuf, row: usize, from: u32, to: u32, test: bool) {
    use std::arch::x86_64::*;
    if from > to {
        return;
    }
    let n = (to - from + 1) as usize;
    let end = row + from as usize + n.next_multiple_of(LANES);
    // The buffers have LANES entries of padding past the last row, so every step stays inside.
    assert!(end <= buf.zb.len() && end <= buf.id.len(), "a span within the tile");
    let a = p.a.map(|v| _mm256_set1_pd(v));
    let r = rb.map(|v| _mm256_set1_pd(v));
    let zero = _mm256_setzero_pd();
    let lanes = [_mm256_setr_pd(0.0, 1.0, 2.0, 3.0), _mm256_setr_pd(4.0, 5.0, 6.0, 7.0)];
    let lane_i = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    let tri_v = _mm256_set1_epi32(tri as i32);
    // The low 32 bits of each 64-bit mask lane, in order, in the low half.
    let pack = _mm256_setr_epi32(0, 2, 4, 6, 1, 3, 5, 7);
    let mut k0 = 0;
    while k0 < n {
        let at = row + from as usize + k0;
        let xb = _mm256_set1_pd((from as usize + k0) as f64);
        let in_span = _mm256_cmpgt_epi32(_mm256_set1_epi32((n - k0).min(LANES) as i32), lane_i);
        let spans = [
            _mm256_castsi256_pd(_mm256_cvtepi32_epi64(_mm256_castsi256_si128(in_span))),
            _mm256_castsi256_pd(_mm256_cvtepi32_epi64(_mm256_extracti128_si256::<1>(in_span))),
        ];
        let mut take = [zero; 2];
        for h in 0..2 {
            let zp = buf.zb.as_mut_ptr().add(at + 4 * h);
            let xf = _mm256_add_pd(xb, lanes[h]);
            let q = _mm256_add_pd(_mm256_mul_pd(a[3], xf), r[3]);
            let z = _mm256_loadu_pd(zp);
            let mut m = _mm256_and_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(q, z), spans[h]);
            if test {
                for k in 0..3 {
                    let e = _mm256_add_pd(_mm256_mul_pd(a[k], xf), r[k]);
                    m = _mm256_and_pd(m, _mm256_cmp_pd::<_CMP_GE_OQ>(e, zero));
                }
            }
            _mm256_storeu_pd(zp, _mm256_blendv_pd(z, q, m));
            take[h] = m;
        }
        let lo = _mm256_permutevar8x32_epi32(_mm256_castpd_si256(take[0]), pack);
        let hi = _mm256_permutevar8x32_epi32(_mm256_castpd_si256(take[1]), pack);
        let m32 = _mm256_set_m128i(_mm256_castsi256_si128(hi), _mm256_castsi256_si128(lo));
        let ip = buf.id.as_mut_ptr().add(at).cast::<__m256i>();
        _mm256_storeu_si256(ip, _mm256_blendv_epi8(_mm256_loadu_si256(ip), tri_v, m32));
        k0 += LANES;
    }
}

/// One tile's visibility: the triangle each of its samples (x0 + i, y0 + j), i < w, j < h, sees
/// (`u32::MAX` where none) at `id[j * T + i]`.
pub(crate) struct TileIds<'a> {
    pub x0: usize,
    pub y0: usize,
    pub w: usize,
    pub h: usize,
    pub id: &'a [u32],
}

/// The triangle each sample sees, handed to `sink` tile by tile (in parallel, each tile once,
/// while its buffer is still in cache). `setups` are in sample space, `verts_cam` in the camera
/// frame.
pub(crate) fn visibility(
    l: &Lattice,
    model: RayModel,
    verts_cam: &[[[f64; 3]; 3]],
    setups: &[Option<TriSetup>],
    near: f64,
    isa: Isa,
    sink: impl Fn(&TileIds<'_>) + Sync,
) {
    let [sw, sh] = l.size;
    let n_tiles = l.tiles[0] * l.tiles[1];
    // Each triangle's sample box and depth plane (the plane's divisions done once, not once per
    // tile).
    let tris: Vec<Option<Tri>> = setups
        .par_iter()
        .zip(verts_cam.par_iter())
        .map(|(s, v)| {
            let s = s.as_ref()?;
            Some(Tri { q: s.q_plane(model), b: sample_box(v, l, model)? })
        })
        .collect();
    let (start, entries) = bin::<u32>(setups.len(), n_tiles, |t, push| {
        if let Some(Tri { b, .. }) = tris[t] {
            let tt = T as u32;
            for ty in b[1] / tt..=b[3] / tt {
                for tx in b[0] / tt..=b[2] / tt {
                    push(ty as usize * l.tiles[0] + tx as usize, t as u32);
                }
            }
        }
    });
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
        let list = &entries[start[tile]..start[tile + 1]];
        for (i, &t) in list.iter().enumerate() {
            if let Some(&ahead) = list.get(i + PREFETCH_AHEAD) {
                prefetch(&setups[ahead as usize], std::mem::size_of::<Option<TriSetup>>());
                prefetch(&tris[ahead as usize], std::mem::size_of::<Option<Tri>>());
            }
            let (Some(s), Some(tr)) = (&setups[t as usize], &tris[t as usize]) else {
                continue;
            };
            let b = tr.b;
            let (ox32, oy32) = (ox as u32, oy as u32);
            let bx = [
                b[0].max(ox32) - ox32,
                b[1].max(oy32) - oy32,
                b[2].min(ox32 + tw as u32 - 1) - ox32,
                b[3].min(oy32 + th as u32 - 1) - oy32,
            ];
            let p = Planes::new(&s.n, &tr.q, ox as f64, oy as f64);
            draw(isa, &p, nearp.as_ref(), bx, t, buf);
        }
        sink(&TileIds { x0: ox, y0: oy, w: tw, h: th, id: &buf.id });
    });
}
