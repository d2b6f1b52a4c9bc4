//! Separable Gaussian blur of a [`Plane`], borders reflected without repeating the edge pixel
//! (`... 2 1 | 0 1 2 ...`, OpenCV's default `BORDER_REFLECT_101`).
//!
//! Each output row is the vertical pass over `2r + 1` input rows (symmetric taps paired:
//! `w0 c + sum_k w_k (a_k + b_k)`; on AVX2 two output rows per pass, which share the loads of
//! their window), then the horizontal pass over that row, so every row is read from cache and
//! written once. The AVX2 kernels compute, for each pixel, exactly the operations
//! of the scalar ones in the same order (pair sums, then fused multiply-adds in increasing k):
//! both give the same bits.

// The kernels index several arrays by the same pixel or tap; iterators would hide that.
#![allow(clippy::needless_range_loop)]

use super::plane::{Plane, ROWS_PER_TASK};
use crate::simd::Isa;
use rayon::prelude::*;

/// Half of a normalised Gaussian kernel: `w[0]` the centre tap, `w[k]` the taps at +-k, with
/// `w[0] + 2 sum w[k] = 1`; radius `ceil(4 sigma)` (the tail beyond holds < 1e-4 of the mass).
pub(crate) fn half_kernel(sigma: f64) -> Vec<f32> {
    let r = ((4.0 * sigma).ceil() as usize).max(1);
    let g: Vec<f64> = (0..=r).map(|k| (-((k * k) as f64) / (2.0 * sigma * sigma)).exp()).collect();
    let sum = g[0] + 2.0 * g[1..].iter().sum::<f64>();
    g.iter().map(|v| (v / sum) as f32).collect()
}

/// Index `i` (possibly outside `0..n`) reflected into `0..n` without repeating the edge.
#[inline]
pub(crate) fn reflect101(i: isize, n: usize) -> usize {
    if n == 1 {
        return 0;
    }
    let period = 2 * (n as isize - 1);
    let m = i.rem_euclid(period);
    (if m < n as isize { m } else { period - m }) as usize
}

/// `src` blurred by a Gaussian of standard deviation `sigma` (pixels).
pub(crate) fn gaussian_blur(src: &Plane, sigma: f64, isa: Isa) -> Plane {
    blur(src, sigma, isa, false).0
}

/// `src` blurred as by [`gaussian_blur`], and the difference `blurred - src` (the same bits as
/// subtracting afterwards), computed while each blurred row is still in cache.
pub(crate) fn gaussian_blur_and_difference(src: &Plane, sigma: f64, isa: Isa) -> (Plane, Plane) {
    let (out, diff) = blur(src, sigma, isa, true);
    (out, diff.expect("asked for"))
}

fn blur(src: &Plane, sigma: f64, isa: Isa, with_difference: bool) -> (Plane, Option<Plane>) {
    let k = half_kernel(sigma);
    let r = k.len() - 1;
    let (w, h) = (src.w, src.h);
    // AVX2 takes two rows per vertical pass: each window row is loaded once for both.
    let per_pass = if isa == Isa::Baseline { 1 } else { 2 };
    let task = |t: usize, rows: &mut [f32], mut diff: Option<&mut [f32]>| {
        let mut tmp = [vec![0.0f32; w + 2 * r], vec![0.0f32; w + 2 * r]];
        let mut window: Vec<&[f32]> = Vec::with_capacity(2 * r + 2);
        let n = rows.len() / w;
        let mut j = 0;
        while j < n {
            let m = per_pass.min(n - j);
            let y = (t * ROWS_PER_TASK + j) as isize;
            // Rows y - r ..= y + m - 1 + r: row y + i's taps are window[i .. i + 2r + 1].
            window.clear();
            window.extend((-(r as isize)..=(r + m - 1) as isize).map(|d| src.row(reflect101(y + d, h))));
            vertical(&window, &k, &mut tmp[..m], isa);
            for (i, tmp) in tmp[..m].iter_mut().enumerate() {
                for d in 1..=r {
                    tmp[r - d] = tmp[r + reflect101(-(d as isize), w)];
                    tmp[r + w - 1 + d] = tmp[r + reflect101((w - 1 + d) as isize, w)];
                }
                let orow = &mut rows[(j + i) * w..(j + i + 1) * w];
                horizontal(tmp, &k, orow, isa);
                if let Some(diff) = diff.as_deref_mut() {
                    for ((o, &b), &a) in diff[(j + i) * w..(j + i + 1) * w].iter_mut().zip(orow.iter()).zip(window[r + i]) {
                        *o = b - a;
                    }
                }
            }
            j += m;
        }
    };
    let mut out = Plane::scratch(w, h);
    let chunk = w * ROWS_PER_TASK;
    if !with_difference {
        out.data.par_chunks_mut(chunk).enumerate().for_each(|(t, rows)| task(t, rows, None));
        return (out, None);
    }
    let mut diff = Plane::scratch(w, h);
    out.data.par_chunks_mut(chunk).zip(diff.data.par_chunks_mut(chunk)).enumerate().for_each(|(t, (rows, d))| task(t, rows, Some(d)));
    (out, Some(diff))
}

