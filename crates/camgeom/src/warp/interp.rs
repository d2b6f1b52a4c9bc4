//! Interpolation kernels over a run of destination pixels whose source coordinates are known.
//!
//! Each kernel has a fast path for pixels whose taps all lie inside the source (no border logic,
//! unchecked loads) and a general path for the rest. Both compute the same weights in `f32` from
//! the exact `f64` fractional offsets.

use super::border::Border;
use crate::image::{write_slice, ImageView, Pixel};
use std::mem::MaybeUninit;

/// How the source is sampled between pixel centres.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Interpolation {
    /// The pixel whose footprint contains the point (`floor(x + 0.5)`): exact copies.
    Nearest,
    /// Bilinear over the 2x2 nearest pixel centres.
    Bilinear,
    /// Bicubic convolution over 4x4 pixels with Keys' kernel, a = -0.5 (Catmull-Rom; OpenCV's
    /// `INTER_CUBIC` uses a = -0.75). Integer outputs are saturated (the kernel overshoots).
    Bicubic,
}

/// Everything a kernel needs about the source and the options, resolved once per warp.
pub(crate) struct Ctx<'a, T> {
    pub src: ImageView<'a, T>,
    pub interpolation: Interpolation,
    pub border: Border,
    /// The constant for `Border::Constant`; zero otherwise (used where a source point does not
    /// exist at all: non-finite coordinates).
    pub value: [f32; 4],
    /// `value` as samples, FILL_PIXELS pixels of the source's channel count in a row: runs of
    /// constant pixels are copied from it in blocks.
    pub fill: [T; FILL_PIXELS * 4],
}

/// Pixels per block of a constant run.
pub(crate) const FILL_PIXELS: usize = 32;

impl<'a, T: Pixel> Ctx<'a, T> {
    pub(crate) fn new(src: ImageView<'a, T>, interpolation: Interpolation, border: Border, value: [f32; 4]) -> Self {
        let c = src.channels();
        let fill = std::array::from_fn(|i| T::from_f32(value[i % c]));
        Ctx { src, interpolation, border, value, fill }
    }
}

