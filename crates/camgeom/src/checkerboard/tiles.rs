//! Image gradients computed where they are read: the sub-pixel refinement reads small windows
//! around a few dozen corners, so smoothing and differentiating the whole image (the largest
//! fixed cost at full resolution) is replaced by tiles computed on first use.

use super::plane::{gaussian_kernel, Plane};
use std::sync::OnceLock;

/// Read access to a pair of gradient planes (d/dx, d/dy) at pixel centres.
pub(crate) trait GradientField: Sync {
    fn width(&self) -> usize;
    fn height(&self) -> usize;
    /// (d/dx, d/dy) at pixel (x, y), inside the image.
    fn at(&self, x: usize, y: usize) -> (f32, f32);

    /// True if a disc of radius `margin` around (x, y) lies inside the pixel centres.
    fn inside(&self, x: f64, y: f64, margin: f64) -> bool {
        x >= margin && y >= margin && x <= self.width() as f64 - 1.0 - margin && y <= self.height() as f64 - 1.0 - margin
    }
}

/// Whole gradient planes.
pub(crate) struct Gradients {
    pub gx: Plane,
    pub gy: Plane,
}

impl GradientField for Gradients {
    fn width(&self) -> usize {
        self.gx.width
    }
    fn height(&self) -> usize {
        self.gx.height
    }
    #[inline]
    fn at(&self, x: usize, y: usize) -> (f32, f32) {
        (self.gx.at(x, y), self.gy.at(x, y))
    }
}

const TILE: usize = 32;

/// One tile's (d/dx, d/dy), row-major, computed on first use.
type Tile = OnceLock<Box<[(f32, f32)]>>;

/// The gradients of an 8-bit image smoothed by a Gaussian of `sigma` pixels, tile by tile on
/// first use: the same values as `Plane::from_u8(..).gaussian(sigma).gradients()` (borders
/// replicated, one-sided differences on the image's own border).
pub(crate) struct TiledGradients<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
    kernel: Vec<f32>,
    tiles_x: usize,
    tiles: Vec<Tile>,
}

impl<'a> TiledGradients<'a> {
    pub fn new(data: &'a [u8], width: usize, height: usize, sigma: f64) -> Self {
        let tiles_x = width.div_ceil(TILE);
        let tiles_y = height.div_ceil(TILE);
        let tiles = (0..tiles_x * tiles_y).map(|_| OnceLock::new()).collect();
        TiledGradients { data, width, height, kernel: gaussian_kernel(sigma), tiles_x, tiles }
    }

    /// Smooths the tile's pixels with one pixel more on each side (for the differences), then
    /// differentiates.
    fn compute(&self, tx: usize, ty: usize) -> Box<[(f32, f32)]> {
        let (w, h) = (self.width as isize, self.height as isize);
        let r = (self.kernel.len() / 2) as isize;
        let (x0, y0) = ((tx * TILE) as isize - 1, (ty * TILE) as isize - 1);
        let (pw, ph) = (TILE + 2, TILE + 2);
        let clamp_x = |x: isize| x.clamp(0, w - 1) as usize;
        let clamp_y = |y: isize| y.clamp(0, h - 1) as usize;
        // Horizontal pass over the rows the vertical pass needs.
        let rows = ph + 2 * r as usize;
        let mut horizontal = vec![0f32; rows * pw];
        // The row pixels the pass reads, replicated past the image's left and right borders.
        let mut span = vec![0f32; pw + 2 * r as usize];
        for (k, out) in horizontal.chunks_mut(pw).enumerate() {
            let row = &self.data[clamp_y(y0 - r + k as isize) * self.width..][..self.width];
            let first = x0 - r;
            if first >= 0 && first as usize + span.len() <= self.width {
                for (d, &v) in span.iter_mut().zip(&row[first as usize..]) {
                    *d = v as f32;
                }
            } else {
                for (i, d) in span.iter_mut().enumerate() {
                    *d = row[clamp_x(first + i as isize)] as f32;
                }
            }
            for (t, &kv) in self.kernel.iter().enumerate() {
                for (o, &v) in out.iter_mut().zip(&span[t..]) {
                    *o += kv * v;
                }
            }
        }
        let mut smooth = vec![0f32; ph * pw];
        for (j, out) in smooth.chunks_mut(pw).enumerate() {
            for (t, &kv) in self.kernel.iter().enumerate() {
                for (o, &s) in out.iter_mut().zip(&horizontal[(j + t) * pw..][..pw]) {
                    *o += kv * s;
                }
            }
        }
        let at = |i: usize, j: usize| smooth[j * pw + i];
        let mut out = Vec::with_capacity(TILE * TILE);
        for j in 1..=TILE {
            let y = y0 + j as isize;
            for i in 1..=TILE {
                let x = x0 + i as isize;
                let gx = if x == 0 {
                    at(i + 1, j) - at(i, j)
                } else if x == w - 1 {
                    at(i, j) - at(i - 1, j)
                } else {
                    0.5 * (at(i + 1, j) - at(i - 1, j))
                };
                let gy = if y == 0 {
                    at(i, j + 1) - at(i, j)
                } else if y == h - 1 {
                    at(i, j) - at(i, j - 1)
                } else {
                    0.5 * (at(i, j + 1) - at(i, j - 1))
                };
                out.push((gx, gy));
            }
        }
        out.into_boxed_slice()
    }
}

impl GradientField for TiledGradients<'_> {
    fn width(&self) -> usize {
        self.width
    }
    fn height(&self) -> usize {
        self.height
    }
    #[inline]
    fn at(&self, x: usize, y: usize) -> (f32, f32) {
        let (tx, ty) = (x / TILE, y / TILE);
        let tile = self.tiles[ty * self.tiles_x + tx].get_or_init(|| self.compute(tx, ty));
        tile[(y % TILE) * TILE + x % TILE]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiles_give_the_gradients_of_the_whole_smoothed_image() {
        let (w, h) = (75, 41);
        let data: Vec<u8> = (0..w * h).map(|k| ((k * 37 + (k / w) * 11) % 251) as u8).collect();
        let (gx, gy) = Plane::from_u8(&data, w, h).gaussian(1.0).gradients();
        let tiled = TiledGradients::new(&data, w, h, 1.0);
        for y in 0..h {
            for x in 0..w {
                let (a, b) = tiled.at(x, y);
                // The same sums in another order: float rounding only.
                assert!((a - gx.at(x, y)).abs() < 1e-3 && (b - gy.at(x, y)).abs() < 1e-3, "{x} {y}");
            }
        }
    }
}
