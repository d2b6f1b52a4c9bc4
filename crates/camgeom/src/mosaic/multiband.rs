//! Multi-band blending (Burt & Adelson 1983, as used by Brown & Lowe 2007), one tile at a time.
//!
//! Each image is split into Laplacian bands; each band is blended with weights that are the
//! image's ownership (its seam mask) blurred to the band's scale; the blended bands are summed
//! back. Low frequencies cross a seam over a wide region, fine detail over a narrow one.
//!
//! The pyramids live on one grid for the whole canvas: level k has `ceil(W / 2^k)` x
//! `ceil(H / 2^k)` pixels, pixel p of level k + 1 sits on pixel 2p of level k, and every filter
//! replicates the level's own border (the canvas's edge). A tile computes, for each level, only
//! the pixels its output depends on (found by following the filters' reach back from the tile,
//! and from each image's footprint, which bounds where its weights are non-zero), with the same
//! arithmetic as a pass over the whole canvas would use. So the tile holds the pixels the whole
//! canvas would, and tiles meet without a trace. Channels are kept in separate planes so that
//! every filter is a loop over contiguous f32 rows.
//!
//! Why the result is exact where one image alone has weight: a coarse pixel influences a finer
//! pixel only if that finer pixel is in its blur support, and the blurred weights are positive
//! on the whole support. So every pixel with positive weight is rebuilt only from coarse pixels
//! with positive weight; with one image there the bands telescope back to that image. Around
//! an image's footprint each level is the mask-weighted blur of the image's own pixels (the
//! reduction of the colour times the footprint mask, divided by the reduction of the mask), so
//! that bands near an edge carry the image's own detail, not a jump to black; where an image has
//! weight at a level, its mask has too, so the division is always by a positive number there.

use super::area::Area;
use super::plan::{Layer, MosaicPlan, Pool, TileJob};
use super::seams::Ownership;
use crate::image::Pixel;
use crate::warp::Border;
use crate::Result;
use rayon::prelude::*;

/// The deepest pyramid accepted: a tile's region grows as 2^levels.
pub const MAX_LEVELS: usize = 7;

/// The Burt-Adelson kernel (a = 0.375).
const K5: [f32; 5] = [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];

/// The level k + 1 pixels that the expansion to `a` (level k pixels) reads.
fn up_reads(a: &Area) -> Area {
    if a.is_empty() {
        return Area::EMPTY;
    }
    Area::new(a.x0.div_euclid(2) - 1, a.y0.div_euclid(2) - 1, (a.x1 - 1).div_euclid(2) + 2, (a.y1 - 1).div_euclid(2) + 2)
}

/// The level-k pixels that the reduction to `a` (level k + 1) reads.
fn down_reads(a: &Area) -> Area {
    if a.is_empty() {
        return Area::EMPTY;
    }
    Area::new(2 * a.x0 - 2, 2 * a.y0 - 2, 2 * a.x1 + 1, 2 * a.y1 + 1)
}

/// The level k + 1 pixels whose reduction reads some pixel of `a` (level k): where a
/// quantity that is zero outside `a` may be non-zero one level down.
fn down_support(a: &Area) -> Area {
    if a.is_empty() {
        return Area::EMPTY;
    }
    let lo = |v: i64| (v - 1).div_euclid(2); // ceil((v - 2) / 2)
    let hi = |v: i64| (v + 1).div_euclid(2) + 1; // floor((v + 1) / 2) + 1, exclusive
    Area::new(lo(a.x0), lo(a.y0), hi(a.x1), hi(a.y1))
}

/// Planes of one quantity over an area of one level: channels one after the other, each
/// row-major; their memory goes back to `pool` when they are dropped.
struct Plane<'p> {
    area: Area,
    data: Vec<f32>,
    pool: Option<&'p Pool>,
}

impl Drop for Plane<'_> {
    fn drop(&mut self) {
        if let Some(p) = self.pool {
            p.give(std::mem::take(&mut self.data));
        }
    }
}

