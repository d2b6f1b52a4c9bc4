//! Explicit AVX2 bilinear kernels for the common cases (uint8 and uint16 with 1, 3 or 4
//! channels, float32 gray), eight pixels per step: load the 2x2 taps with plain loads (vector gathers are slow on CPUs with
//! the Gather Data Sampling mitigation), blend in f32 lanes with the same operations
//! as the scalar path (the same fused multiply-adds), so both paths give identical results.
//!
//! The kernels are inlined into the engine's AVX2 block loop, whose target features their
//! intrinsics then compile with (a call per eight pixels kept the coordinates in memory).
//!
//! The kernels take their points as [`ChunkTaps`] (tap offsets and fractions), which the point
//! computation writes with the points ([`taps4`]), in a loop whose speed the division bounds
//! and which has room for that work.
//!
//! Preconditions shared by every kernel (checked by the caller): the CPU has AVX2, the eight
//! source points k .. k + 8 of the taps satisfy 0 <= x < w - 1 and 0 <= y < h - 1 (all four
//! taps inside the source), their entries were written by [`taps4`] for this source, and `out`
//! holds at least 8 pixels.

use super::interp::{ChunkTaps, TapSpec, CHUNK_MAX};
use crate::image::{write_slice, ImageView};
use std::arch::x86_64::*;
use std::mem::MaybeUninit;

// Helpers are functions, not closures: closures do not inherit the caller's target features, so
// the intrinsics in them would not be inlined.

/// `vbroadcastss` of `p[i]` from memory, a load-port-only instruction, written out so that the
/// compiler cannot merge two of them into a wider load and a shuffle, with the index in the
/// address (no address arithmetic on the ALU ports the kernels are short of).
///
/// # Safety
/// `p.add(i)` is readable.
#[inline]
#[target_feature(enable = "avx")]
unsafe fn broadcast(p: *const f32, i: usize) -> __m256 {
    let r: __m256;
    std::arch::asm!("vbroadcastss {r}, dword ptr [{p} + {i} * 4]", p = in(reg) p, i = in(reg) i, r = out(ymm_reg) r,
        options(pure, readonly, nostack, preserves_flags));
    r
}

/// Fraction `k` of `f` in every lane of the low half, fraction `k + 1` in the high.
///
/// # Safety
/// `k + 1 < CHUNK_MAX`.
#[inline(always)]
unsafe fn pair(f: &[f32; CHUNK_MAX], k: usize) -> __m256 {
    debug_assert!(k + 1 < CHUNK_MAX);
    _mm256_blend_ps::<0xF0>(broadcast(f.as_ptr(), k), broadcast(f.as_ptr(), k + 1))
}

/// Offsets `y * stride + x * c` and fractions of 4 non-negative points (the lanes of x, y)
/// into entries `i .. i + 4` of `t` (`i + 4 <= CHUNK_MAX`), as the scalar path computes them:
/// floor, then the f64 remainder rounded to f32. The offsets are computed in f64, exactly (the
/// caller guarantees they are below 2^31): adding 2^52 puts the integer in the low mantissa
/// bits. Points outside the kernel's domain get entries the kernels never read.
#[inline(always)]
pub(crate) unsafe fn taps4(x: __m256d, y: __m256d, spec: TapSpec, t: &mut ChunkTaps, i: usize) {
    debug_assert!(i + 4 <= CHUNK_MAX);
    let magic = _mm256_set1_pd(4503599627370496.0);
    let (x0, y0) = (_mm256_floor_pd(x), _mm256_floor_pd(y));
    // Integers below 2^52: the fused operations are exact.
    let off = _mm256_fmadd_pd(x0, _mm256_set1_pd(spec.channels), _mm256_fmadd_pd(y0, _mm256_set1_pd(spec.stride), magic));
    _mm256_storeu_pd(t.off.as_mut_ptr().add(i) as *mut f64, off);
    _mm_storeu_ps(t.fx.as_mut_ptr().add(i), _mm256_cvtpd_ps(_mm256_sub_pd(x, x0)));
    _mm_storeu_ps(t.fy.as_mut_ptr().add(i), _mm256_cvtpd_ps(_mm256_sub_pd(y, y0)));
}

/// [`taps4`] of every point of a chunk (at least 4; the last group overlaps the one before).
#[inline(always)]
pub(crate) unsafe fn taps_all(xs: &[f64], ys: &[f64], spec: TapSpec, t: &mut ChunkTaps) {
    let n = xs.len().min(ys.len()).min(CHUNK_MAX);
    if n < 4 {
        return;
    }
    let mut i = 0;
    while i < n {
        let j = i.min(n - 4);
        taps4(_mm256_loadu_pd(xs.as_ptr().add(j)), _mm256_loadu_pd(ys.as_ptr().add(j)), spec, t, j);
        i = j + 4;
    }
}

