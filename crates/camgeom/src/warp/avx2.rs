//! Explicit AVX2 bilinear kernels for the common cases (uint8 with 1, 3 or 4 channels, float32
//! gray), eight pixels per step: load the 2x2 taps with plain loads (vector gathers are slow on CPUs with
//! the Gather Data Sampling mitigation), blend in f32 lanes with the same operations
//! as the scalar path (no FMA contraction), so both paths give identical results.
//!
//! Preconditions shared by every kernel (checked by the caller): the CPU has AVX2, the eight
//! source points satisfy 0 <= x < w - 1 and 0 <= y < h - 1 (all four taps inside the source),
//! `xs`, `ys` hold at least 8 entries and `out` at least 8 pixels.

use super::image::ImageView;
use std::arch::x86_64::*;

/// Integer part and f32 fraction of 8 non-negative coordinates, exactly as the scalar path.
#[inline(always)]
fn split(v: &[f64]) -> ([usize; 8], [f32; 8]) {
    let mut i = [0usize; 8];
    let mut f = [0f32; 8];
    for k in 0..8 {
        let x = v[k];
        i[k] = x as i64 as usize;
        f[k] = (x - i[k] as f64) as f32;
    }
    (i, f)
}

#[inline(always)]
unsafe fn lerp2(p00: __m256, p01: __m256, p10: __m256, p11: __m256, fx: __m256, fy: __m256) -> __m256 {
    let top = _mm256_add_ps(p00, _mm256_mul_ps(fx, _mm256_sub_ps(p01, p00)));
    let bot = _mm256_add_ps(p10, _mm256_mul_ps(fx, _mm256_sub_ps(p11, p10)));
    _mm256_add_ps(top, _mm256_mul_ps(fy, _mm256_sub_ps(bot, top)))
}

/// The 4 bytes at `p` and at `q` as f32 lanes [p0 p1 p2 p3 q0 q1 q2 q3].
#[inline(always)]
unsafe fn two_pixels(p: *const u8, q: *const u8) -> __m256 {
    let a = _mm_cvtsi32_si128((p as *const i32).read_unaligned());
    let ab = _mm_insert_epi32::<1>(a, (q as *const i32).read_unaligned());
    _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(ab))
}

/// u8, C in {3, 4}: two pixels per 256-bit step, one per 128-bit half, channels in lanes.
/// `out` must hold at least 8 * C bytes.
/// Returns false (nothing written) where this kernel does not apply: other channel counts, or
/// (C = 3) taps in the last two rows, where the 4-byte loads would read past the buffer's end.
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn bilinear8_u8<const C: usize>(src: &ImageView<u8>, xs: &[f64], ys: &[f64], out: &mut [u8]) -> bool {
    if C == 1 {
        return bilinear8_u8_gray(src, xs, ys, out);
    }
    if !matches!(C, 3 | 4) {
        return false;
    }
    let stride = src.row_stride();
    // A 4-byte load of the right tap of row y + 1 reads one byte past the pixel (C = 3): inside
    // the buffer whenever row y + 2 exists.
    if C == 3 && ys[..8].iter().any(|&y| y >= src.height() as f64 - 2.0) {
        return false;
    }
    let (ix, fx) = split(xs);
    let (iy, fy) = split(ys);
    let data = src.data().as_ptr();
    let half = _mm256_set1_ps(0.5);
    let o = out.as_mut_ptr();
    for k in (0..8).step_by(2) {
        let p = data.add(iy[k] * stride + ix[k] * C);
        let q = data.add(iy[k + 1] * stride + ix[k + 1] * C);
        let p00 = two_pixels(p, q);
        let p01 = two_pixels(p.add(C), q.add(C));
        let p10 = two_pixels(p.add(stride), q.add(stride));
        let p11 = two_pixels(p.add(stride + C), q.add(stride + C));
        let wx = _mm256_set_m128(_mm_set1_ps(fx[k + 1]), _mm_set1_ps(fx[k]));
        let wy = _mm256_set_m128(_mm_set1_ps(fy[k + 1]), _mm_set1_ps(fy[k]));
        // A convex combination of bytes, in [0, 255]: truncating v + 0.5 is the scalar path's
        // round-half-up with saturation.
        let r = _mm256_cvttps_epi32(_mm256_add_ps(lerp2(p00, p01, p10, p11, wx, wy), half));
        let b16 = _mm256_packus_epi32(r, r);
        let b8 = _mm256_packus_epi16(b16, b16);
        let (a, b) = (_mm256_cvtsi256_si32(b8), _mm_cvtsi128_si32(_mm256_extracti128_si256::<1>(b8)));
        // Pixels are written 4 bytes at a time (C = 3: the 4th byte is overwritten by the next
        // pixel), except the last, which must not write past its own 3 bytes.
        (o.add(k * C) as *mut i32).write_unaligned(a);
        if C == 4 || k + 1 < 7 {
            (o.add((k + 1) * C) as *mut i32).write_unaligned(b);
        } else {
            let bytes = b.to_le_bytes();
            out[(k + 1) * C..(k + 2) * C].copy_from_slice(&bytes[..C]);
        }
    }
    true
}

