//! Checkerboard detection: the inner corners of a board of known size, with sub-pixel positions
//! in a defined order, or the reason the board was not found.
//!
//! Pipeline, each stage in its own file:
//! 1. [`response`]: a saddle-point response (negative Hessian determinant of the smoothed image)
//!    and its local maxima;
//! 2. [`saddle`]: a circle test keeps the maxima that are X-junctions and measures their two edge
//!    lines (after a first sub-pixel refinement, [`subpix`]);
//! 3. [`grow`]: grids grown from seeds by local consistency (predictions from neighbours only,
//!    edge directions, square colours), so strong lens distortion, oblique views, uneven lighting
//!    and boards without a white margin (whose outer corners are not X-junctions, and are not
//!    needed) are handled;
//! 4. [`select`]: the window of the requested size whose outer ring has the board's border on
//!    all four sides (the board's outer squares just outside it, no row of corners beyond) is
//!    the board; a grown grid larger than the board (saddle-like points past its edge) or a board
//!    larger than requested gives no such window or several, and the view is refused with the
//!    size of the whole board found where there is one;
//! 5. the board's corners are refined to sub-pixel accuracy by gradient orthogonality
//!    ([`subpix`]) and ordered by the rule of [`order`].
//!
//! A board with OpenCV's marker ([`detect_marked`]) replaces steps 4 and 5's order: the largest
//! complete grid is the view and the marker's three dots order it ([`marked`]).
//!
//! Pixel convention: (0, 0) is the centre of the top-left pixel, x right, y down.

mod cell_map;
mod grow;
pub(crate) mod local_homography;
mod marked;
mod order;
pub(crate) mod plane;
mod response;
mod saddle;
mod search;
mod select;
pub(crate) mod subpix;
pub(crate) mod tiles;

use crate::error::{Error, Result};
use plane::Plane;
use rayon::prelude::*;
use tiles::{GradientField, TiledGradients};

/// A borrowed 8-bit grayscale image, row-major, `width * height` bytes, no padding.
#[derive(Debug, Clone, Copy)]
pub struct GrayImage<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
}

impl<'a> GrayImage<'a> {
    /// Checked constructor: `data.len() == width * height`, both at least 16 pixels.
    pub fn new(data: &'a [u8], width: usize, height: usize) -> Result<Self> {
        if width < 16 || height < 16 {
            return Err(Error::invalid("image", format!("expected at least 16 x 16 pixels, got {width} x {height}")));
        }
        if data.len() != width * height {
            return Err(Error::invalid("image", format!("expected {width} x {height} = {} bytes, got {}", width * height, data.len())));
        }
        Ok(GrayImage { data, width, height })
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn height(&self) -> usize {
        self.height
    }

    /// The pixels, row-major.
    pub fn data(&self) -> &'a [u8] {
        self.data
    }
}

/// Options of [`detect`]; `Default` suits boards whose squares are 8 pixels or more.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectOptions {
    /// Gaussian smoothing of the corner response, pixels (default 1.5). Larger for blurred or
    /// noisy images with big squares; it must stay below about a fifth of the square size.
    pub sigma: f64,
    /// Least contrast of a corner: mean absolute deviation from the local mid level on a circle
    /// around it, grey levels (default 5).
    pub min_contrast: f64,
    /// Half-size of the sub-pixel refinement window, pixels; `None` (default) adapts it to the
    /// local square size: 0.4 of the distance to the nearest neighbouring corner, at most 5
    /// (Bouguet's toolbox default is 5, an 11 x 11 window).
    pub refine_half_window: Option<usize>,
    /// How many seed corners to grow grids from before giving up (default 60).
    pub max_seeds: usize,
}

impl Default for DetectOptions {
    fn default() -> Self {
        DetectOptions { sigma: 1.5, min_contrast: 5.0, refine_half_window: None, max_seeds: 60 }
    }
}