/// Whether every byte offset of the view is below 2^30 (the kernels' offsets are exact in f64
/// and read back as 32-bit integers).
fn small(len: usize) -> bool {
    len < i32::MAX as usize / 2
}

#[inline(always)]
unsafe fn lerp2(p00: __m256, p01: __m256, p10: __m256, p11: __m256, fx: __m256, fy: __m256) -> __m256 {
    let top = _mm256_fmadd_ps(fx, _mm256_sub_ps(p01, p00), p00);
    let bot = _mm256_fmadd_ps(fx, _mm256_sub_ps(p11, p10), p10);
    _mm256_fmadd_ps(fy, _mm256_sub_ps(bot, top), top)
}

/// [`lerp2`] of integer samples, rounded to i32 lanes as the scalar path rounds: the blend is a
/// convex combination of samples in [0, MAX], so truncating v + 0.5 is its round-half-up with
/// saturation.
#[inline(always)]
unsafe fn lerp2_rounded(p00: __m256, p01: __m256, p10: __m256, p11: __m256, fx: __m256, fy: __m256) -> __m256i {
    _mm256_cvttps_epi32(_mm256_add_ps(lerp2(p00, p01, p10, p11, fx, fy), _mm256_set1_ps(0.5)))
}

/// The 8 bytes at `p` (low half) and at `q` (high half): a plain load, a broadcast load and a
/// blend, no shuffle-port work; 8-byte loads straddle cache lines half as often as 16-byte ones.
#[inline(always)]
unsafe fn two_loads(p: *const u8, q: *const u8) -> __m256i {
    let lo = _mm256_castsi128_si256(_mm_loadl_epi64(p as *const __m128i));
    let hi = _mm256_set1_epi64x((q as *const i64).read_unaligned());
    _mm256_blend_epi32::<0xF0>(lo, hi)
}

/// A byte shuffle zero-extending bytes `at .. at + 4` of each 128-bit half to four u32 lanes.
#[inline(always)]
unsafe fn widen(at: i8) -> __m256i {
    let z = -1;
    let h = _mm_setr_epi8(at, z, z, z, at + 1, z, z, z, at + 2, z, z, z, at + 3, z, z, z);
    _mm256_set_m128i(h, h)
}

/// The exclusive bound on source y below which `bilinear8_u8::<C>` may be called (the points'
/// x interior as well), or None where no kernel applies: other channel counts, or a source too
/// large for i32 offsets. For C = 3 the 8-byte loads of a tap pair reach 2 bytes past the right
/// tap of row y + 1: inside the buffer whenever row y + 2 exists, so the bound is h - 2; for
/// gray and C = 4 the loads read the taps only, and the bound is h - 1 (all interior points).
pub(crate) fn u8_y_limit<const C: usize>(src: &ImageView<u8>) -> Option<f64> {
    if !small(src.data().len()) {
        return None;
    }
    match C {
        1 | 4 => Some(src.height() as f64 - 1.0),
        3 => Some(src.height() as f64 - 2.0),
        _ => None,
    }
}

/// How a colour kernel reads the tap pairs (left and right tap) of two pixels at `p` and `q`
/// into the low and high 128-bit halves.
trait PairLoad: Sized {
    unsafe fn load(p: *const Self, q: *const Self) -> __m256i;
}

impl PairLoad for u8 {
    #[inline(always)]
    unsafe fn load(p: *const u8, q: *const u8) -> __m256i {
        two_loads(p, q)
    }
}

impl PairLoad for u16 {
    #[inline(always)]
    unsafe fn load(p: *const u16, q: *const u16) -> __m256i {
        pair16(p, q)
    }
}

