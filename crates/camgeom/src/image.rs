//! Images of the crate: row-major, interleaved channels, a row stride in elements; the sample
//! types (`Pixel`) every image operation (warps, features, boards, mosaics, rendering) reads.

use crate::memory::reuse::{self, Recycled};
use crate::warp::interp::ChunkTaps;
use crate::{Error, Result};
use std::mem::MaybeUninit;

/// A sample type the warp engine reads and writes: `u8`, `u16` or `f32`.
///
/// Interpolation blends in `f32`; integer outputs are rounded to nearest (ties up) and saturated.
pub trait Pixel: Recycled + Copy + Send + Sync + Default + PartialEq + std::fmt::Debug + 'static {
    /// The largest value, for saturation (`f32::INFINITY` for floats).
    const MAX: f32;
    fn to_f32(self) -> f32;
    /// Round to nearest and saturate to the type's range (identity for `f32`).
    fn from_f32(v: f32) -> Self;
    /// Whether `v` is representable exactly (used to validate border values).
    fn fits(v: f64) -> bool;

    /// Where the warp engine's AVX2 bilinear kernel for 8 interior pixels of this type with `C`
    /// channels exists for `src`: the exclusive bound on the source y of the points it may be
    /// given; `None` = no kernel (the scalar path runs).
    #[doc(hidden)]
    #[cfg(target_arch = "x86_64")]
    fn bilinear8_avx2_y_limit<const C: usize>(_src: &ImageView<Self>) -> Option<f64> {
        None
    }

    /// The kernel itself (points k .. k + 8 of `taps` into `out[..8 * C]`).
    ///
    /// # Safety
    /// AVX2 must be available, `bilinear8_avx2_y_limit::<C>(src)` must be `Some(l)`, every point
    /// must satisfy `0 <= x < w - 1`, `0 <= y < l`, and the preconditions of `warp::avx2` hold.
    #[doc(hidden)]
    #[cfg(target_arch = "x86_64")]
    unsafe fn bilinear8_avx2<const C: usize>(_src: &ImageView<Self>, _taps: &ChunkTaps, _k: usize, _out: &mut [MaybeUninit<Self>]) {
        unreachable!("no AVX2 kernel: bilinear8_avx2_y_limit is None")
    }
}

impl Pixel for u8 {
    const MAX: f32 = 255.0;
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self as f32
    }
    #[inline(always)]
    fn from_f32(v: f32) -> Self {
        // `as` saturates (and maps NaN to 0); adding 0.5 then truncating rounds ties up, which is
        // a single instruction sequence the compiler vectorises, unlike `f32::round`.
        (v + 0.5) as u8
    }
    fn fits(v: f64) -> bool {
        (0.0..=255.0).contains(&v)
    }
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn bilinear8_avx2_y_limit<const C: usize>(src: &ImageView<Self>) -> Option<f64> {
        crate::warp::avx2::u8_y_limit::<C>(src)
    }
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn bilinear8_avx2<const C: usize>(src: &ImageView<Self>, taps: &ChunkTaps, k: usize, out: &mut [MaybeUninit<Self>]) {
        crate::warp::avx2::bilinear8_u8::<C>(src, taps, k, out)
    }
}

impl Pixel for u16 {
    const MAX: f32 = 65535.0;
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self as f32
    }
    #[inline(always)]
    fn from_f32(v: f32) -> Self {
        (v + 0.5) as u16
    }
    fn fits(v: f64) -> bool {
        (0.0..=65535.0).contains(&v)
    }
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn bilinear8_avx2_y_limit<const C: usize>(src: &ImageView<Self>) -> Option<f64> {
        crate::warp::avx2::u16_y_limit::<C>(src)
    }
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn bilinear8_avx2<const C: usize>(src: &ImageView<Self>, taps: &ChunkTaps, k: usize, out: &mut [MaybeUninit<Self>]) {
        crate::warp::avx2::bilinear8_u16::<C>(src, taps, k, out)
    }
}

impl Pixel for f32 {
    const MAX: f32 = f32::INFINITY;
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self
    }
    #[inline(always)]
    fn from_f32(v: f32) -> Self {
        v
    }
    fn fits(v: f64) -> bool {
        v.is_finite()
    }
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn bilinear8_avx2_y_limit<const C: usize>(src: &ImageView<Self>) -> Option<f64> {
        if C == 1 {
            crate::warp::avx2::f32_y_limit(src)
        } else {
            None
        }
    }
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn bilinear8_avx2<const C: usize>(src: &ImageView<Self>, taps: &ChunkTaps, k: usize, out: &mut [MaybeUninit<Self>]) {
        crate::warp::avx2::bilinear8_f32_gray(src, taps, k, out)
    }
}

