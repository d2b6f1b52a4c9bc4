//! The 128-dimensional SIFT descriptor (Lowe 2004, section 6): a 4 x 4 grid of cells, each a
//! histogram of 8 gradient directions relative to the keypoint's orientation, over a window of
//! 4 x 4 cells of 3 keypoint scales each, weighted by a Gaussian of half the window's width and
//! spread over neighbouring cells and directions by trilinear interpolation; normalised,
//! clamped at 0.2 and normalised again (robustness to non-linear illumination change), then
//! quantised to bytes as `min(255, round(512 v))` (OpenCV's scale, so distances compare).
//!
//! The gradient is sampled on a grid rotated with the keypoint (Lowe's "16 x 16 sample array",
//! here 4 samples per cell over the 5 x 5 cells of the interpolation support), bilinearly
//! interpolated from central differences of the Gaussian level of the keypoint's scale. The
//! spacing (3/4 of the keypoint's scale) is finer than the level's blur, so the grid misses no
//! detail the level holds, and a keypoint costs the same at every scale.
//!
//! RootSIFT (Arandjelovic and Zisserman 2012): the clamped descriptor L1-normalised and square
//! rooted, so that Euclidean distances between descriptors compare them as the Hellinger kernel.

use super::plane::Plane;
use crate::simd::Isa;

/// Cells per side and direction bins per cell.
const CELLS: usize = 4;
const DIRS: usize = 8;
pub const LEN: usize = CELLS * CELLS * DIRS;
/// Cell width in keypoint scales.
const CELL_SCALES: f64 = 3.0;
/// Samples per cell side; the grid covers the cells and half a cell around them.
const PER_CELL: usize = 4;
const SIDE: usize = (CELLS + 1) * PER_CELL;
pub(crate) const SAMPLES: usize = SIDE * SIDE;
/// Largest normalised component kept (Lowe's 0.2).
const CLAMP: f32 = 0.2;
/// Byte quantisation scale.
const QUANT: f32 = 512.0;

/// The fixed sampling grid: position in cell units (centre at 0), Gaussian weight, the
/// histogram offset of its upper-left spatial bin and the four spatial interpolation weights.
pub(crate) struct Grid {
    u: [f32; SAMPLES],
    v: [f32; SAMPLES],
    base: [u16; SAMPLES],
    wsp: [[f32; 4]; SAMPLES],
}

/// Histogram with a border cell on each side and two wrap-around direction bins.
const HROW: usize = (CELLS + 2) * (DIRS + 2);
const HLEN: usize = (CELLS + 2) * HROW;

impl Grid {
    pub fn new() -> Grid {
        let mut g = Grid { u: [0.0; SAMPLES], v: [0.0; SAMPLES], base: [0; SAMPLES], wsp: [[0.0; 4]; SAMPLES] };
        let half = (CELLS + 1) as f64 / 2.0;
        for iy in 0..SIDE {
            for ix in 0..SIDE {
                let k = iy * SIDE + ix;
                let u = (ix as f64 + 0.5) / PER_CELL as f64 - half;
                let v = (iy as f64 + 0.5) / PER_CELL as f64 - half;
                // Bin coordinates: cell centres at 0..CELLS-1.
                let (bx, by) = (u + CELLS as f64 / 2.0 - 0.5, v + CELLS as f64 / 2.0 - 0.5);
                let (x0, y0) = (bx.floor(), by.floor());
                let (fx, fy) = (bx - x0, by - y0);
                // Gaussian of sigma = half the descriptor width (CELLS / 2 cells).
                let gw = (-(u * u + v * v) / (2.0 * (CELLS as f64 / 2.0).powi(2))).exp();
                g.u[k] = u as f32;
                g.v[k] = v as f32;
                g.base[k] = (((y0 + 1.0) as usize) * HROW + ((x0 + 1.0) as usize) * (DIRS + 2)) as u16;
                g.wsp[k] = [
                    (gw * (1.0 - fy) * (1.0 - fx)) as f32,
                    (gw * (1.0 - fy) * fx) as f32,
                    (gw * fy * (1.0 - fx)) as f32,
                    (gw * fy * fx) as f32,
                ];
            }
        }
        g
    }
}