impl<'p> Plane<'p> {
    /// Planes over `area` from `pool`: zeros if `zeroed`, otherwise to be written in full.
    fn new(area: Area, c: usize, pool: &'p Pool, zeroed: bool) -> Plane<'p> {
        Plane { area, data: pool.take(area.pixels() * c, zeroed), pool: Some(pool) }
    }

    fn channel(&self, ch: usize) -> &[f32] {
        let n = self.area.pixels();
        &self.data[ch * n..(ch + 1) * n]
    }

    /// Row `y` (level coordinates) of channel `ch`.
    fn row(&self, ch: usize, y: i64) -> &[f32] {
        let w = self.area.width();
        let r = (y - self.area.y0) as usize;
        &self.channel(ch)[r * w..(r + 1) * w]
    }
}

/// Rows of one level of an image's planes: stored ([`Plane`]) or made on demand ([`Level0`]).
trait Rows: Sync {
    /// Make channel `ch` of row `y`, columns `x0 .. x0 + len` (level coordinates), in `buf`,
    /// unless it holds them already (stored rows need nothing).
    fn prepare(&self, ch: usize, y: i64, x0: i64, len: usize, buf: &mut RowBuf) {
        let _ = (ch, y, x0, len, buf);
    }
    /// Those values, after [`Rows::prepare`] with the same arguments and `buf`.
    fn get<'b>(&'b self, ch: usize, y: i64, x0: i64, len: usize, buf: &'b RowBuf) -> &'b [f32];
}

/// A row made by [`Rows::prepare`], and which one it is.
#[derive(Default)]
struct RowBuf {
    key: Option<(usize, i64, i64, usize)>,
    data: Vec<f32>,
}

impl Rows for Plane<'_> {
    fn get<'b>(&'b self, ch: usize, y: i64, x0: i64, len: usize, _: &'b RowBuf) -> &'b [f32] {
        &Plane::row(self, ch, y)[(x0 - self.area.x0) as usize..][..len]
    }
}

/// Level 0 of one image's planes, made row by row from its samples (never stored: it would be
/// the largest buffer of all): channels 0 .. colour the colour with its gains where the image
/// covers the pixel, then its weight (ownership; `None`: 1) there, then its footprint mask; all
/// zero elsewhere.
struct Level0<'a, T> {
    layer: &'a Layer<T>,
    /// Its index among the tile's layers, and their ownership.
    index: usize,
    own: &'a Ownership,
    gain: [f32; 4],
    colour: usize,
}

impl<T: Pixel> Rows for Level0<'_, T> {
    fn prepare(&self, ch: usize, y: i64, x0: i64, len: usize, buf: &mut RowBuf) {
        let key = Some((ch, y, x0, len));
        if buf.key == key {
            return;
        }
        buf.key = key;
        buf.data.resize(len, 0.0);
        let la = self.layer.area;
        let s0 = (y - la.y0) as usize * la.width() + (x0 - la.x0) as usize;
        let m = &self.layer.samples.mask[s0..s0 + len];
        let out = &mut buf.data[..len];
        if ch < self.colour {
            let c = self.layer.samples.values.channels();
            let v = &self.layer.samples.values.data()[s0 * c..(s0 + len) * c];
            let g = self.gain[ch];
            for ((o, px), &mv) in out.iter_mut().zip(v.chunks_exact(c)).zip(m) {
                *o = (mv as u8 as f32) * (g * px[ch].to_f32());
            }
        } else if ch == self.colour {
            self.own.row(self.index, y, x0, out);
            for (o, &mv) in out.iter_mut().zip(m) {
                *o *= mv as u8 as f32;
            }
        } else {
            for (o, &mv) in out.iter_mut().zip(m) {
                *o = mv as u8 as f32;
            }
        }
    }

    fn get<'b>(&'b self, _: usize, _: i64, _: i64, len: usize, buf: &'b RowBuf) -> &'b [f32] {
        &buf.data[..len]
    }
}

/// Level sizes of the canvas pyramid.
struct Levels {
    ext: Vec<Area>,
}

impl Levels {
    fn new(width: usize, height: usize, levels: usize) -> Levels {
        let mut ext = vec![Area::of_size(width, height)];
        for k in 0..levels {
            let e = ext[k];
            ext.push(Area::new(0, 0, (e.x1 + 1) / 2, (e.y1 + 1) / 2));
        }
        Levels { ext }
    }
}