impl DetectOptions {
    fn validate(&self) -> Result<()> {
        if !(self.sigma.is_finite() && (0.5..=10.0).contains(&self.sigma)) {
            return Err(Error::invalid("sigma", format!("expected a value in [0.5, 10] pixels, got {}", self.sigma)));
        }
        if !(self.min_contrast.is_finite() && self.min_contrast >= 0.0) {
            return Err(Error::invalid("min_contrast", format!("expected a finite value >= 0, got {}", self.min_contrast)));
        }
        if let Some(h) = self.refine_half_window {
            if !(1..=30).contains(&h) {
                return Err(Error::invalid("refine_half_window", format!("expected 1 to 30 pixels, got {h}")));
            }
        }
        if self.max_seeds == 0 {
            return Err(Error::invalid("max_seeds", "expected at least 1, got 0"));
        }
        Ok(())
    }
}

/// A detected board.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// The `inner_cols * inner_rows` inner corners, pixels ((0, 0) = centre of the top-left
    /// pixel), row-major: corner k is column k % inner_cols of row k / inner_cols. Corner 0 and
    /// the directions follow the rule documented at [`detect`] ("Corner order").
    pub corners: Vec<[f64; 2]>,
    pub inner_cols: usize,
    pub inner_rows: usize,
    /// How many X-junction candidates the image had (a diagnostic).
    pub candidates: usize,
    /// [`detect_marked`]'s origin: (column, row) in the grid of the marker's origin corner;
    /// `None` for [`detect`].
    pub origin: Option<[usize; 2]>,
}

/// Why a board was not found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum NotFound {
    /// Fewer than 4 X-junctions in the whole image (blank, noise, no board).
    NoCandidates { candidates: usize },
    /// The largest consistent grid is smaller than the board asked for: its largest complete
    /// rectangle has `cols x rows` corners (`corners` in the whole grid).
    GridTooSmall { cols: usize, rows: usize, corners: usize, candidates: usize },
    /// A whole board of another size: a complete grid of `cols x rows` inner corners with the
    /// board's border on all four sides (oriented like the request: `cols <= rows` when the
    /// requested cols <= rows), where `requested` (cols, rows) were asked for.
    WrongSize { cols: usize, rows: usize, requested: [usize; 2], candidates: usize },
    /// A grid of `cols x rows` corners holds the requested size, but `bordered` (0, or 2 and
    /// more) of its windows of that size show the board's border on all four sides: the board is
    /// larger than asked or its edge is hidden, or the choice is ambiguous.
    NoBorder { cols: usize, rows: usize, bordered: usize, candidates: usize },
    /// A grid of `cols x rows` corners whose squares hold `dots` marker dots, not OpenCV's three
    /// in an L ([`detect_marked`]).
    NoMarker { cols: usize, rows: usize, dots: usize, candidates: usize },
    /// A corner of the grid could not be refined (window off the image or no two edges);
    /// `index` counts row-major in the grid as found, before ordering.
    RefinementFailed { index: usize, candidates: usize },
    /// The refined corners do not form a smooth grid (a corner off its row or column, or two
    /// corners run together), at corner `index` (row-major in the grid as found).
    Inconsistent { index: usize, candidates: usize },
}

impl NotFound {
    /// How many X-junction candidates the image had (a diagnostic).
    pub fn candidates(&self) -> usize {
        match *self {
            NotFound::NoCandidates { candidates }
            | NotFound::GridTooSmall { candidates, .. }
            | NotFound::WrongSize { candidates, .. }
            | NotFound::NoBorder { candidates, .. }
            | NotFound::NoMarker { candidates, .. }
            | NotFound::RefinementFailed { candidates, .. }
            | NotFound::Inconsistent { candidates, .. } => candidates,
        }
    }
}

