//! Interpolation kernels over a run of destination pixels whose source coordinates are known.
//!
//! Each kernel has a fast path for pixels whose taps all lie inside the source (no border logic,
//! unchecked loads) and a general path for the rest. Both compute the same weights in `f32` from
//! the exact `f64` fractional offsets.

use super::border::Border;
use super::image::{ImageView, Pixel};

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

    /// Whether any tap of the kernel at (x, y) can fall inside the source (false for NaN).
    #[inline(always)]
    fn within_reach(&self, x: f64, y: f64) -> bool {
        // Bicubic taps reach 2 pixels from the point; the others less.
        let (w, h) = (self.src.width() as f64, self.src.height() as f64);
        x > -2.0 && x < w + 1.0 && y > -2.0 && y < h + 1.0
    }

    /// A pixel off the fast path: near or beyond the edge, or without a source point. The
    /// common case far outside with a constant border is handled inline.
    #[inline(always)]
    fn edge_pixel<const C: usize>(&self, x: f64, y: f64, valid: bool, out: &mut [T]) {
        if self.border == Border::Constant && !self.within_reach(x, y) {
            for c in 0..C {
                out[c] = T::from_f32(self.value[c]);
            }
        } else {
            self.edge_general::<C>(x, y, valid, out)
        }
    }

    #[inline(never)]
    fn edge_general<const C: usize>(&self, x: f64, y: f64, valid: bool, out: &mut [T]) {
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
            out[c] = T::from_f32(v[c]);
        }
    }
}

#[inline(always)]
fn lerp2(p00: f32, p01: f32, p10: f32, p11: f32, fx: f32, fy: f32) -> f32 {
    let top = p00 + fx * (p01 - p00);
    let bot = p10 + fx * (p11 - p10);
    top + fy * (bot - top)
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

/// Whether each source point lies in the footprint `[-0.5, w - 0.5) x [-0.5, h - 0.5)`.
#[inline(always)]
fn footprint(xs: &[f64], ys: &[f64], w: usize, h: usize, mask: &mut [bool]) {
    let (xmax, ymax) = (w as f64 - 0.5, h as f64 - 0.5);
    for ((m, &x), &y) in mask.iter_mut().zip(xs).zip(ys) {
        *m = x >= -0.5 && x < xmax && y >= -0.5 && y < ymax;
    }
}

/// The longest run `run_chunk` takes.
pub(crate) const CHUNK_MAX: usize = 128;

/// Sample the source at (xs[i], ys[i]) into pixel i of `out` (`C` samples each) and flag it in
/// `mask` (at most CHUNK_MAX pixels). Coordinates are NaN where there is no source point. `AVX2`: whether the caller runs
/// with AVX2 enabled (then the explicit kernels are used where they exist).
#[inline(always)]
pub(crate) fn run_chunk<T: Pixel, const C: usize, const AVX2: bool>(ctx: &Ctx<T>, xs: &[f64], ys: &[f64], out: &mut [T], mask: &mut [bool]) {
    let (w, h) = (ctx.src.width(), ctx.src.height());
    if ctx.interpolation != Interpolation::Bilinear {
        footprint(xs, ys, w, h, mask);
    }
    let stride = ctx.src.row_stride();
    let data = ctx.src.data();
    let transparent = ctx.border == Border::Transparent;
    match ctx.interpolation {
        Interpolation::Nearest => {
            for i in 0..xs.len() {
                let o = &mut out[i * C..i * C + C];
                if mask[i] {
                    let ix = (xs[i] + 0.5).floor() as usize;
                    let iy = (ys[i] + 0.5).floor() as usize;
                    let base = iy * stride + ix * C;
                    o.copy_from_slice(&data[base..base + C]);
                } else if !transparent {
                    ctx.edge_pixel::<C>(xs[i], ys[i], false, o);
                }
            }
        }
        Interpolation::Bilinear => {
            let (xlim, ylim) = (w as f64 - 1.0, h as f64 - 1.0);
            let interior = |x: f64, y: f64| x >= 0.0 && x < xlim && y >= 0.0 && y < ylim;
            let (xmax, ymax) = (w as f64 - 0.5, h as f64 - 0.5);
            let n = xs.len();
            // One pass the compiler vectorises flags, per pixel: the mask (footprint); all taps
            // inside; and, with a constant border, beyond the reach of every tap or without a
            // source point (then the border value, written without the per-pixel edge logic:
            // a fifth of a typical warp's output).
            let constant = ctx.border == Border::Constant;
            let mut inner = [false; CHUNK_MAX];
            let mut far = [false; CHUNK_MAX];
            for ((((m, f), k), &x), &y) in inner.iter_mut().zip(far.iter_mut()).zip(mask.iter_mut()).zip(xs).zip(ys) {
                *m = interior(x, y);
                *f = constant && !ctx.within_reach(x, y);
                *k = x >= -0.5 && x < xmax && y >= -0.5 && y < ymax;
            }
            let fill: [T; C] = std::array::from_fn(|c| T::from_f32(ctx.value[c]));
            let mut i = 0;
            while i < n {
                if far[i] {
                    out[i * C..i * C + C].copy_from_slice(&fill);
                    i += 1;
                    continue;
                }
                // Eight pixels at a time through the explicit kernel when all their taps are inside.
                #[cfg(target_arch = "x86_64")]
                if AVX2 && i + 8 <= n {
                    let all = inner[i..i + 8].iter().all(|&b| b);
                    // SAFETY: AVX2 is enabled in this instantiation (the caller runs with
                    // target_feature avx2) and the eight source points are interior.
                    if all && unsafe { T::bilinear8_avx2::<C>(&ctx.src, &xs[i..], &ys[i..], &mut out[i * C..]) } {
                        i += 8;
                        continue;
                    }
                }
                let (x, y) = (xs[i], ys[i]);
                let o = &mut out[i * C..i * C + C];
                if inner[i] {
                    let (ix, iy) = (x as i64 as usize, y as i64 as usize);
                    let fx = (x - ix as f64) as f32;
                    let fy = (y - iy as f64) as f32;
                    let base = iy * stride + ix * C;
                    // SAFETY: 0 <= ix < w - 1 and 0 <= iy < h - 1, so the 2x2 taps
                    // base + {0, C, stride, stride + C} + c, c < C, are within the view, whose
                    // buffer ImageView checked to hold (h - 1) * stride + w * C elements.
                    unsafe {
                        let p = data.as_ptr().add(base);
                        let q = p.add(stride);
                        for c in 0..C {
                            let v = lerp2(
                                (*p.add(c)).to_f32(),
                                (*p.add(C + c)).to_f32(),
                                (*q.add(c)).to_f32(),
                                (*q.add(C + c)).to_f32(),
                                fx,
                                fy,
                            );
                            *o.get_unchecked_mut(c) = T::from_f32(v);
                        }
                    }
                } else {
                    ctx.edge_pixel::<C>(x, y, mask[i], o);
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
                        o[c] = T::from_f32(acc[c]);
                    }
                } else {
                    ctx.edge_pixel::<C>(x, y, mask[i], o);
                }
            }
        }
    }
}
