//! ArUco markers (OpenCV's dictionaries, bit-compatible: markers printed with OpenCV are read) and
//! ChArUco boards.
//!
//! Pipeline of [`detect_markers`], each stage in its own file:
//! 1. [`quads`]: an adaptive threshold at a few window sizes, its dark regions, and the ones
//!    whose convex hull is a quadrilateral (a marker's black border);
//! 2. [`bits`]: the cells sampled through the quadrilateral's perspective, the border checked
//!    black, the inner bits read;
//! 3. [`dictionary`]: the bits looked up among the markers' four rotations within the
//!    dictionary's correctable Hamming distance;
//! 4. the corners refined to sub-pixel accuracy by gradient orthogonality (the checkerboard's).
//!
//! [`charuco`] interpolates a ChArUco board's chessboard corners from its markers.
//!
//! Pixel convention: (0, 0) is the centre of the top-left pixel, x right, y down.

mod bits;
pub mod charuco;
mod dictionaries;
pub mod dictionary;
mod quads;

pub use charuco::{detect_charuco, CharucoBoard, CharucoDetection};
pub use dictionary::Dictionary;

use crate::checkerboard::plane::Plane;
use crate::checkerboard::subpix;
use crate::checkerboard::tiles::{GradientField, TiledGradients};
use crate::checkerboard::GrayImage;
use crate::error::{Error, Result};
use rayon::prelude::*;

/// A detected marker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Marker {
    /// Its index in the dictionary.
    pub id: usize,
    /// Its outer corners in pixels, in OpenCV's order: the marker's top-left, top-right,
    /// bottom-right, bottom-left (as printed), clockwise on screen for a marker seen from its front.
    pub corners: [[f64; 2]; 4],
}

/// Options of [`detect_markers`]; `Default` is OpenCV's `DetectorParameters` where they overlap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarkerOptions {
    /// Fraction of the dictionary's correctable bits corrected (OpenCV's `errorCorrectionRate`,
    /// default 0.6).
    pub error_correction: f64,
    /// Least mean side of a marker (a quarter of its perimeter), pixels (default 10: a 4 x 4
    /// marker's cells are then 1.7 pixels). A side seen obliquely may be shorter, down to a
    /// quarter of the longest (OpenCV bounds the perimeter too, `minMarkerPerimeterRate`).
    pub min_side: f64,
    /// Refine the corners to sub-pixel accuracy (default true; OpenCV's
    /// `CORNER_REFINE_SUBPIX`).
    pub refine: bool,
}

impl Default for MarkerOptions {
    fn default() -> Self {
        MarkerOptions { error_correction: 0.6, min_side: 10.0, refine: true }
    }
}

impl MarkerOptions {
    fn validate(&self) -> Result<()> {
        if !(self.error_correction.is_finite() && (0.0..=1.0).contains(&self.error_correction)) {
            return Err(Error::invalid("error_correction", format!("expected a value in [0, 1], got {}", self.error_correction)));
        }
        if !(self.min_side.is_finite() && self.min_side >= 4.0) {
            return Err(Error::invalid("min_side", format!("expected a finite side >= 4 pixels, got {}", self.min_side)));
        }
        Ok(())
    }
}

/// Adaptive-threshold windows (half-sizes, pixels): small ones separate small markers from their
/// neighbours, large ones keep blurred borders of large markers whole.
const WINDOWS: [usize; 3] = [3, 9, 20];
/// Grey levels below the window's mean a dark pixel must be (OpenCV's `adaptiveThreshConstant`).
const OFFSET: u32 = 7;

/// The markers of `dictionary` in `image`, ordered by id (a marker seen twice with the same id,
/// as on two boards, is given twice, ordered by position). Corners: see [`Marker`].
pub fn detect_markers(image: &GrayImage<'_>, dictionary: &Dictionary, options: &MarkerOptions) -> Result<Vec<Marker>> {
    options.validate()?;
    let (w, h) = (image.width(), image.height());
    let data = image.data();
    let plane = Plane::from_u8(data, w, h);
    let integral = quads::integral(data, w, h);
    let max_errors = (dictionary.max_correction as f64 * options.error_correction).floor() as usize;
    let border_cells = 4 * (dictionary.bits + 1);
    // A fifth of the border may read white (glare, blur at small sizes; OpenCV allows 0.35).
    let max_border_errors = border_cells / 5;
    let per_window: Vec<Vec<Marker>> = WINDOWS
        .par_iter()
        .map(|&r| {
            let mask = quads::threshold(data, w, h, &integral, r, OFFSET);
            let mut out = Vec::new();
            for q in quads::quads(&mask, w, h, options.min_side, 2.0, 0.06) {
                let Some(code) = bits::read(&plane, &q, dictionary.bits, max_border_errors) else { continue };
                let Some((id, turns)) = dictionary.identify(code, max_errors) else { continue };
                // `turns` quarter turns clockwise of the sampled bits give the marker: its top-left
                // corner is the quad's corner `turns` places back.
                out.push(Marker { id, corners: std::array::from_fn(|k| q[(k + 4 - turns) % 4]) });
            }
            out
        })
        .collect();
    // A marker found at several windows is kept once, from the smallest window.
    let mut found: Vec<Marker> = Vec::new();
    for m in per_window.into_iter().flatten() {
        let (c, side) = (centre(&m.corners), mean_side(&m.corners));
        let duplicate = found.iter().any(|o| {
            let d = centre(&o.corners);
            o.id == m.id && (c[0] - d[0]).hypot(c[1] - d[1]) < 0.25 * side
        });
        if !duplicate {
            found.push(m);
        }
    }
    if options.refine && !found.is_empty() {
        let grad = TiledGradients::new(data, w, h, 1.0);
        for m in &mut found {
            refine_corners(&grad, m, dictionary.bits);
        }
    }
    found.sort_by(|a, b| a.id.cmp(&b.id).then(centre(&a.corners)[1].total_cmp(&centre(&b.corners)[1])));
    Ok(found)
}

fn centre(c: &[[f64; 2]; 4]) -> [f64; 2] {
    [0.25 * c.iter().map(|p| p[0]).sum::<f64>(), 0.25 * c.iter().map(|p| p[1]).sum::<f64>()]
}

fn mean_side(c: &[[f64; 2]; 4]) -> f64 {
    (0..4).map(|k| (c[(k + 1) % 4][0] - c[k][0]).hypot(c[(k + 1) % 4][1] - c[k][1])).sum::<f64>() / 4.0
}

/// Each corner moved to the meeting point of the border's two outer edges; a window within
/// about half a bit cell keeps the inner bits' edges out of it. A corner that does not converge
/// keeps the outline's position.
fn refine_corners(grad: &impl GradientField, m: &mut Marker, bits: usize) {
    let cell = mean_side(&m.corners) / (bits + 2) as f64;
    let half = ((0.6 * cell).floor() as usize).clamp(2, 5);
    for p in &mut m.corners {
        if let Some(q) = subpix::refine(grad, p[0], p[1], half) {
            if (q[0] - p[0]).hypot(q[1] - p[1]) <= 0.5 * cell.max(2.0) {
                *p = q;
            }
        }
    }
}
