//! Textures: an 8-bit image with its mip-map pyramid, sampled bilinearly within a level and
//! linearly between levels (trilinear filtering), so a minified texture is averaged rather than
//! aliased. Magnified or 1:1 textures are sampled bilinearly on the full-resolution level only,
//! exactly as a bilinear warp samples an image.

use crate::image::ImageView;
use crate::{Error, Result};

/// What happens to texture coordinates outside [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wrap {
    /// The texture tiles the plane (OBJ's and OpenGL's default).
    Repeat,
    /// Border texels extend outwards.
    Clamp,
}

#[derive(Debug, Clone, PartialEq)]
struct Level {
    width: usize,
    height: usize,
    /// RGBA, row-major.
    texels: Vec<[u8; 4]>,
}

/// An RGBA texture with its mip-maps. Texture coordinates (u, v): u right, v up, (0, 0) the
/// bottom-left corner of the image and (1, 1) its top-right corner (OBJ, OpenGL); texel (i, j)
/// (column i, row j from the top) has its centre at u = (i + 0.5) / W, v = 1 - (j + 0.5) / H.
#[derive(Debug, Clone, PartialEq)]
pub struct Texture {
    levels: Vec<Level>,
    pub wrap: Wrap,
    /// Whether every texel has alpha 255.
    opaque: bool,
}

impl Texture {
    /// From an 8-bit image of 1 (gray), 2 (gray + alpha), 3 (RGB) or 4 (RGBA) channels; builds
    /// the mip-maps (each level averages 2 x 2 texels of the one above).
    pub fn new(image: &ImageView<'_, u8>, wrap: Wrap) -> Result<Self> {
        let (w, h, c) = (image.width(), image.height(), image.channels());
        if w > 1 << 15 || h > 1 << 15 {
            return Err(Error::invalid("texture", format!("expected at most 32768 x 32768 texels, got {w} x {h}")));
        }
        let mut texels = Vec::with_capacity(w * h);
        for y in 0..h {
            for p in image.row(y).chunks_exact(c) {
                texels.push(match c {
                    1 => [p[0], p[0], p[0], 255],
                    2 => [p[0], p[0], p[0], p[1]],
                    3 => [p[0], p[1], p[2], 255],
                    _ => [p[0], p[1], p[2], p[3]],
                });
            }
        }
        let opaque = texels.iter().all(|t| t[3] == 255);
        let mut levels = vec![Level { width: w, height: h, texels }];
        while let Some(next) = levels.last().and_then(downsample) {
            levels.push(next);
        }
        Ok(Texture { levels, wrap, opaque })
    }

    pub fn width(&self) -> usize {
        self.levels[0].width
    }

    /// Whether every texel has alpha 255.
    pub(crate) fn opaque(&self) -> bool {
        self.opaque
    }

    /// The full-resolution texels, RGBA, row-major.
    pub(crate) fn texels(&self) -> &[[u8; 4]] {
        &self.levels[0].texels
    }

    pub fn height(&self) -> usize {
        self.levels[0].height
    }

    /// RGBA in [0, 1] at texture coordinates (u, v), for a footprint whose longer side spans
    /// `rho` full-resolution texels per output sample (from the texture-coordinate derivatives):
    /// level log2(rho), blended between the two nearest levels; level 0 alone for rho <= 1.
    #[inline]
    pub fn sample(&self, u: f64, v: f64, rho: f64) -> [f32; 4] {
        let lod = if rho > 1.0 { rho.log2() } else { 0.0 };
        let last = self.levels.len() - 1;
        let l0 = (lod.floor() as usize).min(last);
        let f = (lod - l0 as f64) as f32;
        let a = self.bilinear(&self.levels[l0], u, v);
        if f <= 0.0 || l0 == last {
            return a.map(|x| x * (1.0 / 255.0));
        }
        let b = self.bilinear(&self.levels[l0 + 1], u, v);
        let mut out = [0.0f32; 4];
        for k in 0..4 {
            out[k] = (a[k] + f * (b[k] - a[k])) * (1.0 / 255.0);
        }
        out
    }