impl<T: Pixel> Ctx<'_, T> {
    fn fetch<const C: usize>(&self, ix: i64, iy: i64, border: Border) -> [f32; C] {
        let (w, h) = (self.src.width() as i64, self.src.height() as i64);
        match (border.index(ix, w), border.index(iy, h)) {
            (Some(x), Some(y)) => {
                let base = y as usize * self.src.row_stride() + x as usize * C;
                let d = &self.src.data()[base..base + C];
                std::array::from_fn(|c| d[c].to_f32())
            }
            _ => std::array::from_fn(|c| self.value[c]),
        }
    }

    /// The interpolated value at (x, y) with border handling on every tap (finite x, y).
    fn sample_general<const C: usize>(&self, x: f64, y: f64, border: Border) -> [f32; C] {
        // Far outside, every tap is border anyway: clamping keeps the integer arithmetic in range
        // (and the reflect modes' period arithmetic exact) without changing any result that matters.
        let lim = 1.0e12;
        let (x, y) = (x.clamp(-lim, lim), y.clamp(-lim, lim));
        match self.interpolation {
            Interpolation::Nearest => self.fetch((x + 0.5).floor() as i64, (y + 0.5).floor() as i64, border),
            Interpolation::Bilinear => {
                let (x0, y0) = (x.floor(), y.floor());
                let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
                let (ix, iy) = (x0 as i64, y0 as i64);
                let p00: [f32; C] = self.fetch(ix, iy, border);
                let p01: [f32; C] = self.fetch(ix + 1, iy, border);
                let p10: [f32; C] = self.fetch(ix, iy + 1, border);
                let p11: [f32; C] = self.fetch(ix + 1, iy + 1, border);
                std::array::from_fn(|c| lerp2(p00[c], p01[c], p10[c], p11[c], fx, fy))
            }
            Interpolation::Bicubic => {
                let (x0, y0) = (x.floor(), y.floor());
                let wx = keys((x - x0) as f32);
                let wy = keys((y - y0) as f32);
                let (ix, iy) = (x0 as i64, y0 as i64);
                let mut acc = [0.0f32; C];
                for (j, wyj) in wy.iter().enumerate() {
                    let mut row = [0.0f32; C];
                    for (i, wxi) in wx.iter().enumerate() {
                        let p: [f32; C] = self.fetch(ix - 1 + i as i64, iy - 1 + j as i64, border);
                        for c in 0..C {
                            row[c] += wxi * p[c];
                        }
                    }
                    for c in 0..C {
                        acc[c] += wyj * row[c];
                    }
                }
                acc
            }
        }
    }

    /// The region outside which a pixel is left alone and invalid, whatever its exact source
    /// point: with a constant border, points no tap reaches (the open rectangle; bicubic taps
    /// reach 2 pixels from the point, the others less; they take the border value, a fifth of a
    /// typical warp's pixels); with a transparent one, points outside the footprint (they keep
    /// the destination's value). None for the other borders, where every pixel samples the
    /// source.
    #[inline(always)]
    pub(crate) fn far_rect(&self) -> Option<FarRect> {
        let (w, h) = (self.src.width() as f64, self.src.height() as f64);
        match self.border {
            Border::Constant => Some(FarRect { x0: -2.0, x1: w + 1.0, y0: -2.0, y1: h + 1.0, closed_low: false }),
            Border::Transparent => Some(FarRect { x0: -0.5, x1: w - 0.5, y0: -0.5, y1: h - 0.5, closed_low: true }),
            _ => None,
        }
    }

    /// Pixels outside [`Self::far_rect`]: invalid, and the border value with a constant border.
    #[inline(always)]
    pub(crate) fn far_run<const C: usize>(&self, out: &mut [MaybeUninit<T>], mask: &mut [MaybeUninit<bool>]) {
        fill_mask(mask, false);
        if self.border == Border::Constant {
            let mut blocks = out.chunks_exact_mut(FILL_PIXELS * C);
            for b in &mut blocks {
                write_slice(b, &self.fill[..FILL_PIXELS * C]);
            }
            let rest = blocks.into_remainder();
            let n = rest.len();
            write_slice(rest, &self.fill[..n]);
        }
    }

    /// A pixel off the fast path: near or beyond the edge, or without a source point. The
    /// common case far outside with a constant border is handled inline.
    #[inline(always)]
    fn edge_pixel<const C: usize>(&self, x: f64, y: f64, valid: bool, out: &mut [MaybeUninit<T>]) {
        if self.border == Border::Constant && self.far_rect().is_some_and(|r| r.excludes(x, y)) {
            write_slice(&mut out[..C], &self.fill[..C]);
        } else {
            self.edge_general::<C>(x, y, valid, out)
        }
    }

    #[inline(never)]
    /// Writes all C samples of `out`, except with a transparent border at an invalid point.
    fn edge_general<const C: usize>(&self, x: f64, y: f64, valid: bool, out: &mut [MaybeUninit<T>]) {
        let v: [f32; C] = if self.border == Border::Transparent {
            if !valid {
                return;
            }
            self.sample_general(x, y, Border::Replicate)
        } else if x.is_finite() && y.is_finite() {
            self.sample_general(x, y, self.border)
        } else {
            std::array::from_fn(|c| self.value[c])
        };
        for c in 0..C {
            out[c].write(T::from_f32(v[c]));
        }
    }
}

/// A rectangle of source points, open, or closed on its low sides (`closed_low`: the
/// footprint `[-0.5, w - 0.5) x [-0.5, h - 0.5)`).
#[derive(Clone, Copy)]
pub(crate) struct FarRect {
    pub x0: f64,
    pub x1: f64,
    pub y0: f64,
    pub y1: f64,
    pub closed_low: bool,
}