/// The reduction of `p` (level k, extent `ext`, `c` channels) over `out` (level k + 1): blur
/// with K5, keep every other pixel, indices clamped to `ext`. Rows (of every channel) in
/// parallel.
fn down<'p, R: Rows>(p: &R, c: usize, out: Area, ext: &Area, pool: &'p Pool) -> Plane<'p> {
    let mut o = Plane::new(out, c, pool, false);
    if out.is_empty() {
        return o;
    }
    let (ow, np) = (out.width(), out.pixels());
    // The columns the horizontal pass reads, continued by the clamp at the level's edge.
    let (c0, c1) = (2 * out.x0 - 2, 2 * out.x1 + 1);
    // Strips of output rows in parallel; within a strip consecutive rows share three of their
    // five input rows, which a made level (Level0) then makes once: five row buffers, input
    // row r in buffer r mod 5.
    o.data.par_chunks_mut(np).enumerate().for_each(|(ch, plane)| {
        plane.par_chunks_mut(ow * STRIP).enumerate().for_each_init(
            || (vec![0f32; (c1 - c0) as usize], std::array::from_fn::<RowBuf, 5, _>(|_| RowBuf::default())),
            |(pad, bufs), (strip, rows)| {
                for (r, orow) in rows.chunks_exact_mut(ow).enumerate() {
                    let y = out.y0 + (strip * STRIP + r) as i64;
                    let yy: [i64; 5] = std::array::from_fn(|j| (2 * y + j as i64 - 2).clamp(0, ext.y1 - 1));
                    vertical(pad, c0, ext.x1, |x, t| {
                        let n = t.len();
                        for &row in &yy {
                            p.prepare(ch, row, x, n, &mut bufs[row.rem_euclid(5) as usize]);
                        }
                        let rows: [&[f32]; 5] = std::array::from_fn(|j| p.get(ch, yy[j], x, n, &bufs[yy[j].rem_euclid(5) as usize]));
                        for (x, t) in t.iter_mut().enumerate() {
                            *t = K5[0] * rows[0][x] + K5[1] * rows[1][x] + K5[2] * rows[2][x] + K5[3] * rows[3][x] + K5[4] * rows[4][x];
                        }
                    });
                    for (ov, t) in orow.iter_mut().zip(pad.windows(5).step_by(2)) {
                        *ov = K5[0] * t[0] + K5[1] * t[1] + K5[2] * t[2] + K5[3] * t[3] + K5[4] * t[4];
                    }
                }
            },
        );
    });
    o
}

/// Output rows per task of a reduction.
const STRIP: usize = 16;

/// The vertical pass of a filter over the columns `c0 .. c0 + pad.len()` of a level of
/// `width` columns, into `pad`: `blend(x, out)` writes the filtered values of the columns
/// `x .. x + out.len()` into `out`; columns beyond the level's edges take its first or last
/// column's value (the clamp of every filter here).
fn vertical(pad: &mut [f32], c0: i64, width: i64, blend: impl FnOnce(i64, &mut [f32])) {
    let n = pad.len() as i64;
    let (lo, hi) = ((-c0).clamp(0, n), (width - c0).clamp(0, n));
    blend(c0 + lo, &mut pad[lo as usize..hi as usize]);
    if lo > 0 {
        let v = pad[lo as usize];
        pad[..lo as usize].fill(v);
    }
    if hi < n {
        let v = pad[hi as usize - 1];
        pad[hi as usize..].fill(v);
    }
}

