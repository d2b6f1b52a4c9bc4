//! Multi-band blending (Burt & Adelson 1983, as used by Brown & Lowe 2007): each layer is split
//! into Laplacian bands, each band is blended with weights that are the seam masks blurred to the
//! band's scale, and the blended bands are summed back. Low frequencies cross the seam over a
//! wide region, fine detail over a narrow one.
//!
//! Why the result is exact where one image alone has weight: a coarse pixel influences a finer
//! pixel only if that finer pixel is in its blur support, and the blurred weights are positive
//! on the whole support. So every pixel with positive weight is rebuilt only from coarse pixels
//! with positive weight; with one layer the bands telescope back to that layer exactly. All
//! pyramids live on one grid (the canvas padded by [`pad`] and cut into blocks of 2^levels
//! pixels), with margins wide enough that their borders never reach a pixel with weight.

use super::layer::Layer;
use rayon::prelude::*;

/// The deepest pyramid accepted: the padding grows as 2^levels.
pub const MAX_LEVELS: usize = 7;

/// Padding, in canvas pixels, around the canvas and around each layer: twice the support of the
/// blurred weights (2 (2^levels - 1) pixels) rounded up to blocks of 2^levels.
fn pad(levels: usize) -> usize {
    4 << levels
}

/// An image plane: `w` x `h` pixels of `c` interleaved f32 channels.
#[derive(Debug, Clone)]
struct Plane {
    w: usize,
    h: usize,
    c: usize,
    data: Vec<f32>,
}

impl Plane {
    fn zeros(w: usize, h: usize, c: usize) -> Self {
        Plane { w, h, c, data: vec![0.0; w * h * c] }
    }
}

/// The Burt-Adelson kernel (a = 0.375).
const K5: [f32; 5] = [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];

fn clamp(i: isize, n: usize) -> usize {
    i.clamp(0, n as isize - 1) as usize
}

/// Blur with K5 and keep every other pixel (borders replicated).
fn down(p: &Plane) -> Plane {
    match p.c {
        1 => down_c::<1>(p),
        2 => down_c::<2>(p),
        3 => down_c::<3>(p),
        _ => down_c::<4>(p),
    }
}

fn down_c<const C: usize>(p: &Plane) -> Plane {
    let (w2, h2) = (p.w.div_ceil(2), p.h.div_ceil(2));
    let mut out = Plane::zeros(w2, h2, C);
    out.data.par_chunks_mut(w2 * C).enumerate().for_each(|(y2, orow)| {
        let mut tmp = vec![0f32; p.w * C];
        for (j, kj) in K5.iter().enumerate() {
            let sy = clamp(2 * y2 as isize + j as isize - 2, p.h);
            let srow = &p.data[sy * p.w * C..(sy + 1) * p.w * C];
            for (t, s) in tmp.iter_mut().zip(srow) {
                *t += kj * s;
            }
        }
        for x2 in 0..w2 {
            let o = &mut orow[x2 * C..(x2 + 1) * C];
            if x2 >= 1 && 2 * x2 + 2 < p.w {
                // Interior: the five taps are in the row, no clamping.
                let t = &tmp[(2 * x2 - 2) * C..(2 * x2 + 3) * C];
                for ch in 0..C {
                    o[ch] = K5[0] * t[ch] + K5[1] * t[C + ch] + K5[2] * t[2 * C + ch] + K5[3] * t[3 * C + ch] + K5[4] * t[4 * C + ch];
                }
            } else {
                for (i, ki) in K5.iter().enumerate() {
                    let sx = clamp(2 * x2 as isize + i as isize - 2, p.w);
                    for ch in 0..C {
                        o[ch] += ki * tmp[sx * C + ch];
                    }
                }
            }
        }
    });
    out
}

/// Taps of the expansion (2 * K5 on the zero-interleaved coarse plane) for fine index `i`:
/// coarse indices and weights.
fn up_taps(i: usize, n: usize) -> [(usize, f32); 3] {
    let m = (i / 2) as isize;
    if i % 2 == 0 {
        [(clamp(m - 1, n), 0.125), (clamp(m, n), 0.75), (clamp(m + 1, n), 0.125)]
    } else {
        [(clamp(m, n), 0.5), (clamp(m + 1, n), 0.5), (0, 0.0)]
    }
}

