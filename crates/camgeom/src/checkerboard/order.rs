//! The corner order: which of the board's symmetries maps the grown grid onto the output.
//!
//! Output corners are row-major, `rows` rows of `cols` corners, corner k = (i, j) with
//! k = j cols + i. Among the grid's symmetries (rotations, flips, and transposition where the
//! shape allows it) the order is chosen by, in turn:
//! 1. shape: rows hold `cols` corners;
//! 2. handedness: the row direction (i increasing) turned clockwise on screen by less than a half
//!    turn gives the column direction (j increasing), as the image axes x, y. A board seen from its
//!    front is never mirrored, so this removes every flip;
//! 3. colour: the square with corners 0, 1, cols, cols + 1 is dark (equivalently the board's
//!    outer corner square at corner 0 is dark). When cols + rows is odd this picks exactly one of
//!    the two remaining orders, a corner fixed on the board: the order is the same in every view;
//! 4. when cols + rows is even the board is symmetric under a half turn (both candidates have a
//!    dark first square): the intrinsic ambiguity is resolved by the image, taking the order
//!    whose corner 0 has the smallest x + y (nearest the image's top-left). Such an order is
//!    stable between similar views, but not under a half turn of the camera.
//!    Square boards (cols == rows) have four rotations; the same rules apply.

/// `grid[j][i]`: a dense grid of `a` columns and `b` rows of positions.
/// `dark(p00, p10, p01, p11)`: whether the square with these corners is dark.
pub(crate) fn order(grid: &[Vec<[f64; 2]>], cols: usize, rows: usize, dark: &dyn Fn([[f64; 2]; 4]) -> bool) -> Vec<[f64; 2]> {
    let b = grid.len();
    let a = grid[0].len();
    let mut best: Option<(bool, f64, Vec<[f64; 2]>)> = None;
    for transpose in [false, true] {
        let (sa, sb) = if transpose { (b, a) } else { (a, b) };
        if (sa, sb) != (cols, rows) {
            continue;
        }
        for flip_i in [false, true] {
            for flip_j in [false, true] {
                let at = |i: usize, j: usize| {
                    let i = if flip_i { cols - 1 - i } else { i };
                    let j = if flip_j { rows - 1 - j } else { j };
                    if transpose {
                        grid[i][j]
                    } else {
                        grid[j][i]
                    }
                };
                let out: Vec<[f64; 2]> = (0..rows).flat_map(|j| (0..cols).map(move |i| (i, j))).map(|(i, j)| at(i, j)).collect();
                let u = [out[cols - 1][0] - out[0][0], out[cols - 1][1] - out[0][1]];
                let last_row = (rows - 1) * cols;
                let v = [out[last_row][0] - out[0][0], out[last_row][1] - out[0][1]];
                if u[0] * v[1] - u[1] * v[0] <= 0.0 {
                    continue;
                }
                let is_dark = dark([out[0], out[1], out[cols], out[cols + 1]]);
                let reach = out[0][0] + out[0][1];
                let better = match &best {
                    None => true,
                    Some((bd, br, _)) => (is_dark && !bd) || (is_dark == *bd && reach < *br),
                };
                if better {
                    best = Some((is_dark, reach, out));
                }
            }
        }
    }
    best.map(|(_, _, o)| o).expect("the caller passes a grid of shape cols x rows or rows x cols")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(a: usize, b: usize, f: impl Fn(usize, usize) -> [f64; 2]) -> Vec<Vec<[f64; 2]>> {
        (0..b).map(|j| (0..a).map(|i| f(i, j)).collect()).collect()
    }

    #[test]
    fn every_symmetric_copy_of_an_odd_board_gives_the_same_order() {
        // 4 x 3 corners at (10 i, 10 j); the square at lowest corner (i, j) is dark when i + j even.
        let dark = |q: [[f64; 2]; 4]| {
            let (cx, cy) = ((q[0][0] + q[3][0]) / 20.0, (q[0][1] + q[3][1]) / 20.0);
            ((cx - 0.5).round() as i64 + (cy - 0.5).round() as i64) % 2 == 0
        };
        let truth: Vec<[f64; 2]> = (0..3).flat_map(|j| (0..4).map(move |i| [10.0 * i as f64, 10.0 * j as f64])).collect();
        let variants = [
            grid(4, 3, |i, j| [10.0 * i as f64, 10.0 * j as f64]),
            grid(4, 3, |i, j| [10.0 * (3 - i) as f64, 10.0 * (2 - j) as f64]),
            grid(3, 4, |i, j| [10.0 * j as f64, 10.0 * i as f64]),
            grid(3, 4, |i, j| [10.0 * (3 - j) as f64, 10.0 * i as f64]),
        ];
        for g in &variants {
            assert_eq!(order(g, 4, 3, &dark), truth);
        }
    }
}

#[cfg(test)]
mod props {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Any rotation of a distorted board's grid (as the grower may return it) gives the same
        /// order: the board's symmetries are resolved by handedness and colour alone when
        /// cols + rows is odd.
        #[test]
        fn order_is_independent_of_how_the_grid_was_grown(
            cols in 2usize..8, extra in 0usize..4, turn in 0usize..4,
            wobble in proptest::collection::vec(-0.2f64..0.2, 128),
        ) {
            let rows = if (cols + 2 + extra) % 2 == 0 { cols + 3 + extra } else { cols + 2 + extra };
            prop_assume!((cols + rows) % 2 == 1);
            let pos = |i: usize, j: usize| {
                let k = (j * cols + i) % wobble.len();
                [10.0 * i as f64 + wobble[k] + 0.01 * (j * j) as f64, 10.0 * j as f64 - wobble[(k + 7) % wobble.len()]]
            };
            // Square (i, j) between corners (i, j) and (i + 1, j + 1) is dark when i + j is even.
            let dark = |q: [[f64; 2]; 4]| {
                let (cx, cy) = ((q[0][0] + q[3][0]) / 20.0, (q[0][1] + q[3][1]) / 20.0);
                (cx.floor() as i64 + cy.floor() as i64) % 2 == 0
            };
            let truth: Vec<[f64; 2]> = (0..rows).flat_map(|j| (0..cols).map(move |i| (i, j))).map(|(i, j)| pos(i, j)).collect();
            // A quarter turn k times of the index grid (a rotation, never a mirror).
            let grid: Vec<Vec<[f64; 2]>> = match turn {
                0 => (0..rows).map(|j| (0..cols).map(|i| pos(i, j)).collect()).collect(),
                1 => (0..cols).map(|j| (0..rows).map(|i| pos(cols - 1 - j, i)).collect()).collect(),
                2 => (0..rows).map(|j| (0..cols).map(|i| pos(cols - 1 - i, rows - 1 - j)).collect()).collect(),
                _ => (0..cols).map(|j| (0..rows).map(|i| pos(j, rows - 1 - i)).collect()).collect(),
            };
            prop_assert_eq!(order(&grid, cols, rows, &dark), truth);
        }
    }
}
