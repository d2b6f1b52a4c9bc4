//! Perspective warps: every destination pixel samples the source at `dst_from_src^-1 * dst`.

use super::engine::{self, CoordSource, Isa};
use super::interp::{in_rect, ChunkTaps, FarRect, ForKernel, TapSpec};
use super::{WarpOptions, Warped};
use crate::image::{Image, ImageView, Pixel};
use crate::{Error, Result};
use nalgebra::{Matrix3, Vector3};

/// A pixel-aligned rectangle of the destination plane: pixels `x0 .. x0 + width` by
/// `y0 .. y0 + height` (pixel centres at integer coordinates).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bounds {
    pub x0: i64,
    pub y0: i64,
    pub width: usize,
    pub height: usize,
}

/// Largest canvas automatic bounds produce (pixels), so that a nearly degenerate homography is
/// refused instead of allocating without limit.
const MAX_CANVAS_PIXELS: f64 = (1u64 << 28) as f64;

impl Bounds {
    /// The translation from destination coordinates to canvas pixels of this rectangle
    /// (destination point (x0, y0) is canvas pixel (0, 0)): compose as `canvas_from_dst * dst_from_src`.
    pub fn canvas_from_dst(&self) -> Matrix3<f64> {
        Matrix3::new(1.0, 0.0, -(self.x0 as f64), 0.0, 1.0, -(self.y0 as f64), 0.0, 0.0, 1.0)
    }

    /// The smallest rectangle containing both.
    pub fn union(&self, other: &Bounds) -> Bounds {
        let x0 = self.x0.min(other.x0);
        let y0 = self.y0.min(other.y0);
        let x1 = (self.x0 + self.width as i64).max(other.x0 + other.width as i64);
        let y1 = (self.y0 + self.height as i64).max(other.y0 + other.height as i64);
        Bounds { x0, y0, width: (x1 - x0) as usize, height: (y1 - y0) as usize }
    }
}

/// `dst_from_src` checked (finite, invertible) and inverted, with the sign chosen so that the
/// source's centre maps to a positive homogeneous w: then a destination pixel whose source point
/// has w <= 0 lies beyond the horizon (no source pixel maps there).
fn src_from_dst(dst_from_src: &Matrix3<f64>, width: usize, height: usize) -> Result<Matrix3<f64>> {
    if dst_from_src.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid("dst_from_src", format!("expected finite entries, got {dst_from_src:?}")));
    }
    let scale = dst_from_src.amax();
    if scale == 0.0 {
        return Err(Error::degenerate("dst_from_src is zero"));
    }
    let h = dst_from_src / scale;
    let sv = h.singular_values();
    if sv.min() <= 1e-14 * sv.max() {
        return Err(Error::degenerate(format!("dst_from_src is singular (singular values {:?})", sv.as_slice())));
    }
    let mut g = h.try_inverse().ok_or_else(|| Error::degenerate("dst_from_src is singular"))?;
    let centre = Vector3::new((width as f64 - 1.0) / 2.0, (height as f64 - 1.0) / 2.0, 1.0);
    if (h * centre)[2] < 0.0 {
        g = -g;
    }
    Ok(g)
}

const fn iota<const N: usize>() -> [f64; N] {
    let mut a = [0.0; N];
    let mut i = 0;
    while i < N {
        a[i] = i as f64;
        i += 1;
    }
    a
}
const IOTA: [f64; 256] = iota::<256>();

struct Perspective {
    g: [f64; 9],
}

/// Below this homogeneous w (and above 0) a point's 1 / w may overflow and its coordinates be
/// NaN (0 * inf); such points are far beyond the source anyway.
const W_MIN: f64 = 1e-300;

impl Perspective {
    fn new<T: Pixel>(dst_from_src: &Matrix3<f64>, src: &ImageView<T>) -> Result<Perspective> {
        let g = src_from_dst(dst_from_src, src.width(), src.height())?;
        Ok(Perspective { g: [g[(0, 0)], g[(0, 1)], g[(0, 2)], g[(1, 0)], g[(1, 1)], g[(1, 2)], g[(2, 0)], g[(2, 1)], g[(2, 2)]] })
    }

    /// X, Y, W of a row's column 0: along a row they are this base plus x times a constant.
    #[inline(always)]
    fn base(&self, y: usize) -> (f64, f64, f64) {
        let (g, yf) = (&self.g, y as f64);
        (g[1] * yf + g[2], g[4] * yf + g[5], g[7] * yf + g[8])
    }

    /// X, Y, W of destination column `x` of the row whose base is `base`. Fused: one rounding,
    /// and one operation where the vector path is short of them (without FMA hardware, exact
    /// library calls).
    #[inline(always)]
    fn homogeneous(&self, base: (f64, f64, f64), x: f64) -> (f64, f64, f64) {
        let g = &self.g;
        (g[0].mul_add(x, base.0), g[3].mul_add(x, base.1), g[6].mul_add(x, base.2))
    }

    /// The points of pixels x0 + i: the reference that [`Self::fill_avx2`] matches bit for bit.
    /// The column x = x0 + i is exact in f64, so a pixel's point does not depend on the run it
    /// is in.
    #[inline(always)]
    fn fill_scalar(&self, base: (f64, f64, f64), x0: usize, xs: &mut [f64], ys: &mut [f64], lim: (f64, f64)) -> bool {
        let xf = x0 as f64;
        let n = xs.len().min(IOTA.len());
        let mut inside = true;
        for ((sx, sy), &i) in xs[..n].iter_mut().zip(ys[..n].iter_mut()).zip(&IOTA[..n]) {
            (*sx, *sy) = project(self.homogeneous(base, xf + i));
            inside &= in_rect(*sx, *sy, 0.0, lim.0, lim.1);
        }
        inside
    }