/// `atan2(y, x)` in [0, 2 pi) to ~1e-5 rad, by a polynomial (the same operations on every
/// instruction set, so it vectorises and gives the same bits).
#[inline(always)]
pub(crate) fn atan2_pos(y: f32, x: f32) -> f32 {
    let (ax, ay) = (x.abs(), y.abs());
    let (mn, mx) = (ax.min(ay), ax.max(ay));
    let a = if mx > 0.0 { mn / mx } else { 0.0 };
    let s = a * a;
    let mut r = (-0.046_496_475f32).mul_add(s, 0.159_314_22);
    r = r.mul_add(s, -0.327_622_76);
    r = (r * s).mul_add(a, a);
    let r = if ay > ax { std::f32::consts::FRAC_PI_2 - r } else { r };
    let r = if x < 0.0 { std::f32::consts::PI - r } else { r };
    let r = if y < 0.0 { std::f32::consts::TAU - r } else { r };
    if r >= std::f32::consts::TAU {
        0.0
    } else {
        r
    }
}

/// Per sample: weighted magnitude (0 outside the level) and direction in bins [0, 8). Written
/// without branches (an outside sample reads clamped taps and is zeroed) so that it vectorises.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn sample_body(g: &Plane, grid: &Grid, x: f32, y: f32, hw: f32, cos: f32, sin: f32, mag: &mut [f32; SAMPLES], dir: &mut [f32; SAMPLES]) {
    let (w, h) = (g.w as f32, g.h as f32);
    assert!(g.w >= 4 && g.h >= 4 && g.data.len() == g.w * g.h);
    let data = &g.data;
    let stride = g.w;
    for k in 0..SAMPLES {
        let (u, v) = (grid.u[k] * hw, grid.v[k] * hw);
        let px = cos.mul_add(u, (-sin).mul_add(v, x));
        let py = sin.mul_add(u, cos.mul_add(v, y));
        let (fx0, fy0) = (px.floor(), py.floor());
        // The bilinear taps and their central differences reach one sample beyond on each side.
        let inside = fx0 >= 1.0 && fy0 >= 1.0 && fx0 + 2.0 < w && fy0 + 2.0 < h;
        let (cx, cy) = (fx0.max(1.0).min(w - 3.0), fy0.max(1.0).min(h - 3.0));
        let (fx, fy) = (px - fx0, py - fy0);
        let i = cy as usize * stride + cx as usize;
        // SAFETY: 1 <= cx <= w - 3 and 1 <= cy <= h - 3, so every offset below lies in
        // rows cy - 1 ..= cy + 2 and columns cx - 1 ..= cx + 2 of the image.
        let at = |o: usize| unsafe { *data.get_unchecked(o) };
        let gx00 = at(i + 1) - at(i - 1);
        let gx01 = at(i + 2) - at(i);
        let gx10 = at(i + stride + 1) - at(i + stride - 1);
        let gx11 = at(i + stride + 2) - at(i + stride);
        let gy00 = at(i + stride) - at(i - stride);
        let gy01 = at(i + stride + 1) - at(i - stride + 1);
        let gy10 = at(i + 2 * stride) - at(i);
        let gy11 = at(i + 2 * stride + 1) - at(i + 1);
        let gxa = fx.mul_add(gx01 - gx00, gx00);
        let gxb = fx.mul_add(gx11 - gx10, gx10);
        let gya = fx.mul_add(gy01 - gy00, gy00);
        let gyb = fx.mul_add(gy11 - gy10, gy10);
        let gx = fy.mul_add(gxb - gxa, gxa);
        let gy = fy.mul_add(gyb - gya, gya);
        // The gradient in the keypoint's frame (rotated by -angle).
        let rx = cos.mul_add(gx, sin * gy);
        let ry = cos.mul_add(gy, -(sin * gx));
        let m = rx.mul_add(rx, ry * ry).sqrt();
        mag[k] = if inside { m } else { 0.0 };
        dir[k] = atan2_pos(ry, rx) * (DIRS as f32 / std::f32::consts::TAU);
    }
}