impl std::fmt::Display for NotFound {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            NotFound::NoCandidates { candidates } => {
                write!(f, "no board: only {candidates} checkerboard-corner candidates in the image")
            }
            NotFound::GridTooSmall { cols, rows, corners, candidates } => write!(
                f,
                "grid too small: the largest consistent grid has {cols} x {rows} complete inner corners \
                 ({corners} in the grid, {candidates} candidates)"
            ),
            NotFound::WrongSize { cols, rows, requested: [c, r], .. } => write!(
                f,
                "wrong size: found {cols} x {rows} inner corners (a whole board, its border on all four sides), \
                 not the requested {c} x {r}"
            ),
            NotFound::NoBorder { cols, rows, bordered: 0, .. } => write!(
                f,
                "no board edge: a grid of {cols} x {rows} inner corners holds the requested size, but no part \
                 of it that size shows the board's border on all four sides (a larger board, or its edge hidden)"
            ),
            NotFound::NoBorder { cols, rows, bordered, .. } => write!(
                f,
                "ambiguous: {bordered} parts of a grid of {cols} x {rows} inner corners each look like a whole \
                 board of the requested size"
            ),
            NotFound::NoMarker { cols, rows, dots, .. } => write!(
                f,
                "no marker: a grid of {cols} x {rows} inner corners, but {dots} of its squares hold a dot \
                 (OpenCV's marker is three, in an L)"
            ),
            NotFound::RefinementFailed { index, .. } => {
                write!(f, "sub-pixel refinement failed at grid corner {index} (too close to the image border?)")
            }
            NotFound::Inconsistent { index, .. } => {
                write!(f, "inconsistent grid: refined corner {index} is off its row or column")
            }
        }
    }
}

/// Finds the inner corners of a checkerboard with `inner_cols x inner_rows` inner corners (for a
/// board of (inner_cols + 1) x (inner_rows + 1) squares; either way round: the board may appear
/// in any orientation, and the output always has `inner_rows` rows of `inner_cols` corners).
///
/// # Corner order
/// Row-major from corner 0; rows run along the board's `inner_cols` direction. The orientation:
/// the row direction turned clockwise on screen gives the column direction (as x and y); corner
/// 0 is the one whose square diagonally inward (corners 0, 1, cols, cols + 1) is dark. When
/// `inner_cols + inner_rows` is odd this fixes the order on the board, the same in every view;
/// when it is even the board is symmetric under a half turn and corner 0 is taken nearest the
/// image's top-left (smallest x + y).
///
/// Returns `Err` for bad arguments (pattern smaller than 2 x 2, bad options), `Ok(Err(reason))`
/// when the board is not found.
pub fn detect(
    image: &GrayImage<'_>,
    inner_cols: usize,
    inner_rows: usize,
    options: &DetectOptions,
) -> Result<std::result::Result<Detection, NotFound>> {
    if inner_cols < 2 || inner_rows < 2 {
        return Err(Error::invalid("pattern_size", format!("expected at least 2 x 2 inner corners, got {inner_cols} x {inner_rows}")));
    }
    options.validate()?;
    Ok(find(image, options, |plane| search::search(plane, inner_cols, inner_rows, options), Some([inner_cols, inner_rows])))
}

/// Finds a checkerboard with OpenCV's marker (three dots in an L, [`marked`]'s layout) and
/// returns the largest complete grid of inner corners that holds it, of whatever size (the board
/// may be partly hidden or run past the image), row-major in the marker's frame (as
/// `cv2.findChessboardCornersSB` with `CALIB_CB_MARKER | CALIB_CB_LARGER` orders it: columns
/// from the L's corner square towards one arm, rows towards the other, the column direction
/// turned counter-clockwise on screen giving the row direction), with the origin corner's
/// (column, row) in [`Detection::origin`]: corner (c, r) of the grid is board corner
/// (c - origin[0], r - origin[1]) of the marker's frame in every view.
///
/// Returns `Err` for bad options, `Ok(Err(reason))` when no marked grid is found.
pub fn detect_marked(image: &GrayImage<'_>, options: &DetectOptions) -> Result<std::result::Result<Detection, NotFound>> {
    options.validate()?;
    Ok(find(image, options, |plane| marked::search(plane, options), None))
}

