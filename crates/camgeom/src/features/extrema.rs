//! Scale-space extrema of the difference of Gaussians, refined to sub-pixel and sub-scale
//! position by Newton's method on the local quadratic (Brown and Lowe 2002), with Lowe's contrast
//! and edge tests.

use super::plane::Plane;
use super::pyramid::Octave;
use crate::simd::Isa;
use rayon::prelude::*;

/// Samples this close to an octave's border are not searched (the refinement and the
/// orientation window need the neighbourhood).
pub(crate) const BORDER: usize = 5;
/// Newton steps before a candidate that keeps moving is given up.
const MAX_STEPS: usize = 5;

/// A refined extremum, in its octave's sample units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Extremum {
    /// Index into the pyramid's octaves.
    pub octave: usize,
    /// The difference layer (1..=layers) it was found in after refinement; its Gaussian level
    /// of the same index holds the orientation and descriptor samples.
    pub layer: usize,
    pub x: f64,
    pub y: f64,
    /// Scale in octave samples: `sigma0 2^((layer + offset) / layers)`.
    pub sigma: f64,
    /// |D| at the refined position (intensity units of [0, 1] images).
    pub response: f64,
}

pub(crate) struct DetectParams {
    pub layers: usize,
    pub sigma0: f64,
    pub contrast_threshold: f64,
    pub edge_threshold: f64,
}

/// Whether sample `x` of row `y` of difference layer `i` passes the prefilter `|v| > thr` and is
/// no smaller (a maximum) or no larger (a minimum) than its 26 neighbours in scale space.
#[inline(always)]
fn is_extremum(dog: &[Plane], i: usize, x: usize, y: usize, thr: f32) -> bool {
    let w = dog[i].w;
    let v = dog[i].data[y * w + x];
    if !(v.abs() > thr) {
        return false;
    }
    let lo = y * w + x - w - 1;
    for l in [i - 1, i, i + 1] {
        let d = &dog[l].data;
        for r in 0..3 {
            let s = lo + r * w;
            let n = &d[s..s + 3];
            if v > 0.0 {
                if n[0] > v || n[1] > v || n[2] > v {
                    return false;
                }
            } else if n[0] < v || n[1] < v || n[2] < v {
                return false;
            }
        }
    }
    true
}

/// Appends to `out` the samples `x` in `from..to` of row `y` of layer `i` that are extrema (see
/// [`is_extremum`]), in increasing `x`.
fn scan_row_scalar(dog: &[Plane], i: usize, y: usize, from: usize, to: usize, thr: f32, out: &mut Vec<usize>) {
    out.extend((from..to).filter(|&x| is_extremum(dog, i, x, y, thr)));
}

