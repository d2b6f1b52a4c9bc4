//! Checkerboards with OpenCV's marker (`findChessboardCornersSB` with `CALIB_CB_MARKER`, the
//! "radon checkerboard" of OpenCV's `gen_pattern.py -m`): three squares near the board's centre
//! hold a dot of the opposite colour (radius 0.17 of a square), in an L: a corner square and one
//! square on each side of it. The L tells which corner is which, so any part of the board that
//! holds it is a view, and the board may be larger than the image.
//!
//! Frame (as OpenCV orders such a board): columns run from the L's corner square towards one of
//! its arms and rows towards the other, chosen so that the column direction turned
//! counter-clockwise on screen gives the row direction (the mirror of the plain checkerboard's
//! rule, and OpenCV's). The origin is the corner of the L's corner square with the lowest column
//! and row: for gen_pattern's layout (a dark corner square with a white dot) the corner OpenCV's
//! `meta` marks 3.

use super::grow::{square_body, Grid};
use super::plane::Plane;
use super::saddle::Junction;
use super::search::{self, LevelBoard};
use super::select;
use super::{DetectOptions, NotFound};

/// Searches `image` (one level of the pyramid) for the largest complete grid holding the marker
/// and returns its corners in the marker's frame.
pub(crate) fn search(image: &Plane, options: &DetectOptions) -> Result<LevelBoard, NotFound> {
    // No size is known: grow from every seed left (each grid consumes its corners).
    let ((corners, origin, candidates), smooth) = search::with_grid(image, None, options, |g, candidates| {
        let Some(win) = select::largest_complete(g.grid) else {
            return Err(NotFound::GridTooSmall { cols: 0, rows: 0, corners: g.grid.cells.len(), candidates });
        };
        let corners = search::window_corners(g.grid, g.junctions, win);
        let no_marker = |dots| NotFound::NoMarker { cols: win.w, rows: win.h, dots, candidates };
        let at = |i: i32, j: i32| corners[(j - win.j0) as usize][(i - win.i0) as usize];
        let mut dotted = Vec::new();
        for j in win.j0..win.j0 + win.h as i32 - 1 {
            for i in win.i0..win.i0 + win.w as i32 - 1 {
                let q = [at(i, j), at(i + 1, j), at(i, j + 1), at(i + 1, j + 1)];
                let near: Vec<&Junction> =
                    [(i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1)].iter().map(|c| &g.junctions[g.grid.cells[c]]).collect();
                if has_dot(g.smooth, g.grid, i, j, q, &near) {
                    dotted.push((i, j));
                }
            }
        }
        let Some((corner, a, b)) = l_shape(&dotted) else {
            return Err(no_marker(dotted.len()));
        };
        let centre = |(i, j): (i32, i32)| {
            let q = [at(i, j), at(i + 1, j), at(i, j + 1), at(i + 1, j + 1)];
            [0.25 * q.iter().map(|p| p[0]).sum::<f64>(), 0.25 * q.iter().map(|p| p[1]).sum::<f64>()]
        };
        let c0 = centre(corner);
        let towards = |d: (i32, i32)| {
            let p = centre((corner.0 + d.0, corner.1 + d.1));
            [p[0] - c0[0], p[1] - c0[1]]
        };
        let (u, v) = (towards(a), towards(b));
        let (e_col, e_row) = if u[0] * v[1] - u[1] * v[0] < 0.0 { (a, b) } else { (b, a) };
        // Frame coordinates of grid corner (i, j), relative to the L square's lowest grid corner.
        let frame = |i: i32, j: i32| {
            let (di, dj) = (i - corner.0, j - corner.1);
            (di * e_col.0 + dj * e_col.1, di * e_row.0 + dj * e_row.1)
        };
        let (mut cmin, mut rmin) = (i32::MAX, i32::MAX);
        for j in win.j0..win.j0 + win.h as i32 {
            for i in win.i0..win.i0 + win.w as i32 {
                let (c, r) = frame(i, j);
                cmin = cmin.min(c);
                rmin = rmin.min(r);
            }
        }
        let (ncols, nrows) = if e_col.0 != 0 { (win.w, win.h) } else { (win.h, win.w) };
        let mut out = vec![vec![[0.0; 2]; ncols]; nrows];
        for j in win.j0..win.j0 + win.h as i32 {
            for i in win.i0..win.i0 + win.w as i32 {
                let (c, r) = frame(i, j);
                out[(r - rmin) as usize][(c - cmin) as usize] = at(i, j);
            }
        }
        // The L square's corners have frame coordinates 0 or +-1 on each axis; its lowest is the origin.
        let lowest = [(0, 0), (1, 0), (0, 1), (1, 1)].map(|(di, dj)| frame(corner.0 + di, corner.1 + dj));
        let oc = lowest.iter().map(|f| f.0).min().expect("four corners") - cmin;
        let or = lowest.iter().map(|f| f.1).min().expect("four corners") - rmin;
        Ok((out, [oc as usize, or as usize], candidates))
    })?;
    Ok(LevelBoard { corners, smooth, candidates, origin: Some(origin) })
}

/// Whether the square with lowest grid corner (i, j) and corners `q` (p00, p10, p01, p11) holds
/// a dot of the opposite colour: its centre lies on the other side of the local mid level than
/// its body, by a quarter of the contrast (a dot of radius 0.17 of a square keeps most of its
/// contrast at its centre after the level's smoothing once squares are 10 pixels or more; a
/// plain square's centre is its body's level).
fn has_dot(smooth: &Plane, grid: &Grid, i: i32, j: i32, q: [[f64; 2]; 4], near: &[&Junction]) -> bool {
    let Some(dark) = grid.dark_square(i, j) else {
        return false;
    };
    let mid = near.iter().map(|n| n.mid).sum::<f32>() / near.len() as f32;
    let contrast = near.iter().map(|n| n.contrast).sum::<f32>() / near.len() as f32;
    let body = square_body(smooth, q);
    let centre = smooth.sample_in(q, 0.5, 0.5);
    let sign = if dark { 1.0 } else { -1.0 };
    sign * (mid - body) > 0.25 * contrast && sign * (centre - mid) > 0.25 * contrast
}

/// The L of three squares: (corner square, step to one arm, step to the other), the arms
/// 4-neighbours of the corner in perpendicular directions; `None` unless `cells` is exactly that.
fn l_shape(cells: &[(i32, i32)]) -> Option<((i32, i32), (i32, i32), (i32, i32))> {
    if cells.len() != 3 {
        return None;
    }
    for k in 0..3 {
        let c = cells[k];
        let a = cells[(k + 1) % 3];
        let b = cells[(k + 2) % 3];
        let (da, db) = ((a.0 - c.0, a.1 - c.1), (b.0 - c.0, b.1 - c.1));
        let unit = |d: (i32, i32)| d.0.abs() + d.1.abs() == 1;
        if unit(da) && unit(db) && da.0 * db.0 + da.1 * db.1 == 0 {
            return Some((c, da, db));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::l_shape;

    #[test]
    fn an_l_is_three_squares_around_a_corner_square() {
        assert_eq!(l_shape(&[(3, 4), (4, 5), (3, 5)]), Some(((3, 5), (0, -1), (1, 0))));
        assert_eq!(l_shape(&[(3, 4), (3, 5), (3, 6)]), None);
        assert_eq!(l_shape(&[(3, 4), (4, 5)]), None);
        assert_eq!(l_shape(&[(3, 4), (4, 5), (5, 6)]), None);
    }
}