/// The expansion of coarse plane `p` (level k + 1, extent `ext`) at fine row `y`, columns
/// `x0 .. x0 + out.len()` (level k), channel `ch`, into `out`.
fn up_row(p: &Plane, ch: usize, ext: &Area, y: i64, x0: i64, out: &mut [f32], pad: &mut Vec<f32>) {
    let n = out.len();
    let x1 = x0 + n as i64;
    let (c0, c1) = (x0.div_euclid(2) - 1, (x1 - 1).div_euclid(2) + 2);
    pad.resize((c1 - c0) as usize, 0.0);
    let m = y.div_euclid(2);
    let cl = |v: i64| v.clamp(0, ext.y1 - 1);
    if y % 2 == 0 {
        let (a, b, c) = (p.row(ch, cl(m - 1)), p.row(ch, cl(m)), p.row(ch, cl(m + 1)));
        vertical(pad, c0, ext.x1, |x, r| {
            let s = (x - p.area.x0) as usize;
            for (t, ((&a, &b), &c)) in r.iter_mut().zip(a[s..].iter().zip(&b[s..]).zip(&c[s..])) {
                *t = 0.125 * a + 0.75 * b + 0.125 * c;
            }
        });
    } else {
        let (a, b) = (p.row(ch, cl(m)), p.row(ch, cl(m + 1)));
        vertical(pad, c0, ext.x1, |x, r| {
            let s = (x - p.area.x0) as usize;
            for (t, (&a, &b)) in r.iter_mut().zip(a[s..].iter().zip(&b[s..])) {
                *t = 0.5 * a + 0.5 * b;
            }
        });
    }
    // Fine column x reads coarse m - 1, m, m + 1 (even) or m, m + 1 (odd), m = x / 2; pad[j]
    // is coarse column c0 + j. An odd first column, then (even, odd) pairs, then an even last.
    let even = |t: &[f32]| 0.125 * t[0] + 0.75 * t[1] + 0.125 * t[2];
    let odd = |t: &[f32]| 0.5 * t[0] + 0.5 * t[1];
    let mut i = 0;
    let mut j = (x0.div_euclid(2) - c0) as usize;
    if x0.rem_euclid(2) == 1 {
        out[0] = odd(&pad[j..]);
        i = 1;
        j += 1;
    }
    let pairs = (n - i) / 2;
    for (o, t) in out[i..i + 2 * pairs].chunks_exact_mut(2).zip(pad[j - 1..].windows(3)) {
        o[0] = even(t);
        o[1] = odd(&t[1..]);
    }
    if i + 2 * pairs < n {
        out[n - 1] = even(&pad[j + pairs - 1..]);
    }
}

/// Where one image's pyramid is needed, per level.
struct Need {
    /// The level pixels whose band this image contributes to: the tile's needs within the
    /// image's weight support.
    bands: Vec<Area>,
    /// The level pixels of its Gaussian pyramid (and weights) to compute.
    planes: Vec<Area>,
}

fn need(tile: &[Area], support: &[Area], lv: &Levels) -> Need {
    let l = tile.len() - 1;
    let bands: Vec<Area> = tile.iter().zip(support).map(|(t, s)| t.intersect(s)).collect();
    let mut planes = vec![Area::EMPTY; l + 1];
    for k in (0..=l).rev() {
        let mut a = bands[k];
        if k >= 1 {
            a = a.hull(&up_reads(&bands[k - 1]).intersect(&lv.ext[k]));
        }
        if k < l {
            a = a.hull(&down_reads(&planes[k + 1]).intersect(&lv.ext[k]));
        }
        planes[k] = a;
    }
    Need { bands, planes }
}

/// Blend the tile `core` with `levels` bands into its output samples (row-major, the plan's
/// output channels).
/// What making the tile `core` reads: the level pixels of its output at each level, each
/// image's needs (None for images it does not need) and the level-0 canvas pixels every image
/// reaching them is sampled over.
struct Reads {
    tile: Vec<Area>,
    needs: Vec<Option<Need>>,
    all: Area,
}

fn reads(plan: &MosaicPlan, core: Area, levels: usize) -> Reads {
    let lv = Levels::new(plan.width, plan.height, levels);
    // What the tile's output reads at each level: its own pixels, then what their expansion
    // reads, level by level.
    let mut tile = vec![core];
    for k in 0..levels {
        tile.push(up_reads(&tile[k]).intersect(&lv.ext[k + 1]));
    }
    // Each image's weights are zero outside its footprint's box at level 0, and outside what
    // the reductions spread that to further down.
    let canvas = lv.ext[0];
    let needs: Vec<Option<Need>> = plan
        .placed
        .iter()
        .map(|p| {
            let mut support = vec![p.reach_in(&canvas)];
            for k in 0..levels {
                support.push(down_support(&support[k]).intersect(&lv.ext[k + 1]));
            }
            let n = need(&tile, &support, &lv);
            n.bands.iter().any(|b| !b.is_empty()).then_some(n)
        })
        .collect();
    // Sample every image reaching the level-0 planes of any image: the seams compare, at each
    // pixel, all the images covering it.
    let all = needs.iter().flatten().fold(Area::EMPTY, |h, n| h.hull(&n.planes[0]));
    Reads { tile, needs, all }
}

