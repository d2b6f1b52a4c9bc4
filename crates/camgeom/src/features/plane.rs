//! A single-channel `f32` image (intensities in [0, 1]), the working type of the detector, and
//! the conversion of the caller's images to it.

use super::scratch;
use crate::image::{ImageView, Pixel};
use rayon::prelude::*;

/// Row-major `w x h` samples; pixel (x, y) has its centre at coordinates (x, y).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Plane {
    pub w: usize,
    pub h: usize,
    pub data: Vec<f32>,
}

impl Plane {
    #[cfg(test)]
    pub fn zeros(w: usize, h: usize) -> Plane {
        Plane { w, h, data: vec![0.0; w * h] }
    }
    /// A plane of unspecified samples (from [`scratch`]), for outputs that write every one.
    pub fn scratch(w: usize, h: usize) -> Plane {
        Plane { w, h, data: scratch::take(w * h) }
    }
    #[inline(always)]
    pub fn row(&self, y: usize) -> &[f32] {
        &self.data[y * self.w..(y + 1) * self.w]
    }
    #[inline(always)]
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.w + x]
    }
}

impl Drop for Plane {
    fn drop(&mut self) {
        scratch::give(std::mem::take(&mut self.data));
    }
}

/// Rows per parallel task of the per-pixel passes.
pub(crate) const ROWS_PER_TASK: usize = 8;

/// The luma of `image` in [0, 1]: one channel as is; two (gray + alpha): the gray; three or four
/// (RGB, RGBA; alpha ignored): `0.299 R + 0.587 G + 0.114 B` (ITU-R BT.601, the weights of
/// OpenCV's `COLOR_RGB2GRAY` and Pillow's `convert("L")`). Integer samples are divided by their
/// largest value (255, 65535); `f32` samples are taken as given (expected in [0, 1]).
pub(crate) fn luma<T: Pixel>(image: &ImageView<T>) -> Plane {
    let (w, h, c) = (image.width(), image.height(), image.channels());
    let scale = if T::MAX.is_finite() { 1.0 / T::MAX } else { 1.0 };
    let mut out = Plane::scratch(w, h);
    out.data.par_chunks_mut(w * ROWS_PER_TASK).enumerate().for_each(|(t, rows)| {
        for (k, o) in rows.chunks_mut(w).enumerate() {
            let src = image.row(t * ROWS_PER_TASK + k);
            if c <= 2 {
                for (o, px) in o.iter_mut().zip(src.chunks_exact(c)) {
                    *o = px[0].to_f32() * scale;
                }
            } else {
                for (o, px) in o.iter_mut().zip(src.chunks_exact(c)) {
                    let y = 0.299 * px[0].to_f32() + 0.587 * px[1].to_f32() + 0.114 * px[2].to_f32();
                    *o = y * scale;
                }
            }
        }
    });
    out
}
