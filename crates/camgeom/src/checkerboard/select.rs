//! Which part of a grown grid is the board.
//!
//! A grown grid can hold more than the board (saddle-like points past its edge: the corners of a
//! card, text, a second pattern) or the board can hold more than was asked for (a board of
//! another size). A window of the requested size is the board only if its outer ring has the
//! board's border on all four sides: the squares just outside the ring have the pattern's
//! alternating colours (they are the board's outer squares), and the squares one further out do
//! not (a margin, or the background: uniform, so their colour agrees with the pattern on every
//! other square at best). A window one row too far inwards sees the pattern continue; one row too
//! far outwards sees its "outer squares" fail the pattern. Positions outside the grid come from a
//! homography fitted to the nearest 3 x 3 corners of the window, which follows perspective
//! exactly and lens distortion closely enough over two squares.

use super::cell_map::CellMap;
use super::grow::{Grid, Probe};
use super::local_homography::LocalHomography;
use super::plane::Plane;
use super::saddle::{classify, Junction};

/// A rectangle of grid cells: columns `i0..i0 + w`, rows `j0..j0 + h`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Window {
    pub i0: i32,
    pub j0: i32,
    pub w: usize,
    pub h: usize,
}

impl Window {
    fn cells(&self) -> impl Iterator<Item = (i32, i32)> + '_ {
        (0..self.h as i32).flat_map(move |j| (0..self.w as i32).map(move |i| (self.i0 + i, self.j0 + j)))
    }

    fn complete(&self, grid: &Grid) -> bool {
        self.cells().all(|c| grid.cells.contains_key(&c))
    }
}

/// Every window of `a x b` cells (either way round) whose cells are all filled.
pub(crate) fn complete_windows(grid: &Grid, a: usize, b: usize) -> Vec<Window> {
    let (i0, j0, gw, gh) = grid.bounds();
    let mut out = Vec::new();
    for (w, h) in [(a, b), (b, a)] {
        if gw < w || gh < h || (w == h && !out.is_empty()) {
            continue;
        }
        for dj in 0..=(gh - h) as i32 {
            for di in 0..=(gw - w) as i32 {
                let win = Window { i0: i0 + di, j0: j0 + dj, w, h };
                if win.complete(grid) {
                    out.push(win);
                }
            }
        }
        if a == b {
            break;
        }
    }
    out
}

/// The largest complete window of the grid (by corner count; ties to the first in raster order).
pub(crate) fn largest_complete(grid: &Grid) -> Option<Window> {
    let (i0, j0, gw, gh) = grid.bounds();
    // Heights of filled runs ending at each row, then the largest rectangle of every row's
    // histogram: O(cells) per row.
    let mut heights = vec![0usize; gw];
    let mut best: Option<Window> = None;
    for r in 0..gh {
        for (c, hgt) in heights.iter_mut().enumerate() {
            *hgt = if grid.cells.contains_key(&(i0 + c as i32, j0 + r as i32)) { *hgt + 1 } else { 0 };
        }
        for c in 0..gw {
            let mut h = usize::MAX;
            for (w, &run) in heights[c..].iter().enumerate().map(|(k, r)| (k + 1, r)) {
                h = h.min(run);
                if h == 0 {
                    break;
                }
                if best.is_none_or(|b| w * h > b.w * b.h) {
                    best = Some(Window { i0: i0 + c as i32, j0: j0 + (r + 1 - h) as i32, w, h });
                }
            }
        }
    }
    best.filter(|b| b.w >= 2 && b.h >= 2)
}

/// What one side of a window shows: of the pairs of neighbouring outer squares, how many were
/// inside the image and how many alternate as the pattern demands; of the corner positions one
/// square further out (`ring_len` of them), how many are inside the image and how many hold an
/// X-junction (a grid corner, or one found there now).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Side {
    pub outer_n: usize,
    pub outer_alternate: usize,
    pub ring_len: usize,
    pub ring_n: usize,
    pub ring_found: usize,
}