/// The vertical pass of rows `0..outs.len()` (one or two) of `window` into each `outs[i][r..r
/// + w]`: row i's taps are `window[i..i + 2r + 1]`.
fn vertical(window: &[&[f32]], k: &[f32], outs: &mut [Vec<f32>], isa: Isa) {
    let r = k.len() - 1;
    let w = window[0].len();
    match isa {
        Isa::Baseline => {
            for (i, o) in outs.iter_mut().enumerate() {
                vertical_scalar(&window[i..i + 2 * r + 1], k, &mut o[r..r + w], 0);
            }
        }
        #[cfg(target_arch = "x86_64")]
        // SAFETY: Isa::Avx2 is only chosen after detecting AVX2 and FMA.
        Isa::Avx2 => unsafe {
            match outs {
                [o] => avx2::vertical(window, k, &mut o[r..r + w]),
                [a, b] => avx2::vertical2(window, k, &mut a[r..r + w], &mut b[r..r + w]),
                _ => unreachable!("one or two rows per pass"),
            }
        },
    }
}

fn horizontal(tmp: &[f32], k: &[f32], out: &mut [f32], isa: Isa) {
    match isa {
        Isa::Baseline => horizontal_scalar(tmp, k, out, 0),
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as above.
        Isa::Avx2 => unsafe { avx2::horizontal(tmp, k, out) },
    }
}

/// Pixels `from..` of the vertical pass over the `2r + 1` rows of `win` (centre `c = win[r]`,
/// `a_k = win[r - k]`, `b_k = win[r + k]`): `out[x] = w0 c[x] + sum_k w_k (a_k[x] + b_k[x])`.
fn vertical_scalar(win: &[&[f32]], k: &[f32], out: &mut [f32], from: usize) {
    let r = k.len() - 1;
    for x in from..out.len() {
        let mut acc = k[0] * win[r][x];
        for d in 1..=r {
            acc = k[d].mul_add(win[r - d][x] + win[r + d][x], acc);
        }
        out[x] = acc;
    }
}