    /// The ends of the run of pixels `x0 .. x0 + n`, when they tell that every point of the run
    /// lies in front of the horizon and inside `[0, lim.0) x [0, lim.1)` by a margin: w is
    /// affine along the row (its rounding monotone), and the points lie on the segment between
    /// the ends' points, each within a few ulps of the run's largest coordinate (far below the
    /// margin of 1e-9 of the rectangle).
    #[inline(always)]
    fn surely_inside(&self, base: (f64, f64, f64), x0: usize, n: usize, lim: (f64, f64)) -> Option<((f64, f64), (f64, f64))> {
        let (a, b) = (self.homogeneous(base, x0 as f64), self.homogeneous(base, (x0 + n - 1) as f64));
        if !(a.2 >= W_MIN && b.2 >= W_MIN) {
            return None;
        }
        let (pa, pb) = (project(a), project(b));
        let within = |u: f64, v: f64, l: f64| {
            let m = 1e-9 * (1.0 + l.abs());
            u.min(v) >= m && u.max(v) < l - m
        };
        (within(pa.0, pb.0, lim.0) && within(pa.1, pb.1, lim.1)).then_some((pa, pb))
    }

    /// The points of the 4 pixels whose columns are the lanes of `x`, as [`Self::fill_avx2`]
    /// computes them.
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn points4(
        &self,
        base: (f64, f64, f64),
        x: std::arch::x86_64::__m256d,
    ) -> (std::arch::x86_64::__m256d, std::arch::x86_64::__m256d) {
        use std::arch::x86_64::*;
        let (g, v) = (&self.g, _mm256_set1_pd);
        let xw = _mm256_fmadd_pd(v(g[0]), x, v(base.0));
        let yw = _mm256_fmadd_pd(v(g[3]), x, v(base.1));
        let w = _mm256_fmadd_pd(v(g[6]), x, v(base.2));
        let inv = _mm256_div_pd(v(1.0), w);
        (_mm256_mul_pd(xw, inv), _mm256_mul_pd(yw, inv))
    }

    /// The taps of pixels `x0 .. x0 + n` (4 <= n <= CHUNK_MAX) of a run [`Self::surely_inside`]
    /// accepted: no points stored and no rectangle test, which [`Self::fill_avx2`] does beside
    /// the division that bounds it (two stores and five minima or maxima per 4 points).
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn taps_avx2(&self, base: (f64, f64, f64), x0: usize, n: usize, spec: TapSpec, t: &mut ChunkTaps) {
        use std::arch::x86_64::*;
        assert!((4..=super::interp::CHUNK_MAX).contains(&n));
        let first = |j: usize| _mm256_add_pd(_mm256_set1_pd((x0 + j) as f64), _mm256_setr_pd(0.0, 1.0, 2.0, 3.0));
        let mut x = first(0);
        let mut i = 0;
        while i + 4 <= n {
            let (px, py) = self.points4(base, x);
            super::avx2::taps4(px, py, spec, t, i);
            x = _mm256_add_pd(x, _mm256_set1_pd(4.0));
            i += 4;
        }
        if i < n {
            // The last group overlaps written ones (their points are the same).
            let j = n - 4;
            let (px, py) = self.points4(base, first(j));
            super::avx2::taps4(px, py, spec, t, j);
        }
    }

    /// [`Self::fill_scalar`] four points at a time, with fewer operations per point: the
    /// rectangle test from the points' extremes (min and max pass over NaN, so the points are
    /// also required to have w >= W_MIN, which keeps them free of NaN), and the points with
    /// w <= 0 set to NaN afterwards, only in rows that have any.
    ///
    /// With `TAPS` (and `kernel.taps`, at most CHUNK_MAX points) the points' taps are written
    /// in the same loop: the division bounds its speed, and their operations fit beside it.
    ///
    /// # Safety
    /// The CPU has AVX2.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn fill_avx2<const TAPS: bool>(
        &self,
        base: (f64, f64, f64),
        x0: usize,
        xs: &mut [f64],
        ys: &mut [f64],
        kernel: ForKernel<'_>,
    ) -> bool {
        use std::arch::x86_64::*;
        let g = &self.g;
        let n = xs.len().min(ys.len());
        let lim = kernel.lim;
        debug_assert_eq!(TAPS, kernel.taps.is_some(), "TAPS says whether there are taps to write");
        let (spec, t) = match kernel.taps {
            Some(st) => st,
            None => {
                assert!(!TAPS, "taps to write without a place for them");
                (TapSpec { stride: 0.0, channels: 0.0 }, &mut ChunkTaps::new())
            }
        };
        assert!(!TAPS || n <= super::interp::CHUNK_MAX);
        let v = _mm256_set1_pd;
        let (g6, bw) = (v(g[6]), v(base.2));
        let (four, wmin) = (v(4.0), v(W_MIN));
        let mut x = _mm256_add_pd(v(x0 as f64), _mm256_setr_pd(0.0, 1.0, 2.0, 3.0));
        let (mut lx, mut hx) = (v(f64::INFINITY), v(f64::NEG_INFINITY));
        let (mut ly, mut hy) = (lx, hx);
        let mut wlo = v(f64::INFINITY);
        let mut i = 0;
        while i + 4 <= n {
            let w = _mm256_fmadd_pd(g6, x, bw);
            let (px, py) = self.points4(base, x);
            _mm256_storeu_pd(xs.as_mut_ptr().add(i), px);
            _mm256_storeu_pd(ys.as_mut_ptr().add(i), py);
            if TAPS {
                super::avx2::taps4(px, py, spec, t, i);
            }
            // w is never NaN (finite matrix and columns): its minimum decides.
            wlo = _mm256_min_pd(w, wlo);
            lx = _mm256_min_pd(px, lx);
            hx = _mm256_max_pd(px, hx);
            ly = _mm256_min_pd(py, ly);
            hy = _mm256_max_pd(py, hy);
            x = _mm256_add_pd(x, four);
            i += 4;
        }
        let lanes = |a: __m256d| {
            let mut l = [0.0f64; 4];
            _mm256_storeu_pd(l.as_mut_ptr(), a);
            l
        };
        let mut front = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(wlo, wmin)) == 0xF;
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for (k, (l, h)) in [(lx, hx), (ly, hy)].into_iter().enumerate() {
            lo[k] = lanes(l).into_iter().fold(lo[k], f64::min);
            hi[k] = lanes(h).into_iter().fold(hi[k], f64::max);
        }
        if !front {
            // Some point with w < W_MIN: the ones with w <= 0 have no source point.
            for j in 0..i {
                if !(self.homogeneous(base, (x0 + j) as f64).2 > 0.0) {
                    xs[j] = f64::NAN;
                    ys[j] = f64::NAN;
                }
            }
        }
        // The last n % 4 points as the scalar path computes them.
        for j in i..n {
            let h = self.homogeneous(base, (x0 + j) as f64);
            let (px, py) = project(h);
            xs[j] = px;
            ys[j] = py;
            front &= h.2 >= W_MIN;
            lo = [lo[0].min(px), lo[1].min(py)];
            hi = [hi[0].max(px), hi[1].max(py)];
        }
        if TAPS && i < n && n >= 4 {
            // The last points' taps from the four last points (overlapping written ones).
            let j = n - 4;
            super::avx2::taps4(_mm256_loadu_pd(xs.as_ptr().add(j)), _mm256_loadu_pd(ys.as_ptr().add(j)), spec, t, j);
        }
        front & (lo[0] >= 0.0) & (hi[0] < lim.0) & (lo[1] >= 0.0) & (hi[1] < lim.1)
    }
}

