//! Local features: a SIFT detector and descriptor (Lowe 2004), matching by nearest neighbours,
//! and the pipeline from two photographs of a plane to a verified homography.
//!
//! # Conventions
//! - Keypoint positions are input pixels, (0, 0) = centre of the top-left pixel, x right, y down
//!   (the crate's convention; OpenCV's SIFT, whose upsampling samples at half-pixel offsets,
//!   reports points 0.25 px right of and below where this detector does, measured in
//!   `tests/test_features.py`).
//! - `scale` is the Gaussian scale sigma of the keypoint in input pixels (OpenCV's `size` is
//!   its diameter, 2 sigma). `angle` is in radians in [0, 2 pi), the direction of the intensity
//!   gradient measured from +x towards +y (clockwise on the screen; OpenCV's degrees are
//!   `360 - angle * 180 / pi`). `response` is |D| of the difference of Gaussians at the refined
//!   extremum, in intensity units of an image scaled to [0, 1].
//! - Colour images are converted to luma `0.299 R + 0.587 G + 0.114 B` (BT.601); see
//!   [`plane::luma`].
//!
//! # The detector
//! Scale space from the input upsampled twice (octave -1), `layers` levels per octave, extrema
//! of the difference of Gaussians over 26 neighbours, Newton refinement in (x, y, scale), the
//! contrast test `|D| layers >= contrast_threshold` and the edge test on the ratio of principal
//! curvatures; orientations from a 36-bin gradient histogram (one keypoint per peak within 80% of
//! the highest); 128-byte descriptors ([`descriptor`]). Multi-threaded with rayon; the blur, the
//! descriptor sampling and the matching are vectorised for AVX2 with scalar twins that give the
//! same bits (tested).

// Negated comparisons are how these files refuse NaN along with out-of-range values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod blur;
mod descriptor;
mod extrema;
mod kdtree;
pub mod matching;
mod orientation;
pub mod pipeline;
mod plane;
mod pyramid;
mod scratch;

use crate::image::{ImageView, Pixel};
use crate::simd::Isa;
use crate::{Error, Result};
use descriptor::Grid;
use plane::Plane;
use rayon::prelude::*;

pub use descriptor::LEN as DESCRIPTOR_LEN;

/// A detected keypoint (see the module documentation for units and conventions).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Keypoint {
    /// Position in input pixels.
    pub x: f64,
    pub y: f64,
    /// Gaussian scale sigma in input pixels.
    pub scale: f64,
    /// Gradient direction, radians in [0, 2 pi), from +x towards +y.
    pub angle: f64,
    /// |difference of Gaussians| at the extremum (intensity in [0, 1] units).
    pub response: f64,
    /// Octave (-1 = the upsampled input) where it was found.
    pub octave: i32,
}

/// Detected keypoints and their descriptors (`descriptors[i]` describes `keypoints[i]`).
#[derive(Debug, Clone, PartialEq)]
pub struct Features {
    pub keypoints: Vec<Keypoint>,
    /// One 128-byte descriptor per keypoint.
    pub descriptors: Vec<[u8; DESCRIPTOR_LEN]>,
}

/// Options of [`detect_features`].
#[derive(Debug, Clone, PartialEq)]
pub struct SiftOptions {
    /// Keep at most this many keypoints, those of largest response (0 = all).
    pub max_features: usize,
    /// Scale levels per octave (Lowe's 3).
    pub layers: usize,
    /// Scale of each octave's first level, in its samples (Lowe's 1.6).
    pub sigma: f64,
    /// Contrast test: |D| times `layers` at least this (OpenCV's 0.04 on [0, 1] intensities).
    pub contrast_threshold: f64,
    /// Edge test: ratio of principal curvatures below this (Lowe's 10).
    pub edge_threshold: f64,
    /// Start from the input upsampled twice (Lowe's octave -1: about four times more keypoints
    /// of small scale).
    pub upsample: bool,
    /// RootSIFT descriptors (see [`descriptor`]).
    pub root_sift: bool,
    /// Worker threads: 0 = all (rayon's global pool), 1 = the calling thread only.
    pub threads: usize,
}

impl Default for SiftOptions {
    fn default() -> Self {
        SiftOptions {
            max_features: 0,
            layers: 3,
            sigma: 1.6,
            contrast_threshold: 0.04,
            edge_threshold: 10.0,
            upsample: true,
            root_sift: false,
            threads: 0,
        }
    }
}

impl SiftOptions {
    /// Refuse options outside their ranges, naming the option as the caller sees it.
    pub fn check(&self) -> Result<()> {
        if !(1..=8).contains(&self.layers) {
            return Err(Error::invalid("layers", format!("expected 1 to 8 levels per octave, got {}", self.layers)));
        }
        if !(self.sigma.is_finite() && self.sigma >= 0.5 && self.sigma <= 10.0) {
            return Err(Error::invalid("sigma", format!("expected a scale in [0.5, 10], got {}", self.sigma)));
        }
        if !(self.contrast_threshold.is_finite() && self.contrast_threshold >= 0.0) {
            return Err(Error::invalid("contrast_threshold", format!("expected a finite number >= 0, got {}", self.contrast_threshold)));
        }
        if !(self.edge_threshold.is_finite() && self.edge_threshold >= 1.0) {
            return Err(Error::invalid("edge_threshold", format!("expected a finite number >= 1, got {}", self.edge_threshold)));
        }
        if self.threads > 1024 {
            return Err(Error::invalid("threads", format!("expected 0 (all) to 1024 threads, got {}", self.threads)));
        }
        Ok(())
    }
}

