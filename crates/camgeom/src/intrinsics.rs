//! Intrinsic parameters of a pinhole camera, in pixels, in the standard convention
//! u = f_x x + skew y + c_x, v = f_y y + c_y for normalised camera coordinates (x, y) = (X/Z, Y/Z).
//! Pixel (0, 0) is the centre of the top-left pixel.

use crate::error::{check_finite, Error, Result};
use nalgebra::Matrix3;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length along x, in pixels (the chapter's f_x = f / s_x, Eq. 19).
    pub fx: f64,
    /// Focal length along y, in pixels (f_y = f / s_y).
    pub fy: f64,
    /// Principal point x, in pixels (the chapter's o_x).
    pub cx: f64,
    /// Principal point y, in pixels (the chapter's o_y).
    pub cy: f64,
    /// Skew: K[0, 1], in pixels (0 for square-grid sensors).
    pub skew: f64,
}

impl Intrinsics {
    /// Checked constructor: finite values, non-zero focal lengths.
    pub fn new(fx: f64, fy: f64, cx: f64, cy: f64, skew: f64) -> Result<Self> {
        for (name, v) in [("fx", fx), ("fy", fy), ("cx", cx), ("cy", cy), ("skew", skew)] {
            check_finite(name, v)?;
        }
        if fx <= 0.0 || fy <= 0.0 {
            return Err(Error::invalid(
                if fx <= 0.0 { "fx" } else { "fy" },
                format!("expected a positive focal length in pixels, got fx={fx}, fy={fy}"),
            ));
        }
        Ok(Intrinsics { fx, fy, cx, cy, skew })
    }

    /// K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]].
    pub fn k(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, self.skew, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// Normalised coordinates (x, y) = (X/Z, Y/Z) to pixels.
    #[inline]
    pub fn pixel_from_normalized(&self, x: f64, y: f64) -> [f64; 2] {
        [self.fx * x + self.skew * y + self.cx, self.fy * y + self.cy]
    }

    /// Pixels to normalised coordinates (the exact inverse of `pixel_from_normalized`).
    #[inline]
    pub fn normalized_from_pixel(&self, u: f64, v: f64) -> [f64; 2] {
        let y = (v - self.cy) / self.fy;
        [(u - self.cx - self.skew * y) / self.fx, y]
    }
}
