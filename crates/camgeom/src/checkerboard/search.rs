//! The search for the board in one image of the pyramid: candidates, grids, the board window.
//! Positions here are in that image's pixels; the caller maps them to the full image and
//! refines them there.

use super::grow::{self, Grid, GrowParams};
use super::plane::Plane;
use super::saddle::{self, Junction};
use super::select::{self, Judge, Window};
use super::subpix;
use super::tiles::Gradients;
use super::{DetectOptions, NotFound};
use rayon::prelude::*;

/// The board found in one pyramid image: its corners (rows of `w`, `h` rows, in the grid's own
/// order, not yet the output order) and the smoothed image, for the colour of its squares.
pub(crate) struct LevelBoard {
    pub corners: Vec<Vec<[f64; 2]>>,
    pub smooth: Plane,
    pub candidates: usize,
    /// A marked board's origin (column, row) in `corners`, which are then in the marker's frame.
    pub origin: Option<[usize; 2]>,
}

/// Radius of the circle test, pixels: inside the four squares around a corner for squares of 8
/// pixels or more, and wide enough that the smoothing does not blur the sectors together.
fn circle_radius(sigma: f64) -> f64 {
    (2.5 * sigma).max(3.0)
}

/// Finds the candidates of `image` (one level of the pyramid), grows the best grid from them
/// (stopping early at `target` corners; `None`: none, grow from every seed left) and hands it to `judge`, with the number of
/// candidates; returns what `judge` made of it
/// with the smoothed image, whose levels give the colour of the board's squares.
pub(crate) fn with_grid<R>(
    image: &Plane,
    target: Option<usize>,
    options: &DetectOptions,
    judge: impl FnOnce(&Judge<'_>, usize) -> Result<R, NotFound>,
) -> Result<(R, Plane), NotFound> {
    let smooth = image.gaussian(options.sigma);
    // Gradients of the smoothed image: enough for candidates and for growing the grid, whose
    // positions are refined again on the full image.
    let (gx, gy) = smooth.gradients();
    let grad = Gradients { gx, gy };
    let response = super::response::saddle_response(&smooth);
    let threshold = response_threshold(&response);
    let radius = circle_radius(options.sigma);
    let margin = (radius.ceil() as usize + 2).max(4);
    let peaks = super::response::local_maxima(&response, 3, threshold, margin);
    let min_contrast = options.min_contrast as f32;
    // The circle test at each peak, placed to a fraction of a pixel by a parabola through the
    // response (the saddle of the smoothed image, close enough to the corner for its edge lines;
    // grid corners are refined on the full image at the end).
    let mut junctions: Vec<Junction> = peaks
        .par_iter()
        .filter_map(|&(x, y, _)| {
            let [dx, dy] = super::response::peak_offset(&response, x, y);
            saddle::classify(&smooth, x as f64 + dx, y as f64 + dy, radius, min_contrast)
        })
        .collect();
    let candidates = junctions.len();
    if candidates < 4 {
        return Err(NotFound::NoCandidates { candidates });
    }
    let probe = |x: f64, y: f64, spacing: f64| -> Option<Junction> {
        let half = ((0.4 * spacing).floor() as usize).clamp(2, 5);
        let [qx, qy] = subpix::refine(&grad, x, y, half)?;
        let r = radius.min(0.45 * spacing);
        saddle::classify(&smooth, qx, qy, r, min_contrast)
    };
    let params = GrowParams { radius_fraction: 0.4, angle_tolerance: 0.45 };
    let grid = grow::best_grid(&mut junctions, &smooth, params, &probe, target.unwrap_or(candidates), options.max_seeds);
    let out = judge(&Judge { grid: &grid, junctions: &junctions, smooth: &smooth, probe: &probe, min_contrast }, candidates)?;
    Ok((out, smooth))
}

/// Searches `image` (one level of the pyramid) for a board of `cols x rows` inner corners.
pub(crate) fn search(image: &Plane, cols: usize, rows: usize, options: &DetectOptions) -> Result<LevelBoard, NotFound> {
    let ((corners, candidates), smooth) = with_grid(image, Some(cols * rows), options, |judge, candidates| {
        let windows = select::complete_windows(judge.grid, cols, rows);
        let boards: Vec<Window> = windows.iter().copied().filter(|&w| judge.is_whole_board(w, false)).collect();
        let win = match boards.as_slice() {
            [one] => *one,
            _ => return Err(not_found(judge, cols, rows, windows.len(), boards.len(), candidates)),
        };
        Ok((window_corners(judge.grid, judge.junctions, win), candidates))
    })?;
    Ok(LevelBoard { corners, smooth, candidates, origin: None })
}

/// The positions of a window's corners, `win.h` rows of `win.w`, in the grid's own order.
pub(crate) fn window_corners(grid: &Grid, junctions: &[Junction], win: Window) -> Vec<Vec<[f64; 2]>> {
    (0..win.h as i32)
        .map(|j| {
            (0..win.w as i32)
                .map(|i| {
                    let q = &junctions[grid.cells[&(win.i0 + i, win.j0 + j)]];
                    [q.x, q.y]
                })
                .collect()
        })
        .collect()
}

/// The response level that counts as a peak: a small fraction of the strongest responses (a
/// high quantile rather than the maximum, so one outlier pixel does not raise it).
fn response_threshold(response: &Plane) -> f32 {
    // The quantile of every seventh pixel (an odd stride, so not one column of the image): a
    // threshold that need not be exact, at a seventh of the cost.
    let mut positive: Vec<f32> = response.data.iter().step_by(7).copied().filter(|&v| v > 0.0).collect();
    if positive.is_empty() {
        return f32::INFINITY;
    }
    let k = ((positive.len() as f64) * 0.999) as usize;
    let k = k.min(positive.len() - 1);
    let (_, q, _) = positive.select_nth_unstable_by(k, f32::total_cmp);
    // Below 1 grey level per pixel^2 of saddle curvature nothing is a board corner.
    (0.01 * *q).max(0.5)
}

/// Why the grid did not give a board: the size of the largest whole board in it when there is
/// one (a board of another size), else what the grid holds.
fn not_found(judge: &Judge<'_>, cols: usize, rows: usize, windows: usize, bordered: usize, candidates: usize) -> NotFound {
    let grid = judge.grid;
    let oriented = |a: usize, b: usize| {
        if (a <= b) == (cols <= rows) {
            (a, b)
        } else {
            (b, a)
        }
    };
    let Some(big) = select::largest_complete(grid) else {
        return NotFound::GridTooSmall { cols: 0, rows: 0, corners: grid.cells.len(), candidates };
    };
    // The largest complete rectangle, or it with one row or column less on some sides (points
    // past the board's edge that complete squares): the first that is a whole board.
    let mut trims: Vec<Window> = Vec::new();
    for t in 0..16u32 {
        let d = |b: u32| ((t >> b) & 1) as usize;
        let (w, h) = (big.w.saturating_sub(d(0) + d(1)), big.h.saturating_sub(d(2) + d(3)));
        if w >= 2 && h >= 2 {
            trims.push(Window { i0: big.i0 + d(0) as i32, j0: big.j0 + d(2) as i32, w, h });
        }
    }
    trims.sort_by_key(|w| std::cmp::Reverse(w.w * w.h));
    if bordered == 0 {
        if let Some(board) = trims.iter().find(|&&w| judge.is_whole_board(w, true)) {
            if (board.w, board.h) != (cols, rows) && (board.w, board.h) != (rows, cols) {
                let (c, r) = oriented(board.w, board.h);
                return NotFound::WrongSize { cols: c, rows: r, requested: [cols, rows], candidates };
            }
        }
    }
    let (c, r) = oriented(big.w, big.h);
    if windows == 0 {
        NotFound::GridTooSmall { cols: c, rows: r, corners: grid.cells.len(), candidates }
    } else {
        NotFound::NoBorder { cols: c, rows: r, bordered, candidates }
    }
}