/// Expand a coarse plane to `w` x `h` (the inverse grid step of [`down`]).
fn up(p: &Plane, w: usize, h: usize) -> Plane {
    match p.c {
        1 => up_c::<1>(p, w, h),
        2 => up_c::<2>(p, w, h),
        3 => up_c::<3>(p, w, h),
        _ => up_c::<4>(p, w, h),
    }
}

fn up_c<const C: usize>(p: &Plane, w: usize, h: usize) -> Plane {
    let mut out = Plane::zeros(w, h, C);
    out.data.par_chunks_mut(w * C).enumerate().for_each(|(y, orow)| {
        let mut tmp = vec![0f32; p.w * C];
        for (sy, ky) in up_taps(y, p.h) {
            if ky == 0.0 {
                continue;
            }
            let srow = &p.data[sy * p.w * C..(sy + 1) * p.w * C];
            for (t, s) in tmp.iter_mut().zip(srow) {
                *t += ky * s;
            }
        }
        for x in 0..w {
            let o = &mut orow[x * C..(x + 1) * C];
            let m = x / 2;
            if m >= 1 && m + 1 < p.w {
                // Interior: coarse neighbours m - 1, m, m + 1 exist.
                let t = &tmp[(m - 1) * C..(m + 2) * C];
                for ch in 0..C {
                    o[ch] = if x % 2 == 0 {
                        0.125 * t[ch] + 0.75 * t[C + ch] + 0.125 * t[2 * C + ch]
                    } else {
                        0.5 * t[C + ch] + 0.5 * t[2 * C + ch]
                    };
                }
            } else {
                for (sx, kx) in up_taps(x, p.w) {
                    for ch in 0..C {
                        o[ch] += kx * tmp[sx * C + ch];
                    }
                }
            }
        }
    });
    out
}

/// One layer on the shared grid: its crop (block-aligned) and its planes at full resolution.
struct Crop {
    /// Top-left of the crop on the padded grid, in fine pixels (a multiple of 2^levels).
    gx: usize,
    gy: usize,
    colour: Plane,
    mask: Plane,
    weight: Plane,
}

fn crop_of(layer: &Layer, seam: &[f32], levels: usize, grid_w: usize, grid_h: usize) -> Crop {
    let (block, p) = (1usize << levels, pad(levels));
    // The layer's rectangle on the padded grid starts at x0 + p; widened by the padding p on
    // each side and aligned to blocks.
    let gx = layer.x0 / block * block;
    let gy = layer.y0 / block * block;
    let gx1 = ((layer.x0 + layer.width + 2 * p).div_ceil(block) * block).min(grid_w);
    let gy1 = ((layer.y0 + layer.height + 2 * p).div_ceil(block) * block).min(grid_h);
    let (w, h, c) = (gx1 - gx, gy1 - gy, layer.channels);
    let mut colour = Plane::zeros(w, h, c);
    let mut mask = Plane::zeros(w, h, 1);
    let mut weight = Plane::zeros(w, h, 1);
    // Layer pixel (x, y) sits at padded-grid (x0 + p + x, y0 + p + y).
    let (ox, oy) = (layer.x0 + p - gx, layer.y0 + p - gy);
    for y in 0..layer.height {
        for x in 0..layer.width {
            let li = y * layer.width + x;
            if !layer.mask[li] {
                continue;
            }
            let ci = (oy + y) * w + ox + x;
            colour.data[ci * c..(ci + 1) * c].copy_from_slice(&layer.values[li * c..(li + 1) * c]);
            mask.data[ci] = 1.0;
            weight.data[ci] = seam[li];
        }
    }
    Crop { gx, gy, colour, mask, weight }
}