/// The source point of homogeneous (X, Y, W): NaN where w <= 0 (beyond the horizon, no source
/// point). One division per pixel (the extra rounding of the products is 1e-16 relative).
#[inline(always)]
fn project((xw, yw, w): (f64, f64, f64)) -> (f64, f64) {
    let inv = if w > 0.0 { 1.0 / w } else { f64::NAN };
    (xw * inv, yw * inv)
}

impl CoordSource for Perspective {
    #[inline(always)]
    fn fill<const AVX2: bool>(&self, y: usize, x0: usize, xs: &mut [f64], ys: &mut [f64], mut kernel: ForKernel<'_>) -> bool {
        let base = self.base(y);
        #[cfg(target_arch = "x86_64")]
        if AVX2 {
            // SAFETY: AVX2 is only true in the engine's AVX2 instantiation. Separate loops for
            // runs with taps and without, rather than a test in the loop.
            return unsafe {
                let n = xs.len().min(ys.len());
                // A run the kernel takes whole needs only its taps (and its ends, which the
                // engine's prefetch reads).
                let lean = if kernel.taps.is_some() && n >= 8 { self.surely_inside(base, x0, n, kernel.lim) } else { None };
                if let (Some((a, b)), Some((spec, t))) = (lean, kernel.taps.as_mut()) {
                    self.taps_avx2(base, x0, n, *spec, t);
                    (xs[0], ys[0], xs[n - 1], ys[n - 1]) = (a.0, a.1, b.0, b.1);
                    return true;
                }
                match kernel.taps {
                    Some(_) => self.fill_avx2::<true>(base, x0, xs, ys, kernel),
                    None => self.fill_avx2::<false>(base, x0, xs, ys, kernel),
                }
            };
        }
        self.fill_scalar(base, x0, xs, ys, kernel.lim)
    }

    fn all_outside(&self, y: usize, x0: usize, n: usize, rect: &FarRect) -> bool {
        let base = self.base(y);
        let (a, b) = (self.homogeneous(base, x0 as f64), self.homogeneous(base, (x0 + n - 1) as f64));
        // w is affine along the row: w <= 0 at both ends means no source point anywhere, and
        // w > 0 at both ends means the points are the segment between the ends' points.
        if a.2 <= 0.0 && b.2 <= 0.0 {
            return true;
        }
        a.2 > 0.0 && b.2 > 0.0 && rect.excludes_segment((a.0 / a.2, a.1 / a.2), (b.0 / b.2, b.1 / b.2))
    }
}

pub(crate) fn warp_into_isa<T: Pixel>(
    src: &ImageView<T>,
    dst_from_src: &Matrix3<f64>,
    dst: &mut Image<T>,
    opts: &WarpOptions,
    isa: Isa,
) -> Result<Vec<bool>> {
    engine::run(src, &Perspective::new(dst_from_src, src)?, dst, opts, isa)
}

/// Warp `src` by the homography `dst_from_src` (x_dst ~ H x_src, pixels, (0, 0) = centre of the
/// top-left pixel) into `dst`, whose size is the output size. Every pixel of `dst` is written,
/// except with [`Border::Transparent`](super::Border::Transparent), where the pixels whose
/// source point lies outside the source footprint keep their value.
///
/// Returns the validity mask (row-major, `dst.width() * dst.height()`): `true` where the source
/// point lies in the source footprint `[-0.5, w - 0.5) x [-0.5, h - 0.5)` and in front of the
/// horizon. Errors: non-finite or singular `dst_from_src`, `dst` with another channel count, a
/// `border_value` that does not fit the sample type.
pub fn warp_perspective_into<T: Pixel>(
    src: &ImageView<T>,
    dst_from_src: &Matrix3<f64>,
    dst: &mut Image<T>,
    opts: &WarpOptions,
) -> Result<Vec<bool>> {
    warp_into_isa(src, dst_from_src, dst, opts, Isa::best())
}