/// The colour kernels' work on points k .. k + 8, two pixels per 256-bit step, one per 128-bit
/// half, channels in lanes: [`PairLoad`] reads the tap pairs of two pixels into the halves,
/// `left` and `right` zero-extend the left and right taps to u32 lanes. Returns the blended
/// samples rounded to i32 lanes: pixel k + 2j in the low half of element j, k + 2j + 1 in its
/// high half.
#[inline(always)]
unsafe fn blend_pairs<T: PairLoad>(data: *const T, stride: usize, t: &ChunkTaps, k: usize, left: __m256i, right: __m256i) -> [__m256i; 4] {
    let mut r = [_mm256_setzero_si256(); 4];
    for (j, rj) in r.iter_mut().enumerate() {
        let m = k + 2 * j;
        let p = data.add(t.offset(m));
        let q = data.add(t.offset(m + 1));
        let top = T::load(p, q);
        let bot = T::load(p.add(stride), q.add(stride));
        let p00 = _mm256_cvtepi32_ps(_mm256_shuffle_epi8(top, left));
        let p01 = _mm256_cvtepi32_ps(_mm256_shuffle_epi8(top, right));
        let p10 = _mm256_cvtepi32_ps(_mm256_shuffle_epi8(bot, left));
        let p11 = _mm256_cvtepi32_ps(_mm256_shuffle_epi8(bot, right));
        // Pixel m's fractions in the low half, pixel m + 1's in the high half: broadcast loads
        // and a blend, which use no shuffle port.
        let (wx, wy) = (pair(&t.fx, m), pair(&t.fy, m));
        *rj = lerp2_rounded(p00, p01, p10, p11, wx, wy);
    }
    r
}

/// u8, C in {1, 3, 4}. For C in {3, 4}: two pixels per 256-bit step, one per 128-bit half,
/// channels in lanes. `out` must hold at least 8 * C bytes.
/// Precondition (besides the module's): `u8_y_limit::<C>(src)` is `Some(l)` and every y < l.
#[inline(always)]
pub(crate) unsafe fn bilinear8_u8<const C: usize>(src: &ImageView<u8>, t: &ChunkTaps, k: usize, out: &mut [MaybeUninit<u8>]) {
    if C == 1 {
        return bilinear8_u8_gray(src, t, k, out);
    }
    let r = blend_pairs(src.data().as_ptr(), src.row_stride(), t, k, widen(0), widen(C as i8));
    // Pixels as u32 lanes [0 2 4 6 | 1 3 5 7] after the in-half packs, then in order.
    let b16a = _mm256_packus_epi32(r[0], r[1]);
    let b16b = _mm256_packus_epi32(r[2], r[3]);
    let b8 = _mm256_permutevar8x32_epi32(_mm256_packus_epi16(b16a, b16b), _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7));
    let o = out.as_mut_ptr() as *mut u8;
    if C == 4 {
        _mm256_storeu_si256(o as *mut __m256i, b8);
    } else {
        // Drop every 4th byte: 12 bytes of 4 pixels at the bottom of each half.
        let z = -1;
        let h = _mm_setr_epi8(0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13, 14, z, z, z, z);
        let packed = _mm256_shuffle_epi8(b8, _mm256_set_m128i(h, h));
        // The low half's 4 spare bytes land where the high half's pixels are written next.
        _mm_storeu_si128(o as *mut __m128i, _mm256_castsi256_si128(packed));
        let hi = _mm256_extracti128_si256::<1>(packed);
        _mm_storel_epi64(o.add(12) as *mut __m128i, hi);
        (o.add(20) as *mut i32).write_unaligned(_mm_extract_epi32::<2>(hi));
    }
}

/// The exclusive bound on source y below which `bilinear8_u16::<C>` may be called, or None
/// where no kernel applies (other channel counts, or a source too large for i32 offsets). For
/// C = 3 the 16-byte loads of a tap pair reach 4 bytes past the right tap of row y + 1, inside
/// the buffer whenever row y + 2 exists: the bound is h - 2; for gray and C = 4 they read the
/// taps only.
pub(crate) fn u16_y_limit<const C: usize>(src: &ImageView<u16>) -> Option<f64> {
    if !small(src.data().len() * 2) {
        return None;
    }
    match C {
        1 | 4 => Some(src.height() as f64 - 1.0),
        3 => Some(src.height() as f64 - 2.0),
        _ => None,
    }
}

/// The 16 bytes at `p` (low half) and at `q` (high half).
#[inline(always)]
unsafe fn pair16(p: *const u16, q: *const u16) -> __m256i {
    _mm256_inserti128_si256::<1>(_mm256_castsi128_si256(_mm_loadu_si128(p as *const __m128i)), _mm_loadu_si128(q as *const __m128i))
}

/// The 4 bytes at `data + offset(k + m) + below` (in u16 elements), m < 8, as eight 32-bit lanes.
#[inline(always)]
unsafe fn pairs_u16(data: *const u16, t: &ChunkTaps, k: usize, below: usize) -> __m256i {
    let p = |m: usize| (data.add(t.offset(k + m) + below) as *const i32).read_unaligned();
    _mm256_setr_epi32(p(0), p(1), p(2), p(3), p(4), p(5), p(6), p(7))
}

