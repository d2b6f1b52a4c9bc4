//! Canvas geometry: the rectangle of reference-plane pixels holding the union of the warped
//! footprints, and where each footprint lies in it.

use crate::{Error, Result};
use nalgebra::{Matrix3, Vector3};

/// Slack, in pixels, when deciding whether a pixel centre lies on a footprint's bounding box:
/// a corner that maps to an integer up to round-off (an identity homography) keeps its pixel.
const EDGE_SLACK: f64 = 1e-7;

/// The canvas of a mosaic, in the reference image's pixel frame: canvas pixel (u, v) is the
/// reference pixel (u + offset[0], v + offset[1]) (pixel centres, (0, 0) = centre of the
/// top-left pixel).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Canvas {
    /// Reference-frame pixel of the canvas's top-left pixel: canvas = reference - offset.
    pub offset: [i64; 2],
    pub width: usize,
    pub height: usize,
}

/// A rectangle of canvas pixels `[x0, x0 + width) x [y0, y0 + height)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rect {
    pub x0: usize,
    pub y0: usize,
    pub width: usize,
    pub height: usize,
}

/// The corners, in the reference frame, of the region `[lo, w - 1 - lo] x [lo, h - 1 - lo]` of an
/// image's pixel plane mapped by `ref_from_image` (`lo = -0.5` is the images's full area).
/// Refuses a homography that sends part of that region to infinity or through it (the
/// footprint would be unbounded): `Error::Degenerate`.
pub fn footprint_corners(ref_from_image: &Matrix3<f64>, width: usize, height: usize, lo: f64, index: usize) -> Result<[[f64; 2]; 4]> {
    let (x1, y1) = (width as f64 - 1.0 - lo, height as f64 - 1.0 - lo);
    let corners = [[lo, lo], [x1, lo], [x1, y1], [lo, y1]];
    let ws: Vec<f64> = corners.iter().map(|c| (ref_from_image * Vector3::new(c[0], c[1], 1.0)).z).collect();
    // w is affine over the image, so one sign at the four corners means one sign everywhere.
    let scale = ref_from_image.abs().max();
    let all_pos = ws.iter().all(|&w| w > 1e-12 * scale);
    let all_neg = ws.iter().all(|&w| w < -1e-12 * scale);
    if !(all_pos || all_neg) {
        return Err(Error::degenerate(format!(
            "image {index}: ref_from_image sends part of the image to infinity (its horizon \
             crosses the image), so its footprint in the reference plane is unbounded"
        )));
    }
    let mut out = [[0.0; 2]; 4];
    for (o, c) in out.iter_mut().zip(&corners) {
        let p = ref_from_image * Vector3::new(c[0], c[1], 1.0);
        *o = [p.x / p.z, p.y / p.z];
    }
    Ok(out)
}

/// Integer range of pixel centres in `[lo, hi]` (inclusive), with [`EDGE_SLACK`].
fn centre_range(lo: f64, hi: f64) -> (i64, i64) {
    ((lo - EDGE_SLACK).ceil() as i64, (hi + EDGE_SLACK).floor() as i64)
}

fn bounds(poly: &[[f64; 2]]) -> [f64; 4] {
    let mut b = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
    for p in poly {
        b[0] = b[0].min(p[0]);
        b[1] = b[1].min(p[1]);
        b[2] = b[2].max(p[0]);
        b[3] = b[3].max(p[1]);
    }
    b
}