/// Warp `src` by `dst_from_src` into a new `width x height` image (destination pixel (0, 0) at
/// destination coordinates (0, 0)). See [`warp_perspective_into`].
pub fn warp_perspective<T: Pixel>(
    src: &ImageView<T>,
    dst_from_src: &Matrix3<f64>,
    width: usize,
    height: usize,
    opts: &WarpOptions,
) -> Result<Warped<T>> {
    engine::run_new(src, &Perspective::new(dst_from_src, src)?, width, height, opts, Isa::best())
}

/// The pixel rectangle of the destination plane containing the whole warped footprint of a
/// `width x height` source (its four corners (-0.5, -0.5) ... (w - 0.5, h - 0.5) mapped by
/// `dst_from_src`). Errors: the horizon crosses the source (part of it maps to infinity, so no
/// finite rectangle contains it), or the rectangle would exceed 2^28 pixels.
pub fn warped_bounds(dst_from_src: &Matrix3<f64>, width: usize, height: usize) -> Result<Bounds> {
    if width == 0 || height == 0 {
        return Err(Error::invalid("image", format!("expected a non-empty image, got {width}x{height}")));
    }
    // Checks dst_from_src; the corners are mapped with the matrix itself, not an inverse of the
    // inverse, so that exact cases (translations by half pixels) stay exact.
    src_from_dst(dst_from_src, width, height)?;
    let centre = Vector3::new((width as f64 - 1.0) / 2.0, (height as f64 - 1.0) / 2.0, 1.0);
    let h = if (dst_from_src * centre)[2] < 0.0 { -dst_from_src } else { *dst_from_src };
    let (w, hh) = (width as f64 - 0.5, height as f64 - 0.5);
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for (x, y) in [(-0.5, -0.5), (w, -0.5), (w, hh), (-0.5, hh)] {
        let p = h * Vector3::new(x, y, 1.0);
        // With g's sign convention the source centre has positive w; a corner at w <= 0 means the
        // horizon crosses the source footprint.
        if !(p[2] > 1e-12 * p.amax()) {
            return Err(Error::degenerate(format!(
                "dst_from_src maps source corner ({x}, {y}) to infinity or beyond: the warped image is unbounded"
            )));
        }
        for k in 0..2 {
            lo[k] = lo[k].min(p[k] / p[2]);
            hi[k] = hi[k].max(p[k] / p[2]);
        }
    }
    // The pixels whose footprints [c - 0.5, c + 0.5) meet the warped footprint's extent [lo, hi)
    // (half-open like every footprint, so an identity warp keeps the source's size).
    let x0 = (lo[0] + 0.5).floor();
    let y0 = (lo[1] + 0.5).floor();
    let x1 = (hi[0] + 0.5).ceil() - 1.0;
    let y1 = (hi[1] + 0.5).ceil() - 1.0;
    let (bw, bh) = (x1 - x0 + 1.0, y1 - y0 + 1.0);
    if !(bw * bh <= MAX_CANVAS_PIXELS) || x0.abs() > 1e15 || y0.abs() > 1e15 {
        return Err(Error::invalid(
            "dst_from_src",
            format!("expected a warp with bounded output, automatic bounds would be {bw} x {bh} pixels"),
        ));
    }
    Ok(Bounds { x0: x0 as i64, y0: y0 as i64, width: bw as usize, height: bh as usize })
}

/// Warp `src` by `dst_from_src` onto the smallest canvas containing the whole warped image
/// ([`warped_bounds`]). Canvas pixel (i, j) is destination point (i + x0, j + y0): the homography
/// actually applied is `bounds.canvas_from_dst() * dst_from_src`.
pub fn warp_perspective_auto<T: Pixel>(src: &ImageView<T>, dst_from_src: &Matrix3<f64>, opts: &WarpOptions) -> Result<(Warped<T>, Bounds)> {
    let b = warped_bounds(dst_from_src, src.width(), src.height())?;
    let warped = warp_perspective(src, &(b.canvas_from_dst() * dst_from_src), b.width, b.height, opts)?;
    Ok((warped, b))
}

#[cfg(test)]
mod tests {
    use super::super::{Border, Interpolation};
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn opts(interpolation: Interpolation, border: Border) -> WarpOptions {
        WarpOptions { interpolation, border, border_value: [7.0, 8.0, 9.0, 10.0], threads: 1 }
    }

