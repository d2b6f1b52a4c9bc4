//! The normalised direct linear transform (Hartley and Zisserman, Algorithm 4.2): each
//! correspondence x -> x' gives two rows of `A h = 0` (from x' x (H x) = 0), solved in
//! Hartley-normalised coordinates for the unit h minimising ||A h||.

use super::normalize::Similarity;
use nalgebra::{DMatrix, Matrix3, SMatrix, SymmetricEigen};

/// The two DLT rows of the normalised correspondence (x, y) -> (u, v).
#[inline]
fn rows(p: [f64; 2], q: [f64; 2]) -> [[f64; 9]; 2] {
    let ([x, y], [u, v]) = (p, q);
    [[0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v], [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u]]
}

fn denormalize(h: &[f64], ts: &Similarity, td: &Similarity) -> Matrix3<f64> {
    let hn = Matrix3::from_row_slice(h);
    td.inverse_matrix() * hn * ts.matrix()
}

/// Ratio below which the second-smallest singular value of A (relative to the largest) means the
/// null space is more than one-dimensional: the correspondences do not determine H.
pub(crate) const RANK_TOLERANCE: f64 = 1e-9;

/// DLT by the SVD of A (accurate; used for the public least-squares fit). Returns `None` when the
/// correspondences do not determine a homography (rank of A below 8, all points coincide).
pub(crate) fn dlt_svd(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Option<Matrix3<f64>> {
    let ts = Similarity::fit(src.iter())?;
    let td = Similarity::fit(dst.iter())?;
    let n = src.len();
    // At least 9 rows so that the thin SVD yields all 9 right singular vectors.
    let mut a = DMatrix::<f64>::zeros((2 * n).max(9), 9);
    for (i, (p, q)) in src.iter().zip(dst).enumerate() {
        let [r0, r1] = rows(ts.apply(p), td.apply(q));
        for j in 0..9 {
            a[(2 * i, j)] = r0[j];
            a[(2 * i + 1, j)] = r1[j];
        }
    }
    let svd = crate::linalg::svd(a, false, true)?;
    let v_t = svd.v_t?;
    let mut order: Vec<usize> = (0..9).collect();
    order.sort_by(|&i, &j| svd.singular_values[i].total_cmp(&svd.singular_values[j]));
    let (smallest, second, largest) = (order[0], order[1], order[8]);
    let determined = svd.singular_values[second] > RANK_TOLERANCE * svd.singular_values[largest];
    // A NaN singular value (from non-finite input) fails the comparison: refused too.
    if !determined {
        return None;
    }
    let h: Vec<f64> = (0..9).map(|j| v_t[(smallest, j)]).collect();
    Some(denormalize(&h, &ts, &td))
}

/// DLT by the eigenvectors of A^T A, accumulated without allocating (used for RANSAC's local
/// optimisation on many inliers, where the SVD of a 2N x 9 matrix would dominate the run time;
/// the geometric refinement that follows removes the small loss of precision).
/// With `weights` (one per index of `idx`), each correspondence's rows are weighted (weighted
/// least squares on the algebraic error).
pub(crate) fn dlt_normal(src: &[[f64; 2]], dst: &[[f64; 2]], idx: &[usize], weights: Option<&[f64]>) -> Option<Matrix3<f64>> {
    let ts = Similarity::fit(idx.iter().map(|&i| &src[i]))?;
    let td = Similarity::fit(idx.iter().map(|&i| &dst[i]))?;
    // With a = (x, y, 1), the rows are [0, -a, v a] and [a, 0, -u a], so A^T A is made of the
    // blocks S = sum a a^T, -sum u a a^T, -sum v a a^T and sum (u^2 + v^2) a a^T: 24 sums per
    // point instead of 2 x 45 products.
    let mut sums = [[0.0; 6]; 4];
    for (k, &i) in idx.iter().enumerate() {
        let [x, y] = ts.apply(&src[i]);
        let [u, v] = td.apply(&dst[i]);
        let c = weights.map_or(1.0, |w| w[k]);
        let aa = [c * x * x, c * x * y, c * x, c * y * y, c * y, c];
        let w = [1.0, u, v, u * u + v * v];
        for (acc, wk) in sums.iter_mut().zip(w) {
            for (s, a) in acc.iter_mut().zip(aa) {
                *s += wk * a;
            }
        }
    }
    let block = |k: usize, sign: f64| {
        let s = sums[k];
        Matrix3::new(s[0], s[1], s[2], s[1], s[3], s[4], s[2], s[4], s[5]) * sign
    };
    let (s1, su, sv, suv) = (block(0, 1.0), block(1, -1.0), block(2, -1.0), block(3, 1.0));
    let mut ata = SMatrix::<f64, 9, 9>::zeros();
    ata.fixed_view_mut::<3, 3>(0, 0).copy_from(&s1);
    ata.fixed_view_mut::<3, 3>(3, 3).copy_from(&s1);
    ata.fixed_view_mut::<3, 3>(6, 6).copy_from(&suv);
    ata.fixed_view_mut::<3, 3>(0, 6).copy_from(&su);
    ata.fixed_view_mut::<3, 3>(6, 0).copy_from(&su);
    ata.fixed_view_mut::<3, 3>(3, 6).copy_from(&sv);
    ata.fixed_view_mut::<3, 3>(6, 3).copy_from(&sv);
    let eig = SymmetricEigen::new(ata);
    let k = eig.eigenvalues.imin();
    let mut h = [0.0; 9];
    for (j, v) in h.iter_mut().enumerate() {
        *v = eig.eigenvectors[(j, k)];
    }
    let m = denormalize(&h, &ts, &td);
    m.iter().all(|v| v.is_finite()).then_some(m)
}