fn scan_row(dog: &[Plane], i: usize, y: usize, thr: f32, isa: Isa, out: &mut Vec<usize>) {
    let w = dog[i].w;
    match isa {
        Isa::Baseline => scan_row_scalar(dog, i, y, BORDER, w - BORDER, thr, out),
        #[cfg(target_arch = "x86_64")]
        // SAFETY: Isa::Avx2 is only chosen after detecting AVX2 and FMA.
        Isa::Avx2 => unsafe { avx2::scan_row(dog, i, y, thr, out) },
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{Plane, BORDER};
    use std::arch::x86_64::*;

    /// Eight samples at a time: the comparisons are exact, so the vector test (`v >= max` of the
    /// 27 samples for `v > 0`, `v <= min` for `v < 0`) selects exactly the scalar one's samples.
    ///
    /// # Safety
    /// AVX2 must be available; `1 <= i`, `i + 1 < dog.len()`, `1 <= y < h - 1`, all layers the
    /// same size with `w > 2 BORDER`.
    #[target_feature(enable = "avx2")]
    pub unsafe fn scan_row(dog: &[Plane], i: usize, y: usize, thr: f32, out: &mut Vec<usize>) {
        let w = dog[i].w;
        let (from, to) = (BORDER, w - BORDER);
        assert!(i >= 1 && i + 1 < dog.len() && y >= 1 && y + 1 < dog[i].h);
        assert!(dog[i - 1..=i + 1].iter().all(|p| p.w == w && p.h == dog[i].h));
        // The nine rows around (., y) in the three layers; every access below stays within
        // x - 1 ..= x + 8 <= to + 7 - 1 + 1 < w for x + 8 <= to.
        let rows: [*const f32; 9] = std::array::from_fn(|k| dog[i - 1 + k / 3].data[(y + k % 3 - 1) * w..].as_ptr());
        let centre = rows[4];
        let thr_v = _mm256_set1_ps(thr);
        let zero = _mm256_setzero_ps();
        let abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fff_ffff));
        let mut x = from;
        while x + 8 <= to {
            // SAFETY: x - 1 >= BORDER - 1 >= 0 and x + 8 < w (see above).
            unsafe {
                let v = _mm256_loadu_ps(centre.add(x));
                let strong = _mm256_cmp_ps(_mm256_and_ps(v, abs_mask), thr_v, _CMP_GT_OQ);
                if _mm256_movemask_ps(strong) != 0 {
                    // The own layer first (rows 3..6): on a smooth difference of Gaussians few
                    // samples are extrema of their 3 x 3 neighbourhood, and a group with none
                    // skips the other two layers' loads. The order does not change the result
                    // (max and min are exact).
                    let (mut mx, mut mn) = (v, v);
                    // Macros, not closures: the intrinsics stay inlined in this AVX2 function.
                    macro_rules! extend {
                        ($r:expr) => {
                            for dx in 0..3 {
                                let n = _mm256_loadu_ps($r.add(x + dx - 1));
                                mx = _mm256_max_ps(mx, n);
                                mn = _mm256_min_ps(mn, n);
                            }
                        };
                    }
                    let positive = _mm256_cmp_ps(v, zero, _CMP_GT_OQ);
                    let negative = _mm256_cmp_ps(v, zero, _CMP_LT_OQ);
                    macro_rules! candidate {
                        () => {
                            _mm256_and_ps(
                                strong,
                                _mm256_or_ps(
                                    _mm256_and_ps(positive, _mm256_cmp_ps(v, mx, _CMP_GE_OQ)),
                                    _mm256_and_ps(negative, _mm256_cmp_ps(v, mn, _CMP_LE_OQ)),
                                ),
                            )
                        };
                    }
                    for &r in &rows[3..6] {
                        extend!(r);
                    }
                    if _mm256_movemask_ps(candidate!()) == 0 {
                        x += 8;
                        continue;
                    }
                    for &r in rows[..3].iter().chain(&rows[6..]) {
                        extend!(r);
                    }
                    let mut bits = _mm256_movemask_ps(candidate!()) as u32;
                    while bits != 0 {
                        out.push(x + bits.trailing_zeros() as usize);
                        bits &= bits - 1;
                    }
                }
            }
            x += 8;
        }
        super::scan_row_scalar(dog, i, y, x, to, thr, out);
    }
}

/// The extrema of one octave, in row order of each layer.
pub(crate) fn find(oct: &Octave, octave: usize, p: &DetectParams, isa: Isa) -> Vec<Extremum> {
    let (w, h) = (oct.dog[0].w, oct.dog[0].h);
    if w <= 2 * BORDER || h <= 2 * BORDER {
        return Vec::new();
    }
    // A candidate must pass half the final contrast test before refinement (Lowe's prefilter).
    let thr = (0.5 * p.contrast_threshold / p.layers as f64) as f32;
    let rows: Vec<(usize, usize)> = (1..=p.layers).flat_map(|l| (BORDER..h - BORDER).map(move |y| (l, y))).collect();
    rows.par_chunks(8)
        .flat_map_iter(|chunk| {
            let mut out = Vec::new();
            let mut xs = Vec::new();
            for &(l, y) in chunk {
                xs.clear();
                scan_row(&oct.dog, l, y, thr, isa, &mut xs);
                out.extend(xs.iter().filter_map(|&x| refine(oct, octave, l, x, y, p)));
            }
            out
        })
        .collect()
}