/// A read-only image: `height` rows of `width` pixels of `channels` interleaved samples, row `r`
/// starting at element `r * row_stride`. Pixel (x, y) has its centre at coordinates (x, y).
#[derive(Debug, Clone, Copy)]
pub struct ImageView<'a, T> {
    data: &'a [T],
    width: usize,
    height: usize,
    channels: usize,
    row_stride: usize,
}

/// `s` seen as possibly uninitialised memory, to be written by code that also writes
/// uninitialised buffers.
///
/// # Safety
/// Only initialised values may be written through the result (it must stay initialised).
pub(crate) unsafe fn as_uninit_mut<T>(s: &mut [T]) -> &mut [MaybeUninit<T>] {
    // SAFETY: MaybeUninit<T> has the layout of T; the caller keeps the contents initialised.
    unsafe { &mut *(s as *mut [T] as *mut [MaybeUninit<T>]) }
}

/// A vector of `n` elements that `write` produces from uninitialised memory, with its result.
/// The memory is a recycled output buffer where one of about the size is kept
/// ([`crate::memory::reuse`]: fresh memory costs a page fault per 4 kB), else fresh.
///
/// # Safety
/// `write` must write every element when it returns `Ok` (on `Err` the vector is dropped empty).
pub(crate) unsafe fn vec_from_writer<T: Recycled, R>(
    n: usize,
    write: impl FnOnce(&mut [MaybeUninit<T>]) -> Result<R>,
) -> Result<(Vec<T>, R)> {
    let mut v = match reuse::take_output(n) {
        Some(v) => v,
        None => crate::memory::try_vec("size", &|| format!("an output of {n} values"), n)?,
    };
    let r = write(&mut v.spare_capacity_mut()[..n])?;
    // SAFETY: the caller's `write` wrote all n elements.
    unsafe { v.set_len(n) };
    Ok((v, r))
}

/// Copy `src` into the start of `dst` (`<[MaybeUninit<T>]>::write_copy_of_slice`, which is
/// newer than the crate's minimum Rust).
#[inline(always)]
pub(crate) fn write_slice<T: Copy>(dst: &mut [MaybeUninit<T>], src: &[T]) {
    assert_eq!(dst.len(), src.len());
    for (d, &v) in dst.iter_mut().zip(src) {
        d.write(v);
    }
}

fn check_dims(arg: &str, width: usize, height: usize, channels: usize) -> Result<()> {
    if width == 0 || height == 0 {
        return Err(Error::invalid(arg, format!("expected a non-empty image, got {width}x{height}")));
    }
    if !(1..=4).contains(&channels) {
        return Err(Error::invalid(arg, format!("expected 1 to 4 channels, got {channels}")));
    }
    if width.checked_mul(height).and_then(|n| n.checked_mul(channels)).is_none_or(|n| n > isize::MAX as usize / 8) {
        return Err(Error::invalid(arg, format!("image of {width}x{height}x{channels} is too large")));
    }
    Ok(())
}

impl<'a, T: Pixel> ImageView<'a, T> {
    /// A view of a tightly packed buffer (`row_stride = width * channels`).
    pub fn new(data: &'a [T], width: usize, height: usize, channels: usize) -> Result<Self> {
        Self::with_stride(data, width, height, channels, width * channels)
    }

    /// A view whose rows are `row_stride` elements apart (`row_stride >= width * channels`).
    pub fn with_stride(data: &'a [T], width: usize, height: usize, channels: usize, row_stride: usize) -> Result<Self> {
        check_dims("image", width, height, channels)?;
        if row_stride < width * channels {
            return Err(Error::invalid(
                "image",
                format!("expected a row stride of at least {} elements, got {row_stride}", width * channels),
            ));
        }
        let needed = (height - 1) * row_stride + width * channels;
        if data.len() < needed {
            return Err(Error::invalid(
                "image",
                format!("expected at least {needed} elements for {width}x{height}x{channels}, got {}", data.len()),
            ));
        }
        Ok(ImageView { data, width, height, channels, row_stride })
    }

    pub fn width(&self) -> usize {
        self.width
    }
    pub fn height(&self) -> usize {
        self.height
    }
    pub fn channels(&self) -> usize {
        self.channels
    }
    pub fn row_stride(&self) -> usize {
        self.row_stride
    }
    pub fn data(&self) -> &'a [T] {
        self.data
    }
    /// The samples of row `y` (`width * channels` of them).
    pub fn row(&self, y: usize) -> &'a [T] {
        &self.data[y * self.row_stride..y * self.row_stride + self.width * self.channels]
    }
}