/// Fill the pixels outside the footprint with a smooth continuation of the inside (push-pull on
/// the masked pyramid), so that the bands near a footprint's edge carry the image's own detail
/// and not the jump to black. Pixels inside keep their values exactly.
fn fill_outside(colour: &Plane, mask: &Plane, levels: usize) -> Plane {
    let mut g = vec![premultiply(colour, mask)];
    let mut m = vec![mask.clone()];
    for k in 0..levels {
        g.push(down(&g[k]));
        m.push(down(&m[k]));
    }
    let c = colour.c;
    let mean = {
        let (mut s, mut n) = (vec![0f64; c], 0f64);
        for (i, &mv) in mask.data.iter().enumerate() {
            if mv > 0.0 {
                n += 1.0;
                for ch in 0..c {
                    s[ch] += colour.data[i * c + ch] as f64;
                }
            }
        }
        s.iter().map(|v| (v / n.max(1.0)) as f32).collect::<Vec<f32>>()
    };
    let mut filled = {
        let (gk, mk) = (&g[levels], &m[levels]);
        let mut f = gk.clone();
        for (i, &mv) in mk.data.iter().enumerate() {
            for ch in 0..c {
                f.data[i * c + ch] = if mv > 1e-6 { gk.data[i * c + ch] / mv } else { mean[ch] };
            }
        }
        f
    };
    for k in (0..levels).rev() {
        let u = up(&filled, g[k].w, g[k].h);
        let mut f = g[k].clone();
        for (i, &mv) in m[k].data.iter().enumerate() {
            for ch in 0..c {
                f.data[i * c + ch] += (1.0 - mv.min(1.0)) * u.data[i * c + ch];
            }
        }
        filled = f;
    }
    filled
}

fn premultiply(colour: &Plane, mask: &Plane) -> Plane {
    let mut out = colour.clone();
    for (i, &mv) in mask.data.iter().enumerate() {
        for v in &mut out.data[i * colour.c..(i + 1) * colour.c] {
            *v *= mv;
        }
    }
    out
}

/// `acc += weight * band` and `wacc += weight` over the crop's place on one level of the grid.
fn accumulate(acc: &mut Plane, wacc: &mut Plane, band: &Plane, weight: &Plane, x0: usize, y0: usize) {
    let c = band.c;
    let aw = acc.w;
    acc.data
        .par_chunks_mut(aw * c)
        .zip(wacc.data.par_chunks_mut(aw))
        .skip(y0)
        .take(band.h)
        .enumerate()
        .for_each(|(y, (arow, wrow))| {
            for x in 0..band.w {
                let wv = weight.data[y * band.w + x];
                if wv == 0.0 {
                    continue;
                }
                wrow[x0 + x] += wv;
                for ch in 0..c {
                    arow[(x0 + x) * c + ch] += wv * band.data[(y * band.w + x) * c + ch];
                }
            }
        });
}

