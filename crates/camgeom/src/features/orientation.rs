//! Dominant gradient orientations of a keypoint (Lowe 2004, section 5): a 36-bin histogram of
//! gradient directions around it, weighted by magnitude and a Gaussian of 1.5 times its scale,
//! smoothed; every peak within 80% of the highest gives an orientation, interpolated by a
//! parabola through the peak and its neighbours.
//!
//! Angles are in radians in [0, 2 pi), measured from +x towards +y in image coordinates (x right,
//! y down: clockwise on the screen), the direction of the intensity gradient.

use super::descriptor::atan2_pos;
use super::plane::Plane;
use crate::simd::Isa;
use std::f64::consts::TAU;

const BINS: usize = 36;
/// Window radius in units of the weighting Gaussian's sigma.
const RADIUS_FACTOR: f64 = 3.0;
/// The weighting Gaussian's sigma in units of the keypoint's scale.
const SIGMA_FACTOR: f64 = 1.5;
/// Peaks at least this fraction of the highest also give orientations.
const PEAK_RATIO: f32 = 0.8;

/// Gradient magnitude and nearest direction bin (in 0..=36, as a float) of pixels `x0..x0 + n`
/// of the middle row; the same operations on every instruction set (rounding here vectorises).
#[inline(always)]
fn row_body(up: &[f32], row: &[f32], down: &[f32], x0: usize, mag: &mut [f32], bin: &mut [f32]) {
    let n = mag.len();
    let (l, r, u, d) = (&row[x0 - 1..x0 - 1 + n], &row[x0 + 1..x0 + 1 + n], &up[x0..x0 + n], &down[x0..x0 + n]);
    for k in 0..n {
        let dx = r[k] - l[k];
        let dy = d[k] - u[k];
        mag[k] = dx.mul_add(dx, dy * dy).sqrt();
        bin[k] = (atan2_pos(dy, dx) * (BINS as f32 / std::f32::consts::TAU)).round();
    }
}

fn row_gradients(isa: Isa, up: &[f32], row: &[f32], down: &[f32], x0: usize, mag: &mut [f32], bin: &mut [f32]) {
    match isa {
        Isa::Baseline => row_body(up, row, down, x0, mag, bin),
        #[cfg(target_arch = "x86_64")]
        // SAFETY: Isa::Avx2 is only chosen after detecting AVX2 and FMA.
        Isa::Avx2 => unsafe { row_avx2(up, row, down, x0, mag, bin) },
    }
}

/// [`row_body`] compiled for AVX2 + FMA.
///
/// # Safety
/// AVX2 and FMA must be available.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn row_avx2(up: &[f32], row: &[f32], down: &[f32], x0: usize, mag: &mut [f32], bin: &mut [f32]) {
    row_body(up, row, down, x0, mag, bin)
}

/// The orientations of a keypoint at (x, y) of scale `sigma` (samples of `g`), appended to `out`.
pub(crate) fn orientations(g: &Plane, x: f64, y: f64, sigma: f64, isa: Isa, out: &mut Vec<f64>) {
    let sw = SIGMA_FACTOR * sigma;
    let radius = (RADIUS_FACTOR * sw).round() as isize;
    let (cx, cy) = (x.round() as isize, y.round() as isize);
    // Separable weights exp(-(i^2 + j^2) / (2 sw^2)) = e_i e_j.
    let e: Vec<f32> = (-radius..=radius).map(|i| (-((i * i) as f64) / (2.0 * sw * sw)).exp() as f32).collect();
    let mut hist = [0.0f32; BINS + 4];
    let (w, h) = (g.w as isize, g.h as isize);
    let xa = (cx - radius).max(1);
    let xb = (cx + radius).min(w - 2);
    if xa > xb {
        return;
    }
    let n = (xb - xa + 1) as usize;
    let mut mag = vec![0.0f32; n];
    let mut bin = vec![0.0f32; n];
    for j in -radius..=radius {
        let yy = cy + j;
        if yy <= 0 || yy >= h - 1 {
            continue;
        }
        let (up, row, down) = (g.row((yy - 1) as usize), g.row(yy as usize), g.row((yy + 1) as usize));
        row_gradients(isa, up, row, down, xa as usize, &mut mag, &mut bin);
        let ej = e[(j + radius) as usize];
        for k in 0..n {
            let mut b = bin[k] as usize;
            if b >= BINS {
                b -= BINS;
            }
            hist[b + 2] += ej * e[(xa + k as isize - cx + radius) as usize] * mag[k];
        }
    }
    // Circular smoothing by [1 4 6 4 1] / 16.
    hist[0] = hist[BINS];
    hist[1] = hist[BINS + 1];
    hist[BINS + 2] = hist[2];
    hist[BINS + 3] = hist[3];
    let mut s = [0.0f32; BINS];
    for (i, v) in s.iter_mut().enumerate() {
        let k = i + 2;
        *v = (hist[k - 2] + hist[k + 2]) * (1.0 / 16.0) + (hist[k - 1] + hist[k + 1]) * (4.0 / 16.0) + hist[k] * (6.0 / 16.0);
    }
    let max = s.iter().copied().fold(0.0f32, f32::max);
    if !(max > 0.0) {
        return;
    }
    for i in 0..BINS {
        let (l, c, r) = (s[(i + BINS - 1) % BINS], s[i], s[(i + 1) % BINS]);
        if c > l && c > r && c >= PEAK_RATIO * max {
            let offset = 0.5 * (l - r) / (l - 2.0 * c + r);
            let bin = i as f64 + offset as f64;
            out.push((bin * TAU / BINS as f64).rem_euclid(TAU));
        }
    }
}