/// A byte shuffle zero-extending 16-bit samples `at .. at + 4` of each 128-bit half to four
/// u32 lanes.
#[inline(always)]
unsafe fn widen16(at: i8) -> __m256i {
    let (z, b) = (-1, 2 * at);
    let h = _mm_setr_epi8(b, b + 1, z, z, b + 2, b + 3, z, z, b + 4, b + 5, z, z, b + 6, b + 7, z, z);
    _mm256_set_m128i(h, h)
}

/// u16, C in {1, 3, 4}. For C in {3, 4}: as [`bilinear8_u8`], two pixels per 256-bit step
/// with channels in lanes; a pixel's tap pair is one 16-byte load. `out` must hold at least
/// 8 * C samples.
/// Precondition (besides the module's): `u16_y_limit::<C>(src)` is `Some(l)` and every y < l.
#[inline(always)]
pub(crate) unsafe fn bilinear8_u16<const C: usize>(src: &ImageView<u16>, t: &ChunkTaps, k: usize, out: &mut [MaybeUninit<u16>]) {
    if C == 1 {
        return bilinear8_u16_gray(src, t, k, out);
    }
    let r = blend_pairs(src.data().as_ptr(), src.row_stride(), t, k, widen16(0), widen16(C as i8));
    // After the in-half packs the pixels are the 64-bit lanes [0 2 1 3]: put them in order.
    let a = _mm256_permute4x64_epi64::<0b11_01_10_00>(_mm256_packus_epi32(r[0], r[1]));
    let b = _mm256_permute4x64_epi64::<0b11_01_10_00>(_mm256_packus_epi32(r[2], r[3]));
    let o = out.as_mut_ptr() as *mut u8;
    if C == 4 {
        _mm256_storeu_si256(o as *mut __m256i, a);
        _mm256_storeu_si256(o.add(32) as *mut __m256i, b);
    } else {
        // Drop every 4th sample: 12 bytes of 2 pixels at the bottom of each half.
        let z = -1;
        let h = _mm_setr_epi8(0, 1, 2, 3, 4, 5, 8, 9, 10, 11, 12, 13, z, z, z, z);
        let h = _mm256_set_m128i(h, h);
        let (a, b) = (_mm256_shuffle_epi8(a, h), _mm256_shuffle_epi8(b, h));
        // Each store's 4 spare bytes land where the next one writes; the last stays in bounds.
        _mm_storeu_si128(o as *mut __m128i, _mm256_castsi256_si128(a));
        _mm_storeu_si128(o.add(12) as *mut __m128i, _mm256_extracti128_si256::<1>(a));
        _mm_storeu_si128(o.add(24) as *mut __m128i, _mm256_castsi256_si128(b));
        let hb = _mm256_extracti128_si256::<1>(b);
        _mm_storel_epi64(o.add(36) as *mut __m128i, hb);
        (o.add(44) as *mut i32).write_unaligned(_mm_extract_epi32::<2>(hb));
    }
}

/// u16 gray: the 4-byte tap pairs of 8 pixels, one pixel per 32-bit lane.
#[inline(always)]
unsafe fn bilinear8_u16_gray(src: &ImageView<u16>, t: &ChunkTaps, k: usize, out: &mut [MaybeUninit<u16>]) {
    let stride = src.row_stride();
    let (fx, fy) = t.fractions(k);
    let data = src.data().as_ptr();
    let (top, bot) = (pairs_u16(data, t, k, 0), pairs_u16(data, t, k, stride));
    let lo = _mm256_set1_epi32(0xffff);
    // Little-endian: the low 16 bits are the left tap.
    let p00 = _mm256_cvtepi32_ps(_mm256_and_si256(top, lo));
    let p01 = _mm256_cvtepi32_ps(_mm256_srli_epi32::<16>(top));
    let p10 = _mm256_cvtepi32_ps(_mm256_and_si256(bot, lo));
    let p11 = _mm256_cvtepi32_ps(_mm256_srli_epi32::<16>(bot));
    let r = lerp2_rounded(p00, p01, p10, p11, fx, fy);
    // In-half pack: pixels 0..4 in the low 64 bits of the low half, 4..8 in the high half's.
    let packed = _mm256_permute4x64_epi64::<0b00_00_10_00>(_mm256_packus_epi32(r, r));
    _mm_storeu_si128(out.as_mut_ptr() as *mut __m128i, _mm256_castsi256_si128(packed));
}