/// Pixels `from..` of the horizontal pass over a row padded by `r` on each side.
fn horizontal_scalar(tmp: &[f32], k: &[f32], out: &mut [f32], from: usize) {
    let r = k.len() - 1;
    for x in from..out.len() {
        let c = x + r;
        let mut acc = k[0] * tmp[c];
        for d in 1..=r {
            acc = k[d].mul_add(tmp[c - d] + tmp[c + d], acc);
        }
        out[x] = acc;
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::*;

    /// # Safety
    /// AVX2 and FMA must be available; `win` holds `2 k.len() - 1` rows of at least `out.len()`.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn vertical(win: &[&[f32]], k: &[f32], out: &mut [f32]) {
        let r = k.len() - 1;
        let n = out.len();
        assert!(win.len() == 2 * r + 1 && win.iter().all(|row| row.len() >= n));
        let ptrs: Vec<(*const f32, *const f32, __m256)> =
            (1..=r).map(|d| (win[r - d].as_ptr(), win[r + d].as_ptr(), _mm256_set1_ps(k[d]))).collect();
        let (c, w0) = (win[r].as_ptr(), _mm256_set1_ps(k[0]));
        let mut x = 0;
        // Four vectors at a time: four independent chains of fused multiply-adds hide their latency.
        while x + 32 <= n {
            // SAFETY: x + 32 <= n <= every row's length.
            unsafe {
                let mut acc = [0; 4].map(|_| _mm256_setzero_ps());
                for (j, a) in acc.iter_mut().enumerate() {
                    *a = _mm256_mul_ps(w0, _mm256_loadu_ps(c.add(x + 8 * j)));
                }
                for &(a, b, w) in &ptrs {
                    for (j, acc) in acc.iter_mut().enumerate() {
                        let s = _mm256_add_ps(_mm256_loadu_ps(a.add(x + 8 * j)), _mm256_loadu_ps(b.add(x + 8 * j)));
                        *acc = _mm256_fmadd_ps(w, s, *acc);
                    }
                }
                for (j, a) in acc.iter().enumerate() {
                    _mm256_storeu_ps(out.as_mut_ptr().add(x + 8 * j), *a);
                }
            }
            x += 32;
        }
        while x + 8 <= n {
            // SAFETY: x + 8 <= n <= every row's length.
            unsafe {
                let mut acc = _mm256_mul_ps(w0, _mm256_loadu_ps(c.add(x)));
                for &(a, b, w) in &ptrs {
                    let s = _mm256_add_ps(_mm256_loadu_ps(a.add(x)), _mm256_loadu_ps(b.add(x)));
                    acc = _mm256_fmadd_ps(w, s, acc);
                }
                _mm256_storeu_ps(out.as_mut_ptr().add(x), acc);
            }
            x += 8;
        }
        super::vertical_scalar(win, k, out, x);
    }

    /// Two consecutive rows: row 0 over `win[..2r + 1]`, row 1 over `win[1..]`. Row 1's pair k
    /// (`win[r + 1 - k]`, `win[r + 1 + k]`) reuses row 0's pair k - 1 low row and pair k + 1
    /// high row, so each row is loaded once for both: half the loads, which bound this pass.
    /// Each output gets exactly [`super::vertical_scalar`]'s operations in its order.
    ///
    /// # Safety
    /// AVX2 and FMA must be available; `win` holds `2 k.len()` rows of at least `out0.len() ==
    /// out1.len()`.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn vertical2(win: &[&[f32]], k: &[f32], out0: &mut [f32], out1: &mut [f32]) {
        let r = k.len() - 1;
        let n = out0.len();
        assert!(out1.len() == n && win.len() == 2 * r + 2 && win.iter().all(|row| row.len() >= n));
        // Row pointer at offset d (-r ..= r + 1) from row 0.
        let p: Vec<*const f32> = win.iter().map(|row| row.as_ptr()).collect();
        let at = |d: isize| p[(d + r as isize) as usize];
        let w: Vec<__m256> = k.iter().map(|&v| _mm256_set1_ps(v)).collect();
        let mut x = 0;
        macro_rules! columns {
            ($v:expr) => {
                // SAFETY: x + 8 $v <= n <= every row's length.
                unsafe {
                    macro_rules! ld {
                        ($d:expr, $j:expr) => {
                            _mm256_loadu_ps(at($d).add(x + 8 * $j))
                        };
                    }
                    let zero = _mm256_setzero_ps();
                    let (mut c0, mut c1, mut acc0, mut acc1) = ([zero; $v], [zero; $v], [zero; $v], [zero; $v]);
                    for j in 0..$v {
                        c0[j] = ld!(0, j);
                        c1[j] = ld!(1, j);
                        acc0[j] = _mm256_mul_ps(w[0], c0[j]);
                        acc1[j] = _mm256_mul_ps(w[0], c1[j]);
                    }
                    // c0: row 1 - k (row 0's previous low row), c1: row k (row 0's high row).
                    for d in 1..=r {
                        for j in 0..$v {
                            let lo = ld!(-(d as isize), j);
                            let hi = ld!(d as isize + 1, j);
                            acc0[j] = _mm256_fmadd_ps(w[d], _mm256_add_ps(lo, c1[j]), acc0[j]);
                            acc1[j] = _mm256_fmadd_ps(w[d], _mm256_add_ps(c0[j], hi), acc1[j]);
                            c0[j] = lo;
                            c1[j] = hi;
                        }
                    }
                    for j in 0..$v {
                        _mm256_storeu_ps(out0.as_mut_ptr().add(x + 8 * j), acc0[j]);
                        _mm256_storeu_ps(out1.as_mut_ptr().add(x + 8 * j), acc1[j]);
                    }
                }
            };
        }
        while x + 16 <= n {
            columns!(2);
            x += 16;
        }
        while x + 8 <= n {
            columns!(1);
            x += 8;
        }
        super::vertical_scalar(&win[..2 * r + 1], k, out0, x);
        super::vertical_scalar(&win[1..], k, out1, x);
    }

    /// # Safety
    /// AVX2 and FMA must be available; `tmp.len() == out.len() + 2 (k.len() - 1)`.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn horizontal(tmp: &[f32], k: &[f32], out: &mut [f32]) {
        let r = k.len() - 1;
        let n = out.len();
        assert!(tmp.len() >= n + 2 * r);
        let p = tmp.as_ptr();
        let w: Vec<__m256> = k.iter().map(|&v| _mm256_set1_ps(v)).collect();
        let mut x = 0;
        while x + 32 <= n {
            // SAFETY: the highest element read is x + 31 + 2r < n + 2r <= tmp.len().
            unsafe {
                let c = p.add(x + r);
                let mut acc = [0; 4].map(|_| _mm256_setzero_ps());
                for (j, a) in acc.iter_mut().enumerate() {
                    *a = _mm256_mul_ps(w[0], _mm256_loadu_ps(c.add(8 * j)));
                }
                for d in 1..=r {
                    for (j, acc) in acc.iter_mut().enumerate() {
                        let s = _mm256_add_ps(_mm256_loadu_ps(c.add(8 * j).sub(d)), _mm256_loadu_ps(c.add(8 * j + d)));
                        *acc = _mm256_fmadd_ps(w[d], s, *acc);
                    }
                }
                for (j, a) in acc.iter().enumerate() {
                    _mm256_storeu_ps(out.as_mut_ptr().add(x + 8 * j), *a);
                }
            }
            x += 32;
        }
        while x + 8 <= n {
            // SAFETY: the highest element read is x + 7 + 2r < n + 2r <= tmp.len().
            unsafe {
                let c = p.add(x + r);
                let mut acc = _mm256_mul_ps(w[0], _mm256_loadu_ps(c));
                for d in 1..=r {
                    let s = _mm256_add_ps(_mm256_loadu_ps(c.sub(d)), _mm256_loadu_ps(c.add(d)));
                    acc = _mm256_fmadd_ps(w[d], s, acc);
                }
                _mm256_storeu_ps(out.as_mut_ptr().add(x), acc);
            }
            x += 8;
        }
        super::horizontal_scalar(tmp, k, out, x);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pattern(w: usize, h: usize) -> Plane {
        let mut p = Plane::zeros(w, h);
        for y in 0..h {
            for x in 0..w {
                p.data[y * w + x] = (((x * 7 + y * 13) % 17) as f32 / 17.0) + ((x as f32 * 0.3).sin() * 0.1);
            }
        }
        p
    }

    #[test]
    fn kernel_is_normalised_and_reflection_does_not_repeat_edges() {
        let k = half_kernel(1.6);
        let s: f32 = k[0] + 2.0 * k[1..].iter().sum::<f32>();
        assert!((s - 1.0).abs() < 1e-6, "{s}");
        assert_eq!(reflect101(-1, 5), 1);
        assert_eq!(reflect101(5, 5), 3);
        assert_eq!(reflect101(-9, 5), 1);
        assert_eq!(reflect101(3, 1), 0);
    }

    #[test]
    fn every_isa_gives_the_same_bits_and_a_constant_stays_constant() {
        for (w, h) in [(37, 23), (29, 9), (3, 40), (64, 2), (1, 1)] {
            let p = pattern(w, h);
            for sigma in [0.7, 1.6, 3.1] {
                let a = gaussian_blur(&p, sigma, Isa::Baseline);
                for isa in Isa::available() {
                    assert_eq!(a, gaussian_blur(&p, sigma, isa), "{w}x{h} sigma {sigma} {isa:?}");
                }
            }
        }
        for isa in Isa::available() {
            let p = pattern(29, 17);
            let (b, d) = gaussian_blur_and_difference(&p, 1.3, isa);
            assert_eq!(b, gaussian_blur(&p, 1.3, isa));
            assert!(d.data.iter().zip(&b.data).zip(&p.data).all(|((d, b), a)| *d == b - a));
        }
        let c = Plane { w: 20, h: 9, data: vec![0.5; 180] };
        let b = gaussian_blur(&c, 2.0, Isa::best());
        // Weights sum to 1 up to f32 rounding of ~17 taps.
        assert!(b.data.iter().all(|v| (v - 0.5).abs() < 1e-6));
    }
}

