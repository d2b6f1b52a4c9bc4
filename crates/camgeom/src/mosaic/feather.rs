//! Feather weights: the exact Euclidean distance from each pixel of a footprint to the nearest
//! pixel outside it (Felzenszwalb & Huttenlocher's separable lower-envelope transform, linear in
//! the number of pixels).

use rayon::prelude::*;

/// Euclidean distance, in pixels, from each pixel of `mask` (row-major, `width` x `height`) to the
/// nearest pixel that is not in the mask; pixels beyond the rectangle count as outside. Pixels
/// outside the mask get 0, the pixels along the footprint's edge 1, and the distance grows by one
/// per pixel inwards: feather weights that fall to zero at the edge.
///
/// Distances are measured between pixel centres ((0, 0) = centre of the top-left pixel).
///
/// # Panics
/// If `mask.len() != width * height` (an internal invariant of the callers).
pub fn distance_to_outside(mask: &[bool], width: usize, height: usize) -> Vec<f32> {
    assert_eq!(mask.len(), width * height, "mask size");
    if width == 0 || height == 0 {
        return Vec::new();
    }
    // Pass 1, along columns: distance to the nearest outside pixel in the same column, the rows
    // -1 and `height` being outside. Two sweeps over rows keep the memory access row-major.
    let far = (height + 1) as u32;
    let mut col = vec![0u32; width * height];
    for y in 0..height {
        for x in 0..width {
            let i = y * width + x;
            col[i] = if !mask[i] {
                0
            } else if y == 0 {
                1
            } else {
                (col[i - width] + 1).min(far)
            };
        }
    }
    for y in (0..height).rev() {
        for x in 0..width {
            let i = y * width + x;
            let below = if y + 1 == height { 1 } else { col[i + width] + 1 };
            if below < col[i] {
                col[i] = below;
            }
        }
    }
    // Pass 2, along rows: lower envelope of the parabolas (x - q)^2 + col(q)^2.
    let mut out = vec![0f32; width * height];
    out.par_chunks_mut(width).zip(col.par_chunks(width)).for_each(|(row_out, row_col)| {
        let f: Vec<f64> = row_col.iter().map(|&d| (d as f64) * (d as f64)).collect();
        lower_envelope_row(&f, row_out);
    });
    out
}

/// One row of the 1-D squared-distance transform with outside sites at -1 and `f.len()`
/// (value 0 there), writing the square root of the result.
fn lower_envelope_row(f: &[f64], out: &mut [f32]) {
    let n = f.len();
    // Sites are positions -1..=n with values g; the two ends are the virtual outside pixels.
    let g = |q: isize| -> f64 {
        if q < 0 || q as usize >= n {
            0.0
        } else {
            f[q as usize]
        }
    };
    let mut v: Vec<isize> = Vec::with_capacity(n + 2); // parabola sites of the envelope
    let mut z: Vec<f64> = Vec::with_capacity(n + 3); // boundaries between them
    v.push(-1);
    z.push(f64::NEG_INFINITY);
    z.push(f64::INFINITY);
    for q in 0..=(n as isize) {
        let gq = g(q) + (q * q) as f64;
        loop {
            let p = *v.last().expect("the envelope is never empty");
            let s = (gq - (g(p) + (p * p) as f64)) / (2 * (q - p)) as f64;
            if s <= z[v.len() - 1] && v.len() > 1 {
                v.pop();
                z.pop();
            } else {
                v.push(q);
                *z.last_mut().expect("non-empty") = s;
                z.push(f64::INFINITY);
                break;
            }
        }
    }
    let mut k = 0;
    for (x, o) in out.iter_mut().enumerate() {
        let xf = x as f64;
        while z[k + 1] < xf {
            k += 1;
        }
        let p = v[k];
        let d = (x as isize - p) as f64;
        *o = (d * d + g(p)).sqrt() as f32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn brute(mask: &[bool], w: usize, h: usize) -> Vec<f32> {
        let mut out = vec![0f32; w * h];
        for y in 0..h as isize {
            for x in 0..w as isize {
                if !mask[y as usize * w + x as usize] {
                    continue;
                }
                let mut best = f64::INFINITY;
                for yy in -1..=h as isize {
                    for xx in -1..=w as isize {
                        let inside = xx >= 0 && yy >= 0 && xx < w as isize && yy < h as isize;
                        if inside && mask[yy as usize * w + xx as usize] {
                            continue;
                        }
                        let d = (((x - xx) * (x - xx) + (y - yy) * (y - yy)) as f64).sqrt();
                        best = best.min(d);
                    }
                }
                out[y as usize * w + x as usize] = best as f32;
            }
        }
        out
    }

    #[test]
    fn full_rectangle_ramps_from_one_at_the_edge() {
        let (w, h) = (7, 5);
        let d = distance_to_outside(&vec![true; w * h], w, h);
        assert_eq!(d[0], 1.0);
        assert_eq!(d[2 * w + 3], 3.0); // the centre: 3 from every side
        assert_eq!(d[w + 1], 2.0);
    }

    #[test]
    fn outside_pixels_are_zero() {
        let mask = [true, false, true, true];
        let d = distance_to_outside(&mask, 4, 1);
        assert_eq!(d, vec![1.0, 0.0, 1.0, 1.0]);
    }

    proptest! {
        #[test]
        fn matches_brute_force(w in 1usize..9, h in 1usize..9, seed in any::<u64>()) {
            let mask: Vec<bool> = (0..w * h).map(|i| (seed >> (i % 64)) & 1 == 1 || i % 3 == 0).collect();
            let fast = distance_to_outside(&mask, w, h);
            let slow = brute(&mask, w, h);
            for (a, b) in fast.iter().zip(&slow) {
                // f32 of the square root of an integer: within one rounding step
                prop_assert!((a - b).abs() <= 1e-6 * b.max(1.0), "{a} vs {b}");
            }
        }
    }
}