/// u8 gray: the 2-byte pairs of taps of 8 pixels, split into lanes.
#[inline(always)]
unsafe fn bilinear8_u8_gray(src: &ImageView<u8>, taps: &ChunkTaps, k: usize, out: &mut [MaybeUninit<u8>]) {
    let stride = src.row_stride();
    let (fx, fy) = taps.fractions(k);
    let data = src.data().as_ptr();
    let (t, b) = (pairs_u8(data, taps, k, 0), pairs_u8(data, taps, k, stride));
    let lo = _mm_set1_epi16(0xff);
    // Little-endian: the low byte of each pair is the left tap.
    let p00 = u16_ps(_mm_and_si128(t, lo));
    let p01 = u16_ps(_mm_srli_epi16::<8>(t));
    let p10 = u16_ps(_mm_and_si128(b, lo));
    let p11 = u16_ps(_mm_srli_epi16::<8>(b));
    let r = lerp2_rounded(p00, p01, p10, p11, fx, fy);
    let b16 = _mm256_packus_epi32(r, r);
    let b8 = _mm256_packus_epi16(b16, b16);
    let lo4 = _mm256_cvtsi256_si32(b8);
    let hi4 = _mm_cvtsi128_si32(_mm256_extracti128_si256::<1>(b8));
    write_slice(&mut out[..4], &lo4.to_le_bytes());
    write_slice(&mut out[4..8], &hi4.to_le_bytes());
}

/// The byte pairs at `data + offset(k + m) + below`, m < 8, as eight 16-bit lanes.
#[inline(always)]
unsafe fn pairs_u8(data: *const u8, t: &ChunkTaps, k: usize, below: usize) -> __m128i {
    let p = |m: usize| (data.add(t.offset(k + m) + below) as *const i16).read_unaligned();
    _mm_setr_epi16(p(0), p(1), p(2), p(3), p(4), p(5), p(6), p(7))
}

#[inline(always)]
unsafe fn u16_ps(v: __m128i) -> __m256 {
    _mm256_cvtepi32_ps(_mm256_cvtepu16_epi32(v))
}

/// The (left, right) tap pairs of pixels k and k + 1 at `data + offset + below` (in f32 elements).
#[inline(always)]
unsafe fn quad(data: *const f32, t: &ChunkTaps, k: usize, below: usize) -> __m128 {
    let at = |k: usize| data.add(t.offset(k) + below) as *const f64;
    _mm_castpd_ps(_mm_loadh_pd(_mm_load_sd(at(k)), at(k + 1)))
}

/// Lefts and rights of the tap pairs of pixels k .. k + 8: [l0 r0 l1 r1 | l2 r2 l3 r3] and
/// [l4 r4 l5 r5 | l6 r6 l7 r7] shuffle to lane order 0 1 4 5 | 2 3 6 7, restored by the permute.
#[inline(always)]
unsafe fn split_pairs(data: *const f32, t: &ChunkTaps, k: usize, below: usize) -> (__m256, __m256) {
    let a = _mm256_set_m128(quad(data, t, k + 2, below), quad(data, t, k, below));
    let c = _mm256_set_m128(quad(data, t, k + 6, below), quad(data, t, k + 4, below));
    let l = _mm256_shuffle_ps::<0b10_00_10_00>(a, c);
    let r = _mm256_shuffle_ps::<0b11_01_11_01>(a, c);
    let order = _mm256_setr_epi32(0, 1, 4, 5, 2, 3, 6, 7);
    (_mm256_permutevar8x32_ps(l, order), _mm256_permutevar8x32_ps(r, order))
}

/// The bound on y for `bilinear8_f32_gray` (h - 1: any interior point), None where offsets
/// would overflow i32.
pub(crate) fn f32_y_limit(src: &ImageView<f32>) -> Option<f64> {
    small(src.data().len() * 4).then(|| src.height() as f64 - 1.0)
}

/// f32 gray: the (left, right) tap pairs of 8 pixels loaded as 64-bit values, de-interleaved.
/// Precondition: `f32_y_limit(src)` is Some (and the module's).
#[inline(always)]
pub(crate) unsafe fn bilinear8_f32_gray(src: &ImageView<f32>, t: &ChunkTaps, k: usize, out: &mut [MaybeUninit<f32>]) {
    let stride = src.row_stride();
    let (fx, fy) = t.fractions(k);
    let data = src.data().as_ptr();
    let (p00, p01) = split_pairs(data, t, k, 0);
    let (p10, p11) = split_pairs(data, t, k, stride);
    _mm256_storeu_ps(out.as_mut_ptr() as *mut f32, lerp2(p00, p01, p10, p11, fx, fy));
}