impl FarRect {
    /// Whether (x, y) lies outside (true for NaN: no source point).
    #[inline(always)]
    pub(crate) fn excludes(&self, x: f64, y: f64) -> bool {
        let low = if self.closed_low { (x >= self.x0) & (y >= self.y0) } else { (x > self.x0) & (y > self.y0) };
        !(low & (x < self.x1) & (y < self.y1))
    }

    /// Whether the whole segment from a to b lies outside, by a margin that covers the
    /// rounding of the points between them: both ends beyond the same side (the points of a
    /// destination row lie on a line of the source).
    #[inline(always)]
    pub(crate) fn excludes_segment(&self, a: (f64, f64), b: (f64, f64)) -> bool {
        let m = |v: f64| 1e-9 * v.abs().max(1.0);
        let below = |u: f64, lim: f64| u <= lim - m(u);
        let above = |u: f64, lim: f64| u >= lim + m(u);
        (below(a.0, self.x0) && below(b.0, self.x0))
            || (above(a.0, self.x1) && above(b.0, self.x1))
            || (below(a.1, self.y0) && below(b.1, self.y0))
            || (above(a.1, self.y1) && above(b.1, self.y1))
    }
}

#[inline(always)]
fn lerp2(p00: f32, p01: f32, p10: f32, p11: f32, fx: f32, fy: f32) -> f32 {
    // Fused multiply-adds: one rounding each, and the operations the AVX2 kernels use (their
    // vector units run short of slots, not of memory). Without FMA hardware (the baseline
    // instruction set) these are exact library calls, slower but the same numbers.
    let top = fx.mul_add(p01 - p00, p00);
    let bot = fx.mul_add(p11 - p10, p10);
    fy.mul_add(bot - top, top)
}

/// Keys' cubic convolution weights (a = -0.5) of the taps at -1, 0, 1, 2 for offset t in [0, 1).
#[inline(always)]
fn keys(t: f32) -> [f32; 4] {
    const A: f32 = -0.5;
    let near = |s: f32| ((A + 2.0) * s - (A + 3.0)) * s * s + 1.0;
    let far = |s: f32| ((A * s - 5.0 * A) * s + 8.0 * A) * s - 4.0 * A;
    let w0 = far(t + 1.0);
    let w1 = near(t);
    let w2 = near(1.0 - t);
    [w0, w1, w2, 1.0 - w0 - w1 - w2]
}

/// Whether `lo <= x < xlim` and `lo <= y < ylim` (false for NaN), without branches, so that
/// loops of it vectorise.
#[inline(always)]
pub(crate) fn in_rect(x: f64, y: f64, lo: f64, xlim: f64, ylim: f64) -> bool {
    (x >= lo) & (x < xlim) & (y >= lo) & (y < ylim)
}

/// Whether a source point lies in the footprint `[-0.5, w - 0.5) x [-0.5, h - 0.5)`.
#[inline(always)]
fn in_footprint(x: f64, y: f64, w: usize, h: usize) -> bool {
    in_rect(x, y, -0.5, w as f64 - 0.5, h as f64 - 0.5)
}

/// Set every flag of `mask`: 32 at a time with fixed-size copies, which compile to single
/// stores (a fill of a run's length is a call to memset per chunk).
#[inline(always)]
fn fill_mask(mask: &mut [MaybeUninit<bool>], v: bool) {
    let mut parts = mask.chunks_exact_mut(32);
    for p in &mut parts {
        p.copy_from_slice(&[MaybeUninit::new(v); 32]);
    }
    for m in parts.into_remainder() {
        m.write(v);
    }
}