/// Pyramid levels to search, coarsest first: level `l` has 2^-l times the image's size (level
/// -1 is the image doubled). The search starts where the shorter side is still 200 pixels or
/// more (boards there have squares of 8 pixels and more at that level in most photographs) and
/// goes finer only while the board is not found. The image itself finds squares down to 4.5
/// pixels; the doubled image adds squares of 3.5 to 4.5 pixels without blur (to about a pixel)
/// at four times the image's cost, three quarters of a refusal's time in an 800 x 640
/// photograph: it is searched only in images with no coarser level (shorter side under 400
/// pixels, up to 2 megapixels), where a board's squares are that small most often.
fn levels(width: usize, height: usize) -> Vec<i32> {
    let short = width.min(height);
    let mut top = 0;
    while short >> (top + 1) >= 200 {
        top += 1;
    }
    let mut out: Vec<i32> = (0..=top).rev().collect();
    if top == 0 && width * height <= 2_000_000 {
        out.push(-1);
    }
    out
}

/// How much a reason says (the one kept when every level fails): a whole board of another size,
/// then a grid holding the requested size, then the largest grid, then the most candidates.
fn informativeness(reason: &NotFound) -> (u8, usize) {
    match *reason {
        NotFound::WrongSize { .. } => (6, 0),
        NotFound::Inconsistent { .. } => (5, 0),
        NotFound::NoBorder { .. } | NotFound::NoMarker { .. } => (4, 0),
        NotFound::RefinementFailed { .. } => (3, 0),
        NotFound::GridTooSmall { corners, .. } => (2, corners),
        NotFound::NoCandidates { candidates } => (1, candidates),
    }
}

/// The pyramid search with `search` at each level; `size` (cols, rows) orders the corners by
/// [`order`], `None` keeps the order `search` gave (a marked board's).
fn find(
    image: &GrayImage<'_>,
    options: &DetectOptions,
    search: impl Fn(&Plane) -> std::result::Result<search::LevelBoard, NotFound>,
    size: Option<[usize; 2]>,
) -> std::result::Result<Detection, NotFound> {
    let (w, h) = (image.width, image.height);
    // Gradients of the full image for the final refinement, lightly smoothed (enough to tame
    // pixel noise, little enough to keep the edges sharp near the corner), computed only around
    // the corners that are refined.
    let full = TiledGradients::new(image.data, w, h, 1.0);
    let plan = levels(w, h);
    // The coarser levels, each from the one below it: halves[k] is level k + 1.
    let mut halves: Vec<Plane> = Vec::new();
    for _ in 0..plan[0].max(0) {
        halves.push(match halves.last() {
            None => Plane::half_of_u8(image.data, w, h),
            Some(p) => p.half(),
        });
    }
    let mut best: Option<NotFound> = None;
    let mut full_plane: Option<Plane> = None;
    for level in plan {
        let doubled;
        let plane = match level {
            l if l > 0 => &halves[l as usize - 1],
            0 => full_plane.insert(Plane::from_u8(image.data, w, h)),
            _ => {
                doubled = full_plane.get_or_insert_with(|| Plane::from_u8(image.data, w, h)).double();
                &doubled
            }
        };
        let outcome = search(plane).and_then(|board| finish(&full, board, level, size, options));
        match outcome {
            Ok(d) => return Ok(d),
            // A whole board of another size at a coarse level may be the requested board whose
            // squares are too small there (rows merged, a 9 x 6 board of 8-pixel squares read as
            // 7 x 4 at half size): the finer levels decide, the reason is kept.
            Err(reason) => {
                if best.as_ref().is_none_or(|b| informativeness(&reason) > informativeness(b)) {
                    best = Some(reason);
                }
            }
        }
    }
    Err(best.expect("at least one level is searched"))
}