/// Run `f` on `threads` workers (0 = rayon's global pool).
pub(crate) fn in_pool<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    if threads == 0 || threads == rayon::current_num_threads() {
        return f();
    }
    match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
        Ok(pool) => pool.install(f),
        // No new threads available: the global pool (the answer is the same).
        Err(_) => f(),
    }
}

/// Free the scale-space buffers that detections keep for the next one (up to 320 MB, about
/// two 1000 x 1000 images' worth: reusing them saves faulting in fresh pages, a fifth of a
/// detection's time) and return the bytes freed. The next detection allocates afresh and keeps
/// its buffers again. Safe to call at any time, also while other threads detect.
pub fn release_feature_buffers() -> usize {
    scratch::release()
}

/// An octave's smallest side: below it no sample lies inside the search border.
const MIN_OCTAVE_SIDE: usize = 2 * extrema::BORDER + 6;

/// Detect SIFT keypoints in `image` (any channel count, see [`plane::luma`]) and describe them.
/// `mask`: row-major, one byte per pixel; keypoints whose nearest pixel has a zero are dropped.
///
/// Errors: `InvalidArgument` for options out of range or a mask of the wrong size.
pub fn detect_features<T: Pixel>(image: &ImageView<T>, mask: Option<&[u8]>, options: &SiftOptions) -> Result<Features> {
    detect_with_isa(image, mask, options, Isa::best())
}

pub(crate) fn detect_with_isa<T: Pixel>(image: &ImageView<T>, mask: Option<&[u8]>, options: &SiftOptions, isa: Isa) -> Result<Features> {
    options.check()?;
    let (w, h) = (image.width(), image.height());
    if let Some(m) = mask {
        if m.len() != w * h {
            return Err(Error::invalid("mask", format!("expected {h}x{w} values (the image's size), got {}", m.len())));
        }
    }
    Ok(in_pool(options.threads, || {
        let gray = plane::luma(image);
        detect_plane(&gray, mask, options, isa)
    }))
}

fn detect_plane(gray: &Plane, mask: Option<&[u8]>, o: &SiftOptions, isa: Isa) -> Features {
    let octaves = pyramid::build(gray, o.layers, o.sigma, o.upsample, MIN_OCTAVE_SIDE, isa);
    let params = extrema::DetectParams {
        layers: o.layers,
        sigma0: o.sigma,
        contrast_threshold: o.contrast_threshold,
        edge_threshold: o.edge_threshold,
    };
    let found: Vec<extrema::Extremum> = octaves.iter().enumerate().flat_map(|(i, oct)| extrema::find(oct, i, &params, isa)).collect();
    let in_mask = |e: &extrema::Extremum| {
        let Some(m) = mask else { return true };
        let f = 2f64.powi(octaves[e.octave].index);
        let (x, y) = ((e.x * f).round(), (e.y * f).round());
        x >= 0.0 && y >= 0.0 && (x as usize) < gray.w && (y as usize) < gray.h && m[y as usize * gray.w + x as usize] != 0
    };
    let mut oriented: Vec<(extrema::Extremum, f64)> = found
        .par_iter()
        .filter(|e| in_mask(e))
        .flat_map_iter(|e| {
            let mut angles = Vec::with_capacity(2);
            orientation::orientations(&octaves[e.octave].gauss[e.layer], e.x, e.y, e.sigma, isa, &mut angles);
            angles.into_iter().map(move |a| (*e, a))
        })
        .collect();
    if o.max_features > 0 && oriented.len() > o.max_features {
        // The strongest, ties broken by detection order; survivors keep that order.
        let mut order: Vec<usize> = (0..oriented.len()).collect();
        order.sort_by(|&a, &b| oriented[b].0.response.total_cmp(&oriented[a].0.response).then(a.cmp(&b)));
        let mut keep = vec![false; oriented.len()];
        for &i in &order[..o.max_features] {
            keep[i] = true;
        }
        let mut k = keep.iter();
        oriented.retain(|_| *k.next().expect("one flag per keypoint"));
    }
    let grid = Grid::new();
    let descriptors: Vec<[u8; DESCRIPTOR_LEN]> = oriented
        .par_iter()
        .map(|(e, a)| {
            let mut d = [0u8; DESCRIPTOR_LEN];
            descriptor::describe(&octaves[e.octave].gauss[e.layer], &grid, e.x, e.y, e.sigma, *a, o.root_sift, isa, &mut d);
            d
        })
        .collect();
    let keypoints = oriented
        .iter()
        .map(|(e, a)| {
            let index = octaves[e.octave].index;
            let f = 2f64.powi(index);
            Keypoint { x: e.x * f, y: e.y * f, scale: e.sigma * f, angle: *a, response: e.response, octave: index }
        })
        .collect();
    Features { keypoints, descriptors }
}

#[cfg(test)]
mod profile;
#[cfg(test)]
mod tests;