/// The canvas pixels the multi-band tile `core` samples images over (see [`reads`]).
pub(crate) fn tile_samples(plan: &MosaicPlan, core: Area, levels: usize) -> Area {
    reads(plan, core, levels).all
}

pub(crate) fn multiband_tile<T: Pixel>(job: &TileJob<'_, T>, core: Area, levels: usize) -> Result<Vec<T>> {
    let plan = job.plan;
    let colour = plan.colour;
    let lv = Levels::new(plan.width, plan.height, levels);
    let Reads { tile, needs, all } = reads(plan, core, levels);
    let weights = plan.seams.needs_weights();
    let layers =
        job.layers(&all, |i, reach| needs[i].as_ref().map_or(reach, |n| n.planes[0].hull(&reach)), Border::Transparent, weights)?;
    let own = plan.seams.ownership(&layers);

    let pool = job.pool;
    let mut acc: Vec<Plane> = tile.iter().map(|a| Plane::new(*a, colour + 1, pool, true)).collect();
    // Planes per level (see Level0): the colour channels, the weight, the footprint mask.
    let (wc, channels) = (colour, colour + 2);
    for (li, layer) in layers.iter().enumerate() {
        let Some(n) = &needs[layer.image] else {
            continue;
        };
        let g0 = Level0 { layer, index: li, own: &own, gain: plan.gains_f32[layer.image], colour };
        // The pyramid of the colour times the mask, and of the mask (linear reductions), then
        // the colour itself as their ratio: each level is the mask-weighted blur of the image's
        // own pixels, which continues it smoothly beyond its footprint instead of into black.
        let mut gauss = vec![down(&g0, channels, n.planes[1], &lv.ext[0], pool)];
        for k in 1..levels {
            let next = down(&gauss[k - 1], channels, n.planes[k + 1], &lv.ext[k], pool);
            gauss.push(next);
        }
        for g in gauss.iter_mut() {
            let np = g.area.pixels();
            if np == 0 {
                continue;
            }
            let (colours, rest) = g.data.split_at_mut(wc * np);
            let m = &rest[np..2 * np];
            colours.par_chunks_mut(np).for_each(|plane| {
                for (v, &mv) in plane.iter_mut().zip(m) {
                    *v = if mv > 0.0 { *v / mv } else { 0.0 };
                }
            });
        }
        add_band(&mut acc[0], &g0, Some((&gauss[0], &lv.ext[1])), &n.bands[0], colour);
        for k in 1..=levels {
            let up = (k < levels).then(|| (&gauss[k], &lv.ext[k + 1]));
            add_band(&mut acc[k], &gauss[k - 1], up, &n.bands[k], colour);
        }
    }
    // Normalise each band by its weights and sum the bands back, coarse to fine; level 0 goes
    // straight into the output samples.
    for a in acc.iter_mut() {
        invert_weights(a, colour);
    }
    let mut rec = Plane::new(Area::EMPTY, colour, pool, false);
    for k in (1..=levels).rev() {
        let a = &acc[k];
        let (w, h) = (a.area.width(), a.area.height());
        let mut level = Plane::new(a.area, colour, pool, true);
        if a.area.pixels() > 0 {
            let coarse = &rec;
            level.data.par_chunks_mut(w).enumerate().for_each_init(Vec::new, |pad, (i, out)| {
                let (ch, r) = (i / h, i % h);
                let y = a.area.y0 + r as i64;
                if k < levels {
                    up_row(coarse, ch, &lv.ext[k + 1], y, a.area.x0, out, pad);
                }
                add_normalised(out, a, ch, colour, r);
            });
        }
        rec = level;
    }
    let out_c = plan.output_channels();
    let opaque = T::from_f32(plan.full_range);
    let cw = core.width();
    let a = &acc[0];
    let mut out = vec![T::default(); core.pixels() * out_c];
    out.par_chunks_mut(cw * out_c).enumerate().for_each_init(
        || (vec![0f32; cw], Vec::new(), vec![false; cw]),
        |(row, pad, cov), (r, orow)| {
            let y = core.y0 + r as i64;
            cov.fill(false);
            for layer in &layers {
                let la = layer.area;
                if y < la.y0 || y >= la.y1 {
                    continue;
                }
                let (x0, x1) = (core.x0.max(la.x0), core.x1.min(la.x1));
                let s = (y - la.y0) as usize * la.width();
                for x in x0..x1 {
                    cov[(x - core.x0) as usize] |= layer.samples.mask[s + (x - la.x0) as usize];
                }
            }
            for ch in 0..colour {
                up_row(&rec, ch, &lv.ext[1], y, core.x0, row, pad);
                add_normalised(row, a, ch, colour, r);
                for ((px, &v), &c) in orow.chunks_exact_mut(out_c).zip(row.iter()).zip(cov.iter()) {
                    px[ch] = if c { T::from_f32(v) } else { T::default() };
                }
            }
            if plan.output_alpha {
                for (px, &c) in orow.chunks_exact_mut(out_c).zip(cov.iter()) {
                    px[colour] = if c { opaque } else { T::default() };
                }
            }
        },
    );
    Ok(out)
}

