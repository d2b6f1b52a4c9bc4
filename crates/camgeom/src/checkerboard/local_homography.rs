//! Homographies fitted to a few grid cells (grid coordinates to pixels): the local model of
//! perspective and lens distortion that predicts where a board's next corners lie.

use crate::homography::normalize::Similarity;
use nalgebra::{Matrix3, SMatrix, SVector};

/// A homography from grid coordinates to pixels.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LocalHomography(Matrix3<f64>);

impl LocalHomography {
    /// The least-squares fit (algebraic error, h33 = 1 in Hartley-normalised coordinates: an 8 x 8
    /// solve, a fraction of the cost of the DLT's eigen-decomposition, and safe here because a
    /// board's cells never map to the line at infinity) to at least 4 correspondences; `None`
    /// if they do not determine it.
    pub fn fit(grid: &[[f64; 2]], pixels: &[[f64; 2]]) -> Option<Self> {
        if grid.len() < 4 || grid.len() != pixels.len() {
            return None;
        }
        let ts = Similarity::fit(grid.iter())?;
        let td = Similarity::fit(pixels.iter())?;
        let mut ata = SMatrix::<f64, 8, 8>::zeros();
        let mut atb = SVector::<f64, 8>::zeros();
        for (g, p) in grid.iter().zip(pixels) {
            let [x, y] = ts.apply(g);
            let [u, v] = td.apply(p);
            let rows = [
                (SVector::<f64, 8>::from([x, y, 1.0, 0.0, 0.0, 0.0, -x * u, -y * u]), u),
                (SVector::<f64, 8>::from([0.0, 0.0, 0.0, x, y, 1.0, -x * v, -y * v]), v),
            ];
            for (a, b) in rows {
                ata += a * a.transpose();
                atb += a * b;
            }
        }
        let h = ata.cholesky()?.solve(&atb);
        let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0);
        let m = td.inverse_matrix() * hn * ts.matrix();
        m.iter().all(|v| v.is_finite()).then_some(LocalHomography(m))
    }

    /// The pixel of grid point (i, j); `None` beyond the board plane's horizon (on the other
    /// side of it from the cells fitted, whose w is positive by construction).
    pub fn map(&self, i: f64, j: f64) -> Option<[f64; 2]> {
        let m = &self.0;
        let w = m[(2, 0)] * i + m[(2, 1)] * j + m[(2, 2)];
        (w > 1e-9).then(|| [(m[(0, 0)] * i + m[(0, 1)] * j + m[(0, 2)]) / w, (m[(1, 0)] * i + m[(1, 1)] * j + m[(1, 2)]) / w])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_perspective_map_from_nine_cells() {
        let truth = Matrix3::new(20.0, 3.0, 50.0, -2.0, 18.0, 40.0, 0.01, 0.004, 1.0);
        let at = |i: f64, j: f64| {
            let p = truth * nalgebra::Vector3::new(i, j, 1.0);
            [p[0] / p[2], p[1] / p[2]]
        };
        let grid: Vec<[f64; 2]> = (0..3).flat_map(|j| (0..3).map(move |i| [i as f64, j as f64])).collect();
        let pixels: Vec<[f64; 2]> = grid.iter().map(|g| at(g[0], g[1])).collect();
        let h = LocalHomography::fit(&grid, &pixels).expect("determined");
        for (i, j) in [(-2.0, -1.0), (5.0, 2.0), (1.5, 4.0)] {
            let (p, t) = (h.map(i, j).unwrap(), at(i, j));
            assert!((p[0] - t[0]).hypot(p[1] - t[1]) < 1e-8, "{p:?} {t:?}");
        }
        // Collinear cells do not determine it.
        let line: Vec<[f64; 2]> = (0..5).map(|i| [i as f64, 0.0]).collect();
        let on_line: Vec<[f64; 2]> = line.iter().map(|g| at(g[0], g[1])).collect();
        assert!(LocalHomography::fit(&line, &on_line).is_none());
    }
}
