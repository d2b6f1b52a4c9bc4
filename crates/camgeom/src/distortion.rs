//! The lens models of [`crate::camera::PinholeCamera`], in normalised camera coordinates
//! (X/Z, Y/Z): none, OpenCV's Brown-Conrady ([`crate::lens::brown_conrady`]) or the chapter's
//! radial model ([`crate::lens::chapter_radial`]). The two go in opposite directions, so each
//! names its direction; the opposite direction of each is solved to full float64 precision by the
//! lens's own inverse, and a point with no answer (beyond a fold, an iteration that did not
//! converge) comes back NaN with a `false` flag, never as a wrong value.

pub use crate::batch::LANES;
use crate::batch::{map_blocks, map_points};
use crate::error::Result;
pub use crate::lens::brown_conrady::BrownConrady;
pub use crate::lens::chapter_radial::ChapterRadial;

/// A lens model of a pinhole camera, in normalised camera coordinates (X/Z, Y/Z).
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum Distortion {
    /// An ideal pinhole.
    None,
    /// OpenCV's Brown-Conrady model (closed form ideal -> distorted).
    BrownConrady(BrownConrady),
    /// The chapter's Eq. 4 in normalised coordinates (closed form distorted -> ideal).
    ChapterRadial(ChapterRadial),
}

impl Distortion {
    /// Distorted normalised coordinates from ideal ones; `None` beyond the model's fold or
    /// where the chapter model's inversion has no answer.
    #[inline]
    pub fn distorted_from_ideal(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        match self {
            Distortion::None => Some(p),
            Distortion::BrownConrady(m) => m.distorted_from_ideal(p),
            Distortion::ChapterRadial(m) => m.distorted_from_corrected(p),
        }
    }

    /// Ideal normalised coordinates from distorted ones; `None` where there is no preimage.
    #[inline]
    pub fn ideal_from_distorted(&self, d: [f64; 2]) -> Option<[f64; 2]> {
        match self {
            Distortion::None => Some(d),
            Distortion::BrownConrady(m) => m.ideal_from_distorted(d),
            Distortion::ChapterRadial(m) => m.corrected_from_distorted(d),
        }
    }

    /// [`Self::ideal_from_distorted`] for up to [`LANES`] points (interleaved for Brown-Conrady).
    #[inline]
    pub fn ideal_from_distorted_block(&self, d: &[[f64; 2]], out: &mut [Option<[f64; 2]>]) {
        match self {
            Distortion::BrownConrady(m) => m.ideal_from_distorted_block(d, out),
            _ => {
                for (o, p) in out.iter_mut().zip(d) {
                    *o = self.ideal_from_distorted(*p);
                }
            }
        }
    }

    /// Apply [`Self::distorted_from_ideal`] to every point (in parallel); failed points are NaN
    /// with `false` in the returned mask. Non-finite input is an error naming `arg`.
    pub fn distort_points(&self, points: &[[f64; 2]], arg: &str) -> Result<(Vec<[f64; 2]>, Vec<bool>)> {
        map_points(arg, points, |p| self.distorted_from_ideal(*p))
    }

    /// Apply [`Self::ideal_from_distorted`] to every point (in parallel); failed points are NaN
    /// with `false` in the returned mask. Non-finite input is an error naming `arg`.
    pub fn undistort_points(&self, points: &[[f64; 2]], arg: &str) -> Result<(Vec<[f64; 2]>, Vec<bool>)> {
        map_blocks(arg, points, |src, dst| self.ideal_from_distorted_block(src, dst))
    }
}
