//! A layer: one image already warped into the canvas, kept only over the rectangle its footprint
//! occupies.

/// One image in canvas coordinates: colour values over the rectangle `[x0, x0 + width) x
/// [y0, y0 + height)` of the canvas, and the footprint (the pixels the image reaches).
#[derive(Debug, Clone, PartialEq)]
pub struct Layer {
    /// Left column of the rectangle, in canvas pixels.
    pub x0: usize,
    /// Top row of the rectangle, in canvas pixels.
    pub y0: usize,
    pub width: usize,
    pub height: usize,
    /// Colour channels per pixel (alpha is never one of them: it is the mask).
    pub channels: usize,
    /// Row-major, interleaved colour values, in the input's units (0..255 for uint8 images).
    pub values: Vec<f32>,
    /// Row-major footprint: true where the image covers the pixel.
    pub mask: Vec<bool>,
}

impl Layer {
    /// The canvas rows this layer spans, as a range.
    pub fn rows(&self) -> std::ops::Range<usize> {
        self.y0..self.y0 + self.height
    }

    /// Colour values and mask of canvas row `y` (which must be in [`Layer::rows`]).
    pub fn row(&self, y: usize) -> (&[f32], &[bool]) {
        let r = y - self.y0;
        let c = self.channels;
        (
            &self.values[r * self.width * c..(r + 1) * self.width * c],
            &self.mask[r * self.width..(r + 1) * self.width],
        )
    }
}