/// `out += band / weight` for channel `ch` of row `r` of an accumulated band whose weight plane
/// (channel `colour`) holds the weights' inverses (see [`invert_weights`]).
fn add_normalised(out: &mut [f32], a: &Plane, ch: usize, colour: usize, r: usize) {
    let (w, np) = (a.area.width(), a.area.pixels());
    let (vals, inv) = (&a.data[ch * np + r * w..][..w], &a.data[colour * np + r * w..][..w]);
    for ((o, &v), &iw) in out.iter_mut().zip(vals).zip(inv) {
        *o += v * iw;
    }
}

/// Replace an accumulated band's weights (channel `colour`) by their inverses, 0 where no image
/// has weight: one division per pixel instead of one per channel.
fn invert_weights(a: &mut Plane, colour: usize) {
    let np = a.area.pixels();
    a.data[colour * np..(colour + 1) * np].par_chunks_mut(4096).for_each(|c| {
        for v in c {
            *v = if *v > 0.0 { 1.0 / *v } else { 0.0 };
        }
    });
}

/// `acc += w * (g - expand(coarse))` and the weight sum `acc[colour] += w` over `band` (level k),
/// where w is `g`'s weight plane (channel `colour`); `up`: the next level's planes and extent,
/// `None` at the coarsest level (whose band is `g` itself). Rows in parallel.
fn add_band<R: Rows>(acc: &mut Plane, g: &R, up: Option<(&Plane, &Area)>, band: &Area, colour: usize) {
    if band.is_empty() {
        return;
    }
    let (aw, ah) = (acc.area.width(), acc.area.height());
    let bw = band.width();
    let (ax0, ay0) = (acc.area.x0, acc.area.y0);
    acc.data.par_chunks_mut(aw).enumerate().for_each_init(
        || (vec![0f32; bw], Vec::new(), RowBuf::default(), RowBuf::default()),
        |(urow, pad, wbuf, gbuf), (i, arow)| {
            let (ch, y) = (i / ah, ay0 + (i % ah) as i64);
            if y < band.y0 || y >= band.y1 {
                return;
            }
            g.prepare(colour, y, band.x0, bw, wbuf);
            let wrow = g.get(colour, y, band.x0, bw, wbuf);
            if wrow.iter().all(|&w| w == 0.0) {
                return;
            }
            let arow = &mut arow[(band.x0 - ax0) as usize..][..bw];
            if ch == colour {
                for (av, &wv) in arow.iter_mut().zip(wrow) {
                    *av += wv;
                }
                return;
            }
            g.prepare(ch, y, band.x0, bw, gbuf);
            let grow = g.get(ch, y, band.x0, bw, gbuf);
            match up {
                Some((coarse, ext)) => up_row(coarse, ch, ext, y, band.x0, urow, pad),
                None => urow.fill(0.0),
            }
            for ((av, (&gv, &uv)), &wv) in arow.iter_mut().zip(grow.iter().zip(urow.iter())).zip(wrow) {
                *av += wv * (gv - uv);
            }
        },
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reference: a pass over a whole plane of one level, written directly from the
    /// definition (clamped indices, the same sums in the same order).
    fn down_whole(p: &[f32], w: usize, h: usize) -> (Vec<f32>, usize, usize) {
        let (w2, h2) = (w.div_ceil(2), h.div_ceil(2));
        let at = |x: i64, y: i64| p[y.clamp(0, h as i64 - 1) as usize * w + x.clamp(0, w as i64 - 1) as usize];
        let mut out = vec![0f32; w2 * h2];
        for y in 0..h2 as i64 {
            for x in 0..w2 as i64 {
                let col = |cx: i64| {
                    K5[0] * at(cx, 2 * y - 2)
                        + K5[1] * at(cx, 2 * y - 1)
                        + K5[2] * at(cx, 2 * y)
                        + K5[3] * at(cx, 2 * y + 1)
                        + K5[4] * at(cx, 2 * y + 2)
                };
                out[y as usize * w2 + x as usize] =
                    K5[0] * col(2 * x - 2) + K5[1] * col(2 * x - 1) + K5[2] * col(2 * x) + K5[3] * col(2 * x + 1) + K5[4] * col(2 * x + 2);
            }
        }
        (out, w2, h2)
    }

    fn texture(w: usize, h: usize) -> Vec<f32> {
        (0..w * h).map(|i| ((i * 37 + (i / w) * 91) % 101) as f32 + ((i % w) as f32 * 0.3).sin() * 20.0).collect()
    }

    #[test]
    fn a_reduction_over_part_of_a_level_matches_the_whole_level() {
        let (w, h) = (23usize, 17usize);
        let src = texture(w, h);
        let (whole, w2, h2) = down_whole(&src, w, h);
        let ext = Area::of_size(w, h);
        for out in [Area::new(0, 0, w2 as i64, h2 as i64), Area::new(3, 2, 9, 8), Area::new(10, 7, 12, 9)] {
            let input = down_reads(&out).intersect(&ext);
            let pool = &crate::mosaic::plan::POOL;
            let mut p = Plane::new(input, 1, pool, true);
            for y in input.y0..input.y1 {
                for x in input.x0..input.x1 {
                    p.data[((y - input.y0) * input.width() as i64 + x - input.x0) as usize] = src[y as usize * w + x as usize];
                }
            }
            let o = down(&p, 1, out, &ext, pool);
            for y in out.y0..out.y1 {
                for x in out.x0..out.x1 {
                    let got = o.data[((y - out.y0) * out.width() as i64 + x - out.x0) as usize];
                    assert_eq!(got, whole[y as usize * w2 + x as usize], "({x}, {y}) of {out:?}");
                }
            }
        }
    }

    #[test]
    fn an_expansion_reads_what_up_reads_says() {
        let (w, h) = (9usize, 7usize);
        let coarse = texture(w, h);
        let ext = Area::of_size(w, h);
        let p = Plane { area: ext, data: coarse.clone(), pool: None };
        let at = |x: i64, y: i64| coarse[y.clamp(0, h as i64 - 1) as usize * w + x.clamp(0, w as i64 - 1) as usize];
        let fine = Area::new(3, 4, 14, 11);
        let reads = up_reads(&fine).intersect(&ext);
        let part = {
            let mut q = Plane { area: reads, data: vec![0.0; reads.pixels()], pool: None };
            for y in reads.y0..reads.y1 {
                for x in reads.x0..reads.x1 {
                    q.data[((y - reads.y0) * reads.width() as i64 + x - reads.x0) as usize] = at(x, y);
                }
            }
            q
        };
        for y in fine.y0..fine.y1 {
            let mut a = vec![0f32; fine.width()];
            let mut b = vec![0f32; fine.width()];
            up_row(&p, 0, &ext, y, fine.x0, &mut a, &mut Vec::new());
            up_row(&part, 0, &ext, y, fine.x0, &mut b, &mut Vec::new());
            assert_eq!(a, b);
            // The expansion of a constant is the constant.
            let one = Plane { area: ext, data: vec![2.5; w * h], pool: None };
            up_row(&one, 0, &ext, y, fine.x0, &mut a, &mut Vec::new());
            assert!(a.iter().all(|&v| v == 2.5));
        }
    }

    #[test]
    fn the_support_of_a_reduction_holds_every_pixel_that_reads_the_area() {
        for a in [Area::new(0, 0, 1, 1), Area::new(5, 3, 9, 4), Area::new(-3, 2, 4, 7)] {
            let s = down_support(&a);
            for r in -10..12i64 {
                let reads = (2 * r - 2..=2 * r + 2).any(|x| x >= a.x0 && x < a.x1);
                assert_eq!(reads, r >= s.x0 && r < s.x1, "r = {r}, a = {a:?}");
            }
        }
    }
}