impl ChunkTaps {
    /// # Safety
    /// `k < CHUNK_MAX` (unchecked: the kernels' indices are k .. k + 8 of a chunk).
    #[inline(always)]
    unsafe fn offset(&self, k: usize) -> usize {
        debug_assert!(k < CHUNK_MAX);
        *self.off.get_unchecked(k) as u32 as usize
    }

    /// The fractions of points k .. k + 8 as vectors.
    #[inline(always)]
    unsafe fn fractions(&self, k: usize) -> (__m256, __m256) {
        (_mm256_loadu_ps(self.fx.as_ptr().add(k)), _mm256_loadu_ps(self.fy.as_ptr().add(k)))
    }
}

#[cfg(test)]
mod tests {
    use super::super::interp::{ChunkTaps, TapSpec};
    use crate::image::{as_uninit_mut, Image, Pixel};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The scalar path's bilinear (same operations, in f32).
    fn scalar<T: Pixel>(img: &Image<T>, x: f64, y: f64, c: usize) -> T {
        let (ix, iy) = (x as usize, y as usize);
        let (fx, fy) = ((x - ix as f64) as f32, (y - iy as f64) as f32);
        let p = |i: usize, j: usize| img.pixel(i, j)[c].to_f32();
        let top = fx.mul_add(p(ix + 1, iy) - p(ix, iy), p(ix, iy));
        let bot = fx.mul_add(p(ix + 1, iy + 1) - p(ix, iy + 1), p(ix, iy + 1));
        T::from_f32(fy.mul_add(bot - top, top))
    }

    fn check<T: Pixel, const C: usize>(img: &Image<T>, seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (w, h) = (img.width() as f64, img.height() as f64);
        for _ in 0..200 {
            let xs: Vec<f64> = (0..8).map(|_| rng.random_range(0.0..w - 1.0)).collect();
            // The kernels' bound: C = 3 over-reads 2 bytes, so row y + 2 must exist.
            let ylim = if C == 3 { h - 2.0 } else { h - 1.0 };
            assert_eq!(T::bilinear8_avx2_y_limit::<C>(&img.view()), Some(ylim));
            let ys: Vec<f64> = (0..8).map(|_| rng.random_range(0.0..ylim)).collect();
            let mut out = vec![T::default(); 8 * C];
            let mut taps = ChunkTaps::new();
            // SAFETY: AVX2 checked; the points are interior and below the kernel's bound, their
            // taps written for this image; the kernel writes initialised samples only.
            unsafe {
                super::taps_all(&xs, &ys, TapSpec::new(&img.view(), C), &mut taps);
                T::bilinear8_avx2::<C>(&img.view(), &taps, 0, as_uninit_mut(&mut out));
            }
            for k in 0..8 {
                for c in 0..C {
                    assert_eq!(out[k * C + c], scalar(img, xs[k], ys[k], c));
                }
            }
        }
    }

    #[test]
    fn kernels_equal_the_scalar_path() {
        if !(std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")) {
            return; // nothing to compare on this CPU: the baseline path is the only one
        }
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut u8img = |c: usize| Image::from_vec((0..37 * 23 * c).map(|_| rng.random::<u8>()).collect(), 37, 23, c).unwrap();
        check::<u8, 1>(&u8img(1), 2);
        check::<u8, 3>(&u8img(3), 3);
        check::<u8, 4>(&u8img(4), 4);
        let mut rng16 = ChaCha8Rng::seed_from_u64(8);
        let mut u16img = |c: usize| Image::from_vec((0..37 * 23 * c).map(|_| rng16.random::<u16>()).collect(), 37, 23, c).unwrap();
        check::<u16, 1>(&u16img(1), 9);
        check::<u16, 3>(&u16img(3), 6);
        check::<u16, 4>(&u16img(4), 7);
        let f = Image::from_vec((0..37 * 23).map(|i| (i as f32 * 0.37).sin()).collect(), 37, 23, 1).unwrap();
        check::<f32, 1>(&f, 5);
        // No kernel for these: the engine falls back to the scalar path.
        assert_eq!(u8::bilinear8_avx2_y_limit::<2>(&u8img(2).view()), None);
        assert_eq!(f32::bilinear8_avx2_y_limit::<3>(&f.view()), None);
    }
}