#[cfg(test)]
mod speed {
    use super::*;
    #[test]
    #[ignore]
    fn blur_speed() {
        let small = Plane { w: 400, h: 320, data: (0..400 * 320).map(|i| (i % 251) as f32 / 251.0).collect() };
        let p = Plane { w: 1600, h: 1280, data: (0..1600 * 1280).map(|i| (i % 251) as f32 / 251.0).collect() };
        let pool0 = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        pool0.install(|| {
            for sigma in [1.226, 3.089] {
                let mut best = f64::INFINITY;
                for _ in 0..7 {
                    let t = std::time::Instant::now();
                    for _ in 0..16 {
                        let b = gaussian_blur(&small, sigma, Isa::best());
                        std::hint::black_box(&b);
                    }
                    best = best.min(t.elapsed().as_secs_f64());
                }
                eprintln!("small x16 sigma {sigma}: {:.2} ms", best * 1e3);
            }
        });
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        pool.install(|| {
            for sigma in [1.226, 3.089] {
                let mut best = f64::INFINITY;
                for _ in 0..7 {
                    let t = std::time::Instant::now();
                    let b = gaussian_blur(&p, sigma, Isa::best());
                    std::hint::black_box(&b);
                    best = best.min(t.elapsed().as_secs_f64());
                }
                eprintln!("sigma {sigma}: {:.2} ms", best * 1e3);
            }
        });
    }
}
