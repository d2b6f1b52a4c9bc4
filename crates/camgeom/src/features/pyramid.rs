//! The Gaussian scale space and its differences (Lowe 2004, section 3).
//!
//! Octave `o` holds images at `2^o` input pixels per sample (octave -1 is the input upsampled
//! twice); each octave has `layers + 3` Gaussian images of scale `sigma0 2^(i / layers)` (octave
//! units), each blurred from the previous one by the increment, and `layers + 2` differences.
//! Sample (x, y) of octave `o` is the input point `(x 2^o, y 2^o)`: the upsampling puts input
//! pixel i at sample 2i (and the midpoint of i and i + 1 at 2i + 1), the decimation keeps every
//! second sample from the first, so (0, 0) stays the centre of the top-left pixel throughout.

use super::blur::{gaussian_blur, gaussian_blur_and_difference};
use super::plane::Plane;
use crate::simd::Isa;
use rayon::prelude::*;

/// The blur an input image is assumed to have already (Lowe's 0.5 px: the camera's pixels).
const ASSUMED_BLUR: f64 = 0.5;

pub(crate) struct Octave {
    /// Log2 of input pixels per sample (-1 for the upsampled octave).
    pub index: i32,
    pub gauss: Vec<Plane>,
    pub dog: Vec<Plane>,
}

/// `p` upsampled twice by linear interpolation: sample 2i is pixel i, 2i + 1 the midpoint of
/// pixels i and i + 1 (the last row and column repeat the edge).
pub(crate) fn upsample2(p: &Plane) -> Plane {
    let (w, h) = (p.w, p.h);
    let (w2, h2) = (2 * w, 2 * h);
    let mut out = Plane::scratch(w2, h2);
    // Every output row pair (2y, 2y + 1) comes from input rows y and y + 1.
    out.data.par_chunks_mut(2 * w2).enumerate().for_each(|(y, pair)| {
        let a = p.row(y);
        let b = p.row((y + 1).min(h - 1));
        let (even, odd) = pair.split_at_mut(w2);
        for x in 0..w {
            let x1 = (x + 1).min(w - 1);
            even[2 * x] = a[x];
            even[2 * x + 1] = 0.5 * (a[x] + a[x1]);
            odd[2 * x] = 0.5 * (a[x] + b[x]);
            odd[2 * x + 1] = 0.25 * ((a[x] + a[x1]) + (b[x] + b[x1]));
        }
    });
    out
}

/// Every second sample of every second row, from the first.
fn decimate(p: &Plane) -> Plane {
    let (w, h) = (p.w.div_ceil(2), p.h.div_ceil(2));
    let mut out = Plane::scratch(w, h);
    for y in 0..h {
        let src = p.row(2 * y);
        for (x, o) in out.data[y * w..(y + 1) * w].iter_mut().enumerate() {
            *o = src[2 * x];
        }
    }
    out
}

/// The scale space of `base` (the input luma): octaves from -1 (when `upsample`) or 0 while the
/// smaller side keeps at least `min_size` samples.
pub(crate) fn build(base: &Plane, layers: usize, sigma0: f64, upsample: bool, min_size: usize, isa: Isa) -> Vec<Octave> {
    let (first, assumed) = if upsample { (upsample2(base), 2.0 * ASSUMED_BLUR) } else { (base.clone(), ASSUMED_BLUR) };
    let first_index = if upsample { -1 } else { 0 };
    let start = gaussian_blur(&first, (sigma0 * sigma0 - assumed * assumed).max(0.01).sqrt(), isa);
    // Increments: level i has scale sigma0 2^(i/layers); blurring level i-1 by sqrt(s_i^2 -
    // s_{i-1}^2) gives it.
    let k = 2f64.powf(1.0 / layers as f64);
    let inc: Vec<f64> = (1..layers + 3)
        .map(|i| {
            let prev = sigma0 * k.powi(i as i32 - 1);
            let cur = prev * k;
            (cur * cur - prev * prev).sqrt()
        })
        .collect();
    let mut octaves = Vec::new();
    let mut base_img = start;
    let mut index = first_index;
    while base_img.w.min(base_img.h) >= min_size {
        let mut gauss = Vec::with_capacity(layers + 3);
        let mut dog = Vec::with_capacity(layers + 2);
        gauss.push(base_img);
        for s in &inc {
            let (next, d) = gaussian_blur_and_difference(gauss.last().expect("non-empty"), *s, isa);
            gauss.push(next);
            dog.push(d);
        }
        // Level `layers` has twice the base scale: decimated, it is the next octave's base.
        base_img = decimate(&gauss[layers]);
        octaves.push(Octave { index, gauss, dog });
        index += 1;
    }
    octaves
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn upsampling_keeps_pixel_centres() {
        let p = Plane { w: 3, h: 2, data: vec![0.0, 1.0, 4.0, 2.0, 3.0, 6.0] };
        let u = upsample2(&p);
        assert_eq!((u.w, u.h), (6, 4));
        // Sample (2x, 2y) is pixel (x, y); (2x + 1, 2y) is the midpoint of x and x + 1.
        assert_eq!(u.at(2, 0), 1.0);
        assert_eq!(u.at(3, 0), 2.5);
        assert_eq!(u.at(2, 1), 2.0);
        assert_eq!(u.at(3, 1), 0.25 * (1.0 + 4.0 + 3.0 + 6.0));
        assert_eq!(u.at(5, 3), 6.0);
        let d = decimate(&u);
        assert_eq!(d, p);
    }
}