/// Maps the corners found at `level` to the full image, refines them there, checks that they
/// still form a grid, and orders them.
fn finish(
    full: &TiledGradients<'_>,
    board: search::LevelBoard,
    level: i32,
    size: Option<[usize; 2]>,
    options: &DetectOptions,
) -> std::result::Result<Detection, NotFound> {
    let candidates = board.candidates;
    let s = 2f64.powi(level);
    let to_full = |p: [f64; 2]| [s * p[0] + 0.5 * (s - 1.0), s * p[1] + 0.5 * (s - 1.0)];
    let to_level = |p: [f64; 2]| [(p[0] - 0.5 * (s - 1.0)) / s, (p[1] - 0.5 * (s - 1.0)) / s];
    let coarse: Vec<Vec<[f64; 2]>> = board.corners.iter().map(|row| row.iter().map(|&p| to_full(p)).collect()).collect();
    let refined =
        refine_grid(full, &coarse, options.refine_half_window).map_err(|index| NotFound::RefinementFailed { index, candidates })?;
    if let Some(index) = select::inconsistent(&refined) {
        return Err(NotFound::Inconsistent { index, candidates });
    }
    let Some([cols, rows]) = size else {
        let (cols, rows) = (refined[0].len(), refined.len());
        let corners = refined.into_iter().flatten().collect();
        return Ok(Detection { corners, inner_cols: cols, inner_rows: rows, candidates, origin: board.origin });
    };
    // A square is dark if its centre is below the level at its corners, which is the local mid
    // level between dark and bright (uneven lighting does not matter).
    let smooth = &board.smooth;
    let dark = |q: [[f64; 2]; 4]| {
        let at = |p: [f64; 2]| {
            let [x, y] = to_level(p);
            smooth.sample(x, y)
        };
        let centre = [0.25 * q.iter().map(|p| p[0]).sum::<f64>(), 0.25 * q.iter().map(|p| p[1]).sum::<f64>()];
        at(centre) < 0.25 * q.iter().map(|&p| at(p)).sum::<f32>()
    };
    let corners = order::order(&refined, cols, rows, &dark);
    Ok(Detection { corners, inner_cols: cols, inner_rows: rows, candidates, origin: None })
}