/// Whether each source point lies in the footprint, into `valid` and `mask`.
#[inline(always)]
fn footprint(xs: &[f64], ys: &[f64], w: usize, h: usize, valid: &mut [bool], mask: &mut [MaybeUninit<bool>]) {
    for (((v, m), &x), &y) in valid.iter_mut().zip(mask.iter_mut()).zip(xs).zip(ys) {
        *v = in_footprint(x, y, w, h);
        m.write(*v);
    }
}

/// Bilinear at an interior point into `o` (C samples), the scalar path.
///
/// # Safety
/// 0 <= x < w - 1 and 0 <= y < h - 1 for the view `data`, `stride` come from.
#[inline(always)]
unsafe fn bilinear_interior<T: Pixel, const C: usize>(data: &[T], stride: usize, x: f64, y: f64, o: &mut [MaybeUninit<T>]) {
    let (ix, iy) = (x as i64 as usize, y as i64 as usize);
    let fx = (x - ix as f64) as f32;
    let fy = (y - iy as f64) as f32;
    // The 2x2 taps base + {0, C, stride, stride + C} + c, c < C, are within the view, whose
    // buffer ImageView checked to hold (h - 1) * stride + w * C elements.
    let p = data.as_ptr().add(iy * stride + ix * C);
    let q = p.add(stride);
    for c in 0..C {
        let v = lerp2((*p.add(c)).to_f32(), (*p.add(C + c)).to_f32(), (*q.add(c)).to_f32(), (*q.add(C + c)).to_f32(), fx, fy);
        o.get_unchecked_mut(c).write(T::from_f32(v));
    }
}

/// The explicit kernel over points `i0 .. i1` of a chunk (at least 8, all interior and below
/// its bound, their taps written) into the chunk's `out`.
#[inline(always)]
fn kernel_run<T: Pixel, const C: usize>(ctx: &Ctx<T>, taps: &ChunkTaps, i0: usize, i1: usize, out: &mut [MaybeUninit<T>]) {
    #[cfg(target_arch = "x86_64")]
    {
        let mut i = i0;
        while i < i1 {
            // The last step overlaps the previous one when 8 does not divide the run: its
            // pixels are computed again, to the same values.
            let j = i.min(i1 - 8);
            // SAFETY: only called from the AVX2 instantiation (kernel_domain is None otherwise),
            // with the kernel's existence, the points' bounds and their taps ensured by the caller.
            unsafe { T::bilinear8_avx2::<C>(&ctx.src, taps, j, &mut out[j * C..]) };
            i = j + 8;
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = (ctx, taps, i0, i1, out);
        unreachable!("no explicit kernel on this architecture");
    }
}

/// Whether every point satisfies 0 <= x < lim.0 and 0 <= y < lim.1 (false for NaN). Written
/// without early exit so that it vectorises.
#[inline(always)]
pub(crate) fn all_in_rect(xs: &[f64], ys: &[f64], lim: (f64, f64)) -> bool {
    let mut ok = true;
    for (&x, &y) in xs.iter().zip(ys) {
        ok &= in_rect(x, y, 0.0, lim.0, lim.1);
    }
    ok
}

/// The rectangle `[0, x) x [0, y)` of source points the explicit bilinear kernel takes (all
/// four taps inside, and below the kernel's bound on y), or None where no kernel runs: other
/// interpolations, types or channel counts, or the baseline instruction set.
#[inline(always)]
pub(crate) fn kernel_domain<T: Pixel, const C: usize, const AVX2: bool>(ctx: &Ctx<T>) -> Option<(f64, f64)> {
    #[cfg(target_arch = "x86_64")]
    if AVX2 && ctx.interpolation == Interpolation::Bilinear {
        let (w, h) = (ctx.src.width() as f64, ctx.src.height() as f64);
        return T::bilinear8_avx2_y_limit::<C>(&ctx.src).map(|l| (w - 1.0, l.min(h - 1.0)));
    }
    let _ = ctx;
    None
}

/// The longest run `run_chunk` takes.
pub(crate) const CHUNK_MAX: usize = 128;

/// A chunk's points as the explicit kernels take them: each point's top-left tap offset in the
/// source (as `2^52 + offset` in f64 bits: the low 32 bits are the offset) and its f32
/// fractions. Written with the points, read by the kernels with scalar and broadcast loads.
/// (Public only because [`Pixel`]'s hidden kernel method names it; not reachable outside.)
#[doc(hidden)]
#[repr(C, align(32))]
pub struct ChunkTaps {
    pub(crate) off: [u64; CHUNK_MAX],
    pub(crate) fx: [f32; CHUNK_MAX],
    pub(crate) fy: [f32; CHUNK_MAX],
}

impl ChunkTaps {
    pub(crate) fn new() -> ChunkTaps {
        ChunkTaps { off: [0; CHUNK_MAX], fx: [0.0; CHUNK_MAX], fy: [0.0; CHUNK_MAX] }
    }
}

/// The source layout tap offsets are computed for: row stride and channels, as f64 for the
/// exact offset arithmetic.
#[derive(Clone, Copy)]
pub(crate) struct TapSpec {
    pub stride: f64,
    pub channels: f64,
}

/// What the explicit kernel needs from the point computation: the rectangle of points it takes
/// ([`kernel_domain`]; empty without a kernel), and where to write the points' taps (with a
/// kernel, on AVX2).
pub(crate) struct ForKernel<'a> {
    pub lim: (f64, f64),
    pub taps: Option<(TapSpec, &'a mut ChunkTaps)>,
}

impl ForKernel<'_> {
    /// No kernel: no point is in its domain, no taps.
    pub(crate) fn none() -> ForKernel<'static> {
        ForKernel { lim: (f64::NEG_INFINITY, f64::NEG_INFINITY), taps: None }
    }
}