/// Newton refinement of the candidate at sample (x, y) of difference layer `l`; `None` if it
/// leaves the octave, keeps moving, lacks contrast or lies on an edge.
fn refine(oct: &Octave, octave: usize, mut l: usize, mut x: usize, mut y: usize, p: &DetectParams) -> Option<Extremum> {
    let (w, h) = (oct.dog[0].w, oct.dog[0].h);
    let mut step = [0.0f64; 3];
    let mut grad = [0.0f64; 3];
    let mut converged = false;
    let mut hess = [[0.0f64; 3]; 3];
    for _ in 0..MAX_STEPS {
        let at = |dl: isize, dx: isize, dy: isize| -> f64 {
            let d = &oct.dog[(l as isize + dl) as usize];
            d.at((x as isize + dx) as usize, (y as isize + dy) as usize) as f64
        };
        let v = at(0, 0, 0);
        grad = [0.5 * (at(0, 1, 0) - at(0, -1, 0)), 0.5 * (at(0, 0, 1) - at(0, 0, -1)), 0.5 * (at(1, 0, 0) - at(-1, 0, 0))];
        let dxx = at(0, 1, 0) + at(0, -1, 0) - 2.0 * v;
        let dyy = at(0, 0, 1) + at(0, 0, -1) - 2.0 * v;
        let dss = at(1, 0, 0) + at(-1, 0, 0) - 2.0 * v;
        let dxy = 0.25 * (at(0, 1, 1) - at(0, -1, 1) - at(0, 1, -1) + at(0, -1, -1));
        let dxs = 0.25 * (at(1, 1, 0) - at(1, -1, 0) - at(-1, 1, 0) + at(-1, -1, 0));
        let dys = 0.25 * (at(1, 0, 1) - at(1, 0, -1) - at(-1, 0, 1) + at(-1, 0, -1));
        hess = [[dxx, dxy, dxs], [dxy, dyy, dys], [dxs, dys, dss]];
        step = solve3(&hess, &grad)?.map(|v| -v);
        if step.iter().all(|s| s.abs() < 0.5) {
            converged = true;
            break;
        }
        if step.iter().any(|s| !(s.abs() < 1e6)) {
            return None;
        }
        let nx = x as isize + step[0].round() as isize;
        let ny = y as isize + step[1].round() as isize;
        let nl = l as isize + step[2].round() as isize;
        if nl < 1
            || nl > p.layers as isize
            || nx < BORDER as isize
            || nx >= (w - BORDER) as isize
            || ny < BORDER as isize
            || ny >= (h - BORDER) as isize
        {
            return None;
        }
        (x, y, l) = (nx as usize, ny as usize, nl as usize);
    }
    if !converged {
        return None;
    }
    let v = oct.dog[l].at(x, y) as f64;
    let contrast = v + 0.5 * (grad[0] * step[0] + grad[1] * step[1] + grad[2] * step[2]);
    if contrast.abs() * (p.layers as f64) < p.contrast_threshold {
        return None;
    }
    // Ratio of principal curvatures (Harris-like): tr^2 / det < (r + 1)^2 / r.
    let (dxx, dyy, dxy) = (hess[0][0], hess[1][1], hess[0][1]);
    let tr = dxx + dyy;
    let det = dxx * dyy - dxy * dxy;
    let r = p.edge_threshold;
    if det <= 0.0 || tr * tr * r >= (r + 1.0) * (r + 1.0) * det {
        return None;
    }
    Some(Extremum {
        octave,
        layer: l,
        x: x as f64 + step[0],
        y: y as f64 + step[1],
        sigma: p.sigma0 * 2f64.powf((l as f64 + step[2]) / p.layers as f64),
        response: contrast.abs(),
    })
}

/// Solve the symmetric 3x3 system `a z = b` by Cramer's rule; `None` if singular.
fn solve3(a: &[[f64; 3]; 3], b: &[f64; 3]) -> Option<[f64; 3]> {
    let det3 = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det3(a);
    if !(d.abs() > 1e-300) {
        return None;
    }
    let mut z = [0.0; 3];
    for (c, zc) in z.iter_mut().enumerate() {
        let mut m = *a;
        for r in 0..3 {
            m[r][c] = b[r];
        }
        *zc = det3(&m) / d;
    }
    Some(z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_isa_scans_the_same_extrema() {
        // Coarsely quantised values make ties (v equal to a neighbour) common: both paths must
        // treat them alike.
        let (w, h) = (45, 13);
        let mut seed = 7u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 40) % 9) as f32 / 8.0 - 0.5
        };
        let dog: Vec<Plane> = (0..5).map(|_| Plane { w, h, data: (0..w * h).map(|_| next()).collect() }).collect();
        let mut total = 0;
        for thr in [0.0, 0.1, 0.3] {
            for i in 1..4 {
                for y in BORDER..h - BORDER {
                    let mut reference = Vec::new();
                    scan_row(&dog, i, y, thr, Isa::Baseline, &mut reference);
                    total += reference.len();
                    for isa in Isa::available() {
                        let mut got = Vec::new();
                        scan_row(&dog, i, y, thr, isa, &mut got);
                        assert_eq!(got, reference, "{isa:?} layer {i} row {y} thr {thr}");
                    }
                }
            }
        }
        assert!(total > 10, "{total} extrema: the test needs some");
    }
}