impl Side {
    /// The board's edge: outer squares of the pattern where visible (neighbouring checker
    /// squares alternate about the local mid level nearly everywhere; a uniform strip, a margin
    /// or a wall, never does whatever its level), and no row of corners beyond them (a few
    /// saddle-like points where the outer squares meet a margin or a card's edge are allowed).
    /// `strict` also asks that both were seen, not off the image.
    fn is_border(&self, strict: bool) -> bool {
        let outer = if strict || self.outer_n >= 2 { 4 * self.outer_alternate >= 3 * self.outer_n.max(1) } else { true };
        let continues = self.ring_found >= 2 && 2 * self.ring_found >= self.ring_len;
        let seen = !strict || 2 * self.ring_n >= self.ring_len;
        outer && !continues && seen
    }
}

/// A grown grid with what is needed to judge its windows.
pub(crate) struct Judge<'a> {
    pub grid: &'a Grid,
    pub junctions: &'a [Junction],
    pub smooth: &'a Plane,
    pub probe: &'a Probe<'a>,
    pub min_contrast: f32,
}

impl Judge<'_> {
    /// The four sides (left, right, top, bottom in grid coordinates) of `win`.
    pub fn sides(&self, win: Window) -> [Side; 4] {
        let mut frame = Frame { grid: self.grid, junctions: self.junctions, win, cache: CellMap::default() };
        let (w, h) = (win.w as i32, win.h as i32);
        // Per side: the lowest corners of its outer squares in order along it, the corner
        // positions one square out, and the inward step from those.
        type SideCells = (Vec<(i32, i32)>, Vec<(i32, i32)>, (i32, i32));
        let sides: [SideCells; 4] = [
            ((-1..h).map(|j| (-1, j)).collect(), (0..h).map(|j| (-1, j)).collect(), (1, 0)),
            ((-1..h).map(|j| (w - 1, j)).collect(), (0..h).map(|j| (w, j)).collect(), (-1, 0)),
            ((-1..w).map(|i| (i, -1)).collect(), (0..w).map(|i| (i, -1)).collect(), (0, 1)),
            ((-1..w).map(|i| (i, h - 1)).collect(), (0..w).map(|i| (i, h)).collect(), (0, -1)),
        ];
        // Outer squares are sampled in their inner part, next to the ring of corners: a board's
        // outer squares may be cut short by its edge (or be larger than the others).
        let inner_part = |flip: bool, i_is_out: bool| -> Vec<(f64, f64)> {
            let out = [0.12, 0.28].map(|t| if flip { 1.0 - t } else { t });
            [0.3, 0.5, 0.7].iter().flat_map(|&a| out.map(|o| if i_is_out { (o, a) } else { (a, o) })).collect()
        };
        // Left's ring is at u = 1 of its outer squares, right's at u = 0, top's at v = 1, bottom's at v = 0.
        let at = [inner_part(true, true), inner_part(false, true), inner_part(true, false), inner_part(false, false)];
        sides
            .into_iter()
            .zip(at)
            .map(|((squares, ring, step), at)| {
                let outer: Vec<Option<f64>> = squares.iter().map(|&s| frame.agreement(self.smooth, s, &at)).collect();
                let (outer_n, outer_alternate) = alternation(&outer);
                let mut side = Side { outer_n, outer_alternate, ring_len: ring.len(), ..Side::default() };
                for (i, j) in ring {
                    if self.grid.cells.contains_key(&(win.i0 + i, win.j0 + j)) {
                        side.ring_n += 1;
                        side.ring_found += 1;
                        continue;
                    }
                    let (Some(p), Some(a), Some(b)) =
                        (frame.pos(i, j), frame.pos(i + step.0, j + step.1), frame.pos(i + 2 * step.0, j + 2 * step.1))
                    else {
                        continue;
                    };
                    if !self.smooth.inside(p[0], p[1], 2.0) {
                        continue;
                    }
                    side.ring_n += 1;
                    let spacing = (a[0] - b[0]).hypot(a[1] - b[1]);
                    // A corner of the board's pattern stays an X-junction out to a good part of a
                    // square; a saddle-like point where the outer squares meet a narrow margin and a
                    // darker card's edge does not.
                    let found = (self.probe)(p[0], p[1], spacing).filter(|q| {
                        (q.x - p[0]).hypot(q.y - p[1]) < 0.35 * spacing
                            && classify(self.smooth, q.x, q.y, 0.3 * spacing, self.min_contrast).is_some()
                    });
                    side.ring_found += usize::from(found.is_some());
                }
                side
            })
            .collect::<Vec<_>>()
            .try_into()
            .expect("four sides")
    }

    /// True if `win` shows the board's border on all four sides; `strict` asks that each side's
    /// outer squares and the positions beyond them were seen.
    pub fn is_whole_board(&self, win: Window, strict: bool) -> bool {
        self.sides(win).iter().all(|s| s.is_border(strict))
    }
}