/// An owned, tightly packed image (`row_stride = width * channels`).
#[derive(Debug, Clone, PartialEq)]
pub struct Image<T> {
    data: Vec<T>,
    width: usize,
    height: usize,
    channels: usize,
}

impl<T: Pixel> Image<T> {
    /// An image filled with `T::default()` (zero).
    pub fn new(width: usize, height: usize, channels: usize) -> Result<Self> {
        check_dims("size", width, height, channels)?;
        let what = || format!("a {width} x {height} x {channels} image of {}-byte samples", std::mem::size_of::<T>());
        let data = crate::memory::try_filled("size", &what, width * height * channels, T::default())?;
        Ok(Image { data, width, height, channels })
    }

    /// A new image whose samples `write` produces, returning its result too. With `zeroed` the
    /// samples start at zero; without, uninitialised (zeroing a large image is a tenth of the
    /// time of a fast warp into it).
    ///
    /// # Safety
    /// Without `zeroed`, `write` must write every sample when it returns `Ok`.
    pub(crate) unsafe fn from_writer<R>(
        width: usize,
        height: usize,
        channels: usize,
        zeroed: bool,
        write: impl FnOnce(&mut [MaybeUninit<T>]) -> Result<R>,
    ) -> Result<(Self, R)> {
        check_dims("size", width, height, channels)?;
        let n = width * height * channels;
        if zeroed {
            let mut img = Image::new(width, height, channels)?;
            // SAFETY: only initialised values are written through the slice (MaybeUninit<T>
            // has T's layout).
            let r = write(unsafe { as_uninit_mut(&mut img.data) })?;
            return Ok((img, r));
        }
        // SAFETY: the caller's `write` writes all n samples.
        let (data, r) = unsafe { vec_from_writer(n, write)? };
        Ok((Image { data, width, height, channels }, r))
    }

    /// Take ownership of a packed buffer of `width * height * channels` samples.
    pub fn from_vec(data: Vec<T>, width: usize, height: usize, channels: usize) -> Result<Self> {
        check_dims("image", width, height, channels)?;
        if data.len() != width * height * channels {
            return Err(Error::invalid(
                "image",
                format!("expected {} elements for {width}x{height}x{channels}, got {}", width * height * channels, data.len()),
            ));
        }
        Ok(Image { data, width, height, channels })
    }

    pub fn width(&self) -> usize {
        self.width
    }
    pub fn height(&self) -> usize {
        self.height
    }
    pub fn channels(&self) -> usize {
        self.channels
    }
    pub fn data(&self) -> &[T] {
        &self.data
    }
    pub fn data_mut(&mut self) -> &mut [T] {
        &mut self.data
    }
    pub fn into_vec(self) -> Vec<T> {
        self.data
    }
    pub fn view(&self) -> ImageView<'_, T> {
        ImageView {
            data: &self.data,
            width: self.width,
            height: self.height,
            channels: self.channels,
            row_stride: self.width * self.channels,
        }
    }
    /// The samples of pixel (x, y).
    pub fn pixel(&self, x: usize, y: usize) -> &[T] {
        let i = (y * self.width + x) * self.channels;
        &self.data[i..i + self.channels]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_check_their_buffers() {
        let buf = vec![0u8; 10];
        assert!(ImageView::new(&buf, 2, 2, 2).is_ok());
        assert!(ImageView::new(&buf, 3, 2, 2).is_err());
        assert!(ImageView::new(&buf, 0, 2, 1).is_err());
        assert!(ImageView::new(&buf, 1, 1, 5).is_err());
        assert!(ImageView::with_stride(&buf, 2, 2, 1, 1).is_err());
        let v = ImageView::with_stride(&buf, 2, 2, 1, 8).unwrap();
        assert_eq!(v.row(1).len(), 2);
    }

    #[test]
    fn integer_conversion_rounds_and_saturates() {
        assert_eq!(u8::from_f32(-3.0), 0);
        assert_eq!(u8::from_f32(254.5), 255);
        assert_eq!(u8::from_f32(300.0), 255);
        assert_eq!(u8::from_f32(1.49), 1);
        assert_eq!(u8::from_f32(f32::NAN), 0);
        assert_eq!(u16::from_f32(70000.0), 65535);
        assert_eq!(u16::from_f32(2.5), 3);
    }
}
