//! ChArUco boards (OpenCV's `cv2.aruco.CharucoBoard`): a chessboard whose white squares hold
//! ArUco markers, so each corner seen is known by its id even on a partial view.
//!
//! Board frame (OpenCV's, from 4.6 on): x along the `squares_x` columns, y along the rows (down
//! on the printed board), z = 0, in square units; square (0, 0) at the top-left is black and the
//! markers fill the white squares (x + y odd) in row-major order, ids 0, 1, ...; chessboard corner
//! `id` is the inner corner (id % (squares_x - 1) + 1, id / (squares_x - 1) + 1).
//!
//! OpenCV before 4.6 drew boards with an even number of rows the other way (square (0, 0) white,
//! the markers in the squares x + y even, same ids and corner ids); `legacy` reads those
//! (OpenCV's `CharucoBoard.setLegacyPattern(True)`). Boards with an odd number of rows are the
//! same either way.

use super::{detect_markers, Dictionary, Marker, MarkerOptions};
use crate::checkerboard::local_homography::LocalHomography;
use crate::checkerboard::subpix;
use crate::checkerboard::tiles::TiledGradients;
use crate::checkerboard::GrayImage;
use crate::error::{Error, Result};

/// A ChArUco board's layout.
#[derive(Debug, Clone, Copy)]
pub struct CharucoBoard {
    pub squares_x: usize,
    pub squares_y: usize,
    /// The marker's side over the square's side, in (0, 1).
    pub marker_ratio: f64,
    pub dictionary: &'static Dictionary,
    /// OpenCV's layout before 4.6 (see the module); `new` gives the current one.
    pub legacy: bool,
}

impl CharucoBoard {
    /// Checked constructor: at least 2 x 2 squares, a ratio in (0, 1), no more markers than the
    /// dictionary has.
    pub fn new(squares_x: usize, squares_y: usize, marker_ratio: f64, dictionary: &'static Dictionary) -> Result<Self> {
        if squares_x < 2 || squares_y < 2 || squares_x.saturating_mul(squares_y) > 1_000_000 {
            return Err(Error::invalid(
                "squares",
                format!("expected at least 2 x 2 (and at most 10^6) squares, got {squares_x} x {squares_y}"),
            ));
        }
        if !(marker_ratio.is_finite() && marker_ratio > 0.0 && marker_ratio < 1.0) {
            return Err(Error::invalid(
                "marker_ratio",
                format!("expected the marker's side over the square's in (0, 1), got {marker_ratio}"),
            ));
        }
        let board = CharucoBoard { squares_x, squares_y, marker_ratio, dictionary, legacy: false };
        if board.markers() > dictionary.codes.len() {
            return Err(Error::invalid(
                "dictionary",
                format!(
                    "{} has {} markers; a {squares_x} x {squares_y} board needs {}",
                    dictionary.name,
                    dictionary.codes.len(),
                    board.markers()
                ),
            ));
        }
        Ok(board)
    }

    /// Number of markers (white squares).
    pub fn markers(&self) -> usize {
        (self.squares_x * self.squares_y) / 2
    }

    /// Number of chessboard (inner) corners.
    pub fn corners(&self) -> usize {
        (self.squares_x - 1) * (self.squares_y - 1)
    }

    /// `x + y` modulo 2 of the white squares (the markers' squares).
    fn white_parity(&self) -> usize {
        if self.legacy && self.squares_y.is_multiple_of(2) {
            0
        } else {
            1
        }
    }

    /// The first white square of row `y` and how many the row holds.
    fn white_in_row(&self, y: usize) -> (usize, usize) {
        let first = (y + self.white_parity()) % 2;
        (first, (self.squares_x - first).div_ceil(2))
    }

    /// The square (x, y) of marker `id`.
    fn marker_square(&self, id: usize) -> (usize, usize) {
        let (mut left, mut y) = (id, 0);
        loop {
            let (first, in_row) = self.white_in_row(y);
            if left < in_row {
                return (2 * left + first, y);
            }
            left -= in_row;
            y += 1;
        }
    }

    /// The marker id in square (x, y), if it is white.
    fn marker_at(&self, x: usize, y: usize) -> Option<usize> {
        if (x + y) % 2 != self.white_parity() || x >= self.squares_x || y >= self.squares_y {
            return None;
        }
        let before: usize = (0..y).map(|r| self.white_in_row(r).1).sum();
        Some(before + x / 2)
    }

    /// Marker `id`'s corners on the board (square units), OpenCV's order (top-left first, clockwise).
    fn marker_corners(&self, id: usize) -> [[f64; 2]; 4] {
        let (x, y) = self.marker_square(id);
        let off = 0.5 * (1.0 - self.marker_ratio);
        let (x0, y0) = (x as f64 + off, y as f64 + off);
        let m = self.marker_ratio;
        [[x0, y0], [x0 + m, y0], [x0 + m, y0 + m], [x0, y0 + m]]
    }

    /// Chessboard corner `id` on the board (square units).
    pub fn corner_point(&self, id: usize) -> [f64; 2] {
        let c = self.squares_x - 1;
        [(id % c + 1) as f64, (id / c + 1) as f64]
    }
}

/// The chessboard corners of a ChArUco board seen in an image.
#[derive(Debug, Clone, PartialEq)]
pub struct CharucoDetection {
    /// Ids of the corners found, ascending (see the module for the board point of each).
    pub ids: Vec<usize>,
    /// Their positions, pixels.
    pub corners: Vec<[f64; 2]>,
    /// The board's markers found (ids of the board only, each once).
    pub markers: Vec<Marker>,
}

