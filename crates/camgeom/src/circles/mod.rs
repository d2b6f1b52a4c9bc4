//! Circle-grid detection (symmetric and asymmetric grids, as OpenCV's `findCirclesGrid`): the
//! circles' centres with sub-pixel positions in OpenCV's order, or the reason the grid was not
//! found.
//!
//! Pipeline, each stage in its own file:
//! 1. [`blobs`]: dark (or light) regions at a ladder of thresholds, kept where they are filled
//!    ellipses found at two thresholds or more;
//! 2. [`lattice`]: lattices grown from seed blobs by local prediction (perspective and lens
//!    distortion bend them, clutter does not join them), and the one window of the requested
//!    pattern in a lattice whose sides have no more of the grid beyond them;
//! 3. [`centre`]: each circle's centre refined as the centroid of its contrast against a local
//!    background plane (unbiased by blur, noise and uneven light).
//!
//! Pixel convention: (0, 0) is the centre of the top-left pixel, x right, y down.

mod blobs;
mod centre;
mod lattice;

use crate::checkerboard::GrayImage;
use crate::error::{Error, Result};
use lattice::{Node, Placement, Shape};
use rayon::prelude::*;

/// The two layouts of OpenCV's circle grids.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GridKind {
    /// `cols x rows` circles on a square lattice: point (j, i) at board (j, i) * spacing
    /// (`CALIB_CB_SYMMETRIC_GRID`).
    Symmetric,
    /// `rows` rows of `cols` circles, every other row shifted by half a step: point (j, i) at
    /// board ((2 j + i % 2), i) * spacing (`CALIB_CB_ASYMMETRIC_GRID`; OpenCV's sample pattern
    /// is 4 x 11).
    Asymmetric,
}

/// Whether the circles are darker or lighter than the board around them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BlobColor {
    Dark,
    Light,
}

/// Options of [`detect`]; `Default` suits dark circles of 8 pixels of area and more.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircleGridOptions {
    /// Dark circles on a light board (default, as OpenCV's blob detector) or light on dark.
    pub blob_color: BlobColor,
    /// Least area of a circle, pixels (default 8: a disc of radius 1.6).
    pub min_area: f64,
    /// Largest area of a circle, pixels; `None` (default) is a sixteenth of the image.
    pub max_area: Option<f64>,
    /// Least ratio of a circle's smaller to larger second moment (default 0.1: a circle seen up
    /// to 70 degrees from its normal, where the ratio is cos^2).
    pub min_inertia: f64,
}

impl Default for CircleGridOptions {
    fn default() -> Self {
        CircleGridOptions { blob_color: BlobColor::Dark, min_area: 8.0, max_area: None, min_inertia: 0.1 }
    }
}

impl CircleGridOptions {
    fn validate(&self) -> Result<()> {
        if !(self.min_area.is_finite() && self.min_area >= 1.0) {
            return Err(Error::invalid("min_area", format!("expected a finite area >= 1 pixel, got {}", self.min_area)));
        }
        if let Some(a) = self.max_area {
            if !(a.is_finite() && a >= self.min_area) {
                return Err(Error::invalid("max_area", format!("expected a finite area >= min_area ({}), got {a}", self.min_area)));
            }
        }
        if !(self.min_inertia.is_finite() && (0.0..=1.0).contains(&self.min_inertia)) {
            return Err(Error::invalid("min_inertia", format!("expected a value in [0, 1], got {}", self.min_inertia)));
        }
        Ok(())
    }
}

/// A detected circle grid.
#[derive(Debug, Clone, PartialEq)]
pub struct CircleGrid {
    /// The `cols * rows` circle centres, pixels ((0, 0) = centre of the top-left pixel),
    /// row-major in OpenCV's order (see [`detect`]).
    pub centres: Vec<[f64; 2]>,
    pub cols: usize,
    pub rows: usize,
    /// How many blobs the image had (a diagnostic).
    pub blobs: usize,
}

/// Why a circle grid was not found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum NotFound {
    /// Fewer than 4 circle-like blobs in the image.
    NoBlobs { blobs: usize },
    /// The largest lattice of circles has `circles` of them, spanning `cols x rows` steps of its
    /// own lattice, and holds no whole grid of the requested size.
    GridTooSmall { circles: usize, cols: usize, rows: usize, blobs: usize },
    /// A whole grid of another size: `cols x rows` circles (oriented like the request), where
    /// `requested` (cols, rows) were asked for.
    WrongSize { cols: usize, rows: usize, requested: [usize; 2], blobs: usize },
    /// A lattice of `circles` circles holds `windows` different grids of the requested size (a
    /// larger grid), or the requested size with more of the grid just beyond one side.
    Ambiguous { circles: usize, windows: usize, blobs: usize },
    /// The centre of circle `index` (in the output order) could not be refined: too near the
    /// image border or without contrast.
    RefinementFailed { index: usize, blobs: usize },
}