/// u8 gray: the 2-byte pairs of taps of 8 pixels, split into lanes.
#[target_feature(enable = "avx2,fma")]
unsafe fn bilinear8_u8_gray(src: &ImageView<u8>, xs: &[f64], ys: &[f64], out: &mut [u8]) -> bool {
    let stride = src.row_stride();
    let (ix, fx) = split(xs);
    let (iy, fy) = split(ys);
    let data = src.data().as_ptr();
    let mut top = [0u16; 8];
    let mut bot = [0u16; 8];
    for k in 0..8 {
        let p = data.add(iy[k] * stride + ix[k]);
        top[k] = (p as *const u16).read_unaligned();
        bot[k] = (p.add(stride) as *const u16).read_unaligned();
    }
    let t = _mm_loadu_si128(top.as_ptr() as *const __m128i);
    let b = _mm_loadu_si128(bot.as_ptr() as *const __m128i);
    let lo = _mm_set1_epi16(0xff);
    let f = |v: __m128i| _mm256_cvtepi32_ps(_mm256_cvtepu16_epi32(v));
    // Little-endian: the low byte of each pair is the left tap.
    let p00 = f(_mm_and_si128(t, lo));
    let p01 = f(_mm_srli_epi16::<8>(t));
    let p10 = f(_mm_and_si128(b, lo));
    let p11 = f(_mm_srli_epi16::<8>(b));
    let wx = _mm256_loadu_ps(fx.as_ptr());
    let wy = _mm256_loadu_ps(fy.as_ptr());
    let r = _mm256_cvttps_epi32(_mm256_add_ps(lerp2(p00, p01, p10, p11, wx, wy), _mm256_set1_ps(0.5)));
    let mut v = [0i32; 8];
    _mm256_storeu_si256(v.as_mut_ptr() as *mut __m256i, r);
    for k in 0..8 {
        out[k] = v[k] as u8;
    }
    true
}

/// f32 gray: the (left, right) tap pairs of 8 pixels loaded as 64-bit values, de-interleaved.
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn bilinear8_f32_gray(src: &ImageView<f32>, xs: &[f64], ys: &[f64], out: &mut [f32]) -> bool {
    let stride = src.row_stride();
    let (ix, fx) = split(xs);
    let (iy, fy) = split(ys);
    let data = src.data().as_ptr();
    let mut top = [0f32; 16];
    let mut bot = [0f32; 16];
    for k in 0..8 {
        let p = data.add(iy[k] * stride + ix[k]);
        (top.as_mut_ptr().add(2 * k) as *mut u64).write_unaligned((p as *const u64).read_unaligned());
        (bot.as_mut_ptr().add(2 * k) as *mut u64).write_unaligned((p.add(stride) as *const u64).read_unaligned());
    }
    let split_pairs = |v: &[f32; 16]| {
        let a = _mm256_loadu_ps(v.as_ptr());
        let b = _mm256_loadu_ps(v.as_ptr().add(8));
        // [l0 r0 l1 r1 | l2 r2 l3 r3] and [l4 r4 l5 r5 | l6 r6 l7 r7] -> lefts and rights, in
        // lane order 0 1 4 5 | 2 3 6 7, fixed by the permute.
        let l = _mm256_shuffle_ps::<0b10_00_10_00>(a, b);
        let r = _mm256_shuffle_ps::<0b11_01_11_01>(a, b);
        let order = _mm256_setr_epi32(0, 1, 4, 5, 2, 3, 6, 7);
        (_mm256_permutevar8x32_ps(l, order), _mm256_permutevar8x32_ps(r, order))
    };
    let (p00, p01) = split_pairs(&top);
    let (p10, p11) = split_pairs(&bot);
    let wx = _mm256_loadu_ps(fx.as_ptr());
    let wy = _mm256_loadu_ps(fy.as_ptr());
    _mm256_storeu_ps(out.as_mut_ptr(), lerp2(p00, p01, p10, p11, wx, wy));
    true
}