/// (pairs of neighbours both measured, pairs that alternate as the pattern demands). A pair
/// alternates when its mean agreement exceeds half the contrast: the level of a uniform strip
/// cancels in it (it agrees on one square as much as it disagrees on the other).
fn alternation(agreement: &[Option<f64>]) -> (usize, usize) {
    let mut n = 0;
    let mut alternate = 0;
    for pair in agreement.windows(2) {
        if let [Some(a), Some(b)] = pair {
            n += 1;
            // Clamped, so one square far off the mid level (a lamp, a black frame) cannot
            // carry its neighbour.
            alternate += usize::from(0.5 * (a.clamp(-1.5, 1.5) + b.clamp(-1.5, 1.5)) > 0.5);
        }
    }
    (n, alternate)
}

/// Window-relative positions, inside the window from the grid, outside it extrapolated.
struct Frame<'a> {
    grid: &'a Grid,
    junctions: &'a [Junction],
    win: Window,
    cache: CellMap<(i32, i32), Option<LocalHomography>>,
}

impl Frame<'_> {
    fn junction(&self, i: i32, j: i32) -> Option<&Junction> {
        let (w, h) = (self.win.w as i32, self.win.h as i32);
        if !(0..w).contains(&i) || !(0..h).contains(&j) {
            return None;
        }
        self.grid.cells.get(&(self.win.i0 + i, self.win.j0 + j)).map(|&k| &self.junctions[k])
    }

    /// The first of up to three consecutive indices in 0..n nearest `k`.
    fn block_start(k: i32, n: i32) -> i32 {
        (k.clamp(0, n - 1) - 1).clamp(0, (n - 3).max(0))
    }

    fn pos(&mut self, i: i32, j: i32) -> Option<[f64; 2]> {
        if let Some(q) = self.junction(i, j) {
            return Some([q.x, q.y]);
        }
        let (w, h) = (self.win.w as i32, self.win.h as i32);
        let key = (Self::block_start(i, w), Self::block_start(j, h));
        let hom = match self.cache.get(&key) {
            Some(m) => *m,
            None => {
                let (mut src, mut dst) = (Vec::with_capacity(9), Vec::with_capacity(9));
                for jj in key.1..(key.1 + 3).min(h) {
                    for ii in key.0..(key.0 + 3).min(w) {
                        let q = self.junction(ii, jj)?;
                        src.push([ii as f64, jj as f64]);
                        dst.push([q.x, q.y]);
                    }
                }
                let m = LocalHomography::fit(&src, &dst);
                self.cache.insert(key, m);
                m
            }
        }?;
        hom.map(i as f64, j as f64)
    }

    /// How the square with lowest window corner (i, j) agrees with the pattern's colour there:
    /// its level minus the local mid level, in units of the local contrast, positive when it
    /// has the demanded colour; `None` if part of it is outside the image. It is sampled at
    /// points `(u, v)` of the square (0..1 along i and along j).
    fn agreement(&mut self, smooth: &Plane, (i, j): (i32, i32), at: &[(f64, f64)]) -> Option<f64> {
        let q = [self.pos(i, j)?, self.pos(i + 1, j)?, self.pos(i, j + 1)?, self.pos(i + 1, j + 1)?];
        let mut sum = 0.0;
        for &(u, v) in at {
            let p = [0, 1].map(|k| (1.0 - v) * ((1.0 - u) * q[0][k] + u * q[1][k]) + v * ((1.0 - u) * q[2][k] + u * q[3][k]));
            if !smooth.inside(p[0], p[1], 1.0) {
                return None;
            }
            sum += smooth.sample(p[0], p[1]) as f64;
        }
        let (w, h) = (self.win.w as i32, self.win.h as i32);
        let near = self.junction(i.clamp(0, w - 1), j.clamp(0, h - 1))?;
        let dark = self.grid.dark_square(self.win.i0 + i, self.win.j0 + j)?;
        let v = (sum / at.len() as f64 - near.mid as f64) / (near.contrast as f64).max(1.0);
        Some(if dark { -v } else { v })
    }
}