/// Final refinement of every grid corner, in parallel, with a window adapted to the local
/// spacing unless one is given; `Err(k)` names the first corner that failed (row-major).
fn refine_grid(grad: &impl GradientField, coarse: &[Vec<[f64; 2]>], half: Option<usize>) -> std::result::Result<Vec<Vec<[f64; 2]>>, usize> {
    let h = coarse.len();
    let w = coarse[0].len();
    let flat: Vec<(usize, usize)> = (0..h).flat_map(|j| (0..w).map(move |i| (i, j))).collect();
    let refined: Vec<Option<[f64; 2]>> = flat
        .par_iter()
        .map(|&(i, j)| {
            let p = coarse[j][i];
            let mut nearest = f64::INFINITY;
            for (di, dj) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
                let (ni, nj) = (i as i64 + di, j as i64 + dj);
                if ni >= 0 && nj >= 0 && (ni as usize) < w && (nj as usize) < h {
                    let q = coarse[nj as usize][ni as usize];
                    nearest = nearest.min((q[0] - p[0]).hypot(q[1] - p[1]));
                }
            }
            let half = half.unwrap_or_else(|| ((0.4 * nearest).floor() as usize).clamp(2, 5));
            // Near the image border the window shrinks to fit (down to 5 x 5 pixels).
            let room = p[0].min(p[1]).min(grad.width() as f64 - 1.0 - p[0]).min(grad.height() as f64 - 1.0 - p[1]);
            let half = half.min(((room - 2.0).floor().max(2.0)) as usize);
            subpix::refine(grad, p[0], p[1], half)
        })
        .collect();
    let mut out = vec![vec![[0.0; 2]; w]; h];
    for (k, (&(i, j), r)) in flat.iter().zip(refined).enumerate() {
        out[j][i] = r.ok_or(k)?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A board of (cols + 1) x (rows + 1) squares of `square` pixels with no white margin,
    /// rotated by `angle` about its origin at `offset`, on a grey background, 4 x 4 supersampled
    /// and rounded to u8; returns the image and its true inner corners, row-major.
    fn render(cols: usize, rows: usize, square: f64, angle: f64, offset: [f64; 2], w: usize, h: usize) -> (Vec<u8>, Vec<[f64; 2]>) {
        let (c, s) = (angle.cos(), angle.sin());
        let to_board = |x: f64, y: f64| {
            let (dx, dy) = (x - offset[0], y - offset[1]);
            ((c * dx + s * dy) / square, (-s * dx + c * dy) / square)
        };
        let mut img = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0f64;
                for sy in 0..4 {
                    for sx in 0..4 {
                        let (bx, by) = to_board(x as f64 - 0.375 + 0.25 * sx as f64, y as f64 - 0.375 + 0.25 * sy as f64);
                        let inside = bx >= 0.0 && by >= 0.0 && bx < (cols + 1) as f64 && by < (rows + 1) as f64;
                        acc += if !inside {
                            120.0
                        } else if (bx.floor() + by.floor()) as i64 % 2 == 0 {
                            30.0
                        } else {
                            220.0
                        };
                    }
                }
                img[y * w + x] = (acc / 16.0).round() as u8;
            }
        }
        let corners = (0..rows)
            .flat_map(|j| (0..cols).map(move |i| (i, j)))
            .map(|(i, j)| {
                let (bx, by) = ((i + 1) as f64 * square, (j + 1) as f64 * square);
                [offset[0] + c * bx - s * by, offset[1] + s * bx + c * by]
            })
            .collect();
        (img, corners)
    }

    #[test]
    fn finds_a_rotated_board_without_margin_in_the_defined_order() {
        let (w, h) = (220, 180);
        let (img, truth) = render(7, 4, 18.0, 0.25, [50.0, 20.0], w, h);
        let image = GrayImage::new(&img, w, h).unwrap();
        let d = detect(&image, 7, 4, &DetectOptions::default()).unwrap().expect("found");
        assert_eq!(d.corners.len(), 28);
        // The board's first square (from the origin corner) is dark and the rows run along
        // board x with the handedness of the image axes, so the order is the rendered one.
        // Unblurred edges rendered with 4 x 4 supersampling (coverage in steps of 1/16) and u8
        // rounding: up to 0.07 px measured; blurred, finely rendered boards reach < 0.05 px
        // (tests/test_checkerboard.py).
        for (p, t) in d.corners.iter().zip(&truth) {
            assert!((p[0] - t[0]).hypot(p[1] - t[1]) < 0.1, "{p:?} vs {t:?}");
        }
    }

    #[test]
    fn not_found_reasons_and_bad_arguments() {
        let blank = vec![128u8; 100 * 80];
        let image = GrayImage::new(&blank, 100, 80).unwrap();
        let r = detect(&image, 5, 4, &DetectOptions::default()).unwrap();
        assert!(matches!(r, Err(NotFound::NoCandidates { .. })), "{r:?}");
        let (img, _) = render(7, 4, 18.0, 0.25, [50.0, 20.0], 220, 180);
        let image = GrayImage::new(&img, 220, 180).unwrap();
        // A whole board of another size is named, larger or smaller than the request, and
        // oriented like it.
        let r = detect(&image, 9, 6, &DetectOptions::default()).unwrap();
        assert!(matches!(r, Err(NotFound::WrongSize { cols: 7, rows: 4, requested: [9, 6], .. })), "{r:?}");
        let r = detect(&image, 3, 5, &DetectOptions::default()).unwrap();
        assert!(matches!(r, Err(NotFound::WrongSize { cols: 4, rows: 7, .. })), "{r:?}");
        assert!(r.unwrap_err().to_string().contains("found 4 x 7 inner corners"));
        // Half the board hidden: the grid is not a whole board, and too small.
        let mut half = img.clone();
        for row in half.chunks_mut(220) {
            row[110..].fill(120);
        }
        let image = GrayImage::new(&half, 220, 180).unwrap();
        let r = detect(&image, 7, 4, &DetectOptions::default()).unwrap();
        assert!(matches!(r, Err(NotFound::GridTooSmall { .. })), "{r:?}");
        assert!(GrayImage::new(&blank, 100, 81).is_err());
        assert!(detect(&image, 1, 4, &DetectOptions::default()).is_err());
        let bad = DetectOptions { sigma: f64::NAN, ..DetectOptions::default() };
        assert!(detect(&image, 7, 4, &bad).is_err());
    }
}