/// Blend `layers` over a `width` x `height` canvas with `levels` bands. `seams[i]` is layer i's
/// seam weight (1 where it is the chosen layer, over its rectangle). Returns colour values and
/// coverage (the union of the footprints). `step` is called once per layer done.
pub fn multiband(
    layers: &[Layer],
    seams: &[Vec<f32>],
    width: usize,
    height: usize,
    channels: usize,
    levels: usize,
    step: &(dyn Fn() + Sync),
) -> (Vec<f32>, Vec<bool>) {
    let (block, p) = (1usize << levels, pad(levels));
    let grid_w = (width + 2 * p).div_ceil(block) * block;
    let grid_h = (height + 2 * p).div_ceil(block) * block;
    let mut acc: Vec<Plane> = (0..=levels).map(|k| Plane::zeros(grid_w >> k, grid_h >> k, channels)).collect();
    let mut wacc: Vec<Plane> = (0..=levels).map(|k| Plane::zeros(grid_w >> k, grid_h >> k, 1)).collect();
    for (layer, seam) in layers.iter().zip(seams) {
        if layer.mask.is_empty() {
            step();
            continue;
        }
        let crop = crop_of(layer, seam, levels, grid_w, grid_h);
        let mut gauss = vec![fill_outside(&crop.colour, &crop.mask, levels)];
        let mut wpyr = vec![crop.weight.clone()];
        for k in 0..levels {
            gauss.push(down(&gauss[k]));
            wpyr.push(down(&wpyr[k]));
        }
        for k in 0..=levels {
            let band = if k == levels {
                gauss[k].clone()
            } else {
                let mut b = gauss[k].clone();
                let u = up(&gauss[k + 1], b.w, b.h);
                for (bv, uv) in b.data.iter_mut().zip(&u.data) {
                    *bv -= uv;
                }
                b
            };
            accumulate(&mut acc[k], &mut wacc[k], &band, &wpyr[k], crop.gx >> k, crop.gy >> k);
        }
        step();
    }
    // Normalise each band by its weights and sum the bands back, coarse to fine.
    let mut out = Plane::zeros(acc[levels].w, acc[levels].h, channels);
    for k in (0..=levels).rev() {
        let mut level = if k == levels { Plane::zeros(acc[k].w, acc[k].h, channels) } else { up(&out, acc[k].w, acc[k].h) };
        for (i, &wv) in wacc[k].data.iter().enumerate() {
            if wv > 0.0 {
                for ch in 0..channels {
                    level.data[i * channels + ch] += acc[k].data[i * channels + ch] / wv;
                }
            }
        }
        out = level;
    }
    let mut values = vec![0f32; width * height * channels];
    let mut covered = vec![false; width * height];
    for layer in layers {
        for y in layer.rows() {
            let (_, mask) = layer.row(y);
            for (k, &m) in mask.iter().enumerate() {
                covered[y * width + layer.x0 + k] |= m;
            }
        }
    }
    values.par_chunks_mut(width * channels).enumerate().for_each(|(y, row)| {
        let src = &out.data[((y + p) * out.w + p) * channels..((y + p) * out.w + p + width) * channels];
        row.copy_from_slice(src);
    });
    for (i, &cv) in covered.iter().enumerate() {
        if !cv {
            values[i * channels..(i + 1) * channels].fill(0.0);
        }
    }
    (values, covered)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layer(x0: usize, y0: usize, w: usize, h: usize, f: impl Fn(usize, usize) -> f32) -> Layer {
        let mut values = Vec::with_capacity(w * h);
        for y in 0..h {
            for x in 0..w {
                values.push(f(x0 + x, y0 + y));
            }
        }
        Layer { x0, y0, width: w, height: h, channels: 1, values, mask: vec![true; w * h] }
    }

    fn texture(x: usize, y: usize) -> f32 {
        ((x * 37 + y * 91) % 101) as f32 + (x as f32 * 0.3).sin() * 20.0
    }

    #[test]
    fn down_then_up_of_a_constant_is_the_constant() {
        let p = Plane { w: 8, h: 6, c: 2, data: vec![3.5; 96] };
        let u = up(&down(&p), 8, 6);
        assert!(u.data.iter().all(|&v| (v - 3.5).abs() < 1e-6));
    }

    #[test]
    fn one_layer_is_reproduced_exactly() {
        let l = layer(0, 0, 37, 23, texture);
        let seam = vec![1.0; 37 * 23];
        let (v, cov) = multiband(&[l.clone()], &[seam], 37, 23, 1, 4, &|| {});
        assert!(cov.iter().all(|&c| c));
        for (a, b) in v.iter().zip(&l.values) {
            // f32 bands summed over 5 levels: a few ulps of values up to ~120
            assert!((a - b).abs() < 1e-4, "{a} vs {b}");
        }
    }

    #[test]
    fn far_from_the_other_layer_the_input_is_kept() {
        let levels = 3;
        let a = layer(0, 0, 60, 20, texture);
        let b = layer(40, 0, 60, 20, |x, y| texture(x, y) * 0.5 + 30.0);
        // Seam in the middle of the overlap (columns 40..60).
        let seam_a: Vec<f32> = (0..60 * 20).map(|i| if i % 60 < 50 { 1.0 } else { 0.0 }).collect();
        let seam_b: Vec<f32> = (0..60 * 20).map(|i| if i % 60 >= 10 { 1.0 } else { 0.0 }).collect();
        let (v, _) = multiband(&[a.clone(), b.clone()], &[seam_a, seam_b], 100, 20, 1, levels, &|| {});
        // The weights spread r = 2 (2^levels - 1) = 14 pixels from the seam at column 50, and a
        // pixel is rebuilt from coarse pixels up to r away: exact beyond 2r = 28 pixels.
        for y in 0..20 {
            for x in 0..22 {
                let got = v[y * 100 + x];
                assert!((got - a.values[y * 60 + x]).abs() < 1e-4);
            }
            for x in 79..100 {
                let got = v[y * 100 + x];
                assert!((got - b.values[y * 60 + x - 40]).abs() < 1e-4);
            }
        }
    }
}