    fn random_image<T: Pixel>(w: usize, h: usize, c: usize, seed: u64, f: impl Fn(f64) -> T) -> Image<T> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        Image::from_vec((0..w * h * c).map(|_| f(rng.random::<f64>())).collect(), w, h, c).unwrap()
    }

    fn u8_image(w: usize, h: usize, c: usize, seed: u64) -> Image<u8> {
        random_image(w, h, c, seed, |r| (r * 255.0) as u8)
    }

    /// A homography with perspective, mildly rotating and scaling a w x h image.
    fn some_homography() -> Matrix3<f64> {
        Matrix3::new(0.9, 0.12, 3.3, -0.08, 1.05, 1.7, 0.0011, -0.0007, 1.0)
    }

    fn apply(m: &Matrix3<f64>, x: f64, y: f64) -> (f64, f64, f64) {
        let p = m * Vector3::new(x, y, 1.0);
        (p[0] / p[2], p[1] / p[2], p[2])
    }

    #[test]
    fn identity_is_exact_for_every_interpolation() {
        let src = u8_image(23, 17, 3, 1);
        for interp in [Interpolation::Nearest, Interpolation::Bilinear, Interpolation::Bicubic] {
            let out = warp_perspective(&src.view(), &Matrix3::identity(), 23, 17, &opts(interp, Border::Replicate)).unwrap();
            assert_eq!(out.image, src, "{interp:?}");
            assert!(out.mask.iter().all(|&m| m));
        }
    }

    #[test]
    fn integer_translation_shifts_and_masks() {
        let src = u8_image(10, 8, 1, 2);
        let h = Matrix3::new(1.0, 0.0, 2.0, 0.0, 1.0, -1.0, 0.0, 0.0, 1.0);
        for interp in [Interpolation::Nearest, Interpolation::Bilinear, Interpolation::Bicubic] {
            let out = warp_perspective(&src.view(), &h, 10, 8, &opts(interp, Border::Constant)).unwrap();
            for y in 0..8 {
                for x in 0..10 {
                    let inside = x >= 2 && y + 1 < 8;
                    assert_eq!(out.mask[y * 10 + x], inside);
                    let want = if inside { src.pixel(x - 2, y + 1)[0] } else { 7 };
                    assert_eq!(out.image.pixel(x, y)[0], want, "{interp:?} at ({x}, {y})");
                }
            }
        }
    }

    /// Bilinear of the exact f64 source point with f64 weights (replicate border), per channel.
    fn reference_bilinear(src: &Image<u8>, x: f64, y: f64, c: usize) -> f64 {
        let (w, h) = (src.width() as i64, src.height() as i64);
        let at = |i: i64, j: i64| src.pixel(i.clamp(0, w - 1) as usize, j.clamp(0, h - 1) as usize)[c] as f64;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (i, j) = (x0 as i64, y0 as i64);
        (1.0 - fy) * ((1.0 - fx) * at(i, j) + fx * at(i + 1, j)) + fy * ((1.0 - fx) * at(i, j + 1) + fx * at(i + 1, j + 1))
    }

    #[test]
    fn bilinear_is_within_half_an_lsb_of_the_f64_evaluation() {
        let src = u8_image(64, 48, 3, 3);
        let h = some_homography();
        let g = h.try_inverse().unwrap();
        let out = warp_perspective(&src.view(), &h, 70, 50, &opts(Interpolation::Bilinear, Border::Transparent)).unwrap();
        let mut checked = 0;
        for y in 0..50 {
            for x in 0..70 {
                let (sx, sy, _) = apply(&g, x as f64, y as f64);
                let valid = (-0.5..63.5).contains(&sx) && (-0.5..47.5).contains(&sy);
                assert_eq!(out.mask[y * 70 + x], valid);
                if valid {
                    for c in 0..3 {
                        let e = (out.image.pixel(x, y)[c] as f64 - reference_bilinear(&src, sx, sy, c)).abs();
                        // Rounded to nearest: 0.5 LSB, plus f32 blending error (< 1e-3 LSB at 255).
                        assert!(e <= 0.5 + 1e-3, "({x}, {y}) channel {c}: error {e}");
                    }
                    checked += 1;
                }
            }
        }
        assert!(checked > 2000);
    }

    #[test]
    fn float_bilinear_matches_f64_closely() {
        let src: Image<f32> = random_image(40, 30, 1, 4, |r| r as f32);
        let h = some_homography();
        let g = h.try_inverse().unwrap();
        let out = warp_perspective(&src.view(), &h, 40, 30, &opts(Interpolation::Bilinear, Border::Replicate)).unwrap();
        let src8 = Image::from_vec(src.data().to_vec(), 40, 30, 1).unwrap();
        for y in 0..30 {
            for x in 0..40 {
                let (sx, sy, _) = apply(&g, x as f64, y as f64);
                let (w, hh) = (40i64, 30i64);
                let at = |i: i64, j: i64| src8.pixel(i.clamp(0, w - 1) as usize, j.clamp(0, hh - 1) as usize)[0] as f64;
                let (x0, y0) = (sx.floor(), sy.floor());
                let (fx, fy) = (sx - x0, sy - y0);
                let (i, j) = (x0 as i64, y0 as i64);
                let want =
                    (1.0 - fy) * ((1.0 - fx) * at(i, j) + fx * at(i + 1, j)) + fy * ((1.0 - fx) * at(i, j + 1) + fx * at(i + 1, j + 1));
                // f32 arithmetic on values in [0, 1]: a few ulps.
                assert!((out.image.pixel(x, y)[0] as f64 - want).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn simd_and_threads_give_the_baseline_result_bit_for_bit() {
        let h = some_homography();
        for c in 1..=4 {
            let s8 = u8_image(57, 41, c, 10 + c as u64);
            let s16: Image<u16> = random_image(57, 41, c, 20 + c as u64, |r| (r * 65535.0) as u16);
            let sf: Image<f32> = random_image(57, 41, c, 30 + c as u64, |r| (r * 2.0 - 0.5) as f32);
            for interp in [Interpolation::Nearest, Interpolation::Bilinear, Interpolation::Bicubic] {
                for border in [Border::Constant, Border::Replicate, Border::Reflect, Border::Reflect101, Border::Transparent] {
                    let o = opts(interp, border);
                    macro_rules! same {
                        ($src:expr) => {{
                            let mut base = Image::new(61, 45, c).unwrap();
                            let m0 = warp_into_isa(&$src.view(), &h, &mut base, &o, Isa::Baseline).unwrap();
                            for isa in Isa::available() {
                                let mut best = Image::new(61, 45, c).unwrap();
                                let m1 = warp_into_isa(&$src.view(), &h, &mut best, &o, isa).unwrap();
                                assert_eq!((&base, &m0), (&best, &m1), "{interp:?} {border:?} c={c} {isa:?}");
                            }
                            for threads in [0, 3] {
                                let mut par = Image::new(61, 45, c).unwrap();
                                let m2 = warp_into_isa(&$src.view(), &h, &mut par, &WarpOptions { threads, ..o }, Isa::best()).unwrap();
                                assert_eq!((&base, &m0), (&par, &m2), "threads {threads}");
                            }
                        }};
                    }
                    same!(s8);
                    same!(s16);
                    same!(sf);
                }
            }
        }
    }

    #[test]
    fn pixels_beyond_the_horizon_are_invalid_and_constant() {
        // w = 1 - x / 20: the destination line x = 20 is the image of the source's line at infinity.
        let h = Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0 / 20.0, 0.0, 1.0);
        let src = u8_image(16, 8, 1, 5);
        for border in [Border::Constant, Border::Replicate, Border::Reflect] {
            let out = warp_perspective(&src.view(), &h, 40, 8, &opts(Interpolation::Bilinear, border)).unwrap();
            for y in 0..8 {
                for x in 20..40 {
                    assert!(!out.mask[y * 40 + x]);
                    let want = if border == Border::Constant { 7 } else { 0 };
                    assert_eq!(out.image.pixel(x, y)[0], want, "({x}, {y}) {border:?}");
                }
            }
        }
        // The same homography scaled by -1 is the same map and gives the same result.
        let a = warp_perspective(&src.view(), &h, 40, 8, &opts(Interpolation::Bilinear, Border::Constant)).unwrap();
        let b = warp_perspective(&src.view(), &(-h), 40, 8, &opts(Interpolation::Bilinear, Border::Constant)).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn transparent_keeps_the_destination_outside() {
        let src = u8_image(8, 8, 2, 6);
        let h = Matrix3::new(1.0, 0.0, 4.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        let mut dst = Image::from_vec(vec![200u8; 12 * 8 * 2], 12, 8, 2).unwrap();
        let mask = warp_perspective_into(&src.view(), &h, &mut dst, &opts(Interpolation::Bilinear, Border::Transparent)).unwrap();
        for y in 0..8 {
            for x in 0..12 {
                let want = if x >= 4 { src.pixel(x - 4, y) } else { &[200, 200][..] };
                assert_eq!(dst.pixel(x, y), want);
                assert_eq!(mask[y * 12 + x], x >= 4);
            }
        }
    }

    /// The AVX2 point computation against the scalar one, bit for bit, with the rectangle test:
    /// rows across the horizon, every run length and start.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_points_equal_the_scalar_points() {
        if Isa::best() == Isa::Baseline {
            return; // no AVX2 on this CPU: the scalar path is the only one
        }
        // The destination line x = 20 is the horizon; rows also leave the source sideways.
        let hs = [Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0 / 20.0, 0.0, 1.0), some_homography()];
        let (mut inside, mut outside) = (0, 0);
        for h in hs {
            let g = src_from_dst(&h, 16, 8).unwrap();
            let p = Perspective { g: [g[(0, 0)], g[(0, 1)], g[(0, 2)], g[(1, 0)], g[(1, 1)], g[(1, 2)], g[(2, 0)], g[(2, 1)], g[(2, 2)]] };
            for lim in [(15.0, 7.0), (1e9, 1e9)] {
                for y in [0, 3, 7] {
                    for x0 in [0, 1, 5, 17] {
                        for n in [1, 3, 4, 7, 8, 30, 128] {
                            let (mut a, mut b) = ((vec![0.0; n], vec![0.0; n]), (vec![0.0; n], vec![0.0; n]));
                            let base = p.base(y);
                            let fa = p.fill_scalar(base, x0, &mut a.0, &mut a.1, lim);
                            // SAFETY: AVX2 checked above.
                            let fb = unsafe { p.fill_avx2::<false>(base, x0, &mut b.0, &mut b.1, ForKernel { lim, taps: None }) };
                            let bits = |v: &[f64]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
                            assert_eq!((bits(&a.0), bits(&a.1)), (bits(&b.0), bits(&b.1)), "y {y} x0 {x0} n {n}");
                            assert_eq!(fa, fb, "y {y} x0 {x0} n {n} lim {lim:?}");
                            if fa {
                                inside += 1;
                            } else {
                                outside += 1;
                            }
                        }
                    }
                }
            }
        }
        assert!(inside > 20 && outside > 20, "inside {inside}, outside {outside}");
    }

    /// Runs the end points accept take the lean loop: every run they accept is inside by the
    /// exact test, its taps and ends are those of the full loop, and runs at the rectangle's
    /// edges (a point a few ulps outside) are refused.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn runs_accepted_by_their_ends_have_the_full_loops_taps() {
        if Isa::best() == Isa::Baseline {
            return; // no AVX2 on this CPU: the scalar path is the only one
        }
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let (mut accepted, mut refused_inside) = (0, 0);
        let spec = TapSpec { stride: 300.0, channels: 1.0 };
        for _ in 0..40 {
            let h = Matrix3::new(
                rng.random_range(0.6..1.4),
                rng.random_range(-0.4..0.4),
                rng.random_range(-60.0..60.0),
                rng.random_range(-0.4..0.4),
                rng.random_range(0.6..1.4),
                rng.random_range(-60.0..60.0),
                rng.random_range(-2e-3..2e-3),
                rng.random_range(-2e-3..2e-3),
                1.0,
            );
            let g = src_from_dst(&h, 300, 200).unwrap();
            let p = Perspective { g: [g[(0, 0)], g[(0, 1)], g[(0, 2)], g[(1, 0)], g[(1, 1)], g[(1, 2)], g[(2, 0)], g[(2, 1)], g[(2, 2)]] };
            let lim = (299.0, 199.0);
            for y in (0..240).step_by(7) {
                for (x0, n) in [(0, 128), (37, 128), (128, 64), (250, 9), (3, 8)] {
                    let base = p.base(y);
                    let (mut xs, mut ys) = (vec![0.0; n], vec![0.0; n]);
                    let (mut full, mut lean) = (ChunkTaps::new(), ChunkTaps::new());
                    // SAFETY: AVX2 checked above.
                    let inside =
                        unsafe { p.fill_avx2::<true>(base, x0, &mut xs, &mut ys, ForKernel { lim, taps: Some((spec, &mut full)) }) };
                    let Some((a, b)) = p.surely_inside(base, x0, n, lim) else {
                        refused_inside += inside as usize;
                        continue;
                    };
                    assert!(inside, "y {y} x0 {x0} n {n}");
                    accepted += 1;
                    assert_eq!((a, b), ((xs[0], ys[0]), (xs[n - 1], ys[n - 1])));
                    // SAFETY: AVX2 checked above.
                    unsafe { p.taps_avx2(base, x0, n, spec, &mut lean) };
                    assert_eq!((&full.off[..n], &full.fx[..n], &full.fy[..n]), (&lean.off[..n], &lean.fx[..n], &lean.fy[..n]));
                }
            }
        }
        assert!(accepted > 500 && refused_inside < accepted / 20, "accepted {accepted}, refused but inside {refused_inside}");
        // Runs within 1e-9 of the rectangle's edges are inside by the exact test but refused.
        let p = Perspective { g: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0] };
        assert!(p.surely_inside(p.base(3), 1, 9, (9.0 + 1e-12, 5.0)).is_none());
        assert!(p.surely_inside(p.base(3), 0, 9, (9.5, 5.0)).is_none());
        assert!(p.surely_inside(p.base(3), 1, 9, (9.5, 5.0)).is_some());
    }

    /// A new output starts uninitialised for every border but transparent: the engine must
    /// write every sample. Warping into a NaN-filled float image shows which it writes (the
    /// results are never NaN), on a canvas with wholly outside chunks, edges and a horizon.
    #[test]
    fn every_sample_is_written_except_transparent_ones() {
        let hs = [
            Matrix3::new(1.6, -0.5, 400.0, 0.6, 1.4, 40.0, 0.0012, 0.0003, 1.0),
            Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0 / 300.0, 0.0, 1.0),
        ];
        for c in 1..=4 {
            let src: Image<f32> = random_image(150, 100, c, 40 + c as u64, |r| r as f32);
            for h in &hs {
                for interp in [Interpolation::Nearest, Interpolation::Bilinear, Interpolation::Bicubic] {
                    for border in [Border::Constant, Border::Replicate, Border::Reflect, Border::Reflect101] {
                        let o = opts(interp, border);
                        let mut dst = Image::from_vec(vec![f32::NAN; 700 * 300 * c], 700, 300, c).unwrap();
                        let m0 = warp_perspective_into(&src.view(), h, &mut dst, &o).unwrap();
                        assert!(dst.data().iter().all(|v| !v.is_nan()), "{interp:?} {border:?} c={c}");
                        let fresh = warp_perspective(&src.view(), h, 700, 300, &o).unwrap();
                        assert_eq!((&fresh.image, &fresh.mask), (&dst, &m0), "{interp:?} {border:?} c={c}");
                    }
                }
            }
        }
    }

    #[test]
    fn transparent_keeps_the_footprints_closed_edge() {
        // A shift by half a pixel puts destination column 0 on the source's edge x = -0.5,
        // which is in the half-open footprint: valid, sampled (replicate) like any other point.
        let src = u8_image(30, 20, 3, 11);
        let h = Matrix3::new(1.0, 0.0, 0.5, 0.0, 1.0, 0.5, 0.0, 0.0, 1.0);
        let t = warp_perspective(&src.view(), &h, 30, 20, &opts(Interpolation::Bilinear, Border::Transparent)).unwrap();
        let r = warp_perspective(&src.view(), &h, 30, 20, &opts(Interpolation::Bilinear, Border::Replicate)).unwrap();
        assert!(t.mask.iter().all(|&m| m));
        assert_eq!(t.image, r.image);
    }

    /// Every pixel of a wide canvas (many chunks wholly outside the source, some beyond the
    /// horizon) against the exact point: validity, the border value or the kept destination
    /// outside, and bilinear within half an LSB inside.
    #[test]
    fn chunks_outside_the_source_match_the_per_pixel_rule() {
        let src = u8_image(300, 200, 3, 12);
        // Rotated, shrunk, with a horizon crossing the canvas's right part.
        let h = Matrix3::new(1.6, -0.5, 400.0, 0.6, 1.4, 40.0, 0.0012, 0.0003, 1.0);
        let g = h.try_inverse().unwrap();
        let (cw, ch) = (1300, 500);
        for border in [Border::Constant, Border::Transparent] {
            let mut dst = Image::from_vec(vec![123u8; cw * ch * 3], cw, ch, 3).unwrap();
            let mask = warp_perspective_into(&src.view(), &h, &mut dst, &opts(Interpolation::Bilinear, border)).unwrap();
            let (mut far, mut inside) = (0, 0);
            for y in 0..ch {
                for x in 0..cw {
                    let (sx, sy, w) = apply(&g, x as f64, y as f64);
                    // h maps the source centre to w > 0, so the source side of the horizon is
                    // where g = h^-1 gives w > 0.
                    let front = w > 0.0;
                    let valid = front && (-0.5..299.5).contains(&sx) && (-0.5..199.5).contains(&sy);
                    assert_eq!(mask[y * cw + x], valid, "{border:?} ({x}, {y})");
                    let px = dst.pixel(x, y);
                    if valid {
                        inside += 1;
                        for c in 0..3 {
                            let e = (px[c] as f64 - reference_bilinear_border(&src, sx, sy, c, border)).abs();
                            // Rounded to nearest: 0.5 LSB, plus f32 blending error.
                            assert!(e <= 0.5 + 1e-3, "{border:?} ({x}, {y}) channel {c}: error {e}");
                        }
                    } else if !front || sx <= -2.0 || sx >= 301.0 || sy <= -2.0 || sy >= 201.0 {
                        far += 1;
                        let want: &[u8] = if border == Border::Constant { &[7, 8, 9] } else { &[123, 123, 123] };
                        assert_eq!(px, want, "{border:?} ({x}, {y})");
                    }
                }
            }
            assert!(far > cw * ch / 2 && inside > 30_000, "far {far}, inside {inside}");
        }
    }

    /// Bilinear of the exact f64 source point with f64 weights; taps outside take the border
    /// value 7, 8, 9 (constant) or replicate (transparent, whose valid points are sampled so).
    fn reference_bilinear_border(src: &Image<u8>, x: f64, y: f64, c: usize, border: Border) -> f64 {
        if border == Border::Transparent {
            return reference_bilinear(src, x, y, c);
        }
        let (w, h) = (src.width() as i64, src.height() as i64);
        let at = |i: i64, j: i64| {
            if (0..w).contains(&i) && (0..h).contains(&j) {
                src.pixel(i as usize, j as usize)[c] as f64
            } else {
                [7.0, 8.0, 9.0][c]
            }
        };
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (i, j) = (x0 as i64, y0 as i64);
        (1.0 - fy) * ((1.0 - fx) * at(i, j) + fx * at(i + 1, j)) + fy * ((1.0 - fx) * at(i, j + 1) + fx * at(i + 1, j + 1))
    }

    #[test]
    fn auto_bounds_contain_every_warped_corner() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..50 {
            let h = Matrix3::new(
                rng.random_range(0.5..1.5),
                rng.random_range(-0.3..0.3),
                rng.random_range(-50.0..50.0),
                rng.random_range(-0.3..0.3),
                rng.random_range(0.5..1.5),
                rng.random_range(-50.0..50.0),
                rng.random_range(-5e-4..5e-4),
                rng.random_range(-5e-4..5e-4),
                1.0,
            );
            let b = warped_bounds(&h, 320, 240).unwrap();
            let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for (x, y) in [(-0.5, -0.5), (319.5, -0.5), (319.5, 239.5), (-0.5, 239.5)] {
                let (u, v, _) = apply(&h, x, y);
                let (cu, cv) = (u - b.x0 as f64, v - b.y0 as f64);
                assert!(cu >= -0.5 && cu <= b.width as f64 - 0.5 && cv >= -0.5 && cv <= b.height as f64 - 0.5);
                lo = [lo[0].min(cu), lo[1].min(cv)];
                hi = [hi[0].max(cu), hi[1].max(cv)];
            }
            // Tight: the first and last rows and columns each contain a corner's extreme.
            assert!(lo[0] < 0.5 && lo[1] < 0.5);
            assert!(hi[0] >= b.width as f64 - 1.5 && hi[1] >= b.height as f64 - 1.5);
        }
        let src = u8_image(30, 20, 1, 8);
        let h = Matrix3::new(1.0, 0.0, -12.25, 0.0, 1.0, 40.5, 0.0, 0.0, 1.0);
        let (w, b) = warp_perspective_auto(&src.view(), &h, &opts(Interpolation::Bilinear, Border::Constant)).unwrap();
        assert_eq!((b.x0, b.y0, b.width, b.height), (-13, 40, 31, 21));
        assert_eq!(w.image.width(), 31);
        assert_eq!(w.mask.iter().filter(|&&m| m).count(), 30 * 20);
        let (_, b) = warp_perspective_auto(&src.view(), &Matrix3::identity(), &opts(Interpolation::Nearest, Border::Constant)).unwrap();
        assert_eq!((b.x0, b.y0, b.width, b.height), (0, 0, 30, 20));
    }

    #[test]
    fn bad_inputs_are_refused() {
        let src = u8_image(8, 8, 1, 9);
        let o = opts(Interpolation::Bilinear, Border::Constant);
        let singular = Matrix3::new(1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 0.0, 1.0);
        assert!(matches!(warp_perspective(&src.view(), &singular, 8, 8, &o), Err(Error::Degenerate(_))));
        let nan = Matrix3::new(f64::NAN, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        assert!(matches!(warp_perspective(&src.view(), &nan, 8, 8, &o), Err(Error::InvalidArgument { .. })));
        let big = WarpOptions { border_value: [300.0; 4], ..o };
        assert!(
            matches!(warp_perspective(&src.view(), &Matrix3::identity(), 8, 8, &big), Err(Error::InvalidArgument { arg, .. }) if arg == "border_value")
        );
        assert!(warp_perspective(&src.view(), &Matrix3::identity(), 0, 8, &o).is_err());
        let horizon = Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0 / 4.0, 0.0, 1.0);
        assert!(matches!(warped_bounds(&horizon, 8, 8), Err(Error::Degenerate(_))));
    }
}
