//! Intrinsic parameters of a pinhole camera, in pixels, in the standard convention
//! u = f_x x + skew y + c_x, v = f_y y + c_y for normalised camera coordinates (x, y) = (X/Z, Y/Z).
//! Pixel (0, 0) is the centre of the top-left pixel.
//!
//! The chapter writes the same parameters physically: focal length f (mm), pixel size s_x, s_y
//! (mm), image centre o_x, o_y (pixels), with f_x = f / s_x and f_y = f / s_y (Eq. 19), and its
//! own intrinsic matrix M_int = [[-f_x, 0, o_x], [0, -f_y, o_y], [0, 0, 1]] (Eq. 23).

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

    /// From the chapter's physical parameters: focal length `f_mm`, pixel size `sx_mm` x `sy_mm`
    /// (mm per pixel) and image centre (`ox`, `oy`) in pixels; f_x = f / s_x, f_y = f / s_y
    /// (Eq. 19), no skew.
    pub fn from_physical(f_mm: f64, sx_mm: f64, sy_mm: f64, ox: f64, oy: f64) -> Result<Self> {
        for (name, v) in [("f_mm", f_mm), ("sx_mm", sx_mm), ("sy_mm", sy_mm)] {
            check_finite(name, v)?;
            if v <= 0.0 {
                return Err(Error::invalid(name, format!("expected a positive length in mm, got {v}")));
            }
        }
        for (name, v) in [("ox", ox), ("oy", oy)] {
            check_finite(name, v)?;
        }
        Intrinsics::new(f_mm / sx_mm, f_mm / sy_mm, ox, oy, 0.0)
    }

    /// From a calibration matrix K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]]. K must have
    /// exactly this form (a K scaled by k[2][2] != 1 is refused rather than guessed at), with
    /// positive focal lengths: a singular or mirrored K is an error naming `arg`.
    pub fn from_k(k: &Matrix3<f64>, arg: &str) -> Result<Self> {
        if k.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid(arg, format!("expected finite entries, got {k}")));
        }
        if k[(1, 0)] != 0.0 || k[(2, 0)] != 0.0 || k[(2, 1)] != 0.0 || k[(2, 2)] != 1.0 {
            return Err(Error::invalid(
                arg,
                format!(
                    "expected an upper-triangular K with last row (0, 0, 1), got rows {:?}, {:?}",
                    [k[(1, 0)], k[(1, 1)], k[(1, 2)]],
                    [k[(2, 0)], k[(2, 1)], k[(2, 2)]]
                ),
            ));
        }
        if k[(0, 0)] <= 0.0 || k[(1, 1)] <= 0.0 {
            return Err(Error::invalid(
                arg,
                format!(
                    "expected positive focal lengths K[0,0], K[1,1] (K is singular or mirrored otherwise), got {}, {}",
                    k[(0, 0)],
                    k[(1, 1)]
                ),
            ));
        }
        Intrinsics::new(k[(0, 0)], k[(1, 1)], k[(0, 2)], k[(1, 2)], k[(0, 1)])
    }

    /// The intrinsics by name, as camera models list them: fx, fy, cx, cy, skew (pixels).
    pub fn named_parameters(&self) -> [(&'static str, f64); 5] {
        [("fx", self.fx), ("fy", self.fy), ("cx", self.cx), ("cy", self.cy), ("skew", self.skew)]
    }

    /// K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]].
    pub fn k(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, self.skew, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// K^-1, in closed form.
    pub fn k_inv(&self) -> Matrix3<f64> {
        let (ifx, ify) = (1.0 / self.fx, 1.0 / self.fy);
        let s = -self.skew * ifx * ify;
        Matrix3::new(ifx, s, -self.cx * ifx - self.cy * s, 0.0, ify, -self.cy * ify, 0.0, 0.0, 1.0)
    }

    /// The chapter's M_int (Eq. 23): [[-f_x, -skew, o_x], [0, -f_y, o_y], [0, 0, 1]], which is
    /// K diag(-1, -1, 1). It maps points of the chapter's camera frame (X, Y opposite to the
    /// pixel axes) to homogeneous pixels.
    pub fn chapter_m_int(&self) -> Matrix3<f64> {
        Matrix3::new(-self.fx, 0.0 - self.skew, self.cx, 0.0, -self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// Focal length in mm for a pixel width `sx_mm` (f = f_x s_x, Eq. 19).
    pub fn focal_length_mm(&self, sx_mm: f64) -> f64 {
        self.fx * sx_mm
    }

    /// Horizontal and vertical field of view in radians of a `width` x `height` image: the
    /// angles between the rays through the outer edges of the border pixels (the left edge is at
    /// x = -0.5, the right one at x = width - 0.5, as pixel (0, 0) is a pixel centre). With the
    /// principal point at the image centre this is 2 atan(width / (2 f_x)). Skew is ignored
    /// (the vertical angle is measured along the column through the principal point).
    pub fn field_of_view(&self, width: usize, height: usize) -> Result<(f64, f64)> {
        if width == 0 || height == 0 {
            return Err(Error::invalid("image_size", format!("expected a positive width and height, got {width} x {height}")));
        }
        let span = |c: f64, n: usize, f: f64| ((c + 0.5) / f).atan() + ((n as f64 - 0.5 - c) / f).atan();
        Ok((span(self.cx, width, self.fx), span(self.cy, height, self.fy)))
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

    /// Pixels (N, 2) of normalised coordinates (N, 2). These maps have no points to leave out, so
    /// a non-finite row, or one whose pixel overflows, is an error naming `arg` and the row.
    pub fn pixels_from_normalized(&self, points: &[[f64; 2]], arg: &str) -> Result<Vec<[f64; 2]>> {
        self.map_all(points, arg, |p| self.pixel_from_normalized(p[0], p[1]))
    }

    /// Normalised coordinates (N, 2) of pixels (N, 2); errors as [`Self::pixels_from_normalized`].
    pub fn normalized_from_pixels(&self, pixels: &[[f64; 2]], arg: &str) -> Result<Vec<[f64; 2]>> {
        self.map_all(pixels, arg, |p| self.normalized_from_pixel(p[0], p[1]))
    }

    fn map_all(&self, points: &[[f64; 2]], arg: &str, f: impl Fn(&[f64; 2]) -> [f64; 2] + Sync) -> Result<Vec<[f64; 2]>> {
        let (out, ok) = crate::batch::map_points(arg, points, |p| Some(f(p)))?;
        match ok.iter().position(|&v| !v) {
            None => Ok(out),
            Some(i) if points[i].iter().all(|v| v.is_finite()) => {
                Err(Error::invalid(arg, format!("row {i} ({:?}) maps beyond the float range", points[i])))
            }
            Some(i) => Err(Error::invalid(arg, format!("expected finite coordinates, row {i} is {:?}", points[i]))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batch_maps_refuse_non_finite_and_overflowing_rows() {
        let k = Intrinsics::new(800.0, 780.0, 320.0, 240.0, 0.0).unwrap();
        let px = k.pixels_from_normalized(&[[0.0, 0.0], [0.1, -0.2]], "points").unwrap();
        assert_eq!(px[0], [320.0, 240.0]);
        assert_eq!(k.normalized_from_pixels(&px, "pixels").unwrap()[1], [0.1, -0.2]);
        let e = k.pixels_from_normalized(&[[0.0, 0.0], [f64::NAN, 0.0]], "points").unwrap_err().to_string();
        assert!(e.starts_with("points: expected finite coordinates, row 1"), "{e}");
        let e = k.pixels_from_normalized(&[[1e307, 0.0]], "points").unwrap_err().to_string();
        assert!(e.contains("row 0") && e.contains("float range"), "{e}");
    }

    #[test]
    fn physical_parameters_give_eq19() {
        let k = Intrinsics::from_physical(8.0, 0.01, 0.02, 320.0, 240.0).unwrap();
        assert_eq!((k.fx, k.fy, k.cx, k.cy, k.skew), (800.0, 400.0, 320.0, 240.0, 0.0));
        assert!((k.focal_length_mm(0.01) - 8.0).abs() < 1e-12);
        assert!(Intrinsics::from_physical(8.0, 0.0, 0.01, 0.0, 0.0).is_err());
        assert!(Intrinsics::from_physical(f64::NAN, 0.01, 0.01, 0.0, 0.0).is_err());
    }

    #[test]
    fn chapter_m_int_is_k_times_flip() {
        let k = Intrinsics::new(800.0, 700.0, 320.0, 240.0, 1.5).unwrap();
        let d = Matrix3::from_diagonal(&nalgebra::Vector3::new(-1.0, -1.0, 1.0));
        assert_eq!(k.chapter_m_int(), k.k() * d);
        let id = k.k() * k.k_inv();
        assert!((id - Matrix3::identity()).abs().max() < 1e-15);
    }

    #[test]
    fn from_k_refuses_singular_and_malformed() {
        let k = Intrinsics::new(800.0, 700.0, 320.0, 240.0, 1.5).unwrap();
        assert_eq!(Intrinsics::from_k(&k.k(), "K").unwrap(), k);
        let mut bad = k.k();
        bad[(1, 1)] = 0.0;
        assert!(Intrinsics::from_k(&bad, "K").is_err());
        let mut bad = k.k();
        bad[(2, 2)] = 2.0;
        assert!(Intrinsics::from_k(&bad, "K").is_err());
        let mut bad = k.k();
        bad[(0, 0)] = -800.0;
        assert!(Intrinsics::from_k(&bad, "K").is_err());
    }

    #[test]
    fn field_of_view_of_a_centred_camera() {
        let k = Intrinsics::new(500.0, 500.0, 319.5, 239.5, 0.0).unwrap();
        let (h, v) = k.field_of_view(640, 480).unwrap();
        assert!((h - 2.0 * (320.0f64 / 500.0).atan()).abs() < 1e-15);
        assert!((v - 2.0 * (240.0f64 / 500.0).atan()).abs() < 1e-15);
        assert!(k.field_of_view(0, 480).is_err());
    }
}