#[allow(clippy::too_many_arguments)]
fn samples(
    isa: Isa,
    g: &Plane,
    grid: &Grid,
    x: f32,
    y: f32,
    hw: f32,
    cos: f32,
    sin: f32,
    mag: &mut [f32; SAMPLES],
    dir: &mut [f32; SAMPLES],
) {
    match isa {
        Isa::Baseline => sample_body(g, grid, x, y, hw, cos, sin, mag, dir),
        #[cfg(target_arch = "x86_64")]
        // SAFETY: Isa::Avx2 is only chosen after detecting AVX2 and FMA.
        Isa::Avx2 => unsafe { samples_avx2(g, grid, x, y, hw, cos, sin, mag, dir) },
    }
}

/// [`sample_body`] compiled for AVX2 + FMA (the compiler vectorises the sample loop).
///
/// # Safety
/// AVX2 and FMA must be available.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
unsafe fn samples_avx2(
    g: &Plane,
    grid: &Grid,
    x: f32,
    y: f32,
    hw: f32,
    cos: f32,
    sin: f32,
    mag: &mut [f32; SAMPLES],
    dir: &mut [f32; SAMPLES],
) {
    sample_body(g, grid, x, y, hw, cos, sin, mag, dir)
}

/// The descriptor of a keypoint at (x, y), scale `sigma` (samples of level `g`), `angle`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn describe(g: &Plane, grid: &Grid, x: f64, y: f64, sigma: f64, angle: f64, root: bool, isa: Isa, out: &mut [u8]) {
    let mut mag = [0.0f32; SAMPLES];
    let mut dir = [0.0f32; SAMPLES];
    let hw = (CELL_SCALES * sigma) as f32;
    samples(isa, g, grid, x as f32, y as f32, hw, angle.cos() as f32, angle.sin() as f32, &mut mag, &mut dir);
    let mut hist = [0.0f32; HLEN];
    for k in 0..SAMPLES {
        let m = mag[k];
        if m == 0.0 {
            continue;
        }
        let d = dir[k];
        // d >= 0: truncation is the floor (without a call to floorf on the scalar build).
        let o = d as usize;
        let fd = d - o as f32;
        let (m0, m1) = (m * (1.0 - fd), m * fd);
        let b = grid.base[k] as usize + o;
        let ws = &grid.wsp[k];
        for (off, wgt) in [(0, ws[0]), (DIRS + 2, ws[1]), (HROW, ws[2]), (HROW + DIRS + 2, ws[3])] {
            hist[b + off] += wgt * m0;
            hist[b + off + 1] += wgt * m1;
        }
    }
    let mut v = [0.0f32; LEN];
    for cy in 0..CELLS {
        for cx in 0..CELLS {
            let h = &hist[(cy + 1) * HROW + (cx + 1) * (DIRS + 2)..][..DIRS + 2];
            for o in 0..DIRS {
                // Direction bins 8 and 9 are bins 0 and 1 wrapped around.
                let extra = if o < 2 { h[o + DIRS] } else { 0.0 };
                v[(cy * CELLS + cx) * DIRS + o] = h[o] + extra;
            }
        }
    }
    let norm = v.iter().map(|a| a * a).sum::<f32>().sqrt();
    let thr = CLAMP * norm;
    for a in v.iter_mut() {
        *a = a.min(thr);
    }
    if root {
        let l1 = v.iter().sum::<f32>().max(f32::MIN_POSITIVE);
        for a in v.iter_mut() {
            *a = (*a / l1).sqrt();
        }
    } else {
        let n2 = v.iter().map(|a| a * a).sum::<f32>().sqrt().max(f32::MIN_POSITIVE);
        for a in v.iter_mut() {
            *a /= n2;
        }
    }
    for (o, a) in out.iter_mut().zip(v) {
        *o = (a * QUANT).round().min(255.0) as u8;
    }
}
