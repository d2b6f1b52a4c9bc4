//! The engine shared by perspective warps and remaps: blocks of rows in parallel, each block in
//! tiles of row chunks whose source coordinates (and, for the explicit kernels, tap offsets and
//! fractions) are computed first in one vectorised loop, then sampled. Chunks wholly outside the
//! source are filled without coordinates. The block loop is compiled for baseline x86-64 and for
//! AVX2+FMA.

use super::interp::{kernel_domain, run_chunk, ChunkTaps, Ctx, FarRect, ForKernel, TapSpec, CHUNK_MAX};
use super::{Border, WarpOptions, Warped};
use crate::image::{as_uninit_mut, vec_from_writer, Image, ImageView, Pixel};
use crate::{Error, Result};
use rayon::prelude::*;
use std::mem::MaybeUninit;

/// Pixels per chunk: coordinates of a chunk stay in L1 (2 x 8 x CHUNK bytes).
const CHUNK: usize = CHUNK_MAX;
/// Rows per parallel task (processed in tiles of CHUNK columns): enough tasks to balance,
/// tall enough tiles for cache locality.
const ROWS_PER_TASK: usize = 16;

/// Where each destination pixel samples the source.
pub(crate) trait CoordSource: Sync {
    /// Source coordinates of destination pixels (x0 + i, y), i < xs.len(); NaN where none.
    /// Returns whether every point lies in `kernel.lim`'s rectangle `[0, lim.0) x [0, lim.1)`
    /// (false for NaN). With `kernel.taps` (only with AVX2, at most CHUNK_MAX points), also
    /// writes the points' taps, for every point when there are at least 4; then, when it returns
    /// true for at least 8 points (the kernel takes them all from their taps), only the first
    /// and last entries of `xs`, `ys` need be written. `AVX2`: whether the caller runs with AVX2
    /// enabled (the points are the same either way).
    fn fill<const AVX2: bool>(&self, y: usize, x0: usize, xs: &mut [f64], ys: &mut [f64], kernel: ForKernel<'_>) -> bool;

    /// Whether the points of pixels `x0 .. x0 + n` of row `y` all lie outside `rect` (or do
    /// not exist), so that they need not be computed; false where that cannot be told cheaply.
    fn all_outside(&self, y: usize, x0: usize, n: usize, rect: &FarRect) -> bool {
        let _ = (y, x0, n, rect);
        false
    }
}

/// Output memory the engine writes, possibly uninitialised.
type Out<T> = [MaybeUninit<T>];

pub(crate) use crate::simd::Isa;

/// Warp into `dst` (its size is the output size), returning the validity mask.
pub(crate) fn run<T: Pixel, S: CoordSource>(
    src: &ImageView<T>,
    coords: &S,
    dst: &mut Image<T>,
    opts: &WarpOptions,
    isa: Isa,
) -> Result<Vec<bool>> {
    let c = src.channels();
    if dst.channels() != c {
        return Err(Error::invalid("dst", format!("expected {c} channels like the image, got {}", dst.channels())));
    }
    let w = dst.width();
    // SAFETY: the engine writes initialised samples only.
    run_uninit(src, coords, unsafe { as_uninit_mut(dst.data_mut()) }, w, opts, isa)
}

/// Warp into a new `width x height` image. With a transparent border, which leaves the pixels
/// no source point reaches unwritten, the image starts zeroed; otherwise uninitialised, as
/// the engine writes every sample then.
pub(crate) fn run_new<T: Pixel, S: CoordSource>(
    src: &ImageView<T>,
    coords: &S,
    width: usize,
    height: usize,
    opts: &WarpOptions,
    isa: Isa,
) -> Result<Warped<T>> {
    let zeroed = opts.border == Border::Transparent;
    let c = src.channels();
    // The image and its mask, checked together before either is allocated.
    let per_pixel = (c * std::mem::size_of::<T>() + 1) as u128;
    let bytes = (width as u128).checked_mul(height as u128).and_then(|n| n.checked_mul(per_pixel));
    let what = || format!("a {width} x {height} output with {c} channel(s) of {} byte(s) and its mask", std::mem::size_of::<T>());
    crate::memory::check("size", &what, bytes)?;
    // SAFETY: without a transparent border, `run_uninit` writes every sample (see `run_chunk`
    // and `Ctx::far_run`: each pixel is a kernel, interior, edge or far pixel, and each of
    // those writes all its samples).
    let (image, mask) =
        unsafe { Image::from_writer(width, height, src.channels(), zeroed, |out| run_uninit(src, coords, out, width, opts, isa))? };
    Ok(Warped { image, mask })
}

/// The engine on a row-major `out` of rows of `w` pixels (`src.channels()` samples each):
/// every sample written except those [`run_chunk`] leaves alone (with a transparent border).
fn run_uninit<T: Pixel, S: CoordSource>(
    src: &ImageView<T>,
    coords: &S,
    out: &mut Out<T>,
    w: usize,
    opts: &WarpOptions,
    isa: Isa,
) -> Result<Vec<bool>> {
    let c = src.channels();
    opts.validate::<T>(c)?;
    let mut value = [0.0f32; 4];
    if opts.border == Border::Constant {
        for (v, &b) in value.iter_mut().zip(&opts.border_value) {
            *v = b as f32;
        }
    }
    let ctx = Ctx::new(*src, opts.interpolation, opts.border, value);
    // SAFETY: run_chunk and far_run write every entry of the mask of the pixels they are given,
    // and the rows cover all out.len() / c pixels.
    let (mask, ()) = unsafe {
        vec_from_writer(out.len() / c, |m| {
            match c {
                1 => rows::<T, 1, S>(&ctx, coords, out, m, w, opts.threads, isa),
                2 => rows::<T, 2, S>(&ctx, coords, out, m, w, opts.threads, isa),
                3 => rows::<T, 3, S>(&ctx, coords, out, m, w, opts.threads, isa),
                _ => rows::<T, 4, S>(&ctx, coords, out, m, w, opts.threads, isa),
            }
            Ok(())
        })?
    };
    Ok(mask)
}

fn rows<T: Pixel, const C: usize, S: CoordSource>(
    ctx: &Ctx<T>,
    coords: &S,
    out: &mut Out<T>,
    mask: &mut Out<bool>,
    w: usize,
    threads: usize,
    isa: Isa,
) {
    let task = |(t, (o, m)): (usize, (&mut Out<T>, &mut Out<bool>))| block::<T, C, S>(ctx, coords, t * ROWS_PER_TASK, o, m, w, isa);
    if threads == 1 {
        out.chunks_mut(w * C * ROWS_PER_TASK).zip(mask.chunks_mut(w * ROWS_PER_TASK)).enumerate().for_each(task);
        return;
    }
    let blocks = out.par_chunks_mut(w * C * ROWS_PER_TASK).zip(mask.par_chunks_mut(w * ROWS_PER_TASK)).enumerate();
    // A pool of the requested size, unless the global pool already is one.
    let pool =
        (threads > 1 && threads != rayon::current_num_threads()).then(|| rayon::ThreadPoolBuilder::new().num_threads(threads).build());
    match pool {
        Some(Ok(pool)) => pool.install(|| blocks.for_each(task)),
        // threads == 0, or no new threads available: the global pool (the answer is the same).
        _ => blocks.for_each(task),
    }
}

fn block<T: Pixel, const C: usize, S: CoordSource>(
    ctx: &Ctx<T>,
    coords: &S,
    y0: usize,
    out: &mut Out<T>,
    mask: &mut Out<bool>,
    w: usize,
    isa: Isa,
) {
    match isa {
        Isa::Baseline => block_body::<T, C, S, false>(ctx, coords, y0, out, mask, w),
        // SAFETY: Isa::Avx2 is only chosen after detecting AVX2 and FMA on this CPU.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { block_avx2::<T, C, S>(ctx, coords, y0, out, mask, w) },
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn block_avx2<T: Pixel, const C: usize, S: CoordSource>(
    ctx: &Ctx<T>,
    coords: &S,
    y0: usize,
    out: &mut Out<T>,
    mask: &mut Out<bool>,
    w: usize,
) {
    block_body::<T, C, S, true>(ctx, coords, y0, out, mask, w)
}

/// A block of rows (starting at row y0), in tiles of CHUNK columns: the source pixels a tile
/// reads stay close together in the cache even when the warp rotates the image.
#[inline(always)]
fn block_body<T: Pixel, const C: usize, S: CoordSource, const AVX2: bool>(
    ctx: &Ctx<T>,
    coords: &S,
    y0: usize,
    out: &mut Out<T>,
    mask: &mut Out<bool>,
    w: usize,
) {
    let mut xs = [0.0f64; CHUNK];
    let mut ys = [0.0f64; CHUNK];
    let rows = mask.len() / w;
    // No kernel: an empty domain, no point is in it.
    let domain = kernel_domain::<T, C, AVX2>(ctx);
    let spec = TapSpec::new(&ctx.src, C);
    let mut taps = ChunkTaps::new();
    let far = ctx.far_rect();
    let mut x0 = 0;
    while x0 < w {
        let n = CHUNK.min(w - x0);
        for r in 0..rows {
            let o = &mut out[(r * w + x0) * C..(r * w + x0 + n) * C];
            let m = &mut mask[r * w + x0..r * w + x0 + n];
            // Chunks wholly outside the source (the benchmark's right margin, most of a mosaic
            // canvas's corners) need no coordinates and no flags: two end points decide.
            if far.is_some_and(|f| coords.all_outside(y0 + r, x0, n, &f)) {
                ctx.far_run::<C>(o, m);
                continue;
            }
            let kernel = match domain {
                Some(lim) => ForKernel { lim, taps: Some((spec, &mut taps)) },
                None => ForKernel::none(),
            };
            let inside = coords.fill::<AVX2>(y0 + r, x0, &mut xs[..n], &mut ys[..n], kernel);
            if x0 + n < w {
                prefetch_next::<T, C>(ctx, &xs[..n], &ys[..n], CHUNK.min(w - x0 - n));
            }
            run_chunk::<T, C, AVX2>(ctx, &xs[..n], &ys[..n], inside, &taps, o, m);
        }
        x0 += n;
    }
}

/// Ask for the source lines that the next tile will read in this row (the `m` pixels after
/// the chunk whose points are `xs`, `ys`), one point per cache line of source pixels (64
/// bytes; a destination pixel moves about one source pixel) and both its tap rows: the
/// tile after this one starts with them in the cache instead of waiting for each miss in turn
/// (the tiles' diagonal walks through the source defeat the hardware prefetcher). The points are
/// extrapolated along the chord of this chunk's points, which is close enough for a cache line
/// and costs no division (computing them exactly took a tenth of a gray warp); asked for
/// while this chunk is sampled, they arrive in time.
#[inline(always)]
fn prefetch_next<T: Pixel, const C: usize>(ctx: &Ctx<T>, xs: &[f64], ys: &[f64], m: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let n = xs.len();
        if n < 2 {
            return;
        }
        let (xa, ya, xb, yb) = (xs[0], ys[0], xs[n - 1], ys[n - 1]);
        // No chord without both ends (a point beyond the horizon is NaN).
        if !(xa.is_finite() && ya.is_finite() && xb.is_finite() && yb.is_finite()) {
            return;
        }
        let step = 1.0 / (n - 1) as f64;
        let (dx, dy) = ((xb - xa) * step, (yb - ya) * step);
        let (w, h) = (ctx.src.width() as f64, ctx.src.height() as f64);
        let stride = ctx.src.row_stride();
        let base = ctx.src.data().as_ptr();
        // At least 4 points a chunk: a rotation or a shrink moves faster through the source.
        let every = (64 / (C * std::mem::size_of::<T>())).clamp(1, CHUNK / 4);
        for k in (1..=m).step_by(every) {
            // Plain products: no fused operation to emulate on the baseline instruction set.
            let (x, y) = (xb + dx * k as f64, yb + dy * k as f64);
            if x >= 0.0 && y >= 0.0 && x < w && y < h {
                // SAFETY: 0 <= x < w and 0 <= y < h are finite and fit i64: single truncating
                // conversions (`as usize` saturates, a dozen instructions per point).
                let (ix, iy) = unsafe { (x.to_int_unchecked::<i64>() as usize, y.to_int_unchecked::<i64>() as usize) };
                let p = base.wrapping_add(iy * stride + ix * C) as *const i8;
                // SAFETY: prefetching has no architectural effect, whatever the address.
                unsafe {
                    _mm_prefetch::<_MM_HINT_T0>(p);
                    _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(stride * std::mem::size_of::<T>()));
                }
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (ctx, xs, ys, m);
}