impl TapSpec {
    pub(crate) fn new<T: Pixel>(src: &ImageView<T>, channels: usize) -> TapSpec {
        TapSpec { stride: src.row_stride() as f64, channels: channels as f64 }
    }
}

/// Sample the source at (xs[i], ys[i]) into pixel i of `out` (`C` samples each) and flag it in
/// `mask` (at most CHUNK_MAX pixels). Coordinates are NaN where there is no source point.
/// `AVX2`: whether the caller runs with AVX2 enabled (then the explicit kernels are used where
/// they exist). `inside`: whether every point lies in [`kernel_domain`] (which is then Some).
/// `taps`: the points' taps, written for every point when `kernel_domain` is Some.
///
/// Every entry of `mask` is written, and every sample of `out` except, with a transparent
/// border, those of invalid pixels: `out` may start uninitialised for the other borders.
#[inline(always)]
pub(crate) fn run_chunk<T: Pixel, const C: usize, const AVX2: bool>(
    ctx: &Ctx<T>,
    xs: &[f64],
    ys: &[f64],
    inside: bool,
    taps: &ChunkTaps,
    out: &mut [MaybeUninit<T>],
    mask: &mut [MaybeUninit<bool>],
) {
    let (w, h) = (ctx.src.width(), ctx.src.height());
    let mut valid = [false; CHUNK_MAX];
    if ctx.interpolation != Interpolation::Bilinear {
        footprint(xs, ys, w, h, &mut valid, mask);
    }
    let stride = ctx.src.row_stride();
    let data = ctx.src.data();
    let transparent = ctx.border == Border::Transparent;
    match ctx.interpolation {
        Interpolation::Nearest => {
            for i in 0..xs.len() {
                let o = &mut out[i * C..i * C + C];
                if valid[i] {
                    let ix = (xs[i] + 0.5).floor() as usize;
                    let iy = (ys[i] + 0.5).floor() as usize;
                    let base = iy * stride + ix * C;
                    write_slice(o, &data[base..base + C]);
                } else if !transparent {
                    ctx.edge_pixel::<C>(xs[i], ys[i], false, o);
                }
            }
        }
        Interpolation::Bilinear => {
            let (xlim, ylim) = (w as f64 - 1.0, h as f64 - 1.0);
            let n = xs.len();
            // The explicit kernel's bound on y (None: no kernel for this type, channel count or
            // CPU): points with 0 <= x < w - 1 and 0 <= y < kylim go through it.
            let kylim = kernel_domain::<T, C, AVX2>(ctx).map(|d| d.1);
            // Most chunks of a warp lie wholly inside the source: the kernel over every pixel,
            // without per-pixel flags.
            if inside && n >= 8 {
                fill_mask(mask, true);
                kernel_run::<T, C>(ctx, taps, 0, n, out);
                return;
            }
            // A chunk across an edge: flags in one pass the compiler vectorises (all taps inside;
            // through the kernel), then runs of kernel pixels and single pixels for the rest.
            let kyl = kylim.unwrap_or(f64::NEG_INFINITY);
            let mut inner = [false; CHUNK_MAX];
            let mut kern = [false; CHUNK_MAX];
            let mut far = [false; CHUNK_MAX];
            let far_rect = ctx.far_rect();
            for ((((i, k), f), &x), &y) in inner.iter_mut().zip(kern.iter_mut()).zip(far.iter_mut()).zip(xs).zip(ys) {
                *i = in_rect(x, y, 0.0, xlim, ylim);
                *k = *i & (y < kyl);
                *f = far_rect.is_some_and(|r| r.excludes(x, y));
            }
            let mut i = 0;
            while i < n {
                if far[i] {
                    let j = i + far[i..n].iter().take_while(|&&f| f).count();
                    ctx.far_run::<C>(&mut out[i * C..j * C], &mut mask[i..j]);
                    i = j;
                    continue;
                }
                let j = i + kern[i..n].iter().take_while(|&&k| k).count();
                if j - i >= 8 {
                    fill_mask(&mut mask[i..j], true);
                    kernel_run::<T, C>(ctx, taps, i, j, out);
                    i = j;
                    continue;
                }
                let (x, y) = (xs[i], ys[i]);
                let o = &mut out[i * C..i * C + C];
                if inner[i] {
                    mask[i].write(true);
                    // SAFETY: the point is interior (0 <= x < w - 1, 0 <= y < h - 1).
                    unsafe { bilinear_interior::<T, C>(data, stride, x, y, o) };
                } else {
                    let v = in_footprint(x, y, w, h);
                    mask[i].write(v);
                    ctx.edge_general::<C>(x, y, v, o);
                }
                i += 1;
            }
        }
        Interpolation::Bicubic => {
            let (xlim, ylim) = (w as f64 - 2.0, h as f64 - 2.0);
            for i in 0..xs.len() {
                let (x, y) = (xs[i], ys[i]);
                let o = &mut out[i * C..i * C + C];
                if x >= 1.0 && x < xlim && y >= 1.0 && y < ylim {
                    let (ix, iy) = (x as i64 as usize, y as i64 as usize);
                    let wx = keys((x - ix as f64) as f32);
                    let wy = keys((y - iy as f64) as f32);
                    let base = (iy - 1) * stride + (ix - 1) * C;
                    let mut acc = [0.0f32; C];
                    for (j, wyj) in wy.iter().enumerate() {
                        let r = &data[base + j * stride..base + j * stride + 4 * C];
                        for c in 0..C {
                            let s = wx[0] * r[c].to_f32()
                                + wx[1] * r[C + c].to_f32()
                                + wx[2] * r[2 * C + c].to_f32()
                                + wx[3] * r[3 * C + c].to_f32();
                            acc[c] += wyj * s;
                        }
                    }
                    for c in 0..C {
                        o[c].write(T::from_f32(acc[c]));
                    }
                } else {
                    ctx.edge_pixel::<C>(x, y, valid[i], o);
                }
            }
        }
    }
}