/// The first corner (row-major index into `grid[j][i]`) where the grid is not smooth: along
/// every row and column, consecutive steps turn by less than 0.4 rad (23 degrees) and change
/// length by less than a factor 1.8 (strong perspective changes a square's size by 10% to 30%
/// from one square to the next, lens distortion turns a line by a few degrees per square), and
/// neighbours are at least 2 pixels apart.
pub(crate) fn inconsistent(grid: &[Vec<[f64; 2]>]) -> Option<usize> {
    let (h, w) = (grid.len(), grid.first().map_or(0, Vec::len));
    let step = |a: [f64; 2], b: [f64; 2]| [b[0] - a[0], b[1] - a[1]];
    let smooth = |u: [f64; 2], v: [f64; 2]| {
        let (lu, lv) = (u[0].hypot(u[1]), v[0].hypot(v[1]));
        let turn = (u[0] * v[1] - u[1] * v[0]).atan2(u[0] * v[0] + u[1] * v[1]).abs();
        lu >= 2.0 && lv >= 2.0 && turn < 0.4 && lu < 1.8 * lv && lv < 1.8 * lu
    };
    for j in 0..h {
        for i in 0..w {
            let p = grid[j][i];
            let row_ok = i == 0 || i + 1 == w || smooth(step(grid[j][i - 1], p), step(p, grid[j][i + 1]));
            let col_ok = j == 0 || j + 1 == h || smooth(step(grid[j - 1][i], p), step(p, grid[j + 1][i]));
            if !(row_ok && col_ok) {
                return Some(j * w + i);
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector3};

    #[test]
    fn local_homography_extrapolates_a_perspective_grid() {
        let h = Matrix3::new(20.0, 3.0, 50.0, -2.0, 18.0, 40.0, 0.01, 0.004, 1.0);
        let at = |i: i32, j: i32| {
            let p = h * Vector3::new(i as f64, j as f64, 1.0);
            [p[0] / p[2], p[1] / p[2]]
        };
        let mut grid = Grid::default();
        let mut junctions = Vec::new();
        for j in 0..5 {
            for i in 0..6 {
                let [x, y] = at(i, j);
                grid.cells.insert((i, j), junctions.len());
                junctions.push(Junction { x, y, lines: [0.0, 1.5], mid: 100.0, contrast: 50.0 });
            }
        }
        let mut frame = Frame { grid: &grid, junctions: &junctions, win: Window { i0: 0, j0: 0, w: 6, h: 5 }, cache: CellMap::default() };
        for (i, j) in [(-1, -1), (-2, 3), (7, 2), (3, 6), (6, 5)] {
            let p = frame.pos(i, j).expect("extrapolated");
            let t = at(i, j);
            assert!((p[0] - t[0]).hypot(p[1] - t[1]) < 1e-6, "{i} {j}: {p:?} vs {t:?}");
        }
    }
}