impl NotFound {
    /// How many blobs the image had (a diagnostic).
    pub fn blobs(&self) -> usize {
        match *self {
            NotFound::NoBlobs { blobs }
            | NotFound::GridTooSmall { blobs, .. }
            | NotFound::WrongSize { blobs, .. }
            | NotFound::Ambiguous { blobs, .. }
            | NotFound::RefinementFailed { blobs, .. } => blobs,
        }
    }
}

impl std::fmt::Display for NotFound {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            NotFound::NoBlobs { blobs } => write!(f, "no grid: only {blobs} circle-like blobs in the image"),
            NotFound::GridTooSmall { circles, cols, rows, .. } => write!(
                f,
                "grid too small: the largest lattice of circles has {circles} circles (spanning {cols} x {rows} lattice steps) \
                 and holds no whole grid of the requested size"
            ),
            NotFound::WrongSize { cols, rows, requested: [c, r], .. } => {
                write!(f, "wrong size: found a whole grid of {cols} x {rows} circles, not the requested {c} x {r}")
            }
            NotFound::Ambiguous { circles, windows: 0, .. } => write!(
                f,
                "no grid edge: a lattice of {circles} circles holds the requested size, but the grid goes on past its sides \
                 (a larger grid, or its edge hidden)"
            ),
            NotFound::Ambiguous { circles, windows, .. } => {
                write!(f, "ambiguous: a lattice of {circles} circles holds {windows} grids of the requested size (a larger grid)")
            }
            NotFound::RefinementFailed { index, .. } => {
                write!(f, "the centre of circle {index} could not be measured (too close to the image border?)")
            }
        }
    }
}

/// Finds a grid of `cols x rows` circles (`kind`: symmetric or asymmetric, OpenCV's pattern
/// size convention: `cols` circles per row, `rows` rows; the grid may appear in any orientation).
///
/// # Order (OpenCV's, so results compare point for point with `cv2.findCirclesGrid`)
/// Row-major, `rows` rows of `cols`. Asymmetric grid: the row direction turned clockwise on
/// screen gives the column direction; with an odd number of rows this fixes every point (the
/// pattern has no symmetry), with an even number the grid is symmetric under a half turn and
/// point 0 is the one nearest the image's top-left (smallest x + y). Symmetric grid: the rows and
/// the columns both run towards the image's bottom-right (each direction has a positive x + y
/// component), so point 0 is at the top-left and the order may be the mirror image of the board
/// (OpenCV's order; a mirrored planar board is the board turned over, still a valid view); a
/// square grid takes the unmirrored one of its two such orders.
///
/// # Centres
/// Each centre is the centroid of the circle's image. Under perspective that is not the image of
/// the circle's centre: the nearer half of a tilted circle looks larger, moving the centroid by
/// up to about (r/Z)^2 * tan(tilt) * f for a circle of radius r at depth Z (hundredths of a pixel
/// for board circles a few percent of their distance in size), as with OpenCV.
///
/// Returns `Err` for bad arguments, `Ok(Err(reason))` when the grid is not found.
pub fn detect(
    image: &GrayImage<'_>,
    cols: usize,
    rows: usize,
    kind: GridKind,
    options: &CircleGridOptions,
) -> Result<std::result::Result<CircleGrid, NotFound>> {
    if cols < 2 || rows < 2 {
        return Err(Error::invalid("pattern_size", format!("expected at least 2 x 2 circles, got {cols} x {rows}")));
    }
    if cols.saturating_mul(rows) > 1_000_000 {
        return Err(Error::invalid("pattern_size", format!("expected at most 10^6 circles, got {cols} x {rows}")));
    }
    options.validate()?;
    Ok(find(image, cols, rows, kind, options))
}