/// The corners of `board` in `image`: each corner whose two neighbouring markers are both found
/// (OpenCV's `minMarkers` = 2) is predicted by each marker's homography (board to pixels, fitted to
/// its four corners), kept where the two predictions agree, and refined by gradient
/// orthogonality. Markers whose id appears more than once are not used.
pub fn detect_charuco(image: &GrayImage<'_>, board: &CharucoBoard, options: &MarkerOptions) -> Result<CharucoDetection> {
    let all = detect_markers(image, board.dictionary, options)?;
    let mut markers: Vec<Marker> = Vec::new();
    for (k, m) in all.iter().enumerate() {
        let twice = all.iter().enumerate().any(|(j, o)| j != k && o.id == m.id);
        if m.id < board.markers() && !twice {
            markers.push(*m);
        }
    }
    let mut by_id: Vec<Option<(LocalHomography, &Marker)>> = vec![None; board.markers()];
    for m in &markers {
        if let Some(h) = LocalHomography::fit(&board.marker_corners(m.id), &m.corners) {
            by_id[m.id] = Some((h, m));
        }
    }
    let grad = TiledGradients::new(image.data(), image.width(), image.height(), 1.0);
    let mut ids = Vec::new();
    let mut corners = Vec::new();
    for id in 0..board.corners() {
        let [cx, cy] = board.corner_point(id);
        let (i, j) = (cx as usize, cy as usize);
        let near: Vec<&(LocalHomography, &Marker)> = [(i - 1, j - 1), (i, j - 1), (i - 1, j), (i, j)]
            .into_iter()
            .filter_map(|(x, y)| board.marker_at(x, y))
            .filter_map(|m| by_id[m].as_ref())
            .collect();
        if near.len() < 2 {
            continue;
        }
        let predictions: Vec<[f64; 2]> = near.iter().filter_map(|(h, _)| h.map(cx, cy)).collect();
        if predictions.len() < 2 {
            continue;
        }
        // The square's size in pixels here, from the first marker's homography.
        let square = {
            let (h, _) = near[0];
            match (h.map(cx + 1.0, cy), h.map(cx, cy + 1.0)) {
                (Some(a), Some(b)) => {
                    0.5 * ((a[0] - predictions[0][0]).hypot(a[1] - predictions[0][1])
                        + (b[0] - predictions[0][0]).hypot(b[1] - predictions[0][1]))
                }
                _ => continue,
            }
        };
        let (a, b) = (predictions[0], predictions[1]);
        // Two markers of one board predict the corner between them within a few hundredths of a
        // square, a quarter under a fisheye lens near the image's edge (each marker's homography
        // extrapolated past its own outline: 0.27 measured); a marker of another board, or read
        // with a wrong id, is a square or more off.
        if (a[0] - b[0]).hypot(a[1] - b[1]) > 0.35 * square {
            continue;
        }
        let p = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
        // The window stays inside the corner's white margin, clear of the markers' corners.
        let nearest =
            near.iter().flat_map(|(_, m)| m.corners.iter()).map(|q| (q[0] - p[0]).hypot(q[1] - p[1])).fold(f64::INFINITY, f64::min);
        let half = ((0.6 * nearest.min(0.5 * square)).floor() as usize).clamp(2, 5);
        let Some(q) = subpix::refine(&grad, p[0], p[1], half) else { continue };
        if (q[0] - p[0]).hypot(q[1] - p[1]) > (0.1 * square).max(1.0) {
            continue;
        }
        ids.push(id);
        corners.push(q);
    }
    Ok(CharucoDetection { ids, corners, markers })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn board_layout_is_opencvs() {
        let d = Dictionary::named("DICT_4X4_50").unwrap();
        let b = CharucoBoard::new(5, 4, 0.75, d).unwrap();
        // cv2.aruco.CharucoBoard((5, 4), 0.04, 0.03, dictionary).getObjPoints(), in square units.
        assert_eq!(b.markers(), 10);
        assert_eq!(b.marker_corners(0)[0], [1.125, 0.125]);
        assert_eq!(b.marker_corners(1)[0], [3.125, 0.125]);
        assert_eq!(b.marker_corners(2)[0], [0.125, 1.125]);
        for id in 0..b.markers() {
            let (x, y) = b.marker_square(id);
            assert_eq!(b.marker_at(x, y), Some(id));
        }
        assert_eq!(b.corner_point(5), [2.0, 2.0]);
        // cv2's board after setLegacyPattern(True): markers from the top-left square on.
        let legacy = CharucoBoard { legacy: true, ..b };
        assert_eq!(legacy.markers(), 10);
        assert_eq!(legacy.marker_corners(0)[0], [0.125, 0.125]);
        assert_eq!(legacy.marker_corners(3)[0], [1.125, 1.125]);
        assert_eq!(legacy.marker_corners(9)[0], [3.125, 3.125]);
        for id in 0..legacy.markers() {
            let (x, y) = legacy.marker_square(id);
            assert_eq!(legacy.marker_at(x, y), Some(id));
        }
        // With an odd number of rows the two layouts are one.
        let odd = CharucoBoard::new(5, 5, 0.75, d).unwrap();
        assert_eq!(CharucoBoard { legacy: true, ..odd }.marker_corners(0), odd.marker_corners(0));
        assert!(CharucoBoard::new(11, 10, 0.75, d).is_err());
        assert!(CharucoBoard::new(5, 4, 1.0, d).is_err());
    }
}