    /// Bilinear value (0..255 scale) of a level at (u, v).
    #[inline]
    fn bilinear(&self, l: &Level, u: f64, v: f64) -> [f32; 4] {
        let x = u * l.width as f64 - 0.5;
        let y = (1.0 - v) * l.height as f64 - 0.5;
        let (xf, yf) = (x.floor(), y.floor());
        let (fx, fy) = ((x - xf) as f32, (y - yf) as f32);
        let (x0, y0) = (xf as i64, yf as i64);
        let ix = |i: i64| self.index(i, l.width);
        let iy = |i: i64| self.index(i, l.height);
        let (xa, xb, ya, yb) = (ix(x0), ix(x0 + 1), iy(y0), iy(y0 + 1));
        let t = |x: usize, y: usize| &l.texels[y * l.width + x];
        let (p00, p10, p01, p11) = (t(xa, ya), t(xb, ya), t(xa, yb), t(xb, yb));
        let mut out = [0.0f32; 4];
        for k in 0..4 {
            // Plain products: `mul_add` is a library call on CPUs compiled for without FMA.
            let top = p00[k] as f32 * (1.0 - fx) + p10[k] as f32 * fx;
            let bot = p01[k] as f32 * (1.0 - fx) + p11[k] as f32 * fx;
            out[k] = top * (1.0 - fy) + bot * fy;
        }
        out
    }

    #[inline]
    fn index(&self, i: i64, n: usize) -> usize {
        let n = n as i64;
        match self.wrap {
            Wrap::Clamp => i.clamp(0, n - 1) as usize,
            Wrap::Repeat => i.rem_euclid(n) as usize,
        }
    }
}

/// The next mip level (half size, rounded down, each texel the mean of a 2 x 2 block), or `None`
/// below 1 x 1.
fn downsample(l: &Level) -> Option<Level> {
    if l.width == 1 && l.height == 1 {
        return None;
    }
    let (w, h) = ((l.width / 2).max(1), (l.height / 2).max(1));
    let mut texels = Vec::with_capacity(w * h);
    for y in 0..h {
        let (y0, y1) = ((2 * y).min(l.height - 1), (2 * y + 1).min(l.height - 1));
        for x in 0..w {
            let (x0, x1) = ((2 * x).min(l.width - 1), (2 * x + 1).min(l.width - 1));
            let mut p = [0u8; 4];
            for (k, pk) in p.iter_mut().enumerate() {
                let s = l.texels[y0 * l.width + x0][k] as u32
                    + l.texels[y0 * l.width + x1][k] as u32
                    + l.texels[y1 * l.width + x0][k] as u32
                    + l.texels[y1 * l.width + x1][k] as u32;
                *pk = ((s + 2) / 4) as u8;
            }
            texels.push(p);
        }
    }
    Some(Level { width: w, height: h, texels })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tex(w: usize, h: usize, f: impl Fn(usize, usize) -> u8) -> Texture {
        let data: Vec<u8> = (0..h).flat_map(|y| (0..w).map(move |x| (x, y))).map(|(x, y)| f(x, y)).collect();
        Texture::new(&ImageView::new(&data, w, h, 1).unwrap(), Wrap::Clamp).unwrap()
    }

    #[test]
    fn texel_centres_give_texels() {
        let t = tex(4, 3, |x, y| (10 * x + 50 * y) as u8);
        for y in 0..3 {
            for x in 0..4 {
                let (u, v) = ((x as f64 + 0.5) / 4.0, 1.0 - (y as f64 + 0.5) / 3.0);
                let s = t.sample(u, v, 1.0);
                assert!((s[0] * 255.0 - (10 * x + 50 * y) as f32).abs() < 1e-3);
            }
        }
    }

    #[test]
    fn minified_checkerboard_averages_to_grey() {
        // One-texel checkerboard: any footprint of 8 texels sees its mean, 127.5 +- rounding.
        let t = tex(64, 64, |x, y| if (x + y) % 2 == 0 { 255 } else { 0 });
        for k in 0..20 {
            let s = t.sample(0.013 + 0.047 * k as f64, 0.31 + 0.021 * k as f64, 8.0);
            assert!((s[0] - 0.5).abs() < 0.01, "{s:?}");
        }
        // ... and level 0 alone at 1:1 sees the texels themselves.
        let s = t.sample(0.5 / 64.0, 1.0 - 0.5 / 64.0, 1.0);
        assert_eq!(s[0], 1.0);
    }
}