fn find(
    image: &GrayImage<'_>,
    cols: usize,
    rows: usize,
    kind: GridKind,
    options: &CircleGridOptions,
) -> std::result::Result<CircleGrid, NotFound> {
    let (w, h) = (image.width(), image.height());
    let data = image.data();
    let dark = options.blob_color == BlobColor::Dark;
    let filter = blobs::BlobFilter {
        min_area: options.min_area,
        max_area: options.max_area.unwrap_or((w * h) as f64 / 16.0),
        min_inertia: options.min_inertia,
    };
    let regions = blobs::detect(data, w, h, dark, &filter);
    let count = regions.len();
    if count < 4 {
        return Err(NotFound::NoBlobs { blobs: count });
    }
    let nodes: Vec<Node> = regions.iter().map(|r| Node { centre: r.centre, radius: r.radius() }).collect();
    let shape = match kind {
        GridKind::Symmetric => Shape::Symmetric,
        GridKind::Asymmetric => Shape::Asymmetric,
    };
    let mut lattices = lattice::grow_all(&nodes, cols * rows);
    lattices.sort_by_key(|l| std::cmp::Reverse(l.cells.len()));
    let mut reason: Option<NotFound> = None;
    let keep = |r: NotFound, reason: &mut Option<NotFound>| {
        let rank = |r: &NotFound| match r {
            NotFound::WrongSize { .. } => 4,
            NotFound::RefinementFailed { .. } => 3,
            NotFound::Ambiguous { .. } => 2,
            _ => 1,
        };
        if reason.as_ref().is_none_or(|old| rank(&r) > rank(old)) {
            *reason = Some(r);
        }
    };
    for lat in &lattices {
        // A window of the pattern needs as many blobs as it has points.
        let placement = if lat.cells.len() < cols * rows { Placement::None } else { lattice::place(lat, shape, cols, rows) };
        match placement {
            Placement::One(orderings) => {
                let order = choose(&orderings, &nodes, shape, cols, rows);
                match refine(data, w, h, &regions, &order, dark) {
                    Ok(centres) => return Ok(CircleGrid { centres, cols, rows, blobs: count }),
                    Err(index) => keep(NotFound::RefinementFailed { index, blobs: count }, &mut reason),
                }
            }
            Placement::Several { windows } => keep(NotFound::Ambiguous { circles: lat.cells.len(), windows, blobs: count }, &mut reason),
            Placement::None => match lattice::whole_sizes(lat, shape) {
                sizes if !sizes.is_empty() && !sizes.contains(&(cols, rows)) && lat.cells.len() > 4 => {
                    // Named the way round the request is (cols <= rows or not).
                    let &(c, r) = sizes.iter().find(|&&(c, r)| (c <= r) == (cols <= rows)).unwrap_or(&sizes[0]);
                    keep(NotFound::WrongSize { cols: c, rows: r, requested: [cols, rows], blobs: count }, &mut reason)
                }
                _ if lat.cells.len() >= cols * rows => {
                    keep(NotFound::Ambiguous { circles: lat.cells.len(), windows: 0, blobs: count }, &mut reason)
                }
                _ => {
                    let (c, r) = lattice::extent(lat);
                    keep(NotFound::GridTooSmall { circles: lat.cells.len(), cols: c, rows: r, blobs: count }, &mut reason)
                }
            },
        }
    }
    Err(reason.unwrap_or(NotFound::GridTooSmall { circles: 0, cols: 0, rows: 0, blobs: count }))
}

/// The ordering of OpenCV's rule among those the pattern's symmetries allow (see [`detect`]).
fn choose(orderings: &[Vec<usize>], nodes: &[Node], shape: Shape, cols: usize, rows: usize) -> Vec<usize> {
    let key = |order: &Vec<usize>| {
        let p = |k: usize| nodes[order[k]].centre;
        let (mut r, mut c) = ([0.0f64; 2], [0.0f64; 2]);
        for i in 0..rows {
            let (a, b) = (p(i * cols), p(i * cols + cols - 1));
            r = [r[0] + b[0] - a[0], r[1] + b[1] - a[1]];
        }
        for j in 0..cols {
            let (a, b) = (p(j), p((rows - 1) * cols + j));
            c = [c[0] + b[0] - a[0], c[1] + b[1] - a[1]];
        }
        let cross = r[0] * c[1] - r[1] * c[0] > 0.0;
        let down_right = |v: [f64; 2]| (v[0] + v[1]) / v[0].hypot(v[1]).max(1e-12);
        match shape {
            Shape::Symmetric => {
                let both = down_right(r) > 0.0 && down_right(c) > 0.0;
                (both, cross, down_right(r).min(down_right(c)))
            }
            Shape::Asymmetric => (cross, true, -(p(0)[0] + p(0)[1])),
        }
    };
    orderings
        .iter()
        .max_by(|a, b| {
            let (ka, kb) = (key(a), key(b));
            (ka.0, ka.1).cmp(&(kb.0, kb.1)).then(ka.2.total_cmp(&kb.2))
        })
        .expect("a placement has at least one ordering")
        .clone()
}

/// The refined centres of the grid's blobs in `order`, in parallel; `Err(k)` for the first that
/// could not be refined.
fn refine(
    data: &[u8],
    w: usize,
    h: usize,
    regions: &[blobs::Region],
    order: &[usize],
    dark: bool,
) -> std::result::Result<Vec<[f64; 2]>, usize> {
    let out: Vec<Option<[f64; 2]>> = order
        .par_iter()
        .map(|&b| {
            let r = &regions[b];
            // The nearest other blob, in units of this blob's outline.
            let [a, bm, c] = r.moments;
            let det = a * c - bm * bm;
            let room = regions
                .iter()
                .enumerate()
                .filter(|&(i, _)| i != b)
                .map(|(_, o)| {
                    let (dx, dy) = (o.centre[0] - r.centre[0], o.centre[1] - r.centre[1]);
                    ((c * dx * dx - 2.0 * bm * dx * dy + a * dy * dy) / det / 4.0).sqrt()
                })
                .fold(f64::INFINITY, f64::min);
            centre::refine(data, w, h, r, room, dark)
        })
        .collect();
    out.into_iter().enumerate().map(|(k, c)| c.ok_or(k)).collect()
}