/// The smallest canvas holding every pixel centre of the union of the footprint polygons
/// (reference-frame coordinates), refused if it would exceed `max_pixels`.
pub fn canvas_for(footprints: &[[[f64; 2]; 4]], max_pixels: usize) -> Result<Canvas> {
    if footprints.is_empty() {
        return Err(Error::not_enough("a mosaic", 1, 0));
    }
    let mut b = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
    for f in footprints {
        let fb = bounds(f);
        b = [b[0].min(fb[0]), b[1].min(fb[1]), b[2].max(fb[2]), b[3].max(fb[3])];
    }
    let too_big = |w: f64, h: f64| {
        Error::invalid(
            "ref_from_image",
            format!(
                "expected homographies giving a canvas of at most {max_pixels} pixels, got a \
                 union of footprints spanning {w:.0} x {h:.0} pixels"
            ),
        )
    };
    let (w_span, h_span) = (b[2] - b[0] + 1.0, b[3] - b[1] + 1.0);
    if !(w_span * h_span <= max_pixels as f64) {
        return Err(too_big(w_span, h_span));
    }
    let (x0, x1) = centre_range(b[0], b[2]);
    let (y0, y1) = centre_range(b[1], b[3]);
    if x1 < x0 || y1 < y0 {
        return Err(Error::degenerate("the footprints contain no pixel centre"));
    }
    let (width, height) = ((x1 - x0 + 1) as usize, (y1 - y0 + 1) as usize);
    if width.saturating_mul(height) > max_pixels {
        return Err(too_big(width as f64, height as f64));
    }
    Ok(Canvas { offset: [x0, y0], width, height })
}

impl Canvas {
    /// The canvas rectangle holding the pixel centres of one footprint (reference frame), or
    /// `None` if it holds none.
    pub fn rect_of(&self, footprint: &[[f64; 2]; 4]) -> Option<Rect> {
        let b = bounds(footprint);
        let (x0, x1) = centre_range(b[0], b[2]);
        let (y0, y1) = centre_range(b[1], b[3]);
        let (x0, x1) = ((x0 - self.offset[0]).max(0), (x1 - self.offset[0]).min(self.width as i64 - 1));
        let (y0, y1) = ((y0 - self.offset[1]).max(0), (y1 - self.offset[1]).min(self.height as i64 - 1));
        if x1 < x0 || y1 < y0 {
            return None;
        }
        Some(Rect { x0: x0 as usize, y0: y0 as usize, width: (x1 - x0 + 1) as usize, height: (y1 - y0 + 1) as usize })
    }

    /// `canvas_from_ref`: the translation by `-offset`.
    pub fn canvas_from_ref(&self) -> Matrix3<f64> {
        Matrix3::new(1.0, 0.0, -self.offset[0] as f64, 0.0, 1.0, -self.offset[1] as f64, 0.0, 0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identity_footprint_gives_the_image_itself() {
        let f = footprint_corners(&Matrix3::identity(), 8, 5, 0.0, 0).unwrap();
        let c = canvas_for(&[f], 1 << 20).unwrap();
        assert_eq!(c, Canvas { offset: [0, 0], width: 8, height: 5 });
        assert_eq!(c.rect_of(&f), Some(Rect { x0: 0, y0: 0, width: 8, height: 5 }));
    }

    #[test]
    fn negative_coordinates_shift_the_offset() {
        let t = Matrix3::new(1.0, 0.0, -10.25, 0.0, 1.0, 3.5, 0.0, 0.0, 1.0);
        let a = footprint_corners(&Matrix3::identity(), 8, 5, 0.0, 0).unwrap();
        let b = footprint_corners(&t, 8, 5, 0.0, 1).unwrap();
        let c = canvas_for(&[a, b], 1 << 20).unwrap();
        // b spans x in [-10.25, -3.25]: first centre -10; y in [3.5, 7.5]: last centre 7.
        assert_eq!(c, Canvas { offset: [-10, 0], width: 18, height: 8 });
        assert_eq!(c.rect_of(&b), Some(Rect { x0: 0, y0: 4, width: 7, height: 4 }));
    }

    #[test]
    fn horizon_through_the_image_is_degenerate() {
        let h = Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.01, 0.0, -0.05);
        assert!(matches!(footprint_corners(&h, 10, 10, 0.0, 3), Err(Error::Degenerate(_))));
    }

    #[test]
    fn a_huge_canvas_is_refused() {
        let s = Matrix3::new(1e6, 0.0, 0.0, 0.0, 1e6, 0.0, 0.0, 0.0, 1.0);
        let f = footprint_corners(&s, 10, 10, 0.0, 0).unwrap();
        assert!(matches!(canvas_for(&[f], 1 << 28), Err(Error::InvalidArgument { .. })));
    }
}
